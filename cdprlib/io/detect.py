r"""The equilibria of a continuous stream: where the set-point holds and the platform has settled.

A continuous controller log (:class:`~cdprlib.io.stream.SampleStream`) does not mark its
equilibria. :func:`detect_equilibria` finds them from the signals themselves:

1. **Plateaus** of the set-point (:func:`cdprlib.io.motion.find_plateaus`): runs of at least
   ``min_hold_s`` over which every cable's set-point stays within ``hold_tol`` of its held
   value. The band is relative by default, :data:`HOLD_REL` times the stream's set-point
   span (the largest max - min over the cables), so that it serves set-points in newtons,
   in motor-torque per mille or in any other unit alike; ``hold_tol`` sets it in the
   stream's unit instead.
2. **Settled samples** of each plateau: those at which the cable lengths, the swivel angles
   and the inclinometer (each that the stream has) move slower than their thresholds
   (:data:`LENGTH_RATE_TOL`, :data:`SWIVEL_RATE_TOL`, :data:`INCL_RATE_TOL`), the rates
   being least-squares slopes over :data:`RATE_WINDOW_S`
   (:func:`cdprlib.io.motion.motion_rates`). The **settled window** of a plateau is its
   last run of settled samples lasting at least ``settle_min_s`` within the plateau's core
   (the samples within :data:`CORE_REL` of the band of the held value): the latest, hence most
   settled, stretch before the set-point moves on. A plateau without one is reached but
   **unsettled**: its best window (the ``settle_min_s`` stretch of least motion, measured
   in multiples of the thresholds) is reported, flagged.
3. **The value of each equilibrium**: ``mode="last"`` (default) takes the last sample of
   the settled window; ``mode="mean"`` averages the window and reports its middle sample
   as the pick. The last sample is the default because the platform's residual motion
   (the first-order settling and any swing) only decays along the window, so its end is
   the sample nearest the equilibrium, and because the encoders, whose readings are what
   the calibration uses, have a quantum far below the residual motion of a settling
   platform (real winch encoders: tens of nanometres), so averaging gains them little
   while it takes in the drift of the window's earlier samples. The mean is the better
   choice for noisy sensors read at rest (load cells, an inclinometer) or for coarse
   encoders dithered by noise, and over a window that is well settled.
4. **Targets** (optional, ``targets`` (K, n) in the set-point's unit, the configurations
   in visiting order): a plateau whose held set-point is within ``match_tol`` (default
   :data:`MATCH_REL` times the span, largest difference over the cables) of a target
   matches it. A target no plateau matches was **never reached**: the report gives the
   sample where the set-point came closest to it and by how much it fell short, cable by
   cable. A plateau that matches no target but lies, in visiting order, between the
   plateaus of the targets before and after an unreached one, and is more than halfway
   from the previous held set-point to it, is that target's **saturated** plateau: the
   set-point held short of the target, and the platform may still have settled there (an
   equilibrium the calibration can use, since it does not use the tensions); it is kept
   as an equilibrium, with its target and distance. Other plateaus that match no target
   (e.g. a controller's initial set-point) are reported apart, as ``unmatched``.

``picks`` (0-based sample indices, e.g. hand-picked equilibria) are reported too: the
motion there, the plateau they lie in and how far they are from its detected pick.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .motion import Rates, find_plateaus, motion_rates
from .stream import SampleStream

__all__ = [
    "HOLD_REL", "CORE_REL", "MIN_HOLD_S", "RATE_WINDOW_S", "LENGTH_RATE_TOL", "SWIVEL_RATE_TOL", "INCL_RATE_TOL",
    "SETTLE_MIN_S", "MATCH_REL", "MODES", "Equilibrium", "Unreached", "PickReport", "Detection",
    "detect_equilibria",
]

#: The plateau band, a fraction of the set-point span: 0.5 %. The real 2025 logs hold their
#: set-points within 0.5 N for 2-5 s over a span of about 140 N (0.36 %), while consecutive
#: configurations differ by 10 % of the span or more; per-mille motor torques (a 2019 log)
#: are whole numbers over a span of about 370, so 0.5 % (1.8) is above their rounding.
HOLD_REL = 0.005
#: The core of a plateau, a fraction of the band: the settled window lies between the first
#: and the last sample within a tenth of the band of the held value, so that it does not
#: reach into the slow start of the next ramp (still inside the band) when the platform has
#: not yet responded measurably; the real logs' next ramps start with a jump of about 1 N.
CORE_REL = 0.1
#: The shortest plateau, s. The real plateaus last 2 s or more (within the band); a ramp's
#: turning point, where the set-point is momentarily still, lasts far less.
MIN_HOLD_S = 1.0
#: The window of the rate estimates, s: 5 samples at 10 Hz, a quarter of the slowest swing
#: seen in the real logs (about 2 s), which it attenuates by 6 % only.
RATE_WINDOW_S = 0.5
#: Settled: cable lengths slower than 1 mm/s (largest over the cables), m/s. A swing of
#: period 2 s at this peak rate has an amplitude of 0.3 mm; the real logs' settled samples
#: move at 0.02-0.5 mm/s and their winch encoders' quantum (27 nm) is far below.
LENGTH_RATE_TOL = 1e-3
#: Settled: swivel angles slower than 0.1 deg/s, rad/s: above the real logs' quantum of
#: 1.4e-3 deg seen through the 0.5 s window (0.003 deg/s per count) and their settled
#: readings (0.01-0.05 deg/s); a moving platform turns the pulleys at 0.2-5 deg/s.
SWIVEL_RATE_TOL = float(np.deg2rad(0.1))
#: Settled: inclinometer angles slower than 0.2 deg/s, rad/s: the real sensor's noise
#: (about 0.005 deg per sample) gives 0.01-0.05 deg/s through the window; its yaw drift is
#: slower still.
INCL_RATE_TOL = float(np.deg2rad(0.2))
#: The shortest settled window, s (5 samples at 10 Hz).
SETTLE_MIN_S = 0.5
#: A plateau matches a target within 0.5 % of the span (largest difference over the
#: cables): the real logs hold their targets to 5e-4 N, while the targets differ by 10 %.
MATCH_REL = 0.005
#: The ways of reading an equilibrium's value (module docstring, item 3).
MODES = ("last", "mean")

_MM, _DEG = 1e3, float(np.rad2deg(1.0))


@dataclass(frozen=True)
class Equilibrium:
    """One detected equilibrium (a plateau of the set-point and its settled window).

    Attributes
    ----------
    plateau : (int, int)
        The plateau's samples [start, stop), 0-based into the stream.
    window : (int, int)
        The settled window [start, stop) (the best window when ``settled`` is False).
    duration : float
        The window's duration, s (from its first to one interval past its last sample).
    pick : int
        The sample of the equilibrium: the window's last (mode ``"last"``) or middle
        (mode ``"mean"``) sample.
    settled : bool
        False: no window met the thresholds; ``window`` is the least moving one.
    motion : dict
        The residual motion at the pick: ``"length"`` (mm/s, largest over the cables),
        ``"swivel"`` (deg/s), ``"incl"`` (deg/s); None for a sensor the stream lacks.
    setpoint : ndarray, shape (n,)
        The held set-point (the plateau's median), in the stream's unit.
    target : int or None
        The 0-based index of the target configuration it matches (or is the saturated
        plateau of); None without targets or when it matches none.
    distance : float or None
        The largest difference over the cables between ``setpoint`` and that target.
    status : str
        ``"matched"``, ``"saturated"`` (held short of ``target``), ``"unmatched"`` or
        ``"plateau"`` (no targets given).
    """

    plateau: tuple
    window: tuple
    duration: float
    pick: int
    settled: bool
    motion: dict
    setpoint: np.ndarray
    target: int | None = None
    distance: float | None = None
    status: str = "plateau"


@dataclass(frozen=True)
class Unreached:
    """A target configuration no plateau matches.

    Attributes
    ----------
    target : int
        Its 0-based index.
    closest : int
        The sample where the set-point came closest to it (largest difference over the
        cables).
    distance : float
        That difference, in the stream's unit.
    shortfall : ndarray, shape (n,)
        target - set-point at ``closest``, cable by cable.
    saturated : int or None
        The index (into ``Detection.equilibria``) of its saturated plateau, if one held.
    """

    target: int
    closest: int
    distance: float
    shortfall: np.ndarray
    saturated: int | None = None


@dataclass(frozen=True)
class PickReport:
    """An explicit pick, reported against the detection.

    Attributes
    ----------
    index : int
        The pick, 0-based.
    motion : dict
        The motion there, as :class:`Equilibrium`'s ``motion``.
    equilibrium : int or None
        The index (into ``Detection.equilibria``) of the equilibrium whose plateau holds
        it; None outside every plateau (the set-point was moving).
    offset : int or None
        ``index`` minus that equilibrium's pick, samples.
    in_window : bool
        Whether it lies in that equilibrium's settled window.
    setpoint : ndarray, shape (n,)
        The set-point at the pick.
    target : int or None
        The nearest target (with ``targets``), and ``distance`` to it.
    distance : float or None
    """

    index: int
    motion: dict
    equilibrium: int | None
    offset: int | None
    in_window: bool
    setpoint: np.ndarray
    target: int | None = None
    distance: float | None = None


@dataclass(frozen=True)
class Detection:
    """What :func:`detect_equilibria` found (module docstring).

    Attributes
    ----------
    equilibria : tuple of Equilibrium
        In time order (with targets: the matched and saturated plateaus).
    unreached : tuple of Unreached
        The targets never reached, by target index (empty without targets).
    unmatched : tuple of Equilibrium
        Plateaus that match no target (empty without targets).
    pick_reports : tuple of PickReport
        One per explicit pick, in the order given.
    length, swivel, tau, incl : ndarray, shape (K, n), (K, n), (K, n), (K, 3), or None
        The value of each equilibrium (at the pick, or the window mean), in the stream's
        units; None for a sensor the stream lacks.
    mode : str
        ``"last"`` or ``"mean"``.
    thresholds : dict
        The thresholds used (the set-point band and match tolerance in the stream's unit).
    tension_unit : str
        The set-point's unit.
    source : str or None
    reason : str or None
        Why nothing was detected, when ``equilibria`` is empty.
    """

    equilibria: tuple
    unreached: tuple = ()
    unmatched: tuple = ()
    pick_reports: tuple = ()
    length: np.ndarray | None = None
    swivel: np.ndarray | None = None
    tau: np.ndarray | None = None
    incl: np.ndarray | None = None
    mode: str = "last"
    thresholds: dict = field(default_factory=dict)
    tension_unit: str = "N"
    source: str | None = None
    reason: str | None = None

    @property
    def picks(self) -> np.ndarray:
        """(K,) int: the pick of each equilibrium, 0-based into the stream."""
        return np.array([e.pick for e in self.equilibria], dtype=int)

    @property
    def settled(self) -> np.ndarray:
        """(K,) bool: which equilibria settled."""
        return np.array([e.settled for e in self.equilibria], dtype=bool)

    def lines(self) -> list[str]:
        """A human report, one line per finding."""
        u = self.tension_unit
        th = self.thresholds
        out = [f"{len(self.equilibria)} equilibria ({int(self.settled.sum())} settled), "
               f"{len(self.unreached)} targets unreached, {len(self.unmatched)} unmatched plateaus; mode {self.mode}",
               f"thresholds: band {_fmt(th.get('hold_tol'))} {u}, lengths {_fmt(th.get('length_rate', 0) * _MM)} mm/s, "
               f"swivels {_fmt(th.get('swivel_rate', 0) * _DEG)} deg/s, inclinometer {_fmt(th.get('incl_rate', 0) * _DEG)} deg/s, "
               f"settled window >= {_fmt(th.get('settle_min_s'))} s"]
        if self.reason:
            out.append(f"nothing detected: {self.reason}")
        for i, e in enumerate(self.equilibria):
            out.append(f"equilibrium {i}: {_eq_line(e, u)}")
        for r in self.unreached:
            sat = "" if r.saturated is None else f"; its saturated plateau is equilibrium {r.saturated}"
            out.append(f"target {r.target} never reached: closest at sample {r.closest}, short by {_fmt(r.distance)} {u} "
                       f"(per cable {_fmt(r.shortfall)}){sat}")
        for e in self.unmatched:
            out.append(f"unmatched plateau: {_eq_line(e, u)}")
        for p in self.pick_reports:
            where = ("outside every plateau" if p.equilibrium is None else
                     f"equilibrium {p.equilibrium}, {p.offset:+d} samples from its pick"
                     f"{', in its settled window' if p.in_window else ''}")
            tgt = "" if p.target is None else f", nearest target {p.target} at {_fmt(p.distance)} {u}"
            out.append(f"pick {p.index}: {where}; motion {_fmt_motion(p.motion)}{tgt}")
        return out

    def to_dict(self) -> dict:
        """The detection as JSON data (lists, numbers, strings, None)."""
        return _jsonable({
            "source": self.source, "mode": self.mode, "tension_unit": self.tension_unit, "reason": self.reason,
            "thresholds": self.thresholds, "picks": self.picks,
            "equilibria": [vars(e) for e in self.equilibria], "unreached": [vars(r) for r in self.unreached],
            "unmatched": [vars(e) for e in self.unmatched], "pick_reports": [vars(p) for p in self.pick_reports],
        })


def _jsonable(x):
    """``x`` with arrays, tuples and numpy scalars made JSON data."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x)
    return x


def _fmt(x) -> str:
    if x is None:
        return "-"
    if np.ndim(x):
        return "[" + ", ".join(f"{v:.4g}" for v in np.ravel(x)) + "]"
    return f"{float(x):.4g}"


def _fmt_motion(m: dict) -> str:
    units = {"length": "mm/s", "swivel": "deg/s", "incl": "deg/s"}
    return ", ".join(f"{k} {_fmt(v)} {units[k]}" for k, v in m.items() if v is not None) or "-"


def _eq_line(e: Equilibrium, unit: str) -> str:
    tgt = "" if e.target is None else f", {e.status} target {e.target} (distance {_fmt(e.distance)} {unit})"
    flag = "" if e.settled else " UNSETTLED (best window)"
    return (f"pick {e.pick}, plateau {e.plateau[0]}-{e.plateau[1]}, window {e.window[0]}-{e.window[1]} "
            f"({e.duration:.2f} s){flag}; motion {_fmt_motion(e.motion)}; set-point {_fmt(e.setpoint)} {unit}{tgt}")


# --------------------------------------------------------------------------- detection


def _motion_at(rates: Rates, k: int) -> dict:
    """The motion at sample k in mm/s and deg/s (None for a missing sensor)."""
    scale = {"length": _MM, "swivel": _DEG, "incl": _DEG}
    return {name: (None if r is None else float(r[k] * scale[name]))
            for name, r in (("length", rates.length), ("swivel", rates.swivel), ("incl", rates.incl))}


def _normalized_motion(rates: Rates, tols: dict) -> np.ndarray:
    """(N,) the motion in multiples of the thresholds, largest over the sensors."""
    chans = rates.channels()
    return np.max([chans[k] / tols[k] for k in chans], axis=0)


def _settle(q: np.ndarray, a: int, b: int, min_w: int) -> tuple[int, int, bool]:
    """The settled window [start, stop) of plateau [a, b) from the normalized motion q.

    The last run of samples with q <= 1 lasting min_w samples or more; else the min_w
    stretch whose largest q is least (the latest of equals), flagged unsettled.
    """
    ok = np.concatenate([[False], q[a:b] <= 1.0, [False]])
    edges = np.flatnonzero(ok[1:] != ok[:-1])
    runs = [(a + int(s), a + int(e)) for s, e in zip(edges[::2], edges[1::2]) if e - s >= min_w]
    if runs:
        return runs[-1][0], runs[-1][1], True
    w = min(min_w, b - a)
    worst = np.array([q[s:s + w].max() for s in range(a, b - w + 1)])
    s = a + int(len(worst) - 1 - np.argmin(worst[::-1]))
    return s, s + w, False


def _values(stream: SampleStream, windows, picks, mode: str) -> dict:
    """The sensors' values per equilibrium: at the picks or the windows' means."""
    out = {}
    for name in ("length", "swivel", "tau", "incl"):
        a = getattr(stream, name)
        if a is None or not len(picks):
            out[name] = None if a is None else np.empty((0, a.shape[1]))
        elif mode == "last":
            out[name] = a[np.asarray(picks, dtype=int)].copy()
        else:
            out[name] = np.array([a[s:e].mean(axis=0) for s, e in windows])
    return out


def _distance(sp: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(..., K) the largest difference over the cables between set-points (..., n) and targets (K, n)."""
    return np.abs(sp[..., None, :] - targets).max(axis=-1)


def _monotone_matches(d: np.ndarray, tol: float) -> dict[int, int]:
    """{plateau: target}: the most plateaus matched within tol to targets in visiting order.

    A longest-common-subsequence alignment of the plateaus (rows of d, (P, K)) and the
    targets (columns), so that a target repeated in the sequence is matched by its own
    visit; among alignments with as many matches, the least total distance.
    """
    P, K = d.shape
    best = np.zeros((P + 1, K + 1, 2))  # (matches, -distance) of the prefixes
    for p in range(P - 1, -1, -1):
        for j in range(K - 1, -1, -1):
            opts = [tuple(best[p + 1, j]), tuple(best[p, j + 1])]
            if d[p, j] <= tol:
                opts.append((best[p + 1, j + 1, 0] + 1, best[p + 1, j + 1, 1] - d[p, j]))
            best[p, j] = max(opts)
    out, p, j = {}, 0, 0
    while p < P and j < K:
        if d[p, j] <= tol and tuple(best[p, j]) == (best[p + 1, j + 1, 0] + 1, best[p + 1, j + 1, 1] - d[p, j]):
            out[p] = j
            p, j = p + 1, j + 1
        elif tuple(best[p, j]) == tuple(best[p + 1, j]):
            p += 1
        else:
            j += 1
    return out


def _assign(held: list[np.ndarray], first: np.ndarray, targets: np.ndarray, tol: float) -> list[tuple]:
    """(target, distance, status) per plateau (module docstring, item 4)."""
    K = targets.shape[0]
    d = np.array([_distance(h, targets) for h in held]).reshape(len(held), K)
    matched = _monotone_matches(d, tol)
    out = [(j, float(d[p, j]), "matched") if (j := matched.get(p)) is not None else None for p in range(len(held))]
    taken = set(matched.values())
    for p, o in enumerate(out):
        if o is not None:
            continue
        before = [matched[q] for q in matched if q < p]
        after = [matched[q] for q in matched if q > p]
        lo, hi = (max(before) if before else -1), (min(after) if after else K)
        cands = [j for j in range(lo + 1, hi) if j not in taken]
        prev = held[p - 1] if p else first
        if cands:
            j = min(cands, key=lambda c: d[p, c])
            if d[p, j] < 0.5 * float(np.abs(prev - targets[j]).max()):
                out[p] = (j, float(d[p, j]), "saturated")
                taken.add(j)
                continue
        j = int(np.argmin(d[p]))
        out[p] = (j, float(d[p, j]), "unmatched")
    return out


def _check_args(stream, targets, picks, mode, thresholds) -> tuple:
    """Validated targets (K, n) or None and picks (P,) int; ValueError / TypeError otherwise."""
    if not isinstance(stream, SampleStream):
        raise TypeError(f"stream must be a SampleStream, got {type(stream).__name__}")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    for name, v in thresholds.items():
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    if targets is not None:
        targets = np.array(targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != stream.n or not np.isfinite(targets).all():
            raise ValueError(f"targets must be finite with shape (K, {stream.n}), got shape {targets.shape}")
    p = np.asarray([] if picks is None else picks)
    if p.ndim != 1 or (p.size and not np.issubdtype(p.dtype, np.integer)):
        raise ValueError("picks must be a 1-D sequence of 0-based integer sample indices")
    if p.size and (p.min() < 0 or p.max() >= stream.N):
        raise ValueError(f"picks must lie in 0..{stream.N - 1} (0-based), got {int(p.min())}..{int(p.max())}")
    return targets, p.astype(int)


def detect_equilibria(stream: SampleStream, *, targets=None, picks=None, mode: str = "last",
                      hold_tol: float | None = None, min_hold_s: float = MIN_HOLD_S,
                      length_rate: float = LENGTH_RATE_TOL, swivel_rate: float = SWIVEL_RATE_TOL,
                      incl_rate: float = INCL_RATE_TOL, rate_window_s: float = RATE_WINDOW_S,
                      settle_min_s: float = SETTLE_MIN_S, match_tol: float | None = None) -> Detection:
    """Find the settled equilibria of a continuous stream (module docstring).

    Parameters
    ----------
    stream : SampleStream
        N samples, any set-point unit.
    targets : array, shape (K, n), optional
        The configurations' set-points in visiting order, in the stream's unit.
    picks : sequence of int, optional
        Explicit picks, 0-based sample indices, to report against the detection.
    mode : {"last", "mean"}
        The value of an equilibrium: its window's last sample or its window's mean.
    hold_tol : float, optional
        The plateau band in the stream's unit (default :data:`HOLD_REL` times the span).
    min_hold_s : float
        The shortest plateau, s.
    length_rate, swivel_rate, incl_rate : float
        The settled thresholds, m/s, rad/s, rad/s.
    rate_window_s : float
        The window of the rate estimates, s.
    settle_min_s : float
        The shortest settled window, s.
    match_tol : float, optional
        The target match tolerance in the stream's unit (default :data:`MATCH_REL` times
        the span).

    Returns
    -------
    Detection
        Empty, with a ``reason``, when the stream is shorter than one plateau, its
        set-point never changes (nothing tells one plateau from another, nor sets a
        relative band) or no plateau holds.

    Raises
    ------
    TypeError, ValueError
        A stream that is not a SampleStream; a bad mode, threshold, targets or picks.
    """
    given = dict(hold_tol=hold_tol, min_hold_s=min_hold_s, length_rate=length_rate, swivel_rate=swivel_rate,
                 incl_rate=incl_rate, rate_window_s=rate_window_s, settle_min_s=settle_min_s, match_tol=match_tol)
    targets, picks = _check_args(stream, targets, picks, mode, given)
    dt = float(np.median(np.diff(stream.t))) if stream.N > 1 else float("nan")
    span = float((stream.setpoint.max(axis=0) - stream.setpoint.min(axis=0)).max())
    th = dict(given, hold_tol=HOLD_REL * span if hold_tol is None else hold_tol,
              match_tol=MATCH_REL * span if match_tol is None else match_tol, span=span, dt=dt)
    rates = motion_rates(stream, rate_window_s)
    base = dict(mode=mode, thresholds=th, tension_unit=stream.tension_unit, source=stream.source)
    min_hold = max(2, int(round(min_hold_s / dt))) if stream.N > 1 else 2
    reason = None
    if stream.N < min_hold:
        reason = f"the stream has {stream.N} samples, fewer than one plateau ({min_hold} samples = {min_hold_s} s)"
    elif span == 0 and hold_tol is None:
        reason = "the set-point never changes: no plateau can be told from another (give hold_tol to force one)"
    plateaus = [] if reason else find_plateaus(stream.setpoint, th["hold_tol"], min_hold)
    if not reason and not plateaus:
        reason = f"no plateau: the set-point never holds within {th['hold_tol']:.4g} {stream.tension_unit} for {min_hold_s} s"
    eqs = _equilibria(stream, rates, plateaus, th, mode)
    unreached, unmatched = (), ()
    if targets is not None:
        eqs, unreached, unmatched = _with_targets(stream, eqs, targets, th["match_tol"])
    values = _values(stream, [e.window for e in eqs], [e.pick for e in eqs], mode)
    reports = tuple(_pick_report(stream, rates, int(k), eqs, targets) for k in picks)
    return Detection(equilibria=tuple(eqs), unreached=unreached, unmatched=unmatched, pick_reports=reports,
                     reason=reason, **values, **base)


def _equilibria(stream, rates: Rates, plateaus, th: dict, mode: str) -> list[Equilibrium]:
    """One Equilibrium per plateau, with its settled (or best) window and pick."""
    if not plateaus:
        return []
    tols = {"length": th["length_rate"], "swivel": th["swivel_rate"], "incl": th["incl_rate"]}
    q = _normalized_motion(rates, tols)
    min_w = max(1, int(round(th["settle_min_s"] / th["dt"])))
    out = []
    for a, b in plateaus:
        held = np.median(stream.setpoint[a:b], axis=0)
        core = np.flatnonzero((np.abs(stream.setpoint[a:b] - held) <= CORE_REL * th["hold_tol"]).all(axis=1))
        ca, cb = (a + int(core[0]), a + int(core[-1]) + 1) if core.size else (a, b)
        s, e, ok = _settle(q, ca, cb, min_w)
        pick = e - 1 if mode == "last" else (s + e - 1) // 2
        dur = float(stream.t[e - 1] - stream.t[s]) + th["dt"]
        out.append(Equilibrium(plateau=(a, b), window=(s, e), duration=dur, pick=pick, settled=ok,
                               motion=_motion_at(rates, pick), setpoint=held))
    return out


def _with_targets(stream, eqs: list, targets: np.ndarray, tol: float) -> tuple:
    """The equilibria with their targets, the unreached targets and the unmatched plateaus."""
    assigned = _assign([e.setpoint for e in eqs], stream.setpoint[0], targets, tol)
    kept, unmatched = [], []
    for e, (j, d, status) in zip(eqs, assigned):
        e2 = Equilibrium(**{**vars(e), "target": j, "distance": d, "status": status})
        (unmatched if status == "unmatched" else kept).append(e2)
    reached = {e.target for e in kept if e.status == "matched"}
    dist = _distance(stream.setpoint, targets)  # (N, K)
    unreached = []
    for j in range(targets.shape[0]):
        if j in reached:
            continue
        # where the set-point came closest, between the visits of the targets before and after
        lo = max((e.plateau[1] for e in kept if e.status == "matched" and e.target < j), default=0)
        hi = min((e.plateau[0] for e in kept if e.status == "matched" and e.target > j), default=stream.N)
        lo, hi = (lo, hi) if lo < hi else (0, stream.N)
        k = lo + int(np.argmin(dist[lo:hi, j]))
        sat = next((i for i, e in enumerate(kept) if e.target == j and e.status == "saturated"), None)
        unreached.append(Unreached(target=j, closest=k, distance=float(dist[k, j]),
                                   shortfall=targets[j] - stream.setpoint[k], saturated=sat))
    return kept, tuple(unreached), tuple(unmatched)


def _pick_report(stream, rates: Rates, k: int, eqs: list, targets) -> PickReport:
    """The report of one explicit pick k."""
    i = next((i for i, e in enumerate(eqs) if e.plateau[0] <= k < e.plateau[1]), None)
    e = None if i is None else eqs[i]
    j = d = None
    if targets is not None:
        dd = _distance(stream.setpoint[k], targets)
        j = e.target if e is not None and e.target is not None else int(np.argmin(dd))
        d = float(dd[j])
    return PickReport(index=k, motion=_motion_at(rates, k), equilibrium=i, offset=None if e is None else k - e.pick,
                      in_window=e is not None and e.window[0] <= k < e.window[1],
                      setpoint=stream.setpoint[k].copy(), target=j, distance=d)

r"""Continuous controller logs, simulated: ramps between set-points, a settling platform, sensors at a steady rate.

:func:`simulate_stream` turns a sequence of K equilibria (their poses and the set-points
that hold them, e.g. the ``poses`` and
``T`` of an :class:`~cdprlib.acquisition.Acquisition` from :func:`cdprlib.acquisition.simulate_acquisition`)
into the continuous stream a controller like the IRMA lab's 2025 one would log
(:class:`cdprlib.io.stream.SampleStream`), with the truth needed to test the equilibrium
detector (:mod:`cdprlib.io.detect`). :func:`replay` does the same for a per-equilibrium
measurement log (:class:`cdprlib.io.logs.MeasurementLog`), without a robot: its set-points
and its increments move from set to set.

The time line: configuration 0 is held for ``hold_s`` (the platform at rest in it); then,
for each configuration j = 1..K-1, the set-point of every cable ramps from the previous
held value to the next one along a cosine, c(u) = (1 - cos(pi u)) / 2 over ``ramp_s``, and
holds it for ``hold_s``. The platform's pose follows the same cosine towards the next
equilibrium pose through a first-order lag of time constant ``settle_tau`` (s) plus, from
the end of each ramp, an optional damped swing: ``oscillation = (amplitude, period,
damping)`` adds amplitude * (P_j - P_{j-1}) * exp(-s / damping) * sin(2 pi s / period), s
the time since the ramp ended. Consecutive steps superpose. The pose between equilibria is
a kinematic interpolation, not a solution of the dynamics: what matters to the detector is
that the platform moves while the set-point moves and settles, at a stated pace, after.

Two kinds of faulty configuration, as the real logs have them:

* ``unsettled`` (indices j >= 1): the hold of j is cut to ``cut_s``, so that the platform
  has not settled when the set-point moves on;
* ``saturated`` (indices j >= 1): the set-point stops short, at the fraction ``reach`` of
  the way from the previous held value to the target, and holds there; the platform is
  brought to the same fraction of the way between the poses. That pose is the truth's,
  but it is not an equilibrium of the model for the held set-point.

The sensors: lengths and swivel angles (unwrapped) from
:func:`cdprlib.kinematics.inverse_kinematics` of the moving pose, optionally quantized
(``quantization = (q_l, q_sigma)``, m and rad, with a random phase per encoder); load cells
= the set-point + Gaussian noise ``tau_noise`` + ``tau_offset``; inclinometer = the pose's
angles + Gaussian noise ``incl_noise`` + ``incl_offset``, its yaw drifting at ``yaw_drift``
rad/s. All draws from ``numpy.random.SeedSequence(seed)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from .acquisition import unwrapped_sigma
from .io.logs import MeasurementLog
from .io.stream import SampleStream
from .kinematics import inverse_kinematics

__all__ = ["StreamTruth", "simulate_stream", "replay", "cosine_ramp", "SETTLED_TOL"]

#: The truth's settled test: a held configuration's samples whose pose is within 1 mm and
#: 1 mrad of its equilibrium (the largest component).
SETTLED_TOL = 1e-3
#: The substeps per sample of the first-order lag's integration.
_SUBSTEPS = 10
#: The gap between the homing stream and the experiment, s.
_HOMING_GAP_S = 30.0


@dataclass(frozen=True)
class StreamTruth:
    """What a simulated stream is made of.

    Attributes
    ----------
    poses : ndarray, shape (K, 6)
        The pose held in each configuration (the equilibria; for a saturated one, the
        interpolated pose), m and rad.
    setpoints : ndarray, shape (K, n)
        The set-point held in each configuration (short of the target when saturated).
    targets : ndarray, shape (K, n)
        The configurations' set-points as given.
    holds : ndarray, shape (K, 2), int
        The samples [start, stop) of each configuration's hold (the set-point exactly at
        its held value).
    settled : ndarray, shape (N,), bool
        The samples of a hold within ``settle_tol`` of its pose (every component).
    pose : ndarray, shape (N, 6) or None
        The platform's pose at each sample (None for a replay).
    unsettled, saturated : tuple of int
        The configurations whose hold was cut short, and those that saturated.
    """

    poses: np.ndarray | None
    setpoints: np.ndarray
    targets: np.ndarray
    holds: np.ndarray
    settled: np.ndarray
    pose: np.ndarray | None
    unsettled: tuple = ()
    saturated: tuple = ()

    @property
    def reached(self) -> np.ndarray:
        """(K,) bool: the configurations whose target was held (not saturated)."""
        r = np.ones(self.targets.shape[0], dtype=bool)
        r[list(self.saturated)] = False
        return r

    def settled_ranges(self) -> list[tuple[int, int] | None]:
        """Per configuration, the [start, stop) of its settled samples (the hold's last run), or None."""
        out = []
        for a, b in self.holds:
            idx = np.flatnonzero(self.settled[a:b])
            out.append(None if idx.size == 0 else (int(a + idx[0]), int(a + idx[-1] + 1)))
        return out


def cosine_ramp(u) -> np.ndarray:
    """The ramp profile c(u) = (1 - cos(pi u)) / 2 for u clipped to [0, 1]: 0 to 1 with zero slope at both ends."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * u))


def _timeline(K: int, ramp_s: float, hold_s: float, cut: set, cut_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(ramp starts (K,), ramp ends = hold starts (K,), end time) of K configurations."""
    starts, ends, now = np.zeros(K), np.zeros(K), 0.0
    for j in range(K):
        starts[j] = now
        now += 0.0 if j == 0 else ramp_s
        ends[j] = now
        now += cut_s if j in cut else hold_s
    return starts, ends, now


def _goal(t: np.ndarray, starts: np.ndarray, ends: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(len(t), m) the held values Q (K, m) joined by cosine ramps over [starts_j, ends_j)."""
    j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    width = np.where(ends[j] > starts[j], ends[j] - starts[j], 1.0)
    c = np.where(ends[j] > starts[j], cosine_ramp((t - starts[j]) / width), 1.0)
    prev = Q[np.maximum(j - 1, 0)]
    return prev + (Q[j] - prev) * c[:, None]


def _response(t: np.ndarray, starts, ends, Q: np.ndarray, settle_tau: float, oscillation) -> np.ndarray:
    """(len(t), m) the platform's response to the ramps of Q: first-order lag plus damped swings."""
    dt = (t[1] - t[0]) / _SUBSTEPS if t.size > 1 else 1.0
    fine = t[0] + dt * np.arange((t.size - 1) * _SUBSTEPS + 1)
    g = _goal(fine, starts, ends, Q)
    if settle_tau > 0:
        a = float(np.exp(-dt / settle_tau))
        y, _ = lfilter([1.0 - a], [1.0, -a], g, axis=0, zi=a * g[:1])
        g = y
    y = g[::_SUBSTEPS].copy()
    if oscillation is not None:
        amp, period, damping = (float(v) for v in oscillation)
        for j in range(1, len(starts)):
            s = t - ends[j]
            on = s >= 0
            y[on] += amp * (Q[j] - Q[j - 1]) * (np.exp(-s[on] / damping) * np.sin(2 * np.pi * s[on] / period))[:, None]
    return y


def _held(values: np.ndarray, saturated: set, reach: float) -> np.ndarray:
    """The held values (K, m): the targets, those of saturated configurations cut to ``reach`` of the way."""
    held = np.array(values, dtype=float)
    for j in sorted(saturated):
        held[j] = held[j - 1] + reach * (values[j] - held[j - 1])
    return held


def _check(K: int, unsettled, saturated, rate, ramp_s, hold_s, cut_s, reach) -> tuple[set, set]:
    """Validated index sets; ValueError otherwise."""
    for name, v in (("rate", rate), ("ramp_s", ramp_s), ("hold_s", hold_s), ("cut_s", cut_s)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    if not 0 < reach < 1:
        raise ValueError(f"reach must lie in (0, 1), got {reach!r}")
    sets = []
    for name, idx in (("unsettled", unsettled), ("saturated", saturated)):
        s = {int(i) for i in idx}
        if any(not 1 <= i < K for i in s):
            raise ValueError(f"{name} indices must lie in 1..{K - 1} (configuration 0 is the start), got {sorted(s)}")
        sets.append(s)
    return sets[0], sets[1]


def _quantize(x: np.ndarray, q: float | None, rng: np.random.Generator) -> np.ndarray:
    """x (N, n) as encoders of resolution q read it (random phase per column); x itself for q None or 0."""
    if not q:
        return x
    phase = rng.uniform(0.0, q, size=x.shape[1])
    return np.floor((x + phase) / q) * q


def _sensors(robot, pose: np.ndarray, setpoint: np.ndarray, t: np.ndarray, rngs, opts: dict) -> dict:
    """The stream's arrays at the poses (N, 6): lengths, swivels, load cells, inclinometer."""
    kin = inverse_kinematics(robot, pose)
    q_l, q_s = opts["quantization"] if opts["quantization"] is not None else (None, None)
    length = _quantize(np.array(kin.l), q_l, rngs[0])
    swivel = _quantize(unwrapped_sigma(kin.sigma), q_s, rngs[1])
    n = setpoint.shape[1]
    tau = setpoint + rngs[2].normal(0.0, opts["tau_noise"], size=setpoint.shape) if opts["tau_noise"] else setpoint.copy()
    tau = tau + (np.zeros(n) if opts["tau_offset"] is None else np.asarray(opts["tau_offset"], dtype=float))
    incl = pose[:, 3:6] + (rngs[3].normal(0.0, opts["incl_noise"], size=(t.size, 3)) if opts["incl_noise"] else 0.0)
    incl = incl + (np.zeros(3) if opts["incl_offset"] is None else np.asarray(opts["incl_offset"], dtype=float))
    incl[:, 2] += opts["yaw_drift"] * t
    return dict(length=length, swivel=swivel, tau=tau, incl=incl)


def simulate_stream(robot, poses, setpoints, *, rate: float = 10.0, ramp_s: float = 4.0, hold_s: float = 4.0,
                    settle_tau: float = 0.3, oscillation=None, quantization=None, tau_noise: float = 0.0,
                    tau_offset=None, incl_noise: float = 0.0, incl_offset=None, yaw_drift: float = 0.0,
                    homing=None, unsettled=(), saturated=(), cut_s: float = 1.5, reach: float = 0.6,
                    settle_tol: float = SETTLED_TOL, seed=0):
    """A continuous stream through K equilibria (module docstring).

    Parameters
    ----------
    robot : Robot
    poses : array, shape (K, 6)
        The equilibrium poses, in visiting order (row 0: the start), m and rad.
    setpoints : array, shape (K, n)
        The set-points that hold them, N.
    rate : float
        Samples per second.
    ramp_s, hold_s : float
        The duration of each ramp and of each hold, s.
    settle_tau : float
        The time constant of the platform's first-order lag, s (0: none).
    oscillation : (float, float, float), optional
        (amplitude as a fraction of the step, period s, damping time s) of the swing after
        each ramp.
    quantization : (float, float), optional
        The resolution of the winch encoders (m) and of the swivel encoders (rad); either
        may be None.
    tau_noise, tau_offset : float, array (n,)
        The load cells' noise standard deviation and offsets, N.
    incl_noise, incl_offset : float, array (3,)
        The inclinometer's noise standard deviation and offsets (roll, pitch, yaw), rad.
    yaw_drift : float
        The drift of the inclinometer's yaw, rad/s.
    homing : (array (6,), float), optional
        A homing part: the platform at rest at this pose for this duration (s), under the
        start's set-point, logged as a stream of its own before a 30 s gap.
    unsettled, saturated : sequences of int
        The configurations (1..K-1) whose hold is cut to ``cut_s`` and those whose
        set-point stops at ``reach`` of the way to its target.
    cut_s, reach : float
    settle_tol : float
        The truth's settled test (:data:`SETTLED_TOL`).
    seed : int or None

    Returns
    -------
    (SampleStream, SampleStream or None, StreamTruth)
        The experiment, the homing part, the truth.
    """
    poses = np.asarray(poses, dtype=float)
    targets = np.asarray(setpoints, dtype=float)
    K = poses.shape[0]
    if poses.ndim != 2 or poses.shape[1] != 6 or targets.shape != (K, robot.n) or K < 2:
        raise ValueError(f"poses must have shape (K, 6) and setpoints (K, {robot.n}) with K >= 2, "
                         f"got {poses.shape} and {targets.shape}")
    cut, sat = _check(K, unsettled, saturated, rate, ramp_s, hold_s, cut_s, reach)
    starts, ends, end = _timeline(K, ramp_s, hold_s, cut, cut_s)
    t = np.arange(int(np.floor(end * rate))) / rate
    Q, held = _held(poses, sat, reach), _held(targets, sat, reach)
    pose = _response(t, starts, ends, Q, settle_tau, oscillation)
    sp = _goal(t, starts, ends, held)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
    opts = dict(quantization=quantization, tau_noise=tau_noise, tau_offset=tau_offset, incl_noise=incl_noise,
                incl_offset=incl_offset, yaw_drift=yaw_drift)
    exp = SampleStream(t=t, setpoint=sp, **_sensors(robot, pose, sp, t, rngs, opts), source="simulated stream")
    holds = _holds(t, ends, starts[1:], end)
    settled = np.zeros(t.size, dtype=bool)
    for j, (a, b) in enumerate(holds):
        settled[a:b] = (np.abs(pose[a:b] - Q[j]) <= settle_tol).all(axis=1)
    home = None
    if homing is not None:
        hp, dur = np.asarray(homing[0], dtype=float), float(homing[1])
        th = -_HOMING_GAP_S - dur + np.arange(int(np.floor(dur * rate))) / rate
        hpose, hsp = np.repeat(hp[None], th.size, axis=0), np.repeat(targets[:1], th.size, axis=0)
        home = SampleStream(t=th, setpoint=hsp, **_sensors(robot, hpose, hsp, th - th[0], rngs, opts),
                            source="simulated homing")
    truth = StreamTruth(poses=Q, setpoints=held, targets=targets, holds=holds, settled=settled, pose=pose,
                        unsettled=tuple(sorted(cut)), saturated=tuple(sorted(sat)))
    return exp, home, truth


def _holds(t: np.ndarray, ends: np.ndarray, next_starts: np.ndarray, end: float) -> np.ndarray:
    """(K, 2) the samples [start, stop) of each hold: from its ramp's end to the next ramp's start, both included."""
    stops = np.append(next_starts, end)
    eps = 1e-9
    out = np.stack([np.searchsorted(t, ends - eps), np.searchsorted(t, stops + eps)], axis=1).astype(int)
    out[-1, 1] = t.size
    return out


def replay(log: MeasurementLog, *, rate: float = 10.0, ramp_s: float = 4.0, hold_s: float = 4.0,
           settle_tau: float = 0.3, oscillation=None):
    """A per-equilibrium measurement log as a continuous stream, with ramps and settling between its sets.

    A stream cannot show two equilibria under one held set-point, so consecutive sets with
    the same set-point (the start logged twice, say) become one hold: the replay's
    configurations are the first set of each such run, in order.

    Parameters
    ----------
    log : MeasurementLog
        lam + 1 sets; its set-points in any ``tension_unit`` (kept).
    rate, ramp_s, hold_s, settle_tau, oscillation
        As for :func:`simulate_stream`; the lag and swing act on the increments.

    Returns
    -------
    (SampleStream, ndarray (K,) int, ndarray (K, 2) int)
        The stream (lengths = dl, swivels = dsigma: zero at the start), the log's set
        index k of each configuration, and each configuration's hold [start, stop).
    """
    T = np.asarray(log.T, dtype=float)
    keep = np.flatnonzero(np.concatenate([[True], (np.diff(T, axis=0) != 0).any(axis=1)]))
    if keep.size < 2:
        raise ValueError("the log's set-point never changes: a stream of it has no ramp to tell its sets apart")
    parts = [a for a in (log.dl, log.dsigma) if a is not None]
    X = np.concatenate([np.asarray(a, dtype=float)[keep] for a in parts], axis=1)
    K, n = keep.size, T.shape[1]
    _check(K, (), (), rate, ramp_s, hold_s, 1.0, 0.5)
    starts, ends, end = _timeline(K, ramp_s, hold_s, set(), 1.0)
    t = np.arange(int(np.floor(end * rate))) / rate
    y = _response(t, starts, ends, X, settle_tau, oscillation)
    sp = _goal(t, starts, ends, T[keep])
    length = y[:, :n] if log.dl is not None else None
    swivel = (y[:, -n:] if log.dsigma is not None else None)
    stream = SampleStream(t=t, setpoint=sp, length=length, swivel=swivel, source=f"replay of {log.source or 'a log'}",
                          tension_unit=log.tension_unit)
    return stream, keep, _holds(t, ends, starts[1:], end)

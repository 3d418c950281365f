r"""Does the log's labelling of the cables fit best? The wiring check (``cdpr check-log``).

A log whose cable columns are in another order than the robot file's (the drives wired or
numbered differently), or whose encoder counts one way where the model counts the other,
is still fitted by Eq. (21), often to a low cost: the calibration alone cannot tell. The
check refits the log relabelled:

* with the cables permuted (each cable's T_i, dl_i and dsigma_i columns moved together:
  the log's cable j is the robot's cable ``perm[j]``), every permutation but the identity;
* with each swivel encoder's sign flipped (dsigma_i -> -dsigma_i), and each winch
  encoder's (dl_i -> -dl_i), one at a time.

Each refit is :func:`cdprlib.calibration.calibrate` with the options given (the same guess,
weights and noise, so that the costs compare: the same rows, weighted alike), without the
evidence, and with at most :data:`REFIT_NFEV` residual evaluations: a wrong labelling's
solve often crawls for thousands of steps, and the cost of any iterate already bounds what
the labelling can reach. A labelling that fits better than the log's is reported as the likely wiring;
one whose cost comes within :data:`AMBIGUITY_FACTOR` of the log's is an ambiguity (check
``ambiguous_cable_order``): the data barely tell the two apart, as on a robot whose
pulleys are symmetric, where a relabelling is a turn of the whole robot (a 4-cable robot
on a square: the cyclic order raised the cost 2-4 % and moved p0 by 17-39 cm).

The cost grows with the number of labellings: n! - 1 + 2n refits (11 for 3 cables, 31 for 4,
129 for 5), each a calibration (tens of milliseconds from Eq. 29, a search's time without
tensions in newtons).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..io.logs import MeasurementLog
from ..progress import progress_bar
from ..rotation import rotation_distance
from .calibrate import calibrate

__all__ = ["AMBIGUITY_FACTOR", "REFIT_NFEV", "Labelling", "WiringCheck", "relabelled", "labellings", "wiring_check"]

#: Another labelling whose cost is below this factor times the log's own is ambiguous.
AMBIGUITY_FACTOR = 2.0
#: Residual evaluations allowed to the solve of each relabelled log.
REFIT_NFEV = 300


@dataclass(frozen=True)
class Labelling:
    """One labelling of the log's cables and its refit.

    perm : (n,) the robot's cable of each log column j (0-based); flip_length, flip_swivel :
    (n,) bool, the encoders whose sign is flipped; label : the labelling in words; success :
    the refit converged; cost : 0.5 ||G||^2 at its last iterate (an upper bound of the
    labelling's minimum when it did not converge; inf when the solve could not start);
    p0 : (6,) its start pose (NaN without an answer); shift_m, shift_rad : the distance of p0
    from the log's own (m; geodesic, rad).
    """

    perm: tuple
    flip_length: tuple
    flip_swivel: tuple
    label: str
    success: bool
    cost: float
    p0: np.ndarray
    shift_m: float = math.nan
    shift_rad: float = math.nan

    def to_json(self) -> dict:
        def num(v):
            return float(v) if math.isfinite(float(v)) else None
        return {"label": self.label, "perm": [int(i) + 1 for i in self.perm],
                "flip_length": [i + 1 for i, f in enumerate(self.flip_length) if f],
                "flip_swivel": [i + 1 for i, f in enumerate(self.flip_swivel) if f],
                "success": bool(self.success), "cost": num(self.cost),
                "p0": [num(v) for v in self.p0] if self.success else None,
                "shift_m": num(self.shift_m), "shift_rad": num(self.shift_rad)}


@dataclass(frozen=True)
class WiringCheck:
    """What :func:`wiring_check` found: ``as_logged`` (the log's own labelling), ``others`` (the
    relabellings, lowest cost first), ``better`` (those that fit better than the log's),
    ``ambiguous`` (those within ``factor`` of its cost, not better), ``factor``."""

    as_logged: Labelling
    others: list
    better: list
    ambiguous: list
    factor: float

    @property
    def checks_failed(self) -> list[str]:
        """``wiring`` (another labelling fits better), ``ambiguous_cable_order``, ``not_converged``
        (the log's own labelling has no answer)."""
        failed = [] if self.as_logged.success else ["not_converged"]
        if self.better:
            failed.append("wiring")
        if self.ambiguous:
            failed.append("ambiguous_cable_order")
        return failed

    def to_json(self) -> dict:
        return {"as_logged": self.as_logged.to_json(), "others": [o.to_json() for o in self.others],
                "better": [o.label for o in self.better], "ambiguous": [o.label for o in self.ambiguous],
                "factor": float(self.factor), "checks_failed": self.checks_failed}


def relabelled(log: MeasurementLog, perm, flip_length=None, flip_swivel=None) -> MeasurementLog:
    """``log`` with the log's cable j moved to the robot's cable ``perm[j]`` (its T, dl and dsigma
    columns together, and its load cell's tau) and the flagged encoders' increments negated (indices of the
    robot's cables after the move). The accelerometer and inclinometer columns stay."""
    n = log.n
    perm = np.asarray(perm, int)
    if sorted(perm.tolist()) != list(range(n)):
        raise ValueError(f"perm must be a permutation of 0..{n - 1}, got {perm.tolist()}")
    inv = np.argsort(perm)  # column of the new cable i = the log's column inv[i]
    fl = np.ones(n) if flip_length is None else np.where(np.asarray(flip_length, bool), -1.0, 1.0)
    fs = np.ones(n) if flip_swivel is None else np.where(np.asarray(flip_swivel, bool), -1.0, 1.0)

    def move(a, sign=None):
        if a is None:
            return None
        b = np.asarray(a)[:, inv]
        return b if sign is None else b * sign
    return MeasurementLog(T=move(log.T), dl=move(log.dl, fl), dsigma=move(log.dsigma, fs), source=log.source,
                          tension_unit=log.tension_unit, acc=None if log.acc is None else np.array(log.acc),
                          incl=None if log.incl is None else np.array(log.incl), tau=move(log.tau))


def labellings(n: int, length: bool = True, swivel: bool = True):
    """The labellings the check tries, after the identity: (perm, flip_length, flip_swivel, label)."""
    none = (False,) * n
    for perm in itertools.permutations(range(n)):
        if perm != tuple(range(n)):
            yield perm, none, none, "log cables 1..n are robot cables " + " ".join(str(i + 1) for i in perm)
    for kind, present in (("swivel", swivel), ("length", length)):
        if present:
            for i in range(n):
                flip = tuple(j == i for j in range(n))
                yield (tuple(range(n)), flip if kind == "length" else none, flip if kind == "swivel" else none,
                       f"{kind} encoder {i + 1} sign flipped")


def _refit(robot, log, perm, fl, fs, label, calibrate_kwargs) -> Labelling:
    try:
        res = calibrate(robot, relabelled(log, perm, fl, fs), diagnostics=False, **calibrate_kwargs)
    except ValueError:  # e.g. the guess of Eq. (29) fails for the relabelled set-points
        res = None
    ok = res is not None and bool(res.answered)
    cost = float(res.cost) if res is not None and math.isfinite(res.cost) else math.inf
    return Labelling(perm=tuple(perm), flip_length=tuple(fl), flip_swivel=tuple(fs), label=label, success=ok,
                     cost=cost, p0=np.array(res.p0) if ok else np.full(6, np.nan))


def wiring_check(robot, log: MeasurementLog, *, factor: float = AMBIGUITY_FACTOR, progress: bool = False,
                 **calibrate_kwargs) -> WiringCheck:
    """Refit ``log`` under every labelling of :func:`labellings` and compare the costs (module docstring).

    ``calibrate_kwargs`` go to every :func:`cdprlib.calibration.calibrate` (guess, noise,
    weights, sensors, ...). ``factor`` > 1: :data:`AMBIGUITY_FACTOR`. ``progress``: a bar on
    stderr over the refits.
    """
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 1):
        raise ValueError(f"factor must be a finite number > 1, got {factor!r}")
    n = log.n
    ident, none = tuple(range(n)), (False,) * n
    own = _refit(robot, log, ident, none, none, "as logged", calibrate_kwargs)
    cases = list(labellings(n, length=log.dl is not None, swivel=log.dsigma is not None))
    others = []
    bar = progress_bar(progress, "wiring check", "labelling", total=len(cases))
    try:
        for perm, fl, fs, label in cases:
            lab = _refit(robot, log, perm, fl, fs, label, {"max_nfev": REFIT_NFEV, **calibrate_kwargs})
            if lab.success and own.success:
                lab = dataclasses.replace(lab, shift_m=float(np.linalg.norm(lab.p0[:3] - own.p0[:3])),
                                          shift_rad=float(rotation_distance(lab.p0[3:], own.p0[3:])))
            others.append(lab)
            bar.update(1)
    finally:
        bar.close()
    others.sort(key=lambda o: o.cost)
    better = [o for o in others if o.cost < own.cost]  # an iterate's cost is reached: it fits better
    ambiguous = [o for o in others if own.success and own.cost <= o.cost < factor * own.cost]
    return WiringCheck(as_logged=own, others=others, better=better, ambiguous=ambiguous, factor=float(factor))

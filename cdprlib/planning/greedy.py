r"""Plan the acquisition: safe set-points, chosen one at a time, until the start pose is known well enough.

The question a user asks before switching the robot on: which set-points, and how many, to
get the start pose p0 within a stated standard deviation (``target``: the largest position
std, m, and the largest orientation std, rad), with every set-point safe
(:mod:`cdprlib.planning.setpoints`)?

The design is greedy and sequential, the way the robot moves (:func:`plan_acquisition`):

1. the start pose p0, the unique stable equilibrium at T0
   (:func:`cdprlib.continuation.start_equilibrium`), and the candidate set-points with their
   own equilibria (:func:`~cdprlib.planning.setpoints.candidate_pool`,
   :func:`~cdprlib.planning.setpoints.candidate_equilibria`); a candidate whose equilibrium is
   not reachable, not clear of the swivel axes or outside the box is dropped
   (:func:`~cdprlib.planning.setpoints.safe_candidates`);
2. each candidate's information at its equilibrium, under the declared noise, the sensors
   and the estimated groups of the calibration to come
   (:func:`~cdprlib.planning.information.design_model`); a candidate whose pose or tensions
   its own readings barely determine (:func:`~cdprlib.planning.information.pose_determinacy`
   below ``limits.min_pose_determinacy``,
   :func:`~cdprlib.planning.information.tension_determinacy` below ``limits.min_tension_z``)
   is dropped too: the linear prediction does not see what such a set does to the
   calibration at noisy poses (no convergence, no identifiability, a pushing cable);
3. from the current set-point, every unused candidate is scored by the predicted cov(p0)
   with it added, each coordinate on its own scale: the sum of (std_i / target_i)^2 (the
   trace of the scaled covariance, an A-optimal criterion; or the largest of them,
   :data:`CRITERIA`). The best one whose move from the
   current set-point is safe (:func:`~cdprlib.planning.setpoints.move`: continuation,
   stability, no jump, swivel clearance, box) is taken; the others are tried in order of
   score;
4. until the predicted root mean square error of every coordinate, sqrt(std_i^2 + bias_i^2)
   (the bias of Box's second order, :func:`cdprlib.calibration.evidence.bias.second_order_bias`,
   checked when the std alone meets the target), is within its target, or ``max_sets`` is
   reached, or no safe move is left.

Each candidate is used at most once: repeating a set-point repeats the pose, and on a real
robot the repeats are not independent (friction, model error), so they would make the
prediction optimistic.

The result (:class:`Plan`) holds the set-points, the predicted equilibria, the predicted
cov(p0) and bias computed afresh for the plan's own log (the calibration's one covariance
path, :func:`cdprlib.calibration.evidence.covariance.problem_covariance`), the safety margins
along the way, the predicted time (:class:`TimeModel`) and why it stopped. The same function
with ``measured`` continues a partly measured acquisition (the sequential mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..continuation import AcquisitionError, follow_equilibria, start_equilibrium, tension_vector
from ..noise import MeasurementModel
from .information import design_model, determined, selection_covariance, tension_determinacy
from .setpoints import SafetyLimits, check_poses, move, safe_candidates

__all__ = ["Target", "TimeModel", "Plan", "PlanningError", "plan_acquisition", "evaluate_setpoints", "MAX_SETS",
           "TRIES", "CRITERIA"]

#: The default largest number of sets of a plan.
MAX_SETS = 120
#: How many of the best-scored candidates are tried, in order, for a safe move at each step.
TRIES = 40


class PlanningError(ValueError):
    """No plan can start: the start is unsafe or not unique, or no candidate set-point is safe."""


@dataclass(frozen=True)
class Target:
    """The accuracy asked of p0: the largest std of a position coordinate (m) and of an angle (rad)."""

    position: float
    angle: float

    def __post_init__(self):
        for name in ("position", "angle"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"the target {name} std must be a finite number > 0, got {v!r}")

    @property
    def scale(self) -> np.ndarray:
        """(6,) the target of each coordinate of p0 = [x, y, z, phi, theta, chi]."""
        return np.r_[np.full(3, self.position), np.full(3, self.angle)]


@dataclass(frozen=True)
class TimeModel:
    """Seconds an acquisition takes: ``settle_s`` per set, plus ``s_per_newton`` times the largest
    tension change of each move (the cables move together)."""

    settle_s: float = 4.0
    s_per_newton: float = 0.05

    def seconds(self, T) -> float:
        """The time of the set-points T (K + 1, n), N (row 0 the start), s."""
        T = np.asarray(T, float)
        moves = np.abs(np.diff(T, axis=0)).max(-1) if T.shape[0] > 1 else np.zeros(0)
        return float(self.settle_s * moves.size + self.s_per_newton * moves.sum())


@dataclass
class Plan:
    """A planned acquisition and its predictions (module docstring). SI units, rad.

    Attributes
    ----------
    T : (K + 1, n) set-points, N (row 0 = T0; a set is measured at rows 1..K).
    poses : (K + 1, 6) the predicted equilibria (row 0 = p0).
    measured : how many of the rows 1..K were given (sequential mode), the rest planned.
    cov_p0 : (6, 6) predicted covariance of p0; std_p0, bias_p0 : (6,); rmse_p0 : (6,)
        sqrt(std^2 + bias^2).
    met : the target holds (rmse_p0 within target.scale); reason : why the planning stopped.
    margins, clearances : (K,) the smallest stability margin and swivel clearance (rad) along
        the move into each set (the measured rows: at their equilibria).
    tension_z : (K,) each set's tension determinacy
        (:func:`~cdprlib.planning.information.tension_determinacy`).
    pool_size, pool_safe, pool_determined : candidates, those safe at their own equilibrium,
        and of those the ones whose pose and tensions are determined; pool_std : (6,) the std with
        every usable candidate once (the best this pool reaches), or NaN.
    refused : reasons a move was refused, with their counts.
    """

    T: np.ndarray
    poses: np.ndarray
    measured: int
    target: Target
    cov_p0: np.ndarray
    std_p0: np.ndarray
    bias_p0: np.ndarray
    rmse_p0: np.ndarray
    met: bool
    reason: str
    margins: np.ndarray
    clearances: np.ndarray
    seconds: float
    pool_size: int
    pool_safe: int
    pool_std: np.ndarray
    refused: dict = field(default_factory=dict)
    tension_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pool_determined: int = 0

    @property
    def sets(self) -> int:
        return int(self.T.shape[0] - 1)

    def report(self) -> dict:
        """The plan's report as JSON data (lists and numbers; NaN as None)."""
        def v(a):
            a = np.asarray(a, float)
            return [None if not math.isfinite(x) else float(x) for x in a.ravel()]
        T = self.T[1:]
        return {
            "sets": self.sets, "measured": self.measured, "planned": self.sets - self.measured,
            "target": {"position_m": self.target.position, "angle_rad": self.target.angle},
            "met": self.met, "reason": self.reason,
            "p0_predicted": v(self.poses[0]), "p0_std": v(self.std_p0), "p0_bias": v(self.bias_p0),
            "p0_rmse": v(self.rmse_p0),
            "ratio_to_target": v([np.max(self.rmse_p0 / self.target.scale)])[0],
            "acquisition_time_s": self.seconds,
            "min_swivel_clearance_rad": float(self.clearances.min()) if self.clearances.size else None,
            "min_stability_margin": float(self.margins.min()) if self.margins.size else None,
            "min_tension_z": v([self.tension_z.min()])[0] if self.tension_z.size else None,
            "tension_range_N": [v(T.min(0)), v(T.max(0))] if T.size else None,
            "pool": {"candidates": self.pool_size, "safe": self.pool_safe, "determined": self.pool_determined,
                     "p0_std_all_usable": v(self.pool_std)},
            "refused_moves": dict(self.refused),
        }


#: The criteria a candidate is scored by (module docstring): ``"trace"``, the sum of
#: (std_i / target_i)^2 (A-optimal on the target's scales); ``"worst"``, the largest
#: (std_i / target_i)^2 (plus 1e-3 times the sum, to break ties).
CRITERIA = ("trace", "worst")


def _score(dm, S, Om, cand, scale, ridge, criterion: str = "trace") -> np.ndarray:
    """(C,) the criterion of the chosen sets (S, Om) plus each candidate (:data:`CRITERIA`)."""
    cov = selection_covariance(S[None] + dm.S[cand], Om[None] + dm.Om[cand], dm.M, dm.cov_start,
                               dm.prior_information, ridge)
    d = np.einsum("kii->ki", cov) / (scale ** 2)[None, :]
    return d.sum(-1) if criterion == "trace" else d.max(-1) + 1e-3 * d.sum(-1)


def _start(robot, T0, limits, start_pose):
    """(T0 (n,), p0 (6,)): the checked start tensions and the start pose; PlanningError when unsafe."""
    T0 = tension_vector(T0, "T0", robot.n)
    if not limits.holds_tensions(T0):
        raise PlanningError(f"T0 = {T0.tolist()} N is outside the tension limits")
    try:
        p0 = start_equilibrium(robot, T0, start_pose=start_pose)
    except (AcquisitionError, ValueError) as exc:
        raise PlanningError(f"no unique stable start pose at T0: {exc}") from None
    clear, inside, c = check_poses(robot, p0, limits)
    if not clear[0]:
        raise PlanningError(f"at the start pose a cable is {math.degrees(c[0]):.3g} deg from its swivel axis "
                        f"(limit {math.degrees(limits.min_clearance):.3g} deg)")
    if not inside[0]:
        raise PlanningError(f"the start pose {np.round(p0[:3], 4).tolist()} m is outside the box")
    return T0, p0


def _measured_path(robot, T0, p0, measured, limits):
    """(T (K0, n), poses (K0, 6), margins (K0,), clearances (K0,)) of the sets already measured, at
    their equilibria reached by continuation from the start (the model's prediction of them)."""
    T = np.asarray(measured, float).reshape(-1, robot.n)
    if T.shape[0] == 0:
        return T, np.zeros((0, 6)), np.zeros(0), np.zeros(0)
    try:
        poses, margin = follow_equilibria(robot, np.vstack([T0, T]), p0, what="measured set-point")
    except AcquisitionError as exc:
        raise PlanningError(f"the measured set-points cannot be followed from the start: {exc}") from None
    return T, poses[1:], margin[1:], check_poses(robot, poses[1:], limits)[2]


def _greedy(robot, dm, pool, pool_poses, usable, state, target, limits, max_sets, bias_check, criterion):
    """The greedy loop (module docstring, step 3-4). ``state``: dict with the current set-point
    "T", pose "p", chosen pool indices "chosen", "margins", "clearances"; updated in place.
    Returns the reason it stopped."""
    scale = target.scale
    ns = dm.S.shape[-1]
    S = dm.S[state["chosen"]].sum(0) if state["chosen"] else np.zeros((ns, ns))
    Om = dm.Om[state["chosen"]].sum(0) if state["chosen"] else np.zeros((ns, ns))
    ridge = 1e-9 * dm.scale
    refused = state["refused"]
    while True:
        if len(state["chosen"]) and _met(dm, state["chosen"], scale, bias_check):
            return "target met"
        if len(state["chosen"]) >= max_sets:
            return f"the target is not met within {max_sets} sets"
        cand = np.flatnonzero(usable)
        if cand.size == 0:
            return "no candidate set-point left"
        order = cand[np.argsort(_score(dm, S, Om, cand, scale, ridge, criterion), kind="stable")]
        for c in order[:TRIES]:
            mv = move(robot, state["T"], state["p"], pool[c], limits, expected=pool_poses[c])
            if mv.ok:
                break
            refused[mv.kind] = refused.get(mv.kind, 0) + 1
        else:
            return f"no safe move from set {len(state['chosen'])} among the {min(TRIES, order.size)} best candidates"
        usable[c] = False
        state["chosen"].append(int(c))
        state["margins"].append(mv.margin)
        state["clearances"].append(mv.clearance)
        state["T"], state["p"] = pool[c], mv.pose
        S, Om = S + dm.S[c], Om + dm.Om[c]


def _met(dm, chosen, scale, bias_check) -> bool:
    """Whether the sets ``chosen`` meet the target: the std first (cheap), then with the bias."""
    try:
        cov = dm.covariance(chosen)
    except np.linalg.LinAlgError:
        return False
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if not (std <= scale).all():
        return False
    return bias_check(chosen) if bias_check is not None else True


def _prediction(robot, T0, p0, T, poses, calib, tension_z: bool = False):
    """(cov (6, 6), std (6,), bias (6,), tension_z (K,) or None) of the calibration of the
    set-points T (K, n) at the equilibria poses (K, 6), by the calibration's covariance path;
    each set's tension determinacy only when ``tension_z`` (a plan takes it from its pool);
    NaN where not identifiable."""
    nan = np.full(6, np.nan)
    try:
        dm = design_model(robot, T0, p0, T, poses, **calib)
        cov = dm.whole.cov_p0
        bias = dm.bias()
        z = tension_determinacy(dm) if tension_z else None
    except (np.linalg.LinAlgError, ValueError):
        return np.full((6, 6), np.nan), nan, nan, np.full(np.shape(T)[0], np.nan) if tension_z else None
    return cov, np.sqrt(np.clip(np.diag(cov), 0.0, None)), bias, z


def plan_acquisition(robot, T0, limits: SafetyLimits, model: MeasurementModel, target: Target, *,
                     sensors=("swivel", "length"), estimate=(), prior=None, time_model: TimeModel | None = None,
                     max_sets: int = MAX_SETS, measured=None, max_new: int | None = None, levels: int = 6,
                     random: int = 300, snap: float = 0.5, seed: int = 0, start_pose=None,
                     criterion: str = "trace") -> Plan:
    """Plan the acquisition (module docstring).

    Parameters
    ----------
    robot : Robot; T0 : (n,) the start tensions, N (within the limits).
    limits : :class:`~cdprlib.planning.setpoints.SafetyLimits` (tensions, box, swivel clearance).
    model : the declared noise of the calibration (:class:`cdprlib.noise.MeasurementModel`).
    target : :class:`Target`, the largest std of p0's position (m) and orientation (rad).
    sensors, estimate, prior
        Those of the calibration to come (its ``sensors``, ``estimate`` and ``prior``); the
        sensors among :data:`cdprlib.planning.information.PLAN_SENSORS`.
    time_model : :class:`TimeModel` (default: 4 s per set, 0.05 s per N).
    max_sets : the largest number of sets (measured ones included).
    measured : (K0, n) optional, the set-points already measured, in order (sequential mode:
        the plan continues from the last one).
    max_new : optional, the largest number of set-points to add (1: the next set-point only).
    levels, random, snap, seed : the candidates (:func:`~cdprlib.planning.setpoints.candidate_pool`).
    start_pose : (6,) optional, picks the start equilibrium when T0 has several stable ones.
    criterion : how candidates are scored, :data:`CRITERIA` (default ``"trace"``).

    Returns
    -------
    Plan. Raises PlanningError when no plan can start (unsafe or ambiguous start, no safe
    candidate), ValueError for bad arguments.
    """
    if isinstance(max_sets, bool) or not isinstance(max_sets, (int, np.integer)) or max_sets < 1:
        raise ValueError(f"max_sets must be an integer >= 1, got {max_sets!r}")
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    time_model = TimeModel() if time_model is None else time_model
    T0, p0 = _start(robot, T0, limits, start_pose)
    T_meas, P_meas, m_meas, c_meas = _measured_path(robot, T0, p0, [] if measured is None else measured, limits)
    pool, poses, drawn = safe_candidates(robot, T0, p0, limits, levels=levels, random=random, snap=snap, seed=seed)
    if pool.shape[0] == 0:
        raise PlanningError(f"none of the {drawn} candidate set-points is safe at its own equilibrium")
    k0, n_safe = T_meas.shape[0], pool.shape[0]
    pool, poses = np.vstack([T_meas, pool]), np.vstack([P_meas, poses])
    calib = {"model": model, "sensors": tuple(sensors), "estimate": tuple(estimate), "prior": prior}
    dm = design_model(robot, T0, p0, pool, poses, **calib)
    fixed, z = determined(dm, limits.min_tension_z, limits.min_pose_determinacy)
    usable = np.r_[np.zeros(k0, bool), fixed[k0:]]
    if k0:  # a candidate already measured is not measured again
        usable[k0:] &= ~(np.abs(pool[k0:, None, :] - T_meas[None, :, :]).max(-1) <= 1e-9).any(1)
    every = np.flatnonzero(usable | (np.arange(pool.shape[0]) < k0))  # before the greedy loop uses them up
    state = {"T": T_meas[-1] if k0 else T0, "p": P_meas[-1] if k0 else p0, "chosen": list(range(k0)),
             "margins": list(m_meas), "clearances": list(c_meas), "refused": {}}
    predicted = {}  # the prediction of a selection, by its chosen indices (the last one is the plan's)

    def prediction(chosen):
        key = tuple(chosen)
        if key not in predicted:
            predicted[key] = _prediction(robot, T0, p0, pool[list(key)], poses[list(key)], calib)
        return predicted[key]

    def bias_ok(chosen):
        _, std, bias, _ = prediction(chosen)
        return bool((np.sqrt(std ** 2 + bias ** 2) <= target.scale).all())

    cap = max_sets if max_new is None else min(max_sets, k0 + int(max_new))
    reason = _greedy(robot, dm, pool, poses, usable, state, target, limits, cap, bias_ok, criterion)
    if reason.startswith("the target is not met") and cap < max_sets:
        reason = f"{max_new} set-point(s) proposed; the target is not met yet"
    chosen = state["chosen"]
    T = np.vstack([T0, pool[chosen]])
    cov, std, bias, _ = prediction(chosen)
    rmse = np.sqrt(std ** 2 + bias ** 2)
    met = bool(chosen) and bool((rmse <= target.scale).all())
    if not met and reason == "target met":
        reason = "the target is met by the std alone, not with the bias"
    try:
        pool_std = np.sqrt(np.clip(np.diag(dm.covariance(every)), 0.0, None))
    except np.linalg.LinAlgError:
        pool_std = np.full(6, np.nan)
    bound = pool_std / target.scale
    if every.size == 0:
        reason = (f"{reason}: none of the {n_safe} safe candidates has its pose and tensions determined by its own "
                  f"readings (pose determinacy at least {limits.min_pose_determinacy:g}, tension determinacy at "
                  f"least {limits.min_tension_z:g})")
    elif not met and max_new is None and not (bound <= 1.0).all():
        reason = (f"{reason}: the target cannot be met within the limits; with every one of the {every.size} usable "
                  f"candidates once the std would be {float(np.nanmax(bound)):.3g} times the target")
    return Plan(T=T, poses=np.vstack([p0, poses[chosen]]), measured=k0, target=target, cov_p0=cov, std_p0=std,
                bias_p0=bias, rmse_p0=rmse, met=met, reason=reason, margins=np.asarray(state["margins"], float),
                clearances=np.asarray(state["clearances"], float), seconds=time_model.seconds(T),
                pool_size=drawn, pool_safe=n_safe, pool_std=pool_std, refused=state["refused"],
                tension_z=z[chosen], pool_determined=int(fixed[k0:].sum()))


def evaluate_setpoints(robot, T, limits: SafetyLimits, model: MeasurementModel, target: Target, *,
                       sensors=("swivel", "length"), estimate=(), prior=None, time_model: TimeModel | None = None,
                       start_pose=None) -> Plan:
    """A given acquisition (such as the Sec. 4 schedule) judged as a plan is: its prediction and safety.

    T : (K + 1, n) set-points, N, row 0 the start. Each move is followed and checked as the
    planner checks its own (:func:`~cdprlib.planning.setpoints.move`); an unsafe move is
    counted in ``refused`` by its reason (the plan is then not ``met``), a lost equilibrium
    raises PlanningError. The other arguments as for :func:`plan_acquisition`; ``measured``
    is K (every set given).
    """
    T = np.asarray(T, float)
    if T.ndim != 2 or T.shape[1] != robot.n or T.shape[0] < 2:
        raise ValueError(f"T must have shape (K + 1, {robot.n}) with K >= 1, got {T.shape}")
    time_model = TimeModel() if time_model is None else time_model
    T0, p0 = _start(robot, T[0], limits, start_pose)
    poses, margins, clearances, unsafe = [p0], [], [], {}
    for k in range(1, T.shape[0]):
        mv = move(robot, T[k - 1], poses[-1], T[k], limits)
        if not np.isfinite(mv.pose).all():
            raise PlanningError(f"set-point k = {k} cannot be reached from k = {k - 1}: {mv.reason}")
        if not mv.ok:
            unsafe[mv.kind] = unsafe.get(mv.kind, 0) + 1
        poses.append(mv.pose)
        margins.append(mv.margin)
        clearances.append(mv.clearance)
    poses = np.asarray(poses)
    calib = {"model": model, "sensors": tuple(sensors), "estimate": tuple(estimate), "prior": prior}
    cov, std, bias, z = _prediction(robot, T0, p0, T[1:], poses[1:], calib, tension_z=True)
    rmse = np.sqrt(std ** 2 + bias ** 2)
    within = bool((rmse <= target.scale).all())
    reason = ("target met" if within else "the target is not met") + ("" if not unsafe else
                                                                       f"; unsafe moves: {unsafe}")
    return Plan(T=T, poses=poses, measured=T.shape[0] - 1, target=target, cov_p0=cov, std_p0=std, bias_p0=bias,
                rmse_p0=rmse, met=within and not unsafe, reason=reason, margins=np.asarray(margins),
                clearances=np.asarray(clearances), seconds=time_model.seconds(T), pool_size=0, pool_safe=0,
                pool_std=np.full(6, np.nan), refused=unsafe, tension_z=z)

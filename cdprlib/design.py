r"""Design beyond the paper: swivel-pulley orientation, acquisition designs, alternative guesses.

Section 5.2 of [IMC19]_ reports that the orientation of the swivel axes decided how well
problem (21) was conditioned, and leaves the choice open; Sec. 4 fixes one acquisition
design. This module holds the numerics of changing either: a parametrisation of the
pulley frames, the clearance between a cable and its swivel axis, the acquisition
designs :func:`schedule` / :func:`ideal_log`, and the guess strategies of the
convergence-basin study. The studies themselves (parameters, Monte Carlo loops, Dask)
are in :mod:`cdprlib.studies.tasks`; the conditioning metric and the predicted spread of
P0 are :func:`cdprlib.calibration.evidence.identifiability.conditioning`.

Pulley orientation
------------------
Pulley i keeps its entry point D_i and gets the frame of Table 1 turned by a rotation
expressed in that frame's own axes,

.. math::

    M_i = R_x(\alpha_i)\, R_y(\beta_i)\, R_z(\gamma_i), \qquad F'_i = M_i^T F_i,

where the rows of F_i are (i_i, j_i, k_i) in the base frame (``frames`` of :class:`cdprlib.Robot`).
alpha_i tilts the swivel axis k_i about i_i (k'_i = cos alpha k_i - sin alpha j_i for
beta = 0), beta_i then tilts it about the new j_i, and gamma_i turns i_i, j_i about the new
k_i. F'_i is a proper rotation for any angles (a product of rotations). gamma_i changes
nothing physical: Eq. (3) gives sigma'_i = sigma_i - gamma_i at every pose, the lengths and
the statics do not see it, and the calibration returns the same p0 and poses with
sigma0 shifted by -gamma_i (the tests check it). Only alpha_i and beta_i are design
variables.

Minimising the condition number alone drives each swivel axis towards its cable: there
the distance u_i . (a_i - d_i) of Eq. (23) is small and sigma_i very sensitive to the
pose, but that is the singularity of Eq. (3), where sigma_i swings through large angles
and hinge friction (not modelled) would matter. :func:`orientation_objective` therefore
keeps every cable at least :data:`MIN_CLEARANCE` away from its swivel axis
(:func:`axis_clearance`) over the whole acquisition.

Guess strategies
----------------
:func:`make_guess` builds a guess with a wrong start tension T0 (1 + delta): the Eq. (29)
guess (schedule rebuilt from the assumed T0, the way Sec. 5.1 builds its perturbed guess),
the "static" guess (p_0,comp for the assumed T0 and every p_k set to it, no continuation)
and the "set-points" guess (the log's own set-points scaled by 1 + delta, followed by
continuation).

References
----------
[IMC19]_, Secs. 4, 5.2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .acquisition import simulate_acquisition, tension_schedule, unwrapped_sigma
from .calibration.evidence import conditioning
from .calibration.guess import CalibrationGuess, initial_guess
from .calibration.layout import pack_unknowns, truth_x
from .continuation import AcquisitionError, follow_equilibria, start_equilibrium
from .kinematics import KinematicsError, inverse_kinematics
from .io.logs import MeasurementLog
from .noise import MeasurementModel
from .robot import Robot, RobotFileError
from .rotation import rotation_matrix

__all__ = [
    "MIN_CLEARANCE",
    "CASE_ERRORS",
    "frame_rotation",
    "rotate_frame",
    "rotate_pulleys",
    "axis_clearance",
    "OrientationCase",
    "orientation_case",
    "orientation_objective",
    "GUESS_STRATEGIES",
    "make_guess",
    "SCHEDULES",
    "schedule",
    "ideal_log",
]


# --------------------------------------------------------------------- rotations

def frame_rotation(alpha: float, beta: float = 0.0, gamma: float = 0.0) -> np.ndarray:
    """M = Rx(alpha) Ry(beta) Rz(gamma), (3, 3): the turn of a pulley frame in its own axes.

    Column m of M holds the new axis m in the old frame's coordinates. Angles in rad. The
    same product as the platform's orientation (:func:`cdprlib.rotation.rotation_matrix`).
    """
    return rotation_matrix(np.array([alpha, beta, gamma], dtype=float))


def rotate_frame(frame, alpha: float, beta: float = 0.0, gamma: float = 0.0) -> np.ndarray:
    """The pulley frame ``frame`` (3, 3; rows i, j, k in the base frame) turned by
    :func:`frame_rotation`: F' = M^T F, (3, 3), rows i', j', k' in the base frame.

    alpha tilts k about i, beta then tilts it about the new j, gamma turns i, j about the
    new k (shifting the zero of sigma by gamma). F' is a proper rotation when F is.
    """
    return frame_rotation(alpha, beta, gamma).T @ np.asarray(frame, dtype=float)


def rotate_pulleys(robot: Robot, angles, name: str | None = None) -> Robot:
    """A copy of ``robot`` with every pulley frame turned, D_i and everything else kept.

    Parameters
    ----------
    robot : Robot
    angles : (n, 2) tilts [alpha_i, beta_i] or (n, 3) [alpha_i, beta_i, gamma_i], rad
        (see the module docstring); zeros give the robot's own frames.
    name : the new robot's name (default: the old one with the angles in degrees).

    Returns
    -------
    Robot, built with :func:`dataclasses.replace` (so validated as any robot).
    """
    ang = np.asarray(angles, dtype=float)
    if ang.ndim != 2 or ang.shape[0] != robot.n or ang.shape[1] not in (2, 3):
        raise ValueError(f"angles must have shape ({robot.n}, 2) or ({robot.n}, 3), got {ang.shape}")
    if not np.isfinite(ang).all():
        raise ValueError("angles must be finite")
    if ang.shape[1] == 2:
        ang = np.concatenate([ang, np.zeros((robot.n, 1))], axis=1)
    frames = np.stack([rotate_frame(robot.frames[i], *ang[i]) for i in range(robot.n)])
    if name is None:
        deg = np.round(np.degrees(ang), 2).tolist()
        name = f"{robot.name} (pulley frames turned by {deg} deg)"
    return dataclasses.replace(robot, frames=frames, name=name)


def axis_clearance(robot: Robot, poses) -> np.ndarray:
    """Smallest angle between each swivel axis and the line D_i A_i over ``poses``, (n,) rad.

    poses : (..., 6). The angle is asin(s_i / ||a_i - d_i||) with s_i = u_i . (a_i - d_i) the
    distance of A_i from the axis (the denominator of Eq. 23), in [0, pi/2]. Near 0 the
    cable runs along the swivel axis: Eq. (3) becomes singular and sigma_i swings through
    large angles for small platform motions.
    """
    kin = inverse_kinematics(robot, np.asarray(poses, float).reshape(-1, 6))
    L = np.linalg.norm(kin.a - robot.d, axis=-1)
    return np.arcsin(np.clip(kin.s / L, 0.0, 1.0)).min(axis=0)


# ------------------------------------------------------------------ conditioning

#: The smallest angle allowed between a swivel axis and its cable (D_i -> A_i) anywhere in
#: the acquisition, rad, for the joint search. A design choice, not a model limit: without
#: it the search points the axes along the cables (see the module docstring).
MIN_CLEARANCE = math.radians(30.0)

#: What a turned robot that cannot do the acquisition raises (all ValueErrors but LinAlgError):
#: the design searches and studies count such an orientation or guess as infeasible.
CASE_ERRORS = (AcquisitionError, KinematicsError, RobotFileError, ValueError, np.linalg.LinAlgError)

# -------------------------------------------------------- one orientation, evaluated

@dataclasses.dataclass(frozen=True)
class OrientationCase:
    """The paper's acquisition on one pulley orientation, with its truth and its metric.

    robot : the turned robot; acq : the ideal acquisition; x_true : (2n + 6 lam,) the true
    X of Eq. (20); metric : :func:`conditioning` at x_true; guess : Eq. (29) from the log's
    own set-points (the noise-only reference guess).
    """

    robot: Robot
    acq: object
    x_true: np.ndarray
    metric: dict
    guess: CalibrationGuess


def orientation_case(robot: Robot, angles, T0, Tm, lam: int, noise: MeasurementModel, start_pose=None,
                     with_guess: bool = True) -> OrientationCase:
    """Turn the pulleys by ``angles`` ((n, 2) or (n, 3), rad), simulate the ideal acquisition
    of Sec. 4 (T0 -> Tm, lam sets), and evaluate the conditioning at the true solution with
    the measurement ``noise`` (:class:`cdprlib.noise.MeasurementModel`).

    ``start_pose`` (6,) seeds the start equilibrium (then its stability is checked), else the
    unique stable equilibrium for T0 is searched. Raises AcquisitionError, KinematicsError
    or RobotFileError (all ValueErrors) when the turned robot cannot do the acquisition.
    """
    rob = rotate_pulleys(robot, angles)
    acq = simulate_acquisition(rob, T0, Tm, lam, start_pose=start_pose)
    x_true = truth_x(acq)
    metric = conditioning(rob, acq.to_log(), x_true, noise, p0=acq.p0)
    guess = initial_guess(rob, acq.to_log(), start_pose=acq.p0) if with_guess else None
    return OrientationCase(robot=rob, acq=acq, x_true=x_true, metric=metric, guess=guess)


# -------------------------------------------------------------- joint optimisation

def orientation_objective(robot, tilts, T0, Tm, lam, noise, bound, key, min_clearance):
    """(log10 of metric ``key`` of :func:`cdprlib.calibration.evidence.identifiability.conditioning`, the metric) for the
    robot with its pulleys turned by ``tilts`` ((n, 2) rad); (+inf, None) outside
    ||tilt|| <= bound (rad), where the acquisition of Sec. 4 (T0 -> Tm, lam sets) fails, or
    where a cable comes closer than ``min_clearance`` (rad) to its swivel axis."""
    if np.abs(tilts).max() > bound:
        return math.inf, None
    try:
        rob = rotate_pulleys(robot, tilts)
        acq = simulate_acquisition(rob, T0, Tm, lam)
        clear = axis_clearance(rob, acq.poses)
        if clear.min() < min_clearance:
            return math.inf, None
        m = conditioning(rob, acq.to_log(), truth_x(acq), noise, p0=acq.p0)
    except CASE_ERRORS:
        return math.inf, None
    m["clearance"] = clear.tolist()
    return math.log10(m[key]), m


# ------------------------------------------------------------------ basin study

GUESS_STRATEGIES = ("eq29", "static", "setpoints")


def _static_guess(robot, log, T0_assumed, starts: int = 400) -> CalibrationGuess:
    """p_0,comp for the assumed start tension, every p_k set to it (no continuation)."""
    p0c = start_equilibrium(robot, T0_assumed, starts=starts)
    kin = inverse_kinematics(robot, p0c)
    poses = np.tile(p0c, (log.lam + 1, 1))
    T = np.tile(np.asarray(T0_assumed, float), (log.lam + 1, 1))
    return CalibrationGuess(T=T, poses=poses, sigma0=kin.sigma.copy(), l0=kin.l.copy(),
                            margin=np.full(log.lam + 1, np.nan))


def _setpoint_guess(robot, log, delta, starts: int = 400) -> CalibrationGuess:
    """Eq. (29) on the log's own set-points scaled by (1 + delta) per cable."""
    T = np.asarray(log.T) * (1.0 + np.asarray(delta, float))
    p0c = start_equilibrium(robot, T[0], starts=starts)
    poses, margin = follow_equilibria(robot, T, p0c, what="guess set-point")
    kin = inverse_kinematics(robot, poses[0])
    return CalibrationGuess(T=T, poses=poses, sigma0=kin.sigma.copy(), l0=kin.l.copy(), margin=margin)


def make_guess(strategy: str, robot, log, T0, delta) -> CalibrationGuess:
    """The guess of ``strategy`` (one of :data:`GUESS_STRATEGIES`) for the assumed start
    tension T0 (1 + delta); raises AcquisitionError (or ValueError) when it cannot be built."""
    T0a = np.asarray(T0, float) * (1.0 + np.asarray(delta, float))
    if strategy == "eq29":
        return initial_guess(robot, log, guess_T0=T0a)
    if strategy == "static":
        return _static_guess(robot, log, T0a)
    if strategy == "setpoints":
        return _setpoint_guess(robot, log, delta)
    raise ValueError(f"strategy must be one of {GUESS_STRATEGIES}, got {strategy!r}")


# ------------------------------------------------------------------ acquisition designs

#: The designs :func:`schedule` builds.
SCHEDULES = ("one-at-a-time", "simultaneous", "pairs", "up-only", "random")


def schedule(kind: str, T0, Tm, lam: int, *, order=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Tension set-points of an acquisition design: (T_path (K + 1, n), recorded (K + 1,) bool).

    Row 0 is T0 (the start, not recorded); exactly ``lam`` rows are recorded. Rows that
    are not recorded are passed through (the platform moves there, nothing is measured).

    kind
        * ``"one-at-a-time"``: Sec. 4 (:func:`cdprlib.acquisition.tension_schedule`), with the
          actuators in ``order`` (a permutation of 0..n-1, default 0, 1, ..., n-1);
        * ``"simultaneous"``: all set-points ramp together from T0 to Tm and back, lam/2
          steps each way (lam even);
        * ``"pairs"``: like Sec. 4, but each ramp raises two actuators together, the n
          pairs (j, j + 1 mod n) in turn (lam a multiple of 2n);
        * ``"up-only"``: each actuator in turn climbs in lam/n steps of half the Sec. 4
          increment to Tm, recorded, and returns to T0 unrecorded;
        * ``"random"``: lam set-points drawn uniformly in the box [T0, Tm] (seeded),
          visited in that order.
    """
    T0 = np.asarray(T0, dtype=float)
    Tm = np.asarray(Tm, dtype=float)
    n = T0.size
    if kind == "one-at-a-time":
        base = tension_schedule(T0, Tm, lam)
        order = list(range(n)) if order is None else [int(j) for j in order]
        if sorted(order) != list(range(n)):
            raise ValueError(f"order must be a permutation of 0..{n - 1}, got {order}")
        per = lam // n
        rows = [0] + [1 + j * per + i for j in order for i in range(per)]
        T = base[rows]
        return T, np.r_[False, np.ones(lam, bool)]
    if kind == "simultaneous":
        if lam % 2:
            raise ValueError("the simultaneous ramp needs an even lam")
        m = lam // 2
        i = np.arange(1, lam + 1)
        level = np.where(i <= m, i, lam - i) / m
        T = np.vstack([T0, T0 + level[:, None] * (Tm - T0)])
        return T, np.r_[False, np.ones(lam, bool)]
    if kind == "pairs":
        if lam % (2 * n):
            raise ValueError(f"the paired ramps need lam a multiple of 2n = {2 * n}")
        m = lam // (2 * n)
        i = np.arange(1, 2 * m + 1)
        level = np.where(i <= m, i, 2 * m - i) / m
        rows = [T0]
        for j in range(n):
            mask = np.zeros(n)
            mask[[j, (j + 1) % n]] = 1.0
            rows.append(T0 + level[:, None] * (mask * (Tm - T0))[None, :])
        return np.vstack(rows), np.r_[False, np.ones(lam, bool)]
    if kind == "up-only":
        if lam % n:
            raise ValueError(f"up-only needs lam a multiple of n = {n}")
        m = lam // n
        rows, rec = [T0], [False]
        for j in range(n):
            for i in range(1, m + 1):
                t = T0.copy()
                t[j] += i / m * (Tm[j] - T0[j])
                rows.append(t)
                rec.append(True)
            for i in range(m - 1, -1, -1):  # back down, unrecorded
                t = T0.copy()
                t[j] += i / m * (Tm[j] - T0[j])
                rows.append(t)
                rec.append(False)
        return np.vstack(rows), np.array(rec)
    if kind == "random":
        rng = np.random.default_rng(seed)
        T = np.vstack([T0, T0 + rng.uniform(size=(lam, n)) * (Tm - T0)])
        return T, np.r_[False, np.ones(lam, bool)]
    raise ValueError(f"kind must be one of {', '.join(SCHEDULES)}, got {kind!r}")


def ideal_log(robot, T_path, recorded, *, start_pose=None, starts: int = 400, seed: int = 0):
    """Follow the equilibria of a design and record an ideal log: (log, x_true, p0).

    T_path (K + 1, n), recorded (K + 1,) from :func:`schedule`. The start is the unique
    stable equilibrium for T_path[0] (or the one reached from ``start_pose``); every row is
    reached by continuation (:func:`cdprlib.continuation.follow_equilibria`), recorded or
    not. The log holds the recorded rows (with row 0 = the start), exact increments.
    """
    T_path = np.asarray(T_path, dtype=float)
    recorded = np.asarray(recorded, dtype=bool)
    p_start = start_equilibrium(robot, T_path[0], start_pose=start_pose, starts=starts, seed=seed)
    poses, _ = follow_equilibria(robot, T_path, p_start)
    kin = inverse_kinematics(robot, poses)
    sigma = unwrapped_sigma(kin.sigma)
    keep = np.r_[0, 1 + np.flatnonzero(recorded[1:])]  # the start, then the recorded rows
    log = MeasurementLog(T=T_path[keep], dl=kin.l[keep] - kin.l[0], dsigma=sigma[keep] - sigma[0])
    x = pack_unknowns(kin.sigma[0], kin.l[0], poses[keep[1:]])
    return log, x, poses[0]

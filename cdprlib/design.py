r"""Design studies beyond the paper: swivel-pulley orientation and the convergence basin.

Section 5.2 of [IMC19]_ reports that the orientation of the swivel axes decided how well
problem (21) was conditioned, and leaves the choice open. This module holds what the two
studies of ``experiments/pulley_orientation_study.py`` and
``experiments/convergence_basin_study.py`` need: a parametrisation of the pulley frames, a
conditioning metric of the Jacobian (22), noisy logs from one simulated acquisition, and
the task functions run by :func:`cdprlib.studies.run_study` (top-level, so that Dask
workers can import them).

Pulley orientation
------------------
Pulley i keeps its entry point D_i and gets the frame of Table 1 turned by a rotation
expressed in that frame's own axes,

.. math::

    M_i = R_x(\alpha_i)\, R_y(\beta_i)\, R_z(\gamma_i), \qquad F'_i = M_i^T F_i,

where the rows of F_i are (i_i, j_i, k_i) in the base frame (:attr:`cdprlib.Robot.frames`).
alpha_i tilts the swivel axis k_i about i_i (k'_i = cos alpha k_i - sin alpha j_i for
beta = 0), beta_i then tilts it about the new j_i, and gamma_i turns i_i, j_i about the new
k_i. F'_i is a proper rotation for any angles (a product of rotations). gamma_i changes
nothing physical: Eq. (3) gives sigma'_i = sigma_i - gamma_i at every pose, the lengths and
the statics do not see it, and the calibration returns the same p0 and poses with
sigma0 shifted by -gamma_i (``tests/test_design.py`` checks it). Only alpha_i and beta_i
are design variables.

Conditioning metric
-------------------
The Jacobian (22) at the solution mixes units in its rows (rad, m, N and N m) and in its
columns (rad and m). The metric used here is that of the problem the solver solves: the
rows as they are (unweighted, as in the paper) and the columns equilibrated, i.e.
J_s = J D^{-1} with D = diag(|J e_j|) (each column scaled to unit 2-norm). Column
equilibration makes the condition number independent of the units of the unknowns and,
by van der Sluis' theorem, within a factor sqrt(6 lam + 2n) of the best diagonal column
scaling. :func:`conditioning` returns kappa(J_s), the smallest singular value of J_s and,
because the start pose is what the user wants, the linearised standard deviation of the
position of P0 for a stated measurement noise (the Gauss-Newton propagation of the noise
of Delta l* and Delta sigma* through the unweighted solution and Eq. (15)).

Minimising kappa alone drives each swivel axis towards its cable: there the distance
u_i . (a_i - d_i) of Eq. (23) is small and sigma_i very sensitive to the pose, but that is
the singularity of Eq. (3), where sigma_i swings through large angles and hinge friction
(not modelled) would matter. The joint search therefore keeps every cable at least
:data:`MIN_CLEARANCE` away from its swivel axis (:func:`axis_clearance`) over the whole
acquisition.

Convergence basin
-----------------
:func:`basin_task` calibrates one ideal log from three guesses built with a wrong start
tension T0 (1 + delta): the Eq. (29) guess (schedule rebuilt from the assumed T0, the way
Sec. 5.1 builds its perturbed guess), the "static" guess (p_0,comp for the assumed T0 and
every p_k set to it, no continuation) and the "set-points" guess (the log's own
set-points scaled by 1 + delta, followed by continuation). A calibration counts as a
success when the solver reports success *and* |P0 - P0,true| < 1 mm.

References
----------
.. [IMC19] E. Idà, J.-P. Merlet, M. Carricato, "Automatic self-calibration of suspended
   under-actuated cable-driven parallel robot using incremental measurements",
   CableCon 2019, Mechanisms and Machine Science 74, Springer, 2019. Secs. 4, 5.2.
.. [vdS69] A. van der Sluis, "Condition numbers and equilibration of matrices",
   Numerische Mathematik 14, 14-23, 1969.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping

import numpy as np

from .acquisition import AcquisitionError, follow_equilibria, simulate_acquisition, start_equilibrium
from .calibration import CalibrationGuess, CalibrationProblem, calibrate, initial_guess
from .fgs import fgs_jacobian
from .kinematics import KinematicsError, inverse_kinematics
from .logs import MeasurementLog
from .robot import Robot, RobotFileError, load_robot

__all__ = [
    "DEFAULT_NOISE",
    "SUCCESS_TOL",
    "BASIN_MAX_NFEV",
    "GUESS_STRATEGIES",
    "NoiseLevel",
    "frame_rotation",
    "rotate_frame",
    "rotate_pulleys",
    "axis_clearance",
    "MIN_CLEARANCE",
    "conditioning",
    "noisy_log",
    "OrientationCase",
    "orientation_case",
    "orientation_task",
    "optimise_task",
    "spin_task",
    "make_guess",
    "basin_task",
]


# --------------------------------------------------------------------- rotations

def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def frame_rotation(alpha: float, beta: float = 0.0, gamma: float = 0.0) -> np.ndarray:
    """M = Rx(alpha) Ry(beta) Rz(gamma), (3, 3): the turn of a pulley frame in its own axes.

    Column m of M holds the new axis m in the old frame's coordinates. Angles in rad.
    """
    return _rx(float(alpha)) @ _ry(float(beta)) @ _rz(float(gamma))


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

    poses : (..., 6). The angle is asin(s_i / |a_i - d_i|) with s_i = u_i . (a_i - d_i) the
    distance of A_i from the axis (the denominator of Eq. 23), in [0, pi/2]. Near 0 the
    cable runs along the swivel axis: Eq. (3) becomes singular and sigma_i swings through
    large angles for small platform motions.
    """
    kin = inverse_kinematics(robot, np.asarray(poses, float).reshape(-1, 6))
    L = np.linalg.norm(kin.a - robot.d, axis=-1)
    return np.arcsin(np.clip(kin.s / L, 0.0, 1.0)).min(axis=0)


# ------------------------------------------------------------------ conditioning

@dataclasses.dataclass(frozen=True)
class NoiseLevel:
    """Standard deviations of the Gaussian errors on the increments (Eqs. 16-17).

    dl_std : on each Delta l*_k, m. dsigma_std : on each Delta sigma*_k, rad.
    """

    dl_std: float
    dsigma_std: float

    def to_json(self) -> dict:
        return {"dl_std": self.dl_std, "dsigma_std": self.dsigma_std}


#: Encoder-level noise: one count of the 16-bit swivel encoders of Sec. 5.2
#: (2 pi / 2**16 = 9.6e-5 rad) and 10 micrometres on the lengths (the 20-bit motor
#: encoders resolve far less; 10 um stands for the winch model's repeatability).
DEFAULT_NOISE = NoiseLevel(dl_std=1e-5, dsigma_std=2.0 * math.pi / 2**16)

#: The smallest angle allowed between a swivel axis and its cable (D_i -> A_i) anywhere in
#: the acquisition, rad, for the joint search. A design choice, not a model limit: without
#: it the search points the axes along the cables (see the module docstring).
MIN_CLEARANCE = math.radians(30.0)

#: The success criterion of the basin study: |P0 - P0,true| below this (m), with success.
SUCCESS_TOL = 1e-3

#: Residual-evaluation limit of each calibration in the basin study (``max_nfev``).
BASIN_MAX_NFEV = 200


def conditioning(robot: Robot, log: MeasurementLog, x, noise: NoiseLevel | None = DEFAULT_NOISE,
                 p0=None) -> dict:
    """Conditioning of the calibration Jacobian (22) at ``x`` and the linearised P0 error.

    Parameters
    ----------
    robot, log : the problem (its unweighted residual, as in the paper).
    x : (2n + 6 lam,) the point, normally the solution X = [sigma0; l0; p_1..p_lam].
    noise : the measurement noise for the linearised error (None: skip it).
    p0 : (6,) the start pose belonging to x (default: Eq. (15) solved from x's sigma0, l0).

    Returns
    -------
    dict with

    * ``kappa``: condition number of J_s = J D^{-1}, D = diag of the column 2-norms of J
      (rows unweighted: rad, m, N / N m);
    * ``smin``, ``smax``: extreme singular values of J_s;
    * ``p0_std`` (m): sqrt(trace) of the linearised covariance of the position of P0
      under ``noise`` (Gauss-Newton: dX = -J^+ dr with dr the noise of the Delta sigma*
      and Delta l* rows, then dp0 = F_p^+ [d sigma0; d l0; 0] from Eq. (15) at p0);
    * ``p0_std_angle`` (rad): the same for the three angles.
    """
    problem = CalibrationProblem(robot, log)
    J = problem.jacobian(np.asarray(x, float)).toarray()
    cn = np.linalg.norm(J, axis=0)
    Js = J / cn
    s = np.linalg.svd(Js, compute_uv=False)
    out = {"kappa": float(s[0] / s[-1]), "smin": float(s[-1]), "smax": float(s[0])}
    if noise is not None:
        n, m, lam = robot.n, problem.m, problem.lam
        std = np.zeros(m)
        std[:n] = noise.dsigma_std
        std[n:2 * n] = noise.dl_std
        rows = np.tile(std, lam)
        # dX = -(J^T J)^{-1} J^T dr (Gauss-Newton, unweighted); only the 2n shared unknowns
        # are needed. Solved in the equilibrated columns (kappa^2 ~ 1e5-1e6: harmless).
        N = Js.T @ Js
        Ls = np.linalg.solve(N, Js.T * rows)[: 2 * n] / cn[: 2 * n, None]  # (2n, rows)
        cov_s = Ls @ Ls.T
        # Eq. (15) at p0: F(p0; sigma0, l0) = 0, dF/d(sigma0, l0) = -I on the first 2n rows
        p0 = _p0_from(robot, problem, np.asarray(x, float)) if p0 is None else np.asarray(p0, float)
        Fp = fgs_jacobian(robot, inverse_kinematics(robot, p0[None]))[0]  # (6 + n, 6)
        G = np.linalg.lstsq(Fp, np.eye(m)[:, : 2 * n], rcond=None)[0]  # dp0 = G d(sigma0, l0)
        cov_p = G @ cov_s @ G.T
        out["p0_std"] = float(math.sqrt(max(np.trace(cov_p[:3, :3]), 0.0)))
        out["p0_std_angle"] = float(math.sqrt(max(np.trace(cov_p[3:, 3:]), 0.0)))
    return out


def _p0_from(robot, problem, x) -> np.ndarray:
    """p0 for the shared unknowns of x by Eq. (15) (:func:`cdprlib.solve_fgs`), started from
    the pose p_k of x with the smallest measured increments (a ramp's end, back at T0)."""
    from .fgs import solve_fgs

    s0, P = problem.split_x(x)
    n = robot.n
    size = (problem.dl ** 2).sum(1) + (problem.dsigma ** 2).sum(1)
    start = P[int(np.argmin(size))]
    sol = solve_fgs(robot, s0[:n], s0[n:], guess=start)
    return np.asarray(sol.pose, float)


def noisy_log(acq, noise: NoiseLevel, rng: np.random.Generator) -> MeasurementLog:
    """The log of ``acq`` (an ideal :class:`cdprlib.Acquisition`) with Gaussian errors added.

    Rows k = 1..lam of dl and dsigma get independent N(0, dl_std^2) and N(0, dsigma_std^2)
    errors, row 0 stays zero: the same distribution as
    ``simulate_acquisition(..., model=MeasurementModel(dl_std=..., dsigma_std=...))``
    without re-solving the equilibria for every draw (the truth does not depend on the
    noise). The set-points are the commanded ones.
    """
    T, dl, ds = acq.T, np.array(acq.dl), np.array(acq.dsigma)
    e_l = rng.normal(0.0, noise.dl_std, size=dl[1:].shape)
    e_s = rng.normal(0.0, noise.dsigma_std, size=ds[1:].shape)
    dl[1:] += e_l
    ds[1:] += e_s
    return MeasurementLog(T=T, dl=dl, dsigma=ds)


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


def orientation_case(robot: Robot, angles, T0, Tm, lam: int, noise: NoiseLevel = DEFAULT_NOISE,
                     start_pose=None, with_guess: bool = True) -> OrientationCase:
    """Turn the pulleys by ``angles`` ((n, 2) or (n, 3), rad), simulate the ideal acquisition
    of Sec. 4 (T0 -> Tm, lam sets), and evaluate the conditioning at the true solution.

    ``start_pose`` (6,) seeds the start equilibrium (then its stability is checked), else the
    unique stable equilibrium for T0 is searched. Raises AcquisitionError, KinematicsError
    or RobotFileError (all ValueErrors) when the turned robot cannot do the acquisition.
    """
    rob = rotate_pulleys(robot, angles)
    acq = simulate_acquisition(rob, T0, Tm, lam, start_pose=start_pose)
    x_true = np.concatenate([acq.sigma0, acq.l0, acq.poses[1:].ravel()])
    metric = conditioning(rob, acq.to_log(), x_true, noise, p0=acq.p0)
    guess = initial_guess(rob, acq.to_log(), start_pose=acq.p0) if with_guess else None
    return OrientationCase(robot=rob, acq=acq, x_true=x_true, metric=metric, guess=guess)


def _paper_setup(params: Mapping):
    robot = load_robot(params["robot"])
    T0 = np.asarray(params.get("T0", [40.0, 40.0, 40.0]), float)
    Tm = np.asarray(params.get("Tm", [80.0, 80.0, 80.0]), float)
    lam = int(params.get("lam", 60))
    noise = NoiseLevel(float(params.get("dl_std", DEFAULT_NOISE.dl_std)),
                       float(params.get("dsigma_std", DEFAULT_NOISE.dsigma_std)))
    return robot, T0, Tm, lam, noise


def _mc_errors(case: OrientationCase, noise: NoiseLevel, reps: int, rng: np.random.Generator) -> dict:
    """Monte Carlo of the calibration on ``reps`` noisy copies of the case's log."""
    p0 = case.acq.p0
    ep, ea, ok = [], [], 0
    for _ in range(reps):
        res = calibrate(case.robot, noisy_log(case.acq, noise, rng), guess=case.guess)
        if res.success:
            ok += 1
            ep.append(float(np.linalg.norm(res.p0[:3] - p0[:3])))
            ea.append(float(np.linalg.norm(res.p0[3:] - p0[3:])))
    ep_a = np.array(ep) if ep else np.array([np.nan])
    return {
        "mc_reps": reps, "mc_success": ok,
        "ep_median": float(np.median(ep_a)), "ep_p90": float(np.quantile(ep_a, 0.9)),
        "ep_rms": float(np.sqrt(np.mean(ep_a ** 2))),
        "ea_median": float(np.median(ea)) if ea else math.nan,
    }


_CASE_ERRORS = (AcquisitionError, KinematicsError, RobotFileError, ValueError, np.linalg.LinAlgError)


def orientation_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: one orientation, its conditioning and a Monte Carlo.

    params: ``robot`` (path), ``angles`` ((n, 3) rad), ``reps`` (noisy calibrations; 0:
    conditioning only), optional ``T0``, ``Tm``, ``lam``, ``dl_std``, ``dsigma_std``.

    Returns ``ok`` (the acquisition worked), ``error`` (why not, else ""), the metric of
    :func:`conditioning`, the smallest stability margin along the acquisition, the true
    p0 and sigma0, and the Monte Carlo statistics of |e_p| (m) and |e_eps| (rad).
    """
    robot, T0, Tm, lam, noise = _paper_setup(params)
    t = time.perf_counter()
    try:
        case = orientation_case(robot, params["angles"], T0, Tm, lam, noise, with_guess=params.get("reps", 0) > 0)
    except _CASE_ERRORS as exc:
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}"[:300]}
    out = {"ok": True, "error": "", **case.metric,
           "margin_min": float(case.acq.margin.min()),
           "clearance": axis_clearance(case.robot, case.acq.poses).tolist(),
           "sigma_range": np.ptp(case.acq.sigma, axis=0).tolist(),
           "p0": case.acq.p0.tolist(), "sigma0": case.acq.sigma0.tolist()}
    reps = int(params.get("reps", 0))
    if reps:
        out.update(_mc_errors(case, noise, reps, np.random.default_rng(seed)))
    out["task_s"] = time.perf_counter() - t
    return out


# -------------------------------------------------------------- joint optimisation

def _objective(robot, tilts, T0, Tm, lam, noise, bound, key, min_clearance):
    """log10 of metric ``key`` for the turned robot (tilts (n, 2) rad) and the metric;
    +inf (None) outside |tilt| <= bound, where the acquisition fails, or where a cable
    comes closer than ``min_clearance`` (rad) to its swivel axis."""
    if np.abs(tilts).max() > bound:
        return math.inf, None
    try:
        rob = rotate_pulleys(robot, tilts)
        acq = simulate_acquisition(rob, T0, Tm, lam)
        clear = axis_clearance(rob, acq.poses)
        if clear.min() < min_clearance:
            return math.inf, None
        x_true = np.concatenate([acq.sigma0, acq.l0, acq.poses[1:].ravel()])
        m = conditioning(rob, acq.to_log(), x_true, noise, p0=acq.p0)
    except _CASE_ERRORS:
        return math.inf, None
    m["clearance"] = clear.tolist()
    return math.log10(m[key]), m


def optimise_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: a Nelder-Mead search of the 2n tilt angles on log10 kappa.

    params: ``robot``, ``start`` ((n, 2) rad, the initial simplex's centre), ``step`` (rad,
    the initial simplex size), ``bound`` (rad, |tilt| allowed), ``maxfev``, ``key`` (the
    metric of :func:`conditioning` to minimise, default ``"kappa"``), ``min_clearance``
    (rad, default :data:`MIN_CLEARANCE`), and the acquisition parameters of
    :func:`orientation_task`. Infeasible orientations (see :func:`_objective`) count as
    +inf. Returns the best tilts, their metric, the evaluation count and the search
    history (log10 of the metric per evaluation, inf where infeasible).
    """
    import scipy.optimize

    robot, T0, Tm, lam, noise = _paper_setup(params)
    start = np.asarray(params["start"], float).reshape(robot.n, 2)
    bound = float(params.get("bound", math.radians(75)))
    step = float(params.get("step", math.radians(15)))
    key = str(params.get("key", "kappa"))
    min_clear = float(params.get("min_clearance", MIN_CLEARANCE))
    history: list[float] = []

    def f(z):
        v, _ = _objective(robot, z.reshape(robot.n, 2), T0, Tm, lam, noise, bound, key, min_clear)
        history.append(v)
        return v if math.isfinite(v) else 1e3

    z0 = start.ravel()
    simplex = np.vstack([z0] + [z0 + step * e for e in np.eye(z0.size)])
    t = time.perf_counter()
    res = scipy.optimize.minimize(f, z0, method="Nelder-Mead",
                                  options={"initial_simplex": simplex, "maxfev": int(params.get("maxfev", 150)),
                                           "xatol": math.radians(0.5), "fatol": 1e-3})
    best = res.x.reshape(robot.n, 2)
    _, metric = _objective(robot, best, T0, Tm, lam, noise, bound, key, min_clear)
    return {"tilts": best.tolist(), "key": key, "log10_value": float(res.fun), "nfev": int(res.nfev),
            "history": history, "metric": metric, "search_s": time.perf_counter() - t}


def spin_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: turning i_i, j_i about k_i (gamma) changes nothing.

    params: ``robot``, ``gamma`` ((n,) rad), ``reps``, and the acquisition parameters of
    :func:`orientation_task`. Simulates the acquisition on the paper's frames and on the
    turned ones, then calibrates ``reps`` noisy logs (the same draws) with both robots
    (each from its own Eq. (29) guess on the log's set-points).

    Returns the largest differences over the draws: ``dp0`` (max |p0' - p0|, m or rad),
    ``dposes`` (over the lam poses), ``dsigma0_shift`` (max |wrap(sigma0' - sigma0 +
    gamma)|, rad), ``dlog`` (max difference of the ideal increments of the two
    acquisitions), and both kappa values.
    """
    from .fgs import wrap_angle

    robot, T0, Tm, lam, noise = _paper_setup(params)
    gamma = np.asarray(params["gamma"], float)
    ang = np.zeros((robot.n, 3))
    ang[:, 2] = gamma
    a = orientation_case(robot, np.zeros((robot.n, 3)), T0, Tm, lam, noise)
    b = orientation_case(robot, ang, T0, Tm, lam, noise)
    dlog = max(float(np.abs(a.acq.dl - b.acq.dl).max()), float(np.abs(a.acq.dsigma - b.acq.dsigma).max()))
    rng = np.random.default_rng(seed)
    dp0 = dposes = dshift = 0.0
    for _ in range(int(params.get("reps", 5))):
        log = noisy_log(a.acq, noise, rng)
        ra = calibrate(a.robot, log, guess=a.guess)
        rb = calibrate(b.robot, log, guess=b.guess)
        if not (ra.success and rb.success):
            raise RuntimeError(f"calibration failed: {ra.message} / {rb.message}")
        dp0 = max(dp0, float(np.abs(ra.p0 - rb.p0).max()))
        dposes = max(dposes, float(np.abs(ra.poses - rb.poses).max()))
        dshift = max(dshift, float(np.abs(wrap_angle(rb.sigma0 - ra.sigma0 + gamma)).max()))
    return {"dp0": dp0, "dposes": dposes, "dsigma0_shift": dshift, "dlog": dlog,
            "kappa": a.metric["kappa"], "kappa_turned": b.metric["kappa"],
            "p0_std": a.metric["p0_std"], "p0_std_turned": b.metric["p0_std"]}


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


def basin_task(params: Mapping, seed: int) -> dict:
    """Task of the basin study: one draw of the start-tension error, every guess strategy.

    params: ``robot`` (path), ``size`` (the bound s of delta), ``strategies``, optional
    ``delta`` ((n,) a fixed error instead of a draw), ``T0``, ``Tm``, ``lam``. The log is
    the ideal acquisition from T0 (cached per process). delta_i ~ U(-s, s) independently,
    drawn from ``seed``.

    Returns ``delta`` and, per strategy ``S``: ``S.guess_ok``, ``S.success`` (the solver's
    flag), ``S.ep`` (|P0 - P0,true|, m; NaN without an answer), ``S.ok`` (guess built,
    success, and ep < :data:`SUCCESS_TOL`), ``S.nfev``, ``S.guess_ep`` (|P0,comp -
    P0,true|, m), ``S.error``.
    """
    robot, T0, Tm, lam, _ = _paper_setup(params)
    acq = _ideal_acquisition(str(params["robot"]), tuple(T0), tuple(Tm), lam)
    log = acq.to_log()
    rng = np.random.default_rng(seed)
    if params.get("delta") is not None:
        delta = np.asarray(params["delta"], float)
    else:
        s = float(params["size"])
        delta = rng.uniform(-s, s, size=robot.n)
    out: dict = {"delta": delta.tolist(), "delta_max": float(np.abs(delta).max())}
    for strat in params.get("strategies", GUESS_STRATEGIES):
        rec = {"guess_ok": False, "success": False, "ok": False, "ep": math.nan, "nfev": 0,
               "guess_ep": math.nan, "error": ""}
        try:
            g = make_guess(strat, robot, log, T0, delta)
            rec["guess_ok"] = True
            rec["guess_ep"] = float(np.linalg.norm(g.p0[:3] - acq.p0[:3]))
            res = calibrate(robot, log, guess=g, max_nfev=BASIN_MAX_NFEV)
            rec["success"] = bool(res.success)
            rec["nfev"] = int(res.nfev)
            if res.success:
                rec["ep"] = float(np.linalg.norm(res.p0[:3] - acq.p0[:3]))
                rec["ok"] = rec["ep"] < SUCCESS_TOL
            else:
                rec["error"] = res.message[:200]
        except _CASE_ERRORS as exc:
            rec["error"] = f"{type(exc).__name__}: {exc}"[:200]
        out.update({f"{strat}.{k}": v for k, v in rec.items()})
    return out


_ACQ_CACHE: dict = {}


def _ideal_acquisition(robot_path: str, T0: tuple, Tm: tuple, lam: int):
    key = (robot_path, T0, Tm, lam)
    if key not in _ACQ_CACHE:
        _ACQ_CACHE[key] = simulate_acquisition(load_robot(robot_path), np.array(T0), np.array(Tm), lam)
    return _ACQ_CACHE[key]

"""The calibration as one call: :func:`calibrate`, and what it returns, :class:`CalibrationResult`.

:func:`calibrate` is a short sequence of the pieces of this package: read and check the
log, build the residual model (:class:`~cdprlib.calibration.model.CalibrationProblem`),
build the guess of Eq. (29) (:func:`~cdprlib.calibration.guess.initial_guess`), solve
Eq. (21) (:data:`~cdprlib.calibration.solvers.SOLVERS`), then the start pose by Eq. (15)
(:func:`~cdprlib.calibration.start_pose.start_pose`), and turn the solver's record into
the result.

References: [IMC19]_, Secs. 3-5.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from ..fgs import wrap_angle
from ..logs import read_log
from ..rotation import canonical_angles
from .guess import CalibrationGuess, initial_guess
from .jacobians import STRATEGIES
from .model import CalibrationProblem
from .solvers import METHODS, SOLVERS, SolverRecord
from .start_pose import StartPose
from .start_pose import start_pose as solve_start_pose  # `start_pose` is an argument of calibrate

__all__ = ["JACOBIANS", "CalibrationResult", "calibrate"]

#: The Jacobian strategies by the names of ``calibrate(jacobian=...)``.
JACOBIANS = tuple(STRATEGIES)

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`. SI units, rad.

    When ``success`` is False the numbers are the last iterate, *not* an answer, and
    ``message`` says why; :meth:`to_json` then gives null for them.

    Attributes
    ----------
    sigma0 : (n,) start swivel angles, rad, wrapped to (-pi, pi].
    l0 : (n,) start cable lengths, m.
    p0 : (6,) start pose from sigma0, l0 by Eq. (15) (NaN when the NLLS did not converge), its
        angles canonical as the equilibria's: theta in [-pi/2, pi/2], phi and chi in (-pi, pi].
    poses : (lam, 6) p_1..p_lam.
    cost : 0.5 |G(X)|^2 at the solution (weighted if weights were given).
    nfev, njev : residual and Jacobian evaluations of the NLLS solver.
    time_s : wall time of the NLLS solve (Eq. 21) and the start-pose solve (Eq. 15), s;
        the guess and the reading of the log are not included.
    success : bool, converged (status > 0) and the start pose found; message : str.
    jac : CSR (lam (6 + n), 2n + 6 lam), the Jacobian (22) at the solution (the kind asked for).
    x : (2n + 6 lam,) the solution X; residual : (lam, 6 + n) G at it (``fun`` flat).
    status : the NLLS solver's code (:data:`cdprlib.lm.STATUS_MESSAGES`: > 0 converged,
        1 gtol, 2 ftol, 3 xtol, 5 zero residual; 0 evaluation limit; -1 stalled; -2 guess
        outside the model's domain).
    iterations : steps computed by the NLLS solver (one per normal-equation or
        trust-region solve, accepted or not; the same meaning on both paths).
    method, jacobian : what was used. guess : the :class:`CalibrationGuess`.
    p0_residual : |F| of Eq. (15) at p0. timings : {"nlls_s", "start_pose_s"}.
    """

    sigma0: np.ndarray
    l0: np.ndarray
    p0: np.ndarray
    poses: np.ndarray
    cost: float
    nfev: int
    njev: int
    time_s: float
    success: bool
    message: str
    jac: scipy.sparse.csr_matrix
    x: np.ndarray
    residual: np.ndarray
    status: int
    iterations: int
    method: str
    jacobian: str
    guess: CalibrationGuess
    p0_residual: float
    timings: dict = field(default_factory=dict)

    @property
    def fun(self) -> np.ndarray:
        """(lam (6 + n),) the residual G at x, flat (scipy's name)."""
        return np.asarray(self.residual).ravel()

    def to_json(self) -> dict:
        """``{"sigma0", "l0", "p0", "poses", "cost", "nfev", "njev", "time_s", "success", "message"}``;
        the four answers are null when ``success`` is False."""
        ok = bool(self.success)

        def ans(a):
            return np.asarray(a).tolist() if ok else None

        cost = float(self.cost)
        return {
            "sigma0": ans(self.sigma0), "l0": ans(self.l0), "p0": ans(self.p0), "poses": ans(self.poses),
            "cost": cost if math.isfinite(cost) else None,
            "nfev": int(self.nfev), "njev": int(self.njev), "time_s": float(self.time_s),
            "success": ok, "message": str(self.message),
        }


def _check_options(jacobian, method, tolerances) -> None:
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    for name, v in tolerances.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= _EPS):
            raise ValueError(f"{name} must be a finite number >= machine epsilon, got {v!r}")


def _canonical_pose(p: np.ndarray) -> np.ndarray:
    """p (6,) with its angles in the canonical form of the equilibria (theta in [-pi/2, pi/2], phi
    and chi in (-pi, pi]; :func:`cdprlib.rotation.canonical_angles`). Angles already in that
    range are kept bit for bit; NaN stays NaN."""
    p = np.array(p, dtype=float)
    phi, theta, chi = p[3:]
    if np.isfinite(p).all() and not (-np.pi < phi <= np.pi and -np.pi / 2 <= theta <= np.pi / 2
                                     and -np.pi < chi <= np.pi):
        p[3:] = canonical_angles(p[3:])
    return p


def _result(problem: CalibrationProblem, rec: SolverRecord, sp: StartPose | None, guess, method, jacobian,
            timings) -> CalibrationResult:
    """The :class:`CalibrationResult` of a solver record and its start pose."""
    s, P = problem.split_x(rec.x)
    n = problem.n
    if not rec.success:
        message, success, p0, p0_res = f"the least-squares solve (Eq. 21) did not converge: {rec.message}", False, \
            np.full(6, np.nan), math.nan
    elif not sp.success:
        message, success, p0, p0_res = (f"{rec.message}; but the start pose from sigma0, l0 (Eq. 15) did not "
                                        f"converge: {sp.message}"), False, _canonical_pose(sp.x), sp.residual
    else:
        message, success, p0, p0_res = f"{rec.message} (start pose by Eq. (15): |F| = {sp.residual:.2e})", True, \
            _canonical_pose(sp.x), sp.residual
    r = rec.fun if rec.fun is not None else np.full((problem.lam, problem.m), np.nan)
    return CalibrationResult(
        sigma0=wrap_angle(s[:n]), l0=np.array(s[n:]), p0=p0, poses=np.array(P), cost=float(rec.cost),
        nfev=int(rec.nfev), njev=int(rec.njev), time_s=timings["nlls_s"] + timings["start_pose_s"],
        success=bool(success), message=message, jac=rec.jac, x=np.array(rec.x), residual=np.array(r),
        status=int(rec.status), iterations=int(rec.iterations), method=method, jacobian=jacobian, guess=guess,
        p0_residual=p0_res, timings=timings,
    )


def calibrate(
    robot,
    log,
    *,
    guess_T0=None,
    start_pose=None,
    guess: CalibrationGuess | None = None,
    jacobian: str = "analytic",
    method: str = "schur",
    weights=None,
    split=None,
    ftol: float = 1e-12,
    xtol: float = 1e-12,
    gtol: float = 1e-12,
    max_nfev: int | None = None,
    starts: int = 400,
    seed: int = 0,
    progress: bool = False,
) -> CalibrationResult:
    """Calibrate the start pose from a measurement log (Secs. 3-4 of [IMC19]_).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog, or a path to a log file (read with :func:`cdprlib.logs.read_log`).
    guess_T0 : (n,) optional assumed start tension for the guess (see :func:`initial_guess`).
    start_pose : (6,) optional, picks the start equilibrium of the guess when ambiguous.
    guess : a precomputed :class:`CalibrationGuess` (then guess_T0 / start_pose are unused).
    jacobian : "analytic" (default), "fd" (dense finite differences) or "fd-sparse".
    method : "schur" (default, the arrow-structured damped Gauss-Newton) or "scipy"
        (least_squares, trf): the same problem, the same tolerances.
    weights : optional row weights, broadcastable to (lam, 6 + n); default unweighted. They
        weight Eq. (21) only; the start pose (Eq. 15) is solved unweighted.
    split : J_a columns of Eq. (13); default per robot.
    ftol, xtol, gtol, max_nfev : termination, as in scipy's least_squares (the tolerances
        are tighter than scipy's defaults so that ideal data reach a numerical zero).
    starts, seed : multi-start for the guess's start equilibrium.
    progress : progress bars on stderr (tqdm) of the guess's continuation over the set-points
        and of the solver's iterations; off by default (the library is quiet).

    Returns
    -------
    CalibrationResult. ``success`` is False (with the reason in ``message``) when the NLLS
    solver hit its evaluation limit or stalled, or when Eq. (15) for the start pose did not
    converge; such a result is not an answer.

    Raises
    ------
    ValueError for bad arguments or logs (LogError), AcquisitionError naming k when the
    guess cannot be built.
    """
    _check_options(jacobian, method, {"ftol": ftol, "xtol": xtol, "gtol": gtol})
    if isinstance(log, (str, os.PathLike)):
        log = read_log(log, robot=robot)
    problem = CalibrationProblem(robot, log, split=split, weights=weights)
    if guess is None:
        guess = initial_guess(robot, log, guess_T0=guess_T0, start_pose=start_pose, starts=starts, seed=seed,
                              progress=progress)
    elif guess.poses.shape != (log.lam + 1, 6):
        raise ValueError(f"guess has {guess.poses.shape[0] - 1} poses, the log has lam = {log.lam}")
    tol = dict(ftol=ftol, xtol=xtol, gtol=gtol)
    t0 = time.perf_counter()
    rec = SOLVERS[method](problem, guess.x, jacobian=jacobian, max_nfev=max_nfev, progress=progress, **tol)
    t1 = time.perf_counter()
    sp = None
    if rec.success:
        s, P = problem.split_x(rec.x)
        sp = solve_start_pose(problem, wrap_angle(s[:robot.n]), s[robot.n:], P, fallback=guess.p0, **tol)
    t2 = time.perf_counter()
    return _result(problem, rec, sp, guess, method, jacobian, {"nlls_s": t1 - t0, "start_pose_s": t2 - t1})


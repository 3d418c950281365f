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

from ..acquisition import MeasurementModel
from ..fgs import wrap_angle
from ..io.logs import read_log
from .diagnostics import Diagnostics, diagnose
from ..rotation import canonical_angles
from .guess import CalibrationGuess, initial_guess
from .search import SEARCH_STARTS, SearchSummary, pose_guess, search_guess
from .jacobians import STRATEGIES
from .model import CalibrationProblem
from .solvers import METHODS, SOLVERS, SolverRecord
from .start_pose import StartPose
from .start_pose import start_pose as solve_start_pose  # `start_pose` is an argument of calibrate

__all__ = ["JACOBIANS", "LOSSES", "GUESSES", "EQ29_STARTS", "IRLS_MAX_ROUNDS", "IRLS_TOL", "CalibrationResult",
           "calibrate"]

#: The guesses by the names of ``calibrate(guess=...)`` (or a :class:`CalibrationGuess`).
GUESSES = ("eq29", "search", "pose")
#: Default multi-start size of the start equilibrium of Eq. (29) (``starts=None``); the
#: search's default is :data:`cdprlib.calibration.search.SEARCH_STARTS`.
EQ29_STARTS = 400

#: The Jacobian strategies by the names of ``calibrate(jacobian=...)``.
JACOBIANS = tuple(STRATEGIES)


def _rho1(loss: str, z: np.ndarray) -> np.ndarray:
    """rho'(z) of scipy's robust losses (z = (r / c)^2): the weight of a row in the reweighting."""
    if loss == "linear":
        return np.ones_like(z)
    if loss == "soft_l1":  # rho = 2 ((1 + z)^(1/2) - 1)
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "huber":  # rho = z for z <= 1, 2 z^(1/2) - 1 above
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "cauchy":  # rho = ln(1 + z)
        return 1.0 / (1.0 + z)
    raise ValueError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")


def _rho(loss: str, z: np.ndarray) -> np.ndarray:
    if loss == "linear":
        return z
    if loss == "soft_l1":
        return 2.0 * (np.sqrt(1.0 + z) - 1.0)
    if loss == "huber":
        return np.where(z <= 1.0, z, 2.0 * np.sqrt(np.maximum(z, 1.0)) - 1.0)
    return np.log1p(z)


#: The robust losses of ``calibrate(loss=...)``, as scipy's least_squares names them.
LOSSES = ("linear", "soft_l1", "huber", "cauchy")

#: Rounds of reweighting allowed for a robust loss, and the change of the row weights
#: below which the reweighting has converged.
IRLS_MAX_ROUNDS, IRLS_TOL = 30, 1e-6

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
    cost : 0.5 ||G(X)||^2 at the solution (weighted if weights were given).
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
    method, jacobian : what was used. guess : the :class:`CalibrationGuess` (``guess.source``
        says which: ``"eq29"``, ``"pose"``, ``"search"``).
    p0_residual : ||F|| of Eq. (15) at p0. timings : {"guess_s" (when calibrate built the
        guess), "nlls_s", "start_pose_s", "diagnostics_s"}.
    search : the :class:`~cdprlib.calibration.search.SearchSummary` of a tension-free guess
        (``guess="search"`` or ``"pose"``), else None.
    sensors, estimate : the sensors used and the parameter groups estimated
        (:mod:`cdprlib.calibration.sensors`).
    parameters : {group: ndarray} the estimated parameter groups (e.g. ``"winch-scale"`` (n,),
        ``"swivel-axis"`` (2n,) [alpha_1, beta_1, ...] rad); empty when none is estimated.
    parameters_std : {group: ndarray} their standard deviations at the solution, from the
        evidence (``diagnostics.shared_std``: under the declared noise, the residuals' noise
        or the jackknife, ``uncertainty_source``); without diagnostics, the report at the
        solution's (:func:`cdprlib.calibration.identify.identifiability_report`, declared or
        default noise).
    identifiability_report : the report of the pre-check at the guess
        (:class:`cdprlib.calibration.identify.IdentifiabilityReport`), made when the sensors
        or the estimated groups differ from the paper's; else None.
    solution_report : the same report at the solution (its ``std`` gives ``parameters_std``
        and, without ``diagnostics``, the sigma0 / l0 standard deviations), or None.

    With sensors other than the paper's, sigma0 (without swivel encoders) or l0 (without
    winch encoders) are not unknowns of Eq. (21): they are then the values at p0 (of the
    robot corrected by the estimated groups), with the standard deviation that p0's (and
    the groups') carry to them.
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
    diagnostics: Diagnostics | None = None
    search: SearchSummary | None = None
    sensors: tuple = ("swivel", "length")
    estimate: tuple = ()
    parameters: dict = field(default_factory=dict)
    parameters_std: dict = field(default_factory=dict)
    identifiability_report: object = None
    solution_report: object = None

    def _diag(self, name, default=None):
        if self.diagnostics is None and self.solution_report is not None:
            rep = self.solution_report
            if name == "identifiable":
                return rep.identifiable
            if name == "condition_number":
                return rep.condition_number
            if name in ("sigma0_std", "l0_std"):
                v = rep.std.get(name[:-4])
                return np.full(len(self.l0), np.nan) if v is None else np.asarray(v)
            if name == "uncertainty_source":
                return rep.noise_source
        return default if self.diagnostics is None else getattr(self.diagnostics, name)

    @property
    def identifiable(self) -> bool | None:
        """The column-scaled Jacobian (22) is well conditioned enough (None without diagnostics)."""
        return self._diag("identifiable")

    @property
    def condition_number(self) -> float:
        """Condition number of the column-scaled Jacobian (22) at the solution."""
        return self._diag("condition_number", math.nan)

    @property
    def p0_std(self) -> np.ndarray:
        """(6,) the uncertainty of p0 (m, rad): its standard deviation (``uncertainty_source`` says
        from what) with the predicted bias ``p0_bias`` in quadrature (the root mean square error)."""
        return self._diag("p0_std", np.full(6, np.nan))

    @property
    def p0_bias(self) -> np.ndarray:
        """(6,) the bias of p0 to second order in the noise (m, rad; NaN without diagnostics)."""
        return self._diag("p0_bias", np.full(6, np.nan))

    @property
    def l0_std(self) -> np.ndarray:
        """(n,) standard deviation of l0, m."""
        return self._diag("l0_std", np.full(len(self.l0), np.nan))

    @property
    def sigma0_std(self) -> np.ndarray:
        """(n,) standard deviation of sigma0, rad."""
        return self._diag("sigma0_std", np.full(len(self.sigma0), np.nan))

    @property
    def uncertainty_source(self) -> str | None:
        """``"declared noise"``, ``"residuals"`` or ``"jackknife"``."""
        return self._diag("uncertainty_source")

    @property
    def residual_rms(self) -> dict | None:
        """RMS of the residuals per kind: ``{"swivel_rad", "length_m", "equilibrium"}``."""
        return self._diag("residual_rms")

    @property
    def outliers(self) -> list:
        """The sets k whose standardized residual exceeds the outlier threshold."""
        return self._diag("outliers", [])

    @property
    def consistent(self) -> bool | None:
        """The residuals agree with the declared noise (chi-square test)."""
        return self._diag("consistent")

    @property
    def admissible(self) -> bool | None:
        """Every cable tension of Eq. (12) at p0 and the solved poses is positive."""
        return self._diag("admissible")

    @property
    def min_tension(self) -> float:
        """The smallest of those tensions, N."""
        return self._diag("min_tension", math.nan)

    @property
    def fun(self) -> np.ndarray:
        """(lam (6 + n),) the residual G at x, flat (scipy's name)."""
        return np.asarray(self.residual).ravel()

    def to_json(self) -> dict:
        """``{"sigma0", "l0", "p0", "poses", "cost", "nfev", "njev", "time_s", "success", "message"}``
        and the evidence ``{"identifiable", "condition_number", "p0_std", "p0_bias", "l0_std", "sigma0_std",
        "uncertainty_source", "residual_rms", "outliers", "outlier_threshold", "consistent",
        "p_value", "admissible", "min_tension"}``, the guess ``{"guess", "search"}`` (``search``:
        :meth:`cdprlib.calibration.search.SearchSummary.to_json`, or null for the guess of Eq. 29 or a given one); the
        answers are null when ``success`` is False, and every non-finite number is null (the
        document is strict JSON)."""
        ok = bool(self.success)

        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        def arr(a, show=True):
            return [num(v) for v in np.asarray(a, float).ravel()] if show else None

        d = self.diagnostics
        out = {
            "sigma0": arr(self.sigma0, ok), "l0": arr(self.l0, ok), "p0": arr(self.p0, ok),
            "poses": np.asarray(self.poses).tolist() if ok else None,
            "cost": num(self.cost), "nfev": int(self.nfev), "njev": int(self.njev), "time_s": float(self.time_s),
            "success": ok, "message": str(self.message),
            "identifiable": None if d is None else bool(d.identifiable),
            "condition_number": None if d is None else num(d.condition_number),
            "p0_std": arr(self.p0_std, ok), "p0_bias": arr(self.p0_bias, ok), "l0_std": arr(self.l0_std, ok),
            "sigma0_std": arr(self.sigma0_std, ok),
            "uncertainty_source": self.uncertainty_source,
            "residual_rms": None if d is None else {k: num(v) for k, v in d.residual_rms.items()},
            "outliers": [] if d is None else [int(k) for k in d.outliers],
            "outlier_threshold": None if d is None else float(d.outlier_threshold),
            "consistent": None if d is None else bool(d.consistent),
            "p_value": None if d is None else num(d.p_value),
            "admissible": None if d is None else bool(d.admissible),
            "min_tension": None if d is None else num(d.min_tension),
            "guess": str(getattr(self.guess, "source", "eq29")),
            "search": None if self.search is None else self.search.to_json(),
            "sensors": list(self.sensors), "estimate": list(self.estimate),
            "parameters": {k: arr(v, ok) for k, v in self.parameters.items()},
            "parameters_std": {k: arr(v, ok) for k, v in self.parameters_std.items()},
            "identifiability": None if self.identifiability_report is None else self.identifiability_report.to_json(),
        }
        if self.diagnostics is None and self.solution_report is not None:
            out["identifiable"] = bool(self.solution_report.identifiable)
            out["condition_number"] = num(self.solution_report.condition_number)
            out["uncertainty_source"] = self.solution_report.noise_source
        return out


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
            timings, diag: Diagnostics | None = None, search: SearchSummary | None = None, pre=None,
            post=None) -> CalibrationResult:
    """The :class:`CalibrationResult` of a solver record, its start pose and its diagnostics
    (``pre``, ``post``: the identifiability reports at the guess and at the solution)."""
    s, P = problem.split_x(rec.x)
    n = problem.n
    finite = np.isfinite(rec.x).all() and (sp is None or np.isfinite(sp.x).all())
    if not rec.success:
        message, success, p0, p0_res = f"the least-squares solve (Eq. 21) did not converge: {rec.message}", False, \
            np.full(6, np.nan), math.nan
    elif not sp.success:
        message, success, p0, p0_res = (f"{rec.message}; but the start pose from sigma0, l0 (Eq. 15) did not "
                                        f"converge: {sp.message}"), False, _canonical_pose(sp.x), sp.residual
    else:
        message, success, p0, p0_res = f"{rec.message} (start pose by Eq. (15): |F| = {sp.residual:.2e})", True, \
            _canonical_pose(sp.x), sp.residual
        if diag is not None and not diag.identifiable:
            success = False
        if post is not None and not post.identifiable:
            success, message = False, message + "; " + post.reason
        if not finite:
            success, message = False, message + "; but the answer has non-finite numbers"
        if diag is not None and diag.notes:
            message = message + "; " + "; ".join(diag.notes)
    if search is not None:
        message = message + "; " + _search_sentence(search)
    r = rec.fun if rec.fun is not None else np.full((problem.lam, problem.m), np.nan)
    sh = problem.shared(s)
    sigma0, l0 = sh.get("sigma0"), sh.get("l0")
    if sigma0 is None or l0 is None:  # not unknowns with these sensors: their values at p0
        from ..kinematics import inverse_kinematics
        robot = problem.robot_at(s)
        at = inverse_kinematics(robot, p0[None], check=False) if robot is not None else None
        sigma0 = sigma0 if sigma0 is not None else (at.sigma[0] if at is not None else np.full(n, np.nan))
        l0 = l0 if l0 is not None else (at.l[0] if at is not None else np.full(n, np.nan))
    params = {g: np.array(sh[g]) for g in problem.estimate}
    params_std = {g: np.array(diag.shared_std[g]) if diag is not None and g in diag.shared_std
                  else (np.array(post.std[g]) if post is not None else np.full(sh[g].size, np.nan))
                  for g in problem.estimate}
    return CalibrationResult(
        sigma0=wrap_angle(sigma0), l0=np.array(l0), p0=p0, poses=np.array(P), cost=float(rec.cost),
        nfev=int(rec.nfev), njev=int(rec.njev), time_s=timings["nlls_s"] + timings["start_pose_s"],
        success=bool(success), message=message, jac=rec.jac, x=np.array(rec.x), residual=np.array(r),
        status=int(rec.status), iterations=int(rec.iterations), method=method, jacobian=jacobian, guess=guess,
        p0_residual=p0_res, timings=timings, diagnostics=diag, search=search, sensors=problem.sensors,
        estimate=problem.estimate, parameters=params, parameters_std=params_std, identifiability_report=pre,
        solution_report=post,
    )


def _search_sentence(sm: SearchSummary) -> str:
    """What the search found, for the result's message."""
    text = (f"guess by a search over {sm.starts} start pose(s) (seed {sm.seed}): {sm.reached_best} reached this "
            f"minimum, {sm.converged} converged, {sm.minima} distinct minim{'um' if sm.minima == 1 else 'a'}")
    if sm.next_best_cost is not None:
        text += (f"; the next best costs {sm.next_best_cost:.3g} with its start pose {sm.next_best_p0_distance:.3g} m "
                 f"and {sm.next_best_p0_angle:.3g} rad away")
    if sm.skipped_inadmissible:
        what = "minimum" if sm.skipped_inadmissible == 1 else "minima"
        text += f"; {sm.skipped_inadmissible} lower {what} skipped: not admissible (a cable would push)"
    if not sm.admissible:
        text += "; no admissible minimum was found: this one is the lowest"
    return text


def _guess(robot, log, problem, guess, guess_T0, start_pose, starts, seed, progress):
    """(CalibrationGuess, SearchSummary or None) for calibrate's ``guess`` (see there)."""
    if isinstance(guess, CalibrationGuess):
        if guess.poses.shape != (log.lam + 1, 6):
            raise ValueError(f"guess has {guess.poses.shape[0] - 1} poses, the log has lam = {log.lam}")
        return guess, None
    if guess is None:
        guess = "pose" if (start_pose is not None and not log.in_newtons) else "eq29"
    if not isinstance(guess, str) or guess not in GUESSES:
        raise ValueError(f"guess must be one of {', '.join(GUESSES)} or a CalibrationGuess, got {guess!r}")
    if starts is not None and (isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 0):
        raise ValueError(f"starts must be a non-negative integer, got {starts!r}")
    if guess == "eq29":
        g = initial_guess(robot, log, guess_T0=guess_T0, start_pose=start_pose,
                          starts=EQ29_STARTS if starts is None else starts, seed=seed, progress=progress)
        return g, None
    if guess_T0 is not None:
        raise ValueError(f"guess_T0 is the assumed start tension of the guess of Eq. (29); guess={guess!r} uses no "
                         "tension")
    if guess == "pose":
        if start_pose is None:
            raise ValueError("guess='pose' needs the start pose (start_pose=, --start-pose)")
        return pose_guess(robot, log, start_pose, problem=problem)
    return search_guess(robot, log, starts=SEARCH_STARTS if starts is None else starts, seed=seed, problem=problem,
                        start_pose=start_pose)


def _reweighted(robot, log, problem, rec, loss, f_scale, noise, weights, split, method, jacobian, max_nfev, tol):
    """Iteratively reweighted least squares for a robust loss (see :func:`calibrate`), from a plain solution."""
    from .identify import row_noise_std

    lam = problem.lam
    sd = row_noise_std(problem, noise, quantization=False)  # each kind of row's noise (declared, or defaults)
    c = np.where(sd > 0, f_scale * sd, np.inf)[None, :] * np.ones((lam, 1))  # F3 rows: never down-weighted
    base = np.ones((lam, problem.m)) if problem.w is None else problem.w
    omega = np.ones((lam, problem.m))
    nfev, njev = rec.nfev, rec.njev
    for _ in range(IRLS_MAX_ROUNDS):
        s, P = problem.split_x(rec.x)
        st = problem.evaluate(P, s)
        r = problem.residual_at(s, st, weighted=False) if st is not None else None
        if r is None:
            break
        new = _rho1(loss, (r / c) ** 2)
        if np.abs(new - omega).max() < IRLS_TOL:
            break
        omega = new
        problem = CalibrationProblem(robot, log, split=split, weights=base * np.sqrt(omega), sensors=problem.sensors,
                                     estimate=problem.estimate)
        rec = SOLVERS[method](problem, rec.x, jacobian=jacobian, max_nfev=max_nfev, **tol)
        nfev, njev = nfev + rec.nfev, njev + rec.njev
        if not rec.success:
            break
    else:
        rec.status, rec.message = 0, f"the reweighting of the {loss} loss did not settle in {IRLS_MAX_ROUNDS} rounds"
    s, P = problem.split_x(rec.x)
    st = problem.evaluate(P, s)
    r = problem.residual_at(s, st, weighted=False) if st is not None else None
    if r is not None:
        finite = np.isfinite(c)
        cs = np.where(finite, c, 1.0)
        rec.cost = float(0.5 * np.sum(np.where(finite, cs ** 2 * _rho(loss, (r / cs) ** 2), (r * base) ** 2)))
    rec.nfev, rec.njev = nfev, njev
    rec.message = f"{rec.message} ({loss} loss, f_scale {f_scale:g} sigma, reweighted)"
    return problem, rec


def calibrate(
    robot,
    log,
    *,
    guess_T0=None,
    start_pose=None,
    guess: CalibrationGuess | str | None = None,
    jacobian: str = "analytic",
    method: str = "schur",
    weights=None,
    noise: MeasurementModel | None = None,
    loss: str = "linear",
    f_scale: float = 3.0,
    diagnostics: bool = True,
    split=None,
    ftol: float = 1e-12,
    xtol: float = 1e-12,
    gtol: float = 1e-12,
    max_nfev: int | None = None,
    starts: int | None = None,
    seed: int = 0,
    progress: bool = False,
    sensors=None,
    estimate=(),
) -> CalibrationResult:
    """Calibrate the start pose from a measurement log (Secs. 3-4 of [IMC19]_).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog, or a path to a log file (read with :func:`cdprlib.logs.read_log`).
    guess : how to build the initial guess X_guess of Eq. (21):

        * ``"eq29"``: the guess of Eq. (29) (:func:`initial_guess`): the equilibria of the
          log's set-points (or of the schedule from ``guess_T0``), by continuation from the
          start equilibrium, which ``start_pose`` picks when it is ambiguous. It needs the T
          columns in newtons: ValueError for a log that is not (``log.tension_unit``).
        * ``"search"``: the tension-free search (:func:`cdprlib.calibration.search.search_guess`):
          ``starts`` seeded start poses (and ``start_pose`` as one more, if given), each
          solved, the lowest admissible minimum taken; ``result.search`` says what it found.
          The T columns are not read (any unit).
        * ``"pose"``: the same from ``start_pose`` alone (required), the tension-free guess of
          one start (:func:`cdprlib.calibration.search.pose_guess`).
        * None (default): ``"eq29"``, except for a log not in newtons with a ``start_pose``:
          ``"pose"`` (the start pose is then where to start, not which equilibrium to pick).
        * a precomputed :class:`CalibrationGuess` (then guess_T0, start_pose, starts are unused).
    guess_T0 : (n,) optional assumed start tension for the guess of Eq. (29) (see
        :func:`initial_guess`); ValueError with the tension-free guesses.
    start_pose : (6,) optional: with Eq. (29), the start equilibrium is the one reached from
        it (one static solve, its stability checked) instead of the multi-start that checks
        it is the only stable one (that multi-start runs once per process for a robot and
        T0: :func:`cdprlib.acquisition.start_equilibrium` keeps the pose it found, as Sec. 4
        computes it "off-line and just once"), or the pick when several are stable; with
        ``"pose"`` (or a log not in newtons), the start of the tension-free guess; with
        ``"search"``, one more start.
    jacobian : "analytic" (default), "fd" (dense finite differences) or "fd-sparse".
    method : "schur" (default, the arrow-structured damped Gauss-Newton) or "scipy"
        (least_squares, trf): the same problem, the same tolerances.
    weights : optional row weights, broadcastable to (lam, 6 + n); default unweighted (or,
        with ``noise``, :func:`cdprlib.uncertainty.measurement_weights` of it). They weight
        Eq. (21) only; the start pose (Eq. 15) is solved unweighted.
    noise : the declared measurement noise (a :class:`cdprlib.acquisition.MeasurementModel`:
        ``dl_std`` m, ``dsigma_std`` rad): it sets the weights (unless ``weights`` is given),
        standardizes the residuals and gives the uncertainty
        (:mod:`cdprlib.calibration.diagnostics`). Without it the residuals are
        standardized by :data:`~cdprlib.calibration.diagnostics.DEFAULT_NOISE` and the
        uncertainty comes from the residuals.
    loss, f_scale : a robust loss (:data:`LOSSES`: ``"soft_l1"``, ``"huber"``, ``"cauchy"``;
        default ``"linear"``, plain least squares) and its scale in standard deviations of
        the noise (declared, or the default one). Row i of the measured rows then costs
        c_i^2 rho((r_i / c_i)^2), c_i = f_scale x (the noise std of its kind); the static rows
        F3 are model equations and keep the plain square. Both solvers minimise it by
        iteratively reweighted least squares: each round solves Eq. (21) with the row
        weights multiplied by sqrt(rho'(z_i)) of the previous solution, warm-started, until
        the weights change by less than :data:`IRLS_TOL` (at most :data:`IRLS_MAX_ROUNDS`
        rounds; ``nfev`` and ``njev`` add up the rounds).
    diagnostics : compute the evidence (:func:`~cdprlib.calibration.diagnostics.diagnose`,
        a few milliseconds). Without it ``success`` only means converged, and the evidence
        attributes are None / NaN: for Monte Carlo studies of problems known to be
        identifiable.
    split : J_a columns of Eq. (13); default per robot.
    ftol, xtol, gtol, max_nfev : termination, as in scipy's least_squares (the tolerances
        are tighter than scipy's defaults so that ideal data reach a numerical zero).
    starts, seed : with Eq. (29), the multi-start of its start equilibrium (default
        :data:`EQ29_STARTS`); with ``"search"``, the number of start poses (default
        :data:`~cdprlib.calibration.search.SEARCH_STARTS`) and their seed.
    progress : progress bars on stderr (tqdm) of the guess's continuation over the set-points
        and of the solver's iterations; off by default (the library is quiet).
    sensors : the measurement blocks of the residual (:mod:`cdprlib.calibration.sensors`): a
        subset of ``("swivel", "length", "accelerometer", "tension")``, the equilibrium rows
        always. Default: swivel and length (Eqs. 18-19) when the log holds both, else what it
        holds (a log without dsigma_i columns is a robot without swivel encoders; acc_x,
        acc_y, acc_z columns add the accelerometer only when the swivel or length columns are
        missing, or when asked for). ``"tension"`` (load cells) is used only when asked for.
    estimate : parameter groups estimated with the start pose (``"winch-scale"``,
        ``"swivel-axis"``; :data:`cdprlib.calibration.sensors.PARAMETER_GROUPS`); the refused
        ones (:data:`~cdprlib.calibration.sensors.REFUSED_GROUPS`) raise ValueError with the reason.

    With sensors or groups other than the paper's, the choice is checked before solving
    (:func:`cdprlib.calibration.identify.precheck`: the count of equations and unknowns, then
    the scaled singular values of the Jacobian at the guess) and refused with an
    :class:`~cdprlib.calibration.sensors.IdentifiabilityError` (a ValueError) that says why;
    the report is ``result.identifiability_report``. Its evidence is
    :func:`~cdprlib.calibration.diagnostics.diagnose`'s, as for the paper's sensors (residuals
    per kind, outliers, the chi-square test, the uncertainty of the shared unknowns, of the
    estimated groups, ``result.parameters_std``, and of p0), with the same report at the
    solution (``result.solution_report``). The robust losses scale each kind of row by its
    noise (:func:`~cdprlib.calibration.identify.row_noise_std`).

    Returns
    -------
    CalibrationResult. ``success`` is False (with the reason in ``message``) when the NLLS
    solver hit its evaluation limit or stalled, when Eq. (15) for the start pose did not
    converge, or when the problem is not identifiable; such a result is not an answer. The
    evidence for an answer is in ``diagnostics`` (and the attributes it feeds).

    Raises
    ------
    ValueError for bad arguments or logs (LogError), for Eq. (29) on a log not in newtons, and
    when no start of the search converged; AcquisitionError naming k when the guess of
    Eq. (29) cannot be built.
    """
    _check_options(jacobian, method, {"ftol": ftol, "xtol": xtol, "gtol": gtol})
    if isinstance(log, (str, os.PathLike)):
        log = read_log(log, robot=robot)
    problem = CalibrationProblem(robot, log, split=split, sensors=sensors, estimate=estimate)
    if noise is not None and weights is None:
        if problem.default:
            from ..uncertainty import measurement_weights

            weights = measurement_weights(noise, robot.n)
        else:
            from .identify import sensor_weights

            weights = sensor_weights(problem, noise)
    if weights is not None:
        problem = CalibrationProblem(robot, log, split=split, weights=weights, sensors=sensors, estimate=estimate)
    general = not problem.default
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    if not (isinstance(f_scale, (int, float)) and math.isfinite(f_scale) and f_scale > 0):
        raise ValueError(f"f_scale must be a finite number > 0, got {f_scale!r}")
    tol = dict(ftol=ftol, xtol=xtol, gtol=gtol)
    tg = time.perf_counter()
    guess_problem = problem
    if general:  # the tension-free guesses search with the paper's sensors
        if isinstance(guess, str) and guess in ("search", "pose") or (
                guess is None and start_pose is not None and not log.in_newtons):
            if log.dl is None or log.dsigma is None:
                raise ValueError("the tension-free guesses (search, pose) need the swivel and length increments; "
                                 "this log lacks the " + ("dsigma_i" if log.dsigma is None else "dl_i")
                                 + " columns: use the guess of Eq. (29) (a log in newtons) or give a CalibrationGuess")
            guess_problem = CalibrationProblem(robot, log, split=split)
    guess, search = _guess(robot, log, guess_problem, guess, guess_T0, start_pose, starts, seed, progress)
    pre = None
    x0 = problem.x_from_guess(guess)
    if general:
        from .identify import precheck

        pre = precheck(problem, x0, noise)
    t0 = time.perf_counter()
    rec = SOLVERS[method](problem, x0, jacobian=jacobian, max_nfev=max_nfev, progress=progress, **tol)
    if loss != "linear" and rec.success:
        problem, rec = _reweighted(robot, log, problem, rec, loss, f_scale, noise, weights, split, method, jacobian,
                                   max_nfev, tol)
    t1 = time.perf_counter()
    sp = None
    if rec.success:
        s, P = problem.split_x(rec.x)
        if general:
            sp = solve_start_pose(problem, None, None, P, fallback=guess.p0, s=s, **tol)
        else:
            sp = solve_start_pose(problem, wrap_angle(s[:robot.n]), s[robot.n:], P, fallback=guess.p0, **tol)
    t2 = time.perf_counter()
    diag = post = None
    if diagnostics and rec.success and sp.success and rec.jac is not None:
        if general:
            from .identify import identifiability_report

            post = identifiability_report(problem, rec.x, noise, blocks=rec.blocks)
        diag = diagnose(problem, rec.x, rec.jac, sp.x, noise, blocks=rec.blocks)
    t3 = time.perf_counter()
    return _result(problem, rec, sp, guess, method, jacobian,
                   {"guess_s": t0 - tg, "nlls_s": t1 - t0, "start_pose_s": t2 - t1, "diagnostics_s": t3 - t2}, diag,
                   search, pre=pre, post=post)


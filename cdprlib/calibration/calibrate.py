"""The calibration as one call: :func:`calibrate`.

:func:`calibrate` is a short sequence of the pieces of this package: read and check the
log, build the residual of the chosen blocks
(:class:`~cdprlib.calibration.problem.CalibrationProblem`), build the guess (Eq. 29, or the
tension-free search), check identifiability before solving when the blocks are not the
paper's, solve Eq. (21) (:data:`~cdprlib.calibration.solver.SOLVERS`; a robust loss by
iterative reweighting), find the start pose by Eq. (15)
(:func:`~cdprlib.calibration.start_pose.start_pose`), gather the evidence
(:func:`~cdprlib.calibration.evidence.diagnose`), and return one
:class:`~cdprlib.calibration.result.CalibrationResult`.

References: [IMC19]_, Secs. 3-5.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from ..io.logs import read_log
from ..io.sets import repeated_sets, without_sets
from ..noise import DECLARED_RANGE, DEFAULT_NOISE, F3_WEIGHT, MeasurementModel, check_declared, row_std, row_weights
from .blocks import MEASUREMENTS
from .evidence import diagnose, plausible_limits, precheck
from .guess import CalibrationGuess, initial_guess
from .jacobians import STRATEGIES
from .prior import make_prior
from .problem import CalibrationProblem
from .result import CalibrationResult, make_result
from .search import SEARCH_STARTS, pose_guess, search_guess
from .solver import METHODS, SOLVERS
from .start_pose import start_pose as solve_start_pose  # `start_pose` is an argument of calibrate

__all__ = ["JACOBIANS", "LOSSES", "LOSS_SCALE_MIN", "GUESSES", "EQ29_STARTS", "IRLS_MAX_ROUNDS", "IRLS_TOL",
           "NEEDS_WEIGHTS", "calibrate", "calibration_problem"]

#: Sensors whose rows are always weighted (by the declared noise, or by
#: :data:`cdprlib.noise.DEFAULT_NOISE`): an inclinometer's and the load cells' rows are in
#: units the encoders' rows cannot be added to unweighted. The blocks whose ``NEEDS_WEIGHTS``
#: is True, in row order.
NEEDS_WEIGHTS = tuple(kind for kind, block in MEASUREMENTS.items() if block.NEEDS_WEIGHTS)

#: The guesses by the names of ``calibrate(guess=...)`` (or a :class:`CalibrationGuess`).
GUESSES = ("eq29", "search", "pose")
#: Default multi-start size of the start equilibrium of Eq. (29) (``starts=None``); the
#: search's default is :data:`cdprlib.calibration.search.SEARCH_STARTS`.
EQ29_STARTS = 400

#: The Jacobian strategies by the names of ``calibrate(jacobian=...)``.
JACOBIANS = tuple(STRATEGIES)

#: The robust losses of ``calibrate(loss=...)``, as scipy's least_squares names them.
LOSSES = ("linear", "soft_l1", "huber", "cauchy")

#: Rounds of reweighting allowed for a robust loss, and the change of the row weights
#: below which the reweighting has converged (it has also converged when a round lowers the
#: robust cost by less than ftol times itself). On the real GRAB run the weights settle
#: linearly: soft_l1, huber and cauchy need 80, 50 and 38 rounds there (30 were not enough).
IRLS_MAX_ROUNDS, IRLS_TOL = 200, 1e-6

#: The smallest scale of a robust loss, in standard deviations of the noise: below it every
#: residual of a clean log is an outlier, the reweighting weights every row down to nothing
#: (f_scale = 1e-6 ran 200 rounds, 20 s, to an unidentifiable answer).
LOSS_SCALE_MIN = 0.1

_EPS = np.finfo(float).eps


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


def _check_options(jacobian, method, loss, f_scale, tolerances) -> None:
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    for name, v in tolerances.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= _EPS):
            raise ValueError(f"{name} must be a finite number >= machine epsilon, got {v!r}")
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    if not (isinstance(f_scale, (int, float)) and math.isfinite(f_scale) and f_scale >= LOSS_SCALE_MIN):
        raise ValueError(f"f_scale (the robust loss's scale, in standard deviations of the noise) must be a finite "
                         f"number >= {LOSS_SCALE_MIN:g}: below it every residual is an outlier; got {f_scale!r}")


def _guess(robot, log, problem, guess, guess_T0, start_pose, starts, seed, progress, noise):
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
    if not problem.layout.paper:  # the tension-free guesses search with the paper's sensors
        if log.dl is None or log.dsigma is None:
            raise ValueError("the tension-free guesses (search, pose) need the swivel and length increments; "
                             "this log lacks the " + ("dsigma_i" if log.dsigma is None else "dl_i")
                             + " columns: use the guess of Eq. (29) (a log in newtons) or give a CalibrationGuess")
        problem = CalibrationProblem(robot, log, split=problem.split)
    if guess == "pose":
        if start_pose is None:
            raise ValueError("guess='pose' needs the start pose (start_pose=, --start-pose)")
        return pose_guess(robot, log, start_pose, problem=problem, noise=noise)
    return search_guess(robot, log, starts=SEARCH_STARTS if starts is None else starts, seed=seed, problem=problem,
                        start_pose=start_pose, noise=noise)


def _robust_cost(loss, r, c, base) -> float:
    """0.5 sum of c^2 rho((r / c)^2) over the measured rows (r unweighted, (lam, m)), plus the
    plain weighted square of the rows never down-weighted (c infinite: the F3 rows)."""
    finite = np.isfinite(c)
    cs = np.where(finite, c, 1.0)
    return float(0.5 * np.sum(np.where(finite, cs ** 2 * _rho(loss, (r / cs) ** 2), (r * base) ** 2)))


def _reweighted(problem, rec, loss, f_scale, noise, method, jacobian, max_nfev, tol):
    """Iteratively reweighted least squares for a robust loss (see :func:`calibrate`), from a plain solution.

    Each round solves Eq. (21) with the row weights sqrt(rho'(z)) of the previous solution: a
    majorize-minimize step, so the robust cost never rises. It has converged when the weights
    change by less than :data:`IRLS_TOL`, or when a round lowers the robust cost by less
    than ``ftol`` times itself (the answer then moves by less than the solver's own
    tolerance; on real logs with systematic residuals the weights settle only linearly, or
    trade places between rows of equal cost). It stops after :data:`IRLS_MAX_ROUNDS` rounds.
    """
    lam = problem.lam
    sd = row_std(problem.row_slices, problem.m, noise, quantization=False)  # each kind of row's noise
    c = np.where(sd > 0, f_scale * sd, np.inf)[None, :] * np.ones((lam, 1))  # F3 rows: never down-weighted
    base = np.ones((lam, problem.m)) if problem.w is None else problem.w
    omega = np.ones((lam, problem.m))
    nfev, njev = rec.nfev, rec.njev
    cost_prev = math.inf
    for _ in range(IRLS_MAX_ROUNDS):
        s, P = problem.split_x(rec.x)
        st = problem.evaluate(P, s)
        r = problem.residual_at(s, st, weighted=False) if st is not None else None
        if r is None:
            break
        cost = _robust_cost(loss, r, c, base)
        new = _rho1(loss, (r / c) ** 2)
        if np.abs(new - omega).max() < IRLS_TOL or cost_prev - cost <= tol["ftol"] * cost:
            break
        omega, cost_prev = new, cost
        problem = problem.with_weights(base * np.sqrt(omega))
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
        rec.cost = _robust_cost(loss, r, c, base)
    rec.nfev, rec.njev = nfev, njev
    rec.message = f"{rec.message} ({loss} loss, f_scale {f_scale:g} sigma, reweighted)"
    return problem, rec


def _f3_weight(noise, weights, equilibrium_std) -> float:
    """The weight of the F3 rows for a declared ``noise`` (checked: :func:`cdprlib.noise.check_declared`):
    1 / ``equilibrium_std``, or :data:`cdprlib.noise.F3_WEIGHT`; ValueError for an
    ``equilibrium_std`` without a declared noise (or with ``weights``) or out of range."""
    if noise is not None:
        check_declared(noise)
    if equilibrium_std is None:
        return F3_WEIGHT
    if noise is None or weights is not None:
        raise ValueError("equilibrium_std weights the F3 rows of a fit weighted by a declared noise: declare the "
                         "noise (and give no weights)")
    lo, hi = DECLARED_RANGE
    if isinstance(equilibrium_std, bool) or not isinstance(equilibrium_std, (int, float)) or not (
            lo <= equilibrium_std <= hi):
        raise ValueError(f"equilibrium_std must be a number within {lo:g} .. {hi:g} (N, N m), got {equilibrium_std!r}")
    return 1.0 / float(equilibrium_std)


def calibration_problem(robot, log, split=None, weights=None, noise=None, sensors=None, estimate=(), f3_weight=F3_WEIGHT,
                        prior=None) -> CalibrationProblem:
    """The problem of the chosen blocks, weighted by ``weights`` or, with a declared noise, by it
    (and ``f3_weight`` on the F3 rows), with the prior of its groups (:func:`cdprlib.calibration.prior.make_prior`;
    a prior needs rows in units of their noise: without weights or a declared noise, the
    weights of :data:`cdprlib.noise.DEFAULT_NOISE`; so too for the sensors of :data:`NEEDS_WEIGHTS`,
    whose rows are in other units than the encoders')."""
    problem = CalibrationProblem(robot, log, split=split, sensors=sensors, estimate=estimate)
    map_prior = make_prior(problem.layout, prior)
    mixed = any(x in NEEDS_WEIGHTS for x in problem.sensors)
    if weights is None and (noise is not None or map_prior is not None or mixed):
        weights = row_weights(problem.row_slices, problem.m, DEFAULT_NOISE if noise is None else noise, f3_weight)
    problem = problem if weights is None else problem.with_weights(weights)
    return problem if map_prior is None else problem.with_prior(map_prior)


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
    equilibrium_std: float | None = None,
    plausible: dict | None = None,
    prior: dict | None = None,
) -> CalibrationResult:
    """Calibrate the start pose from a measurement log (Secs. 3-4 of [IMC19]_).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog, or a path to a log file (read with :func:`cdprlib.io.logs.read_log`).
    guess : how to build the initial guess X_guess of Eq. (21):

        * ``"eq29"``: the guess of Eq. (29) (:func:`~cdprlib.calibration.guess.initial_guess`):
          the equilibria of the log's set-points (or of the schedule from ``guess_T0``), by
          continuation from the start equilibrium, which ``start_pose`` picks when it is
          ambiguous. It needs the T columns in newtons: ValueError for a log that is not
          (``log.tension_unit``).
        * ``"search"``: the tension-free search (:func:`cdprlib.calibration.search.search_guess`):
          rounds of ``starts`` seeded start poses (and ``start_pose`` as one more, if given),
          each solved, the lowest admissible minimum taken; ``result.search`` says what it
          found, and whether that minimum is ambiguous (then ``success`` is False and
          ``checks_failed`` holds ``ambiguous_minimum``). The T columns are not read (any unit).
        * ``"pose"``: the same from ``start_pose`` alone (required), the tension-free guess of
          one start (:func:`cdprlib.calibration.search.pose_guess`).
        * None (default): ``"eq29"``, except for a log not in newtons with a ``start_pose``:
          ``"pose"`` (the start pose is then where to start, not which equilibrium to pick).
        * a precomputed :class:`~cdprlib.calibration.guess.CalibrationGuess` (then guess_T0,
          start_pose, starts are unused).
    guess_T0 : (n,) optional assumed start tension for the guess of Eq. (29); ValueError with
        the tension-free guesses.
    start_pose : (6,) optional: with Eq. (29), the start equilibrium is the one reached from
        it (one static solve, its stability checked) instead of the multi-start that checks
        it is the only stable one (that multi-start runs once per process for a robot and
        T0: :func:`cdprlib.continuation.start_equilibrium` keeps the pose it found, as Sec. 4
        computes it "off-line and just once"), or the pick when several are stable; with
        ``"pose"`` (or a log not in newtons), the start of the tension-free guess; with
        ``"search"``, one more start.
    jacobian : "analytic" (default), "fd" (dense finite differences) or "fd-sparse".
    method : "schur" (default, the arrow-structured damped Gauss-Newton) or "scipy"
        (least_squares, trf): the same problem, the same tolerances.
    weights : optional row weights, broadcastable to (lam, m); default unweighted (or, with
        ``noise``, :func:`cdprlib.noise.row_weights` of it). They weight Eq. (21); the start
        pose (Eq. 15) is solved unweighted with the paper's sensors, weighted like a set
        otherwise (:mod:`cdprlib.calibration.start_pose`).
    noise : the declared measurement noise (a :class:`cdprlib.noise.MeasurementModel`:
        ``dl_std`` m, ``dsigma_std`` rad, ``acc_std``, ``tension_std``): it sets the weights
        (unless ``weights`` is given), standardizes the residuals and gives the uncertainty
        (:mod:`cdprlib.calibration.evidence`). Without it the residuals are standardized by
        :data:`cdprlib.noise.DEFAULT_NOISE` and the uncertainty comes from the residuals. Each
        declared standard deviation is 0 or within :data:`cdprlib.noise.DECLARED_RANGE`
        (ValueError otherwise: :func:`cdprlib.noise.check_declared`).
    equilibrium_std : with ``noise``, the tolerance of the exact equilibrium rows F3 (N for a
        force row, N m for a moment row): their weight is 1 / equilibrium_std (default
        1 / :data:`cdprlib.noise.F3_WEIGHT` = 1e-3, the reading of F3 as known to 1 mN m);
        ValueError without a declared noise, where the fit of Eq. (21) as printed weights
        every row by 1 (except with a sensor of :data:`NEEDS_WEIGHTS`: its rows, in N or in rad
        of another sensor, are weighted by :data:`cdprlib.noise.DEFAULT_NOISE`; unweighted, a
        load cell's newtons outweighed the encoders and moved p0 by 22 mm on a simulated run).
    loss, f_scale : a robust loss (:data:`LOSSES`: ``"soft_l1"``, ``"huber"``, ``"cauchy"``;
        default ``"linear"``, plain least squares) and its scale in standard deviations of
        the noise (declared, or the default one), at least :data:`LOSS_SCALE_MIN`. Row i of the measured rows then costs
        c_i^2 rho((r_i / c_i)^2), c_i = f_scale x (the noise std of its kind); the static rows
        F3 are model equations and keep the plain square. Both solvers minimise it by
        iteratively reweighted least squares: each round solves Eq. (21) with the row
        weights multiplied by sqrt(rho'(z_i)) of the previous solution, warm-started, until
        the weights change by less than :data:`IRLS_TOL` (at most :data:`IRLS_MAX_ROUNDS`
        rounds; ``nfev`` and ``njev`` add up the rounds).
    diagnostics : compute the evidence (:func:`~cdprlib.calibration.evidence.diagnose`, a few
        milliseconds). Without it ``success`` only means converged, and the evidence fields
        are None / NaN: for Monte Carlo studies of problems known to be identifiable.
    split : J_a columns of Eq. (13); default per robot.
    ftol, xtol, gtol, max_nfev : termination, as in scipy's least_squares (the tolerances
        are tighter than scipy's defaults so that ideal data reach a numerical zero).
    starts, seed : with Eq. (29), the multi-start of its start equilibrium (default
        :data:`EQ29_STARTS`); with ``"search"``, the start poses of a round (default
        :data:`~cdprlib.calibration.search.SEARCH_STARTS`) and their seed.
    progress : progress bars on stderr (tqdm) of the guess's continuation over the set-points
        and of the solver's iterations; off by default (the library is quiet).
    sensors : the measurement blocks of the residual (:mod:`cdprlib.calibration.blocks`): a
        subset of ``("swivel", "length", "accelerometer", "tension")``, the equilibrium rows
        always. Default: swivel and length (Eqs. 18-19) when the log holds both, else what it
        holds (a log without dsigma_i columns is a robot without swivel encoders; acc_x,
        acc_y, acc_z columns add the accelerometer only when the swivel or length columns are
        missing, or when asked for). ``"tension"`` (load cells) is used only when asked for.
    estimate : parameter groups estimated with the start pose (``"winch-scale"``,
        ``"swivel-axis"``; :data:`cdprlib.calibration.blocks.PARAMETER_GROUPS`); the refused
        ones (:data:`~cdprlib.calibration.blocks.REFUSED_GROUPS`) raise ValueError with the reason.
    plausible : {group: limit}, the plausible range of an estimated group (default
        :data:`cdprlib.calibration.evidence.PLAUSIBLE`: winch factors within 0.05 of 1, swivel
        axes tilted at most 5 degrees, 0.0873 rad), in the group's ``PLAUSIBLE_UNIT``. An
        estimate outside it is named in ``result.implausible`` (check ``implausible_parameter``):
        the group has absorbed something else the model misses.
    prior : {group: std or None}, Gaussian priors on estimated groups about their nominal
        values (:mod:`cdprlib.calibration.prior`): default each group's ``PRIOR`` (0.03 N m on
        each ``swivel-torque`` parameter; none on the others), None for no prior. With a prior
        the fit is the MAP, its rows weighted by the declared noise or by
        :data:`cdprlib.noise.DEFAULT_NOISE`; ``result.diagnostics.prior`` says how much of each
        parameter the prior decides and which groups are pushed against it.

    A set that repeats another one exactly, in every column (:func:`cdprlib.io.sets.repeated_sets`:
    a copied row, no new measurement), is left out of the fit and named in
    ``result.repeated_sets`` (check ``repeated_sets``); ``result.set_numbers`` then gives the
    log's k of each fitted set, so that the copies do not shrink the uncertainty.

    With sensors or groups other than the paper's, the choice is checked before solving
    (:func:`cdprlib.calibration.evidence.precheck`: the count of equations and unknowns, then
    the scaled singular values of the Jacobian at the guess) and refused with an
    :class:`~cdprlib.calibration.evidence.IdentifiabilityError` (a ValueError) that says why;
    the report is ``result.precheck``. The robust losses scale each kind of row by its noise
    (:func:`cdprlib.noise.row_std`).

    Returns
    -------
    CalibrationResult. ``success`` is False (with the reason in ``message``) when the NLLS
    solver hit its evaluation limit or stalled, when Eq. (15) for the start pose did not
    converge, when the problem is not identifiable, when the answer is not admissible (a
    cable would have to push at p0 or at a solved pose: the message names the set and the
    cable), or when the tension-free search's minimum is ambiguous
    (:mod:`cdprlib.calibration.search`); such a result is not an answer.

    Raises
    ------
    ValueError for bad arguments or logs (LogError), for Eq. (29) on a log not in newtons, and
    when no start of the search converged; AcquisitionError naming k when the guess of
    Eq. (29) cannot be built.
    """
    tol = dict(ftol=ftol, xtol=xtol, gtol=gtol)
    _check_options(jacobian, method, loss, f_scale, tol)
    f3_weight = _f3_weight(noise, weights, equilibrium_std)
    plausible_limits(plausible)  # checked before any work
    if isinstance(log, (str, os.PathLike)):
        log = read_log(log, robot=robot)
    problem = calibration_problem(robot, log, split, weights, noise, sensors, estimate, f3_weight, prior)  # checks the log
    repeats, set_numbers = repeated_sets(log), None
    if repeats:
        logged = log
        log, set_numbers = without_sets(log, [k for g in repeats for k in g[1:]])
        rows = np.array([0] + set_numbers)
        if weights is not None and np.ndim(weights) == 2 and np.shape(weights)[0] == logged.lam:
            weights = np.asarray(weights)[rows[1:] - 1]  # the fitted sets' rows
        if guess_T0 is not None and guess in (None, "eq29"):  # the schedule of Sec. 4 is the whole log's
            guess = initial_guess(robot, logged, guess_T0=guess_T0, start_pose=start_pose,
                                  starts=EQ29_STARTS if starts is None else starts, seed=seed, progress=progress)
            guess_T0 = None
        if isinstance(guess, CalibrationGuess) and guess.poses.shape[0] == logged.lam + 1:
            guess = CalibrationGuess(T=guess.T[rows], poses=guess.poses[rows], sigma0=guess.sigma0, l0=guess.l0,
                                     margin=guess.margin[rows], source=guess.source)
        problem = calibration_problem(robot, log, split, weights, noise, sensors, estimate, f3_weight, prior)
    tg = time.perf_counter()
    guess, search = _guess(robot, log, problem, guess, guess_T0, start_pose, starts, seed, progress, noise)
    x0 = problem.x_from_guess(guess)
    pre = None if problem.layout.paper else precheck(problem, x0, noise)
    t0 = time.perf_counter()
    rec = SOLVERS[method](problem, x0, jacobian=jacobian, max_nfev=max_nfev, progress=progress, **tol)
    if loss != "linear" and rec.success:
        problem, rec = _reweighted(problem, rec, loss, f_scale, noise, method, jacobian, max_nfev, tol)
    t1 = time.perf_counter()
    sp = None
    if rec.success:
        s, P = problem.split_x(rec.x)
        sp = solve_start_pose(problem, s, P, fallback=guess.p0, **tol)
    t2 = time.perf_counter()
    diag = None
    if diagnostics and rec.success and sp.success and rec.jac is not None:
        diag = diagnose(problem, rec.x, rec.jac, sp.x, noise, blocks=rec.blocks)
    t3 = time.perf_counter()
    timings = {"guess_s": t0 - tg, "nlls_s": t1 - t0, "start_pose_s": t2 - t1, "diagnostics_s": t3 - t2}
    return make_result(problem, rec, sp, guess, method, jacobian, timings, diag, search, pre=pre, plausible=plausible,
                       repeats=repeats, set_numbers=set_numbers, flags=log.flags)

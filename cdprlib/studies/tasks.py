"""The task functions of cdprlib's studies (run by :func:`cdprlib.studies.run_study`).

Each task is a top-level function ``task(params, seed) -> dict`` of JSON data, so that
Dask workers can import it by name; it reads its parameters from the ``params`` dict,
keeps what does not depend on the seed in a per-process cache, and calls the numeric
modules (:mod:`cdprlib.acquisition`, :mod:`cdprlib.calibration` and its evidence,
:mod:`cdprlib.design`). Random draws come from ``seed`` only (per repetition r of a task,
the seed ``SeedSequence(seed).spawn``-ed), so a task is a function of its parameters and
its seed.

* :func:`monte_carlo_task` - one noisy calibration (the uncertainty study, the Monte Carlo
  benchmark);
* :func:`design_spectrum_task` - the Jacobian spectrum and predicted covariance of one
  acquisition design (the identifiability study);
* :func:`orientation_task`, :func:`optimise_task`, :func:`spin_task` - the pulley-orientation
  study;
* :func:`basin_task` - the convergence-basin study.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping

import numpy as np

from ..acquisition import noisy_log, simulate_acquisition
from ..calibration import CalibrationProblem, calibrate, initial_guess
from ..calibration.evidence import jacobian_spectrum, predict_covariance
from ..continuation import AcquisitionError
from ..design import (
    CASE_ERRORS,
    GUESS_STRATEGIES,
    MIN_CLEARANCE,
    OrientationCase,
    axis_clearance,
    ideal_log,
    make_guess,
    orientation_case,
    orientation_objective,
    schedule,
)
from ..fgs import wrap_angle
from ..robot import load_robot
from ..rotation import rotation_distance
from ..noise import F3_WEIGHT, MeasurementModel, measurement_weights

__all__ = [
    "ENCODER_NOISE",
    "SUCCESS_TOL",
    "BASIN_MAX_NFEV",
    "repetition_seeds",
    "monte_carlo_case",
    "monte_carlo_task",
    "design_spectrum_task",
    "orientation_task",
    "optimise_task",
    "spin_task",
    "basin_task",
]


#: The noise of the pulley-orientation studies: encoder level, one count of the 16-bit swivel
#: encoders of Sec. 5.2 (2 pi / 2**16 = 9.6e-5 rad) and 10 micrometres on the lengths (the
#: 20-bit motor encoders resolve far less; 10 um stands for the winch model's repeatability).
ENCODER_NOISE = MeasurementModel(dl_std=1e-5, dsigma_std=2.0 * math.pi / 2**16)


def repetition_seeds(seed: int, reps: int) -> list[int]:
    """``reps`` independent seeds for the repetitions of one task, from the task's seed only."""
    return [int(s.generate_state(1, np.uint64)[0]) for s in np.random.SeedSequence(seed).spawn(reps)]


# ------------------------------------------------------------------- Monte Carlo

@functools.lru_cache(maxsize=16)
def monte_carlo_case(robot_file: str, T0: tuple, Tm: tuple, lam: int, guess_T0: tuple | None):
    """(robot, ideal Acquisition, CalibrationGuess) for one case, cached per process.

    The guess of Eq. (29) depends only on the set-points (and ``guess_T0``), not on the
    measured increments, so every noisy calibration of the case reuses it.
    """
    robot = load_robot(robot_file)
    acq = simulate_acquisition(robot, np.array(T0), np.array(Tm), int(lam))
    guess = initial_guess(robot, acq.to_log(), guess_T0=None if guess_T0 is None else np.array(guess_T0))
    return robot, acq, guess


def monte_carlo_task(params: Mapping, seed: int) -> dict:
    """One noisy calibration (a task function for :func:`cdprlib.studies.run_study`).

    params : ``robot`` (file path), ``T0``, ``Tm`` (N), ``lam``, ``guess_T0`` (N or None),
    ``dl_std`` (m), ``dsigma_std`` (rad), optional ``quantize``/``drum_radius``,
    ``weighting`` ("measurement": :func:`measurement_weights`, or "none": unweighted as in
    the paper), ``f3_weight`` (default :data:`cdprlib.noise.F3_WEIGHT`), ``tol`` (ftol = xtol = gtol of
    the solver, default 1e-10).

    Returns {"success", "e_p0" (6: p0,opt - p0), "e_sigma0", "e_l0" (n), "e_p" (norm of the position
    error, m), "e_rot" (rotation angle between the two orientations, rad), "nfev", "cost",
    "status", "p0_std" (6: the result's own standard deviation of p0, from the declared
    noise), "uncertainty_source"}. Errors are NaN when the calibration failed.
    """
    robot, acq, guess = monte_carlo_case(
        str(params["robot"]), tuple(map(float, params["T0"])), tuple(map(float, params["Tm"])), int(params["lam"]),
        None if params.get("guess_T0") is None else tuple(map(float, params["guess_T0"])))
    model = MeasurementModel(dl_std=float(params["dl_std"]), dsigma_std=float(params["dsigma_std"]),
                             quantize=bool(params.get("quantize", False)), drum_radius=params.get("drum_radius"))
    log = noisy_log(acq, model, seed)
    weighting = params.get("weighting", "measurement")
    if weighting == "measurement":
        w = measurement_weights(model, robot.n, float(params.get("f3_weight", F3_WEIGHT)))
    elif weighting == "none":
        w = np.ones(6 + robot.n)  # unweighted as in the paper; the noise is still declared below
    else:
        raise ValueError(f"weighting must be 'measurement' or 'none', got {weighting!r}")
    tol = float(params.get("tol", 1e-10))
    declared = model if model.dl_std > 0 and model.dsigma_std > 0 else None
    res = calibrate(robot, log, guess=guess, weights=w, noise=declared, ftol=tol, xtol=tol, gtol=tol)
    nan = [math.nan] * 6
    ok = bool(res.answered)
    e = (res.p0 - acq.p0) if ok else np.array(nan)
    return {
        "p0_std": [float(v) for v in res.p0_std] if ok else nan,
        "uncertainty_source": str(res.uncertainty_source) if ok else "",
        "success": ok,
        "e_p0": e.tolist(),
        "e_sigma0": (wrap_angle(res.sigma0 - acq.sigma0) if ok else np.full(robot.n, math.nan)).tolist(),
        "e_l0": (res.l0 - acq.l0 if ok else np.full(robot.n, math.nan)).tolist(),
        "e_p": float(np.linalg.norm(e[:3])) if ok else math.nan,
        "e_rot": float(rotation_distance(res.p0[3:], acq.p0[3:])) if ok else math.nan,
        "nfev": int(res.nfev), "cost": float(res.cost), "status": int(res.status),
    }


# ------------------------------------------------------------------ identifiability

def design_spectrum_task(params: Mapping, seed: int) -> dict:
    """One acquisition design (a task function for :func:`cdprlib.studies.run_study`).

    params : ``robot`` (file), ``T0`` (n,) N, ``Tm`` (a scalar: the same for every cable,
    N), ``lam``, ``kind`` / ``order`` / ``design_seed`` (:func:`schedule`), ``dl_std`` (m),
    ``dsigma_std`` (rad) of the noise model, optional ``check_final_jacobian`` with
    ``guess_T0`` (Sec. 4 design only). ``seed`` is not used (the design is deterministic).

    Follows the design's equilibria (:func:`ideal_log`) and, for the unweighted Jacobian
    (22) and the one weighted by :func:`measurement_weights`, both at X* (the solution of
    ideal data), returns the spectrum (:func:`jacobian_spectrum`), the predicted
    covariance of p0 (:func:`predict_covariance`) and the principal axis of its position
    block. A design whose equilibria cannot be followed gives ``{"feasible": False,
    "error": ...}``. With ``check_final_jacobian``, also calibrates the ideal log from the
    guess of ``guess_T0`` and returns the largest difference between the solver's final
    Jacobian and the one at X*, relative to the largest entry.
    """
    robot = load_robot(params["robot"])
    T0 = np.array(params["T0"], dtype=float)
    Tm = np.full(robot.n, float(params["Tm"]))
    lam = int(params["lam"])
    try:
        log, x, p0 = ideal_log(robot, *schedule(params["kind"], T0, Tm, lam, order=params.get("order"),
                                                seed=int(params.get("design_seed", 0))))
    except (AcquisitionError, ValueError) as exc:
        return {"feasible": False, "error": str(exc).splitlines()[0][:300]}
    model = MeasurementModel(dl_std=float(params["dl_std"]), dsigma_std=float(params["dsigma_std"]))
    w = measurement_weights(model, robot.n)
    P = x[2 * robot.n:].reshape(lam, 6)
    out = {"feasible": True, "error": "", "travel_m": float(np.ptp(P[:, :3], axis=0).max()),
           "travel_rad": float(np.ptp(P[:, 3:], axis=0).max())}
    for name, weights in (("unweighted", None), ("weighted", w)):
        A, B = CalibrationProblem(robot, log, weights=weights).blocks(x)
        sp = jacobian_spectrum(A, B)
        pr = predict_covariance(robot, log, x, p0, model, weights)
        ev, evec = np.linalg.eigh(pr.cov_p0[:3, :3])
        out[name] = {
            "singular_values": sp.singular_values.tolist(), "condition": sp.condition,
            "weakest_parts": sp.weakest_parts, "S_eigenvalues": sp.S_eigenvalues.tolist(),
            "S_condition": float(sp.S_eigenvalues[-1] / sp.S_eigenvalues[0]),
            "S_weakest": sp.S_weakest.tolist(), "S_weakest_p0": (pr.M @ sp.S_weakest).tolist(),
            "std_p0": pr.std_p0.tolist(), "rms_position_m": pr.rms_position_error,
            "rms_angle_rad": pr.rms_angle_error,
            "position_axis": evec[:, -1].tolist(), "position_axis_std_m": float(np.sqrt(ev[-1])),
        }
    if params.get("check_final_jacobian"):
        guess = initial_guess(robot, log, guess_T0=np.array(params["guess_T0"], dtype=float))
        res = calibrate(robot, log, guess=guess, weights=w)
        J_true = CalibrationProblem(robot, log, weights=w).jacobian(x).toarray()
        out["final_jacobian_rel_diff"] = float(np.abs(res.jac.toarray() - J_true).max() / np.abs(J_true).max())
        out["final_jacobian_success"] = bool(res.answered)
    return out


# ------------------------------------------------------------------ pulley orientation and basin

#: The success criterion of the basin study: ``|P0 - P0,true|`` below this (m), with success.
SUCCESS_TOL = 1e-3

#: Residual-evaluation limit of each calibration in the basin study (``max_nfev``).
BASIN_MAX_NFEV = 200


def _paper_setup(params: Mapping):
    robot = load_robot(params["robot"])
    T0 = np.asarray(params.get("T0", [40.0, 40.0, 40.0]), float)
    Tm = np.asarray(params.get("Tm", [80.0, 80.0, 80.0]), float)
    lam = int(params.get("lam", 60))
    noise = MeasurementModel(dl_std=float(params.get("dl_std", ENCODER_NOISE.dl_std)),
                             dsigma_std=float(params.get("dsigma_std", ENCODER_NOISE.dsigma_std)))
    return robot, T0, Tm, lam, noise


def _mc_errors(case: OrientationCase, noise: MeasurementModel, reps: int, seed: int) -> dict:
    """Monte Carlo of the calibration on ``reps`` noisy copies of the case's log (:func:`repetition_seeds`)."""
    p0 = case.acq.p0
    ep, ea, ok = [], [], 0
    for rep_seed in repetition_seeds(seed, reps):
        res = calibrate(case.robot, noisy_log(case.acq, noise, rep_seed), guess=case.guess, diagnostics=False)
        if res.answered:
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


def orientation_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: one orientation, its conditioning and a Monte Carlo.

    params: ``robot`` (path), ``angles`` ((n, 3) rad), ``reps`` (noisy calibrations; 0:
    conditioning only), optional ``T0``, ``Tm``, ``lam``, ``dl_std``, ``dsigma_std``.

    Returns ``ok`` (the acquisition worked), ``error`` (why not, else ""), the metric of
    :func:`cdprlib.calibration.evidence.identifiability.conditioning`, the smallest stability margin along the acquisition, the true
    p0 and sigma0, and the Monte Carlo statistics of ||e_p|| (m) and ||e_eps|| (rad).
    """
    robot, T0, Tm, lam, noise = _paper_setup(params)
    t = time.perf_counter()
    try:
        case = orientation_case(robot, params["angles"], T0, Tm, lam, noise, with_guess=params.get("reps", 0) > 0)
    except CASE_ERRORS as exc:
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}"[:300]}
    out = {"ok": True, "error": "", **case.metric,
           "margin_min": float(case.acq.margin.min()),
           "clearance": axis_clearance(case.robot, case.acq.poses).tolist(),
           "sigma_range": np.ptp(case.acq.sigma, axis=0).tolist(),
           "p0": case.acq.p0.tolist(), "sigma0": case.acq.sigma0.tolist()}
    reps = int(params.get("reps", 0))
    if reps:
        out.update(_mc_errors(case, noise, reps, seed))
    out["task_s"] = time.perf_counter() - t
    return out


def optimise_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: a Nelder-Mead search of the 2n tilt angles on log10 kappa.

    params: ``robot``, ``start`` ((n, 2) rad, the initial simplex's centre), ``step`` (rad,
    the initial simplex size), ``bound`` (rad, ||tilt|| allowed), ``maxfev``, ``key`` (the
    metric of :func:`cdprlib.calibration.evidence.identifiability.conditioning` to minimise, default ``"kappa"``), ``min_clearance``
    (rad, default :data:`cdprlib.design.MIN_CLEARANCE`), and the acquisition parameters of
    :func:`orientation_task`. Infeasible orientations (see :func:`cdprlib.design.orientation_objective`) count as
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
        v, _ = orientation_objective(robot, z.reshape(robot.n, 2), T0, Tm, lam, noise, bound, key, min_clear)
        history.append(v)
        return v if math.isfinite(v) else 1e3

    z0 = start.ravel()
    simplex = np.vstack([z0] + [z0 + step * e for e in np.eye(z0.size)])
    t = time.perf_counter()
    res = scipy.optimize.minimize(f, z0, method="Nelder-Mead",
                                  options={"initial_simplex": simplex, "maxfev": int(params.get("maxfev", 150)),
                                           "xatol": math.radians(0.5), "fatol": 1e-3})
    best = res.x.reshape(robot.n, 2)
    _, metric = orientation_objective(robot, best, T0, Tm, lam, noise, bound, key, min_clear)
    return {"tilts": best.tolist(), "key": key, "log10_value": float(res.fun), "nfev": int(res.nfev),
            "history": history, "metric": metric, "search_s": time.perf_counter() - t}


def spin_task(params: Mapping, seed: int) -> dict:
    """Task of the orientation study: turning i_i, j_i about k_i (gamma) changes nothing.

    params: ``robot``, ``gamma`` ((n,) rad), ``reps``, and the acquisition parameters of
    :func:`orientation_task`. Simulates the acquisition on the paper's frames and on the
    turned ones, then calibrates ``reps`` noisy logs (the same draws) with both robots
    (each from its own Eq. (29) guess on the log's set-points).

    Returns the largest differences over the draws: ``dp0`` (``max |p0' - p0|``, m or rad),
    ``dposes`` (over the lam poses), ``dsigma0_shift`` (``max |wrap(sigma0' - sigma0 + gamma)|``,
    rad), ``dlog`` (max difference of the ideal increments of the two
    acquisitions), and both kappa values.
    """
    robot, T0, Tm, lam, noise = _paper_setup(params)
    gamma = np.asarray(params["gamma"], float)
    ang = np.zeros((robot.n, 3))
    ang[:, 2] = gamma
    a = orientation_case(robot, np.zeros((robot.n, 3)), T0, Tm, lam, noise)
    b = orientation_case(robot, ang, T0, Tm, lam, noise)
    dlog = max(float(np.abs(a.acq.dl - b.acq.dl).max()), float(np.abs(a.acq.dsigma - b.acq.dsigma).max()))
    dp0 = dposes = dshift = 0.0
    for rep_seed in repetition_seeds(seed, int(params.get("reps", 5))):
        log = noisy_log(a.acq, noise, rep_seed)
        ra = calibrate(a.robot, log, guess=a.guess, diagnostics=False)
        rb = calibrate(b.robot, log, guess=b.guess, diagnostics=False)
        if not (ra.answered and rb.answered):
            raise RuntimeError(f"calibration failed: {ra.message} / {rb.message}")
        dp0 = max(dp0, float(np.abs(ra.p0 - rb.p0).max()))
        dposes = max(dposes, float(np.abs(ra.poses - rb.poses).max()))
        dshift = max(dshift, float(np.abs(wrap_angle(rb.sigma0 - ra.sigma0 + gamma)).max()))
    return {"dp0": dp0, "dposes": dposes, "dsigma0_shift": dshift, "dlog": dlog,
            "kappa": a.metric["kappa"], "kappa_turned": b.metric["kappa"],
            "p0_std": a.metric["p0_std"], "p0_std_turned": b.metric["p0_std"]}


def basin_task(params: Mapping, seed: int) -> dict:
    """Task of the basin study: one draw of the start-tension error, every guess strategy.

    params: ``robot`` (path), ``size`` (the bound s of delta), ``strategies``, optional
    ``delta`` ((n,) a fixed error instead of a draw), ``T0``, ``Tm``, ``lam``. The log is
    the ideal acquisition from T0 (cached per process). delta_i ~ U(-s, s) independently,
    drawn from ``seed``.

    Returns ``delta`` and, per strategy ``S``: ``S.guess_ok``, ``S.success`` (the solver's
    flag), ``S.ep`` (``|P0 - P0,true|``, m; NaN without an answer), ``S.ok`` (guess built,
    success, and ep < :data:`SUCCESS_TOL`), ``S.nfev``, ``S.guess_ep`` (``|P0,comp - P0,true|``,
    m), ``S.error``.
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
            res = calibrate(robot, log, guess=g, max_nfev=BASIN_MAX_NFEV, diagnostics=False)
            rec["success"] = bool(res.answered)
            rec["nfev"] = int(res.nfev)
            if res.answered:
                rec["ep"] = float(np.linalg.norm(res.p0[:3] - acq.p0[:3]))
                rec["ok"] = rec["ep"] < SUCCESS_TOL
            else:
                rec["error"] = res.message[:200]
        except CASE_ERRORS as exc:
            rec["error"] = f"{type(exc).__name__}: {exc}"[:200]
        out.update({f"{strat}.{k}": v for k, v in rec.items()})
    return out


_ACQ_CACHE: dict = {}


def _ideal_acquisition(robot_path: str, T0: tuple, Tm: tuple, lam: int):
    key = (robot_path, T0, Tm, lam)
    if key not in _ACQ_CACHE:
        _ACQ_CACHE[key] = simulate_acquisition(load_robot(robot_path), np.array(T0), np.array(Tm), lam)
    return _ACQ_CACHE[key]

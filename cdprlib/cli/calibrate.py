"""``cdpr calibrate``: the start pose from a measurement log (Eqs. 21, 15, 29); ``cdpr check-log``: its wiring check.

The subcommand reads the log, turns the options into the arguments of
:func:`cdprlib.calibration.calibrate` and prints its result; every choice of the method
(which initial guess, how many starts) is the library's: ``--guess`` is passed as given
(None when absent) and what was used is reported afterwards from the result
(``guess.source``, ``search``, ``timings["guess_s"]``). The log's noise floor
(:func:`cdprlib.calibration.evidence.noise_floor`, of the log as fitted: after ``--exclude``
and ``--start-as-set``) is computed here, said on stderr and reported in the JSON as
``noise_floor``; ``--noise from-repeats`` declares it as the noise. numpy and the library
are imported when the subcommand runs.
"""

from __future__ import annotations

import math
import sys

from .common import CLIError, floats, load_robot_arg, print_json

__all__ = ["cmd_calibrate", "cmd_check_log", "guess_sentence"]


def _read(args, robot):
    """(the log of ``--log``, its warnings printed as notices, with ``--exclude`` and then
    ``--start-as-set`` applied; the log's numbers of the sets that remain, or None)."""
    import warnings

    from ..io.logs import read_log, with_start_as_set
    from ..io.sets import without_sets

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(args.log, robot=robot)
    for w in caught:
        print(f"cdpr: notice: {w.message}", file=sys.stderr)
    kept = None
    if args.exclude:
        log, kept = without_sets(log, args.exclude)
        print(f"cdpr calibrate: sets k = {', '.join(map(str, args.exclude))} left out; the {log.lam} that remain are "
              f"numbered k = 1..{log.lam} in the output ('set_numbers' gives their numbers in the log)", file=sys.stderr)
    if args.start_as_set:
        log = with_start_as_set(log)
        print("cdpr calibrate: the start (k = 0) is also measurement set k = 1 of the fit; the log's sets "
              f"k = 1..{log.lam - 1} are k = 2..{log.lam} in the output", file=sys.stderr)
    return log, kept


def declared_noise(args, floor=None, sensors=()):
    """The declared noise of ``--sigma-*``, or of ``--noise from-repeats`` (the ``floor`` of the log
    for its ``sensors`` in the fit), a MeasurementModel, or None; CLIError for bad values, for
    conflicting options, and when the floor cannot be measured for a sensor of the fit (why)."""
    if getattr(args, "noise", None) == "from-repeats":
        return _noise_from_repeats(args, floor, sensors)
    if (args.sigma_length is None) != (args.sigma_swivel is None):
        raise CLIError("--sigma-length and --sigma-swivel go together: declare the noise of both sensors")
    sigmas = {"--sigma-length": args.sigma_length, "--sigma-swivel": args.sigma_swivel,
              "--sigma-acc": args.sigma_acc, "--sigma-tension": args.sigma_tension,
              "--sigma-incl": args.sigma_incl, "--sigma-load-cell": args.sigma_load_cell}
    for name, v in sigmas.items():
        if v is not None and not (math.isfinite(v) and v > 0):
            raise CLIError(f"{name} must be a finite number > 0, got {v}")
    if all(v is None for v in sigmas.values()):
        return None
    from ..noise import MeasurementModel

    return MeasurementModel(dl_std=args.sigma_length or 0.0, dsigma_std=args.sigma_swivel or 0.0,
                            acc_std=args.sigma_acc or 0.0, tension_std=args.sigma_tension or 0.0,
                            incl_std=args.sigma_incl or 0.0, load_cell_std=args.sigma_load_cell or 0.0)


def _noise_from_repeats(args, floor, sensors):
    """``--noise from-repeats``: the floor's noise of the swivel, length and accelerometer rows
    among ``sensors``, with ``--sigma-tension``, ``--sigma-incl`` and ``--sigma-load-cell`` for
    the other sensors (the floor has none)."""
    given = [name for name, v in (("--sigma-length", args.sigma_length), ("--sigma-swivel", args.sigma_swivel),
                                  ("--sigma-acc", args.sigma_acc)) if v is not None]
    if given:
        raise CLIError(f"--noise from-repeats declares the noise floor measured from the log's repeats as the noise; "
                       f"it cannot go with {', '.join(given)}, which declare it too: give one or the other")
    for name, v in (("--sigma-tension", args.sigma_tension), ("--sigma-incl", args.sigma_incl),
                    ("--sigma-load-cell", args.sigma_load_cell)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise CLIError(f"{name} must be a finite number > 0, got {v}")
    if floor is None:
        raise CLIError(f"--noise from-repeats: {args.log} has no swivel columns (dsigma_i): without them the log's "
                       "near-repeated poses cannot be told, and its noise floor cannot be measured")
    from dataclasses import replace

    from ..calibration.evidence.noise_floor import FLOOR_KINDS

    try:
        model = floor.to_noise([kind for kind in sensors if kind in FLOOR_KINDS])
    except ValueError as exc:
        raise CLIError(f"--noise from-repeats: {args.log}: {exc}; declare the noise with --sigma-length and "
                       "--sigma-swivel instead") from None
    return replace(model, tension_std=args.sigma_tension or 0.0, incl_std=args.sigma_incl or 0.0,
                   load_cell_std=args.sigma_load_cell or 0.0)


def _floor(args, log):
    """The noise floor of ``log`` (:func:`cdprlib.calibration.evidence.noise_floor`), with
    ``--repeat-tol``, said on stderr; None without swivel columns."""
    from ..calibration.evidence.noise_floor import noise_floor

    tol = args.repeat_tol
    if tol is not None and not (math.isfinite(tol) and tol > 0):
        raise CLIError(f"--repeat-tol must be a finite number > 0 rad, got {tol}")
    floor = noise_floor(log, swivel_tol=tol)
    if floor is None:
        print("cdpr calibrate: noise floor: none (the log has no swivel columns to find its repeats)", file=sys.stderr)
        return None
    stds = [f"{kind} {f.std:.3g} {f.unit}" if f.std is not None else f"{kind} not measurable"
            for kind, f in (("length", floor.length), ("swivel", floor.swivel), ("accelerometer", floor.accelerometer))
            if f is not None]
    print(f"cdpr calibrate: noise floor from {floor.n_groups} near-repeated pose(s) (swivel increments within "
          f"{floor.swivel_tol:g} rad: {floor.n_sets} sets, {floor.dof} degrees of freedom per cable): "
          + ", ".join(stds), file=sys.stderr)
    return floor


def _fit_sensors(args, log) -> tuple:
    """The sensors of the fit: ``--sensors``, else the library's default for the log (swivel and
    length when it holds both, else what it holds)."""
    from ..calibration import DEFAULT_SENSORS, check_sensors

    if args.sensors:
        return check_sensors(args.sensors)
    have = log.sensors
    return DEFAULT_SENSORS if all(x in have for x in DEFAULT_SENSORS) else have


def _group_values(texts, option: str, form: str, value):
    """{group: value(text)} of the ``GROUP=VALUE`` words of ``option``; CLIError naming ``form``
    for a malformed one (``value`` raises ValueError; the library checks the group and the value)."""
    out = {}
    for text in texts:
        name, eq, raw = text.partition("=")
        if not eq or not name.strip():
            raise CLIError(f"{option} takes {form}, got {text!r}")
        try:
            out[name.strip()] = value(raw.strip())
        except ValueError:
            raise CLIError(f"{option} takes {form}, got {text!r}") from None
    return out


def _limit(text: str) -> float:
    """A plausible limit: a number, or degrees with a ``deg`` suffix (in rad)."""
    return float(text[:-3]) * math.pi / 180.0 if text.endswith("deg") else float(text)


def _plausible(args):
    """{group: limit} of ``--plausible GROUP=LIMIT`` (a ``deg`` suffix for degrees), or None."""
    if not args.plausible:
        return None
    return _group_values(args.plausible, "--plausible", "GROUP=LIMIT (e.g. winch-scale=0.05, swivel-axis=5deg)",
                         _limit)


def prior_values(args):
    """{group: std or None} of ``--prior GROUP=STD`` (``none`` for no prior), or None."""
    if not args.prior:
        return None
    return _group_values(args.prior, "--prior", "GROUP=STD or GROUP=none (e.g. swivel-torque=0.03)",
                         lambda v: None if v.lower() == "none" else float(v))


def _unused_inputs(args, log, res) -> list[str]:
    """What the user gave that the calibration did not use: the log's columns of a sensor other
    than the default ones (accelerometer, inclinometer, load cells: by default they are used
    only without swivel or length data) and the --sigma-* of sensors not in the fit."""
    from ..calibration.blocks import DEFAULT_SENSORS, MEASUREMENTS

    used = set(res.sensors)
    notes = []
    for sensor in log.sensors:
        if sensor not in DEFAULT_SENSORS and sensor not in used:
            columns = ", ".join(MEASUREMENTS[sensor].row_names(log.n))  # the columns its block reads
            notes.append(f"the log's {sensor} columns ({columns}) are not used: with swivel and length data the "
                         "default sensors are those two; add them with --sensors "
                         + ",".join(list(res.sensors) + [sensor]))
    for option, sensor, value in (("--sigma-acc", "accelerometer", args.sigma_acc),
                                  ("--sigma-tension", "tension", args.sigma_tension),
                                  ("--sigma-incl", "inclinometer", args.sigma_incl),
                                  ("--sigma-load-cell", "load-cell", args.sigma_load_cell)):
        if value is not None and sensor not in used:
            notes.append(f"{option} is not used: the fit has no {sensor} rows (--sensors "
                         f"{','.join(res.sensors)})")
    return notes


def guess_sentence(res, guess_T0=None) -> str:
    """How the result's initial guess was made, from the result (``guess.source``, ``search``)."""
    source = str(getattr(res.guess, "source", "eq29"))
    if source == "eq29":
        return "initial guess (Eq. 29) by continuation" + (
            f" from guess T0 = {list(guess_T0)} N" if guess_T0 is not None else " over the log's set-points")
    if source == "search" and res.search is not None:
        return (f"initial guess by a search over {res.search.starts} start poses (seed {res.search.seed}; "
                "no tension used)")
    if source == "pose":
        return "initial guess from the start pose (no tension used)"
    return f"initial guess ({source})"


def _print_identifiability(rep) -> None:
    """The pre-check of a calibration with other sensors or estimated groups, on stderr."""
    std = "; ".join(f"{k} " + " ".join(f"{x:.2e}" for x in v) for k, v in rep.std.items())
    print(f"cdpr calibrate: identifiable at the guess with {', '.join(rep.sensors)}"
          + (f", estimating {', '.join(rep.estimate)}" if rep.estimate else "")
          + f": {rep.count['equations']} equations for {rep.count['unknowns']} unknowns, smallest scaled singular "
            f"value {rep.smallest:.2e}, condition number {rep.condition_number:.3g}; predicted std "
            f"({rep.noise_source}): {std}", file=sys.stderr)


def _print_answer(res, robot, args, log) -> None:
    """The converged result as text on stdout (without --json)."""
    print(f"robot {robot.name}, log {args.log}: lambda = {log.lam}")
    print("p0 [x y z phi theta chi]:", " ".join(f"{x:.6f}" for x in res.p0))
    print("sigma0 [rad]:", " ".join(f"{x:.6f}" for x in res.sigma0))
    print("l0 [m]:", " ".join(f"{x:.6f}" for x in res.l0))
    for g, v in res.parameters.items():
        std = " ".join(f"{x:.2e}" for x in res.parameters_std[g])
        print(f"{g}:", " ".join(f"{x:.8g}" for x in v), f"(std {std})")
    if res.evidence is None:
        print(f"sensors {', '.join(res.sensors)}; condition number {res.condition_number:.3g}; "
              f"cost {res.cost:.3e}, nfev {res.nfev}, njev {res.njev}, time {res.time_s * 1e3:.2f} ms")
        return
    print("p0 std [m, rad] (" + str(res.uncertainty_source) + "):", " ".join(f"{x:.2e}" for x in res.p0_std))
    print("sigma0 std [rad]:", " ".join(f"{x:.2e}" for x in res.sigma0_std) + "; l0 std [m]:",
          " ".join(f"{x:.2e}" for x in res.l0_std))
    rms = res.residual_rms
    labels = (("length_m", "lengths", " m"), ("swivel_rad", "swivel angles", " rad"),
              ("equilibrium", "equilibrium", ""), ("accelerometer_ms2", "accelerometer", " m/s^2"),
              ("tension_n", "tensions", " N"), ("inclinometer_rad", "inclinometer", " rad"), ("yaw_rad", "yaw", " rad"),
              ("load_cell_n", "load cells", " N"))
    text = ", ".join(f"{label} {rms[key]:.2e}{unit}" for key, label, unit in labels if key in rms)
    print(f"residual RMS: {text}; condition number {res.condition_number:.3g}; "
          f"consistent {res.consistent}; admissible {res.admissible} (min tension {res.min_tension:.3g} N)")
    if res.outliers:
        print("outlier sets k:", " ".join(map(str, res.outliers)))
    print(f"cost {res.cost:.3e}, nfev {res.nfev}, njev {res.njev}, time {res.time_s * 1e3:.2f} ms")


def cmd_calibrate(args) -> int:
    """Calibrate the start pose from a measurement log (Eqs. 21, 15, 29).

    Exit status (the contract: JSON ``checks_failed`` says which checks failed):

    * 0: an answer that passed every check: converged, identifiable, admissible and
      consistent with the noise (declared, or the default);
    * 1: no answer (not converged, not identifiable, a cable would have to push, no start of
      the tension-free search converged, or the minimum it chose is ambiguous: reached by
      fewer than :data:`cdprlib.calibration.multistart.MIN_REACHED` starts, or another
      minimum as good a fit within the noise is a different answer,
      :mod:`cdprlib.calibration.search`; the JSON then has success and answered false,
      the reason in message, and null answers);
    * 2: bad input;
    * 3: an answer that a check of the data warns about (``checks_failed``): its residuals
      are not consistent with the noise (``inconsistent``: the model does not explain the
      data, from a model error or a corrupted log; the uncertainty is then the jackknife's or
      the residuals', not the declared noise's alone), an estimated parameter group is
      outside its plausible range (``implausible_parameter``: it has absorbed something
      else) or pushed more than 2 standard deviations from its prior's mean
      (``against_prior``), or the log repeats sets exactly (``repeated_sets``: the copies were left out of
      the fit), or, with ``--model-spread``, the model's choices move p0 by more than its
      statistical uncertainty (``model_uncertainty``: ``p0_std_total`` includes them). The JSON
      carries the answer with its uncertainty, success false and answered true.
    """
    from ..calibration import SearchError, calibrate
    from ..calibration.calibrate import LOSS_SCALE_MIN

    robot = load_robot_arg(args)
    log, kept = _read(args, robot)
    guess_T0 = None if args.guess_T0 is None else floats(args.guess_T0, "--guess-T0", robot.n)
    start = None if args.start_pose is None else floats(args.start_pose, "--start-pose", 6)
    print(f"cdpr calibrate: {args.log}: n = {log.n}, lambda = {log.lam}", file=sys.stderr)
    floor = _floor(args, log)
    noise = declared_noise(args, floor, _fit_sensors(args, log))
    floor_json = None if floor is None else floor.to_dict()
    if not (math.isfinite(args.loss_scale) and args.loss_scale >= LOSS_SCALE_MIN):
        raise CLIError(f"--loss-scale must be a finite number >= {LOSS_SCALE_MIN:g} (standard deviations of the noise; "
                       f"below it every residual is an outlier), got {args.loss_scale}")
    try:
        res = calibrate(robot, log, guess=args.guess, guess_T0=guess_T0, start_pose=start, starts=args.starts,
                        seed=args.seed, jacobian=args.jacobian, method=args.method, noise=noise, loss=args.loss,
                        f_scale=args.loss_scale,
                        progress=sys.stderr.isatty() if args.progress is None else args.progress,
                        sensors=args.sensors, estimate=args.estimate or (), equilibrium_std=args.sigma_equilibrium,
                        plausible=_plausible(args), prior=prior_values(args))
    except SearchError as exc:  # no answer, not bad input: exit 1, and the JSON says why
        print(f"cdpr calibrate: NO ANSWER: {exc}", file=sys.stderr)
        if args.json:
            print_json({"success": False, "answered": False, "message": str(exc), "checks_failed": ["search_failed"],
                        "guess": "search",
                        "p0": None, "sigma0": None, "l0": None, "excluded": list(args.exclude or []),
                        "noise_floor": floor_json})
        else:
            print(f"no answer: {exc}")
        return 1
    for note in _unused_inputs(args, log, res):
        print(f"cdpr calibrate: notice: {note}", file=sys.stderr)
    if res.precheck is not None:
        _print_identifiability(res.precheck)
    print(f"cdpr calibrate: {guess_sentence(res, None if guess_T0 is None else guess_T0.tolist())}, "
          f"{res.timings.get('guess_s', 0.0) * 1e3:.1f} ms; Eq. (21) solved ({args.method}, {args.jacobian} "
          "Jacobian)", file=sys.stderr)
    words = {"inconsistent": "NOT CONSISTENT WITH THE NOISE", "implausible_parameter": "AN IMPLAUSIBLE PARAMETER",
             "against_prior": "A PARAMETER PUSHED AGAINST ITS PRIOR",
             "repeated_sets": "REPEATED SETS LEFT OUT"}
    warned = [words.get(c, c.upper()) for c in res.checks_failed] if res.answered else []
    verdict = ("converged" if res.success else
               "converged, BUT " + ", ".join(warned) if res.answered else
               "NOT IDENTIFIABLE" if res.identifiable is False else
               "NOT ADMISSIBLE" if res.admissible is False else
               "AMBIGUOUS MINIMUM" if "ambiguous_minimum" in res.checks_failed and res.converged else "NOT CONVERGED")
    print(f"cdpr calibrate: {verdict}: cost {res.cost:.3e}, "
          f"{res.nfev} residual / {res.njev} Jacobian evaluations, {res.time_s * 1e3:.1f} ms: {res.message}",
          file=sys.stderr)
    ms = _model_spread(args, robot, log, res, noise)
    if args.json:
        doc = _with_spread(res.to_json(), ms)
        doc["excluded"] = list(args.exclude or [])
        doc["noise_floor"] = floor_json
        if kept is not None:  # the fitted sets' numbers in the log before --exclude
            fitted = doc["set_numbers"] or range(1, len(kept) + 1)
            doc["set_numbers"] = [kept[k - 1] for k in fitted]
        print_json(doc)
    elif res.answered:
        _print_answer(res, robot, args, log)
    else:
        print(f"{verdict.lower()}: {res.message}")
    if not res.answered:
        return 1
    return 0 if res.success and not (ms is not None and ms.dominates) else 3


def _model_spread(args, robot, log, res, noise):
    """With ``--model-spread`` and an answer: the refits of :func:`cdprlib.calibration.model_spread.model_spread`,
    said on stderr; else None."""
    if not (args.model_spread and res.answered):
        return None
    from ..calibration.model_spread import model_spread

    ms = model_spread(robot, log, res, noise=noise)
    print(f"cdpr calibrate: model spread: {ms.sentence()}", file=sys.stderr)
    return ms


def _with_spread(doc: dict, ms) -> dict:
    """The JSON ``doc`` with the model spread: ``model_spread``, ``p0_std_total`` and, when the
    model's part dominates, the check ``model_uncertainty`` (exit 3)."""
    doc["model_spread"] = None if ms is None else ms.to_json()
    if ms is not None:
        doc["p0_std_total"] = ms.to_json()["total_std"]
        if ms.dominates:
            doc["checks_failed"] = list(doc["checks_failed"]) + ["model_uncertainty"]
            doc["success"] = False
    return doc


def cmd_check_log(args) -> int:
    """Does the log's labelling of the cables fit best? (:mod:`cdprlib.calibration.wiring`)

    Exit status: 0 the log's own labelling fits clearly best; 3 another labelling fits
    better (the likely wiring is named) or comes within ``--factor`` of its cost
    (``ambiguous_cable_order``: the data barely tell them apart); 1 the log's own labelling
    has no answer and none fits better; 2 bad input.
    """
    from ..calibration.wiring import wiring_check

    robot = load_robot_arg(args)
    log, _ = _read(args, robot)
    start = None if args.start_pose is None else floats(args.start_pose, "--start-pose", 6)
    print(f"cdpr check-log: {args.log}: n = {log.n}, lambda = {log.lam}: refitting every labelling of the cables",
          file=sys.stderr)
    check = wiring_check(robot, log, factor=args.factor, guess=args.guess, start_pose=start, seed=args.seed,
                         noise=declared_noise(args), progress=sys.stderr.isatty() if args.progress is None else args.progress)
    own = check.as_logged
    if args.json:
        print_json(check.to_json())
    else:
        print(f"{'labelling':42s} {'cost':>11s} {'/ logged':>9s} {'p0 shift':>18s}  converged")
        for lab in [own] + check.others:
            ratio = lab.cost / own.cost if own.success and own.cost > 0 else float("nan")
            shift = (f"{lab.shift_m * 1e3:8.1f} mm {math.degrees(lab.shift_rad):5.1f} deg"
                     if math.isfinite(lab.shift_m) else "")
            print(f"{lab.label:42s} {lab.cost:11.4g} {ratio:9.3g} {shift:>18s}  {lab.success}")
    if check.better:
        lab, more = check.better[0], len(check.better) - 1
        print(f"cdpr check-log: WIRING: '{lab.label}' fits better than the log as labelled (cost {lab.cost:.4g} "
              f"against {own.cost:.4g})" + (f"; {more} other labelling(s) fit better too" if more else ""),
              file=sys.stderr)
    if check.ambiguous:
        print(f"cdpr check-log: AMBIGUOUS CABLE ORDER: {', '.join(repr(o.label) for o in check.ambiguous)} within "
              f"a factor {check.factor:g} of the log's cost: the data barely tell the labellings apart",
              file=sys.stderr)
    if check.better or check.ambiguous:
        return 3
    return 0 if own.success else 1

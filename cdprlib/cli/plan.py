"""``cdpr plan``: plan the acquisition (:mod:`cdprlib.planning`), or with ``--log`` propose its next set-point.

The plan (``--out``, :mod:`cdprlib.io.plan`) and the report (``--report``, JSON; ``--json``
prints it) are checked before the planning (neither may be an input or the other) and
written both or neither. Exit status: 0 when the target is met (offline), or when the
next set-point is proposed or the acquisition can stop (``--log``); 3 when the plan is
written but the target cannot be met within the limits (the report gives the best std
reached and why); 1 when no safe plan can start (an unsafe or ambiguous start, no safe
candidate); 2 for bad input. numpy and the library are imported when the subcommand runs.
"""

from __future__ import annotations

import json
import math
import sys

from .calibrate import declared_noise, prior_values
from .common import CLIError, floats, load_robot_arg, non_finite, print_json
from .outputs import check_outputs, write_outputs

__all__ = ["cmd_plan"]


def _per_cable(values, name: str, n: int):
    """One value per cable (or one for all) of option ``name``, as an (n,) array."""
    import numpy as np

    arr = floats(values, name)
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise CLIError(f"{name} takes 1 or {n} values, got {arr.size}")
    return arr


def _words(text) -> tuple:
    return tuple(w for w in (text or "").replace(",", " ").split() if w)


def _inputs(args, robot):
    """(T0, limits, target, model, declared, calib, time_model, log) of the options; CLIError for bad ones."""
    import numpy as np

    from ..io.logs import read_log
    from ..noise import DEFAULT_NOISE
    from ..planning import SafetyLimits, Target, TimeModel
    from ..planning.information import PLAN_SENSORS

    n = robot.n
    sensors = _words(args.sensors)
    bad = [s for s in sensors if s not in PLAN_SENSORS]
    if bad or not sensors:
        raise CLIError(f"--sensors takes a list among {', '.join(PLAN_SENSORS)}, got {args.sensors!r}")
    box = None if args.box is None else (floats(args.box[:3], "--box"), floats(args.box[3:], "--box"))
    if not (math.isfinite(args.min_clearance) and 0.0 <= args.min_clearance < 90.0):
        raise CLIError(f"--min-clearance must be an angle in [0, 90) deg, got {args.min_clearance}")
    if not (math.isfinite(args.min_tension_z) and args.min_tension_z >= 0.0):
        raise CLIError(f"--min-tension-z must be a finite number >= 0, got {args.min_tension_z}")
    limits = SafetyLimits.make(n, _per_cable(args.tension_min, "--tension-min", n),
                               _per_cable(args.tension_max, "--tension-max", n), box, math.radians(args.min_clearance),
                               args.min_tension_z)
    target = Target(*(float(v) for v in args.target_p0_std))
    for name, v in (("--settle-s", args.settle_s), ("--s-per-newton", args.s_per_newton)):
        if not (math.isfinite(v) and v >= 0):
            raise CLIError(f"{name} must be a finite number >= 0, got {v}")
    model = declared_noise(args)
    declared = model is not None
    model = DEFAULT_NOISE if model is None else model
    log = None
    if args.log is not None:
        log = read_log(args.log, robot)
        if not log.in_newtons:
            raise CLIError(f"--log: the plan needs the set-points in N; {args.log}'s are in {log.tension_unit!r}")
        if args.T0 is not None and not np.allclose(floats(args.T0, "--T0", n), log.T[0], rtol=0, atol=1e-9):
            raise CLIError(f"--T0 differs from the start row of {args.log}; leave it out with --log")
        T0 = log.T[0]
    elif args.T0 is None:
        raise CLIError("--T0 is required (or --log, whose start row gives it)")
    else:
        T0 = floats(args.T0, "--T0", n)
    calib = {"sensors": sensors, "estimate": _words(args.estimate), "prior": prior_values(args)}
    return T0, limits, target, model, declared, calib, TimeModel(args.settle_s, args.s_per_newton), log


def _calibrated(robot, log, model, calib) -> dict:
    """The evidence of the log measured so far: its calibration's p0, p0_std and failed checks."""
    from ..calibration import calibrate

    res = calibrate(robot, log, noise=model, **calib)
    return {"p0": res.p0.tolist(), "p0_std": res.p0_std.tolist(), "success": bool(res.success),
            "checks_failed": list(res.checks_failed)}


def _print_summary(plan, rep, args) -> None:
    std = plan.rmse_p0
    pos, ang = float(max(std[:3])), float(max(std[3:]))
    print(f"cdpr plan: {plan.sets} sets ({plan.measured} measured, {plan.sets - plan.measured} planned); predicted "
          f"p0 std (with bias) {pos * 1e3:.4g} mm, {math.degrees(ang):.4g} deg against the target "
          f"{plan.target.position * 1e3:.4g} mm, {math.degrees(plan.target.angle):.4g} deg: {plan.reason}; "
          f"{plan.seconds:.0f} s", file=sys.stderr)
    if rep["min_swivel_clearance_rad"] is not None:
        print(f"cdpr plan: smallest swivel clearance {math.degrees(rep['min_swivel_clearance_rad']):.3g} deg, smallest "
              f"stability margin {rep['min_stability_margin']:.4g}, smallest tension determinacy "
              f"{'not finite' if rep['min_tension_z'] is None else format(rep['min_tension_z'], '.3g')}",
              file=sys.stderr)
    if args.out:
        print(f"cdpr plan: plan written to {args.out}", file=sys.stderr)


def cmd_plan(args) -> int:
    """Plan the acquisition (or its next set-point) and write the plan and the report."""
    import numpy as np

    from ..io.plan import format_plan
    from ..planning import PlanningError, plan_acquisition

    check_outputs([("--out", args.out), ("--report", args.report)], [("--robot", args.robot), ("--log", args.log)])
    robot = load_robot_arg(args)
    T0, limits, target, model, declared, calib, time_model, log = _inputs(args, robot)
    if not declared:
        print(f"cdpr plan: no noise declared (--sigma-*): planning for the default noise {model.to_json()}",
              file=sys.stderr)
    try:
        plan = plan_acquisition(robot, T0, limits, model, target, time_model=time_model, max_sets=args.max_sets,
                                measured=None if log is None else log.T[1:], max_new=None if log is None else 1,
                                random=args.candidates, seed=args.seed, start_pose=args.start_pose, **calib)
    except PlanningError as exc:
        print(f"cdpr plan: no plan: {exc}", file=sys.stderr)
        return 1
    rep = plan.report() | {"noise": model.to_json(), "noise_declared": declared, "sensors": list(calib["sensors"]),
                           "estimate": list(calib["estimate"])}
    if log is not None:
        nxt = plan.T[-1].tolist() if plan.sets > plan.measured else None
        rep |= {"sequential": {"measured_sets": log.lam, "stop": plan.met and nxt is None, "next_setpoint": nxt,
                               "calibration": _calibrated(robot, log, model, calib)}}
    bad = non_finite(rep)
    if bad is not None:
        raise CLIError(f"the report is not finite: {bad[0]} = {bad[1]!r}")
    files = []
    if args.out:
        notes = [f"plan for {args.robot}: {plan.reason}", f"target p0 std {target.position:g} m, {target.angle:g} rad"]
        files.append((args.out, format_plan(np.asarray(plan.T), comment_lines=notes)))
    if args.report:
        files.append((args.report, json.dumps(rep, indent=2, allow_nan=False) + "\n"))
    write_outputs(files)
    _print_summary(plan, rep, args)
    if args.json:
        print_json(rep)
    if log is not None:
        return 0 if (rep["sequential"]["stop"] or rep["sequential"]["next_setpoint"] is not None) else 3
    return 0 if plan.met else 3

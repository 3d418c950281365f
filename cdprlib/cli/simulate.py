"""``cdpr simulate``: the acquisition of Sec. 4, simulated, written as a measurement log (and its truth).

The set-points are the schedule of Sec. 4 (``--T0 --Tm --lambda``) or those of a plan file
(``--plan``, :mod:`cdprlib.io.plan`), one or the other.

The log (``--out``) and the truth (``--truth``) are checked before the simulation (neither
may be the robot file or the other; their folders must exist) and written both or neither
(:func:`cdprlib.cli.outputs.write_outputs`). numpy and the library are imported when the
subcommand runs.
"""

from __future__ import annotations

import json
import sys

from .common import CLIError, floats, load_robot_arg, non_finite
from .outputs import check_outputs, write_outputs

__all__ = ["cmd_simulate"]


def _model(args):
    """The measurement model of the options (``--dl-std``, ``--quantize``, ...)."""
    from ..noise import MeasurementModel

    return MeasurementModel(
        quantize=args.quantize, swivel_bits=args.swivel_bits, motor_bits=args.motor_bits,
        drum_radius=args.drum_radius, dl_std=args.dl_std, dsigma_std=args.dsigma_std,
        tension_std=args.tension_std, acc_std=args.acc_std,
    )


def _stream_text(args, robot, acq) -> tuple[str, dict]:
    """``--format irma-log-2025``: the acquisition as a continuous controller log, and its stream's truth."""
    import numpy as np

    from ..io.irma2025 import format_irma_log_2025
    from ..stream_simulation import simulate_stream

    home = acq.p0 if args.home_pose is None else floats(args.home_pose, "--home-pose", 6)
    model = acq.model
    if model.dl_std or model.dsigma_std or model.tension_std or model.acc_std:
        print("cdpr simulate: --format irma-log-2025 reads the encoders along the platform's motion, exactly or "
              "quantized (--quantize); --dl-std, --dsigma-std, --tension-std and --acc-std are not used",
              file=sys.stderr)
    quant = (model.length_resolution, model.swivel_resolution) if model.quantize else None
    offset = None if args.load_cell_offset is None else floats(args.load_cell_offset, "--load-cell-offset", robot.n)
    incl_offset = None if args.incl_offset is None else floats(args.incl_offset, "--incl-offset", 3)
    try:
        exp, homing, truth = simulate_stream(
            robot, acq.poses, acq.T, rate=args.rate, ramp_s=args.ramp_s, hold_s=args.hold_s,
            settle_tau=args.settle_tau, quantization=quant, tau_noise=args.load_cell_std, tau_offset=offset,
            incl_noise=args.incl_std, incl_offset=incl_offset, yaw_drift=args.yaw_drift, homing=(home, 6.0), unsettled=tuple(args.unsettled or ()), seed=args.seed)
        text = format_irma_log_2025(exp, homing, robot, home_pose=home)
    except ValueError as exc:
        raise CLIError(f"--format irma-log-2025: {exc}") from None
    holds = np.asarray(truth.holds).tolist()
    return text, {"stream": {"holds": holds, "unsettled": list(truth.unsettled), "home_pose": np.asarray(home).tolist(),
                             "rate": args.rate}}


def _setpoints(args, robot) -> tuple[dict, str]:
    """The set-points of the options, ``--plan`` or ``--T0 --Tm --lambda`` (one or the other, else a
    CLIError), as keywords of :func:`cdprlib.acquisition.simulate_acquisition`, and the words that say them."""
    from ..io.plan import read_plan

    schedule = {"--T0": args.T0, "--Tm": args.Tm, "--lambda": args.lam}
    if args.plan is not None:
        given = [name for name, value in schedule.items() if value is not None]
        if given:
            raise CLIError(f"--plan replaces --T0, --Tm and --lambda: give one or the other, not both "
                           f"({', '.join(given)} given with --plan)")
        T = read_plan(args.plan, n=robot.n)
        return {"setpoints": T}, f"plan {args.plan}, {T.shape[0] - 1} sets, T0 = {T[0].tolist()} N"
    missing = [name for name, value in schedule.items() if value is None]
    if missing:
        raise CLIError(f"simulate needs --T0, --Tm and --lambda (the schedule of Sec. 4) or --plan PLAN.csv "
                       f"({', '.join(missing)} missing)")
    T0 = floats(args.T0, "--T0", robot.n)
    Tm = floats(args.Tm, "--Tm", robot.n)
    return {"T0": T0, "Tm": Tm, "lam": args.lam}, f"lambda = {args.lam}, T0 = {T0.tolist()} N, Tm = {Tm.tolist()} N"


def _truth_text(acq, path: str, extra=None) -> str:
    """The truth of the acquisition as one JSON document (with ``extra`` keys), or a CLIError naming
    its first non-finite value."""
    truth = {**acq.truth(), **(extra or {})}
    bad = non_finite(truth)
    if bad is not None:
        raise CLIError(f"the truth is not finite, {path} not written: {bad[0]} = {bad[1]!r}")
    return json.dumps(truth, indent=2, allow_nan=False) + "\n"


def cmd_simulate(args) -> int:
    """Simulate the acquisition of Sec. 4 and write the measurement log (and the truth)."""
    import numpy as np

    from ..acquisition import sensor_log, simulate_acquisition
    from ..io.logs import format_log

    check_outputs([("--out", args.out), ("--truth", args.truth)], [("--robot", args.robot), ("--plan", args.plan)])
    robot = load_robot_arg(args)
    setpoints, said = _setpoints(args, robot)
    start = None if args.start_pose is None else floats(args.start_pose, "--start-pose", 6)
    model = _model(args)
    torque = None if args.swivel_torque is None else floats(args.swivel_torque, "--swivel-torque", 2 * robot.n)
    friction = None if args.swivel_friction is None else floats(args.swivel_friction, "--swivel-friction", robot.n)
    print(f"cdpr simulate: {said}"
          + ("" if model.ideal else f", measurement model {model.to_json()} (seed {args.seed})"), file=sys.stderr)
    acq = simulate_acquisition(robot, **setpoints, model=model, seed=args.seed, start_pose=start,
                               starts=args.starts, swivel_torque=torque, swivel_friction=friction,
                               progress=sys.stderr.isatty() if args.progress is None else args.progress)
    if args.format == "irma-log-2025":
        text, extra = _stream_text(args, robot, acq)
    elif args.sensors is None:
        text, extra = format_log(acq.to_log(source=args.out)), {}
    else:
        text, extra = format_log(sensor_log(acq, robot, sensors=args.sensors, seed=args.seed, source=args.out)), {}
    files = [(args.out, text)]
    if args.truth:
        files.append((args.truth, _truth_text(acq, args.truth, extra)))
    write_outputs(files)  # both or neither
    print(f"cdpr simulate: start pose {np.round(acq.p0, 6).tolist()}, smallest stability margin "
          f"{acq.margin.min():.4g}; log written to {args.out}", file=sys.stderr)
    if args.truth:
        print(f"cdpr simulate: truth written to {args.truth}", file=sys.stderr)
    return 0

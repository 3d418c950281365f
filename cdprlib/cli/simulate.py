"""``cdpr simulate``: the acquisition of Sec. 4, simulated, written as a measurement log (and its truth).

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


def _truth_text(acq, path: str) -> str:
    """The truth of the acquisition as one JSON document, or a CLIError naming its first non-finite value."""
    truth = acq.truth()
    bad = non_finite(truth)
    if bad is not None:
        raise CLIError(f"the truth is not finite, {path} not written: {bad[0]} = {bad[1]!r}")
    return json.dumps(truth, indent=2, allow_nan=False) + "\n"


def cmd_simulate(args) -> int:
    """Simulate the acquisition of Sec. 4 and write the measurement log (and the truth)."""
    import numpy as np

    from ..acquisition import sensor_log, simulate_acquisition
    from ..io.logs import format_log

    check_outputs([("--out", args.out), ("--truth", args.truth)], [("--robot", args.robot)])
    robot = load_robot_arg(args)
    T0 = floats(args.T0, "--T0", robot.n)
    Tm = floats(args.Tm, "--Tm", robot.n)
    start = None if args.start_pose is None else floats(args.start_pose, "--start-pose", 6)
    model = _model(args)
    torque = None if args.swivel_torque is None else floats(args.swivel_torque, "--swivel-torque", 2 * robot.n)
    friction = None if args.swivel_friction is None else floats(args.swivel_friction, "--swivel-friction", robot.n)
    print(f"cdpr simulate: lambda = {args.lam}, T0 = {T0.tolist()} N, Tm = {Tm.tolist()} N"
          + ("" if model.ideal else f", measurement model {model.to_json()} (seed {args.seed})"), file=sys.stderr)
    acq = simulate_acquisition(robot, T0, Tm, args.lam, model=model, seed=args.seed, start_pose=start,
                               starts=args.starts, swivel_torque=torque,
                               swivel_friction=friction,
                               progress=sys.stderr.isatty() if args.progress is None else args.progress)
    if args.sensors is None:
        log = acq.to_log(source=args.out)
    else:
        log = sensor_log(acq, robot, sensors=args.sensors, seed=args.seed, source=args.out)
    files = [(args.out, format_log(log))]
    if args.truth:
        files.append((args.truth, _truth_text(acq, args.truth)))
    write_outputs(files)  # both or neither
    print(f"cdpr simulate: start pose {np.round(acq.p0, 6).tolist()}, smallest stability margin "
          f"{acq.margin.min():.4g}; log written to {args.out}", file=sys.stderr)
    if args.truth:
        print(f"cdpr simulate: truth written to {args.truth}", file=sys.stderr)
    return 0

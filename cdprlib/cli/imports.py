"""``cdpr import-robot``, ``cdpr import-log``: other programs' files converted (:mod:`cdprlib.io.irma`, :mod:`cdprlib.io.irma2025`).

``import-log`` says on stderr, besides its one line of what it wrote, how the drive ids
were matched to the configuration's actuators when not by index, and every unsettled and
slack reading (which the log also keeps as flag lines, :mod:`cdprlib.io.logflags`).

The output (``--out``) is checked before anything is read: it may be none of the inputs
(the positional file, ``--robot``, ``--config``); it is written atomically
(:func:`cdprlib.robot.save_robot`, :func:`cdprlib.io.logs.write_log`). numpy and the
readers are imported when the subcommand runs.
"""

from __future__ import annotations

import sys

from .common import CLIError, load_robot_arg, print_json
from .outputs import check_outputs

__all__ = ["cmd_import_log", "cmd_import_robot"]


def _print_report(report, args, out_path: str) -> None:
    """The report of an import: its lines on stdout, or with --json one JSON document (plus ``"out"``)."""
    if args.json:
        print_json({**report.to_dict(), "out": out_path})
    else:
        print("\n".join(report.lines()))


def cmd_import_robot(args) -> int:
    """Convert another program's robot description into a robot file (TOML)."""
    from ..io.irma import read_irma_robot
    from ..io.irma2025 import read_irma_mat_robot
    from ..robot import save_robot

    gravity = getattr(args, "gravity", None)
    if gravity is not None and args.format != "irma-mat":
        raise CLIError("--gravity is an option of --format irma-mat only (a JSON configuration gives its gravity)")
    if gravity is not None and len(gravity) not in (1, 3):
        raise CLIError(f"--gravity takes 1 number (g along -z) or 3 (the vector), got {len(gravity)}")
    check_outputs([("--out", args.out)], [("the input", args.config)])
    if args.format == "irma-mat":
        robot, report = read_irma_mat_robot(args.config, gravity=None if gravity is None else
                                            gravity[0] if len(gravity) == 1 else gravity)
    else:
        robot, report = read_irma_robot(args.config)
    save_robot(robot, args.out)  # atomic
    print(f"cdpr import-robot: {robot.n} cables; robot file written to {args.out}", file=sys.stderr)
    _print_report(report, args, args.out)
    return 0


def _picks(args) -> list[int] | None:
    """The ``--picks`` file's sample indices, 0-based; None without it."""
    if args.picks is None:
        return None
    with open(args.picks, encoding="utf-8") as fh:
        text = fh.read()
    try:
        values = [int(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise CLIError(f"--picks {args.picks}: not a list of integer sample indices") from None
    if not values:
        raise CLIError(f"--picks {args.picks}: no sample index in the file")
    return [v - 1 for v in values] if args.one_based else values


def _import_log_2025(args, robot) -> int:
    """``--format irma-log-2025``: read the run, find (or take) its equilibria, write the log."""
    from ..io.irma2025 import read_irma_log_2025, read_targets, run_log
    from ..io.logs import write_log

    home = {} if args.home_pose is None else {"home_pose": args.home_pose}
    stream, _, report = read_irma_log_2025(args.log, robot, correct_winch_ratio=not args.no_winch_correction,
                                           swivel_sign=args.swivel_sign, **home)
    targets = None if args.targets is None else read_targets(args.targets, robot.n)
    log, det = run_log(stream, targets=targets, picks=_picks(args), mode=args.pick_mode,
                       start_as_set=args.first_equilibrium == "set")
    write_log(log, args.out)  # atomic
    print(f"cdpr import-log: n = {log.n}, lambda = {log.lam} ({'explicit picks' if args.picks else 'detected'}; "
          f"sensors {', '.join(log.sensors)}); measurement log written to {args.out}", file=sys.stderr)
    for f in log.flags:
        print(f"cdpr import-log: {f[1]}: k={f[0]} {f[2]}", file=sys.stderr)
    if args.json:
        print_json({"read": report.to_dict(), "detection": det.to_dict(), "out": args.out})
    else:
        print("\n".join(report.lines() + det.lines()))
    return 0


def cmd_import_log(args) -> int:
    """Convert a controller's log into a measurement log (CSV)."""
    from ..io.irma import read_irma_log
    from ..io.logs import write_log

    check_outputs([("--out", args.out)], [("the input", args.log), ("--robot", args.robot), ("--config", args.config),
                                          ("--targets", args.targets), ("--picks", args.picks)])
    robot = load_robot_arg(args)
    if args.format == "irma-log-2025":
        return _import_log_2025(args, robot)
    for option, given in (("--targets", args.targets), ("--picks", args.picks), ("--home-pose", args.home_pose),
                          ("--no-winch-correction", args.no_winch_correction)):
        if given:
            raise CLIError(f"{option} goes with --format irma-log-2025")
    log, report = read_irma_log(args.log, robot, drives=args.drives, config=args.config,  # --format irma-log
                                first_equilibrium=args.first_equilibrium)
    write_log(log, args.out)  # atomic
    print(f"cdpr import-log: n = {log.n}, lambda = {log.lam} (first equilibrium: {report.first_equilibrium}), "
          f"T in {log.tension_unit}; measurement log written to {args.out}", file=sys.stderr)
    if report.drive_match is not None:
        print(f"cdpr import-log: {report.drive_match}", file=sys.stderr)
    for u in report.unsettled:
        print(f"cdpr import-log: unsettled: k={u.k} {u.text()}", file=sys.stderr)
    for c in report.slack:
        print(f"cdpr import-log: slack: k={c.k} {c.text()}", file=sys.stderr)
    if log.flags:
        print(f"cdpr import-log: {len(log.flags)} flag line(s) written to the log ('# unsettled:', '# slack:')",
              file=sys.stderr)
    _print_report(report, args, args.out)
    return 0

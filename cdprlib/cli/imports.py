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


def cmd_import_log(args) -> int:
    """Convert a controller's log into a measurement log (CSV)."""
    from ..io.irma import read_irma_log
    from ..io.logs import write_log

    check_outputs([("--out", args.out)], [("the input", args.log), ("--robot", args.robot), ("--config", args.config)])
    robot = load_robot_arg(args)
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

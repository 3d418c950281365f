"""The ``cdpr`` command: a thin layer over the library that formats JSON or tables.

JSON goes to stdout, messages to stderr. Bad input (a robot file that does not validate,
a pose where a cable cannot be modelled, wrong counts of values, an output file that is
one of the inputs) prints one line ``cdpr: error: ...`` and exits with status 2, without
a traceback. SI units, radians.

The command starts fast: the parser (:mod:`cdprlib.cli.parser`) and this package import
the standard library only, so ``cdpr --help`` and ``cdpr SUBCOMMAND --help`` import
neither numpy nor scipy; each subcommand imports what it needs when it runs. The files a
subcommand writes are never one of its inputs, and each is written atomically
(:mod:`cdprlib.cli.outputs`, :mod:`cdprlib.io.files`).

* :mod:`cdprlib.cli.parser` - the argument parser (:func:`build_parser`);
* :mod:`cdprlib.cli.common` - the one-line error, the JSON output, the bounds of the counts;
* :mod:`cdprlib.cli.outputs` - the checks and the writing of the output files;
* :mod:`cdprlib.cli.model` - ``ik``, ``static``, ``fgs``;
* :mod:`cdprlib.cli.derive` - ``derive``;
* :mod:`cdprlib.cli.simulate` - ``simulate``;
* :mod:`cdprlib.cli.plan` - ``plan``;
* :mod:`cdprlib.cli.calibrate` - ``calibrate``;
* :mod:`cdprlib.cli.imports` - ``import-robot``, ``import-log``.
"""

from __future__ import annotations

import sys

from .calibrate import cmd_calibrate
from .common import FGS_MAX_RESIDUAL, FGS_TOL, MAX_LAMBDA, MAX_STARTS, CLIError, print_json
from .derive import cmd_derive
from .imports import cmd_import_log, cmd_import_robot
from .model import cmd_fgs, cmd_ik, cmd_static
from .parser import build_parser, positional_negatives
from .simulate import cmd_simulate

__all__ = ["main", "build_parser", "print_json", "CLIError", "FGS_MAX_RESIDUAL", "FGS_TOL", "MAX_LAMBDA",
           "MAX_STARTS", "cmd_calibrate", "cmd_derive", "cmd_fgs", "cmd_ik", "cmd_import_log", "cmd_import_robot",
           "cmd_simulate", "cmd_static"]


def main(argv=None) -> int:
    """Run the ``cdpr`` command and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments, without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success; 1 when a subcommand found no answer (``fgs``: no solution;
        ``calibrate``: not converged, not identifiable or not admissible; ``derive``: a
        form not verified); 2 on bad input (the error is printed on stderr as one line
        ``cdpr: error: ...``, without a traceback); 3 from ``calibrate`` for an answer that a
        check of the data warns about: residuals not consistent with the noise, an
        implausible parameter, repeated sets (:func:`cdprlib.cli.calibrate.cmd_calibrate`).
        Bad usage exits through argparse (``SystemExit`` with status 2), ``--help`` with
        status 0.
    """
    args = build_parser().parse_args(positional_negatives(sys.argv[1:] if argv is None else list(argv)))
    import numpy as np  # only now: `cdpr --help` and bad usage exit above without numpy

    from ..kinematics import KinematicsError
    from ..robot import RobotFileError

    try:
        with np.errstate(all="ignore"):  # non-finite results are reported, not warned about
            return args.func(args)
    except np.linalg.LinAlgError as exc:  # a ValueError too: first
        robot = f"{args.robot}: " if getattr(args, "robot", None) else ""
        print(f"cdpr: error: {robot}singular configuration: a linear system of the model (the statics, "
              f"Eq. 12) has no unique solution at this input ({exc})", file=sys.stderr)
        return 2
    except (CLIError, RobotFileError, KinematicsError, ValueError, OSError) as exc:
        print(f"cdpr: error: {exc}", file=sys.stderr)
        return 2
    except OverflowError as exc:
        print(f"cdpr: error: a number of the input is too large to compute with ({exc})", file=sys.stderr)
        return 2
    except MemoryError:
        print("cdpr: error: out of memory: the input is too large for this machine (a log is read whole; split it "
              "or use fewer sets)", file=sys.stderr)
        return 2

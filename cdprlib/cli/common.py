"""What every subcommand of ``cdpr`` shares: the one-line error, the JSON output, the bounds.

The standard library only at module level: numpy and the library are imported by the
functions that need them, when a subcommand runs (``cdpr --help`` imports neither).
"""

from __future__ import annotations

import json
import math
import sys

__all__ = ["CLIError", "FGS_MAX_RESIDUAL", "FGS_TOL", "MAX_LAMBDA", "MAX_STARTS", "floats", "load_robot_arg",
           "non_finite", "print_json"]

#: Bounds of the counts, stated in the help and the README: the multi-start size (the
#: paper's case takes 0.5 s for 400 starts, about 2 min for the largest) and lambda of
#: ``simulate`` (one row per set in the log: ~100 MB at the largest).
MAX_STARTS = 100_000
MAX_LAMBDA = 1_000_000
#: The forward problem (Eq. 15): the solver's residual tolerance (the largest absolute value
#: of F), and the largest 2-norm of F accepted as a solution, its square root: data
#: consistent to about six digits.
FGS_TOL = 1e-12
FGS_MAX_RESIDUAL = math.sqrt(FGS_TOL)


class CLIError(Exception):
    """An error to report in one line, exit status 2."""


def floats(values, name: str, count: int | None = None):
    """``values`` as a float array (numpy), checked: ``count`` of them when given, all finite.

    Raises
    ------
    CLIError
        Naming the option ``name``.
    """
    import numpy as np  # when a subcommand runs: `cdpr --help` needs no numpy

    arr = np.asarray(values, dtype=float)
    if count is not None and arr.shape != (count,):
        raise CLIError(f"{name} takes {count} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise CLIError(f"{name} must be finite numbers, got {list(values)}")
    return arr


def non_finite(obj, path: str = ""):
    """(path, value) of the first NaN or infinity in a JSON-like object, or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (path, obj)
    if isinstance(obj, dict):
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in obj.items())
    elif isinstance(obj, (list, tuple)):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for where, value in items:
        found = non_finite(value, where)
        if found is not None:
            return found
    return None


def print_json(obj) -> None:
    """Print ``obj`` as one JSON document, or nothing: a NaN or infinity is an error naming the field."""
    bad = non_finite(obj)
    if bad is not None:
        raise CLIError(f"the result is not finite, nothing printed: {bad[0]} = {bad[1]!r}")
    text = json.dumps(obj, indent=2, allow_nan=False)  # the whole document before any of it
    sys.stdout.write(text + "\n")


def load_robot_arg(args):
    """The robot of ``--robot`` (:func:`cdprlib.robot.load_robot`)."""
    from ..robot import load_robot

    return load_robot(args.robot)

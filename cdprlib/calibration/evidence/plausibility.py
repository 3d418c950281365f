"""Is an estimated parameter plausible? Each parameter group has a stated range; an estimate outside it has absorbed something else.

A parameter group (``calibrate(estimate=...)``, :data:`cdprlib.calibration.blocks.GROUPS`)
is meant to absorb one small, known kind of error: a winch factor off by a few per mille,
a swivel axis tilted by a degree. Least squares will still use its freedom for anything
the model misses (friction, an unmodelled torque, a wrong robot file), and return a factor
or a tilt no real robot has, with a small standard deviation. So each group states a
plausible range (its module's ``PLAUSIBLE``, in its ``PLAUSIBLE_UNIT``: the winch factors
within 5 % of 1, the swivel axes within 5 degrees of nominal), which the user can change
(``calibrate(plausible={group: limit})``, ``cdpr calibrate --plausible GROUP=LIMIT``), and
an estimate outside it is named (the check ``implausible_parameter``).
"""

from __future__ import annotations

import math

import numpy as np

from ..blocks import GROUPS

__all__ = ["PLAUSIBLE", "plausible_limits", "implausible_parameters"]

#: The default plausible range of each group, in its ``PLAUSIBLE_UNIT`` (group module).
PLAUSIBLE = {name: module.PLAUSIBLE for name, module in GROUPS.items()}


def plausible_limits(plausible=None) -> dict[str, float]:
    """The ranges in force: :data:`PLAUSIBLE` updated with ``plausible`` ({group: limit}, each
    a finite number > 0 in the group's ``PLAUSIBLE_UNIT``); ValueError for an unknown group or a
    bad limit."""
    limits = dict(PLAUSIBLE)
    for name, v in (plausible or {}).items():
        if name not in GROUPS:
            raise ValueError(f"plausible: unknown parameter group {name!r} (groups: {', '.join(GROUPS)})")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"plausible: the range of {name!r} must be a finite number > 0 "
                             f"({GROUPS[name].PLAUSIBLE_UNIT}), got {v!r}")
        limits[name] = float(v)
    return limits


def implausible_parameters(parameters: dict, limits: dict) -> list[str]:
    """One sentence per estimated group with an element outside its range, naming the
    elements; empty when every estimate is plausible. ``parameters``: {group: values} (the
    result's), ``limits``: :func:`plausible_limits`."""
    notes = []
    for name, values in parameters.items():
        module, limit = GROUPS[name], limits[name]
        dev = module.deviation(values)
        bad = np.flatnonzero(~(dev <= limit))  # NaN is not plausible either
        if bad.size:
            unit = module.PLAUSIBLE_UNIT
            shown = f"{math.degrees(limit):g} deg" if unit == "rad" else f"{limit * 100:g} %" \
                if unit == "relative" else f"{limit:g} {unit}"
            what = ", ".join(module.describe(values, int(i)) for i in bad)
            notes.append(f"implausible {name}: {what}, outside its plausible range ({shown}): the group has "
                         "absorbed something else the model misses (friction, an unmodelled force, a wrong robot "
                         "file), and the estimate is not a property of the robot")
    return notes

r"""The ``load-cell-offset`` parameter group: one offset c_i per load cell, reading = tension + c_i.

A load cell's zero drifts, and its mounting takes some of the cable's tension off (a
pulley's friction, the cable's weight up to the cell): its reading is off by about a
constant. The offsets enter the load-cell rows (:mod:`.load_cell`): T(p_k) + c - tau*_k;
nominal 0 N. Needs the load cells. Jacobian: +1 on the load-cell row i. Identifiable when
the model's tensions change between the sets (they do: the set-points change).

References: [IMC19]_, Eq. (12).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "load-cell-offset"
#: One line: what the group's parameters are.
DESCRIPTION = "one offset per load cell: reading = tension + offset, N (nominal 0)"
#: The group does not change the robot's geometry.
KINEMATIC = False
#: Its columns of A do not depend on the point.
POINT_COLUMNS = False
#: The default plausible range of an offset: ``abs(c_i) <= PLAUSIBLE`` N. A cell zeroed before
#: the run is off by a few newtons; 30 N is more than half the tension of a typical set-point,
#: and an offset that large has absorbed something else (a wrong mass, a wrong geometry).
PLAUSIBLE = 30.0
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "N"
#: No default prior: the offsets are identifiable from the load-cell rows of several sets.
PRIOR = None


def size(n: int) -> int:
    return n


def nominal(n: int) -> np.ndarray:
    """The nominal values: zero offsets, N."""
    return np.zeros(n)


def check(sensors) -> None:
    """ValueError unless the load cells are among the sensors."""
    if "load-cell" not in sensors:
        raise ValueError("cannot estimate 'load-cell-offset' without the load cells (sensor 'load-cell'): it "
                         "offsets their readings")


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (rows, n) mask of the group's columns on the rows of ``kind``: diagonal on the load-cell rows."""
    return np.eye(n, dtype=bool) if kind == "load-cell" else None


def columns(inp, kind: str) -> np.ndarray | None:
    """d(load-cell rows)/dc (lam, n, n), unweighted: the identity; None for other kinds."""
    if kind != "load-cell":
        return None
    tau = inp.readings["load-cell"]
    return np.broadcast_to(np.eye(tau.shape[-1]), tau.shape + (tau.shape[-1],)).copy()


def point_columns(inp, kind: str) -> None:
    """None: no columns that depend on the point."""
    return None


def deviation(values) -> np.ndarray:
    """(n,) how far each offset is from nominal: ``abs(c_i)``, N."""
    return np.abs(np.asarray(values, float))


def describe(values, i: int) -> str:
    """Element i (0-based) of the group in words, for a message."""
    return f"load cell {i + 1} offset {float(np.asarray(values, float)[i]):+.3g} N"

r"""The ``winch-scale`` parameter group: one factor c_i per winch, true increment = c_i x logged.

A transmission ratio or a drum radius off by c_i - 1 scales every logged length increment
of winch i. The factors enter Eq. (18) (:func:`cdprlib.calibration.blocks.length.length_residual`);
nominal 1. Needs the winch encoders. Jacobian: -Delta l*_{k,i} on the length row i.

References: [IMC19]_, Eq. (18).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "winch-scale"
#: One line: what the group's parameters are.
DESCRIPTION = "one factor per winch: true length increment = factor x logged increment (nominal 1)"
#: The group does not change the robot's geometry.
KINEMATIC = False
#: Its columns of A do not depend on the point except through the kinematics.
POINT_COLUMNS = False
#: The default plausible range of a factor: ``|c_i - 1| <= PLAUSIBLE``. A winch's transmission
#: ratio or drum radius is known far better than 5 % from its drawings; a factor further off
#: has absorbed something else (a model error, a wrong robot file).
PLAUSIBLE = 0.05
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "relative"
#: No default prior: the factors are identifiable from the length rows alone.
PRIOR = None


def size(n: int) -> int:
    return n


def nominal(n: int) -> np.ndarray:
    """The nominal values (what the robot file assumes): the start of the solve."""
    return np.ones(n)


def check(sensors) -> None:
    """ValueError unless the winch encoders are among the sensors."""
    if "length" not in sensors:
        raise ValueError("cannot estimate 'winch-scale' without the winch encoders (sensor 'length'): it scales "
                         "their increments")


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (rows, n) mask of the group's columns on the rows of ``kind``: diagonal on the length rows."""
    return np.eye(n, dtype=bool) if kind == "length" else None


def columns(inp, kind: str) -> np.ndarray | None:
    """d(length rows)/dc (lam, n, n), unweighted: -Delta l*_{k,i} on the diagonal; None for other kinds."""
    if kind != "length":
        return None
    dl = inp.readings["length"]
    A = np.zeros(dl.shape + (dl.shape[-1],))
    i = np.arange(dl.shape[-1])
    A[:, i, i] = -dl
    return A



def point_columns(inp, kind: str) -> None:
    """None: no columns that depend on the point other than through the kinematics."""
    return None

def deviation(values) -> np.ndarray:
    """(n,) how far each factor is from nominal: ``|c_i - 1|`` (in :data:`PLAUSIBLE_UNIT`)."""
    return np.abs(np.asarray(values, float) - 1.0)


def describe(values, i: int) -> str:
    """Element i (0-based) of the group in words, for a message."""
    c = float(np.asarray(values, float)[i])
    return f"winch {i + 1} factor {c:.4g} ({(c - 1.0) * 100:+.1f} %)"

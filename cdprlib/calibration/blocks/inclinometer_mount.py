r"""The ``inclinometer-mount`` parameter group: the inclinometer turned on the platform by R_m = Rx(alpha) Ry(beta).

An inclinometer / AHRS screwed to the platform is never exactly along the platform frame:
its case sits on a bracket turned by a small constant rotation R_m = Rx(alpha) Ry(beta), so
that it reads the angles of M = R(p_k) R_m, not of R(p_k) (:mod:`.inclinometer`)::

    r_k = [phi(R(p_k) R_m) - roll*_k,  theta(R(p_k) R_m) - pitch*_k].

The rotation about z is not in the group: it is the yaw sensor's offset psi^0 already
(:mod:`.yaw`, whose row stays the pose's psi), and the roll and pitch of M hardly see it.
Parameters [alpha, beta] (rad), nominal 0. The rows: the inclinometer rows only.

Columns (:func:`point_columns`): d R_m / d alpha = [e_x]x R_m and d R_m / d beta =
[Rx(alpha) e_y]x R_m, so d M = [omega]x M with the base-frame omega = R e_x for alpha and
R Rx(alpha) e_y for beta, and the rows' rates are those of
:func:`cdprlib.calibration.blocks.inclinometer.angle_rates`. They depend on the poses.

Identifiability: on a platform that barely tilts, alpha and beta add nearly constant
amounts to roll and pitch, which only the other sensors (the cables' geometry of the
swivel and length rows) tell apart from the pose's own angles: the group needs them.

References: [IMC19]_ (the pose and its angles).
"""

from __future__ import annotations

import math

import numpy as np

from .inclinometer import angle_rates, mount_rotation

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "inclinometer-mount"
#: One line: what the group's parameters are.
DESCRIPTION = ("the inclinometer's mounting rotation on the platform, R_m = Rx(alpha) Ry(beta), rad: it reads the "
               "roll and pitch of R R_m (nominal 0)")
#: The group does not change the robot's geometry.
KINEMATIC = False
#: Its columns of A depend on the point (the poses' rotations), and it changes the pose
#: blocks of the inclinometer rows.
POINT_COLUMNS = True
#: The default plausible mounting angle: abs(alpha), abs(beta) <= 5 deg. A sensor screwed to a
#: machined face sits within a fraction of a degree, one on a bent sheet-metal bracket or
#: taped on within a degree or two; beyond 5 deg the group has absorbed something else (a
#: wrong attachment geometry, a platform that is not where the cables say).
PLAUSIBLE = math.radians(5.0)
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "rad"
#: No default prior: with the cables' rows the two angles are identifiable (they are not
#: absorbed by any other shared unknown: the inclinometer rows have no offset of their own).
PRIOR = None


def size(n: int) -> int:
    return 2


def nominal(n: int) -> np.ndarray:
    """The nominal values: the sensor along the platform frame, [0, 0] rad."""
    return np.zeros(2)


def check(sensors) -> None:
    """ValueError unless the inclinometer is among the sensors."""
    if "inclinometer" not in sensors:
        raise ValueError("cannot estimate 'inclinometer-mount' without the inclinometer (sensor 'inclinometer'): "
                         "the mounting rotation turns the angles it reads")


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (2, 2) mask of the group's columns: both angles on both inclinometer rows."""
    return np.ones((2, 2), dtype=bool) if kind == "inclinometer" else None


def columns(inp, kind: str) -> None:
    """None: the group's columns depend on the point (:func:`point_columns`)."""
    return None


def point_columns(inp, kind: str) -> np.ndarray | None:
    """d(roll, pitch rows)/d(alpha, beta) (N, 2, 2), unweighted, at the poses and mount of
    ``inp`` (one point, flat poses); None for other kinds."""
    if kind != "inclinometer":
        return None
    R = inp.state.kin.R  # (N, 3, 3)
    alpha = float(np.asarray(inp.shared[NAME], float).ravel()[0])
    axes = np.array([[1.0, 0.0], [0.0, math.cos(alpha)], [0.0, math.sin(alpha)]])  # e_x, Rx(alpha) e_y
    return angle_rates(R @ mount_rotation(inp.shared[NAME]), R @ axes)


def deviation(values) -> np.ndarray:
    """(2,) how far each angle is from nominal: abs(alpha), abs(beta), rad."""
    return np.abs(np.asarray(values, float))


def describe(values, i: int) -> str:
    """Element i (0 alpha, 1 beta) of the group in words, for a message."""
    name = ("alpha (about x)", "beta (about y)")[i]
    return f"inclinometer mount {name} {math.degrees(float(np.asarray(values, float)[i])):+.3g} deg"

r"""The ``swivel-friction`` parameter group: the friction of each swivel pulley's hinge.

A pulley whose hinge has friction does not reach the balance of its torques
(:mod:`cdprlib.pulley_torque`): moving into a set, it stops short by the friction torque f_i,
on the side it came from. So its torque balance holds a constant term c_{k,i} = -f_i m_{k,i},
m_{k,i} the sign of the swivel motion of pulley i into set k (from the measured increments,
:func:`cdprlib.pulley_torque.swivel_motion`; 0 when it moved by at most
:data:`cdprlib.pulley_torque.MOTION_DEADBAND`, and at the start, whose history the log does not
hold), and the encoder reads sigma_i + delta_i with the delta of
:func:`cdprlib.pulley_torque.misalignment`. A pulley that did not move into a set was held by
its hinge anywhere within +-f_i of its balance, which the model cannot say: it takes the
balance without friction there (an error of at most f_i / kappa_i, 0.2 deg for 3 mN m on a
cable of 1 N m/rad). Leaving those rows out instead would be exact on a simulated log, but on
the real 2019 run it discards most of the swivel rows (its pulleys are held at every
near-repeated pose) and leaves p0 undetermined to metres. With the ``swivel-torque`` group the two share
the balance (:func:`.swivel_torque.pulley_torques`).

Parameters [f_1, ..., f_n] (N m), nominal 0; the swivel rows only. Friction and the
bracket's torque trade off when the swivels sweep a small angle (both move delta by about
a constant over the sets of one direction), so the group has a default prior (:data:`PRIOR`).
A set left out of the fit (``exclude``, repeated sets) changes the motion into the next one:
the signs are those of the fitted sets in order.

References: [IMC19]_, Eq. (19).
"""

from __future__ import annotations

import numpy as np

from ...pulley_torque import misalignment_partials, stiffness, swivel_motion
from .swivel_torque import pulley_torques

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "swivel-friction"
#: One line: what the group's parameters are.
DESCRIPTION = ("the friction torque f_i (N m) of each swivel pulley's hinge: moving into a set, the pulley stops "
               "short of its balance by f_i, on the side it came from (nominal 0)")
#: The group does not change the robot's geometry.
KINEMATIC = False
#: Its columns of A depend on the point (through kappa and sigma).
POINT_COLUMNS = True
#: The default plausible friction of a pulley's hinge, N m: a ball bearing of a swivel pulley
#: has a few mN m; 0.1 N m would be a seized hinge.
PLAUSIBLE = 0.1
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "N m"
#: The default prior: each f_i ~ N(0, PRIOR^2), N m.
PRIOR = 0.03


def size(n: int) -> int:
    return n


def nominal(n: int) -> np.ndarray:
    """The nominal values: no friction."""
    return np.zeros(n)


def check(sensors) -> None:
    """ValueError unless the swivel encoders are among the sensors."""
    if "swivel" not in sensors:
        raise ValueError("cannot estimate 'swivel-friction' without the swivel encoders (sensor 'swivel'): the "
                         "friction holds the pulleys back, which only the swivel encoders see")


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (rows, n) mask of the group's columns: pulley i's friction on its own swivel row."""
    return np.eye(n, dtype=bool) if kind == "swivel" else None


def columns(inp, kind: str) -> None:
    """None: the group's columns depend on the point (:func:`point_columns`)."""
    return None


def point_columns(inp, kind: str) -> np.ndarray | None:
    """d(swivel rows)/df (N, n, n), unweighted: -m_{k,i} d delta_i / d c_i on the diagonal; None
    for other kinds."""
    if kind != "swivel":
        return None
    robot, st = inp.robot, inp.state
    n = robot.n
    a, b, c = pulley_torques(inp)
    d = misalignment_partials(st.kin.sigma, stiffness(robot, st.kin, st.T), a, b, c)
    motion = np.broadcast_to(swivel_motion(inp.readings["swivel"]), d["c"].shape)
    out = np.zeros(d["c"].shape + (n,))
    i = np.arange(n)
    out[:, i, i] = -motion * d["c"]
    return out


def deviation(values) -> np.ndarray:
    """(n,) each pulley's friction abs(f_i), N m."""
    return np.abs(np.asarray(values, float))


def describe(values, i: int) -> str:
    """Pulley i (0-based) of the group in words, for a message."""
    return f"pulley {i + 1} hinge friction {float(np.asarray(values, float)[i]):.3g} N m"

r"""The ``swivel-torque`` parameter group: a torque on each swivel pulley turns it out of the cable's plane.

A torque about each swivel axis (a bracket's weight off the axis) turns the pulley out of
the cable's plane, against the cable's restoring torque.

The pulley's torque balance, the cable's restoring stiffness kappa_i = T_i r_i (1 + cos psi_i)
s_i / ||rho_i|| and the closed-form misalignment delta_i are those of
:mod:`cdprlib.pulley_torque`. The swivel encoder reads sigma_i + delta_i, so Eq. (19) becomes
wrap(sigma_i(p_k) + delta_i(p_k) - sigma^0_i - Delta sigma*_{k,i}). kappa_i uses the tensions
of Eq. (12) at the pose: the group needs no tension sensor.

Parameters [a_1, b_1, ..., a_n, b_n] (N m), nominal 0. The rows: the swivel rows only.
Columns (:func:`point_columns`): d delta_i / d(a_i, b_i), which depend on the pose; the
pose Jacobian of the swivel rows gains (d delta / d sigma) d sigma / dp + (d delta / d kappa)
d kappa / dp (:func:`swivel_rates`, :func:`stiffness_rates`).

The torques are weakly identifiable from incremental data: a constant delta_i is absorbed
by sigma^0_i, so only their change along the acquisition counts, through kappa (the
tensions) and sigma. The group has a default Gaussian prior (:data:`PRIOR`).

References: [IMC19]_, Eqs. (2)-(7), (12), (19).
"""

from __future__ import annotations

import numpy as np

from ...pulley_torque import (friction_torque, misalignment_partials, stiffness, stiffness_gradient, swivel_motion,
                              torques)

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe", "FRICTION",
           "pulley_torques", "stiffness_rates", "swivel_rates"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "swivel-torque"
#: One line: what the group's parameters are.
DESCRIPTION = ("a torque about each swivel axis, a_i cos(phi) + b_i sin(phi) N m at the pulley angle phi (its "
               "bracket's weight), that turns pulley i out of the cable's plane against the cable's restoring "
               "torque (nominal 0)")
#: The group does not change the robot's geometry (the kinematics is that of Eqs. 1-8).
KINEMATIC = False
#: Its columns of A depend on the point (the poses, through kappa and sigma): A is not constant.
POINT_COLUMNS = True
#: The default plausible amplitude of a pulley's torque, sqrt(a_i^2 + b_i^2) <= 0.1 N m: a
#: bracket of 1 kg whose centre of mass is 1 cm off the swivel axis. More has absorbed
#: something else.
PLAUSIBLE = 0.1
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "N m"
#: The default prior: each a_i, b_i ~ N(0, PRIOR^2), N m (a bracket of 0.3 kg 1 cm off its
#: axis). Without a prior the torques trade off against sigma^0 and the poses.
PRIOR = 0.03


def size(n: int) -> int:
    return 2 * n


def nominal(n: int) -> np.ndarray:
    """The nominal values: no torque."""
    return np.zeros(2 * n)


def check(sensors) -> None:
    """ValueError unless the swivel encoders are among the sensors."""
    if "swivel" not in sensors:
        raise ValueError("cannot estimate 'swivel-torque' without the swivel encoders (sensor 'swivel'): the "
                         "torques turn the pulleys, which only the swivel encoders see")


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (rows, 2n) mask of the group's columns: cable i's two torques on its own swivel row."""
    return np.repeat(np.eye(n, dtype=bool), 2, axis=1) if kind == "swivel" else None


def columns(inp, kind: str) -> None:
    """None: the group's columns depend on the point (:func:`point_columns`)."""
    return None


#: The name of the hinge-friction group (:mod:`.swivel_friction`), which shares this group's balance.
FRICTION = "swivel-friction"


def pulley_torques(inp) -> tuple | None:
    """(a, b, c), each broadcastable to (lead..., n), N m: the bracket torques of this group and the
    friction torque c = -f_i m_{k,i} of :mod:`.swivel_friction` (m the sign of the swivel motion
    into each set, from ``inp.readings["swivel"]``), zero for a group that is not estimated; None
    when neither is."""
    if NAME not in inp.shared and FRICTION not in inp.shared:
        return None
    n = inp.robot.n
    a = b = c = 0.0
    if NAME in inp.shared:
        a, b = torques(inp.shared[NAME], n)
    if FRICTION in inp.shared:
        motion = swivel_motion(inp.readings["swivel"])  # (lam, n)
        c = friction_torque(inp.shared[FRICTION], motion)
        if len(inp.lead) == 1:
            c = np.broadcast_to(c, inp.lead + (n,))
    return a, b, c


def stiffness_rates(robot, kin, T, dT, cable) -> np.ndarray:
    """d kappa / dq (N, n, q) from the tension rates dT (N, n, q) and ``cable``, the rates of the
    cable's own scalars from their gradients with respect to A_i (:class:`cdprlib.calibration.state.Rates`),
    by :func:`cdprlib.pulley_torque.stiffness_gradient`."""
    dk_dT, g = stiffness_gradient(robot, kin, T)
    return dk_dT[..., None] * dT + cable(g)


def swivel_rates(inp, rates) -> np.ndarray:
    """d(sigma + delta)/dq (N, n, q): the swivel rows' Jacobian from the rates, with the torques
    of ``inp.shared`` (one point, flat poses: :func:`pulley_torques`)."""
    robot, st = inp.robot, inp.state
    a, b, c = pulley_torques(inp)
    kin = st.kin
    kappa = stiffness(robot, kin, st.T)
    d = misalignment_partials(kin.sigma, kappa, a, b, c)
    dkappa = stiffness_rates(robot, kin, st.T, rates.dT, rates.cable)
    return (1.0 + d["sigma"])[..., None] * rates.dsigma + d["kappa"][..., None] * dkappa


def point_columns(inp, kind: str) -> np.ndarray | None:
    """d(swivel rows)/d(a, b) (N, n, 2n), unweighted, at the poses and torques of ``inp``: cable i's
    d delta_i / d a_i and d delta_i / d b_i in columns 2i, 2i + 1; None for other kinds."""
    if kind != "swivel":
        return None
    robot, st = inp.robot, inp.state
    n = robot.n
    a, b, c = pulley_torques(inp)
    kappa = stiffness(robot, st.kin, st.T)
    d = misalignment_partials(st.kin.sigma, kappa, a, b, c)
    out = np.zeros(kappa.shape + (2 * n,))
    i = np.arange(n)
    out[:, i, 2 * i] = d["a"]
    out[:, i, 2 * i + 1] = d["b"]
    return out


def deviation(values) -> np.ndarray:
    """(n,) each pulley's torque amplitude sqrt(a_i^2 + b_i^2), N m."""
    ab = np.asarray(values, float).reshape(-1, 2)
    return np.hypot(ab[:, 0], ab[:, 1])


def describe(values, i: int) -> str:
    """Pulley i (0-based) of the group in words, for a message."""
    ab = np.asarray(values, float).reshape(-1, 2)
    return f"pulley {i + 1} torque {deviation(values)[i]:.3g} N m (a = {ab[i, 0]:+.3g}, b = {ab[i, 1]:+.3g})"

r"""The ``swivel-torque`` parameter group: a torque on each swivel pulley turns it out of the cable's plane.

The model of Eqs. (2)-(3) takes each swivel pulley to turn freely about its swivel axis
k_i until its plane contains the attachment point A_i. A real pulley has a bracket whose
weight acts off the swivel axis (unless the axis is vertical): a torque about k_i that
depends on the pulley's angle phi in its frame, tau_i(phi) = a_i cos(phi) + b_i sin(phi)
(the bracket's centre of mass turns with phi in the plane normal to k_i, gravity's
component in that plane is fixed in the pulley frame). Only the cable resists it.

**The cable's restoring torque.** Turn the pulley by delta_i about k_i away from the cable's
plane, B_i turning with it. The cable pulls the pulley at B_i with T_i towards A_i; with
B_i - D_i = r_i (1 + cos psi_i) u' + r_i sin(psi_i) k_i (Eq. 4, u' = u_i turned by delta_i)
and A_i - D_i = s_i u_i + h_i k_i, its moment about the swivel axis is

.. math::

    k_i \cdot \big((B_i - D_i) \times T_i \tfrac{A_i - B_i}{\|A_i - B_i\|}\big)
    = -\frac{T_i\, r_i (1 + \cos\psi_i)\, s_i}{\|A_i - B_i\|} \sin\delta_i
    \approx -\kappa_i \sin\delta_i, \qquad
    \kappa_i = \frac{T_i\, r_i (1 + \cos\psi_i)\, s_i}{\|\rho_i\|}

(:func:`stiffness`, N m per rad; the cable entering along k_i has no moment about it).
Derived, and checked against this module, in :mod:`cdprlib.symbolic.torque`.

**The measured swivel angle.** The pulley rests where the torques balance,
-kappa_i sin(delta_i) + tau_i(sigma_i + delta_i) = 0, which has the closed form
(:func:`misalignment`)

.. math::

    \delta_i = \operatorname{atan2}(N_i, D_i), \quad
    N_i = a_i \cos\sigma_i + b_i \sin\sigma_i, \quad
    D_i = \kappa_i + a_i \sin\sigma_i - b_i \cos\sigma_i,

the branch with D_i > 0, which is the stable one whenever kappa_i > sqrt(a_i^2 + b_i^2)
(the cable stiffer than the bracket's torque). The swivel encoder reads sigma_i + delta_i,
so Eq. (19) becomes wrap(sigma_i(p_k) + delta_i(p_k) - sigma^0_i - Delta sigma*_{k,i})
(:func:`cdprlib.calibration.blocks.swivel.swivel_residual`). The cable's length and its
force on the platform are those of the aligned pulley: the misalignment changes the length
by O(r delta^2) (50 um at 3 deg with r = 25 mm), below any winch encoder's noise floor.
kappa_i uses the tensions of Eq. (12) at the pose: the group needs no tension sensor.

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

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe", "stiffness",
           "stiffness_rates", "misalignment", "misalignment_partials", "swivel_rates", "torques"]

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


def torques(values, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(a, b), each (..., n), N m, from the group's values (..., 2n) = [a_1, b_1, ..., a_n, b_n]."""
    v = np.asarray(values, float)
    ab = v.reshape(v.shape[:-1] + (n, 2))
    return ab[..., 0], ab[..., 1]


def stiffness(robot, kin, T) -> np.ndarray:
    """kappa_i = T_i r_i (1 + cos psi_i) s_i / ||rho_i|| (..., n), N m per rad: minus the derivative
    of the cable's moment about the swivel axis k_i with respect to the pulley's turn out of the
    cable's plane (module docstring).

    kin : :class:`cdprlib.kinematics.Kinematics` at the poses (batch shape (...)); T : (..., n)
    the tensions (Eq. 12), N.
    """
    return T * robot.radius * (1.0 + np.cos(kin.psi)) * kin.s / kin.rho_norm


def stiffness_rates(robot, kin, T, dT, cable) -> np.ndarray:
    """d kappa / dq (N, n, q) from the tension rates dT (N, n, q) and ``cable``, the rates of the
    cable's own scalars from their gradients with respect to A_i (:class:`cdprlib.calibration.state.Rates`).

    kappa depends on psi, s = u . (a - d) and ||rho|| through A_i (base-frame gradients n/||rho||
    (Eq. 27), u_i and (A_i - C_i)/||rho||, C_i = D_i + r_i u_i) and on T.
    """
    r = robot.radius
    c1 = 1.0 + np.cos(kin.psi)
    rho = kin.rho_norm
    # kappa = T r c1 s / rho; its gradient wrt A_i at fixed T (N, n, 3)
    ac = kin.a - robot.d - r[:, None] * kin.u  # A_i - C_i
    g = (T * r / rho)[..., None] * (-np.sin(kin.psi)[..., None] * kin.s[..., None] * kin.n / rho[..., None]
                                    + c1[..., None] * kin.u
                                    - (c1 * kin.s / rho)[..., None] * ac / rho[..., None])
    return (r * c1 * kin.s / rho)[..., None] * dT + cable(g)


def misalignment(sigma, kappa, a, b) -> np.ndarray:
    """delta = atan2(N, D) (..., n), rad: the pulleys' turn out of the cable's plane where
    -kappa sin(delta) + a cos(sigma + delta) + b sin(sigma + delta) = 0 (module docstring).

    sigma : (..., n) the swivel angles of Eq. (3); kappa : (..., n) :func:`stiffness`; a, b : the
    torques, broadcastable, N m.
    """
    cs, sn = np.cos(sigma), np.sin(sigma)
    return np.arctan2(a * cs + b * sn, kappa + a * sn - b * cs)


def misalignment_partials(sigma, kappa, a, b) -> dict:
    """The partial derivatives of :func:`misalignment`: ``{"sigma", "kappa", "a", "b"}``, each (..., n).

    With N, D of the module docstring and E = N^2 + D^2: d delta = (D dN - N dD) / E, where
    dN/dsigma = kappa - D, dD/dsigma = N, dN/da = cos sigma, dD/da = sin sigma, dN/db = sin sigma,
    dD/db = -cos sigma, dD/dkappa = 1.
    """
    cs, sn = np.cos(sigma), np.sin(sigma)
    N = a * cs + b * sn
    D = kappa + a * sn - b * cs
    E = N * N + D * D
    return {"sigma": (D * (kappa - D) - N * N) / E, "kappa": -N / E, "a": (D * cs - N * sn) / E,
            "b": (D * sn + N * cs) / E}


def swivel_rates(inp, rates) -> np.ndarray:
    """d(sigma + delta)/dq (N, n, q): the swivel rows' Jacobian from the rates, with the torques
    of ``inp.shared`` (one point: (2n,))."""
    robot, st = inp.robot, inp.state
    a, b = torques(inp.shared[NAME], robot.n)
    kin = st.kin
    kappa = stiffness(robot, kin, st.T)
    d = misalignment_partials(kin.sigma, kappa, a, b)
    dkappa = stiffness_rates(robot, kin, st.T, rates.dT, rates.cable)
    return (1.0 + d["sigma"])[..., None] * rates.dsigma + d["kappa"][..., None] * dkappa


def point_columns(inp, kind: str) -> np.ndarray | None:
    """d(swivel rows)/d(a, b) (N, n, 2n), unweighted, at the poses and torques of ``inp``: cable i's
    d delta_i / d a_i and d delta_i / d b_i in columns 2i, 2i + 1; None for other kinds."""
    if kind != "swivel":
        return None
    robot, st = inp.robot, inp.state
    n = robot.n
    a, b = torques(inp.shared[NAME], n)
    kappa = stiffness(robot, st.kin, st.T)
    d = misalignment_partials(st.kin.sigma, kappa, a, b)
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

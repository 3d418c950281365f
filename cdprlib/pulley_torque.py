r"""The torque balance of a swivel pulley turned out of the cable's plane by a torque about its axis.

The model of Eqs. (2)-(3) takes each swivel pulley to turn freely about its swivel axis
k_i until its plane contains the attachment point A_i. A real pulley has a bracket whose
weight acts off the swivel axis (unless the axis is vertical): a torque about k_i that
depends on the pulley's angle phi in its frame, tau_i(phi) = a_i cos(phi) + b_i sin(phi)
(the bracket's centre of mass turns with phi in the plane normal to k_i; gravity's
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
(the cable stiffer than the bracket's torque). A torque c_i that does not depend on the
pulley's angle (the hinge's friction, -f_i times the sign of the swivel motion into the
set, :func:`friction_torque`) adds to the balance: then D_i sin(delta_i) - N_i cos(delta_i) = c_i,
delta_i = atan2(N_i, D_i) + asin(c_i / sqrt(N_i^2 + D_i^2)). The swivel encoder reads sigma_i + delta_i,
so Eq. (19) becomes wrap(sigma_i(p_k) + delta_i(p_k) - sigma^0_i - Delta sigma*_{k,i})
(:func:`cdprlib.calibration.blocks.swivel.swivel_residual`). The cable's length and its
force on the platform are those of the aligned pulley: the misalignment changes the length
by O(r delta^2) (50 um at 3 deg with r = 25 mm), below any winch encoder's noise floor.
kappa_i uses the tensions of Eq. (12) at the pose: the group needs no tension sensor.

References: [IMC19]_, Eqs. (2)-(7), (12), (19).
"""

from __future__ import annotations

import numpy as np

__all__ = ["torques", "stiffness", "stiffness_gradient", "misalignment", "misalignment_partials", "friction_torque",
           "MOTION_DEADBAND", "swivel_motion"]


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


def stiffness_gradient(robot, kin, T) -> tuple[np.ndarray, np.ndarray]:
    """(d kappa / dT (..., n), d kappa / dA_i at fixed T (..., n, 3)): the partial derivatives of
    :func:`stiffness`, base frame.

    kappa depends on A_i through psi, s = u . (a - d) and ||rho||, with the base-frame
    gradients n/||rho|| (Eq. 27), u_i and (A_i - C_i)/||rho||, C_i = D_i + r_i u_i (the
    tangent length ||rho|| = sqrt(norm(A_i - C_i)^2 - r_i^2), and A_i - C_i is normal to w_i).
    """
    r = robot.radius
    c1 = 1.0 + np.cos(kin.psi)
    rho = kin.rho_norm
    ac = kin.a - robot.d - r[:, None] * kin.u  # A_i - C_i
    g = (T * r / rho)[..., None] * (-(np.sin(kin.psi) * kin.s / rho)[..., None] * kin.n
                                    + c1[..., None] * kin.u
                                    - (c1 * kin.s / rho ** 2)[..., None] * ac)
    return r * c1 * kin.s / rho, g


def misalignment(sigma, kappa, a, b, c=0.0) -> np.ndarray:
    """delta (..., n), rad: the pulleys' turn out of the cable's plane where
    -kappa sin(delta) + a cos(sigma + delta) + b sin(sigma + delta) + c = 0 (module docstring):
    delta = atan2(N, D) + asin(c / sqrt(N^2 + D^2)).

    sigma : (..., n) the swivel angles of Eq. (3); kappa : (..., n) :func:`stiffness`; a, b : the
    bracket's torques, c : a torque independent of the pulley's angle (the hinge's friction,
    :func:`friction_torque`), broadcastable, N m. NaN where no balance exists (abs(c) above the
    largest restoring torque sqrt(N^2 + D^2)).
    """
    cs, sn = np.cos(sigma), np.sin(sigma)
    N = a * cs + b * sn
    D = kappa + a * sn - b * cs
    delta = np.arctan2(N, D)
    if np.any(c != 0.0):
        with np.errstate(invalid="ignore"):
            delta = delta + np.arcsin(c / np.sqrt(N * N + D * D))
    return delta


def misalignment_partials(sigma, kappa, a, b, c=0.0) -> dict:
    """The partial derivatives of :func:`misalignment`: ``{"sigma", "kappa", "a", "b", "c"}``, each (..., n).

    With N, D of the module docstring and E = N^2 + D^2: d delta = (D dN - N dD) / E +
    (dc - c (N dN + D dD) / E) / sqrt(E - c^2), where dN/dsigma = kappa - D, dD/dsigma = N,
    dN/da = cos sigma, dD/da = sin sigma, dN/db = sin sigma, dD/db = -cos sigma, dD/dkappa = 1.
    """
    cs, sn = np.cos(sigma), np.sin(sigma)
    N = a * cs + b * sn
    D = kappa + a * sn - b * cs
    E = N * N + D * D
    c = np.asarray(c, float)
    with np.errstate(invalid="ignore"):
        q = 1.0 / np.sqrt(E - c * c)  # the asin term's factor (1/sqrt(E) when c = 0)
    parts = {"sigma": (kappa - D, N), "kappa": (0.0, 1.0), "a": (cs, sn), "b": (sn, -cs)}
    out = {k: (D * dN - N * dD) / E - c * q * (N * dN + D * dD) / E for k, (dN, dD) in parts.items()}
    out["c"] = q + 0.0 * E
    return out


#: A pulley whose swivel angle changed by at most this much since the previous set did not move
#: (rad): two counts of a 16-bit swivel encoder. Its friction torque is then taken as zero.
MOTION_DEADBAND = 2.0 * 2.0 * np.pi / 2 ** 16


def friction_torque(f, motion) -> np.ndarray:
    """The hinge's friction torque -f_i m_{k,i} (..., n), N m: f (n,) >= 0 the friction of each
    pulley, motion (..., n) the sign of its swivel motion into the set (+1, -1, or 0 when it did
    not move; :func:`swivel_motion`). Friction opposes the motion, so the pulley stops short of its
    balance, on the side it came from."""
    return -np.asarray(f, float) * motion


def swivel_motion(dsigma, deadband: float = MOTION_DEADBAND) -> np.ndarray:
    """(K, n) the sign of each pulley's swivel motion into each row of the increments dsigma
    (K, n), rad, from the previous row (from zero for the first): 0 where it moved by at most
    ``deadband`` rad (static friction holds it anywhere within +-f then; no torque is assumed)."""
    d = np.diff(np.vstack([np.zeros((1, dsigma.shape[-1])), np.asarray(dsigma, float)]), axis=0)
    return np.where(np.abs(d) > deadband, np.sign(d), 0.0)

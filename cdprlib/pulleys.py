"""Points of a swivel pulley and of the cable wrapped on it at a pose, for drawing the robot.

The geometry is that of Eqs. (2)-(7) (:mod:`cdprlib.kinematics`): pulley i turns about its
swivel axis k_i through D_i; at a pose its plane is spanned by u_i and k_i, its centre is
C_i = D_i + r_i u_i, and the cable runs on the groove from D_i to the tangent point B_i,
where the straight part rho_i towards A_i begins. This module turns one pose's
:class:`~cdprlib.kinematics.Kinematics` into the points of those curves; it computes no
new quantity of the model.
"""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics

__all__ = ["pulley_geometry"]


def pulley_geometry(robot, kin: Kinematics, i: int, npts: int = 120) -> dict[str, np.ndarray]:
    """Points of pulley ``i`` and of the cable wrapped on it at one pose.

    The pulley is the circle of radius r_i in the swivel plane spanned by u_i and k_i,
    centred at C_i = D_i + r_i u_i. In the coordinates of that plane (the angle about C_i
    from u_i towards k_i), D_i is at the angle pi and the tangent point B_i at psi_i
    (Eq. 7), so the wrapped arc from D_i to B_i spans the wrap angle pi - psi_i of Eq. (6).

    Parameters
    ----------
    robot : cdprlib.robot.Robot
    kin : Kinematics
        The kinematics of a single pose (batch shape ``()``, ``kin.u`` of shape (n, 3)), as
        ``inverse_kinematics(robot, pose)`` returns it for a pose of shape (6,).
    i : int
        The cable, 0-based.
    npts : int
        Points of the full circle; the arc gets ``max(8, int(npts (pi - psi_i) / (2 pi)))``.

    Returns
    -------
    dict of ndarray
        Base-frame coordinates, metres: ``circle`` (npts, 3), the pulley, from the angle 0
        (the point C_i + r_i u_i) round to 2 pi; ``arc`` (k, 3), the wrapped cable from D_i
        to B_i; ``B``, ``C`` and ``D`` (3,), the tangent point, the centre and D_i.
    """
    r = robot.radius[i]
    u, k = kin.u[i], robot.frames[i, 2]
    D = robot.d[i]
    C = D + r * u
    th = np.linspace(0, 2 * np.pi, npts)
    circle = C + r * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * k)
    psi = kin.psi[i]
    ta = np.linspace(np.pi, psi, max(8, int(npts * (np.pi - psi) / (2 * np.pi))))
    arc = C + r * (np.cos(ta)[:, None] * u + np.sin(ta)[:, None] * k)
    B = kin.a[i] - kin.rho[i]
    return {"circle": circle, "arc": arc, "B": B, "C": C, "D": D}

r"""An inclinometer / AHRS on the platform: the rows of its roll and pitch, absolute.

Such a sensor gives the angles phi, theta of a rotation M = Rx(phi) Ry(theta) Rz(psi)
(:mod:`cdprlib.rotation`: phi = atan2(-M[1, 2], M[2, 2]), theta = asin(M[0, 2])) from gravity:
they are absolute. Mounted along the platform frame it reads the pose's own angles, M = R(p_k);
turned on the platform by the constant rotation R_m = Rx(alpha) Ry(beta) of the
``inclinometer-mount`` group (:mod:`.inclinometer_mount`), when it is estimated, it reads those
of M = R(p_k) R_m. Log columns ``roll, pitch`` (rad; the log's ``yaw_rel`` is the :mod:`.yaw`
block's, which stays the pose's psi: its own offset psi^0 takes the mount's turn about z)::

    r_k = [phi(M_k) - roll*_k,  theta(M_k) - pitch*_k].

Jacobian. Without the mount, the rates of the pose's own angles, d r / dp = [0, e_phi; 0,
e_theta] (``rates.deps``). With it, from d M = [omega]x M (omega the base-frame angular
velocity per variable, ``rates.omega``): only M's third column m = M e_z enters phi and theta,
d m = omega x m, and

    d phi = (m_1 d m_2 - m_2 d m_1) / (m_1^2 + m_2^2),  d theta = d m_0 / sqrt(m_1^2 + m_2^2)

(:func:`angle_rates`); both are zero for variables that do not turn the platform.

References: [IMC19]_ (the pose and its angles).
"""

from __future__ import annotations

import numpy as np

from ...rotation import angles_from_rotation, skew

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "COLUMNS", "MOUNT",
           "rows", "equations", "row_names", "readings", "pose_columns", "mount_rotation", "angle_rates", "residual",
           "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "inclinometer"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows.
NOISE = "incl_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = True
#: The unit of its rows and of their noise.
UNIT = "rad"
#: True when its rows are weighted even without a declared noise (by the default one): their
#: unit cannot be added to the encoders' unweighted (``NEEDS_WEIGHTS`` of the calibration).
NEEDS_WEIGHTS = True
#: (2, 6) bool: the pose coordinate each row depends on (the sparsity of B_k): its own angle
#: (with the mount estimated, every angle: :func:`pose_columns`).
POSE_COLUMNS = np.eye(6, dtype=bool)[3:5]
#: The log columns.
COLUMNS = ("roll", "pitch")
#: The name of the mounting group (:mod:`.inclinometer_mount`).
MOUNT = "inclinometer-mount"


def rows(n: int) -> int:
    return 2


def equations(n: int) -> int:
    return 2


def row_names(n: int) -> list[str]:
    return list(COLUMNS)


def readings(log) -> np.ndarray | None:
    """The readings (lam + 1, 2) rad, or None when the log has no roll, pitch, yaw_rel columns."""
    return None if log.incl is None else np.array(log.incl[:, :2])


def pose_columns(estimate) -> np.ndarray:
    """(2, 6) bool: the sparsity of the rows with the groups ``estimate``: :data:`POSE_COLUMNS`,
    or, with the mount estimated, phi(R R_m) on the three angles and theta(R R_m) on theta and
    psi (M[0, 2] is the same for Rx(phi) M: the roll of the pose does not move it)."""
    if MOUNT in estimate:
        cols = np.zeros((2, 6), dtype=bool)
        cols[0, 3:] = cols[1, 4:] = True
        return cols
    return POSE_COLUMNS


def mount_rotation(mount) -> np.ndarray:
    """R_m = Rx(alpha) Ry(beta) (..., 3, 3) from mount (..., 2) = [alpha, beta], rad."""
    mount = np.asarray(mount, float)
    ca, sa = np.cos(mount[..., 0]), np.sin(mount[..., 0])
    cb, sb = np.cos(mount[..., 1]), np.sin(mount[..., 1])
    z = np.zeros_like(ca)
    Rm = np.stack([np.stack([cb, z, sb], -1),
                   np.stack([sa * sb, ca, -sa * cb], -1),
                   np.stack([-ca * sb, sa, ca * cb], -1)], -2)
    return Rm


def angle_rates(M: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d(phi(M), theta(M)) / dq (N, 2, q) when d M / dq = [omega_q]x M.

    Parameters
    ----------
    M : (N, 3, 3) ndarray
        The rotations whose angles are read (base frame from the sensor's).
    omega : (N, 3, q) ndarray
        The base-frame angular velocity of M per unit of each variable, rad per unit.

    Returns
    -------
    (N, 2, q) ndarray
        The rates of phi = atan2(-M[1, 2], M[2, 2]) and theta = asin(M[0, 2]), rad per unit.
    """
    m = M[:, :, 2]
    dm = -skew(m) @ omega  # omega x m
    h2 = m[:, 1] ** 2 + m[:, 2] ** 2
    dphi = (m[:, 1, None] * dm[:, 2] - m[:, 2, None] * dm[:, 1]) / h2[:, None]
    dtheta = dm[:, 0] / np.sqrt(h2)[:, None]
    return np.stack([dphi, dtheta], axis=1)


def residual(inp) -> np.ndarray:
    """[phi(M) - roll*, theta(M) - pitch*] (lead..., 2) at the poses of ``inp``, M = R or R R_m."""
    mount = inp.shared.get(MOUNT)
    if mount is None:
        return inp.view(inp.state.kin.poses[:, 3:5]) - inp.readings[KIND]
    M = inp.view(inp.state.kin.R) @ mount_rotation(mount)
    return angles_from_rotation(M)[..., :2] - inp.readings[KIND]


def jacobian(inp, rates) -> np.ndarray:
    """d(phi, theta) / dq (N, 2, q): ``rates.deps`` without the mount, :func:`angle_rates` of
    ``rates.omega`` with it; zero when the variables do not turn the platform."""
    mount = inp.shared.get(MOUNT)
    if mount is None:
        if rates.deps is None:
            return np.zeros(rates.K.shape[:1] + (2,) + rates.K.shape[2:])
        return np.array(rates.deps[:, :2])
    if rates.omega is None:
        return np.zeros(rates.K.shape[:1] + (2,) + rates.K.shape[2:])
    return angle_rates(inp.state.kin.R @ mount_rotation(mount), rates.omega)

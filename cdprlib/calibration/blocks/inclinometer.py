r"""An inclinometer / AHRS on the platform: the rows of roll, pitch (absolute) and yaw (relative).

Such a sensor gives the platform's angles phi, theta, psi of R = Rx(phi) Ry(theta) Rz(psi)
(the pose's own angles, :mod:`cdprlib.rotation`). Roll and pitch are absolute: the sensor
finds them from gravity. Its yaw has no fixed zero (it drifts from a magnetometer or an
integrated gyro), so only yaw differences count: the yaw row carries one shared unknown,
the yaw offset psi^0 (``"yaw0"``), as the encoders carry sigma^0 and l^0. Log columns
``roll, pitch, yaw_rel`` (rad)::

    r_k = [phi_k - roll*_k,  theta_k - pitch*_k,  wrap(psi_k - psi^0 - yaw*_k)].

Jacobian: the rates of the pose's own angles, d r / dp = [0, I], zero for variables that
do not turn the platform, and -1 on psi^0 for the yaw row. The sensor is assumed mounted along the platform
frame; a mounting rotation would add a constant rotation to R (not modelled here).

References: [IMC19]_ (the pose and its angles).
"""

from __future__ import annotations

import numpy as np

from ...fgs import wrap_angle

__all__ = ["KIND", "OFFSET", "NOISE", "POSE_COLUMNS", "COLUMNS", "rows", "equations", "row_names", "readings",
           "offset_pattern", "offset_start", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "inclinometer"
#: The shared unknown the block brings: the yaw offset psi^0, rad.
OFFSET = "yaw0"
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows.
NOISE = "incl_std"
#: (3, 6) bool: the pose coordinate each row depends on (the sparsity of B_k): its own angle.
POSE_COLUMNS = np.hstack([np.zeros((3, 3), bool), np.eye(3, dtype=bool)])
#: The log columns.
COLUMNS = ("roll", "pitch", "yaw_rel")


def rows(n: int) -> int:
    return 3


def equations(n: int) -> int:
    return 3


def row_names(n: int) -> list[str]:
    return list(COLUMNS)


def readings(log) -> np.ndarray | None:
    """The readings (lam + 1, 3) rad, or None when the log has no roll, pitch, yaw_rel columns."""
    return None if log.incl is None else np.array(log.incl)


def offset_pattern(n: int) -> np.ndarray:
    """(3, 1) bool: the offset psi^0 enters the yaw row only."""
    return np.array([[False], [False], [True]])


def offset_start(poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """(1,) the yaw offset psi^0 that fits poses (lam, 6) to the readings (lam, 3) best: the
    circular mean of psi_k - yaw*_k, rad."""
    d = np.asarray(poses)[:, 5] - np.asarray(readings)[:, 2]
    return np.array([np.arctan2(np.sin(d).mean(), np.cos(d).mean())])


def residual(inp) -> np.ndarray:
    """[phi - roll*, theta - pitch*, wrap(psi - psi^0 - yaw*)] (lead..., 3) at the poses of ``inp``."""
    eps = inp.view(inp.state.kin.poses[:, 3:6])
    r = eps - inp.readings[KIND]
    yaw0 = np.asarray(inp.shared[OFFSET])[..., 0]
    return np.concatenate([r[..., :2], wrap_angle(r[..., 2] - yaw0)[..., None]], axis=-1)


def jacobian(inp, rates) -> np.ndarray:
    """d eps / dq (N, 3, q), the rates of the pose's angles (``rates.deps``: [0, I] on the pose);
    zero when the variables do not turn the platform."""
    if rates.deps is None:
        return np.zeros(rates.K.shape[:1] + (3,) + rates.K.shape[2:])
    return np.array(rates.deps)

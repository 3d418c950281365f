r"""An inclinometer / AHRS's yaw: the row of its yaw, relative, with a shared offset.

The yaw of an AHRS has no fixed zero (a magnetometer's or an integrated gyro's): the log's
``yaw_rel`` (rad) is read from an arbitrary zero, so the row carries one shared unknown,
the yaw offset psi^0 (``"yaw0"``), as the encoders carry sigma^0 and l^0::

    r_k = wrap(psi_k - psi^0 - yaw*_k).

It also drifts: on the lab's real 27-set run of 2025 its yaw moved steadily against the
pose the cables and the roll and pitch give, by about 1.2 degrees a minute (8 degrees over
the run's 4.6 minutes), which is why it is a sensor of its own, chosen apart from the roll
and pitch (:mod:`.inclinometer`). Jacobian: d r / dp = [0, e_psi], -1 on psi^0.

References: [IMC19]_ (the pose and its angles).
"""

from __future__ import annotations

import numpy as np

from ...fgs import wrap_angle

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "offset_pattern", "offset_start", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "yaw"
#: The shared unknown the block brings: the yaw offset psi^0, rad.
OFFSET = "yaw0"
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
#: (1, 6) bool: the row depends on the pose's yaw psi only.
POSE_COLUMNS = np.eye(6, dtype=bool)[5:6]


def rows(n: int) -> int:
    return 1


def equations(n: int) -> int:
    return 1


def row_names(n: int) -> list[str]:
    return ["yaw_rel"]


def readings(log) -> np.ndarray | None:
    """The readings (lam + 1, 1) rad, or None when the log has no roll, pitch, yaw_rel columns."""
    return None if log.incl is None else np.array(log.incl[:, 2:3])


def offset_pattern(n: int) -> np.ndarray:
    """(1, 1) bool: one offset, on the one row."""
    return np.ones((1, 1), dtype=bool)


def offset_start(poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """(1,) the yaw offset psi^0 that fits poses (lam, 6) to the readings (lam, 1) best: the
    circular mean of psi_k - yaw*_k, rad."""
    d = np.asarray(poses)[:, 5] - np.asarray(readings)[:, 0]
    return np.array([np.arctan2(np.sin(d).mean(), np.cos(d).mean())])


def residual(inp) -> np.ndarray:
    """wrap(psi - psi^0 - yaw*) (lead..., 1) at the poses of ``inp``."""
    psi = inp.view(inp.state.kin.poses[:, 5:6])
    return wrap_angle(psi - inp.shared[OFFSET] - inp.readings[KIND])


def jacobian(inp, rates) -> np.ndarray:
    """d psi / dq (N, 1, q) (``rates.deps``); zero when the variables do not turn the platform."""
    if rates.deps is None:
        return np.zeros(rates.K.shape[:1] + (1,) + rates.K.shape[2:])
    return np.array(rates.deps[:, 2:3])

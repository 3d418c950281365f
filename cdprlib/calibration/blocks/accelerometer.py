r"""A platform accelerometer (or inclinometer / AHRS) at rest: the rows f(p_k) - f*_k, f = R^T (-g).

At rest an accelerometer fixed to the platform reads the specific force f = R^T (-g) in
the platform frame (axes along it; :func:`cdprlib.statics.specific_force`): f = R^T [0, 0, 9.81] m/s^2
for gravity along -z. Log
columns ``acc_x, acc_y, acc_z`` (m/s^2). With d R = [omega]x R and omega = H d eps (Eq. 24),
d f = -R^T (omega x (-g)) = R^T [-g]x omega, so d f / dp = [0, R^T [-g]x H]. The 3 rows give
only 2 independent equations on the pose: ||f|| = ||g|| at every pose.

References: [IMC19]_, Eq. (24).
"""

from __future__ import annotations

import numpy as np

from ...rotation import skew
from ...statics import specific_force

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "COLUMNS", "rows",
           "equations", "row_names", "readings", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "accelerometer"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows, or None (exact rows).
NOISE = "acc_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = True
#: The unit of its rows and of their noise.
UNIT = "m/s^2"
#: True when its rows are weighted even without a declared noise (by the default one): their
#: unit cannot be added to the encoders' unweighted (``NEEDS_WEIGHTS`` of the calibration).
NEEDS_WEIGHTS = False
#: (6,) bool: the pose coordinates its rows can depend on (the sparsity of B_k).
POSE_COLUMNS = np.array([False, False, False, True, True, True])
#: The log columns.
COLUMNS = ("acc_x", "acc_y", "acc_z")


def rows(n: int) -> int:
    return 3


def equations(n: int) -> int:
    return 2


def row_names(n: int) -> list[str]:
    return list(COLUMNS)


def readings(log) -> np.ndarray | None:
    """The readings f*_k (lam + 1, 3), m/s^2, or None when the log has no acc_x.. columns."""
    return None if log.acc is None else np.array(log.acc)


def residual(inp) -> np.ndarray:
    """f(p_k) - f*_k (lead..., 3) at the poses of ``inp``."""
    return inp.view(specific_force(inp.robot, inp.state.kin.R)) - inp.readings[KIND]


def jacobian(inp, rates) -> np.ndarray:
    """d f / dq = R^T [-g]x omega (N, 3, q); zero when the variables do not turn the platform."""
    if rates.omega is None:
        return np.zeros(rates.K.shape[:1] + (3,) + rates.K.shape[2:])
    R = inp.state.kin.R
    return np.swapaxes(R, -1, -2) @ skew(-inp.robot.gravity_vector) @ rates.omega

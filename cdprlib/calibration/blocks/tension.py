r"""Load cells on the cables: the rows T(p_k) - T*_k, T the tensions of Eq. (12).

The log's T columns, in newtons, read as measured tensions (a load cell per cable, or the
set-points themselves as a noisy measurement) against the tensions the model gives at the
pose, T = J_a^{-T} W_a (Eq. 12, :func:`cdprlib.statics.tensions`). Jacobian: differentiating
J_a^T T = W_a, d T/dq = -J_a^{-T} K_a with K the matrix of Eq. (28).

References: [IMC19]_, Eq. (12).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "tension"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows, or None (exact rows).
NOISE = "tension_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = False
#: The unit of its rows and of their noise.
UNIT = "N"
#: True when its rows are weighted even without a declared noise (by the default one): their
#: unit cannot be added to the encoders' unweighted (``NEEDS_WEIGHTS`` of the calibration).
NEEDS_WEIGHTS = False
#: (6,) bool: the pose coordinates its rows can depend on (the sparsity of B_k).
POSE_COLUMNS = np.ones(6, bool)


def rows(n: int) -> int:
    return n


def equations(n: int) -> int:
    return n


def row_names(n: int) -> list[str]:
    return [f"T_{i + 1}" for i in range(n)]


def readings(log) -> np.ndarray:
    """The T columns (lam + 1, n), N (the caller checks that the log is in newtons)."""
    return np.array(log.T)


def residual(inp) -> np.ndarray:
    """T(p_k) - T*_k (lead..., n) at the poses of ``inp``."""
    return inp.view(inp.state.T) - inp.readings[KIND]


def jacobian(inp, rates) -> np.ndarray:
    """d T / dq (N, n, q)."""
    return rates.dT

r"""A load cell on each cable: the rows T(p_k) - tau*_k, T the tensions of Eq. (12).

The log's ``tau_1..tau_n`` columns (N) are the load cells' readings; the model's tensions at
the pose are T = J_a^{-T} W_a (Eq. 12, :func:`cdprlib.statics.tensions`). The same model as
the ``tension`` block (:mod:`.tension`), which reads the set-point columns T_i instead: a
robot with load cells has both, and they differ (the controller tracks its set-point only
so well). Jacobian: d T/dq = -J_a^{-T} K_a with K the matrix of Eq. (28).

References: [IMC19]_, Eq. (12).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "load-cell"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows.
NOISE = "load_cell_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = False
#: The unit of its rows and of their noise.
UNIT = "N"
#: True when its rows are weighted even without a declared noise (by the default one): their
#: unit cannot be added to the encoders' unweighted (``NEEDS_WEIGHTS`` of the calibration).
NEEDS_WEIGHTS = True
#: (6,) bool: the pose coordinates its rows can depend on (the sparsity of B_k).
POSE_COLUMNS = np.ones(6, bool)


def rows(n: int) -> int:
    return n


def equations(n: int) -> int:
    return n


def row_names(n: int) -> list[str]:
    return [f"tau_{i + 1}" for i in range(n)]


def readings(log) -> np.ndarray | None:
    """The tau columns (lam + 1, n), N, or None when the log has no load cells."""
    return None if log.tau is None else np.array(log.tau)


def residual(inp) -> np.ndarray:
    """T(p_k) + c - tau*_k (lead..., n) at the poses of ``inp``, c the ``load-cell-offset`` group
    when it is estimated (:mod:`.load_cell_offset`), else 0."""
    r = inp.view(inp.state.T) - inp.readings[KIND]
    offset = inp.shared.get("load-cell-offset")
    return r if offset is None else r + offset


def jacobian(inp, rates) -> np.ndarray:
    """d T / dq (N, n, q)."""
    return rates.dT

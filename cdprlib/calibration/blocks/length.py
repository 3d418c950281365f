r"""The winch encoders: Eq. (18), the rows l(p_k) - l^0 - c o Delta l*_k.

Incremental winch encoders give each cable length only up to its unknown start value l^0
(a shared unknown of Eq. 21): l*_k = l^0 + Delta l*_k. The factors c are 1 unless the
``winch-scale`` group is estimated (:mod:`.winch_scale`: the true increment is c times the
logged one). Log columns ``dl_1..dl_n`` (m). Pose Jacobian: Eq. (23); the l^0 column is -I.

References: [IMC19]_, Eqs. (17), (18), (23).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "length_residual", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "length"
#: The shared unknown the block brings (its start value), or None.
OFFSET = "l0"
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows, or None (exact rows).
NOISE = "dl_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = False
#: The unit of its rows and of their noise.
UNIT = "m"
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
    return [f"dl_{i + 1}" for i in range(n)]


def readings(log) -> np.ndarray | None:
    """The increments Delta l*_k (lam + 1, n), m, or None when the log has no dl_i columns."""
    return None if log.dl is None else np.array(log.dl)


def length_residual(l, l0, dl, scale=None) -> np.ndarray:
    """Eq. (18): l(p_k) - l^0 - c o Delta l*_k, (..., n), m.

    l : (..., n) the cable lengths of Eq. (8) at the poses; l0 : the start lengths,
    broadcastable; dl : (..., n) the measured increments; scale : the winch factors c
    (broadcastable), None for c = 1.
    """
    return l - l0 - (dl if scale is None else scale * dl)


def residual(inp) -> np.ndarray:
    """The length rows (lead..., n) at the poses of ``inp``."""
    return length_residual(inp.view(inp.state.kin.l), inp.shared["l0"], inp.readings[KIND],
                           inp.shared.get("winch-scale"))


def jacobian(inp, rates) -> np.ndarray:
    """d l / dq (N, n, q): with the pose rates, Eq. (23)."""
    return rates.dl

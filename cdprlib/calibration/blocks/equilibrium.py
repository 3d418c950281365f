r"""The equilibrium condition: Eq. (13), the rows F3(p_k), always part of the residual.

The platform hangs in static equilibrium at every measured pose: with the tensions of
Eq. (12), T = J_a^{-T} W_a, the remaining 6 - n wrench coordinates must balance,
F3 = J_u^T T - W_u = 0 (N or N m). Model equations: they carry no noise (their weight is
:data:`cdprlib.noise.F3_WEIGHT` under a declared noise). Jacobian: Eq. (28),
dF3/dq = K_u + J_u^T dT/dq with dT/dq = -J_a^{-T} K_a.

References: [IMC19]_, Eqs. (12), (13), (25), (28).
"""

from __future__ import annotations

import numpy as np

from ...statics import complement

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "residual", "equilibrium_jacobian", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "equilibrium"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows, or None (exact rows).
NOISE = None
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = False
#: The unit of its rows: None, mixed (N for a force row, N m for a moment row).
UNIT = None
#: True when its rows are weighted even without a declared noise (by the default one): their
#: unit cannot be added to the encoders' unweighted (``NEEDS_WEIGHTS`` of the calibration).
NEEDS_WEIGHTS = False
#: (6,) bool: the pose coordinates its rows can depend on (the sparsity of B_k).
POSE_COLUMNS = np.ones(6, bool)


def rows(n: int) -> int:
    return 6 - n


def equations(n: int) -> int:
    return 6 - n


def row_names(n: int) -> list[str]:
    return [f"F3_{i + 1}" for i in range(6 - n)]


def readings(log) -> None:
    """The equilibrium rows read nothing from the log."""
    return None


def residual(inp) -> np.ndarray:
    """F3 of Eq. (13) (lead..., 6 - n) at the poses of ``inp``."""
    return inp.view(inp.state.F3)


def equilibrium_jacobian(st, K: np.ndarray, dT: np.ndarray) -> np.ndarray:
    """Eq. (28): dF3/dq = K_u + J_u^T dT/dq, (N, 6 - n, q), from K (N, 6, q) and dT (N, n, q)."""
    uc = list(complement(st.split))
    return K[:, uc, :] + np.swapaxes(st.J[..., uc], -1, -2) @ dT


def jacobian(inp, rates) -> np.ndarray:
    """dF3/dq (N, 6 - n, q): Eq. (28)."""
    return equilibrium_jacobian(inp.state, rates.K, rates.dT)

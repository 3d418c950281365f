r"""The swivel encoders: Eq. (19), the rows sigma(p_k) - sigma^0 - Delta sigma*_k.

Incremental swivel encoders give each angle only up to its unknown start value sigma^0
(a shared unknown of Eq. 21): sigma*_k = sigma^0 + Delta sigma*_k. The residual is wrapped to
(-pi, pi]; the measured increments are unwrapped (encoder counts), so the wrap only removes
whole turns. Log columns ``dsigma_1..dsigma_n`` (rad). Pose Jacobian: Eq. (23); the
sigma^0 column is -I. With the ``swivel-torque`` and ``swivel-friction`` groups (:mod:`.swivel_torque`,
:mod:`.swivel_friction`) the encoder reads sigma(p_k) + delta(p_k), the pulleys turned out of
the cable's plane by their torques.

References: [IMC19]_, Eqs. (16), (19), (23).
"""

from __future__ import annotations

import numpy as np

from ...fgs import wrap_angle
from ...pulley_torque import misalignment, stiffness
from . import swivel_torque

__all__ = ["KIND", "OFFSET", "NOISE", "ANGULAR", "UNIT", "NEEDS_WEIGHTS", "POSE_COLUMNS", "rows", "equations",
           "row_names", "readings", "swivel_residual", "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "swivel"
#: The shared unknown the block brings (its start value), or None.
OFFSET = "sigma0"
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows, or None (exact rows).
NOISE = "dsigma_std"
#: True when its rows read the pose's angular rates (``rates.omega``, ``rates.deps``), which
#: :func:`cdprlib.calibration.state.pose_rates` computes only when asked (``angular``).
ANGULAR = False
#: The unit of its rows and of their noise.
UNIT = "rad"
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
    return [f"dsigma_{i + 1}" for i in range(n)]


def readings(log) -> np.ndarray | None:
    """The increments Delta sigma*_k (lam + 1, n), rad, or None when the log has no dsigma_i columns."""
    return None if log.dsigma is None else np.array(log.dsigma)


def swivel_residual(sigma, sigma0, dsigma) -> np.ndarray:
    """Eq. (19): wrap(sigma(p_k) - sigma^0 - Delta sigma*_k), (..., n), rad.

    sigma : (..., n) the swivel angles of Eq. (3) at the poses; sigma0 : the start angles,
    broadcastable; dsigma : (..., n) the measured increments.
    """
    return wrap_angle(sigma - sigma0 - dsigma)


def residual(inp) -> np.ndarray:
    """The swivel rows (lead..., n) at the poses of ``inp`` (with the pulleys' torques when
    the ``swivel-torque`` group is estimated)."""
    sigma = inp.view(inp.state.kin.sigma)
    torque = swivel_torque.pulley_torques(inp)
    if torque is not None:
        kappa = inp.view(stiffness(inp.robot, inp.state.kin, inp.state.T))
        sigma = sigma + misalignment(sigma, kappa, *torque)
    return swivel_residual(sigma, inp.shared["sigma0"], inp.readings[KIND])


def jacobian(inp, rates) -> np.ndarray:
    """d sigma / dq (N, n, q): with the pose rates, Eq. (23); d(sigma + delta)/dq with the
    ``swivel-torque`` group (:func:`.swivel_torque.swivel_rates`)."""
    if swivel_torque.NAME in inp.shared or swivel_torque.FRICTION in inp.shared:
        return swivel_torque.swivel_rates(inp, rates)
    return rates.dsigma

r"""An inclinometer / AHRS on the platform: the rows of its roll and pitch, absolute.

Such a sensor gives the platform's angles phi, theta of R = Rx(phi) Ry(theta) Rz(psi) (the
pose's own angles, :mod:`cdprlib.rotation`) from gravity: they are absolute. Log columns
``roll, pitch`` (rad; the log's ``yaw_rel`` is the :mod:`.yaw` block's)::

    r_k = [phi_k - roll*_k,  theta_k - pitch*_k].

Jacobian: the rates of the pose's own angles, d r / dp = [0, e_phi; 0, e_theta], zero for
variables that do not turn the platform. The sensor is assumed mounted along the platform
frame (a mounting rotation would add a constant rotation to R; not modelled here).

References: [IMC19]_ (the pose and its angles).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KIND", "OFFSET", "NOISE", "POSE_COLUMNS", "COLUMNS", "rows", "equations", "row_names", "readings",
           "residual", "jacobian"]

#: The name of the block's rows (a key of :data:`cdprlib.calibration.blocks.MEASUREMENTS`).
KIND = "inclinometer"
#: The shared unknown the block brings (its start value), or None.
OFFSET = None
#: The attribute of :class:`cdprlib.noise.MeasurementModel` with the noise of its rows.
NOISE = "incl_std"
#: (2, 6) bool: the pose coordinate each row depends on (the sparsity of B_k): its own angle.
POSE_COLUMNS = np.eye(6, dtype=bool)[3:5]
#: The log columns.
COLUMNS = ("roll", "pitch")


def rows(n: int) -> int:
    return 2


def equations(n: int) -> int:
    return 2


def row_names(n: int) -> list[str]:
    return list(COLUMNS)


def readings(log) -> np.ndarray | None:
    """The readings (lam + 1, 2) rad, or None when the log has no roll, pitch, yaw_rel columns."""
    return None if log.incl is None else np.array(log.incl[:, :2])


def residual(inp) -> np.ndarray:
    """[phi - roll*, theta - pitch*] (lead..., 2) at the poses of ``inp``."""
    return inp.view(inp.state.kin.poses[:, 3:5]) - inp.readings[KIND]


def jacobian(inp, rates) -> np.ndarray:
    """d(phi, theta) / dq (N, 2, q) (``rates.deps``); zero when the variables do not turn the platform."""
    if rates.deps is None:
        return np.zeros(rates.K.shape[:1] + (2,) + rates.K.shape[2:])
    return np.array(rates.deps[:, :2])

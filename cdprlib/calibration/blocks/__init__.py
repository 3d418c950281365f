r"""The blocks of the calibration residual: one module per measurement or parameter block, registered here.

The residual G_k of one set (Eq. 20) is a stack of *measurement blocks*, in this row
order (:data:`MEASUREMENTS`):

==================  ======  =====================================================  ===================
block               rows    residual                                               noise
==================  ======  =====================================================  ===================
``swivel``          n       wrap(sigma(p_k) - sigma^0 - Delta sigma*_k),           ``dsigma_std`` rad
                            Eq. (19) (:mod:`.swivel`), log ``dsigma_i``
``length``          n       l(p_k) - l^0 - c o Delta l*_k, Eq. (18)                ``dl_std`` m
                            (:mod:`.length`), log ``dl_i``
``equilibrium``     6 - n   F3(p_k), Eq. (13) (:mod:`.equilibrium`), always        exact (F3_WEIGHT)
``accelerometer``   3       f(p_k) - f*_k, f = R^T (-g) (:mod:`.accelerometer`),   ``acc_std`` m/s^2
                            log ``acc_x, acc_y, acc_z``
``tension``         n       T(p_k) - T*_k, T of Eq. (12) (:mod:`.tension`),        ``tension_std`` N
                            the log's T columns in newtons
``inclinometer``    2       [phi - roll*, theta - pitch*] (:mod:`.inclinometer`),  ``incl_std`` rad
                            log ``roll, pitch``; the angles of R R_m with the
                            ``inclinometer-mount`` group
``yaw``             1       wrap(psi - psi^0 - yaw*) (:mod:`.yaw`), log            ``incl_std`` rad
                            ``yaw_rel``; psi^0 the shared yaw offset
``load-cell``       n       T(p_k) - tau*_k, T of Eq. (12) (:mod:`.load_cell`),    ``load_cell_std`` N
                            log ``tau_i``
==================  ======  =====================================================  ===================

Each block with an offset (its ``OFFSET``: sigma^0, l^0, psi^0) brings that many shared
unknowns: n for the encoders (one per cable, on its own row), 1 for the inclinometer's
yaw (:func:`offset_pattern`).

The paper's calibration is the set swivel + length + equilibrium (:data:`DEFAULT_SENSORS`
and the equilibrium, always). *Parameter groups* (:data:`GROUPS`, ``estimate=``) add shared
unknowns: ``winch-scale`` (:mod:`.winch_scale`), ``swivel-axis`` (:mod:`.swivel_axis`),
``swivel-torque`` (:mod:`.swivel_torque`), ``swivel-friction`` (:mod:`.swivel_friction`),
``load-cell-offset`` (:mod:`.load_cell_offset`) and ``inclinometer-mount``
(:mod:`.inclinometer_mount`).
Each module follows the interface of :mod:`.base`; a new sensor or group is one new module
registered in the two tables below. Every block's Jacobian is tested against finite
differences (tests/test_blocks.py) and, for the geometric ones, against the symbolic
derivation (:mod:`cdprlib.symbolic`).

Refused groups (:data:`REFUSED_GROUPS`): ``swivel-offset`` (a zero offset of each swivel
encoder, or a turn of the pulley frame about its swivel axis k_i) and ``length-offset`` (a
zero offset of each winch encoder): sigma^0 and l^0 are unknowns already, and an offset
shifts every sigma_i(p_k) (or l_i) by the same constant, so its Jacobian column equals the
column of sigma^0_i (l^0_i): only the sum is identifiable.

References: [IMC19]_, Eqs. (13), (18)-(28).
"""

from __future__ import annotations

import numpy as np

from . import (accelerometer, equilibrium, inclinometer, inclinometer_mount, length, load_cell, load_cell_offset,
               swivel, swivel_axis, swivel_friction, swivel_torque, tension, winch_scale, yaw)
from .base import BlockInput

__all__ = ["MEASUREMENTS", "SENSORS", "DEFAULT_SENSORS", "GROUPS", "PARAMETER_GROUPS", "REFUSED_GROUPS",
           "BlockInput", "offset_pattern"]

#: The measurement blocks by kind, in the row order of a set.
MEASUREMENTS = {"swivel": swivel, "length": length, "equilibrium": equilibrium, "accelerometer": accelerometer,
                "tension": tension, "inclinometer": inclinometer, "yaw": yaw, "load-cell": load_cell}

#: The sensors of ``calibrate(sensors=...)``: the measurement blocks a user chooses (the
#: equilibrium rows of Eq. 13 are always there), in row order.
SENSORS = tuple(k for k in MEASUREMENTS if k != "equilibrium")

#: The sensors of the paper (Eqs. 18-19): the default whenever the log holds them.
DEFAULT_SENSORS = ("swivel", "length")

#: The parameter groups of ``calibrate(estimate=...)``, in the order of the shared unknowns.
GROUPS = {"winch-scale": winch_scale, "swivel-axis": swivel_axis, "swivel-torque": swivel_torque,
          "swivel-friction": swivel_friction, "load-cell-offset": load_cell_offset,
          "inclinometer-mount": inclinometer_mount}

#: The groups by name, with their one-line description.
PARAMETER_GROUPS = {name: module.DESCRIPTION for name, module in GROUPS.items()}

#: Groups that are refused, with the reason.
REFUSED_GROUPS = {
    "swivel-offset": "a swivel-encoder offset (or a turn of the pulley frame about its swivel axis) adds the same "
                     "constant to sigma_i(p_k) at every set, so its Jacobian column equals that of sigma^0_i: it is "
                     "absorbed by the unknown start angles sigma^0 and is not separately identifiable",
    "length-offset": "a winch-encoder offset adds the same constant to l_i(p_k) at every set, so its Jacobian "
                     "column equals that of l^0_i: it is absorbed by the unknown start lengths l^0 and is not "
                     "separately identifiable",
}


def offset_pattern(kind: str, n: int) -> np.ndarray | None:
    """(rows, size) bool: where the offset of the block ``kind`` enters its rows (-1 there in
    A_k), size its number of shared unknowns; the identity (n, n) for a block without its own
    ``offset_pattern`` (one offset per cable, on its own row); None for a block without an offset."""
    block = MEASUREMENTS[kind]
    if not block.OFFSET:
        return None
    if hasattr(block, "offset_pattern"):
        return block.offset_pattern(n)
    return np.eye(n, dtype=bool)

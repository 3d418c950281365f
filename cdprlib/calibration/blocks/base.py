"""What a measurement block reads: :class:`BlockInput`; the interface every block module follows.

A *measurement block* is one kind of rows of a set of the residual G_k (Eq. 20): a model
of what a sensor reads at the pose p_k, minus the reading. Its module defines

* ``KIND`` (the name of its rows), ``OFFSET`` (the shared unknown it brings, its start
  value: ``"sigma0"`` for the swivel encoders, ``"l0"`` for the winch encoders, else None),
  ``NOISE`` (the attribute of :class:`cdprlib.noise.MeasurementModel` with its noise, or
  None for exact rows), ``ANGULAR`` (True when ``jacobian`` reads the angular rates
  ``rates.omega`` or ``rates.deps``, which the pose rates then include), ``UNIT`` (of its
  rows and their noise, e.g. ``"rad"``; None for the mixed units of the equilibrium rows),
  ``NEEDS_WEIGHTS`` (True when its rows are weighted even without a declared noise, their
  unit being one the encoders' rows cannot be added to unweighted);
* ``rows(n)`` and ``equations(n)``: its rows per set and the independent equations they
  give on the pose; ``row_names(n)``;
* ``readings(log)``: its readings in a log, (lam + 1, rows) with row 0 the start, or None
  when the log does not hold them (the measured increments are zero at the start by
  definition);
* ``residual(inp)``: its rows of G at the poses of ``inp`` (:class:`BlockInput`), with the
  batch shape ``inp.lead``;
* ``jacobian(inp, rates)``: the derivative of its rows with respect to q variables, from
  the rates of the primitive quantities (:class:`cdprlib.calibration.state.Rates`), (N, rows, q);
  with the pose rates it is the block's part of B_k in Eq. (22);
* ``POSE_COLUMNS``: which of the 6 pose coordinates its rows can depend on (the sparsity):
  (6,) for all its rows alike, or (rows, 6) row by row; a block whose sparsity an
  estimated group changes also defines ``pose_columns(estimate)`` (:mod:`.inclinometer`).

A *parameter group* (``estimate=``) adds shared unknowns to Eq. (21). Its module defines
``NAME``, ``DESCRIPTION``, ``size(n)``, ``nominal(n)``, ``check(sensors)`` (ValueError when
a sensor it needs is missing), ``KINEMATIC`` (True when it changes the robot's geometry,
hence the kinematics), ``POINT_COLUMNS`` (True when its columns of A_k depend on the point
of the unknowns without changing the geometry), ``PRIOR`` (the standard deviation of its
default Gaussian prior about the nominal values, or None for none), ``pattern(kind, n)``
(the (rows, size) mask of its columns on the rows of a kind, or None), ``columns(inp,
kind)`` (its constant columns of A_k on the rows of a kind that do not come through the
kinematics) and ``point_columns(inp, kind)`` (its columns that depend on the point, or None).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..state import PoseState

__all__ = ["BlockInput"]


@dataclass
class BlockInput:
    """The inputs of the measurement blocks at N = prod(lead) poses.

    Attributes
    ----------
    robot : Robot
        The robot of the poses (with the estimated groups that change the geometry applied).
    state : PoseState
        Kinematics and statics at the N poses, flat.
    lead : tuple of int
        The batch shape of the poses: (lam,) for one point of the unknowns, (b, lam) for b
        points at once; the residuals are returned with it.
    shared : dict
        The shared unknowns by name (``"sigma0"``, ``"l0"``, the groups), each shaped to
        broadcast against (lead..., size): (size,) for one point, (b, 1, size) for b.
    readings : dict
        Each measurement kind's readings for the sets of the poses, (lam, rows) (kind ->
        array; zeros for the increments of the start row).
    """

    robot: object
    state: PoseState
    lead: tuple
    shared: dict
    readings: dict

    def view(self, a: np.ndarray) -> np.ndarray:
        """A per-pose array (N, ...) of the state with the batch shape ``lead``: (lead..., ...)."""
        return a.reshape(self.lead + a.shape[1:])

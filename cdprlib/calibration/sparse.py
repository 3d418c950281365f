"""The sparse structure of the calibration Jacobian (22): one bordered pattern, assembly from blocks and back.

Row block k of Eq. (22) (the m rows of set k) holds A_k in the ns shared columns and the
m x 6 pose block B_k in the columns of p_k; every other entry is zero (98 % of them at
lam = 60). Within A_k and B_k only some entries can be nonzero, the same in every set:
for the paper's sensors A_k is -I in the sigma^0 and l^0 columns of the swivel and length
rows and zero on the F3 rows, so a swivel or length row has 7 structural nonzeros and an F3
row 6. :class:`BorderedPattern` takes these masks from the blocks
(:func:`structure`) and stores the pattern once as CSR index arrays, structural zeros left
out; :meth:`BorderedPattern.assemble` fills it from the blocks (A, B) and
:meth:`BorderedPattern.blocks` (:func:`blocks_from_jacobian`) takes a Jacobian apart again.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

from .blocks import GROUPS, MEASUREMENTS, offset_pattern

__all__ = ["structure", "BorderedPattern", "blocks_from_jacobian"]


def structure(layout) -> tuple[np.ndarray, np.ndarray]:
    """The masks (A (m, ns), B (m, 6)) of the entries of A_k and B_k that can be nonzero.

    From the blocks: each measurement block's offset (sigma^0, l^0: diagonal on its own rows),
    each group's ``pattern``, and each measurement block's ``POSE_COLUMNS`` (or its
    ``pose_columns(estimate)``, when the estimated groups change it). Rows that a
    group with point-dependent columns changes (the swivel rows of ``swivel-torque``, through
    the tensions in kappa) depend on every parameter of a group that changes the geometry (a
    tension depends on every cable): there those groups' columns are full.
    """
    n = layout.n
    A = np.zeros((layout.m, layout.ns), bool)
    B = np.zeros((layout.m, 6), bool)
    for kind, rows in layout.row_slices.items():
        block = MEASUREMENTS[kind]
        B[rows] = block.pose_columns(layout.estimate) if hasattr(block, "pose_columns") else block.POSE_COLUMNS
        if block.OFFSET in layout.shared_slices:
            A[rows, layout.shared_slices[block.OFFSET]] = offset_pattern(kind, n)
        reads_tensions = any(GROUPS[h].pattern(kind, n) is not None for h in layout.pointwise)
        for g in layout.estimate:
            mask = GROUPS[g].pattern(kind, n)
            if mask is not None:
                A[rows, layout.shared_slices[g]] = True if GROUPS[g].KINEMATIC and reads_tensions else mask
    return A, B


class BorderedPattern:
    """CSR index arrays of the Jacobian (22) of a :class:`~cdprlib.calibration.layout.Layout`.

    lam row blocks of m rows; row i of set k holds the shared columns where ``A_mask[i]``
    and the pose columns of p_k where ``B_mask[i]`` (:func:`structure`), in ascending order.

    Attributes
    ----------
    shape : (lam m, ns + 6 lam)
    indices, indptr : the CSR index arrays (int32).
    nnz : the number of structural nonzeros.
    """

    def __init__(self, layout) -> None:
        lam, m, ns = layout.lam, layout.m, layout.ns
        self.lam, self.m, self.ns = lam, m, ns
        self.shape = (lam * m, ns + 6 * lam)
        A_mask, B_mask = structure(layout)
        mask = np.concatenate([A_mask, B_mask], axis=1)  # (m, ns + 6)
        self._take = np.flatnonzero(mask.ravel())  # the entries of [A_k, B_k] stored, row by row
        cols = np.tile(np.arange(ns + 6), (m, 1))[mask]  # their column within [s, p_k]
        k = np.arange(lam)[:, None]
        cols = np.where(cols < ns, cols, cols + 6 * k)  # (lam, nnz per set)
        self.indices = cols.ravel().astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.tile(mask.sum(axis=1), lam))]).astype(np.int32)
        self.nnz = int(self.indices.size)

    def assemble(self, A, B) -> scipy.sparse.csr_matrix:
        """The Jacobian of Eq. (22) as CSR (lam m, ns + 6 lam) from A (lam, m, ns), B (lam, m, 6); entries outside
        the pattern are not stored (they are zero by construction)."""
        AB = np.concatenate([np.asarray(A), np.asarray(B)], axis=2).reshape(self.lam, -1)
        data = AB[:, self._take].ravel()
        return scipy.sparse.csr_matrix((data, self.indices, self.indptr), shape=self.shape)

    def sparsity(self) -> scipy.sparse.csr_matrix:
        """The pattern as a CSR matrix of ones (for scipy's ``jac_sparsity=``)."""
        return scipy.sparse.csr_matrix((np.ones(self.nnz), self.indices, self.indptr), shape=self.shape)

    def blocks(self, jac) -> tuple[np.ndarray, np.ndarray]:
        """The blocks (A (lam, m, ns), B (lam, m, 6)) of a Jacobian (22) of this shape, sparse or
        dense (e.g. ``CalibrationResult.jac``); entries outside the row blocks' A and B
        columns are ignored. The inverse of :meth:`assemble`."""
        if jac.shape != self.shape:
            raise ValueError(f"jac must have shape {self.shape}, got {jac.shape}")
        lam, m, ns = self.lam, self.m, self.ns
        rows = np.arange(lam * m).reshape(lam, m, 1)
        k = np.arange(lam).reshape(lam, 1, 1)
        cols = np.concatenate([np.broadcast_to(np.arange(ns), (lam, 1, ns)),
                               ns + 6 * k + np.arange(6)], axis=2)  # (lam, 1, ns + 6)
        r, c = np.broadcast_arrays(rows, cols)
        if scipy.sparse.issparse(jac):
            vals = np.asarray(scipy.sparse.csr_matrix(jac)[r.ravel(), c.ravel()]).ravel()
        else:
            vals = np.asarray(jac, dtype=float)[r, c]
        AB = np.asarray(vals, dtype=float).reshape(lam, m, ns + 6)
        return AB[:, :, :ns].copy(), AB[:, :, ns:].copy()


def blocks_from_jacobian(jac, layout) -> tuple[np.ndarray, np.ndarray]:
    """The blocks (A (lam, m, ns), B (lam, m, 6)) of a Jacobian (22) of ``layout``
    (:meth:`BorderedPattern.blocks`)."""
    return BorderedPattern(layout).blocks(jac)

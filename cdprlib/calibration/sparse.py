"""The sparse structure of the calibration Jacobian (22): assembly from blocks and back.

Row block k of Eq. (22) (6 + n rows) holds -I (weighted) in the 2n shared columns of the
sigma and l rows and the (6 + n) x 6 pose block B_k in the columns of p_k. Per set, the 2n
sigma / l rows have 7 structural nonzeros each and the 6 - n F3 rows 6 each.
:class:`ArrowPattern` stores that pattern once as CSR index arrays; :meth:`ArrowPattern.assemble`
fills it from the blocks (A, B), and :func:`blocks_from_jacobian` takes a Jacobian apart
again (e.g. ``CalibrationResult.jac``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

__all__ = ["ArrowPattern", "BorderedPattern", "blocks_from_jacobian"]


class ArrowPattern:
    """CSR index arrays of Eq. (22) for n cables and lam measurement sets.

    Parameters
    ----------
    n, lam : int
    """

    def __init__(self, n: int, lam: int) -> None:
        self.n, self.lam, self.m = n, lam, 6 + n
        self.shape = (lam * self.m, 2 * n + 6 * lam)
        n2 = 2 * n
        k = np.arange(lam)
        pose_cols = n2 + 6 * k[:, None] + np.arange(6)  # (lam, 6)
        top = np.concatenate(
            [np.broadcast_to(np.arange(n2)[None, :, None], (lam, n2, 1)),
             np.broadcast_to(pose_cols[:, None, :], (lam, n2, 6))], axis=2)  # (lam, 2n, 7)
        bot = np.broadcast_to(pose_cols[:, None, :], (lam, 6 - n, 6))
        self.indices = np.concatenate([top.reshape(lam, -1), bot.reshape(lam, -1)], axis=1).ravel().astype(np.int32)
        per_row = np.array([7] * n2 + [6] * (6 - n))
        self.indptr = np.concatenate([[0], np.cumsum(np.tile(per_row, lam))]).astype(np.int32)
        self._diag = (slice(None), np.arange(n2), np.arange(n2))

    def assemble(self, A, B) -> scipy.sparse.csr_matrix:
        """Eq. (22) as a CSR matrix (lam (6 + n), 2n + 6 lam) from A (lam, m, 2n), B (lam, m, 6).

        Only the structural nonzeros are stored: in A the diagonal entries of the sigma and
        l rows (the other entries of A are zero by construction, and exactly zero in the
        finite-difference estimates too).
        """
        n2, lam = 2 * self.n, self.lam
        a = np.asarray(A)[self._diag]  # (lam, 2n)
        top = np.concatenate([a[..., None], B[:, :n2, :]], axis=2)  # (lam, 2n, 7)
        data = np.concatenate([top.reshape(lam, -1), B[:, n2:, :].reshape(lam, -1)], axis=1).ravel()
        return scipy.sparse.csr_matrix((data, self.indices, self.indptr), shape=self.shape)

    def sparsity(self) -> scipy.sparse.csr_matrix:
        """The pattern as a CSR matrix of ones (for scipy's ``jac_sparsity=``)."""
        return scipy.sparse.csr_matrix((np.ones(self.indices.size), self.indices, self.indptr), shape=self.shape)


def blocks_from_jacobian(jac, n: int, lam: int) -> tuple[np.ndarray, np.ndarray]:
    """The blocks (A (lam, 6 + n, 2n), B (lam, 6 + n, 6)) of a Jacobian (22).

    ``jac`` : (lam (6 + n), 2n + 6 lam), sparse or dense, e.g. ``CalibrationResult.jac``
    (weighted when the calibration was). The inverse of :meth:`ArrowPattern.assemble`;
    entries outside the pattern are ignored.
    """
    m = 6 + n
    D = jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac, dtype=float)
    if D.shape != (lam * m, 2 * n + 6 * lam):
        raise ValueError(f"jac must have shape {(lam * m, 2 * n + 6 * lam)}, got {D.shape}")
    D = D.reshape(lam, m, 2 * n + 6 * lam)
    A = D[:, :, : 2 * n].copy()
    k = np.arange(lam)
    B = D[:, :, 2 * n:].reshape(lam, m, lam, 6)[k, :, k, :].copy()
    return A, B


class BorderedPattern:
    """CSR index arrays of a Jacobian (22) with a dense border: lam row blocks of m rows, each
    with all ns shared columns and its own 6 pose columns (the layout of a
    :class:`~cdprlib.calibration.model.CalibrationProblem` with other sensors or estimated
    parameter groups). Same interface as :class:`ArrowPattern`.
    """

    def __init__(self, lam: int, m: int, ns: int) -> None:
        self.lam, self.m, self.ns = lam, m, ns
        self.shape = (lam * m, ns + 6 * lam)
        k = np.arange(lam)
        pose_cols = ns + 6 * k[:, None] + np.arange(6)  # (lam, 6)
        cols = np.concatenate([np.broadcast_to(np.arange(ns)[None, None, :], (lam, m, ns)),
                               np.broadcast_to(pose_cols[:, None, :], (lam, m, 6))], axis=2)
        self.indices = cols.ravel().astype(np.int32)
        self.indptr = (np.arange(lam * m + 1) * (ns + 6)).astype(np.int32)

    def assemble(self, A, B) -> scipy.sparse.csr_matrix:
        """The Jacobian as CSR (lam m, ns + 6 lam) from A (lam, m, ns), B (lam, m, 6)."""
        data = np.concatenate([np.asarray(A), np.asarray(B)], axis=2).ravel()
        return scipy.sparse.csr_matrix((data, self.indices, self.indptr), shape=self.shape)

    def sparsity(self) -> scipy.sparse.csr_matrix:
        """The pattern as a CSR matrix of ones (for scipy's ``jac_sparsity=``)."""
        return scipy.sparse.csr_matrix((np.ones(self.indices.size), self.indices, self.indptr), shape=self.shape)

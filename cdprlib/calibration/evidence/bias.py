r"""How biased the answer is: the second-order bias of nonlinear least squares (Box, 1971).

The linearised estimator of :mod:`.covariance` is unbiased; the nonlinear one is not. The
bias grows like the noise variance and does not vanish as lam grows (every set brings its
own pose), which is why a large noise on the lengths leaves p0 biased at any lam (measured
in the uncertainty chapter of the book). :func:`second_order_bias` predicts it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["second_order_bias"]


def second_order_bias(problem, x, A, B, row_std, h: float = 1e-6) -> np.ndarray:
    r"""The bias of the shared unknowns s to second order in the noise, (ns,) (Box's bias of least squares).

    The linearised estimator of the module docstring is unbiased; the nonlinear one is not.
    Expanding the normal equations J(X)^T r(X) = 0 of the weighted residual r = f(X) - y to
    second order in the noise e (covariance C = diag(row_std^2)) gives, with
    N = J^T J, delta_1 = N^{-1} J^T e the first-order error, P = J N^{-1} J^T and the
    second derivatives H_i = d^2 r_i / dX^2 of each row,

    .. math:: E[\hat X - X] = -N^{-1} \Big(\tfrac12 J^T v + c\Big), \quad
              v_i = \mathrm{tr}(H_i\, \mathrm{cov}\,\delta_1), \quad
              c_j = -\sum_i \sum_k (H_i)_{jk}\, \big[N^{-1} J^T C (I - P)\big]_{ki}

    ([Box71]_; c vanishes when the weights are the inverse noise variances, and is kept
    here because the paper's fit is unweighted). Each row of set k depends only on s and
    p_k, so every H_i lives on those ns + 6 unknowns, and all the terms are arrow-structured:
    with Q_k A_k = A_k - B_k Z_k^T, Z_k = A_k^T B_k (B_k^T B_k)^{-1}, S = sum_k A_k^T Q_k A_k,
    the first-order error is delta_s = S^{-1} sum_k (Q_k A_k)^T e_k and
    delta_{p_k} = (B_k^T B_k)^{-1} B_k^T e_k - Z_k^T delta_s; the covariances of (s, p_k) and
    their cross-covariances with e_k follow per set, O(lam) work. The H_i are taken by
    forward differences of the blocks (:meth:`~cdprlib.calibration.problem.CalibrationProblem.blocks`) along each shared
    unknown and along each pose coordinate of all poses at once (ns + 6 evaluations).

    The bias grows like the noise variance. It does not vanish as lam grows: every set
    brings its own pose (incidental unknowns), which is why a large noise on the lengths
    leaves p0 biased at any lam (measured in the uncertainty chapter of the book).

    Parameters
    ----------
    problem : :class:`~cdprlib.calibration.problem.CalibrationProblem`
    x : (ns + 6 lam,) the solution; A : (lam, m, ns), B : (lam, m, 6) its weighted blocks.
    row_std : broadcastable to (lam, m): standard deviation of the noise of each weighted
        residual row (0 on the exact F3 rows).
    h : the difference step (m and rad).

    Returns
    -------
    (ns,) ndarray, the predicted E[s_hat - s]; the bias of p0 is M times it (M the start-pose
    map of :func:`cdprlib.calibration.evidence.covariance.start_map`).

    .. [Box71] M. J. Box, "Bias in nonlinear estimation", J. R. Stat. Soc. B 33(2), 1971.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    x = np.asarray(x, dtype=float)
    lam, m, ns = A.shape
    L = ns + 6
    J = np.concatenate([A, B], axis=2)  # (lam, m, L)
    sig = np.broadcast_to(np.asarray(row_std, dtype=float), (lam, m)) ** 2
    Vi = np.linalg.inv(np.swapaxes(B, 1, 2) @ B)  # (lam, 6, 6)
    Z = np.swapaxes(A, 1, 2) @ B @ Vi  # (lam, ns, 6)
    R = A - B @ np.swapaxes(Z, 1, 2)  # Q_k A_k
    S = np.einsum("kmi,kmj->ij", A, R)
    Sinv = np.linalg.inv(0.5 * (S + S.T))
    Es = np.einsum("ij,kmj,km->kim", Sinv, R, sig)  # E[delta_s e_k^T], (lam, ns, m)
    Css = Sinv @ np.einsum("kmi,km,kmj->ij", R, sig, R) @ Sinv
    Ep = np.einsum("kab,kmb,km->kam", Vi, B, sig) - np.swapaxes(Z, 1, 2) @ Es  # E[delta_pk e_k^T]
    Csp = Es @ B @ Vi - Css[None] @ Z  # (lam, ns, 6)
    Cpp = Vi @ np.swapaxes(B, 1, 2) @ np.swapaxes(Ep, 1, 2) - np.swapaxes(Z, 1, 2) @ Csp
    C = np.empty((lam, L, L))
    C[:, :ns, :ns] = Css
    C[:, :ns, ns:] = Csp
    C[:, ns:, :ns] = np.swapaxes(Csp, 1, 2)
    C[:, ns:, ns:] = 0.5 * (Cpp + np.swapaxes(Cpp, 1, 2))
    G = np.concatenate([Es, Ep], axis=1) - C @ np.swapaxes(J, 1, 2)  # (lam, L, m)
    v = np.zeros((lam, m))
    c = np.zeros((lam, L))
    for b in range(L):
        e = np.zeros_like(x)
        if b < ns:
            e[b] = h
        else:
            e[b::6] = h  # pose coordinate b - ns of every pose
        Ab, Bb = problem.blocks(x + e)
        dJ = (np.concatenate([Ab, Bb], axis=2) - J) / h  # dJ[k, i, a] = d^2 r_ki / dX_a dX_b
        v += np.einsum("kia,ka->ki", dJ, C[:, :, b])
        c -= np.einsum("kia,ki->ka", dJ, G[:, b, :])
    gs = 0.5 * np.einsum("kmi,km->i", A, v) + c[:, :ns].sum(axis=0)
    gp = 0.5 * np.einsum("kmi,km->ki", B, v) + c[:, ns:]
    return -Sinv @ (gs - np.einsum("kij,kj->i", Z, gp))

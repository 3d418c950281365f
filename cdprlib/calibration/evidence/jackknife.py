"""How much one set moves the answer: the jackknife, each set left out in turn, linearised at the solution.

Residuals of a real robot are systematic, and a covariance scaled from them can be far too
small, so the calibration compares it with the spread of the answer over the lam fits that
leave one set out each (:func:`jackknife`, one Gauss-Newton step from the solution each,
O(lam) work for any shared unknowns); the jackknife's standard deviation is
sqrt((lam - 1)/lam sum_k (d_k - mean d)^2) (:func:`jackknife_std`).
"""

from __future__ import annotations

import numpy as np

from .covariance import project_out

__all__ = ["jackknife", "jackknife_std"]


def jackknife(A, B, r, M, prior_information=None) -> tuple[np.ndarray, np.ndarray]:
    """Leave-one-set-out changes of [sigma0; l0] and p0, linearised at a solution.

    Parameters
    ----------
    A : (lam, m, ns), B : (lam, m, 6), r : (lam, m)
        The weighted Jacobian blocks and residual at the solution of Eq. (21).
    M : (6, ns)
        The start-pose map of Eq. (15) at p0 (:func:`cdprlib.calibration.evidence.covariance.start_map`).
    prior_information : optional (ns,), the information of a Gaussian prior on s
        (:class:`cdprlib.calibration.prior.Prior`): its rows are in every fit, never left out.

    Returns
    -------
    ds : (lam, ns), dp0 : (lam, 6)
        The change of the shared unknowns and of p0 when set k is left out: one Gauss-Newton
        step from the solution for the problem without set k. At the solution the gradient
        vanishes (B_k^T r_k = 0 for every pose, sum_k A_k^T r_k = 0 for s), so without set k
        the gradient on s is -A_k^T r_k and the step is ds_k = S_{-k}^{-1} A_k^T r_k with
        S_{-k} = S - A_k^T Q_k A_k (the reduced information without set k; S holds the prior's
        information, whose gradient is part of the sum that vanishes at the solution).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    r = np.asarray(r, dtype=float)
    QA = project_out(B, A)
    Sk = np.einsum("kmi,kmj->kij", A, QA)  # (lam, ns, ns)
    S = Sk.sum(axis=0)
    if prior_information is not None:
        S = S + np.diag(np.asarray(prior_information, float))
    g = np.einsum("kmi,km->ki", QA, r)  # A_k^T Q_k r_k (= A_k^T r_k at the solution)
    ds = np.linalg.solve(S[None] - Sk, g[..., None])[..., 0]
    return ds, ds @ np.asarray(M, dtype=float).T


def jackknife_std(d: np.ndarray) -> np.ndarray:
    """The jackknife standard deviation of the leave-one-out changes d (lam, q): (q,)."""
    lam = d.shape[0]
    return np.sqrt((lam - 1) / lam * np.sum((d - d.mean(0)) ** 2, axis=0))

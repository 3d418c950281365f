r"""The normal equations of the arrow-structured Jacobian (Eq. 22) and their damped step by the Schur complement.

The Jacobian of Eq. (21) has lam pose blocks B_k (m x 6) and the shared blocks A_k (m x ns)
(:mod:`cdprlib.calibration.sparse`), so J^T J splits into lam independent 6 x 6 blocks
V_k = B_k^T B_k, an ns x ns block U = sum_k A_k^T A_k and the couplings W_k = A_k^T B_k
(:func:`normal_equations`). The poses are eliminated block by block and the ns x ns Schur
complement is solved for the shared step (:func:`schur_step`): O(lam) work, as in bundle
adjustment. The calibration's solver (:mod:`cdprlib.calibration.solver`), the consistency
test's weighted step and the tension-free search use them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["normal_equations", "schur_step"]


def normal_equations(A, B, r, U=None):
    """The blocks of J^T J and J^T G for the arrow-structured Jacobian of Eq. (22).

    Batched over any leading shape (...) of B and r; A may have it or not (shared by every
    point of a batch).

    Parameters
    ----------
    A : (..., lam, m, ns) the blocks of the shared unknowns.
    B : (..., lam, m, 6) the pose blocks.
    r : (..., lam, m) the residual G.
    U : U of an A that has not changed (a constant A), returned as it is; None: computed.

    Returns
    -------
    U (..., ns, ns) = sum_k A_k^T A_k; Wt (..., lam, 6, ns), W_k^T = B_k^T A_k;
    V (..., lam, 6, 6) = B_k^T B_k; gs (..., ns) = sum_k A_k^T r_k; gp (..., lam, 6) = B_k^T r_k.
    """
    if U is None:
        U = np.einsum("...kmi,...kmj->...ij", A, A)
    Bt = np.swapaxes(B, -1, -2)
    Wt = Bt @ A
    V = Bt @ B
    gs = np.einsum("...kmi,...km->...i", A, r)
    gp = np.einsum("...kmi,...km->...ki", B, r)
    return U, Wt, V, gs, gp


def _solve_or_nan(M, R):
    """np.linalg.solve(M, R) over the leading shape; NaN for the systems that are singular."""
    try:
        return np.linalg.solve(M, R)
    except np.linalg.LinAlgError:
        out = np.full(np.broadcast_shapes(M.shape[:-2], R.shape[:-2]) + R.shape[-2:], np.nan)
        Mb = np.broadcast_to(M, out.shape[:-2] + M.shape[-2:])
        Rb = np.broadcast_to(R, out.shape)
        for i in np.ndindex(out.shape[:-2]):
            try:
                out[i] = np.linalg.solve(Mb[i], Rb[i])
            except np.linalg.LinAlgError:
                pass
        return out


def schur_step(U, Wt, V, gs, gp, mu, Ds, Dp):
    """The step of the damped normal equations (J^T J + mu D) dX = -J^T G by the Schur
    complement (module docstring), batched over any leading shape (...).

    Parameters
    ----------
    U, Wt, V, gs, gp : the blocks of :func:`normal_equations`.
    mu : (...) the damping factors.
    Ds (..., ns), Dp (..., lam, 6) : Marquardt's diagonal D of the shared and pose unknowns
        (floored at 1e-12 of its largest entry).

    Returns
    -------
    ds (..., ns), dp (..., lam, 6): NaN for a point whose damped system is singular.

    Notes
    -----
    With V_k = B_k^T B_k + mu D_k, W_k = A_k^T B_k and U = sum_k A_k^T A_k + mu D_s:
    S = U - sum_k W_k V_k^{-1} W_k^T, S ds = -g_s + sum_k W_k V_k^{-1} g_k,
    dp_k = -V_k^{-1} (g_k + W_k^T ds): one batched 6 x 6 solve and one ns x ns solve.
    """
    ns = U.shape[-1]
    floor = 1e-12 * np.maximum(np.maximum(Ds.max(-1, initial=0.0), Dp.max((-2, -1), initial=0.0)), 1e-300)
    ds_ = np.maximum(Ds, floor[..., None])
    dp_ = np.maximum(Dp, floor[..., None, None])
    mu = np.asarray(mu, dtype=float)
    with np.errstate(all="ignore"):
        sol = _solve_or_nan(V + mu[..., None, None, None] * (dp_[..., None] * np.eye(6)),
                            np.concatenate([Wt, gp[..., None]], axis=-1))
        Y, z = sol[..., :ns], sol[..., ns]
        S = U + mu[..., None, None] * (ds_[..., None] * np.eye(ns)) - np.einsum("...kji,...kjl->...il", Wt, Y)
        dsh = _solve_or_nan(S, (-gs + np.einsum("...kji,...kj->...i", Wt, z))[..., None])[..., 0]
        dph = -z - np.einsum("...kij,...j->...ki", Y, dsh)
    return dsh, dph

r"""The noise the residuals show: how the noise of each kind of row appears in the residuals, and back.

Without a declared noise, the calibration's uncertainty comes from the noise the residuals
show: the noise of each kind of measured row (swivel, length, accelerometer, load cells)
whose linearised effect on the residuals matches them (:func:`noise_from_residuals`, from
the coefficients of :func:`residual_variance_coefficients`). The fit absorbs part of the
noise (the degrees of freedom) and moves part of it from one kind of row to the other:
noise on the lengths alone leaves residuals on the swivel rows too.

:func:`residual_noise` makes a :class:`cdprlib.noise.MeasurementModel` of it for a problem,
with either estimate of each kind's residual sum of squares:

* robust (the default for the paper's sensors): a robust scale, 1.4826 times the median of
  the residuals over their predicted standard deviations, not inflated by a few outliers;
* plain sums of squares (with an accelerometer, load cells or estimated groups): measured,
  lengths + accelerometer, lam = 60, undeclared noise, 30 noisy logs: 2-sigma coverage of
  p0 47-80 % per component with the robust scale, 93-100 % with the sums. The fit absorbs
  the tangential components of an accelerometer's noise and leaves the radial one (mostly
  acc_z near the level platform), so its rows do not share one variance. Outliers then
  inflate the estimate (the conservative side), and they are named among the outliers.

References: [IMC19]_, Sec. 5.2.
"""

from __future__ import annotations

import itertools

import numpy as np

from ...noise import MeasurementModel

__all__ = ["ROBUST_NOISE_ROUNDS", "MEASURED_KINDS", "nnls_small", "residual_variance_coefficients",
           "noise_from_residuals", "residual_noise"]

#: Rounds of the robust noise estimate of :func:`noise_from_residuals` (it stops earlier
#: when the variances change by less than 1e-6, relative; three or four rounds are usual).
ROBUST_NOISE_ROUNDS = 20

#: The measured kinds of rows, in the order of the estimate.
MEASURED_KINDS = ("swivel", "length", "accelerometer", "tension")


def nnls_small(C, R) -> tuple[np.ndarray, float]:
    """(v, ||C v - R||): the non-negative least-squares solution v >= 0 of C v ~ R, exactly, for
    a few unknowns (K = C.shape[1] <= 6, the kinds of rows).

    The solution is the unconstrained least-squares solution on its own support, which is
    then non-negative; so every support is tried (2^K - 1 small solves) and the feasible one
    of the smallest residual is the answer (the same as scipy.optimize.nnls to rounding,
    without importing scipy.optimize, which costs a fifth of a second of the command's
    start-up).
    """
    C, R = np.asarray(C, float), np.asarray(R, float)
    K = C.shape[1]
    if K > 6:
        raise ValueError(f"nnls_small is for at most 6 unknowns, got {K}")
    best, best_res = np.zeros(K), float(np.linalg.norm(R))
    for size in range(1, K + 1):
        for idx in itertools.combinations(range(K), size):
            cols = list(idx)
            sub = np.linalg.lstsq(C[:, cols], R, rcond=None)[0]
            if (sub >= 0).all():
                v = np.zeros(K)
                v[cols] = sub
                res = float(np.linalg.norm(C @ v - R))
                if res < best_res:
                    best, best_res = v, res
    return best, best_res


def residual_variance_coefficients(A, B, w, kinds, per_row: bool = False) -> np.ndarray:
    r"""How the noise of each kind of row shows in the residuals of each kind, linearised.

    With independent noise of variance v_b on the rows of kind b (none on the others), the
    unweighted residual at the solution of the weighted least squares is, to first order,
    r = W^{-1} (I - H) W e, H = J (J^T J)^{-1} J^T the hat matrix of the weighted Jacobian
    J = [A, B] (Eq. 22). So E[sum of r_i^2 over the rows of kind a] = sum_b C[a, b] v_b with

    .. math:: C_{ab} = \| W_a^{-1} (I - H) W_b \|_F^2

    (W_a: the weights of the rows of kind a, zero elsewhere). The fit absorbs part of the
    noise (the degrees of freedom) and moves part of it between kinds: noise on the lengths
    alone leaves residuals on the swivel rows too. H is never formed: with P_k the projector
    on the columns of B_k and A~_k = (I - P_k) A_k, H = blockdiag(P_k) + A~ S^{-1} A~^T with
    S = sum_k A~_k^T A~_k (the reduced normal matrix), so C costs O(lam) small products.

    Parameters
    ----------
    A : (lam, m, ns), B : (lam, m, 6)
        The weighted Jacobian blocks of each set.
    w : (lam, m) or None
        The row weights (None: all 1).
    kinds : sequence of K boolean masks (m,)
        The rows of one set that belong to each kind (e.g. swivel rows, length rows).

    per_row : return the coefficients of every row instead of their sums over each kind.

    Returns
    -------
    C : (K, K) ndarray; C[a, b] >= 0. With ``per_row``: c (lam, m, K), the variance of the
        residual of row i of set k is sum_b c[k, i, b] v_b (C[a, b] is the sum of c[..., b]
        over the rows of kind a).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, _ = A.shape
    W = np.ones((lam, m)) if w is None else np.broadcast_to(np.asarray(w, dtype=float), (lam, m))
    Qb, _ = np.linalg.qr(B)
    At = A - Qb @ (np.swapaxes(Qb, 1, 2) @ A)  # A~_k = (I - P_k) A_k
    S = np.einsum("kmi,kmj->ij", At, At)
    Sinv = np.linalg.pinv(S)
    N = np.eye(m)[None] - Qb @ np.swapaxes(Qb, 1, 2)  # I - P_k, (lam, m, m)
    G = At @ Sinv @ np.swapaxes(At, 1, 2)  # diagonal blocks of A~ S^-1 A~^T, (lam, m, m)
    with np.errstate(divide="ignore"):
        Winv = np.where(W > 0, 1.0 / W, 0.0)
    masks = [np.asarray(k, bool) for k in kinds]
    K = len(kinds)
    # row i of set k: ||(I - H)_(k,i) T_b||^2 / W_ki^2, with (I - H) = blockdiag(N_k) - A~ S^-1 A~^T:
    # within set k the square of N_k - G_k, across the sets the low-rank part alone
    c = np.zeros((lam, m, K))
    for b, kb in enumerate(masks):
        t2 = np.where(kb[None], W, 0.0) ** 2
        XTb = np.einsum("kmi,km,kmj->ij", At, t2, At)  # sum_k A~_k^T T_b^2 A~_k
        local = np.einsum("kij,kj->ki", N * N - 2.0 * N * G, t2)
        glob = np.einsum("kmi,ij,kmj->km", At, Sinv @ XTb @ Sinv, At)
        c[:, :, b] = Winv ** 2 * (local + glob)
    if per_row:
        return np.maximum(c, 0.0)
    return np.maximum(kind_sums(c, masks), 0.0)


def kind_sums(c, masks) -> np.ndarray:
    """C (K, K) from per-row coefficients c (lam, m, K): C[a] = the sum of c over the rows of kind a."""
    return np.stack([c[:, ka, :].sum(axis=(0, 1)) for ka in masks])


def noise_from_residuals(A, B, r, w, kinds, robust: bool = True) -> np.ndarray:
    """The noise standard deviation of each kind of row that explains the residuals, (K,).

    Solves sum_b C[a, b] v_b = R_a (:func:`residual_variance_coefficients`) for v >= 0 (a
    non-negative least-squares solve of the K x K system), with R_a the sum of squares of
    the unweighted residuals ``r`` (lam, m) on the rows of kind a: the plain sum when not
    ``robust``. When ``robust`` (so that a few outliers do not inflate it), from a robust
    scale: the rows of one kind do not have one variance (their leverages differ, and
    noise of one kind shows on the other), so each round predicts the variance of every
    row from v (the per-row coefficients) and takes R_a as the predicted sum over kind a
    times (1.4826 median ``|r_i| / predicted std_i``)^2, until v settles
    (at most ``ROBUST_NOISE_ROUNDS``, a constant of this module; the first round assumes one
    variance per kind).
    On the paper's lam = 60 case with 0.05 m of noise on the lengths alone, the estimate
    averages 0.048 m (a median over all the rows of a kind, as before, gave 0.043 m).
    Returns sqrt(v).
    """
    r = np.asarray(r, dtype=float)
    masks = [np.asarray(k, bool) for k in kinds]
    if not robust:
        C = residual_variance_coefficients(A, B, w, kinds)
        R = np.array([float(np.sum(r[:, k] ** 2)) for k in masks])
        return np.sqrt(nnls_small(C, R)[0])
    c = residual_variance_coefficients(A, B, w, kinds, per_row=True)  # (lam, m, K)
    C = kind_sums(c, masks)  # (K, K)
    # start: every row of a kind with the same variance; then scale each kind's predicted
    # variances by the robust ratio of the actual residuals to them (their leverages differ)
    R = np.array([r[:, k].size * (1.4826 * float(np.median(np.abs(r[:, k])))) ** 2 for k in masks])
    v = nnls_small(C, R)[0]
    for _ in range(ROBUST_NOISE_ROUNDS):
        pred = c @ v  # (lam, m) predicted residual variances
        R_new = np.zeros(len(masks))
        for a, k in enumerate(masks):
            pk, rk = pred[:, k], np.abs(r[:, k])
            ok = pk > 0
            if not ok.any():
                R_new[a] = R[a]
                continue
            q = (1.4826 * float(np.median(rk[ok] / np.sqrt(pk[ok])))) ** 2
            R_new[a] = q * float(pk[ok].sum()) + float(np.sum(rk[~ok] ** 2))
        v_new = nnls_small(C, R_new)[0]
        done = np.allclose(v_new, v, rtol=1e-6, atol=0.0)
        v, R = v_new, R_new
        if done:
            break
    return np.sqrt(v)


def residual_noise(problem, A, B, r, robust: bool | None = None) -> MeasurementModel:
    """The noise the residuals ``r`` (lam, m, unweighted) show, per measured kind of row of
    ``problem``: :func:`noise_from_residuals` over the kinds present, with the weighted blocks
    A, B at the solution. ``robust``: the robust scale (default: for the paper's sensors only;
    module docstring)."""
    robust = problem.layout.paper if robust is None else robust
    kinds = [kind for kind in MEASURED_KINDS if kind in problem.row_slices]
    masks = []
    for kind in kinds:
        mask = np.zeros(problem.m, bool)
        mask[problem.row_slices[kind]] = True
        masks.append(mask)
    sd = dict(zip(kinds, (float(v) for v in noise_from_residuals(A, B, r, problem.w, masks, robust=robust))))
    return MeasurementModel(dl_std=sd.get("length", 0.0), dsigma_std=sd.get("swivel", 0.0),
                            acc_std=sd.get("accelerometer", 0.0), tension_std=sd.get("tension", 0.0))

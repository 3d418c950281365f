"""A batched Levenberg-Marquardt iteration for many small independent problems at once.

Used by the static solver (Eq. 9, square) and the forward geometrico-static solver
(Eq. 15, overdetermined). Each problem b has a residual r_b(p_b) in R^m and its Jacobian
in R^{m x 6}; one call of ``model`` evaluates the whole active batch in numpy, and each
problem keeps its own damping factor mu_b (Marquardt's diagonal scaling). A step is
accepted when it lowers |r_b|^2.

scipy's ``least_squares`` is the reference for one problem; this loop exists because the
multi-starts and the calibration solve thousands of 6-unknown problems, where a Python
loop over scipy calls would dominate the time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class BatchLMResult:
    x: np.ndarray          # (B, k)
    r: np.ndarray          # (B, m) final residuals
    cost: np.ndarray       # (B,) 0.5 |r|^2
    converged: np.ndarray  # (B,) bool
    iterations: np.ndarray  # (B,) int
    status: np.ndarray     # (B,) int: 1 residual tolerance, 2 step tolerance, 0 max_iter, -1 stalled, -2 invalid start


def batched_lm(
    model: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, object]],
    jacobian: Callable[[object, np.ndarray], np.ndarray],
    x0: np.ndarray,
    r_tol: float,
    x_tol: float = 1e-14,
    max_iter: int = 100,
    mu0: float = 1e-3,
    g_tol: float = 0.0,
) -> BatchLMResult:
    """Minimise |r_b(x_b)|^2 for every row b of x0 (B, k).

    Parameters
    ----------
    model(x, idx) -> (r, ok, state)
        residuals (b, m) at the points x (b, k) of the problems ``idx`` (b,), a mask of the
        points where the model is defined, and an opaque state reused by ``jacobian``.
    jacobian(state, mask) -> (b', m, k)
        Jacobian at the points of ``state`` selected by the boolean ``mask``.
    r_tol : convergence when max |r_b| <= r_tol (status 1).
    x_tol : stop when the accepted step is below x_tol (1 + |x|) (status 2).
    g_tol : stop when max |J^T r| <= g_tol max(1, max|J|) max(1, max|r|) (status 3): a
        stationary point of an overdetermined problem, relative to the sizes of J and r
        so that a nonzero residual (inconsistent data) can still converge. 0 turns it off.

    ``converged`` is status 1 (a zero of r); callers that accept a least-squares minimum
    also look at status 2 and 3.
    """
    x = np.array(x0, dtype=float)
    B, k = x.shape
    all_idx = np.arange(B)
    r, ok, state = model(x, all_idx)
    m = r.shape[1]
    f = np.where(ok, np.einsum("bi,bi->b", r, r), np.inf)
    Jc = np.zeros((B, m, k))
    if ok.any():
        Jc[ok] = jacobian(state, ok)
    mu = np.full(B, mu0)
    status = np.where(ok, 0, -2)
    active = ok & (np.abs(r).max(1) > r_tol)
    status[ok & ~active] = 1
    iters = np.zeros(B, dtype=int)
    eye = np.eye(k)
    for _ in range(max_iter):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        Ja, ra = Jc[idx], r[idx]
        A = np.swapaxes(Ja, 1, 2) @ Ja
        g = np.einsum("bji,bj->bi", Ja, ra)
        diag = np.maximum(np.einsum("bii->bi", A), 1e-12 * np.maximum(1.0, np.einsum("bii->b", A))[:, None])
        try:
            step = -np.linalg.solve(A + mu[idx, None, None] * (eye * diag[:, None, :]), g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = -np.stack([np.linalg.lstsq(Ai + mi * np.diag(di), gi, rcond=None)[0]
                              for Ai, mi, di, gi in zip(A, mu[idx], diag, g)])
        x_new = x[idx] + step
        r_n, ok_n, state_n = model(x_new, idx)
        f_n = np.where(ok_n, np.einsum("bi,bi->b", r_n, r_n), np.inf)
        accept = f_n < f[idx]
        iters[idx] += 1
        acc = idx[accept]
        if acc.size:
            small = np.abs(step[accept]).max(1) <= x_tol * (1.0 + np.abs(x[acc]).max(1))
            x[acc] = x_new[accept]
            r[acc] = r_n[accept]
            f[acc] = f_n[accept]
            Jc[acc] = jacobian(state_n, accept)
            mu[acc] = np.maximum(mu[acc] / 5.0, 1e-15)
            status[acc[small]] = 2
            active[acc[small]] = False
        rej = idx[~accept]
        mu[rej] *= 8.0
        done = np.abs(r[idx]).max(1) <= r_tol
        if g_tol > 0:
            grad = np.abs(np.einsum("bji,bj->bi", Jc[idx], r[idx])).max(1)
            scale = np.maximum(1.0, np.abs(Jc[idx]).max((1, 2))) * np.maximum(1.0, np.abs(r[idx]).max(1))
            stat = ~done & (grad <= g_tol * scale)
            status[idx[stat]] = 3
            done = done | stat
        status[idx[done & (status[idx] != 3)]] = 1
        active[idx[done]] = False
        stalled = active[idx] & (mu[idx] > 1e14)
        status[idx[stalled]] = -1
        active[idx[stalled]] = False
    return BatchLMResult(
        x=x, r=r, cost=0.5 * np.where(np.isfinite(f), f, np.inf), converged=status == 1,
        iterations=iters, status=status,
    )

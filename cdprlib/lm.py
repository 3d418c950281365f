"""A batched Levenberg-Marquardt iteration for many small independent problems at once.

Used by the static solver (Eq. 9, square) and the forward geometrico-static solver
(Eq. 15, overdetermined). Each problem b has a residual r_b(p_b) in R^m and its Jacobian
in R^{m x 6}; one call of ``model`` evaluates the whole active batch in numpy, and each
problem keeps its own damping factor mu_b (Marquardt's diagonal scaling). A step is
accepted when it lowers ||r_b||^2.

scipy's ``least_squares`` is the reference for one problem; this loop exists because the
multi-starts of Eq. (9) and of the stand-alone Eq. (15) solve thousands of independent
6-unknown problems to a zero of the residual, where a Python loop over scipy calls would
dominate the time. Least squares with shared unknowns (the calibration, its search, its
start pose) is the job of :func:`cdprlib.calibration.solver.arrow_least_squares`.

Status codes
------------
Every solver of cdprlib (this one, the static and forward geometrico-static solvers built
on it, and both calibration paths of :mod:`cdprlib.calibration.solver`) reports the
codes of :data:`STATUS_MESSAGES`. They are scipy's ``least_squares`` codes where the
meaning is the same (0 to 4), plus two of its own: 5, a zero of the residual (a residual
tolerance, which scipy does not have) and -2, a starting point where the model is not
defined. scipy's -1 (improper input) is used here for a stalled iteration (no step lowers
the cost however much it is damped). A status > 0 is a converged solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


__all__ = ["STATUS_MESSAGES", "INVALID_START", "STALLED", "LIMIT", "GTOL", "FTOL", "XTOL", "FTOL_XTOL",
           "RESIDUAL_ZERO", "status_message", "BatchLMResult", "batched_lm"]

#: The model is not defined at the starting point (a cable cannot be modelled there).
INVALID_START = -2
#: The iteration stalled: no step lowers the cost, even heavily damped.
STALLED = -1
#: The iteration or evaluation limit was reached.
LIMIT = 0
#: ``gtol``: a stationary point (``|J^T r|`` small).
GTOL = 1
#: ``ftol``: a full step lowered the cost by less than ftol times itself.
FTOL = 2
#: ``xtol``: the step is below ``xtol (xtol + |x|)`` (or no descent is left at that scale).
XTOL = 3
#: ``ftol`` and ``xtol`` together (scipy's 4; not produced by cdprlib's solvers today).
FTOL_XTOL = 4
#: The residual tolerance was met: a zero of the residual (``max |r| <= r_tol``, or r == 0).
RESIDUAL_ZERO = 5

#: What each status code means (the keys are the only codes cdprlib's solvers report).
STATUS_MESSAGES = {
    INVALID_START: "the model is not defined at the starting point",
    STALLED: "the iteration stalled: no step lowers the cost",
    LIMIT: "the iteration or evaluation limit was reached",
    GTOL: "`gtol` termination condition is satisfied",
    FTOL: "`ftol` termination condition is satisfied",
    XTOL: "`xtol` termination condition is satisfied",
    FTOL_XTOL: "both `ftol` and `xtol` termination conditions are satisfied",
    RESIDUAL_ZERO: "the residual tolerance is met (a zero of the residual)",
}


def status_message(status: int) -> str:
    """The meaning of a status code (:data:`STATUS_MESSAGES`); ValueError for an unknown code."""
    try:
        return STATUS_MESSAGES[int(status)]
    except KeyError:
        raise ValueError(f"unknown solver status {status!r}; known: {sorted(STATUS_MESSAGES)}") from None


@dataclass(frozen=True)
class BatchLMResult:
    """Outcome of :func:`batched_lm` for B problems of k unknowns and m residuals.

    Attributes
    ----------
    x : (B, k) the last accepted points.
    r : (B, m) the residuals there.
    cost : (B,) 0.5 ||r||^2 (inf where the model was never defined).
    converged : (B,) bool, status == RESIDUAL_ZERO (a zero of r).
    iterations : (B,) int, steps computed (accepted or not).
    status : (B,) int, one of :data:`STATUS_MESSAGES`: RESIDUAL_ZERO, XTOL (step
        tolerance), GTOL (stationary point), LIMIT (max_iter), STALLED, INVALID_START.
    """

    x: np.ndarray
    r: np.ndarray
    cost: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    status: np.ndarray

    @property
    def success(self) -> np.ndarray:
        """(B,) bool, status > 0 (a zero, a stationary point or a vanishing step)."""
        return self.status > 0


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
    """Minimise ||r_b(x_b)||^2 for every row b of x0 (B, k).

    Parameters
    ----------
    model(x, idx) -> (r, ok, state)
        residuals (b, m) at the points x (b, k) of the problems ``idx`` (b,), a mask of the
        points where the model is defined, and an opaque state reused by ``jacobian``.
    jacobian(state, mask) -> (b', m, k)
        Jacobian at the points of ``state`` selected by the boolean ``mask``.
    r_tol : convergence when max ||r_b|| <= r_tol (status RESIDUAL_ZERO = 5).
    x_tol : stop when the accepted step is below x_tol (1 + ||x||) (status XTOL = 3).
    g_tol : stop when max ||J^T r|| <= g_tol max(1, max||J||) max(1, max||r||) (status GTOL = 1): a
        stationary point of an overdetermined problem, relative to the sizes of J and r
        so that a nonzero residual (inconsistent data) can still converge. 0 turns it off.

    ``converged`` is status RESIDUAL_ZERO (a zero of r); callers that accept a
    least-squares minimum use ``success`` (status > 0). max_iter ends with LIMIT, a
    damping beyond 1e14 with STALLED, a start outside the model's domain with INVALID_START.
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
    status = np.where(ok, LIMIT, INVALID_START)
    active = ok & (np.abs(r).max(1) > r_tol)
    status[ok & ~active] = RESIDUAL_ZERO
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
            status[acc[small]] = XTOL
            active[acc[small]] = False
        rej = idx[~accept]
        mu[rej] *= 8.0
        done = np.abs(r[idx]).max(1) <= r_tol
        if g_tol > 0:
            grad = np.abs(np.einsum("bji,bj->bi", Jc[idx], r[idx])).max(1)
            scale = np.maximum(1.0, np.abs(Jc[idx]).max((1, 2))) * np.maximum(1.0, np.abs(r[idx]).max(1))
            stat = ~done & (grad <= g_tol * scale)
            status[idx[stat]] = GTOL
            done = done | stat
        status[idx[done & (status[idx] != GTOL)]] = RESIDUAL_ZERO
        active[idx[done]] = False
        stalled = active[idx] & (mu[idx] > 1e14)
        status[idx[stalled]] = STALLED
        active[idx[stalled]] = False
    return BatchLMResult(
        x=x, r=r, cost=0.5 * np.where(np.isfinite(f), f, np.inf), converged=status == RESIDUAL_ZERO,
        iterations=iters, status=status,
    )

r"""The two solvers of the calibration NLLS (Eq. 21), both returning a :class:`SolverRecord`.

* :func:`solve_schur` (``method="schur"``, the default): a damped Gauss-Newton iteration
  written for the arrow structure of Eq. (22) (:func:`schur_least_squares`). The damped
  normal equations (J^T J + mu D) dX = -J^T G split into lam independent 6 x 6 pose blocks
  V_k, a 2n x 2n shared block U and the couplings W_k. The poses are eliminated block by
  block (one batched numpy solve), the 2n x 2n Schur complement
  S = U - sum_k W_k V_k^{-1} W_k^T is solved for the shared step, and the pose steps follow
  by back-substitution: O(lam) work per iteration, as in bundle adjustment [TMHF00]_. D is
  Marquardt's diagonal of J^T J (running maximum, as in MINPACK); mu stays tiny unless a
  step fails, and each step is searched along (Armijo backtracking). The residual and the
  Jacobian share one kinematics evaluation per accepted point.
* :func:`solve_scipy` (``method="scipy"``): :func:`scipy.optimize.least_squares`
  (``method="trf"``), the reference the fast path is tested against. The analytic Jacobian
  is passed as a sparse matrix and the trust-region subproblems are solved by LSMR (to
  1e-12, without trf's extra regularization: with scipy's defaults the steps were too
  inexact to terminate on noisy logs); dense finite differences use the exact (SVD)
  subproblem solver; ``fd-sparse`` passes the pattern as ``jac_sparsity=`` and lets scipy
  group the columns (the same 6 + 2n groups as :func:`cdprlib.calibration.jacobians.fd_sparse_blocks`).

Both paths are kept on purpose: the scipy path is short and obviously right, the Schur
path is fast; the tests check that they reach the same solution.

Both report in the vocabulary of scipy's ``OptimizeResult`` (``x``, ``fun``, ``jac``,
``cost``, ``nfev``, ``njev``, ``status``, ``message``, ``success``), with the status codes
of :mod:`cdprlib.lm` (:data:`cdprlib.lm.STATUS_MESSAGES`). ``nfev`` counts the solver's
residual evaluations (not those made for finite differences, as in scipy's ``trf``),
``njev`` its Jacobian evaluations, and ``iterations`` the steps it computed (accepted or
not): on the Schur path one per solve of the damped normal equations, on the scipy path
one per trust-region step, i.e. ``nfev - 1``.

.. [TMHF00] B. Triggs, P. McLauchlan, R. Hartley, A. Fitzgibbon, "Bundle adjustment - a
   modern synthesis", Vision Algorithms: Theory and Practice, 2000 (the Schur complement
   of arrow-structured normal equations).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

from ..lm import FTOL, GTOL, INVALID_START, LIMIT, RESIDUAL_ZERO, STALLED, XTOL
from .jacobians import STRATEGIES, EvaluatedPoint
from .model import CalibrationProblem

__all__ = ["METHODS", "SolverRecord", "normal_equations", "schur_step", "schur_least_squares", "solve_schur",
           "solve_scipy", "SOLVERS"]

#: The solvers by the names of ``calibrate(method=...)``.
METHODS = ("schur", "scipy")


@dataclass
class SolverRecord:
    """What a calibration solver returns (scipy's ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    x : (2n + 6 lam,) the last iterate X (the solution when ``success``).
    fun : (lam, 6 + n) the weighted residual G at x, or None where it is not defined.
    jac : CSR (lam (6 + n), 2n + 6 lam) the Jacobian (22) at x (of the kind asked for), or None.
    cost : 0.5 ||fun||^2 (inf where undefined).
    nfev, njev, iterations : see the module docstring.
    status : a code of :data:`cdprlib.lm.STATUS_MESSAGES`; message : what it means here.
    blocks : (A (lam, m, ns), B (lam, m, 6)) the Jacobian blocks at x (Schur path), or None.
    """

    x: np.ndarray
    fun: np.ndarray | None
    jac: scipy.sparse.csr_matrix | None
    cost: float
    nfev: int
    njev: int
    iterations: int
    status: int
    message: str
    blocks: tuple | None = None

    @property
    def success(self) -> bool:
        """Converged: status > 0."""
        return self.status > 0


def normal_equations(A, B, r):
    """The blocks of J^T J and J^T G for the arrow-structured Jacobian of Eq. (22).

    Batched over any leading shape (...) of B and r; A may have it or not (shared by every
    point of a batch).

    Parameters
    ----------
    A : (..., lam, m, ns) the blocks of the shared unknowns.
    B : (..., lam, m, 6) the pose blocks.
    r : (..., lam, m) the residual G.

    Returns
    -------
    U (..., ns, ns) = sum_k A_k^T A_k; Wt (..., lam, 6, ns), W_k^T = B_k^T A_k;
    V (..., lam, 6, 6) = B_k^T B_k; gs (..., ns) = sum_k A_k^T r_k; gp (..., lam, 6) = B_k^T r_k.
    """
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
    complement (the Notes of :func:`schur_least_squares`), batched over any leading shape (...).

    Parameters
    ----------
    U, Wt, V, gs, gp : the blocks of :func:`normal_equations`.
    mu : (...) the damping factors.
    Ds (..., ns), Dp (..., lam, 6) : Marquardt's diagonal D of the shared and pose unknowns
        (floored at 1e-12 of its largest entry).

    Returns
    -------
    ds (..., ns), dp (..., lam, 6): NaN for a point whose damped system is singular.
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


def schur_least_squares(
    residual,
    blocks,
    s,
    P,
    ftol: float = 1e-12,
    xtol: float = 1e-12,
    gtol: float = 1e-12,
    max_nfev: int | None = None,
    mu_min: float = 1e-10,
    armijo: float = 1e-4,
    max_backtracks: int = 12,
    progress: bool = False,
    desc: str = "least squares",
) -> SolverRecord:
    """Damped Gauss-Newton with a line search for arrow-structured least squares (Eq. 22).

    Parameters
    ----------
    residual : callable
        ``residual(s, P) -> (r (lam, m), state)``, or None where the model is undefined.
    blocks : callable
        ``blocks(point) -> (A (lam, m, ns), B (lam, m, 6))`` or None, the Jacobian blocks at
        an :class:`~cdprlib.calibration.jacobians.EvaluatedPoint`: A for the ns shared
        unknowns s, B for each set's own unknowns P[k].
    s : (ns,) ndarray
    P : (lam, 6) ndarray
        The starting point.
    ftol, xtol, gtol : float
        As in scipy's least_squares: stop when a full step lowers the cost by less than
        ftol times itself, when the step is shorter than xtol (xtol + ||X||), or when
        max ||J^T G|| < gtol.
    max_nfev : int, optional
        Residual evaluations allowed (default 100 (ns + 6 lam), scipy's default).
    mu_min : float
        The damping that is always present, relative to diag(J^T J).
    armijo, max_backtracks : float, int
        Sufficient-decrease constant and halvings of the line search.
    progress, desc : bool, str
        A progress bar of the iterations (and the cost) on stderr, and its label; off by default.

    Returns
    -------
    SolverRecord with x = [s; P.ravel()] (the layout of
    :func:`cdprlib.calibration.pack_unknowns`), fun = r, jac None and blocks = (A, B).

    Notes
    -----
    Each iteration solves (J^T J + mu D) dX = -J^T G, D = diag(J^T J) (running maximum,
    as in MINPACK), by eliminating the pose blocks: with V_k = B_k^T B_k + mu D_k,
    W_k = A_k^T B_k and U = sum_k A_k^T A_k + mu D_s,

        S = U - sum_k W_k V_k^{-1} W_k^T,   S ds = -g_s + sum_k W_k V_k^{-1} g_k,
        dp_k = -V_k^{-1} (g_k + W_k^T ds),

    one batched 6 x 6 solve and one ns x ns solve. The step is then searched along (Armijo
    backtracking by halving). Why not the usual LM damping schedule: measured on the
    paper's case, trust-region-style damping (Nielsen's rule) needs ~26 Jacobians, because
    the damping throttles the weakest direction of J^T J (its smallest eigenvalue is
    ~1e-5 of the largest, scaled); near-Gauss-Newton steps with a line search need ~8.
    mu grows tenfold only when the line search fails, and shrinks back after full steps.
    """
    s = np.array(s, dtype=float)
    P = np.array(P, dtype=float)
    lam = P.shape[0]
    ns = s.size
    if max_nfev is None:
        max_nfev = 100 * (ns + 6 * lam)
    out = residual(s, P)
    if out is None:
        return _record(s, P, None, None, math.inf, 1, 0, 0, INVALID_START,
                       "the initial guess is outside the region where the model is defined")
    r, state = out
    nfev, njev = 1, 1
    AB = blocks(EvaluatedPoint(s, P, r, state))
    F = 0.5 * float(np.einsum("km,km->", r, r))
    if AB is None:
        return _record(s, P, r, None, F, nfev, 0, 0, INVALID_START, "the Jacobian is not defined at the initial guess")
    A, B = AB

    U, Wt, V, gs, gp = normal_equations(A, B, r)
    Ds = np.diag(U).copy()
    Dp = np.einsum("kii->ki", V).copy()
    mu = mu_min
    status, message, iters = LIMIT, "", 0
    bar = _bar(progress, desc, "it")
    while True:
        bar.set_postfix_str(f"cost {F:.3e}", refresh=False)
        gnorm = max(float(np.abs(gs).max(initial=0.0)), float(np.abs(gp).max(initial=0.0)))
        if gnorm < gtol:
            status, message = GTOL, f"`gtol` termination condition is satisfied (max |J^T G| = {gnorm:.2e})"
            break
        if F == 0.0:
            status, message = RESIDUAL_ZERO, "the residual is exactly zero"
            break
        if nfev >= max_nfev:
            status, message = LIMIT, f"the maximum number of residual evaluations ({max_nfev}) was reached"
            break
        iters += 1
        bar.update(1)
        dsh, dph = schur_step(U, Wt, V, gs, gp, mu, Ds, Dp)
        slope = float(gs @ dsh) + float(np.einsum("ki,ki->", gp, dph))  # g^T dX < 0; NaN if singular
        step_norm = math.sqrt(float(dsh @ dsh) + float(np.einsum("ki,ki->", dph, dph)))
        x_norm = math.sqrt(float(s @ s) + float(np.einsum("ki,ki->", P, P)))
        accepted = False
        if slope < 0 and math.isfinite(slope):
            t = 1.0
            for _ in range(max_backtracks + 1):
                trial = residual(s + t * dsh, P + t * dph)
                nfev += 1
                if trial is not None:
                    F_new = 0.5 * float(np.einsum("km,km->", trial[0], trial[0]))
                    if F_new <= F + armijo * t * slope:
                        AB = blocks(EvaluatedPoint(s + t * dsh, P + t * dph, *trial))
                        if AB is not None:
                            accepted = True
                            break
                if nfev >= max_nfev:
                    break
                t *= 0.5
        elif step_norm < xtol * (xtol + x_norm):
            status, message = XTOL, "`xtol` termination condition is satisfied (no descent left)"
            break
        if not accepted:
            if step_norm < xtol * (xtol + x_norm):
                status, message = XTOL, "`xtol` termination condition is satisfied (no smaller cost nearby)"
                break
            mu = max(10.0 * mu, 1e-6)
            if mu > 1e12:
                status, message = STALLED, "the iteration stalled: no step lowers the cost, even heavily damped"
                break
            continue
        F_old = F
        s, P = s + t * dsh, P + t * dph
        r, state = trial
        F = F_new
        A, B = AB
        njev += 1
        U, Wt, V, gs, gp = normal_equations(A, B, r)
        np.maximum(Ds, np.diag(U), out=Ds)
        np.maximum(Dp, np.einsum("kii->ki", V), out=Dp)
        if t == 1.0:
            mu = max(mu / 10.0, mu_min)
            if F_old - F < ftol * F_old:
                status, message = FTOL, "`ftol` termination condition is satisfied"
                break
        if step_norm < xtol * (xtol + x_norm):
            status, message = XTOL, "`xtol` termination condition is satisfied"
            break
    bar.set_postfix_str(f"cost {F:.3e}")
    bar.close()
    return _record(s, P, r, (A, B), F, nfev, njev, iters, status, message)


def _bar(progress: bool, desc: str, unit: str):
    """A tqdm bar of unknown length on stderr (a no-op one unless ``progress``)."""
    from tqdm import tqdm

    return tqdm(desc=desc, unit=unit, file=sys.stderr, disable=not progress, dynamic_ncols=True, mininterval=0.5)


def _record(s, P, r, blocks, cost, nfev, njev, iterations, status, message) -> SolverRecord:
    return SolverRecord(x=np.concatenate([s, P.ravel()]), fun=r, jac=None, cost=cost, nfev=nfev, njev=njev,
                        iterations=iterations, status=status, message=message, blocks=blocks)


def solve_schur(problem: CalibrationProblem, x0, *, jacobian: str = "analytic", ftol: float = 1e-12,
                xtol: float = 1e-12, gtol: float = 1e-12, max_nfev: int | None = None,
                progress: bool = False) -> SolverRecord:
    """Solve Eq. (21) from x0 (2n + 6 lam,) by :func:`schur_least_squares` with the Jacobian
    strategy ``jacobian`` (:data:`cdprlib.calibration.jacobians.STRATEGIES`); ``progress``: a
    bar of the iterations on stderr."""
    strategy = STRATEGIES[jacobian]
    s0, P0 = problem.split_x(x0)
    rec = schur_least_squares(problem.residual_state, lambda point: strategy(problem, point), s0, P0,
                              ftol=ftol, xtol=xtol, gtol=gtol, max_nfev=max_nfev, progress=progress,
                              desc="calibration, Eq. (21)")
    if rec.blocks is not None:
        rec.jac = problem.assemble(*rec.blocks)
    return rec


def solve_scipy(problem: CalibrationProblem, x0, *, jacobian: str = "analytic", ftol: float = 1e-12,
                xtol: float = 1e-12, gtol: float = 1e-12, max_nfev: int | None = None,
                progress: bool = False) -> SolverRecord:
    """Solve Eq. (21) from x0 by :func:`scipy.optimize.least_squares` (trf), the reference path;
    ``progress``: a bar of the residual evaluations (and the cost) on stderr.

    Raises ValueError when the model is not defined at x0 (scipy would fail obscurely).
    """
    if not np.isfinite(problem.residual(x0)).all():
        raise ValueError("the initial guess is outside the region where the model is defined")
    kw = dict(method="trf", ftol=ftol, xtol=xtol, gtol=gtol, max_nfev=max_nfev)
    # LSMR solved to 1e-12 and without trf's extra regularization: with scipy's
    # defaults (1e-6) the steps are too inexact to meet these tolerances on noisy logs.
    lsmr = dict(tr_solver="lsmr", tr_options={"regularize": False, "atol": 1e-12, "btol": 1e-12})
    if jacobian == "analytic":
        kw.update(jac=problem.jacobian, **lsmr)
    elif jacobian == "fd-sparse":
        kw.update(jac="2-point", jac_sparsity=problem.sparsity(), **lsmr)
    elif jacobian == "fd":
        kw.update(jac="2-point", tr_solver="exact")
    else:
        raise ValueError(f"unknown jacobian {jacobian!r}")
    fun = problem.residual
    bar = _bar(progress, "calibration, Eq. (21), scipy", "eval")
    if progress:
        def fun(x):
            r = problem.residual(x)
            bar.update(1)
            bar.set_postfix_str(f"cost {0.5 * float(r @ r):.3e}", refresh=False)
            return r
    try:
        res = scipy.optimize.least_squares(fun, x0, **kw)
    finally:
        bar.close()
    nfev = int(res.nfev)
    return SolverRecord(x=res.x, fun=res.fun.reshape(problem.lam, problem.m), jac=scipy.sparse.csr_matrix(res.jac),
                        cost=float(res.cost), nfev=nfev, njev=int(res.njev) if res.njev is not None else 0,
                        iterations=max(nfev - 1, 0), status=int(res.status), message=str(res.message))


#: The solvers by the names of ``calibrate(method=...)``.
SOLVERS = {"schur": solve_schur, "scipy": solve_scipy}

r"""The solver of the calibration NLLS (Eq. 21): one damped Gauss-Newton core on the arrow structure, and scipy's.

:func:`arrow_least_squares` minimises 0.5 ||r(s, P)||^2 for arrow-structured residuals:
shared unknowns s (ns) and lam blocks of 6 own unknowns P[k], each residual block r_k
depending on s and P[k] only (Eq. 22), for b points at once (numpy over the points, each
with its own damping, line search and termination). It serves

* the calibration (:func:`solve_schur`, ``method="schur"``, one point);
* the tension-free search's starts (:func:`cdprlib.calibration.search.search_guess`, many
  points at once);
* the start pose of Eq. (15) (:func:`cdprlib.calibration.start_pose.start_pose`: no shared
  unknowns, one block).

The damped normal equations (J^T J + mu D) dX = -J^T G split into lam independent 6 x 6
pose blocks V_k, an ns x ns shared block U and the couplings W_k
(:func:`cdprlib.calibration.schur.normal_equations`).
The poses are eliminated block by block (one batched numpy solve), the ns x ns Schur
complement S = U - sum_k W_k V_k^{-1} W_k^T is solved for the shared step, and the pose
steps follow by back-substitution (:func:`cdprlib.calibration.schur.schur_step`): O(lam) work per iteration, as in
bundle adjustment [TMHF00]_. D is Marquardt's diagonal of J^T J (running maximum, as in
MINPACK); mu stays tiny unless a step fails, and each step is searched along (Armijo
backtracking). The residual and the Jacobian share one model evaluation per accepted point.

Why these choices: measured on the paper's case, trust-region-style damping (Nielsen's
rule) needs ~26 Jacobians, because the damping throttles the weakest direction of J^T J
(its smallest eigenvalue is ~1e-5 of the largest, scaled); near-Gauss-Newton steps with a
line search need ~8. mu grows tenfold only when the line search fails, and shrinks back
after full steps.

:func:`solve_scipy` (``method="scipy"``) is :func:`scipy.optimize.least_squares`
(``method="trf"``), the reference the fast path is tested against: the analytic Jacobian
as a sparse matrix, the trust-region subproblems solved by LSMR (to 1e-12, without trf's
extra regularization: with scipy's defaults the steps were too inexact to terminate on
noisy logs); dense finite differences with the exact (SVD) subproblem solver;
``fd-sparse`` passes the pattern as ``jac_sparsity=``.

The other iterations of cdprlib, and why they remain: :func:`cdprlib.lm.batched_lm`
solves many independent *square or tiny* problems to a zero of the residual (the static
problem of Eq. 9 and its multi-starts, the stand-alone forward geometrico-static problem
:func:`cdprlib.fgs.solve_fgs` with its residual tolerance), with trust-region damping and
no shared unknowns; the continuation of :mod:`cdprlib.continuation` is a path-following
of Eq. (9), not a minimisation.

Both paths report in the vocabulary of scipy's ``OptimizeResult`` (``x``, ``fun``,
``jac``, ``cost``, ``nfev``, ``njev``, ``status``, ``message``, ``success``), with the status
codes of :mod:`cdprlib.lm` (:data:`cdprlib.lm.STATUS_MESSAGES`). ``nfev`` counts the
solver's residual evaluations (not those made for finite differences, as in scipy's
``trf``), ``njev`` its Jacobian evaluations, and ``iterations`` the steps it computed
(accepted or not): on the Schur path one per solve of the damped normal equations, on the
scipy path one per trust-region step, i.e. ``nfev - 1``.

.. [TMHF00] B. Triggs, P. McLauchlan, R. Hartley, A. Fitzgibbon, "Bundle adjustment - a
   modern synthesis", Vision Algorithms: Theory and Practice, 2000 (the Schur complement
   of arrow-structured normal equations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse

from ..progress import progress_bar
from ..lm import FTOL, GTOL, INVALID_START, LIMIT, RESIDUAL_ZERO, STALLED, XTOL
from .jacobians import STRATEGIES, EvaluatedPoint, constant_shared_block
from .schur import normal_equations, schur_step

__all__ = ["METHODS", "MAX_ITERATIONS", "SolverRecord", "ArrowResult", "arrow_least_squares",
           "schur_least_squares", "solve_schur", "solve_scipy", "SOLVERS"]

#: The solvers by the names of ``calibrate(method=...)``.
METHODS = ("schur", "scipy")


@dataclass
class SolverRecord:
    """What a calibration solver returns for one point (scipy's ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    x : (ns + 6 lam,) the last iterate X (the solution when ``success``).
    fun : (lam, m) the weighted residual G at x, or None where it is not defined.
    jac : CSR (lam m, ns + 6 lam) the Jacobian (22) at x (of the kind asked for), or None.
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


# Why a point stopped, for its message (the status says how it ended).
_NO_DESCENT, _NO_DECREASE, _STEP, _NFEV, _ITER, _NO_JACOBIAN = 1, 2, 3, 4, 5, 6

#: Steps allowed to the calibration's solve of Eq. (21) (:func:`solve_schur`). From the guess
#: of Eq. (29) or of the search a clean log converges in 5-30 (the slowest seen: 212 of an
#: unweighted swivel + accelerometer fit of the 4-cable example, 1 of 200 seeds); a corrupted
#: one (two cables' columns swapped, an encoder's sign flipped) crawled for 3,000-5,000
#: steps, 15-60 s, to the evaluation limit, and gives no answer either way.
MAX_ITERATIONS = 400


@dataclass
class ArrowResult:
    """What :func:`arrow_least_squares` returns for b points.

    Attributes
    ----------
    s : (b, ns), P : (b, lam, 6) the last accepted iterates.
    r : (b, lam, m) the residuals there (inf where never defined).
    A : (lam, m, ns) shared, or (b, lam, m, ns); B : (b, lam, m, 6) the Jacobian blocks there.
    cost : (b,) 0.5 ||r||^2 (inf where never defined).
    status : (b,) codes of :data:`cdprlib.lm.STATUS_MESSAGES`.
    nfev, njev, iterations : (b,) see the module docstring.
    gnorm : (b,) max abs(J^T G) at the last iterate.
    """

    s: np.ndarray
    P: np.ndarray
    r: np.ndarray
    A: np.ndarray
    B: np.ndarray
    cost: np.ndarray
    status: np.ndarray
    nfev: np.ndarray
    njev: np.ndarray
    iterations: np.ndarray
    gnorm: np.ndarray
    why: np.ndarray
    max_nfev: int | None = None
    max_iter: int | None = None

    def message(self, i: int = 0) -> str:
        """What stopped point i, in words."""
        st, why = int(self.status[i]), int(self.why[i])
        if st == GTOL:
            return f"`gtol` termination condition is satisfied (max |J^T G| = {self.gnorm[i]:.2e})"
        if st == RESIDUAL_ZERO:
            return "the residual is exactly zero"
        if st == FTOL:
            return "`ftol` termination condition is satisfied"
        if st == XTOL:
            return "`xtol` termination condition is satisfied" + {
                _NO_DESCENT: " (no descent left)", _NO_DECREASE: " (no smaller cost nearby)"}.get(why, "")
        if st == STALLED:
            return "the iteration stalled: no step lowers the cost, even heavily damped"
        if st == INVALID_START:
            return ("the Jacobian is not defined at the initial guess" if why == _NO_JACOBIAN
                    else "the initial guess is outside the region where the model is defined")
        if why == _ITER:
            return f"the iteration limit ({self.max_iter}) was reached"
        return f"the maximum number of residual evaluations ({self.max_nfev}) was reached"


def _cost(r, ok):
    """0.5 ||r_b||^2 (b,), inf where not ok."""
    rr = r if ok.all() else np.where(ok[:, None, None], r, 0.0)
    return np.where(ok, 0.5 * np.einsum("bkm,bkm->b", rr, rr), np.inf)


class _Points:
    """The b points of :func:`arrow_least_squares` while they are solved: their iterates, residuals,
    Jacobian blocks and normal equations, their damping and counters.

    ``sel(act)`` is the index of the points ``act``: a slice (views, no copies) when every point
    is in it, else the index array. ``accept`` stores a point's accepted step; with one point
    the arrays are rebound rather than copied (a large lam makes them megabytes). A constant A
    (``shared``) has one U = sum_k A_k^T A_k for every point and iterate, formed once.
    """

    def __init__(self, s, P, r, ok, A, B, okb, shared: bool, mu, prior=None) -> None:
        b, lam, m = r.shape
        self.prior = prior
        self.b, self.s, self.P, self.r, self.F = b, s, P, r, self.cost(r, ok, s)
        self.shared = shared
        every = b == 1 and ok.all() and okb.all()  # one defined point: its arrays as given (accept rebinds)
        if every:
            self.B, self.A = B, A
        else:
            self.B = np.zeros((b, lam, m, 6))
            self.B[ok] = B
            if shared:
                self.A = A
            else:
                self.A = np.zeros((b, lam, m, s.shape[1]))
                self.A[ok] = A
        r0 = r if every else np.where(ok[:, None, None], r, 0.0)
        self.U, self.Wt, self.V, self.gs, self.gp = self.normal(self.A, self.B, r0, s)
        if shared:  # a constant A: one U for every point, never written
            self.U = np.broadcast_to(self.U, (b,) + self.U.shape)
        self.Ds = np.einsum("...ii->...i", self.U).copy()
        self.Dp = np.einsum("...kii->...ki", self.V).copy()
        self.mu = np.full(b, mu)
        self.nfev, self.njev, self.iterations = np.ones(b, int), np.zeros(b, int), np.zeros(b, int)
        self.status = np.where(ok, LIMIT, INVALID_START)
        self.why = np.zeros(b, int)
        bad = np.flatnonzero(ok)[~okb]
        self.status[bad], self.why[bad] = INVALID_START, _NO_JACOBIAN
        self.active = self.status == LIMIT
        self.njev[self.active] = 1
        self.gnorm = np.full(b, np.nan)

    def sel(self, act):
        return slice(None) if act.size == self.b else act

    def cost(self, r, ok, s) -> np.ndarray:
        """The cost (b,) of residuals r at the shared unknowns s (b, ns): 0.5 ||r||^2 plus the
        prior's (inf where not ok)."""
        F = _cost(r, ok)
        return F if self.prior is None else F + self.prior.cost(s)

    def normal(self, A, B, r, s, U=None):
        """:func:`~cdprlib.calibration.schur.normal_equations` with the prior's information on U's diagonal and its gradient
        in gs (U given: already has it)."""
        U_given = U is not None
        U, Wt, V, gs, gp = normal_equations(A, B, r, U)
        if self.prior is not None:
            if not U_given:
                U = U + np.diag(self.prior.information)
            gs = gs + self.prior.gradient(s)
        return U, Wt, V, gs, gp

    def gradient_norm(self, i) -> np.ndarray:
        return np.maximum(np.abs(self.gs[i]).max(-1, initial=0.0), np.abs(self.gp[i]).max((-2, -1), initial=0.0))

    def accept(self, i: int, s, P, r, F, A, B) -> None:
        """Point i moves to (s, P), where its residual is r (lam, m), its cost F and its blocks A, B."""
        # a shared A is constant: so are U and its part of Marquardt's diagonal
        U, Wt, V, gs, gp = self.normal(self.A if self.shared else A, B, r, s, self.U[i] if self.shared else None)
        if self.b == 1:
            self.s, self.P, self.r, self.B = s[None], P[None], r[None], B[None]
            if not self.shared:
                self.A, self.U = A[None], U[None]
            self.Wt, self.V, self.gs, self.gp = Wt[None], V[None], gs[None], gp[None]
        else:
            self.s[i], self.P[i], self.r[i], self.B[i] = s, P, r, B
            if not self.shared:
                self.A[i], self.U[i] = A, U
            self.Wt[i], self.V[i], self.gs[i], self.gp[i] = Wt, V, gs, gp
        self.F[i] = F
        if not self.shared:
            self.Ds[i] = np.maximum(self.Ds[i], np.einsum("...ii->...i", self.U[i]))
        self.Dp[i] = np.maximum(self.Dp[i], np.einsum("...kii->...ki", self.V[i]))
        self.njev[i] += 1


def arrow_least_squares(model, blocks, s, P, *, ftol: float = 1e-12, xtol: float = 1e-12, gtol: float = 1e-12,
                        max_nfev: int | None = None, max_iter: int | None = None, mu0: float | None = None,
                        mu_min: float = 1e-10, armijo: float = 1e-4, max_backtracks: int = 12,
                        progress: bool = False, desc: str = "least squares", prior=None) -> ArrowResult:
    """Damped Gauss-Newton with a line search for b arrow-structured least-squares problems at once.

    Parameters
    ----------
    model : callable
        ``model(s, P, idx) -> (r (b', lam, m), ok (b',), state)`` at b' points (s (b', ns),
        P (b', lam, 6)) of the problems ``idx``; ``ok`` where the model is defined.
    blocks : callable
        ``blocks(state, mask) -> (A, B, ok)``: the Jacobian blocks at the points of ``state``
        selected by ``mask``: A (lam, m, ns) when it is one constant block, the same at every
        point and iterate (then sum_k A_k^T A_k is formed once), or (b'', lam, m, ns);
        B (b'', lam, m, 6), ok (b'',) where they are defined.
    s : (b, ns), P : (b, lam, 6)
        The starting points.
    ftol, xtol, gtol : float
        As in scipy's least_squares: stop when a full step lowers the cost by less than
        ftol times itself, when the step is shorter than xtol (xtol + ||X||), or when
        max abs(J^T G) < gtol.
    max_nfev : residual evaluations allowed per point (checked before each step, and
        during the line search), or None.
    max_iter : steps allowed per point (the point after the last one is not tested), or None.
    mu0 : the damping a point starts with (default ``mu_min``: start near Gauss-Newton).
    mu_min, armijo, max_backtracks : the damping that is always present (relative to
        diag(J^T J)), the sufficient-decrease constant and the halvings of the line search.
    progress, desc : a progress bar of the iterations (and the lowest cost) on stderr.
    prior : optional :class:`cdprlib.calibration.prior.Prior` on s: its cost is added to
        0.5 ||r||^2 (the MAP), its information to U and its gradient to J^T G.
    """
    s, P = np.array(s, dtype=float), np.array(P, dtype=float)
    b = s.shape[0]
    with np.errstate(all="ignore"):
        r, ok, state = model(s, P, np.arange(b))
        m = r.shape[-1]
        A, B, okb = blocks(state, ok) if ok.any() else (np.zeros((0,) + P.shape[1:2] + (m, s.shape[1])),
                                                         np.zeros((0,) + P.shape[1:2] + (m, 6)), np.zeros(0, bool))
        pts = _Points(s, P, r, ok, A, B, okb, A.ndim == 3, mu_min if mu0 is None else mu0, prior)
        bar = progress_bar(progress, desc, "it")
        it = 0
        while pts.active.any():
            act = np.flatnonzero(pts.active)
            if progress:
                bar.set_postfix_str(f"cost {pts.F[act].min():.3e}", refresh=False)
            if max_iter is not None and it >= max_iter:
                pts.why[act] = _ITER
                break
            act = _converged(pts, act, gtol, max_nfev)
            if act.size == 0:
                break
            it += 1
            pts.iterations[act] += 1
            bar.update(1)
            _iteration(model, blocks, pts, act, ftol=ftol, xtol=xtol, max_nfev=max_nfev, mu_min=mu_min, armijo=armijo,
                       max_backtracks=max_backtracks)
        bar.set_postfix_str(f"cost {pts.F.min():.3e}")
        bar.close()
    return ArrowResult(s=pts.s, P=pts.P, r=pts.r, A=pts.A, B=pts.B, cost=pts.F, status=pts.status, nfev=pts.nfev,
                       njev=pts.njev, iterations=pts.iterations, gnorm=pts.gnorm, why=pts.why, max_nfev=max_nfev,
                       max_iter=max_iter)


def _converged(pts: _Points, act, gtol, max_nfev) -> np.ndarray:
    """The tests before a step (gtol, a zero residual, the evaluation budget); the points left."""
    i = pts.sel(act)
    gnorm = pts.gradient_norm(i)
    pts.gnorm[i] = gnorm
    g_stop, z_stop = gnorm < gtol, pts.F[i] == 0.0
    n_stop = (pts.nfev[i] >= max_nfev) if max_nfev is not None else np.zeros(act.size, bool)
    stop = g_stop | z_stop | n_stop
    if not stop.any():
        return act
    pts.status[act[g_stop]] = GTOL
    pts.status[act[~g_stop & z_stop]] = RESIDUAL_ZERO
    pts.why[act[~g_stop & ~z_stop & n_stop]] = _NFEV
    pts.active[act[stop]] = False
    return act[~stop]


def _line_search(model, blocks, pts: _Points, act, dsh, dph, slope, searching, max_nfev, armijo, max_backtracks):
    """Armijo backtracking by halving for the points ``act[searching]``: (accepted (a,), t (a,),
    and the accepted trials' r, A, B, F)."""
    a = act.size
    t = np.ones(a)
    accepted = np.zeros(a, dtype=bool)
    new_r, new_B, new_A, F_new = [None] * a, [None] * a, [None] * a, np.full(a, np.inf)
    j = np.flatnonzero(searching)  # the points still searching, as indices into act
    for _ in range(max_backtracks + 1):
        if j.size == 0:
            break
        whole = j.size == a  # every point of act: views instead of copies
        pj = act if whole else act[j]
        ij = pts.sel(pj)
        tj, dsj, dpj, slj = (t, dsh, dph, slope) if whole else (t[j], dsh[j], dph[j], slope[j])
        st_s = pts.s[ij] + tj[:, None] * dsj
        rt, okt, st_t = model(st_s, pts.P[ij] + tj[:, None, None] * dpj, pj)
        Ft = pts.cost(rt, okt, st_s)
        pts.nfev[ij] += 1
        armijo_ok = okt & (Ft <= pts.F[ij] + armijo * tj * slj)
        good = np.zeros(j.size, bool)
        if armijo_ok.any():
            At, Bt, okb = blocks(st_t, armijo_ok)
            for q, g in enumerate(np.flatnonzero(armijo_ok).tolist()):
                if okb[q]:
                    good[g], k = True, j[g]
                    new_r[k], new_B[k], F_new[k] = rt[g], Bt[q], Ft[g]
                    new_A[k] = At if At.ndim == 3 else At[q]
            accepted[j[good]] = True
            j = j[~good]
        if max_nfev is not None and j.size:
            j = j[pts.nfev[act[j]] < max_nfev]  # out of evaluations: stops searching
        t[j] *= 0.5
    return accepted, t, new_r, new_A, new_B, F_new


def _iteration(model, blocks, pts: _Points, act, *, ftol, xtol, max_nfev, mu_min, armijo, max_backtracks) -> None:
    """One step of every point of ``act``, in place: the damped Gauss-Newton step by the Schur
    complement, the line search along it, then the damping and the termination tests."""
    i = pts.sel(act)
    gs, gp = pts.gs[i], pts.gp[i]
    dsh, dph = schur_step(pts.U[i], pts.Wt[i], pts.V[i], gs, gp, pts.mu[i], pts.Ds[i], pts.Dp[i])
    slope = np.einsum("bi,bi->b", gs, dsh) + np.einsum("bki,bki->b", gp, dph)  # g^T dX < 0
    step_norm = np.sqrt(np.einsum("bi,bi->b", dsh, dsh) + np.einsum("bki,bki->b", dph, dph))
    s_, P_ = pts.s[i], pts.P[i]
    x_norm = np.sqrt(np.einsum("bi,bi->b", s_, s_) + np.einsum("bki,bki->b", P_, P_))
    tiny = step_norm < xtol * (xtol + x_norm)
    descent = np.isfinite(slope) & (slope < 0)
    stop = ~descent & tiny  # no descent left at the scale of x: converged
    if stop.any():
        pts.status[act[stop]], pts.why[act[stop]] = XTOL, _NO_DESCENT
        pts.active[act[stop]] = False
    accepted, t, new_r, new_A, new_B, F_new = _line_search(model, blocks, pts, act, dsh, dph, slope, descent,
                                                           max_nfev, armijo, max_backtracks)
    fail = ~accepted & ~stop
    if fail.any():
        done = act[fail & tiny]
        pts.status[done], pts.why[done], pts.active[done] = XTOL, _NO_DECREASE, False
        more = fail & ~tiny
        pts.mu[act[more]] = np.maximum(10.0 * pts.mu[act[more]], 1e-6)
        stalled = act[more & (pts.mu[act] > 1e12)]
        pts.status[stalled], pts.active[stalled] = STALLED, False
    for q in np.flatnonzero(accepted):
        k = act[q]
        F_old = pts.F[k]
        pts.accept(k, pts.s[k] + t[q] * dsh[q], pts.P[k] + t[q] * dph[q], new_r[q], F_new[q], new_A[q], new_B[q])
        if t[q] == 1.0:
            pts.mu[k] = max(pts.mu[k] / 10.0, mu_min)
            if F_old - pts.F[k] < ftol * F_old:
                pts.status[k], pts.active[k] = FTOL, False
                continue
        if tiny[q]:
            pts.status[k], pts.why[k], pts.active[k] = XTOL, _STEP, False


def schur_least_squares(residual, blocks, s, P, ftol: float = 1e-12, xtol: float = 1e-12, gtol: float = 1e-12,
                        max_nfev: int | None = None, mu_min: float = 1e-10, armijo: float = 1e-4,
                        max_backtracks: int = 12, progress: bool = False,
                        desc: str = "least squares", constant_A: bool = False,
                        max_iter: int | None = None, prior=None) -> SolverRecord:
    """:func:`arrow_least_squares` for one point, with the callables of one point.

    Parameters
    ----------
    residual : callable
        ``residual(s, P) -> (r (lam, m), state)``, or None where the model is undefined.
    blocks : callable
        ``blocks(point) -> (A (lam, m, ns), B (lam, m, 6))`` or None, the Jacobian blocks at
        an :class:`~cdprlib.calibration.jacobians.EvaluatedPoint`.
    s : (ns,), P : (lam, 6)
        The starting point.
    max_nfev : residual evaluations allowed (default 100 (ns + 6 lam), scipy's default).
    ftol, xtol, gtol, mu_min, armijo, max_backtracks, progress, desc, max_iter : as for
        :func:`arrow_least_squares`.
    constant_A : ``blocks`` returns the same A everywhere (the shared block -I of the paper's
        sensors, or no shared unknowns): its part of the normal equations is formed once.
    prior : optional :class:`cdprlib.calibration.prior.Prior` (:func:`arrow_least_squares`);
        ``cost`` then includes it.

    Returns
    -------
    SolverRecord with x = [s; P.ravel()] (the layout of
    :func:`cdprlib.calibration.layout.pack_unknowns`), fun = r, jac None and blocks = (A, B).
    """
    s = np.asarray(s, dtype=float)
    P = np.asarray(P, dtype=float)
    if max_nfev is None:
        max_nfev = 100 * (s.size + 6 * P.shape[0])

    def model(sb, Pb, idx):
        out = residual(sb[0], Pb[0])
        if out is None:
            return np.full((1,) + Pb.shape[1:2] + (0,), np.inf), np.array([False]), None
        r, st = out
        return r[None], np.array([True]), (sb[0], Pb[0], r, st)

    def model_blocks(state, mask):
        AB = blocks(EvaluatedPoint(*state))
        if AB is None:
            m = state[2].shape[-1]
            return np.zeros((1, P.shape[0], m, s.size)), np.zeros((1, P.shape[0], m, 6)), np.array([False])
        return (AB[0] if constant_A else AB[0][None]), AB[1][None], np.array([True])

    res = arrow_least_squares(model, model_blocks, s[None], P[None], ftol=ftol, xtol=xtol, gtol=gtol,
                              max_nfev=max_nfev, max_iter=max_iter, mu_min=mu_min, armijo=armijo,
                              max_backtracks=max_backtracks, progress=progress, desc=desc, prior=prior)
    x = np.concatenate([res.s[0], res.P[0].ravel()])
    ok = res.status[0] != INVALID_START
    fun = res.r[0] if np.isfinite(res.cost[0]) else None
    return SolverRecord(x=x, fun=fun, jac=None, cost=float(res.cost[0]), nfev=int(res.nfev[0]),
                        njev=int(res.njev[0]), iterations=int(res.iterations[0]), status=int(res.status[0]),
                        message=res.message(0),
                        blocks=(res.A if res.A.ndim == 3 else res.A[0], res.B[0]) if ok else None)


def solve_schur(problem, x0, *, jacobian: str = "analytic", ftol: float = 1e-12, xtol: float = 1e-12,
                gtol: float = 1e-12, max_nfev: int | None = None, progress: bool = False) -> SolverRecord:
    """Solve Eq. (21) of ``problem`` (a :class:`~cdprlib.calibration.problem.CalibrationProblem`)
    from x0 (ns + 6 lam,) by :func:`schur_least_squares` with the Jacobian strategy ``jacobian``
    (:data:`cdprlib.calibration.jacobians.STRATEGIES`), at most :data:`MAX_ITERATIONS` steps, with
    the problem's prior (``problem.prior``, :mod:`cdprlib.calibration.prior`) if any;
    ``progress``: a bar of the iterations on stderr."""
    strategy = STRATEGIES[jacobian]
    s0, P0 = problem.split_x(x0)
    rec = schur_least_squares(problem.residual_state, lambda point: strategy(problem, point), s0, P0,
                              ftol=ftol, xtol=xtol, gtol=gtol, max_nfev=max_nfev, progress=progress,
                              desc="calibration, Eq. (21)", max_iter=MAX_ITERATIONS,
                              constant_A=constant_shared_block(problem, jacobian), prior=problem.prior)
    if rec.blocks is not None:
        rec.jac = problem.assemble(*rec.blocks)
    return rec


def solve_scipy(problem, x0, *, jacobian: str = "analytic", ftol: float = 1e-12, xtol: float = 1e-12,
                gtol: float = 1e-12, max_nfev: int | None = None, progress: bool = False) -> SolverRecord:
    """Solve Eq. (21) from x0 by :func:`scipy.optimize.least_squares` (trf), the reference path;
    ``progress``: a bar of the residual evaluations (and the cost) on stderr.

    Raises ValueError when the model is not defined at x0 (scipy would fail obscurely), and
    for a problem with a prior (the reference path solves Eq. 21 as printed).
    """
    if problem.prior is not None:
        raise ValueError("method 'scipy' does not take a prior (the MAP of a group with a prior, "
                         f"{', '.join(problem.prior.scales)}): use method 'schur'")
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
    bar = progress_bar(progress, "calibration, Eq. (21), scipy", "eval")
    if progress:
        def fun(x):
            r = problem.residual(x)
            bar.update(1)
            bar.set_postfix_str(f"cost {0.5 * float(r @ r):.3e}", refresh=False)
            return r
    import scipy.optimize  # lazy: the reference path is rare, and the import costs start-up time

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

r"""The forward geometrico-static problem, Eqs. (14)-(15): the pose from swivel angles and lengths.

Given measured swivel angles sigma* and cable lengths l* (n each), the pose p solves

.. math::

    F(p) = \begin{bmatrix} \sigma(p) - \sigma^* \\ l(p) - l^* \\ F_3(p) \end{bmatrix} = 0,

n + n + (6 - n) = 6 + n equations in 6 unknowns (Eq. 15): overdetermined, solved in the
least-squares sense. sigma(p) - sigma* is wrapped to (-pi, pi] (swivel angles are
angles). The Jacobian stacks Eqs. (23) and (28): [d sigma/dp; d l/dp; d F3/dp], shape
(6 + n) x 6 per pose. The same blocks, pose by pose, make the calibration Jacobian (22).

:func:`fgs_residual` and :func:`fgs_jacobian` are batched over poses; :func:`solve_fgs`
solves a batch of independent problems with the batched Levenberg-Marquardt iteration,
starting from ``guess`` or, without one, from the best of a seeded set of sampled poses.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_, Secs. 2.3 and 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lm import batched_lm
from .equilibria import select_kinematics, sample_poses
from .kinematics import Kinematics, dl_dp, dsigma_dp, inverse_kinematics
from .statics import check_split, dF3_dp, static_residual, tensions

__all__ = ["FGSResult", "wrap_angle", "fgs_residual", "fgs_jacobian", "solve_fgs"]


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """x wrapped to (-pi, pi] (elementwise)."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)


def fgs_residual(robot, kin: Kinematics, sigma, length, split=None) -> np.ndarray:
    """F(p) of Eq. (15) stacked as [F1; F2; F3], shape (B, 6 + n).

    sigma, length : (n,) or (B, n) measured swivel angles (rad) and cable lengths (m).
    """
    f1 = wrap_angle(kin.sigma - sigma)
    f2 = kin.l - length
    f3 = static_residual(robot, kin, split)
    return np.concatenate([f1, f2, f3], axis=-1)


def fgs_jacobian(robot, kin: Kinematics, split=None) -> np.ndarray:
    """dF/dp for Eq. (15): [d sigma/dp (23); d l/dp (23); d F3/dp (28)], shape (B, 6 + n, 6)."""
    return np.concatenate([dsigma_dp(kin), dl_dp(kin), dF3_dp(robot, kin, split)], axis=-2)


@dataclass(frozen=True)
class FGSResult:
    """Solution of Eq. (15) for a batch B of measurement sets (scipy's ``OptimizeResult`` names).

    Attributes
    ----------
    pose : (B, 6) the solution (also ``x``), m and rad.
    residual_norm : (B,) the Euclidean norm ||F|| at the solution (NaN where not converged).
    tension : (B, n) the tensions of Eq. (12) there, N.
    success : (B,) bool, status > 0.
    iterations : (B,) steps computed.
    message : a summary of what failed, if anything.
    fun : (B, 6 + n) F at the solution (Eq. 15: sigma rows rad, l rows m, F3 rows N or N m).
    status : (B,) codes of :data:`cdprlib.lm.STATUS_MESSAGES`.

    ``cost`` is 0.5 ||fun||^2.
    """

    pose: np.ndarray
    residual_norm: np.ndarray
    tension: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    message: str
    fun: np.ndarray | None = None
    status: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        """(B, 6) the solution (``pose``)."""
        return self.pose

    @property
    def cost(self) -> np.ndarray:
        """(B,) 0.5 ||F||^2 at the solution."""
        return 0.5 * np.einsum("...i,...i->...", self.fun, self.fun)


def solve_fgs(
    robot,
    sigma,
    length,
    guess=None,
    split=None,
    tol: float = 1e-12,
    max_iter: int = 200,
    starts: int = 200,
    seed: int = 0,
) -> FGSResult:
    """Solve Eq. (15) for p, for one measurement set (n,) or a batch (B, n).

    Parameters
    ----------
    sigma, length : (n,) or (B, n) swivel angles (rad) and total cable lengths (m).
    guess : (6,) or (B, 6) starting pose(s). Without one, the best of ``starts`` seeded
        sampled poses (by ||F||) is refined, together with the next few best.
    split : the J_a columns of Eq. (13); default per robot.
    tol : convergence when max ||F|| <= tol, or when the iteration is stationary
        (max ||J^T F|| <= tol) at a nonzero residual (inconsistent data).

    Returns
    -------
    FGSResult (batch shape squeezed to () for a single set).
    """
    split = check_split(robot, split)
    sigma = np.asarray(sigma, dtype=float)
    length = np.asarray(length, dtype=float)
    for name, arr in (("sigma", sigma), ("length", length)):
        if arr.shape[-1:] != (robot.n,):
            raise ValueError(f"{name} must have {robot.n} values (one per cable), got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite")
    if (length <= 0).any():
        raise ValueError("cable lengths must be > 0")
    single = sigma.ndim == 1 and length.ndim == 1 and (guess is None or np.ndim(guess) == 1)
    batch = np.broadcast_shapes(sigma.shape[:-1], length.shape[:-1],
                                () if guess is None else np.shape(guess)[:-1])
    sig = np.broadcast_to(sigma, batch + (robot.n,)).reshape(-1, robot.n)
    lng = np.broadcast_to(length, batch + (robot.n,)).reshape(-1, robot.n)
    B = sig.shape[0]

    def model_for(sig_b, lng_b):
        def model(x, idx):
            kin = inverse_kinematics(robot, x, check=False)
            ok = kin.ok
            with np.errstate(invalid="ignore"):
                r = fgs_residual(robot, kin, sig_b[idx], lng_b[idx], split)
            ok = ok & np.isfinite(r).all(-1)
            r[~ok] = np.inf
            return r, ok, kin

        def jacobian(kin, mask):
            return fgs_jacobian(robot, select_kinematics(kin, mask), split)

        return model, jacobian

    if guess is None:
        cand = sample_poses(robot, starts, seed)
        kin = inverse_kinematics(robot, cand, check=False)
        keep = 5
        x0 = np.empty((B, keep, 6))
        for b in range(B):  # a ranking per measurement set; the solves below are batched
            with np.errstate(invalid="ignore"):
                r = fgs_residual(robot, kin, sig[b], lng[b], split)
            cost = np.where(kin.ok & np.isfinite(r).all(-1), (r * r).sum(-1), np.inf)
            x0[b] = cand[np.argsort(cost)[:keep]]
        sig_r, lng_r = np.repeat(sig, keep, 0), np.repeat(lng, keep, 0)
        model, jac = model_for(sig_r, lng_r)
        out = batched_lm(model, jac, x0.reshape(-1, 6), r_tol=tol, g_tol=tol, max_iter=max_iter)
        cost = np.where(out.status > 0, out.cost, np.inf).reshape(B, keep)
        best = np.argmin(cost, axis=1)
        sel = np.arange(B) * keep + best
        x, status, rr, iters = out.x[sel], out.status[sel], out.r[sel], out.iterations[sel]
    else:
        x0 = np.broadcast_to(np.asarray(guess, dtype=float), batch + (6,)).reshape(-1, 6)
        model, jac = model_for(sig, lng)
        out = batched_lm(model, jac, x0, r_tol=tol, g_tol=tol, max_iter=max_iter)
        x, status, rr, iters = out.x, out.status, out.r, out.iterations
    success = status > 0
    kin = inverse_kinematics(robot, x, check=False)
    with np.errstate(invalid="ignore"):
        T = np.where(kin.ok[:, None], tensions(robot, kin, split), np.nan)
    res = np.where(success, np.linalg.norm(np.where(np.isfinite(rr), rr, np.nan), axis=-1), np.nan)
    n_fail = int((~success).sum())
    msg = "converged" if n_fail == 0 else (
        f"{n_fail} of {B} problem(s) did not converge (iteration limit, stalled, or the "
        "cable model became invalid); their pose is the last iterate"
    )
    shape = () if single else batch
    return FGSResult(
        pose=x.reshape(shape + (6,)), residual_norm=res.reshape(shape), tension=T.reshape(shape + (robot.n,)),
        success=success.reshape(shape), iterations=iters.reshape(shape), message=msg,
        fun=rr.reshape(shape + (rr.shape[-1],)), status=status.reshape(shape),
    )

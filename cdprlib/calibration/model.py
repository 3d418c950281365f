r"""The residual model of the self-calibration: G(X) of Eqs. (18)-(21) and its pose blocks.

Incremental encoders give, for each measurement set k = 1..lam, the swivel angles and
cable lengths only up to their unknown values sigma^0, l^0 at the start pose (Eqs. 16, 17,
19): sigma*_k = sigma^0 + Delta sigma*_k, l*_k = l^0 + Delta l*_k. Each set k contributes
the 6 + n equations of the forward geometrico-static problem (Eq. 15) at its own unknown
pose p_k,

.. math::

    G_k(X) = \begin{bmatrix} \mathrm{wrap}(\sigma(p_k) - \sigma^0 - \Delta\sigma^*_k) \\
             l(p_k) - l^0 - \Delta l^*_k \\ F_3(p_k) \end{bmatrix},

and stacking them (Eq. 20) gives lam (6 + n) equations in the 6 lam + 2n unknowns
X = [sigma^0; l^0; p_1; ...; p_lam] (:func:`pack_unknowns`), overdetermined for lam > 2.
Swivel-angle residuals are wrapped to (-pi, pi]; the measured Delta sigma* are unwrapped
(encoder counts), so the wrap only removes whole turns.

The Jacobian (Eq. 22) is an *arrow* matrix: row block k holds -I in the sigma^0 and l^0
columns (for the sigma and l rows), the (6 + n) x 6 block [d sigma/dp; d l/dp; dF3/dp] of
Eqs. (23)-(28) at p_k in the columns of p_k, and zeros elsewhere (98 % zeros at lam = 60).
:class:`CalibrationProblem` evaluates G and these blocks batched over the lam poses; the
per-pose block comes from a fused form of Eqs. (23)-(28) (:func:`fused_pose_block`,
tested against :func:`pose_block_reference`, which calls the core functions).

Weights
-------
Unweighted by default, as in the paper (the residual mixes rad, m and N). ``weights=``
multiplies the residual rows: an array broadcastable to (lam, 6 + n) (rows ordered
sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}), e.g. inverse standard deviations of the
measurements (:func:`cdprlib.uncertainty.measurement_weights`).

References: [IMC19]_, Secs. 3-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fgs import fgs_jacobian, wrap_angle
from ..kinematics import Kinematics, inverse_kinematics
from ..logs import MIN_LAMBDA, LogError, MeasurementLog
from ..rotation import cross
from ..statics import check_split, complement, external_wrench, geometric_jacobian
from .sparse import ArrowPattern

__all__ = [
    "PoseState",
    "CalibrationProblem",
    "check_log",
    "pack_unknowns",
    "fused_pose_block",
    "pose_block_reference",
]


def pack_unknowns(sigma0, l0, poses) -> np.ndarray:
    """X = [sigma^0; l^0; p_1; ...; p_lam] of Eq. (20), shape (2n + 6 lam,).

    sigma0, l0 : (n,) rad, m; poses : (lam, 6) p_1..p_lam (not p0). The one place where
    the layout of the unknowns is written; :meth:`CalibrationProblem.split_x` undoes it.
    """
    return np.concatenate([np.asarray(sigma0, float).ravel(), np.asarray(l0, float).ravel(),
                           np.asarray(poses, float).ravel()])


def check_log(robot, log) -> None:
    """Raise TypeError / :class:`cdprlib.logs.LogError` unless ``log`` is a usable log for ``robot``."""
    if not isinstance(log, MeasurementLog):
        raise TypeError(f"log must be a MeasurementLog (see cdprlib.logs.read_log), got {type(log).__name__}")
    if log.n != robot.n:
        raise LogError(f"the log has n = {log.n} cables, the robot {robot.name!r} has {robot.n}", source=log.source)
    if log.lam < MIN_LAMBDA:  # MeasurementLog already enforces it; kept for clarity
        raise LogError(f"lam = {log.lam} < {MIN_LAMBDA}: Eq. (21) is underdetermined", source=log.source)


@dataclass
class PoseState:
    """What the residual computes at the lam poses and the Jacobian reuses.

    Attributes
    ----------
    kin : Kinematics
        At the poses, batch shape (lam,).
    J : (lam, n, 6) ndarray
        The geometric Jacobian of Eq. (9), base frame.
    Jinv : (lam, n, n) ndarray
        J_a^{-T} (Eq. 12).
    T : (lam, n) ndarray
        The tensions of Eq. (12), N.
    F3 : (lam, 6 - n) ndarray
        The static residual of Eq. (13), N or N m.
    """

    kin: Kinematics
    J: np.ndarray
    Jinv: np.ndarray
    T: np.ndarray
    F3: np.ndarray


def _inv_small(M: np.ndarray) -> np.ndarray | None:
    """Batched inverse of M (B, k, k); closed forms for k <= 3, LAPACK above. None if singular.

    At these sizes LAPACK's per-matrix overhead dominates: the adjugate formulas are
    several times faster for a few hundred 3 x 3 matrices.
    """
    k = M.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if k == 1:
            inv = 1.0 / M
        elif k == 2:
            a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
            det = a * d - b * c
            inv = np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]
        elif k == 3:
            c0, c1, c2 = M[..., :, 0], M[..., :, 1], M[..., :, 2]
            r0 = cross(c1, c2)
            det = np.einsum("...i,...i->...", c0, r0)
            inv = np.stack([r0, cross(c2, c0), cross(c0, c1)], -2) / det[..., None, None]
        else:
            try:
                inv = np.linalg.inv(M)
            except np.linalg.LinAlgError:
                return None
    if not np.isfinite(inv).all():
        return None
    return inv


def fused_pose_block(robot, st: PoseState, split) -> np.ndarray:
    r"""[d sigma/dp; d l/dp; dF3/dp] at every pose, shape (lam, 6 + n, 6): Eqs. (23)-(28), fused.

    Parameters
    ----------
    robot : Robot
    st : PoseState
        The kinematics and statics at the lam poses (:meth:`CalibrationProblem.evaluate`).
    split : tuple of int
        The J_a wrench coordinates of Eq. (13) (:func:`cdprlib.statics.check_split`).

    Notes
    -----
    The same quantities as :func:`cdprlib.fgs.fgs_jacobian`, arranged for speed (tested
    against it): Eq. (25) is contracted with the tensions before it is formed, so that
    only (lam, n, 3) arrays are crossed. With T from Eq. (12) and K = sum_i T_i dJ_i^T/dp
    - dW/dp, Eq. (26) gives, per pose,

    * force rows: sum_i T_i dt_i/dp = sum_i (T_i sin psi_i w_i) dsigma_i/dp^T + (T_i n_i) dpsi_i/dp^T,
    * moment rows: the same with a'_i x (.) applied to the vectors, minus
      sum_i T_i t_i x da'_i/dp, whose angle columns are, by t x (h x a) = h (t.a) - a (t.h)
      with da'_i/dp angle column c = h_c x a'_i (h_c the columns of H, Eq. 24),
      H sum_i T_i (t_i . a'_i) - (sum_i T_i a'_i t_i^T) H,

    and Eq. (28) reads dF3/dp = K_u - J_u^T J_a^{-T} K_a.
    """
    ac, uc = list(split), list(complement(tuple(split)))
    kin = st.kin
    ar, w, t, nv, H, T = kin.a_rel, kin.w, kin.t, kin.n, kin.H, st.T
    X = np.stack([w, t, nv], axis=-2)  # (lam, n, 3 kinds, 3)
    CH = cross(ar[..., None, :], X) @ H[:, None]  # (a' x x)^T H, Eqs. (23), (27)
    dsig = np.concatenate([w, CH[:, :, 0]], axis=-1) / kin.s[..., None]  # Eq. (23)
    dl = np.concatenate([t, CH[:, :, 1]], axis=-1)  # Eq. (23)
    dpsi = np.concatenate([nv, CH[:, :, 2]], axis=-1) / kin.rho_norm[..., None]  # Eq. (27)
    sw = (T * np.sin(kin.psi))[..., None] * w  # T_i sin(psi_i) w_i
    tn = T[..., None] * nv  # T_i n_i
    L = np.swapaxes(np.concatenate([sw, tn, cross(ar, sw), cross(ar, tn)], axis=-1), 1, 2)  # (lam, 12, n)
    top = L[:, 0:3] @ dsig + L[:, 3:6] @ dpsi  # (lam, 3, 6)
    bot = L[:, 6:9] @ dsig + L[:, 9:12] @ dpsi
    Ta = T[..., None] * ar
    ta = np.einsum("kni,kni->k", Ta, t)
    M = np.swapaxes(Ta, 1, 2) @ t  # sum_i T_i a'_i t_i^T, (lam, 3, 3)
    bot[..., 3:] -= ta[:, None, None] * H - M @ H
    # - dW/dp (Eq. 25): the moment rows, angle columns: m g x (p'_G x h_j), g = robot.gravity_vector
    gH = cross(kin.g_rel[:, :, None], H, axis=-2)  # (lam, 3, 3): column j = p'_G x h_j
    mgv = np.broadcast_to((robot.mass * robot.gravity_vector)[:, None], gH.shape)
    bot[..., 3:] -= cross(mgv, gH, axis=-2)
    K = np.concatenate([top, bot], axis=1)  # (lam, 6, 6)
    dF3 = K[:, uc, :] - np.swapaxes(st.J[..., uc], -1, -2) @ (st.Jinv @ K[:, ac, :])  # Eq. (28)
    return np.concatenate([dsig, dl, dF3], axis=1)


def pose_block_reference(robot, P, split=None) -> np.ndarray:
    """The per-pose block of Eq. (22) from the core functions (:func:`cdprlib.fgs.fgs_jacobian`), (lam, 6 + n, 6).

    P : (lam, 6) poses. The slow, obviously-right path :func:`fused_pose_block` is tested
    against, and the unweighted block of Eq. (15) at a single pose.
    """
    return fgs_jacobian(robot, inverse_kinematics(robot, P), split)


class CalibrationProblem:
    """G(X) of Eq. (20) for one log, batched over the lam poses, with its per-pose blocks.

    X = [sigma0 (n); l0 (n); p_1 (6); ...; p_lam (6)], size 2n + 6 lam
    (:func:`pack_unknowns`). The residual is ordered pose by pose: rows k (6 + n) =
    [sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}] of set k (rad, m, N or N m), times
    ``weights``. The Jacobian strategies (:mod:`cdprlib.calibration.jacobians`) and the
    solvers (:mod:`cdprlib.calibration.solvers`) are built on four methods:
    :meth:`evaluate` (kinematics and statics at the poses), :meth:`residual_at` (G from
    them), :meth:`residual_state` (both) and :meth:`pose_block` (the B_k blocks of Eq. 22).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    split : the J_a wrench coordinates of Eq. (13) (default :func:`cdprlib.statics.default_split`).
    weights : optional, broadcastable to (lam, 6 + n), finite and >= 0.

    Attributes
    ----------
    n, lam, m : cables, measurement sets, rows per set (6 + n).
    size, rows : number of unknowns (2n + 6 lam) and of residual rows (lam m).
    dsigma, dl : (lam, n) the measured increments of sets 1..lam, rad and m.
    w : (lam, m) weights or None.
    A : (lam, m, 2n) the shared block of Eq. (22): -I on the sigma and l rows (weighted).
    pattern : ArrowPattern, the sparsity structure of Eq. (22).
    """

    def __init__(self, robot, log: MeasurementLog, split=None, weights=None) -> None:
        check_log(robot, log)
        self.robot = robot
        self.split = check_split(robot, split)
        n, lam = robot.n, log.lam
        self.n, self.lam, self.m = n, lam, 6 + n
        self.size = 2 * n + 6 * lam
        self.rows = lam * self.m
        self.dsigma = np.array(log.dsigma[1:])  # (lam, n)
        self.dl = np.array(log.dl[1:])
        if weights is None:
            self.w = None
        else:
            w = np.asarray(weights, dtype=float)
            try:
                w = np.broadcast_to(w, (lam, self.m)).copy()
            except ValueError:
                raise ValueError(f"weights must broadcast to (lam, 6 + n) = {(lam, self.m)}, got shape {w.shape}") from None
            if not np.isfinite(w).all() or (w < 0).any():
                raise ValueError("weights must be finite and >= 0")
            self.w = w
        A = np.zeros((lam, self.m, 2 * n))
        A[:, np.arange(2 * n), np.arange(2 * n)] = -1.0
        if self.w is not None:
            A *= self.w[..., None]
        self.A = A
        self.pattern = ArrowPattern(n, lam)

    # ---- X <-> (s, P)
    def split_x(self, x):
        """x (2n + 6 lam,) -> (s (2n,) = [sigma0; l0], P (lam, 6)), views."""
        x = np.asarray(x, dtype=float)
        return x[: 2 * self.n], x[2 * self.n:].reshape(self.lam, 6)

    def join_x(self, s, P) -> np.ndarray:
        """(s (2n,), P (lam, 6)) -> x (2n + 6 lam,), the inverse of :meth:`split_x`."""
        return np.concatenate([np.asarray(s, float).ravel(), np.asarray(P, float).ravel()])

    # ---- the model
    def evaluate(self, P) -> PoseState | None:
        """Kinematics and statics at the poses P (lam', 6), any lam'; None where undefined.

        Undefined: a cable cannot be modelled at some pose, or J_a is singular there.
        """
        kin = inverse_kinematics(self.robot, P, check=False)
        if not kin.valid.all():
            return None
        J = geometric_jacobian(kin)  # (lam, n, 6), rows [t^T, (a' x t)^T] (Eq. 9)
        W = external_wrench(self.robot, kin)  # (lam, 6)
        ac, uc = list(self.split), list(complement(self.split))
        Jinv = _inv_small(np.swapaxes(J[..., ac], -1, -2))  # J_a^{-T}
        if Jinv is None:
            return None
        T = np.einsum("kij,kj->ki", Jinv, W[:, ac])  # Eq. (12)
        F3 = np.einsum("kni,kn->ki", J[..., uc], T) - W[:, uc]  # Eq. (13)
        return PoseState(kin=kin, J=J, Jinv=Jinv, T=T, F3=F3)

    def residual_at(self, s, st: PoseState, weighted: bool = True) -> np.ndarray | None:
        """The residual G (lam, 6 + n) for the shared unknowns s (2n,) and the pose terms of
        ``st``, times the row weights unless ``weighted`` is False; None if it is not finite."""
        n = self.n
        r = np.empty((self.lam, self.m))
        r[:, :n] = wrap_angle(st.kin.sigma - s[:n] - self.dsigma)
        r[:, n:2 * n] = st.kin.l - s[n:] - self.dl
        r[:, 2 * n:] = st.F3
        if not np.isfinite(r).all():
            return None
        if weighted and self.w is not None:
            r *= self.w
        return r

    def residual_state(self, s, P):
        """(r (lam, 6 + n) weighted, PoseState) at (s, P), or None where the model is not defined."""
        st = self.evaluate(P)
        if st is None:
            return None
        r = self.residual_at(s, st)
        return None if r is None else (r, st)

    def pose_block(self, st: PoseState, weighted: bool = True) -> np.ndarray:
        """The per-pose blocks B_k (lam, 6 + n, 6) of Eq. (22) at the poses of ``st``
        (:func:`fused_pose_block`), times the row weights unless ``weighted`` is False."""
        B = fused_pose_block(self.robot, st, self.split)
        if weighted and self.w is not None:
            B = B * self.w[..., None]
        return B

    # ---- flat forms (scipy's least_squares, tests, linearisations)
    def residual(self, x) -> np.ndarray:
        """G(X) flat, shape (lam (6 + n),); NaN where the model is not defined (scipy shrinks the step)."""
        out = self.residual_state(*self.split_x(x))
        if out is None:
            return np.full(self.rows, np.nan)
        return out[0].ravel()

    def blocks(self, x) -> tuple[np.ndarray, np.ndarray]:
        """The analytic blocks (A (lam, m, 2n), B (lam, m, 6)) of Eq. (22) at x, weighted.

        Raises ValueError where the model is not defined.
        """
        s, P = self.split_x(x)
        st = self.evaluate(P)
        if st is None:
            raise ValueError("the Jacobian is not defined at this point (a cable cannot be modelled, "
                             "or J_a of Eq. (13) is singular)")
        return self.A, self.pose_block(st)

    def jacobian(self, x):
        """The analytic Jacobian (22) at x as CSR (lam (6 + n), 2n + 6 lam)."""
        return self.pattern.assemble(*self.blocks(x))

    def assemble(self, A, B):
        """Eq. (22) as CSR from its blocks (:meth:`ArrowPattern.assemble`)."""
        return self.pattern.assemble(A, B)

    def sparsity(self):
        """The sparsity pattern of Eq. (22) (ones), for scipy's ``jac_sparsity=``."""
        return self.pattern.sparsity()

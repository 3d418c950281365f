r"""Self-calibration of the start pose from incremental measurements, Eqs. (16)-(22) and (29).

The problem
-----------
Incremental encoders give, for each measurement set k = 1..lam, the swivel angles and
cable lengths only up to their unknown values sigma^0, l^0 at the start pose (Eqs. 16, 17,
19): sigma*_k = sigma^0 + Delta sigma*_k, l*_k = l^0 + Delta l*_k. Each set k contributes
the 6 + n equations of the forward geometrico-static problem (Eq. 15) at its own unknown
pose p_k,

.. math::

    G_k(X) = \begin{bmatrix} \mathrm{wrap}(\sigma(p_k) - \sigma^0 - \Delta\sigma^*_k) \\
             l(p_k) - l^0 - \Delta l^*_k \\ F_3(p_k) \end{bmatrix},

and stacking them (Eq. 20) gives lam (6 + n) equations in the 6 lam + 2n unknowns
X = [sigma^0; l^0; p_1; ...; p_lam], overdetermined for lam > 2. The calibration solves the
nonlinear least-squares problem min |G(X)|^2 (Eq. 21), then recovers the start pose p0
from sigma^0 and l^0 by Eq. (15). Swivel-angle residuals are wrapped to (-pi, pi]; the
measured Delta sigma* are unwrapped (encoder counts), so the wrap only removes whole turns.

Its Jacobian (Eq. 22) is an *arrow* matrix: row block k holds -I in the sigma^0 and l^0
columns (for the sigma and l rows), the (6 + n) x 6 block [d sigma/dp; d l/dp; dF3/dp] of
Eqs. (23)-(28) at p_k in the columns of p_k, and zeros elsewhere (98 % zeros at lam = 60).

The initial guess (Eq. 29)
--------------------------
The equilibria p_k,comp for the tension set-points T_k, found by continuation from the
start equilibrium (the unique stable solution of Eq. 9 for T_0,
:func:`cdprlib.acquisition.start_equilibrium`), with sigma^0 and l^0 taken at p_0,comp. By
default the set-points are the log's own. With an assumed start tension ``guess_T0`` the
set-points are rebuilt by the schedule of Sec. 4 from ``guess_T0`` to the log's largest
set-point of each actuator, which is how Sec. 5.1 builds its perturbed guess
(T0,pert = [46.6, 23.9, 32.6] N; see the errata about the printed 46.9).

Solvers (``method=``)
---------------------
* ``"schur"`` (default): a damped Gauss-Newton iteration written for the arrow
  structure. The damped normal equations (J^T J + mu D) dX = -J^T G split into lam
  independent 6 x 6 pose blocks V_k, a 2n x 2n shared block U and the couplings W_k. The
  poses are eliminated block by block (one batched numpy solve), the 2n x 2n Schur
  complement S = U - sum_k W_k V_k^{-1} W_k^T is solved for the shared step, and the pose
  steps follow by back-substitution: O(lam) work per iteration, as in bundle adjustment
  [TMHF00]. D is Marquardt's diagonal of J^T J (running maximum, as in MINPACK); mu stays
  tiny unless a step fails, and each step is searched along (Armijo backtracking). The
  residual and the Jacobian share one kinematics evaluation per accepted point, and the
  per-pose blocks come from a fused form of Eqs. (23)-(28) (:func:`_fused_pose_block`,
  tested against the core functions). Termination mirrors scipy's
  ``ftol``/``xtol``/``gtol``.
* ``"scipy"``: :func:`scipy.optimize.least_squares` (``method="trf"``), the reference the
  fast path is tested against. The analytic Jacobian is passed as a sparse matrix and the
  trust-region subproblems are solved by LSMR (to 1e-12, without trf's extra
  regularization: with scipy's defaults the steps were too inexact to terminate on noisy
  logs); dense finite differences use the exact (SVD) subproblem solver.

Both paths are kept on purpose: the scipy path is short and obviously right, the Schur
path is fast; the tests check that they reach the same solution.

Jacobians (``jacobian=``)
-------------------------
* ``"analytic"``: Eq. (22) assembled from the per-pose blocks of Eqs. (23)-(28);
* ``"fd"``: dense forward differences, one residual evaluation per unknown (6 lam + 2n
  per Jacobian), knowing nothing of the structure: the comparison of Sec. 5.1;
* ``"fd-sparse"``: forward differences that use the known structure: the pose
  coordinates of all poses are perturbed together (one residual evaluation per pose
  coordinate, since G_k depends on p_k only), the 2n shared unknowns one at a time: 6 + 2n
  evaluations per Jacobian, of which the 2n reuse the kinematics of the unperturbed poses
  (only sigma^0, l^0 move) on the Schur path. The scipy path passes the pattern as
  ``jac_sparsity=`` and lets scipy group the columns (the same 6 + 2n groups).

``nfev`` counts the solver's residual evaluations and ``njev`` its Jacobian evaluations;
as in scipy's ``trf``, the residual evaluations made for finite differences are not in
``nfev``.

The start pose (Eq. 15)
-----------------------
With sigma^0 and l^0 found, p0 solves the 6 + n equations of Eq. (15) in the least-squares
sense. It is solved by the same damped Gauss-Newton iteration with the same model and the
same tolerances as the NLLS (no shared unknowns), started from the solved pose p_k whose
measured increments are the smallest (in a Sec. 4 log the sets that close a ramp are back
at T0, i.e. at p0), then, if that fails, from p_0,comp. The tests check the result against
:func:`cdprlib.fgs.solve_fgs` started from p_0,comp.

Weights
-------
Unweighted by default, as in the paper (the residual mixes rad, m and N). ``weights=``
multiplies the residual rows: an array broadcastable to (lam, 6 + n) (rows ordered
sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}), e.g. inverse standard deviations of the
measurements.

The measurement log (data/logs/README.md)
-----------------------------------------
A log is a UTF-8 CSV file with the header ``k,T_1..T_n,dl_1..dl_n,dsigma_1..dsigma_n``:

=========== ====== =================================================================
column      unit   meaning
=========== ====== =================================================================
k                  index of the measurement set: 0 = the start, 1..lam = the sets
T_i         N      tension set-point of cable i (row 0: the start tension T0)
dl_i        m      measured increment of the length of cable i from the start (Eq. 17)
dsigma_i    rad    measured increment of swivel angle i from the start, unwrapped (Eq. 16)
=========== ====== =================================================================

Row k = 0 has zero increments. Every k in 0..lam appears once; lam >= 3. Other columns
are ignored with a notice. A file that breaks a rule (not CSV text, a missing or
repeated column, a non-numeric, NaN or infinite value, a missing or repeated k, a number
of cables that differs from the robot's, lam < 3) is rejected with a message naming the
line and the column (``cdpr`` exits with status 2). ``cdpr simulate --truth`` writes the
truth of a simulated log as JSON:
``{"p0": [6], "sigma0": [n], "l0": [n], "poses": [[6], ...]}`` (poses p_1..p_lam).
Details: :mod:`cdprlib.logs`.

References
----------
.. [IMC19] E. Idà, J.-P. Merlet, M. Carricato, "Automatic self-calibration of suspended
   under-actuated cable-driven parallel robot using incremental measurements",
   CableCon 2019, Mechanisms and Machine Science 74, Springer, 2019. Secs. 3-5.
.. [TMHF00] B. Triggs, P. McLauchlan, R. Hartley, A. Fitzgibbon, "Bundle adjustment - a
   modern synthesis", Vision Algorithms: Theory and Practice, 2000 (the Schur complement
   of arrow-structured normal equations).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.sparse

from .acquisition import AcquisitionError, follow_equilibria, start_equilibrium, tension_schedule
from .fgs import fgs_jacobian, wrap_angle
from .kinematics import inverse_kinematics
from .logs import MIN_LAMBDA, LogError, MeasurementLog, read_log
from .rotation import cross
from .statics import (
    _check_split,
    complement,
    external_wrench,
    geometric_jacobian,
)

__all__ = [
    "JACOBIANS",
    "METHODS",
    "CalibrationGuess",
    "CalibrationProblem",
    "CalibrationResult",
    "initial_guess",
    "calibrate",
    "schur_least_squares",
    "pose_block_reference",
]

JACOBIANS = ("analytic", "fd", "fd-sparse")
METHODS = ("schur", "scipy")

_EPS = np.finfo(float).eps


# --------------------------------------------------------------------------- guess

@dataclass(frozen=True)
class CalibrationGuess:
    """The initial guess of Eq. (29).

    Attributes
    ----------
    T : (lam + 1, n) set-points the guess was computed for, N (row 0: the start tension).
    poses : (lam + 1, 6) equilibria p_k,comp; row 0 is p_0,comp.
    sigma0, l0 : (n,) swivel angles (rad, in (-pi, pi]) and cable lengths (m) at p_0,comp.
    margin : (lam + 1,) stability margins of the guess equilibria.
    """

    T: np.ndarray
    poses: np.ndarray
    sigma0: np.ndarray
    l0: np.ndarray
    margin: np.ndarray

    @property
    def p0(self) -> np.ndarray:
        """(6,) p_0,comp."""
        return self.poses[0]

    @property
    def x(self) -> np.ndarray:
        """(2n + 6 lam,) X_guess = [sigma0_comp; l0_comp; p_1,comp; ...; p_lam,comp] (Eq. 29)."""
        return np.concatenate([self.sigma0, self.l0, self.poses[1:].ravel()])


def initial_guess(robot, log: MeasurementLog, guess_T0=None, start_pose=None, starts: int = 400, seed: int = 0) -> CalibrationGuess:
    """The initial guess of Eq. (29) for ``log``.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    guess_T0 : (n,) optional assumed start tension, N. Without it the set-points are the
        log's own; with it they are rebuilt by :func:`cdprlib.acquisition.tension_schedule`
        from ``guess_T0`` up to ``log.Tm`` with the log's lam (which must then be a multiple
        of 2n), as in Sec. 5.1.
    start_pose : (6,) optional; picks the start equilibrium when the start tension has
        several stable ones.
    starts, seed : the multi-start for the start equilibrium.

    Raises
    ------
    ValueError; AcquisitionError naming k when no unique stable start exists or the
    continuation loses an equilibrium or meets an unstable one.
    """
    _check_log(robot, log)
    if guess_T0 is None:
        T = np.array(log.T)
    else:
        try:
            T = tension_schedule(guess_T0, log.Tm, log.lam)
        except ValueError as exc:
            raise ValueError(f"initial guess (Eq. 29) from guess_T0: {exc}") from None
        if T.shape[1] != robot.n:
            raise ValueError(f"guess_T0 has {T.shape[1]} values, the robot has {robot.n} cables")
    try:
        p0 = start_equilibrium(robot, T[0], start_pose=start_pose, starts=starts, seed=seed)
        poses, margin = follow_equilibria(robot, T, p0, what="guess set-point")
    except AcquisitionError as exc:
        raise AcquisitionError(f"initial guess (Eq. 29): {exc}", k=exc.k) from None
    kin = inverse_kinematics(robot, poses[0])
    return CalibrationGuess(T=T, poses=poses, sigma0=kin.sigma.copy(), l0=kin.l.copy(), margin=margin)


def _check_log(robot, log) -> None:
    if not isinstance(log, MeasurementLog):
        raise TypeError(f"log must be a MeasurementLog (see cdprlib.logs.read_log), got {type(log).__name__}")
    if log.n != robot.n:
        raise LogError(f"the log has n = {log.n} cables, the robot {robot.name!r} has {robot.n}", source=log.source)
    if log.lam < MIN_LAMBDA:  # MeasurementLog already enforces it; kept for clarity
        raise LogError(f"lam = {log.lam} < {MIN_LAMBDA}: Eq. (21) is underdetermined", source=log.source)


# ---------------------------------------------------------------- fused kernel

@dataclass
class _PoseState:
    """What the residual computes at the lam poses and the Jacobian reuses.

    kin : Kinematics (lam, ...); J : (lam, n, 6) Eq. (9); Jinv : (lam, n, n) J_a^{-T};
    T : (lam, n) Eq. (12), N; F3 : (lam, 6 - n) Eq. (13).
    """

    kin: object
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


def _fused_pose_block(robot, st: _PoseState, ac, uc) -> np.ndarray:
    r"""[d sigma/dp; d l/dp; dF3/dp] at every pose, shape (lam, 6 + n, 6): Eqs. (23)-(28), fused.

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
    # - dW/dp (Eq. 25): only the mx, my rows, angle columns: -m g e_z x (p'_G x h_c)
    mg = robot.mass * robot.gravity
    g = kin.g_rel
    bot[:, 0, 3:] -= mg * (g[:, 2, None] * H[:, 0, :] - g[:, 0, None] * H[:, 2, :])
    bot[:, 1, 3:] += mg * (g[:, 1, None] * H[:, 2, :] - g[:, 2, None] * H[:, 1, :])
    K = np.concatenate([top, bot], axis=1)  # (lam, 6, 6)
    dF3 = K[:, uc, :] - np.swapaxes(st.J[..., uc], -1, -2) @ (st.Jinv @ K[:, ac, :])  # Eq. (28)
    return np.concatenate([dsig, dl, dF3], axis=1)


def pose_block_reference(robot, P, split=None) -> np.ndarray:
    """The per-pose block of Eq. (22) from the core functions (:func:`cdprlib.fgs.fgs_jacobian`), (lam, 6 + n, 6).

    The slow, obviously-right path the fused kernel is tested against.
    """
    return fgs_jacobian(robot, inverse_kinematics(robot, P), split)


# ------------------------------------------------------------------------- problem

class CalibrationProblem:
    """G(X) of Eq. (20) for one log, with its Jacobian (22), batched over the lam poses.

    X = [sigma0 (n); l0 (n); p_1 (6); ...; p_lam (6)], size 2n + 6 lam. The residual is
    ordered pose by pose: rows k (6 + n) = [sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}] of
    set k (rad, m, N or N m), times ``weights``.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    split : the J_a wrench coordinates of Eq. (13) (default :func:`cdprlib.statics.default_split`).
    weights : optional, broadcastable to (lam, 6 + n), finite and >= 0.
    """

    def __init__(self, robot, log: MeasurementLog, split=None, weights=None) -> None:
        _check_log(robot, log)
        self.robot = robot
        self.split = _check_split(robot, split)
        self.ac = list(self.split)
        self.uc = list(complement(self.split))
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
        # the shared block of Eq. (22): -I for the sigma and l rows of every set, (lam, m, 2n)
        A = np.zeros((lam, self.m, 2 * n))
        A[:, np.arange(2 * n), np.arange(2 * n)] = -1.0
        if self.w is not None:
            A *= self.w[..., None]
        self.A = A
        self._build_pattern()

    # ---- X <-> (s, P)
    def split_x(self, x):
        """x (2n + 6 lam,) -> (s (2n,) = [sigma0; l0], P (lam, 6)), views."""
        x = np.asarray(x, dtype=float)
        return x[: 2 * self.n], x[2 * self.n:].reshape(self.lam, 6)

    def join_x(self, s, P) -> np.ndarray:
        return np.concatenate([np.asarray(s, float).ravel(), np.asarray(P, float).ravel()])

    # ---- model
    def _state(self, P):
        """Kinematics and statics at the poses P (lam, 6), kept for the Jacobian; None if undefined."""
        kin = inverse_kinematics(self.robot, P, check=False)
        if not kin.valid.all():
            return None
        J = geometric_jacobian(kin)  # (lam, n, 6), rows [t^T, (a' x t)^T] (Eq. 9)
        W = external_wrench(self.robot, kin)  # (lam, 6)
        Jinv = _inv_small(np.swapaxes(J[..., self.ac], -1, -2))  # J_a^{-T}
        if Jinv is None:
            return None
        T = np.einsum("kij,kj->ki", Jinv, W[:, self.ac])  # Eq. (12)
        F3 = np.einsum("kni,kn->ki", J[..., self.uc], T) - W[:, self.uc]  # Eq. (13)
        return _PoseState(kin=kin, J=J, Jinv=Jinv, T=T, F3=F3)

    def _pose_block(self, st) -> np.ndarray:
        """The per-pose block (lam, 6 + n, 6) of Eq. (22), fused (see :func:`_fused_pose_block`)."""
        return _fused_pose_block(self.robot, st, self.ac, self.uc)

    def pose_terms(self, P, jac: bool = False):
        """sigma(p_k), l(p_k), F3(p_k) for P (lam, 6) and, with ``jac``, their derivatives.

        Returns None where the model is not defined at some pose (a cable cannot be
        modelled, or J_a is singular). Otherwise (sigma (lam, n), l (lam, n), F3 (lam, 6-n))
        and, with ``jac``, the per-pose block (lam, 6 + n, 6) = [d sigma/dp (Eq. 23);
        d l/dp (Eq. 23); dF3/dp (Eq. 28)].
        """
        st = self._state(P)
        if st is None:
            return None
        if not jac:
            return st.kin.sigma, st.kin.l, st.F3
        return st.kin.sigma, st.kin.l, st.F3, self._pose_block(st)

    def _residual_state(self, s, P):
        """(r (lam, 6 + n) weighted, state) at (s, P), or None where the model is not defined."""
        st = self._state(P)
        if st is None:
            return None
        r = self._residual_from(s, st)
        return None if r is None else (r, st)

    def _residual_from(self, s, st):
        """The weighted residual (lam, 6 + n) for the shared unknowns s and the pose terms of ``st``."""
        n = self.n
        r = np.empty((self.lam, self.m))
        r[:, :n] = wrap_angle(st.kin.sigma - s[:n] - self.dsigma)
        r[:, n:2 * n] = st.kin.l - s[n:] - self.dl
        r[:, 2 * n:] = st.F3
        if not np.isfinite(r).all():
            return None
        if self.w is not None:
            r *= self.w
        return r

    def residual_blocks(self, s, P, jac: bool = False):
        """The residual r (lam, 6 + n) of Eq. (20) and, with ``jac``, the pose blocks B (lam, 6 + n, 6).

        None where the model is not defined.
        """
        out = self._residual_state(s, P)
        if out is None:
            return None
        r, st = out
        if not jac:
            return r
        B = self._pose_block(st)
        if self.w is not None:
            B = B * self.w[..., None]
        return r, B

    def residual(self, x) -> np.ndarray:
        """G(X) flat, shape (lam (6 + n),); NaN where the model is not defined (scipy shrinks the step)."""
        s, P = self.split_x(x)
        r = self.residual_blocks(s, P)
        if r is None:
            return np.full(self.rows, np.nan)
        return r.ravel()

    # ---- Jacobians
    def analytic_blocks(self, s, P, r=None, state=None):
        """(A (lam, m, 2n), B (lam, m, 6)) of Eq. (22) at (s, P); None if undefined.

        ``state`` (from the residual evaluation at the same point) avoids recomputing the
        kinematics.
        """
        if state is None:
            out = self._residual_state(s, P)
            if out is None:
                return None
            state = out[1]
        B = self._pose_block(state)
        if self.w is not None:
            B = B * self.w[..., None]
        return self.A, B

    def fd_sparse_blocks(self, s, P, r, state=None):
        """(A, B) by forward differences that use the sparsity: 6 + 2n residual evaluations.

        All poses are perturbed in the same coordinate at once (G_k depends on p_k only):
        6 evaluations. The 2n shared unknowns are perturbed one at a time; the poses do not
        move then, so these evaluations reuse the kinematics of ``state`` (the residual at
        (s + h e_i, P) is recomputed from the cached sigma(p_k), l(p_k), F3(p_k)). Steps as
        scipy's 2-point rule: h = sqrt(eps) max(1, |x|) with the sign of x; backward if the
        forward point is outside the model's domain.
        """
        B = np.empty((self.lam, self.m, 6))
        for c in range(6):
            col = P[:, c]
            h = math.sqrt(_EPS) * np.where(col >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(col))
            for sgn in (1.0, -1.0):
                Pp = P.copy()
                Pp[:, c] = col + sgn * h
                hh = Pp[:, c] - col
                rp = self.residual_blocks(s, Pp)
                if rp is not None:
                    break
            else:
                return None
            B[:, :, c] = (rp - r) / hh[:, None]
        if state is None:
            out = self._residual_state(s, P)
            if out is None:
                return None
            state = out[1]
        A = np.empty((self.lam, self.m, 2 * self.n))
        for i in range(2 * self.n):
            h = math.sqrt(_EPS) * (1.0 if s[i] >= 0 else -1.0) * max(1.0, abs(s[i]))
            sp = s.copy()
            sp[i] = s[i] + h
            hh = sp[i] - s[i]
            rp = self._residual_from(sp, state)
            if rp is None:
                return None
            A[:, :, i] = (rp - r) / hh
        return A, B

    def fd_dense(self, x, f0=None) -> np.ndarray | None:
        """Dense forward-difference Jacobian (lam (6 + n), 2n + 6 lam): one residual per unknown."""
        x = np.asarray(x, dtype=float)
        f0 = self.residual(x) if f0 is None else f0
        D = np.empty((self.rows, self.size))
        for j in range(self.size):
            h = math.sqrt(_EPS) * (1.0 if x[j] >= 0 else -1.0) * max(1.0, abs(x[j]))
            xp = x.copy()
            xp[j] = x[j] + h
            fp = self.residual(xp)
            if not np.isfinite(fp).all():
                xp[j] = x[j] - h
                fp = self.residual(xp)
                if not np.isfinite(fp).all():
                    return None
            D[:, j] = (fp - f0) / (xp[j] - x[j])
        return D

    def fd_dense_blocks(self, s, P, r, state=None):
        """(A, B) taken out of the dense forward-difference Jacobian (``fd_dense``)."""
        D = self.fd_dense(self.join_x(s, P), r.ravel())
        if D is None:
            return None
        lam, m, n2 = self.lam, self.m, 2 * self.n
        A = D[:, :n2].reshape(lam, m, n2)
        k = np.arange(lam)
        B = D[:, n2:].reshape(lam, m, lam, 6)[k, :, k, :]
        return A, B

    def _build_pattern(self) -> None:
        """CSR index arrays of Eq. (22): per set, 2n rows with 7 entries, 6 - n rows with 6."""
        n, lam, m = self.n, self.lam, self.m
        n2 = 2 * n
        k = np.arange(lam)
        pose_cols = n2 + 6 * k[:, None] + np.arange(6)  # (lam, 6)
        top = np.concatenate(
            [np.broadcast_to(np.arange(n2)[None, :, None], (lam, n2, 1)),
             np.broadcast_to(pose_cols[:, None, :], (lam, n2, 6))], axis=2)  # (lam, 2n, 7)
        bot = np.broadcast_to(pose_cols[:, None, :], (lam, 6 - n, 6))
        self._indices = np.concatenate([top.reshape(lam, -1), bot.reshape(lam, -1)], axis=1).ravel().astype(np.int32)
        per_row = np.array([7] * n2 + [6] * (6 - n))
        self._indptr = np.concatenate([[0], np.cumsum(np.tile(per_row, lam))]).astype(np.int32)
        self._diag = (slice(None), np.arange(n2), np.arange(n2))

    def assemble(self, A, B) -> scipy.sparse.csr_matrix:
        """Eq. (22) as a CSR matrix (lam (6 + n), 2n + 6 lam) from the blocks A (lam, m, 2n), B (lam, m, 6).

        Only the structural nonzeros are stored: in A the diagonal entries of the sigma and
        l rows (the other entries of A are zero by construction, and exactly zero in the
        finite-difference estimates too).
        """
        n2, lam = 2 * self.n, self.lam
        a = A[self._diag]  # (lam, 2n)
        top = np.concatenate([a[..., None], B[:, :n2, :]], axis=2)  # (lam, 2n, 7)
        data = np.concatenate([top.reshape(lam, -1), B[:, n2:, :].reshape(lam, -1)], axis=1).ravel()
        return scipy.sparse.csr_matrix((data, self._indices, self._indptr), shape=(self.rows, self.size))

    def jacobian(self, x) -> scipy.sparse.csr_matrix:
        """The analytic Jacobian (22) at x as CSR."""
        s, P = self.split_x(x)
        out = self.analytic_blocks(s, P)
        if out is None:
            raise ValueError("the Jacobian is not defined at this point (a cable cannot be modelled)")
        return self.assemble(*out)

    def sparsity(self) -> scipy.sparse.csr_matrix:
        """The sparsity pattern of Eq. (22) (ones), for ``jac_sparsity=``."""
        return scipy.sparse.csr_matrix(
            (np.ones(self._indices.size), self._indices, self._indptr), shape=(self.rows, self.size))


# -------------------------------------------------------------------------- result

@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`. SI units, rad.

    When ``success`` is False the numbers are the last iterate, *not* an answer, and
    ``message`` says why; :meth:`to_json` then gives null for them.

    Attributes
    ----------
    sigma0 : (n,) start swivel angles, rad, wrapped to (-pi, pi].
    l0 : (n,) start cable lengths, m.
    p0 : (6,) start pose from sigma0, l0 by Eq. (15).
    poses : (lam, 6) p_1..p_lam.
    cost : 0.5 |G(X)|^2 at the solution (weighted if weights were given).
    nfev, njev : residual and Jacobian evaluations of the NLLS solver.
    time_s : wall time of the NLLS solve (Eq. 21) and the start-pose solve (Eq. 15), s;
        the guess and the reading of the log are not included.
    success : bool; message : str.
    jac : CSR (lam (6 + n), 2n + 6 lam), the Jacobian (22) at the solution (the kind asked for).
    x : (2n + 6 lam,) the solution X; residual : (lam, 6 + n) G at it.
    status : solver status (> 0 converged: 1 gtol, 2 ftol, 3 xtol; 0 iteration limit; < 0 failure).
    iterations : accepted + rejected steps (schur) or nfev (scipy).
    method, jacobian : what was used. guess : the :class:`CalibrationGuess`.
    p0_residual : |F| of Eq. (15) at p0. timings : {"nlls_s", "start_pose_s"}.
    """

    sigma0: np.ndarray
    l0: np.ndarray
    p0: np.ndarray
    poses: np.ndarray
    cost: float
    nfev: int
    njev: int
    time_s: float
    success: bool
    message: str
    jac: scipy.sparse.csr_matrix
    x: np.ndarray
    residual: np.ndarray
    status: int
    iterations: int
    method: str
    jacobian: str
    guess: CalibrationGuess
    p0_residual: float
    timings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """``{"sigma0", "l0", "p0", "poses", "cost", "nfev", "njev", "time_s", "success", "message"}``;
        the four answers are null when ``success`` is False."""
        ok = bool(self.success)

        def ans(a):
            return np.asarray(a).tolist() if ok else None

        cost = float(self.cost)
        return {
            "sigma0": ans(self.sigma0), "l0": ans(self.l0), "p0": ans(self.p0), "poses": ans(self.poses),
            "cost": cost if math.isfinite(cost) else None,
            "nfev": int(self.nfev), "njev": int(self.njev), "time_s": float(self.time_s),
            "success": ok, "message": str(self.message),
        }


# ------------------------------------------------------------ the Schur solver

@dataclass
class _SolveOut:
    s: np.ndarray
    P: np.ndarray
    r: np.ndarray | None
    A: np.ndarray | None
    B: np.ndarray | None
    cost: float
    nfev: int
    njev: int
    iterations: int
    status: int
    message: str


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
) -> _SolveOut:
    """Damped Gauss-Newton with a line search for arrow-structured least squares (Eq. 22).

    Parameters
    ----------
    residual(s, P) -> (r (lam, m), state) or None where the model is undefined.
    blocks(s, P, r, state) -> (A (lam, m, ns), B (lam, m, 6)) or None: the Jacobian
        blocks, A for the ns shared unknowns s, B for each set's own unknowns P[k].
    s : (ns,), P : (lam, 6) the starting point.
    ftol, xtol, gtol : as in scipy's least_squares: stop when a full step lowers the cost
        by less than ftol times itself, when the step is shorter than xtol (xtol + |X|),
        or when max |J^T G| < gtol.
    max_nfev : residual evaluations allowed (default 100 (ns + 6 lam), scipy's default).
    mu_min : the damping that is always present, relative to diag(J^T J).
    armijo, max_backtracks : sufficient-decrease constant and halvings of the line search.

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
        return _SolveOut(s, P, None, None, None, math.inf, 1, 0, 0, -2,
                         "the initial guess is outside the region where the model is defined")
    r, state = out
    nfev, njev = 1, 1
    AB = blocks(s, P, r, state)
    F = 0.5 * float(np.einsum("km,km->", r, r))
    if AB is None:
        return _SolveOut(s, P, r, None, None, F, nfev, 0, 0, -2, "the Jacobian is not defined at the initial guess")
    A, B = AB

    def normal(A, B, r):
        U = np.einsum("kmi,kmj->ij", A, A)
        Wt = np.swapaxes(B, 1, 2) @ A  # W_k^T = B_k^T A_k, (lam, 6, ns)
        V = np.swapaxes(B, 1, 2) @ B  # (lam, 6, 6)
        gs = np.einsum("kmi,km->i", A, r)
        gp = np.einsum("kmi,km->ki", B, r)
        return U, Wt, V, gs, gp

    U, Wt, V, gs, gp = normal(A, B, r)
    Ds = np.diag(U).copy()
    Dp = np.einsum("kii->ki", V).copy()
    mu = mu_min
    status, message, iters = 0, "", 0
    eye6 = np.eye(6)
    while True:
        gnorm = max(float(np.abs(gs).max(initial=0.0)), float(np.abs(gp).max(initial=0.0)))
        if gnorm < gtol:
            status, message = 1, f"`gtol` termination condition is satisfied (max |J^T G| = {gnorm:.2e})"
            break
        if F == 0.0:
            status, message = 1, "the residual is exactly zero"
            break
        if nfev >= max_nfev:
            status, message = 0, f"the maximum number of residual evaluations ({max_nfev}) was reached"
            break
        iters += 1
        floor = 1e-12 * max(float(Ds.max(initial=0.0)), float(Dp.max(initial=0.0)), 1e-300)
        ds_ = np.maximum(Ds, floor)
        dp_ = np.maximum(Dp, floor)
        try:
            sol = np.linalg.solve(V + mu * (dp_[:, :, None] * eye6), np.concatenate([Wt, gp[:, :, None]], axis=2))
            Y, z = sol[..., :ns], sol[..., ns]
            S = U + np.diag(mu * ds_) - np.einsum("kji,kjl->il", Wt, Y)
            dsh = np.linalg.solve(S, -gs + np.einsum("kji,kj->i", Wt, z))
        except np.linalg.LinAlgError:
            dsh = None
        if dsh is not None:
            dph = -z - np.einsum("kij,j->ki", Y, dsh)
            slope = float(gs @ dsh) + float(np.einsum("ki,ki->", gp, dph))  # g^T dX < 0
            step_norm = math.sqrt(float(dsh @ dsh) + float(np.einsum("ki,ki->", dph, dph)))
            x_norm = math.sqrt(float(s @ s) + float(np.einsum("ki,ki->", P, P)))
        accepted = False
        if dsh is not None and slope < 0 and math.isfinite(slope):
            t = 1.0
            for _ in range(max_backtracks + 1):
                trial = residual(s + t * dsh, P + t * dph)
                nfev += 1
                if trial is not None:
                    F_new = 0.5 * float(np.einsum("km,km->", trial[0], trial[0]))
                    if F_new <= F + armijo * t * slope:
                        AB = blocks(s + t * dsh, P + t * dph, *trial)
                        if AB is not None:
                            accepted = True
                            break
                if nfev >= max_nfev:
                    break
                t *= 0.5
        elif dsh is not None and step_norm < xtol * (xtol + x_norm):
            status, message = 3, "`xtol` termination condition is satisfied (no descent left)"
            break
        if not accepted:
            if dsh is not None and step_norm < xtol * (xtol + x_norm):
                status, message = 3, "`xtol` termination condition is satisfied (no smaller cost nearby)"
                break
            mu = max(10.0 * mu, 1e-6)
            if mu > 1e12:
                status, message = -1, "the iteration stalled: no step lowers the cost, even heavily damped"
                break
            continue
        F_old = F
        s, P = s + t * dsh, P + t * dph
        r, state = trial
        F = F_new
        A, B = AB
        njev += 1
        U, Wt, V, gs, gp = normal(A, B, r)
        np.maximum(Ds, np.diag(U), out=Ds)
        np.maximum(Dp, np.einsum("kii->ki", V), out=Dp)
        if t == 1.0:
            mu = max(mu / 10.0, mu_min)
            if F_old - F < ftol * F_old:
                status, message = 2, "`ftol` termination condition is satisfied"
                break
        if step_norm < xtol * (xtol + x_norm):
            status, message = 3, "`xtol` termination condition is satisfied"
            break
    return _SolveOut(s, P, r, A, B, F, nfev, njev, iters, status, message)


def _start_pose(problem: CalibrationProblem, sigma0, l0, P, p0_comp, ftol, xtol, gtol):
    """Eq. (15) for the start pose from sigma0 and l0: (pose (6,), |F|, success, message).

    Solved with the same damped Gauss-Newton iteration (:func:`schur_least_squares`, with
    no shared unknowns) and the same fused model as the NLLS, unweighted. Why not
    :func:`cdprlib.fgs.solve_fgs`: its one tolerance serves both as a residual and as a
    gradient threshold, and with inconsistent (noisy) sigma0, l0 it was seen to stop
    without converging; here the termination is the NLLS's ftol / xtol / gtol. The tests
    check that both give the same pose.

    The first start is the solved pose p_k whose measured increments are the smallest
    (in a log of Sec. 4 the sets that close a ramp are back at T0, i.e. at p0 itself), so
    a step or two suffice; if that fails, the guess start pose p_0,comp (tens of
    centimetres away in Sec. 5.1) is the second start.
    """
    A0 = np.zeros((1, problem.m, 0))

    def residual(_s, Q):
        st = problem._state(Q)
        if st is None:
            return None
        r = np.concatenate([wrap_angle(st.kin.sigma - sigma0), st.kin.l - l0, st.F3], axis=1)
        return (r, st) if np.isfinite(r).all() else None

    def blocks(_s, Q, r, st):
        return A0, problem._pose_block(st)

    size = np.einsum("ki,ki->k", problem.dl, problem.dl) + np.einsum("ki,ki->k", problem.dsigma, problem.dsigma)
    near = P[int(np.argmin(size))]
    out = None
    for start in (near, p0_comp):
        out = schur_least_squares(residual, blocks, np.zeros(0), np.asarray(start, float)[None], ftol=ftol,
                                  xtol=xtol, gtol=gtol, max_nfev=200)
        if out.status > 0:
            break
    res = math.sqrt(2.0 * out.cost) if math.isfinite(out.cost) else math.nan
    return out.P[0], res, out.status > 0, out.message


# -------------------------------------------------------------------- calibrate

def calibrate(
    robot,
    log,
    *,
    guess_T0=None,
    start_pose=None,
    guess: CalibrationGuess | None = None,
    jacobian: str = "analytic",
    method: str = "schur",
    weights=None,
    split=None,
    ftol: float = 1e-12,
    xtol: float = 1e-12,
    gtol: float = 1e-12,
    max_nfev: int | None = None,
    starts: int = 400,
    seed: int = 0,
) -> CalibrationResult:
    """Calibrate the start pose from a measurement log (Secs. 3-4 of [IMC19]).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog, or a path to a log file (read with :func:`cdprlib.logs.read_log`).
    guess_T0 : (n,) optional assumed start tension for the guess (see :func:`initial_guess`).
    start_pose : (6,) optional, picks the start equilibrium of the guess when ambiguous.
    guess : a precomputed :class:`CalibrationGuess` (then guess_T0 / start_pose are unused).
    jacobian : "analytic" (default), "fd" (dense finite differences) or "fd-sparse".
    method : "schur" (default, the arrow-structured damped Gauss-Newton) or "scipy"
        (least_squares, trf): the same problem, the same tolerances.
    weights : optional row weights, broadcastable to (lam, 6 + n); default unweighted. They
        weight Eq. (21) only; the start pose (Eq. 15) is solved unweighted.
    split : J_a columns of Eq. (13); default per robot.
    ftol, xtol, gtol, max_nfev : termination, as in scipy's least_squares (the tolerances
        are tighter than scipy's defaults so that ideal data reach a numerical zero).
    starts, seed : multi-start for the guess's start equilibrium.

    Returns
    -------
    CalibrationResult. ``success`` is False (with the reason in ``message``) when the NLLS
    solver hit its evaluation limit or stalled, or when Eq. (15) for the start pose did not
    converge; such a result is not an answer.

    Raises
    ------
    ValueError for bad arguments or logs (LogError), AcquisitionError naming k when the
    guess cannot be built.
    """
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    for name, v in (("ftol", ftol), ("xtol", xtol), ("gtol", gtol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= _EPS):
            raise ValueError(f"{name} must be a finite number >= machine epsilon, got {v!r}")
    if isinstance(log, (str, os.PathLike)):
        log = read_log(log, robot=robot)
    problem = CalibrationProblem(robot, log, split=split, weights=weights)
    if guess is None:
        guess = initial_guess(robot, log, guess_T0=guess_T0, start_pose=start_pose, starts=starts, seed=seed)
    elif guess.poses.shape != (log.lam + 1, 6):
        raise ValueError(f"guess has {guess.poses.shape[0] - 1} poses, the log has lam = {log.lam}")
    x0 = guess.x

    if method == "scipy" and not np.isfinite(problem.residual(x0)).all():
        raise ValueError("the initial guess is outside the region where the model is defined")

    t0 = time.perf_counter()
    if method == "schur":
        blocks = {"analytic": problem.analytic_blocks, "fd-sparse": problem.fd_sparse_blocks,
                  "fd": problem.fd_dense_blocks}[jacobian]
        s0, P0 = problem.split_x(x0)
        out = schur_least_squares(problem._residual_state, blocks, s0, P0, ftol=ftol, xtol=xtol, gtol=gtol,
                                  max_nfev=max_nfev)
        x = problem.join_x(out.s, out.P)
        r = out.r
        jac = problem.assemble(out.A, out.B) if out.A is not None else None
        cost, nfev, njev, status, message, iters = out.cost, out.nfev, out.njev, out.status, out.message, out.iterations
    else:
        kw = dict(method="trf", ftol=ftol, xtol=xtol, gtol=gtol, max_nfev=max_nfev)
        # LSMR solved to 1e-12 and without trf's extra regularization: with scipy's
        # defaults (1e-6) the steps are too inexact to meet these tolerances on noisy logs.
        lsmr = dict(tr_solver="lsmr", tr_options={"regularize": False, "atol": 1e-12, "btol": 1e-12})
        if jacobian == "analytic":
            kw.update(jac=problem.jacobian, **lsmr)
        elif jacobian == "fd-sparse":
            kw.update(jac="2-point", jac_sparsity=problem.sparsity(), **lsmr)
        else:
            kw.update(jac="2-point", tr_solver="exact")
        res = scipy.optimize.least_squares(problem.residual, x0, **kw)
        x, cost, status, message = res.x, float(res.cost), int(res.status), str(res.message)
        nfev, njev = int(res.nfev), int(res.njev) if res.njev is not None else 0
        iters = nfev
        r = res.fun.reshape(problem.lam, problem.m)
        jac = scipy.sparse.csr_matrix(res.jac)
    t1 = time.perf_counter()

    success = status > 0
    s, P = problem.split_x(x)
    n = robot.n
    sigma0 = wrap_angle(s[:n])
    l0 = np.array(s[n:])
    p0 = np.full(6, np.nan)
    p0_res = math.nan
    if success:
        p0, p0_res, ok, msg = _start_pose(problem, sigma0, l0, P, guess.p0, ftol, xtol, gtol)
        if not ok:
            success = False
            message = f"{message}; but the start pose from sigma0, l0 (Eq. 15) did not converge: {msg}"
        else:
            message = f"{message} (start pose by Eq. (15): |F| = {p0_res:.2e})"
    else:
        message = f"the least-squares solve (Eq. 21) did not converge: {message}"
    t2 = time.perf_counter()
    if r is None:
        r = np.full((problem.lam, problem.m), np.nan)
    return CalibrationResult(
        sigma0=sigma0, l0=l0, p0=p0, poses=np.array(P), cost=float(cost), nfev=int(nfev), njev=int(njev),
        time_s=t2 - t0, success=bool(success), message=message, jac=jac, x=x, residual=np.array(r),
        status=int(status), iterations=int(iters), method=method, jacobian=jacobian, guess=guess,
        p0_residual=p0_res, timings={"nlls_s": t1 - t0, "start_pose_s": t2 - t1},
    )

r"""The model at the poses of the calibration: what every measurement block reads and differentiates.

At the poses p_k of the sets (any number N of them, flat), :func:`evaluate` computes once
what the blocks of the residual need: the kinematics of Eqs. (1)-(8), the geometric
Jacobian J of Eq. (9), the tensions of Eq. (12) and the static residual F3 of Eq. (13)
(:class:`PoseState`). The Jacobian of the residual (Eq. 22) is built from *rates*
(:class:`Rates`): the derivatives, with respect to some q variables, of the few primitive
quantities the blocks depend on,

* d sigma / dq and d l / dq (N, n, q), the swivel angles and cable lengths;
* K = d(J^T T - W)/dq at fixed tensions (N, 6, q), the wrench (Eq. 25 contracted with the
  tensions), and from it d T / dq = -J_a^{-T} K_a, by differentiating J_a^T T = W_a;
* omega (N, 3, q), the platform's angular velocity per unit of each variable (for the
  accelerometer; None where the variables do not turn the platform), and deps, the rates
  of the pose's angles themselves (for the inclinometer).

Each block turns rates into its rows of the Jacobian (:mod:`cdprlib.calibration.blocks`).
For the poses themselves (q = 6, :func:`pose_rates`) the rates are Eqs. (23) and (27) and
K of Eq. (25), in a fused form (one cross product for the three kinds of rows; tested
against the core functions, :func:`pose_block_reference`); a parameter group that moves
the pulleys gives its own rates (:mod:`cdprlib.calibration.blocks.swivel_axis`).

References: [IMC19]_, Eqs. (9)-(13), (23)-(28).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..fgs import fgs_jacobian
from ..kinematics import Kinematics, inverse_kinematics, pose_row
from ..rotation import cross
from ..statics import complement, external_wrench, geometric_jacobian, wrench_residual_jacobian

__all__ = ["PoseState", "Rates", "evaluate", "pose_rates", "inv_small", "pose_block_reference"]


@dataclass
class PoseState:
    """The kinematics and statics at N poses (flat), computed once per point of the unknowns.

    Attributes
    ----------
    kin : Kinematics
        At the poses, batch shape (N,).
    J : (N, n, 6) ndarray
        The geometric Jacobian of Eq. (9), base frame.
    Jinv : (N, n, n) ndarray
        J_a^{-T} (Eq. 12).
    T : (N, n) ndarray
        The tensions of Eq. (12), N.
    F3 : (N, 6 - n) ndarray
        The static residual of Eq. (13), N or N m.
    split : tuple of int
        The J_a wrench coordinates of Eq. (13).
    """

    kin: Kinematics
    J: np.ndarray
    Jinv: np.ndarray
    T: np.ndarray
    F3: np.ndarray
    split: tuple


@dataclass
class Rates:
    """Derivatives of the primitive quantities with respect to q variables, at N poses (module docstring).

    Attributes
    ----------
    dsigma, dl : (N, n, q) ndarray
        d sigma / dq (rad per unit) and d l / dq (m per unit).
    K : (N, 6, q) ndarray
        d(J^T T - W)/dq at fixed tensions, N and N m per unit.
    dT : (N, n, q) ndarray
        d T / dq = -J_a^{-T} K_a, N per unit.
    omega : (N, 3, q) ndarray or None
        The platform's angular velocity per unit of each variable (base frame); None when
        the variables do not turn the platform.
    deps : (N, 3, q) ndarray or None
        The rates of the pose's angles phi, theta, psi per unit of each variable (omega =
        H deps, Eq. 24); None when the variables do not turn the platform.
    cable : callable or None
        ``cable(g) -> (N, n, q)``: the rates of any scalar of cable i that depends on the
        variables only through A_i seen from its pulley frame, from its base-frame gradient
        g (N, n, 3) with respect to A_i (for the pose, g^T d a_i/dp, the rows of Eqs. 23 and
        27: dsigma = cable(w / s), dl = cable(t)). None where not available.
    """

    dsigma: np.ndarray
    dl: np.ndarray
    K: np.ndarray
    dT: np.ndarray
    omega: np.ndarray | None = None
    cable: Callable | None = None
    deps: np.ndarray | None = None


def inv_small(M: np.ndarray) -> np.ndarray | None:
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


def evaluate(robot, split: tuple, P) -> PoseState | None:
    """Kinematics and statics at the poses P (N, 6); None where the model is not defined there.

    Undefined: a cable cannot be modelled at some pose (:data:`cdprlib.kinematics.INVALID_REASONS`),
    or J_a is singular there. ``split``: the J_a wrench coordinates of Eq. (13).
    """
    kin = inverse_kinematics(robot, P, check=False)
    if not kin.valid.all():
        return None
    J = geometric_jacobian(kin)  # (N, n, 6), rows [t^T, (a' x t)^T] (Eq. 9)
    W = external_wrench(robot, kin)  # (N, 6)
    ac, uc = list(split), list(complement(split))
    Jinv = inv_small(np.swapaxes(J[..., ac], -1, -2))  # J_a^{-T}
    if Jinv is None:
        return None
    T = np.einsum("kij,kj->ki", Jinv, W[:, ac])  # Eq. (12)
    F3 = np.einsum("kni,kn->ki", J[..., uc], T) - W[:, uc]  # Eq. (13)
    return PoseState(kin=kin, J=J, Jinv=Jinv, T=T, F3=F3, split=tuple(split))


def tension_rates(st: PoseState, K: np.ndarray) -> np.ndarray:
    """d T / dq = -J_a^{-T} K_a (N, n, q) from K (N, 6, q): J_a^T T = W_a differentiated."""
    return -(st.Jinv @ K[:, list(st.split), :])


def pose_rates(robot, st: PoseState, angular: bool = False) -> Rates:
    """The rates with respect to the pose p (q = 6): Eq. (23) for sigma and l, K of Eq. (25)
    contracted with the tensions of Eq. (12) (:func:`cdprlib.statics.wrench_residual_jacobian`,
    from Eqs. 23 and 27), and, with ``angular``, omega = [0, H] (Eq. 24).

    The three kinds of rows of Eqs. (23) and (27) come from one cross product, (a' x x)^T H
    for x = w, t, n.
    """
    kin = st.kin
    ar, w, t, nv, H, T = kin.a_rel, kin.w, kin.t, kin.n, kin.H, st.T
    X = np.stack([w, t, nv], axis=-2)  # (N, n, 3 kinds, 3)
    CH = cross(ar[..., None, :], X) @ H[:, None]  # (a' x x)^T H, Eqs. (23), (27)
    dsig = np.concatenate([w, CH[:, :, 0]], axis=-1) / kin.s[..., None]  # Eq. (23)
    dl = np.concatenate([t, CH[:, :, 1]], axis=-1)  # Eq. (23)
    dpsi = np.concatenate([nv, CH[:, :, 2]], axis=-1) / kin.rho_norm[..., None]  # Eq. (27)
    K = wrench_residual_jacobian(robot, kin, T, dsigma=dsig, dpsi=dpsi)  # contracted Eq. (25)
    omega = np.concatenate([np.zeros_like(H), H], axis=-1) if angular else None
    deps = np.broadcast_to(np.eye(6)[3:], H.shape[:1] + (3, 6)) if angular else None
    return Rates(dsigma=dsig, dl=dl, K=K, dT=tension_rates(st, K), omega=omega,
                 cable=lambda g: pose_row(g, ar, H), deps=deps)


def pose_block_reference(robot, P, split=None) -> np.ndarray:
    """The per-pose block of Eq. (22) for the paper's sensors from the core functions
    (:func:`cdprlib.fgs.fgs_jacobian`), (N, 6 + n, 6): [d sigma/dp; d l/dp; dF3/dp].

    P : (N, 6) poses. The slow, obviously-right path the blocks' fused form is tested against.
    """
    return fgs_jacobian(robot, inverse_kinematics(robot, P), split)

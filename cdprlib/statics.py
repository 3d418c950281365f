r"""Statics of the platform, Eqs. (9)-(13), and the derivatives (25) and (28).

Wrench coordinates are [force; moment about P], both in base-frame components (N, N m).

* Row i of the geometric Jacobian is J_i = [t_i^T, (a'_i x t_i)^T] (the paper writes
  [t^T, -t^T ã'], the same row), so a cable of tension T_i pulls the platform with the
  wrench -T_i J_i^T.
* Gravity g (``robot.gravity_vector``, base frame), acting at G: W = m [g; p'_G x g];
  for gravity along -z (g = -g k, k = e_z) this is the paper's W = -m g [k; p'_G x k].
* Eq. (9): J^T T - W = 0. Its derivative with T held fixed,

  .. math:: K(p, T) = \sum_i T_i \, \partial J_i^T/\partial p - \partial W/\partial p,

  is what the static solver with assigned tensions uses (:func:`wrench_residual_jacobian`).
* Eqs. (10)-(13): splitting the six wrench coordinates into n "a" coordinates (columns of
  J forming J_a, invertible) and 6 - n "u" coordinates, T = J_a^{-T} W_a (Eq. 12) and the
  static constraint F3 = J_u^T J_a^{-T} W_a - W_u = 0 (Eq. 13).
* Eq. (25): dJ_i^T/dp = [dt_i/dp; a' x dt_i/dp - t_i x da'_i/dp] with
  da'_i/dp = [0, -ã'_i H] (Eq. 26), and dW/dp = m [0; g̃ p̃'_G H] (the paper's -m g [0; k̃ p̃'_G H]
  for g = -g k).
* Eq. (28): with T = J_a^{-T} W_a, dF3/dp = K_u - J_u^T J_a^{-T} K_a, which expands to
  (dJ_u^T/dp - J_u^T J_a^{-T} dJ_a^T/dp) T + J_u^T J_a^{-T} dW_a/dp - dW_u/dp.

Which columns form J_a
----------------------
Eq. (13) needs J_a invertible, and the first n columns do not always give that: for a
2-cable robot the cables and gravity are coplanar at every equilibrium, so the two
horizontal-force columns are singular there. The *split* (the tuple of n "a" wrench
coordinates) is therefore chosen once per robot by :func:`default_split` and held fixed,
so F3 stays a smooth function of p; any split with J_a invertible has the same zeros.
Every function takes ``split=`` to override it.

Eqs. (9)-(13) and their derivatives (25), (28) follow Sec. 2.2 and 3 of [IMC19]_, where
the statics of the suspended robot are set out.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from .kinematics import Kinematics, dpsi_dp, dsigma_dp, dt_dp, inverse_kinematics
from .rotation import angles_from_rotation, cross

__all__ = [
    "WRENCH_LABELS",
    "default_split",
    "complement",
    "geometric_jacobian",
    "external_wrench",
    "specific_force",
    "tensions",
    "tensions_lstsq",
    "static_residual",
    "wrench_residual",
    "dJT_dp",
    "dW_dp",
    "wrench_residual_jacobian",
    "check_split",
    "dF3_dp",
    "potential",
    "potential_gradient",
    "potential_hessian",
]

#: The six wrench coordinates in the order of W and of the columns of J (force, then
#: moment about P); a split (:func:`default_split`) is a tuple of indices into them.
WRENCH_LABELS = ("fx", "fy", "fz", "mx", "my", "mz")
_E_Z = np.array([0.0, 0.0, 1.0])


def check_split(robot, split) -> tuple[int, ...]:
    """The J_a wrench coordinates of Eq. (13) for ``robot``: ``split`` checked, or the default.

    split : None (:func:`default_split`) or n distinct indices in 0..5 of
    (fx, fy, fz, mx, my, mz). Returns a tuple of n ints; ValueError otherwise.
    """
    if split is None:
        return default_split(robot)
    split = tuple(int(c) for c in split)
    if len(split) != robot.n or len(set(split)) != robot.n or not all(0 <= c < 6 for c in split):
        raise ValueError(
            f"split must be {robot.n} distinct wrench coordinates in 0..5 "
            f"({', '.join(WRENCH_LABELS)}), got {split}"
        )
    return split


def complement(split: tuple[int, ...]) -> tuple[int, ...]:
    """The "u" wrench coordinates: those of 0..5 not in ``split``, in increasing order."""
    return tuple(c for c in range(6) if c not in split)


def reference_pose(robot) -> np.ndarray:
    """A hanging pose used only to choose the split (and as one start): P below the pulleys' centroid, level.

    In the robot's level frame (``robot.level_rotation``: gravity along -z there; the base
    frame itself when gravity is along -z): x, y the centroid of the D_i; z below the
    lowest D_i by max(0.5 m, the horizontal spread of the D_i); the platform frame
    aligned with the level frame. Shape (6,), base frame.
    """
    Q = robot.level_rotation
    d = robot.d @ Q.T  # level-frame coordinates
    centroid = d[:, :2].mean(axis=0)
    spread = float(np.max(np.linalg.norm(d[:, :2] - centroid, axis=1), initial=0.0))
    z = d[:, 2].min() - max(0.5, spread)
    p = Q.T @ np.array([centroid[0], centroid[1], z])
    return np.concatenate([p, angles_from_rotation(Q.T) + 0.0])  # + 0.0: level is [0, 0, 0], no -0.0


@functools.lru_cache(maxsize=256)
def default_split(robot) -> tuple[int, ...]:
    """The n wrench coordinates forming J_a in Eqs. (10)-(13), fixed per robot.

    Rule: the force coordinate most nearly along gravity (f_z when gravity is along -z, or
    tilted from it by less than 45 degrees) is always among them (at every equilibrium of a
    suspended robot that force row balances gravity, so it never vanishes); the other n - 1
    are the subset that maximises the smallest singular value of J_a at
    ``reference_pose(robot)``, a level pose below the centroid of the D_i. For the paper's 3-cable robot this gives the paper's choice,
    the three force columns. Deterministic: ties go to the lexicographically first subset.
    """
    n = robot.n
    if n >= 6:
        raise ValueError("the split of Eq. (13) needs n < 6 cables")
    down = int(np.argmax(np.abs(robot.gravity_vector)))  # 2 (f_z) unless tilted by >= 45 degrees
    kin = inverse_kinematics(robot, reference_pose(robot), check=False)
    if not kin.valid.all():
        return tuple(sorted((down,) + tuple(c for c in range(6) if c != down)[: n - 1]))
    J = geometric_jacobian(kin)
    best, best_val = None, -1.0
    others = [c for c in range(6) if c != down]
    for extra in itertools.combinations(others, n - 1):
        cols = tuple(sorted((down,) + extra))
        val = np.linalg.svd(J[:, cols], compute_uv=False).min()
        if val > best_val * (1 + 1e-9):
            best, best_val = cols, val
    return best


def geometric_jacobian(kin: Kinematics) -> np.ndarray:
    """J of Eq. (9): rows J_i = [t_i^T, (a'_i x t_i)^T], shape (B, n, 6), base frame."""
    return np.concatenate([kin.t, cross(kin.a_rel, kin.t)], axis=-1)


def external_wrench(robot, kin: Kinematics) -> np.ndarray:
    """W = m [g; p'_G x g] (Sec. 2.2), shape (B, 6), N and N m about P, base frame.

    g is ``robot.gravity_vector`` (m/s^2, base frame); for gravity along -z,
    g = -g e_z and this is the paper's W = -m g [k; p'_G x k].
    """
    mgv = robot.mass * robot.gravity_vector  # (3,)
    gr = kin.g_rel
    W = np.empty(gr.shape[:-1] + (6,))
    W[..., :3] = mgv
    W[..., 3:] = cross(gr, np.broadcast_to(mgv, gr.shape))
    return W


def specific_force(robot, R) -> np.ndarray:
    """What an accelerometer on the platform reads at rest, f = R^T (-g), shape (B, 3), m/s^2.

    R : (B, 3, 3) platform rotations (``Kinematics.R``); g = ``robot.gravity_vector`` (base
    frame); f is in the platform frame (axes along it): f = R^T [0, 0, 9.81] for gravity
    along -z.
    """
    return np.einsum("...ji,j->...i", np.asarray(R, float), -np.asarray(robot.gravity_vector, float))


def tensions(robot, kin: Kinematics, split=None, J=None, W=None) -> np.ndarray:
    """Eq. (12): T = J_a^{-T} W_a, shape (B, n), N.

    Equal to the cable tensions at an equilibrium (whatever the split); elsewhere, the
    tensions that balance the "a" wrench coordinates only.
    """
    split = check_split(robot, split)
    J = geometric_jacobian(kin) if J is None else J
    W = external_wrench(robot, kin) if W is None else W
    Ja = J[..., list(split)]
    return np.linalg.solve(np.swapaxes(Ja, -1, -2), W[..., list(split), None])[..., 0]


def tensions_lstsq(robot, kin: Kinematics) -> np.ndarray:
    """Least-squares tensions ``argmin_T ||J^T T - W||``, shape (B, n): split-free; exact at equilibria."""
    J = geometric_jacobian(kin)
    W = external_wrench(robot, kin)
    JJt = J @ np.swapaxes(J, -1, -2)
    return np.linalg.solve(JJt, (J @ W[..., None]))[..., 0]


def static_residual(robot, kin: Kinematics, split=None, J=None) -> np.ndarray:
    """F3 of Eqs. (13)-(14): J_u^T J_a^{-T} W_a - W_u, shape (B, 6 - n), N or N m.

    ``J`` (B, n, 6) may be passed when already computed.
    """
    split = check_split(robot, split)
    J = geometric_jacobian(kin) if J is None else J
    W = external_wrench(robot, kin)
    T = tensions(robot, kin, split, J=J, W=W)
    uc = list(complement(split))
    return np.einsum("...ni,...n->...i", J[..., uc], T) - W[..., uc]


def wrench_residual(robot, kin: Kinematics, T) -> np.ndarray:
    """Eq. (9): J^T T - W for assigned tensions T (n,) or (B, n), shape (B, 6)."""
    J = geometric_jacobian(kin)
    return np.einsum("...ni,...n->...i", J, np.asarray(T, dtype=float)) - external_wrench(robot, kin)


def dJT_dp(kin: Kinematics, dt: np.ndarray | None = None) -> np.ndarray:
    """Eq. (25): dJ_i^T/dp, shape (B, n, 6, 6): [dt_i/dp; a'_i x dt_i/dp - t_i x da'_i/dp].

    Row blocks: force (3) then moment (3); columns: the six pose coordinates.
    da'_i/dp = [0, -ã'_i H] (Eq. 26): its angle columns are H_col x a'_i.
    """
    if dt is None:
        dt = dt_dp(kin)  # (B, n, 3, 6)
    a_rel = kin.a_rel[..., :, :, None]  # (B, n, 3, 1)
    top = dt
    bottom = cross(a_rel, dt, axis=-2)
    # angle columns: - t x (H_col x a')
    Hcols = kin.H[..., None, :, :]  # (B, 1, 3, 3) columns along last axis
    da_ang = cross(Hcols, kin.a_rel[..., :, :, None], axis=-2)  # (B, n, 3, 3)
    bottom[..., 3:] -= cross(kin.t[..., :, :, None], da_ang, axis=-2)
    return np.concatenate([top, bottom], axis=-2)


def dW_dp(robot, kin: Kinematics) -> np.ndarray:
    """Eq. (25): dW/dp, shape (B, 6, 6): only the moment rows and angle columns are nonzero.

    The moment p'_G x (m g) changes with the orientation through p'_G = R P p'_G, whose
    derivative along the angle column j is h_j x p'_G (h_j the j-th column of H), so
    d(p'_G x m g)/d(angle_j) = (h_j x p'_G) x m g = m g x (p'_G x h_j), i.e.
    m g̃ p̃'_G H. With g = -g e_z this is the paper's -m g k̃ p̃'_G H.
    """
    mgv = robot.mass * robot.gravity_vector
    H = kin.H
    gH = cross(kin.g_rel[..., :, None], H, axis=-2)  # (B, 3, 3): column j = p'_G x h_j
    out = np.zeros(H.shape[:-2] + (6, 6))
    out[..., 3:, 3:] = cross(np.broadcast_to(mgv[:, None], gH.shape), gH, axis=-2)
    return out


def wrench_residual_jacobian(robot, kin: Kinematics, T, dsigma: np.ndarray | None = None,
                             dpsi: np.ndarray | None = None) -> np.ndarray:
    r"""K = d(J^T T - W)/dp with T held fixed: sum_i T_i dJ_i^T/dp - dW/dp (Eq. 25), shape (B, 6, 6).

    Parameters
    ----------
    kin : Kinematics at B poses.
    T : (n,) or (B, n) tensions, N.
    dsigma, dpsi : (B, n, 6), Eqs. (23) and (27), when already computed (else computed here).

    Notes
    -----
    Eq. (25) is contracted with the tensions before anything of shape (B, n, 3, 6) is
    formed (:func:`dJT_dp`, the per-cable derivative, is what it is tested against). By
    Eq. (26), dt_i/dp = (sin psi_i w_i) dsigma_i/dp + n_i dpsi_i/dp, so per pose

    * force rows: sum_i (T_i sin psi_i w_i) dsigma_i/dp + (T_i n_i) dpsi_i/dp;
    * moment rows: the same with a'_i x (.) applied to the vectors, plus, in the angle
      columns, - sum_i T_i t_i x (h_c x a'_i) = (M - tr(M) I) H, with
      M = sum_i T_i a'_i t_i^T and h_c the columns of H (Eq. 24), by
      t x (h x a) = h (t . a) - a (t . h);
    * the gravity term, minus dW/dp: in the moment rows and angle columns it is
      (m g) x (p'_G x h_c) = p'_G (m g . h_c) - h_c (m g . p'_G), subtracted, with
      g = ``robot.gravity_vector``.
    """
    T = np.broadcast_to(np.asarray(T, dtype=float), kin.psi.shape)
    ar, H = kin.a_rel, kin.H
    if dsigma is None:
        dsigma = dsigma_dp(kin)
    if dpsi is None:
        dpsi = dpsi_dp(kin)
    R = np.stack([dsigma, dpsi], axis=-2)  # (B, n, 2, 6)
    coef = np.stack([T * np.sin(kin.psi), T], axis=-1)[..., None]  # (B, n, 2, 1)
    F = coef * np.stack([kin.w, kin.n], axis=-2)  # T_i sin psi_i w_i, T_i n_i: (B, n, 2, 3)
    L = np.concatenate([F, cross(ar[..., None, :], F)], axis=-1)  # (B, n, 2, 6): force, moment
    flat = L.shape[:-3] + (-1, 6)
    K = np.swapaxes(L.reshape(flat), -1, -2) @ R.reshape(flat)  # sum over cables and the two terms
    M = np.swapaxes(T[..., None] * ar, -1, -2) @ kin.t  # sum_i T_i a'_i t_i^T, (B, 3, 3)
    tr = np.trace(M, axis1=-2, axis2=-1)
    mg = robot.mass * robot.gravity_vector
    pg = kin.g_rel
    K[..., 3:, 3:] += (M @ H - tr[..., None, None] * H
                       - pg[..., :, None] * (mg @ H)[..., None, :] + (pg @ mg)[..., None, None] * H)
    return K


def dF3_dp(robot, kin: Kinematics, split=None) -> np.ndarray:
    """Eq. (28): dF3/dp, shape (B, 6 - n, 6).

    With T = J_a^{-T} W_a (Eq. 12) and K = wrench_residual_jacobian(T):
    dF3/dp = K_u - J_u^T J_a^{-T} K_a.
    """
    split = check_split(robot, split)
    J = geometric_jacobian(kin)
    W = external_wrench(robot, kin)
    T = tensions(robot, kin, split, J=J, W=W)
    K = wrench_residual_jacobian(robot, kin, T)
    ac, uc = list(split), list(complement(split))
    X = np.linalg.solve(np.swapaxes(J[..., ac], -1, -2), K[..., ac, :])  # J_a^{-T} K_a
    return K[..., uc, :] - np.swapaxes(J[..., uc], -1, -2) @ X


# --- potential energy under tension control (stability, cdprlib.equilibria) ---------------

def _pose_map(kin: Kinematics) -> np.ndarray:
    """D = blockdiag(I, H), shape (B, 6, 6): wrench-coordinate rows -> pose-coordinate rows."""
    D = np.zeros(kin.H.shape[:-2] + (6, 6))
    D[..., 0, 0] = D[..., 1, 1] = D[..., 2, 2] = 1.0
    D[..., 3:, 3:] = kin.H
    return D


def potential(robot, kin: Kinematics, T) -> np.ndarray:
    """V(p) = -m g . p_G + sum_i T_i l_i, shape (B,), J. Its critical points are the solutions of Eq. (9).

    g is ``robot.gravity_vector``; for gravity along -z the first term is m g z_G.
    """
    pG = kin.poses[..., :3] + kin.g_rel
    return -robot.mass * (pG @ robot.gravity_vector) + np.einsum("...n,...n->...", np.asarray(T, float), kin.l)


def potential_gradient(robot, kin: Kinematics, T) -> np.ndarray:
    """grad V = D^T (J^T T - W) with D = blockdiag(I, H), shape (B, 6)."""
    r = wrench_residual(robot, kin, T)
    return np.einsum("...ji,...j->...i", _pose_map(kin), r)


def potential_hessian(robot, kin: Kinematics, T) -> np.ndarray:
    """Hessian of V at an equilibrium, D^T K (symmetrised), shape (B, 6, 6).

    Exact where J^T T - W = 0 (the term (dD^T/dp)(J^T T - W) then vanishes); use it only
    at equilibria.
    """
    K = wrench_residual_jacobian(robot, kin, T)
    Hv = np.swapaxes(_pose_map(kin), -1, -2) @ K
    return 0.5 * (Hv + np.swapaxes(Hv, -1, -2))

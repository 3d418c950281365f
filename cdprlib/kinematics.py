r"""Inverse kinematics of a CDPR with swivel pulleys, Eqs. (1)-(8), and its derivatives (23), (26), (27).

For each cable i (base frame, metres):

* Eq. (1): the attachment point a_i = p_P + R Pa'_i; we write a'_i = R Pa'_i (``a_rel``).
* Eqs. (2)-(3): the swivel angle sigma_i turns the pulley about its axis k_i until the
  pulley plane contains A_i: w_i . (a_i - d_i) = 0, with
  u_i = cos(sigma) i_i + sin(sigma) j_i and w_i = -sin(sigma) i_i + cos(sigma) j_i.
  Hence sigma_i = atan2(j_i . (a_i - d_i), i_i . (a_i - d_i)) and u_i . (a_i - d_i) >= 0.
* Eqs. (4)-(7): in the pulley plane (coordinates along u_i and k_i) the pulley centre is
  C_i = D_i + r_i u_i. The cable leaves the groove at B_i = C_i + r_i n_i, where
  n_i = cos(psi) u_i + sin(psi) k_i, along t_i = sin(psi) u_i - cos(psi) k_i, and the
  tangency n_i . rho_i = 0 (Eq. 7) reads (s - r) cos(psi) + h sin(psi) = r with
  s = u_i . (a_i - d_i), h = k_i . (a_i - d_i). Writing s - r = R0 cos(alpha),
  h = R0 sin(alpha):

  .. math:: \psi = \alpha + \arccos(r / R_0), \qquad \|\rho\| = \sqrt{R_0^2 - r^2}.

  The "+" root is the one with rho . t > 0 (the cable points away from the pulley). It is
  the same root as the closed form psi = 2 atan(v + sqrt(1 - 2r/s + v^2)), v = h/s.
* Eqs. (6), (8): the total length l_i = ||rho_i|| + r_i (pi - psi_i) (straight part plus the
  arc from D_i to B_i).

A pose is *invalid* for a cable when the model has no meaning there, and it is reported,
never turned into a NaN silently (the codes of :data:`INVALID_REASONS`): the swivel angle
is undefined (A_i on the swivel axis, s = 0), A_i lies inside or on the pulley circle
(R0 <= r), the pose is so far away that floating point overflows, or it is not finite.

The wrap angle pi - psi stays in (0, 2 pi): sigma is chosen so that s = u . (a - d) >= 0,
i.e. A_i is on the pulley's side of the swivel axis, and the swivel axis is the tangent
to the pulley circle at D_i; the tangent point B_i of the "+" root then never passes D_i
(psi -> pi only as A_i approaches the axis on the +k side, psi -> -pi on the -k side):
the geometry has no other failure mode.

First-order derivatives with respect to the pose p = [p_P, eps] (rows of length 6, the
angle columns carry the map H of Eq. 24, because d a_i = d p_P + omega x a'_i with
omega = H d eps):

* Eq. (23): d sigma_i/dp = [w^T, (a' x w)^T H] / (u^T (a - d)),   d l_i/dp = [t^T, (a' x t)^T H]
* Eq. (27): d psi_i/dp = [n^T, (a' x n)^T H] / ||rho||
* Eq. (26): d t_i/dp = w_i sin(psi_i) d sigma_i/dp + n_i d psi_i/dp

(-x^T ã' = (a' x x)^T, which is how the paper's -w^T ã' H reads.)

The equations are those of Sec. 2.1 and 3 of Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotation import angular_velocity_map, cross, rotation_matrix

__all__ = [
    "Kinematics",
    "KinematicsError",
    "inverse_kinematics",
    "dsigma_dp",
    "dl_dp",
    "dpsi_dp",
    "dt_dp",
    "pose_row",
    "INVALID_REASONS",
]

#: Codes stored in ``Kinematics.invalid_reason`` (0 means valid).
INVALID_REASONS = {
    0: "valid",
    1: "the attachment point lies on the swivel axis (swivel angle undefined)",
    2: "the attachment point lies inside the pulley circle (the cable cannot leave the pulley)",
    3: "the pose is too far from the pulley for floating point (the model overflows)",
    4: "the pose is not finite",
}


class KinematicsError(ValueError):
    """A pose where a cable cannot be modelled (see ``INVALID_REASONS``)."""


@dataclass(frozen=True)
class Kinematics:
    """Everything Eqs. (1)-(8) give at a batch of poses. Base-frame components, metres, radians.

    Shapes: ``B`` stands for the batch shape of the poses, ``n`` for the number of cables.

    Attributes
    ----------
    poses : ndarray, shape (B, 6)
        The poses [x, y, z, phi, theta, chi].
    R : ndarray, shape (B, 3, 3)
        Platform rotation, Sec. 2.1.
    H : ndarray, shape (B, 3, 3)
        Angle-rate to angular-velocity map, Eq. (24).
    a_rel : ndarray, shape (B, n, 3)
        a'_i = R Pa'_i, P->A_i in base-frame components, Eq. (1).
    a : ndarray, shape (B, n, 3)
        Attachment points A_i, Eq. (1).
    g_rel : ndarray, shape (B, 3)
        p'_G = R Pp'_G, P->G in base-frame components, Eq. (1).
    sigma : ndarray, shape (B, n)
        Swivel angles, Eq. (3).
    psi : ndarray, shape (B, n)
        Wrap angles, Eq. (7).
    l : ndarray, shape (B, n)
        Total cable lengths, Eq. (8).
    rho_norm : ndarray, shape (B, n)
        Straight cable lengths ||rho_i||, Eq. (6).
    rho : ndarray, shape (B, n, 3)
        Cable vectors rho_i = A_i - B_i, Eq. (5).
    u, w, n, t : ndarray, shape (B, n, 3)
        Unit vectors of Eqs. (2) and (4).
    s : ndarray, shape (B, n)
        u_i . (a_i - d_i) (the denominator of Eq. 23).
    valid : ndarray of bool, shape (B, n)
        False where the model is not defined (see ``INVALID_REASONS``).
    invalid_reason : ndarray of int, shape (B, n)
        Codes of ``INVALID_REASONS``.
    """

    poses: np.ndarray
    R: np.ndarray
    H: np.ndarray
    a_rel: np.ndarray
    a: np.ndarray
    g_rel: np.ndarray
    sigma: np.ndarray
    psi: np.ndarray
    l: np.ndarray
    rho_norm: np.ndarray
    rho: np.ndarray
    u: np.ndarray
    w: np.ndarray
    n: np.ndarray
    t: np.ndarray
    s: np.ndarray
    valid: np.ndarray
    invalid_reason: np.ndarray

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The batch shape ``B`` of the poses."""
        return self.poses.shape[:-1]

    @property
    def ok(self) -> np.ndarray:
        """(B,) True where every cable is valid."""
        return self.valid.all(axis=-1)


def _as_poses(poses) -> np.ndarray:
    poses = np.asarray(poses, dtype=float)
    if poses.ndim == 0 or poses.shape[-1] != 6:
        raise ValueError(
            f"poses must have shape (..., 6) = [x, y, z, phi, theta, chi], got shape {poses.shape}"
        )
    return poses


def inverse_kinematics(robot, poses, check: bool = True) -> Kinematics:
    """Solve Eqs. (1)-(8) for every cable at every pose.

    Parameters
    ----------
    robot : cdprlib.robot.Robot
    poses : array (..., 6)
        [x, y, z] of P in the base frame (m) and [phi, theta, chi] (rad), R = Rx Ry Rz.
    check : bool
        If True (default), raise :class:`KinematicsError` naming the first invalid pose and
        cable. If False, return with ``valid`` False and NaN in the invalid entries; the
        caller must look at ``valid``.

    Returns
    -------
    Kinematics
    """
    poses = _as_poses(poses)
    finite = np.isfinite(poses).all(axis=-1)
    eps = poses[..., 3:]
    R = rotation_matrix(eps)
    H = angular_velocity_map(eps)
    # Eq. (1): a'_i = R Pa'_i, rows of attachment @ R^T.
    a_rel = robot.attachment @ np.swapaxes(R, -1, -2)  # (B, n, 3)
    a = poses[..., None, :3] + a_rel
    g_rel = R @ robot.center_of_mass  # (B, 3)

    v = a - robot.d  # a_i - d_i, (B, n, 3)
    # Components of a - d in the pulley frame: vloc[..., k] = e_k . (a - d), e = i, j, k.
    vloc = (v[..., :, None, :] @ np.swapaxes(robot.frames, -1, -2))[..., 0, :]
    vi, vj, h = vloc[..., 0], vloc[..., 1], vloc[..., 2]
    sigma = np.arctan2(vj, vi)  # Eq. (3)
    s = np.hypot(vi, vj)  # u . (a - d) >= 0
    r = robot.radius
    q = s - r
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        R0sq = q * q + h * h
        rho_norm = np.sqrt(R0sq - r * r)
        cs = vi / s
        ss = vj / s
        # psi = alpha + beta, alpha = atan2(h, s - r), beta = acos(r / R0), by angle addition:
        cpsi = (q * r - h * rho_norm) / R0sq
        spsi = (h * r + q * rho_norm) / R0sq
    psi = np.arctan2(spsi, cpsi)  # in (-pi, pi) whenever s > 0 (see the module docstring)
    bad_axis = ~(s > 1e-12)
    bad_inside = ~(R0sq > r * r * (1.0 + 1e-12))
    # a finite pose far enough away overflows (R0sq, rho_norm = inf; cpsi, spsi = NaN)
    overflow = ~(np.isfinite(sigma) & np.isfinite(R0sq) & np.isfinite(psi))
    reason = np.zeros(v.shape[:-1], dtype=np.int8)
    if bad_axis.any() or bad_inside.any() or overflow.any() or not finite.all():
        reason[overflow] = 3
        reason[bad_inside] = 2
        reason[bad_axis] = 1
        reason[~np.broadcast_to(finite[..., None], reason.shape)] = 4
    valid = reason == 0

    fi, fj, fk = robot.frames[:, 0], robot.frames[:, 1], robot.frames[:, 2]  # (n, 3)
    cs3, ss3, cp3, sp3 = cs[..., None], ss[..., None], cpsi[..., None], spsi[..., None]
    u = cs3 * fi  # Eq. (2), written in place to spare temporaries
    u += ss3 * fj
    w = cs3 * fj
    w -= ss3 * fi
    nvec = cp3 * u  # Eq. (4)
    nvec += sp3 * fk
    t = sp3 * u
    t -= cp3 * fk
    rho = u + nvec  # Eq. (5): rho = a - d - r (u + n)
    rho *= -r[:, None]
    rho += v
    l = rho_norm + r * (np.pi - psi)  # Eq. (6)

    if not valid.all():
        if check:
            idx = np.argwhere(~valid)[0]
            pose_idx, cable = tuple(int(x) for x in idx[:-1]), int(idx[-1])
            code = int(reason[tuple(idx)])
            where = f"pose {poses[pose_idx].tolist()}" + (f" (index {pose_idx})" if pose_idx else "")
            raise KinematicsError(
                f"{where}: cable {cable + 1}: {INVALID_REASONS[code]}"
                f" ({int((~valid).sum())} invalid cable-pose pair(s) in all)"
            )
        nan = ~valid
        for arr in (sigma, psi, l, rho_norm, s):
            arr[nan] = np.nan
        for arr in (u, w, nvec, t, rho):
            arr[nan] = np.nan

    return Kinematics(
        poses=poses, R=R, H=H, a_rel=a_rel, a=a, g_rel=g_rel, sigma=sigma, psi=psi, l=l,
        rho_norm=rho_norm, rho=rho, u=u, w=w, n=nvec, t=t, s=s, valid=valid,
        invalid_reason=reason,
    )


def pose_row(x: np.ndarray, a_rel: np.ndarray, H: np.ndarray) -> np.ndarray:
    """The row [x^T, (a' x x)^T H] = x^T d a/dp, shape (..., n, 6).

    This is the common shape of Eqs. (23) and (27): the derivative of x . a_i with x held
    fixed, where d a_i/dp = [I, -ã'_i H].

    Parameters
    ----------
    x : ndarray, shape (B, n, 3)
        Base-frame vectors, one per cable.
    a_rel : ndarray, shape (B, n, 3)
        a'_i.
    H : ndarray, shape (B, 3, 3)
        The map of Eq. (24).
    """
    m = cross(a_rel, x) @ H  # (a' x x)^T H, row-vector times matrix
    return np.concatenate([x, m], axis=-1)


def dsigma_dp(kin: Kinematics) -> np.ndarray:
    """Eq. (23), first part: d sigma_i / dp, shape (B, n, 6) (rad per m, rad per rad)."""
    return pose_row(kin.w, kin.a_rel, kin.H) / kin.s[..., None]


def dl_dp(kin: Kinematics) -> np.ndarray:
    """Eq. (23), second part: d l_i / dp = [t^T, (a' x t)^T H], shape (B, n, 6)."""
    return pose_row(kin.t, kin.a_rel, kin.H)


def dpsi_dp(kin: Kinematics) -> np.ndarray:
    """Eq. (27): d psi_i / dp = [n^T, (a' x n)^T H] / ||rho_i||, shape (B, n, 6)."""
    return pose_row(kin.n, kin.a_rel, kin.H) / kin.rho_norm[..., None]


def dt_dp(kin: Kinematics, dsigma: np.ndarray | None = None, dpsi: np.ndarray | None = None) -> np.ndarray:
    """Eq. (26): d t_i / dp = w_i sin(psi_i) d sigma_i/dp + n_i d psi_i/dp, shape (B, n, 3, 6).

    ``dsigma`` and ``dpsi`` may be passed when already computed.
    """
    if dsigma is None:
        dsigma = dsigma_dp(kin)
    if dpsi is None:
        dpsi = dpsi_dp(kin)
    ws = kin.w * np.sin(kin.psi)[..., None]
    return ws[..., :, None] * dsigma[..., None, :] + kin.n[..., :, None] * dpsi[..., None, :]

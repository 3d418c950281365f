r"""Rotations of the platform: R(eps) = Rx(phi) Ry(theta) Rz(chi) and the map H of Eq. (24).

The platform orientation is described by Tait-Bryan angles eps = [phi, theta, chi]
in the x-y-z order (Sec. 2.1 of [IMC19]_):

.. math::

    R(\epsilon) = R_x(\phi)\,R_y(\theta)\,R_z(\chi).

Differentiating, the angular velocity of the platform in the base frame is
omega = H(eps) eps_dot, where the columns of H are the three rotation axes as seen in the
base frame: e_x, Rx e_y and Rx Ry e_z. That is Eq. (24):

.. math::

    H = \begin{bmatrix} 1 & 0 & s_\theta \\ 0 & c_\phi & -s_\phi c_\theta \\
        0 & s_\phi & c_\phi c_\theta \end{bmatrix}.

H is singular at cos(theta) = 0 (gimbal lock); none of the robots studied here goes near it.

Every function is batched over leading axes: ``eps`` has shape ``(..., 3)``.

The angle convention is that of [IMC19]_ (Sec. 2.1).
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "rotation_matrix",
    "angular_velocity_map",
    "skew",
    "cross",
    "angles_from_rotation",
    "canonical_angles",
    "rotation_distance",
    "quaternion_to_matrix",
    "alignment_rotation",
]


def rotation_matrix(eps: np.ndarray) -> np.ndarray:
    """Rotation matrix R = Rx(phi) Ry(theta) Rz(chi) (Sec. 2.1).

    Parameters
    ----------
    eps : array (..., 3)
        Angles [phi, theta, chi] in radians.

    Returns
    -------
    R : array (..., 3, 3)
        Maps platform-frame components to base-frame components: v_base = R v_platform.
    """
    eps = np.asarray(eps, dtype=float)
    cf, sf = np.cos(eps[..., 0]), np.sin(eps[..., 0])
    ct, st = np.cos(eps[..., 1]), np.sin(eps[..., 1])
    cc, sc = np.cos(eps[..., 2]), np.sin(eps[..., 2])
    R = np.empty(eps.shape[:-1] + (3, 3))
    R[..., 0, 0] = ct * cc
    R[..., 0, 1] = -ct * sc
    R[..., 0, 2] = st
    R[..., 1, 0] = cf * sc + sf * st * cc
    R[..., 1, 1] = cf * cc - sf * st * sc
    R[..., 1, 2] = -sf * ct
    R[..., 2, 0] = sf * sc - cf * st * cc
    R[..., 2, 1] = sf * cc + cf * st * sc
    R[..., 2, 2] = cf * ct
    return R


def angular_velocity_map(eps: np.ndarray) -> np.ndarray:
    """H of Eq. (24): omega = H(eps) d(eps)/dt, omega in the base frame.

    Parameters
    ----------
    eps : array (..., 3)
        Angles [phi, theta, chi] in radians.

    Returns
    -------
    H : array (..., 3, 3)
    """
    eps = np.asarray(eps, dtype=float)
    cf, sf = np.cos(eps[..., 0]), np.sin(eps[..., 0])
    ct, st = np.cos(eps[..., 1]), np.sin(eps[..., 1])
    H = np.zeros(eps.shape[:-1] + (3, 3))
    H[..., 0, 0] = 1.0
    H[..., 0, 2] = st
    H[..., 1, 1] = cf
    H[..., 1, 2] = -sf * ct
    H[..., 2, 1] = sf
    H[..., 2, 2] = cf * ct
    return H


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of v, so that skew(v) @ x = v x x.

    Parameters
    ----------
    v : array (..., 3)

    Returns
    -------
    array (..., 3, 3)
    """
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape + (3,))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


@functools.lru_cache(maxsize=None)
def _component_index(axis: int) -> tuple:
    """The indices of the three components along the negative ``axis``: (..., k, :, ..., :)."""
    tail = (slice(None),) * (-axis - 1)
    return tuple((Ellipsis, k) + tail for k in range(3))


def cross(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """Cross product a x b along ``axis`` (a negative axis of length 3), broadcasting the rest.

    Written out by components with plain indexing: for the small arrays of a single
    pose this avoids most of ``np.cross``'s per-call overhead, which dominates the
    static solver's iterations.
    """
    if axis >= 0:
        raise ValueError("cross takes a negative axis")
    i0, i1, i2 = _component_index(axis)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2 = a[i0], a[i1], a[i2]
    b0, b1, b2 = b[i0], b[i1], b[i2]
    c0 = a1 * b2 - a2 * b1
    out = np.empty(c0.shape[: c0.ndim + axis + 1] + (3,) + c0.shape[c0.ndim + axis + 1:])
    out[i0] = c0
    out[i1] = a2 * b0 - a0 * b2
    out[i2] = a0 * b1 - a1 * b0
    return out


def angles_from_rotation(R: np.ndarray) -> np.ndarray:
    """Angles [phi, theta, chi] with theta in [-pi/2, pi/2] such that R = Rx Ry Rz.

    Parameters
    ----------
    R : array (..., 3, 3)

    Returns
    -------
    eps : array (..., 3)
        [phi, theta, chi], with phi and chi in (-pi, pi].
    """
    R = np.asarray(R, dtype=float)
    theta = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    phi = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    chi = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([phi, theta, chi], axis=-1)


def canonical_angles(eps: np.ndarray) -> np.ndarray:
    """The representative of a rotation with theta in [-pi/2, pi/2], phi, chi in (-pi, pi].

    Two angle triples give the same rotation iff their canonical forms agree (away from
    gimbal lock): e.g. (phi + pi, pi - theta, chi + pi) is the same rotation as
    (phi, theta, chi).
    """
    return angles_from_rotation(rotation_matrix(eps))


def rotation_distance(eps_a: np.ndarray, eps_b: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between the rotations R(eps_a) and R(eps_b), shape (...).

    From ``||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2)``, which keeps full relative precision for
    small angles (the arccos of the trace cannot resolve angles below about 1e-8 rad).
    """
    Ra, Rb = rotation_matrix(eps_a), rotation_matrix(eps_b)
    f = np.sqrt(np.einsum("...ij,...ij->...", Ra - Rb, Ra - Rb))
    return 2.0 * np.arcsin(np.clip(f / (2.0 * np.sqrt(2.0)), 0.0, 1.0))


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions q = [w, x, y, z], shape (..., 4).

    Normal random quaternions, normalised, give rotations uniform over SO(3).
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def alignment_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation Q (3, 3) with ``Q a/||a|| = b/||b||`` (Rodrigues' formula about a x b).

    a, b : (3,) nonzero vectors. Exactly the identity when a and b point the same way.
    Antiparallel vectors get a half turn about an axis normal to a.
    """
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    c = float(a @ b)
    if np.array_equal(a, b):
        return np.eye(3)
    if c < -1.0 + 1e-12:
        axis = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    v = np.cross(a, b)
    K = skew(v)
    return np.eye(3) + K + K @ K / (1.0 + c)

r"""The ``swivel-axis`` parameter group: two small tilt angles of each pulley frame, hence of its swivel axis.

The true pulley frame is the nominal one turned about D_i by R_i = exp(alpha_i [i_i]x)
exp(beta_i [j_i]x) (i_i, j_i the nominal frame's axes; the swivel axis k_i tilts with it;
rows of the true ``frames[i]`` = R_i applied to the nominal rows), parameters
[alpha_1, beta_1, ..., alpha_n, beta_n] (rad), nominal 0. The group changes the robot
(:func:`tilted_frames`), so the kinematics at every pose is that of the tilted pulleys.

Its rates (:func:`rates`): a frame turned by a small rotation omega (base frame) reads, for
the attachment point A_i, what the nominal frame reads for the point D_i + Rot(-omega)(a_i - d_i):
so with v = a_i - d_i, for any scalar q of the cable (sigma, l, psi) with base-frame gradient
g_q = dq/da (Eqs. 23, 27), dq/d omega = g_q x v, and the cable direction t_i = Rot(omega) t(...)
gives dt/d omega = -[t]x + w sin(psi) (dsigma/d omega)^T + n (dpsi/d omega)^T (Eq. 26). The
angular velocities of the parameters are omega_alpha = i_i and omega_beta =
exp(alpha_i [i_i]x) j_i. The equilibrium and tension rows follow through K (Eq. 28); the
accelerometer does not see the pulleys.

References: [IMC19]_, Eqs. (3), (23)-(28).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...rotation import cross
from ..state import Rates, tension_rates

__all__ = ["NAME", "DESCRIPTION", "KINEMATIC", "POINT_COLUMNS", "PLAUSIBLE", "PLAUSIBLE_UNIT", "PRIOR", "size",
           "nominal", "check", "pattern", "columns", "point_columns", "deviation", "describe", "tilt_rotations", "tilted_frames", "tilted_robot", "rates"]

#: The group's name (a key of :data:`cdprlib.calibration.blocks.GROUPS`).
NAME = "swivel-axis"
#: One line: what the group's parameters are.
DESCRIPTION = ("two tilt angles (alpha_i about i_i, beta_i about j_i, rad) of each pulley frame, hence of its "
               "swivel axis k_i, about D_i (nominal 0)")
#: The group changes the robot's geometry: the kinematics depends on it.
KINEMATIC = True
#: Its columns of A do not depend on the point except through the kinematics.
POINT_COLUMNS = False
#: The default plausible range of a pulley's tilt: the angle between its true and nominal
#: swivel axes at most 5 degrees (in rad). A pulley mounted further off its drawing would be
#: seen; a larger estimated tilt has absorbed something else (a model error, a wrong file).
PLAUSIBLE = math.radians(5.0)
#: The unit of :data:`PLAUSIBLE` and of :func:`deviation`.
PLAUSIBLE_UNIT = "rad"
#: No default prior.
PRIOR = None


def size(n: int) -> int:
    return 2 * n


def nominal(n: int) -> np.ndarray:
    """The nominal values (what the robot file assumes): zero tilts."""
    return np.zeros(2 * n)


def check(sensors) -> None:
    """Any sensors will do."""


def pattern(kind: str, n: int) -> np.ndarray | None:
    """The (rows, 2n) mask of the group's columns on the rows of ``kind``: cable i's two tilts
    on its own swivel and length rows; every tilt on the equilibrium and tension rows; none on
    the accelerometer's."""
    if kind in ("swivel", "length"):
        return np.repeat(np.eye(n, dtype=bool), 2, axis=1)
    if kind == "equilibrium":
        return np.ones((6 - n, 2 * n), bool)
    if kind == "tension":
        return np.ones((n, 2 * n), bool)
    return None


def columns(inp, kind: str) -> None:
    """None: the group's columns all come through the kinematics (:func:`rates`)."""
    return None



def point_columns(inp, kind: str) -> None:
    """None: no columns that depend on the point other than through the kinematics."""
    return None

def deviation(values) -> np.ndarray:
    """(n,) each pulley's tilt: the angle between its tilted and nominal swivel axes k_i, rad.

    With R_i = exp(alpha_i [i_i]x) exp(beta_i [j_i]x), k_i . R_i k_i = cos(alpha_i) cos(beta_i),
    whatever the frame.
    """
    ab = np.asarray(values, float).reshape(-1, 2)
    return np.arccos(np.clip(np.cos(ab[:, 0]) * np.cos(ab[:, 1]), -1.0, 1.0))


def describe(values, i: int) -> str:
    """Pulley i (0-based) of the group in words, for a message."""
    return f"pulley {i + 1} swivel axis tilted {math.degrees(float(deviation(values)[i])):.2f} deg"


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) by ``angle`` (...,) about unit ``axis`` (..., 3)."""
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    K = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)
    outer = axis[..., :, None] * axis[..., None, :]
    return c * np.eye(3) + s * K + (1.0 - c) * outer


def tilt_rotations(frames, tilts) -> tuple[np.ndarray, np.ndarray]:
    """(R (n, 3, 3), omega (n, 2, 3)) of the swivel-axis tilts.

    frames : (n, 3, 3) the nominal pulley frames (rows i_i, j_i, k_i, base frame);
    tilts : (2n,) [alpha_1, beta_1, ..., alpha_n, beta_n] rad.
    R_i = exp(alpha_i [i_i]x) exp(beta_i [j_i]x) (base frame), and omega[i] = the angular
    velocities (base frame) of d/d alpha_i and d/d beta_i: i_i and exp(alpha_i [i_i]x) j_i.
    """
    F = np.asarray(frames, float)
    ab = np.asarray(tilts, float).reshape(-1, 2)
    Ra = _rodrigues(F[:, 0], ab[:, 0])
    Rb = _rodrigues(F[:, 1], ab[:, 1])
    R = Ra @ Rb
    omega = np.stack([F[:, 0], np.einsum("nij,nj->ni", Ra, F[:, 1])], axis=1)
    return R, omega


def tilted_frames(frames, tilts) -> np.ndarray:
    """The true pulley frames (n, 3, 3) of nominal ``frames`` tilted by ``tilts`` (2n,): row m of
    frame i is R_i applied to the nominal row m (:func:`tilt_rotations`)."""
    R, _ = tilt_rotations(frames, tilts)
    return np.einsum("nij,nmj->nmi", R, np.asarray(frames, float))


def tilted_robot(robot, tilts):
    """The robot with its pulley frames tilted by ``tilts`` (2n,); None when they are not finite."""
    tilts = np.asarray(tilts, float)
    if not np.isfinite(tilts).all():
        return None
    return dataclasses.replace(robot, frames=tilted_frames(robot.frames, tilts))


def rates(robot, st, tilts) -> Rates:
    """The rates with respect to the 2n tilts (module docstring) at the poses of ``st``
    (the kinematics of the tilted robot); ``robot`` is the nominal one.

    dsigma, dl are (N, n, 2n) with cable i's entries in its own two columns 2i, 2i + 1."""
    n = robot.n
    kin = st.kin
    _, omega = tilt_rotations(robot.frames, np.asarray(tilts, float))
    v = kin.a - robot.d  # (N, n, 3)
    gs = kin.w / kin.s[..., None]
    gp = kin.n / kin.rho_norm[..., None]
    # dq/d theta = omega . (g_q x v), (N, n, 2)
    dsig = np.einsum("ncj,knj->knc", omega, cross(gs, v))
    dl = np.einsum("ncj,knj->knc", omega, cross(kin.t, v))
    dpsi = np.einsum("ncj,knj->knc", omega, cross(gp, v))
    # dt/d theta = omega x t + w sin(psi) dsigma + n dpsi, (N, n, 2, 3)
    dt = cross(np.broadcast_to(omega[None], dsig.shape + (3,)), kin.t[:, :, None, :]) \
        + (kin.w * np.sin(kin.psi)[..., None])[:, :, None, :] * dsig[..., None] \
        + kin.n[:, :, None, :] * dpsi[..., None]
    Tdt = st.T[:, :, None, None] * dt
    K = np.concatenate([Tdt, cross(np.broadcast_to(kin.a_rel[:, :, None, :], Tdt.shape), Tdt)], axis=-1)
    N = K.shape[0]
    K = np.swapaxes(K.reshape(N, 2 * n, 6), 1, 2)  # (N, 6, 2n): column 2i + c is (cable i, angle c)

    def cable(g):  # any scalar of cable i with base-frame gradient g: omega . (g x v)
        return _spread(np.einsum("ncj,knj->knc", omega, cross(g, v)), n)

    return Rates(dsigma=_spread(dsig, n), dl=_spread(dl, n), K=K, dT=tension_rates(st, K), cable=cable)


def _spread(d: np.ndarray, n: int) -> np.ndarray:
    """(N, n, 2) per-cable values -> (N, n, 2n) with cable i's two values in columns 2i, 2i + 1."""
    N = d.shape[0]
    out = np.zeros((N, n, 2 * n))
    i = np.arange(n)
    out[:, i, 2 * i] = d[:, :, 0]
    out[:, i, 2 * i + 1] = d[:, :, 1]
    return out

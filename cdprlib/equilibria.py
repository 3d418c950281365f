r"""The static problem with assigned tensions, Eq. (9): every equilibrium, and its stability.

With the cable tensions held at set-points T (force control), the platform is in
equilibrium where the wrench residual r(p) = J^T T - W (Eq. 9) vanishes: six equations in
the six pose coordinates. These are the critical points of the potential
V(p) = -m g . p_G + sum_i T_i l_i(p) (m g z_G for gravity along -z), since grad V = D^T r with D = blockdiag(I, H).

Solver
------
:func:`solve_static` runs a Levenberg-Marquardt iteration on r(p) = 0 with the analytic
Jacobian K = dr/dp (:func:`cdprlib.statics.wrench_residual_jacobian`), batched over any
number of starting poses at once (one numpy evaluation per iteration for the whole batch,
a damping factor per start).

All equilibria
--------------
:func:`static_equilibria` is a seeded multi-start: ``starts`` poses drawn from a box
around and below the pulleys (positions) and uniformly over SO(3) (orientations, then
written as angles), plus the hanging reference pose. Converged solutions are written in
canonical angles (theta in [-pi/2, pi/2], so that two angle triples of the same rotation
coincide) and merged when their positions agree within ``merge_tol`` m and their
rotations within ``merge_tol`` rad. A multi-start finds the equilibria whose basins it
samples; it is not a proof that none is missing, and the number of starts is reported.

Stability
---------
As in [CM13]_:

* under tension control: the Hessian of V (6 x 6) is positive definite;
* with the actuators locked: the Hessian restricted to the directions that keep every
  cable length fixed (the null space of dl/dp, of dimension 6 - n) is positive definite.

The smallest eigenvalue of each is returned as the stability margin (SI units mixing
N/m, N and N m per rad, as V is differentiated with respect to p = [x, y, z, phi, theta, chi]).

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_, Sec. 4.

.. [CM13] M. Carricato, J.-P. Merlet, "Stability analysis of underconstrained cable-driven
   parallel robots", IEEE Trans. Robotics 29(1), 2013.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from .lm import batched_lm, status_message
from .kinematics import inverse_kinematics, dl_dp
from .rotation import angles_from_rotation, canonical_angles, quaternion_to_matrix, rotation_matrix
from .statics import (
    potential,
    potential_hessian,
    reference_pose,
    wrench_residual,
    wrench_residual_jacobian,
)

__all__ = [
    "StaticSolveResult",
    "Equilibrium",
    "solve_static",
    "static_equilibria",
    "stability",
    "sample_poses",
    "select_kinematics",
]


@dataclass(frozen=True)
class StaticSolveResult:
    """Outcome of :func:`solve_static` for a batch of starts (B = batch shape; scipy's names added).

    Attributes
    ----------
    poses : (B, 6) the last iterates (also ``x``), m and rad.
    residual_max : (B,) the max-norm of J^T T - W there, N and N m (the convergence test).
    converged : (B,) bool, a zero of Eq. (9) was reached (also ``success``).
    iterations : (B,) int, steps computed.
    fun : (B, 6) J^T T - W at ``poses`` (inf where the cable model is invalid).
    status : (B,) codes of :data:`cdprlib.lm.STATUS_MESSAGES` (RESIDUAL_ZERO = 5 when converged).

    ``cost`` is 0.5 ||fun||^2 and ``message`` summarises the batch.
    """

    poses: np.ndarray
    residual_max: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    fun: np.ndarray | None = None
    status: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        """(B, 6) the poses."""
        return self.poses

    @property
    def success(self) -> np.ndarray:
        """(B,) bool, the same as ``converged``."""
        return self.converged

    @property
    def cost(self) -> np.ndarray:
        """(B,) 0.5 ||J^T T - W||^2."""
        return 0.5 * np.einsum("...i,...i->...", self.fun, self.fun)

    @property
    def message(self) -> str:
        """How many starts converged, and why the others did not (the status codes)."""
        st = np.asarray(self.status).ravel()
        codes, counts = np.unique(st, return_counts=True)
        return "; ".join(f"{c} x status {k}: {status_message(k)}" for k, c in zip(codes.tolist(), counts.tolist()))


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium of Eq. (9).

    pose (6,) canonical angles; l, sigma (n,); tension (n,) the assigned tensions;
    residual_max: max-norm of J^T T - W; stable / stable_locked and their margins
    min_eigenvalue / min_eigenvalue_locked (smallest eigenvalue of the Hessian of V, and of
    its restriction to constant cable lengths); eigenvalues (6,); potential V in J.
    """

    pose: np.ndarray
    l: np.ndarray
    sigma: np.ndarray
    tension: np.ndarray
    residual_max: float
    stable: bool
    stable_locked: bool
    min_eigenvalue: float
    min_eigenvalue_locked: float
    eigenvalues: np.ndarray
    potential: float

    def to_json(self) -> dict:
        return {
            "pose": self.pose.tolist(),
            "l": self.l.tolist(),
            "sigma": self.sigma.tolist(),
            "residual_max": float(self.residual_max),
            "stable": bool(self.stable),
            "stable_locked": bool(self.stable_locked),
            "min_eigenvalue": float(self.min_eigenvalue),
            "min_eigenvalue_locked": float(self.min_eigenvalue_locked),
            "potential": float(self.potential),
        }


def check_tensions(robot, T) -> np.ndarray:
    """T as a float array (..., n), or a ValueError: wrong count, non-finite, or <= 0 N."""
    T = np.asarray(T, dtype=float)
    if T.shape[-1:] != (robot.n,):
        raise ValueError(f"expected {robot.n} tensions (one per cable), got shape {T.shape}")
    if not np.isfinite(T).all():
        raise ValueError(f"tensions must be finite, got {T.tolist()}")
    if (T <= 0).any():
        raise ValueError(f"tensions must be > 0 N (a slack cable is not modelled), got {T.tolist()}")
    return T


def solve_static(
    robot,
    T,
    guess,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> StaticSolveResult:
    """Solve J^T T - W = 0 (Eq. 9) from each pose in ``guess`` by Levenberg-Marquardt.

    Parameters
    ----------
    robot : Robot
    T : (n,) or (B, n) tensions, N, > 0.
    guess : (B, 6) starting poses (any batch shape, or a single (6,) pose).
    tol : float
        Convergence when max ||J^T T - W|| <= tol * max(1, m g) (N, N m).
    max_iter : int

    Returns
    -------
    StaticSolveResult; converged is False where the iteration stalled, ran out of
    iterations or left the region where the cable model is valid.
    """
    T = check_tensions(robot, T)
    p = np.array(guess, dtype=float)
    if p.shape[-1:] != (6,):
        raise ValueError(f"guess must have shape (..., 6), got {p.shape}")
    batch = p.shape[:-1]
    p = p.reshape(-1, 6)
    Tb = np.broadcast_to(T, batch + (robot.n,)).reshape(-1, robot.n)

    def model(x, idx):
        kin = inverse_kinematics(robot, x, check=False)
        ok = kin.ok
        r = wrench_residual(robot, kin, Tb[idx])
        r[~ok] = np.inf
        return r, ok, (kin, idx)

    def jacobian(state, mask):
        kin, idx = state
        return wrench_residual_jacobian(robot, select_kinematics(kin, mask), Tb[idx[mask]])

    thr = tol * max(1.0, robot.mass * robot.gravity)
    out = batched_lm(model, jacobian, p, r_tol=thr, x_tol=0.0, max_iter=max_iter)
    return StaticSolveResult(
        poses=out.x.reshape(batch + (6,)),
        residual_max=np.abs(out.r).max(-1).reshape(batch),
        converged=out.converged.reshape(batch),
        iterations=out.iterations.reshape(batch),
        fun=out.r.reshape(batch + (6,)),
        status=out.status.reshape(batch),
    )


def select_kinematics(kin, mask):
    """The :class:`~cdprlib.kinematics.Kinematics` of the poses selected by a boolean ``mask`` (B,) over a flat batch."""
    if mask.all():
        return kin
    return type(kin)(**{name: getattr(kin, name)[mask] for name in _field_names(type(kin))})


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """The field names of a dataclass (looked up once per class: the static solver selects often)."""
    return tuple(f.name for f in dataclasses.fields(cls))


def stability(robot, poses, T, tol: float = 1e-9):
    """Stability of equilibria (module docstring) at ``poses`` (B, 6) under tensions T (n,), or
    T (B, n): each pose under its own tensions.

    Returns
    -------
    eig (B, 6): eigenvalues of the Hessian of V (ascending);
    eig_locked (B, 6 - n): eigenvalues of its restriction to the null space of dl/dp;
    stable, stable_locked (B,) bool: smallest eigenvalue > tol * scale, with scale the
    largest ||eigenvalue|| of the pose.
    """
    kin = inverse_kinematics(robot, poses)
    Hv = potential_hessian(robot, kin, T)
    eig = np.linalg.eigvalsh(Hv)
    G = dl_dp(kin)  # (B, n, 6)
    _, _, Vt = np.linalg.svd(G)
    N = np.swapaxes(Vt[..., robot.n:, :], -1, -2)  # (B, 6, 6-n)
    Hl = np.swapaxes(N, -1, -2) @ Hv @ N
    eig_l = np.linalg.eigvalsh(0.5 * (Hl + np.swapaxes(Hl, -1, -2)))
    scale = np.maximum(np.abs(eig).max(-1), 1e-300)
    stable = eig[..., 0] > tol * scale
    stable_l = eig_l[..., 0] > tol * scale if eig_l.shape[-1] else np.ones_like(stable)
    return eig, eig_l, stable, stable_l


def workspace_box(robot) -> tuple[np.ndarray, np.ndarray]:
    """Sampling box for positions (lower (3,), upper (3,)), m: around and below the pulleys.

    In the robot's level frame (``robot.level_rotation``, gravity along -z there; it is the
    base frame when gravity is along -z): x, y: the span of the D_i widened by a quarter
    of the span (at least 0.25 m) on each side; z: from the lowest D_i down by 1.5 times
    the horizontal span (at least 1 m). :func:`sample_poses` maps its samples to the base frame.
    """
    d = robot.d @ robot.level_rotation.T
    lo, hi = d[:, :2].min(0), d[:, :2].max(0)
    span = float(max((hi - lo).max(), 1.0 / 1.5))
    m = max(0.25 * span, 0.25)
    lower = np.array([lo[0] - m, lo[1] - m, d[:, 2].min() - 1.5 * span])
    upper = np.array([hi[0] + m, hi[1] + m, d[:, 2].min()])
    return lower, upper


def sample_poses(robot, count: int, seed: int = 0) -> np.ndarray:
    """``count`` seeded starting poses (count, 6): positions uniform in ``workspace_box(robot)``,
    orientations uniform over SO(3) (random unit quaternions), written as canonical angles."""
    rng = np.random.default_rng(seed)
    lower, upper = workspace_box(robot)
    pos = lower + (upper - lower) * rng.random((count, 3))
    pos = pos @ robot.level_rotation  # level frame -> base frame: Q^T pos
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = quaternion_to_matrix(q)
    return np.concatenate([pos, angles_from_rotation(R)], axis=1)


def _merge(poses: np.ndarray, tol: float) -> np.ndarray:
    """Indices of distinct poses (first of each cluster); same rotation counts as the same pose.

    Greedy in index order: a pose is kept unless it is within ``tol`` (position, m, and
    rotation, rad) of a pose kept before it. Done one cluster at a time: the first pose
    not yet placed is kept and takes every later unplaced pose within ``tol`` of it, which
    keeps the same poses (a pose is taken by the first kept pose near it, and every pose
    kept before it was placed before it).
    """
    B = poses.shape[0]
    R = rotation_matrix(poses[:, 3:])
    placed = np.zeros(B, dtype=bool)
    keep: list[int] = []
    while not placed.all():
        i = int(np.argmin(placed))
        keep.append(i)
        rest = np.flatnonzero(~placed)
        dR = R[rest] - R[i]
        angle = 2.0 * np.arcsin(np.clip(np.sqrt(np.einsum("bij,bij->b", dR, dR)) / (2.0 * np.sqrt(2.0)), 0.0, 1.0))
        same = (np.abs(poses[rest, :3] - poses[i, :3]).max(1) <= tol) & (angle <= tol)
        placed[rest[same]] = True
        placed[i] = True
    return np.array(keep, dtype=int)


def static_equilibria(
    robot,
    T,
    starts: int = 400,
    seed: int = 0,
    tol: float = 1e-10,
    merge_tol: float = 1e-6,
    max_iter: int = 100,
    guesses=None,
) -> list[Equilibrium]:
    """All equilibria of Eq. (9) found by a seeded multi-start, stable ones first.

    Parameters
    ----------
    robot : Robot
    T : (n,) assigned tensions, N, > 0.
    starts : number of random starting poses (:func:`sample_poses`), plus the hanging
        reference pose and any ``guesses`` (k, 6).
    seed : seed of the starting poses; the result is a deterministic function of it.
    tol : convergence tolerance of :func:`solve_static`.
    merge_tol : poses closer than this (m, and rad of rotation) are one equilibrium.

    Returns
    -------
    list of :class:`Equilibrium`, sorted: stable under tension control first, then stable
    with locked actuators, then by potential energy (lowest first).
    """
    T = check_tensions(robot, T)
    if T.ndim != 1:
        raise ValueError("static_equilibria takes one tension vector of shape (n,)")
    if starts < 0:
        raise ValueError("starts must be >= 0")
    P = [reference_pose(robot)[None], sample_poses(robot, starts, seed)]
    if guesses is not None:
        P.insert(0, np.asarray(guesses, dtype=float).reshape(-1, 6))
    P = np.concatenate(P)
    sol = solve_static(robot, T, P, tol=tol, max_iter=max_iter)
    good = sol.converged
    if not good.any():
        return []
    poses = sol.poses[good]
    poses = np.concatenate([poses[:, :3], canonical_angles(poses[:, 3:])], axis=1)
    # Gimbal lock makes the angle representation and H degenerate: drop such points.
    poses = poses[np.abs(np.cos(poses[:, 4])) > 1e-6]
    if poses.shape[0] == 0:
        return []
    poses = poses[_merge(poses, merge_tol)]
    kin = inverse_kinematics(robot, poses)
    res = np.abs(wrench_residual(robot, kin, T)).max(-1)
    eig, eig_l, st, st_l = stability(robot, poses, T)
    V = potential(robot, kin, T)
    out = [
        Equilibrium(
            pose=poses[i],
            l=kin.l[i],
            sigma=kin.sigma[i],
            tension=T.copy(),
            residual_max=float(res[i]),
            stable=bool(st[i]),
            stable_locked=bool(st_l[i]),
            min_eigenvalue=float(eig[i, 0]),
            min_eigenvalue_locked=float(eig_l[i, 0]) if eig_l.shape[-1] else float("inf"),
            eigenvalues=eig[i],
            potential=float(V[i]),
        )
        for i in range(poses.shape[0])
    ]
    out.sort(key=lambda e: (not e.stable, not e.stable_locked, e.potential))
    return out

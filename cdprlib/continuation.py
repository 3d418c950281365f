r"""The equilibria followed through tension set-points: the start pose and the continuation (Sec. 4).

Both the simulated acquisition (:mod:`cdprlib.acquisition`) and the guess of Eq. (29)
(:mod:`cdprlib.calibration.guess`) need the same two things: the start pose, the unique
stable equilibrium of Eq. (9) for the start tensions T0 (:func:`start_equilibrium`), and
the equilibria the platform reaches quasi-statically as the set-points change, each from
the previous one (:func:`follow_equilibria`).

Continuation
------------
From an equilibrium p at tensions T_a, the equilibrium at T_b is predicted to first order
by differentiating Eq. (9) with respect to p and T,

.. math:: K(p, T_a)\,\delta p + J(p)^T (T_b - T_a) = 0,

with K the derivative of J^T T - W with T held fixed (:func:`cdprlib.statics.wrench_residual_jacobian`),
then corrected by :func:`cdprlib.equilibria.solve_static`. The step is accepted when the
corrector converges and moves the pose by at most half the predicted step (the error of a
first-order prediction shrinks quadratically with the step; a much larger correction means
the solver landed on another branch). Otherwise the tension increment is halved, down to
2^-max_halvings of the increment (after a success it may double again). A set-point whose
equilibrium cannot be reached this way is *lost* (a fold of the equilibrium branch: the
real platform would jump), and that is an error that names k; so is a reached equilibrium
that is not stable under tension control.

The continuation is sequential, its static solves are not: :func:`follow_equilibria`
makes candidate equilibria for every set-point at once, checks every step k - 1 -> k of
the continuation at once (the same predictor, corrector and test, from candidate k - 1),
and takes the sequential path only for a set-point whose step fails (its docstring says how).

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_, Sec. 4.
"""

from __future__ import annotations

import functools

import numpy as np

from .equilibria import solve_static, stability, static_equilibria
from .progress import progress_bar
from .kinematics import inverse_kinematics
from .statics import geometric_jacobian, wrench_residual_jacobian

__all__ = [
    "AcquisitionError",
    "tension_vector",
    "start_equilibrium",
    "clear_start_cache",
    "START_CACHE_SIZE",
    "follow_equilibria",
    "SAME_EQUILIBRIUM_TOL",
    "tangent_step",
    "accepted_step",
]


class AcquisitionError(ValueError):
    """A failure of the simulated acquisition or of a continuation.

    Attributes
    ----------
    k : int or None
        The set-point index (0 = the start) where it happened, when there is one.
    """

    def __init__(self, message: str, k: int | None = None) -> None:
        super().__init__(message)
        self.k = k


def tension_vector(T, name: str, n: int | None = None) -> np.ndarray:
    """``T`` as a float vector (n,) of positive, finite tensions (N); ValueError naming ``name`` otherwise."""
    arr = np.asarray(T, dtype=float)
    if arr.ndim != 1 or arr.size == 0 or (n is not None and arr.shape != (n,)):
        want = f"{n} values" if n is not None else "a vector of one value per cable"
        raise ValueError(f"{name} must be {want}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if (arr <= 0).any():
        raise ValueError(f"{name} must be > 0 N (a slack cable is not modelled), got {arr.tolist()}")
    return arr

#: At most this many start poses are kept by :func:`start_equilibrium` (the least recently used go first).
START_CACHE_SIZE = 64


class _StartProblem:
    """The multi-start of :func:`start_equilibrium` as a hashable key: every number of the
    robot that enters Eq. (9) (not its name or source), T0 and the arguments, as bytes."""

    def __init__(self, robot, T0: np.ndarray, starts: int, seed: int, tol: float) -> None:
        self.robot, self.T0, self.starts, self.seed, self.tol = robot, T0, int(starts), int(seed), float(tol)
        arrays = (robot.d, robot.frames, robot.radius, robot.attachment, robot.center_of_mass, robot.gravity_vector,
                  np.array([robot.mass, tol]), T0)
        self.key = tuple(np.ascontiguousarray(a, dtype=float).tobytes() for a in arrays) + (self.starts, self.seed)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, _StartProblem) and self.key == other.key


@functools.lru_cache(maxsize=START_CACHE_SIZE)
def _unique_stable(problem: _StartProblem) -> np.ndarray:
    """The unique stable equilibrium of the multi-start, read-only (6,); kept by the cache
    (``functools.lru_cache``: thread-safe; an error is raised each time, never kept)."""
    robot, T0, starts = problem.robot, problem.T0, problem.starts
    eqs = static_equilibria(robot, T0, starts=starts, seed=problem.seed, tol=problem.tol)
    stable = [e for e in eqs if e.stable]
    if not stable:
        raise AcquisitionError(
            f"k = 0: no stable equilibrium for T0 = {T0.tolist()} N ({len(eqs)} equilibria found from "
            f"{starts} seeded starts, none stable); choose another T0", k=0)
    if len(stable) > 1:
        listing = "; ".join(str(np.round(e.pose, 4).tolist()) for e in stable)
        raise AcquisitionError(
            f"k = 0: {len(stable)} stable equilibria for T0 = {T0.tolist()} N ({listing}): the start pose is "
            "ambiguous; pass the start pose (start_pose=, --start-pose) or choose a T0 with a unique stable "
            "equilibrium (Sec. 4)", k=0)
    p0 = stable[0].pose.copy()
    p0.flags.writeable = False
    return p0


def clear_start_cache() -> None:
    """Forget the start poses :func:`start_equilibrium` has kept, so that the next call runs its
    multi-start again (the benchmarks time that "cold" call this way)."""
    _unique_stable.cache_clear()


def start_equilibrium(robot, T0, start_pose=None, starts: int = 400, seed: int = 0, tol: float = 1e-10) -> np.ndarray:
    """The start pose p0 for the start tensions T0 (Sec. 4), shape (6,).

    Without ``start_pose``: the unique stable (tension-control) equilibrium of Eq. (9) found
    by :func:`cdprlib.equilibria.static_equilibria` (``starts``, ``seed``). No stable one is
    an error; several are an error too, listing them, unless ``start_pose`` picks one.
    With ``start_pose`` (6,): the equilibrium that :func:`solve_static` reaches from it,
    which must be stable.

    Sec. 4 computes this pose "off-line and just once" for a robot and its T0. So does this
    function: the multi-start (tens of milliseconds, the same at every lam) runs once per
    process for the same robot numbers (geometry, mass, gravity), T0, ``starts``, ``seed``
    and ``tol``, and later calls return a copy of the pose it found (the same bits: the
    multi-start is a deterministic function of these); at most :data:`START_CACHE_SIZE`
    poses are kept. Errors are not kept: an ambiguous T0 raises every time.
    :func:`clear_start_cache` forgets the kept poses.

    Raises
    ------
    AcquisitionError (a ValueError) with k = 0.
    """
    T0 = tension_vector(T0, "T0", robot.n)
    if start_pose is None:
        return _unique_stable(_StartProblem(robot, T0, starts, seed, tol)).copy()
    guess = np.asarray(start_pose, dtype=float)
    if guess.shape != (6,) or not np.isfinite(guess).all():
        raise ValueError(f"start pose must be 6 finite numbers [x, y, z, phi, theta, chi], got shape {guess.shape}")
    sol = solve_static(robot, T0, guess[None], tol=tol)
    if not bool(sol.converged[0]):
        raise AcquisitionError(
            f"k = 0: no equilibrium for T0 = {T0.tolist()} N found from the start pose {guess.tolist()}"
            f" (residual {float(sol.residual_max[0]):.3e} after {int(sol.iterations[0])} iterations)", k=0)
    p = sol.poses[0]
    _, _, st, _ = stability(robot, p[None], T0)
    if not bool(st[0]):
        raise AcquisitionError(
            f"k = 0: the equilibrium {np.round(p, 6).tolist()} reached from the start pose is not stable "
            f"under tension control for T0 = {T0.tolist()} N", k=0)
    return p


def tangent_step(robot, P, T_from, T_to) -> np.ndarray:
    """First-order predictor steps dp (B, 6) from equilibria P (B, 6) at T_from to T_to (B, n):
    K(p, T_from) dp + J(p)^T (T_to - T_from) = 0 (module docstring); zero where K is singular."""
    kin = inverse_kinematics(robot, P, check=False)
    Kmat = wrench_residual_jacobian(robot, kin, T_from)
    rhs = np.einsum("bni,bn->bi", geometric_jacobian(kin), T_to - T_from)
    try:
        return -np.linalg.solve(Kmat, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.zeros_like(rhs)
        for b in range(rhs.shape[0]):
            try:
                out[b] = -np.linalg.solve(Kmat[b], rhs[b])
            except np.linalg.LinAlgError:
                pass
        return out


def accepted_step(sol, pred, dp) -> np.ndarray:
    """The continuation's test of a step (module docstring): converged, and moved by at most
    half the predicted step from the prediction (else the solver landed on another branch)."""
    moved = np.abs(sol.poses - pred).max(-1)
    return sol.converged & (moved <= 0.5 * np.abs(dp).max(-1) + 1e-9)


def _continuation_step(robot, p, Ta, Tb, k, tol, max_halvings, what) -> np.ndarray:
    """The equilibrium for Tb reached from the equilibrium p for Ta, one sub-step at a time:
    the sequential continuation (module docstring), the fallback of :func:`follow_equilibria`.
    Raises AcquisitionError naming k when the equilibrium is lost."""
    frac, done = 1.0, 0.0
    min_frac = 0.5 ** max_halvings
    while done < 1.0:
        step = min(frac, 1.0 - done)
        T_from = Ta + done * (Tb - Ta)
        T_to = Tb if done + step >= 1.0 else Ta + (done + step) * (Tb - Ta)
        dp = tangent_step(robot, p[None], T_from[None], T_to[None])
        pred = p[None] + dp
        sol = solve_static(robot, T_to, pred, tol=tol)
        if bool(accepted_step(sol, pred, dp)[0]):
            p = sol.poses[0]
            done += step
            if done >= 1.0 - 1e-15:
                done = 1.0
            frac = min(1.0, 2.0 * step)  # let the step grow back
        elif step / 2.0 < min_frac * (1.0 - 1e-12):
            # every accepted sub-step is >= min_frac, so this loop ends
            raise AcquisitionError(
                f"k = {k}: the equilibrium was lost between {what}s k = {k - 1} and k = {k} "
                f"(T from {Ta.tolist()} to {Tb.tolist()} N; continuation failed at "
                f"{done:.4f} of the way even with the step halved {max_halvings} times: the "
                "equilibrium branch folds or leaves the region where the cable model holds)",
                k=k,
            )
        else:
            frac = step / 2.0
    return p


#: Two equilibria closer than this (max over the coordinates, m and rad) are the same one
#: (:func:`follow_equilibria`: a candidate equals the pose the chain reached).
SAME_EQUILIBRIUM_TOL = 1e-7
#: After this many rows in a row off the candidates, :func:`follow_equilibria` makes new
#: candidates from the pose reached.
_REBUILD_AFTER = 4


#: Iterations allowed to the corrector of a step of :func:`_homotopy` (candidates only).
_HOMOTOPY_ITER = 8
#: Sweeps of :func:`_chain` that replace a candidate by the corrector from its predecessor.
_SWEEPS = 8


def _steps(robot, T, prev, rows, tol):
    """The continuation's full steps to the set-points ``rows`` from the poses ``prev`` (B, 6)
    (equilibria for T[rows - 1]), batched: (corrected poses (B, 6), passed (B,)). Rows whose
    set-point equals the previous one keep the pose and pass; a NaN pose fails."""
    same = (T[rows] == T[rows - 1]).all(-1)
    live = np.isfinite(prev).all(-1) & ~same
    q = np.array(prev, dtype=float)
    ok = same & np.isfinite(prev).all(-1)
    if live.any():
        r = rows[live]
        dp = tangent_step(robot, prev[live], T[r - 1], T[r])
        pred = prev[live] + dp
        sol = solve_static(robot, T[r], pred, tol=tol)
        q[live] = sol.poses
        ok[live] = accepted_step(sol, pred, dp)
    return q, ok


def _homotopy(robot, T_base, base, T_to, tol, max_halvings):
    """Equilibria for the set-points T_to (B, n), each by continuation along the straight line
    from T_base (n,) (where ``base`` is the equilibrium), all B at once: every round takes one
    batched predictor-corrector step on each row not yet there, halving a row's step when it
    fails the continuation's test and doubling it after a success. (B, 6), NaN for a row whose
    step fell below 2**-max_halvings of its way."""
    B = T_to.shape[0]
    P = np.tile(np.asarray(base, float), (B, 1))
    tau = np.zeros(B)
    frac = np.ones(B)
    dead = np.zeros(B, dtype=bool)
    dT = T_to - T_base
    min_frac = 0.5 ** max_halvings
    while True:
        act = np.flatnonzero((tau < 1.0) & ~dead)
        if act.size == 0:
            break
        s = np.minimum(frac[act], 1.0 - tau[act])
        end = tau[act] + s >= 1.0 - 1e-15
        T_from = T_base + tau[act, None] * dT[act]
        T_step = np.where(end[:, None], T_to[act], T_base + (tau[act] + s)[:, None] * dT[act])
        dp = tangent_step(robot, P[act], T_from, T_step)
        pred = P[act] + dp
        # a step whose corrector needs many iterations lands far from its prediction and
        # would fail the test anyway: it is halved after _HOMOTOPY_ITER instead
        sol = solve_static(robot, T_step, pred, tol=tol, max_iter=_HOMOTOPY_ITER)
        acc = accepted_step(sol, pred, dp)
        i = act[acc]
        P[i] = sol.poses[acc]
        tau[i] = np.where(end[acc], 1.0, tau[i] + s[acc])
        frac[i] = np.minimum(1.0, 2.0 * s[acc])
        j = act[~acc]
        frac[j] = s[~acc] / 2.0
        dead[j[frac[j] < min_frac * (1.0 - 1e-12)]] = True
    P[dead] = np.nan
    return P


def _chain(robot, T, base, k0, tol, max_halvings):
    """Candidates and the batched check of the steps k0..K (see :func:`follow_equilibria`).

    Returns cand (K + 1, 6), q (K + 1, 6) and ok (K + 1,), meaningful for rows k >= k0:
    cand[k] an equilibrium for T[k] (NaN if none was found), q[k] the corrector of the full
    step of the continuation from cand[k - 1] (from ``base``, the equilibrium for T[k0 - 1],
    for k0) and ok[k] whether that step passes the continuation's test.
    """
    K = T.shape[0] - 1
    rows = np.arange(k0, K + 1)
    cand = np.full((K + 1, 6), np.nan)
    q = np.full((K + 1, 6), np.nan)
    ok = np.zeros(K + 1, dtype=bool)
    # 1. candidates: each distinct set-point reached along the straight line from T[k0 - 1]
    uniq, inverse = np.unique(T[rows], axis=0, return_inverse=True)
    cand[rows] = _homotopy(robot, T[k0 - 1], base, uniq, tol, max_halvings)[inverse.ravel()]

    def prev_of(r):
        p = cand[r - 1].copy()
        p[r == k0] = base
        return p

    # 2. every step k - 1 -> k from the candidates, batched
    q[rows], ok[rows] = _steps(robot, T, prev_of(rows), rows, tol)
    # 3. where a step passed but lands elsewhere than the candidate (another branch, or
    # none), the landing point is the better candidate: take it and check the next step
    # again (a few sweeps, each on those rows only)
    for _ in range(_SWEEPS):
        off = rows[ok[rows] & ~(np.abs(q[rows] - cand[rows]).max(-1) <= SAME_EQUILIBRIUM_TOL)]
        if off.size == 0:
            break
        cand[off] = q[off]
        nxt = off[off < K] + 1
        if nxt.size == 0:
            break
        q[nxt], ok[nxt] = _steps(robot, T, prev_of(nxt), nxt, tol)
    return cand, q, ok


def follow_equilibria(
    robot,
    T,
    start_pose,
    tol: float = 1e-10,
    max_halvings: int = 10,
    what: str = "set-point",
    progress: bool = False,
    batched: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Follow the equilibria of Eq. (9) through the set-points ``T`` quasi-statically.

    Each equilibrium is the one the continuation from the previous one reaches
    (predictor-corrector, see the module docstring), and each is checked stable under
    tension control.

    Parameters
    ----------
    T : (K + 1, n) set-points, N; row 0 belongs to ``start_pose``.
    start_pose : (6,) an equilibrium for T[0] (not re-solved).
    tol : tolerance of :func:`cdprlib.equilibria.solve_static`.
    max_halvings : the smallest sub-step is 2**-max_halvings of a set-point increment;
        an equilibrium that needs a smaller one counts as lost.
    what : how messages call the rows ("set-point", "guess set-point", ...).
    progress : a progress bar over the set-points on stderr (tqdm); off by default.
    batched : True (default): the static solves of all the set-points at once (below);
        False: the continuation one set-point after the other, every step by the fallback.

    Returns
    -------
    poses : (K + 1, 6) the equilibria (row 0 is ``start_pose``).
    margin : (K + 1,) smallest eigenvalue of the Hessian of V (stability margin).

    Raises
    ------
    AcquisitionError naming k, when an equilibrium is lost or unstable.

    Notes
    -----
    The continuation is sequential by nature (each pose starts from the previous one);
    its static solves are not. Batched: (1) candidates for every set-point, one batched
    solve of Eq. (9) from the first-order prediction made at the start; (2) every step of
    the continuation checked at once: the prediction from candidate k - 1 to set-point k,
    corrected (one batched solve) and tested as the continuation tests a full step
    (converged, and within half the predicted step of the prediction). Then, in order of
    k, the pose of row k is that corrected one when the step passed and candidate k - 1
    is the pose the chain reached for k - 1 (within :data:`SAME_EQUILIBRIUM_TOL`): the
    very step the sequential continuation takes, from the same pose to solver precision.
    A row that fails is taken by the sequential continuation (sub-steps, halvings) from the
    pose reached; when the chain has left the candidates for a few rows, new candidates
    are made from where it is. So the equilibria are the sequential continuation's (the
    tests compare both), and every error it reports (lost, unstable) is reported, naming k.
    """
    T = np.asarray(T, dtype=float)
    if T.ndim != 2 or T.shape[1] != robot.n:
        raise ValueError(f"set-points must have shape (K + 1, {robot.n}), got {T.shape}")
    p = np.asarray(start_pose, dtype=float).reshape(6).copy()
    K = T.shape[0] - 1
    poses = np.empty((K + 1, 6))
    poses[0] = p
    bar = progress_bar(progress, f"continuation over the {what}s", what.split()[-1], total=K)
    same = np.zeros(K + 1, dtype=bool)
    same[1:] = (T[1:] == T[:-1]).all(-1)
    try:
        k, k0, off = 1, 1, 0
        cand = q = ok = match = None
        while k <= K:
            if batched and (cand is None or off >= _REBUILD_AFTER):
                cand, q, ok = _chain(robot, T, poses[k - 1], k, tol, max_halvings)
                match = np.abs(cand - q).max(-1) <= SAME_EQUILIBRIUM_TOL
                k0, off = k, 0
            if cand is not None and (k == k0 or np.abs(cand[k - 1] - poses[k - 1]).max() <= SAME_EQUILIBRIUM_TOL):
                # the run of rows k..f-1 the chain gives: each step passed, from the candidate
                # before it, which is where the run had arrived
                good = ok[k:] & np.concatenate([[True], match[k:-1]])
                f = k + (int(np.argmin(good)) if not good.all() else good.size)
                if f > k:
                    run = np.arange(k, f)
                    # a repeated set-point keeps the pose (as the sequential continuation does)
                    src = np.maximum.accumulate(np.where(same[run], 0, run))
                    poses[run] = np.where((src >= k)[:, None], q[np.maximum(src, k)], poses[k - 1])
                    bar.update(f - k)
                    k, off = f, 0
                    continue
            if same[k]:
                poses[k] = poses[k - 1]
            else:
                poses[k] = _continuation_step(robot, poses[k - 1], T[k - 1], T[k], k, tol, max_halvings, what)
                off = 0 if cand is not None and np.abs(cand[k] - poses[k]).max() <= SAME_EQUILIBRIUM_TOL \
                    else off + 1
            k += 1
            bar.update(1)
    finally:
        bar.close()
    eig, _, stable, _ = stability(robot, poses, T)
    if not stable.all():
        k = int(np.flatnonzero(~stable)[0])
        raise AcquisitionError(
            f"k = {k}: the equilibrium for {what} k = {k} (T = {T[k].tolist()} N, pose "
            f"{np.round(poses[k], 6).tolist()}) is not stable under tension control (smallest "
            f"Hessian eigenvalue {eig[k, 0]:.4g})",
            k=k,
        )
    return poses, eig[:, 0]

r"""A guess that needs no tension: a seeded multi-start over the start pose (``guess="search"``).

The calibration (Eq. 21) uses no tension (footnote 3 of [IMC19]_): the tensions only lead
the platform to its poses. The guess of Eq. (29) does use them, to compute the equilibria
the set-points should reach; a log whose T columns are not cable tensions in newtons (a
controller's torques in per mille, say) cannot give it. This module builds a guess from
the measured increments alone.

Start poses (:func:`sample_start_poses`)
----------------------------------------
Poses where the platform can hang: stable equilibria of Eq. (9) for random tension
vectors (each T_i = m g e^u, u uniform over ln :data:`TENSION_RANGE`), drawn with a seed.
They lie below the pulleys along gravity (``robot.gravity_vector``, whatever its
direction), with every cable pulling and the orientation the platform takes there. These
tensions are a way to draw poses, not data: the log's T columns are never read. (Poses
drawn in a box were tried first: most of them are places where the platform cannot hang,
and far fewer of them led to the truth.)

One start
---------
A start pose p0 gives sigma^0 and l^0 by the inverse kinematics at p0, and every pose p_k
starts at p0. Eq. (21) is solved from there first on :data:`STAGE1_SETS` measurement sets
spread evenly over the log (stage 1: a small problem, identifiable already, whose solution
is close to the full one), then on every set (stage 2: each pose p_k starts at the stage-1
pose of the nearest set). Solving Eq. (15) for each p_k from p0 instead, with the
sigma^0 + Delta sigma*_k and l^0 + Delta l*_k of the start, was tried: on the 4-cable
example it lands on other solutions of Eq. (15).

The search (:func:`search_guess`)
---------------------------------
Every start is solved at once by the calibration's own damped Gauss-Newton iteration,
:func:`cdprlib.calibration.solver.arrow_least_squares` (Schur complement of the arrow
structure of Eq. 22, Armijo line search), batched over the starts in numpy, one damping
factor and one line search per start (:func:`solve_starts`). The stage-1 solutions that
converged are grouped into distinct minima (the same minimum: sigma^0 within
:data:`SAME_MINIMUM_TOL` rad and l^0 within :data:`SAME_MINIMUM_TOL` m); the lowest
:data:`STAGE2_MINIMA` go to stage 2, whose solutions are grouped again. Of these, the
lowest *admissible* minimum is chosen (every tension of Eq. (12) positive at its start
pose, from Eq. (15), and at its poses; :func:`choose_minimum`); a lower one that is not
admissible is skipped, and said. The chosen solution is the guess that
:func:`cdprlib.calibration.calibrate` then solves as usual (the method, Jacobian, weights
and loss asked for); what the search found is its :class:`SearchSummary`. Deterministic
for a given seed.

With ``guess="pose"`` (:func:`pose_guess`) the same runs from one given start pose.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..equilibria import solve_static, stability
from ..fgs import wrap_angle
from ..kinematics import inverse_kinematics
from ..io.logs import MeasurementLog
from ..rotation import angles_from_rotation, canonical_angles, rotation_distance
from .guess import CalibrationGuess
from .problem import CalibrationProblem, check_log
from .solver import arrow_least_squares
from .start_pose import start_pose as solve_start_pose

__all__ = ["SearchError",
           "SEARCH_STARTS", "SAME_MINIMUM_TOL", "TENSION_RANGE", "STAGE1_SETS", "STAGE2_MINIMA", "SearchSummary",
           "SEARCH_MAX_ITER", "SEARCH_FTOL", "SEARCH_XTOL", "SEARCH_GTOL", "sample_start_poses", "solve_starts",
           "admissible_minimum", "choose_minimum", "search_guess", "pose_guess"]

class SearchError(ValueError):
    """The search found no answer to start from (no start converged): not bad input, but no
    result (the command line's exit status 1)."""


#: Default number of start poses of the search.
SEARCH_STARTS = 32
#: Two solutions are the same minimum when their sigma^0 agree within this (rad) and their
#: l^0 within this (m).
SAME_MINIMUM_TOL = 1e-4
#: The range of the random tensions of :func:`sample_start_poses`, in units of m g.
TENSION_RANGE = (0.1, 3.0)
#: Measurement sets of the first stage of the search (spread evenly over the log).
STAGE1_SETS = 12
#: Distinct minima of the first stage solved again with all the sets.
STAGE2_MINIMA = 4
#: Iterations of the batched solve allowed per start.
SEARCH_MAX_ITER = 60
#: Termination of the batched solve (as in scipy's least_squares; the chosen solution is
#: then solved again by calibrate with its own tolerances).
SEARCH_FTOL = SEARCH_XTOL = 1e-10
SEARCH_GTOL = 1e-12


@dataclass(frozen=True)
class SearchSummary:
    """What the search of :func:`search_guess` found.

    Attributes
    ----------
    starts : start poses tried (those :func:`sample_start_poses` drew, plus ``start_pose`` if
        one was given).
    converged : starts whose solve of Eq. (21) converged.
    reached_best : converged starts that reached the chosen minimum (within ``tolerance``).
    tolerance : :data:`SAME_MINIMUM_TOL` (rad for sigma^0, m for l^0).
    minima : distinct minima found: those of the full problem (stage 2), plus the stage-1
        minima above the lowest :data:`STAGE2_MINIMA` (not solved with every set).
    best_cost : the chosen minimum's cost 0.5 ||G||^2 (weighted as the problem).
    next_best_cost : the lowest cost of another distinct minimum, or None if there is none.
    next_best_p0_distance : the distance between its start pose (Eq. 15) and the chosen one:
        positions, m (None if there is none).
    next_best_p0_angle : the same for the orientations, rad (geodesic angle).
    skipped_inadmissible : lower minima skipped because some tension of Eq. (12) is not
        positive there (0: the chosen minimum is the lowest).
    admissible : the chosen minimum is admissible (False only when none is).
    seed : the seed of the start poses.
    """

    starts: int
    converged: int
    reached_best: int
    tolerance: float
    minima: int
    best_cost: float
    next_best_cost: float | None
    next_best_p0_distance: float | None
    next_best_p0_angle: float | None
    skipped_inadmissible: int
    admissible: bool
    seed: int

    def to_json(self) -> dict:
        """The attributes as strict JSON data (None for what is not finite)."""
        def num(v):
            return None if v is None or not math.isfinite(float(v)) else float(v)

        return {"starts": int(self.starts), "converged": int(self.converged), "reached_best": int(self.reached_best),
                "tolerance": float(self.tolerance), "minima": int(self.minima), "best_cost": num(self.best_cost),
                "next_best_cost": num(self.next_best_cost),
                "next_best_p0_distance": num(self.next_best_p0_distance),
                "next_best_p0_angle": num(self.next_best_p0_angle),
                "skipped_inadmissible": int(self.skipped_inadmissible), "admissible": bool(self.admissible),
                "seed": int(self.seed)}


def sample_start_poses(robot, count: int, seed: int = 0) -> np.ndarray:
    """``count`` seeded start poses (count, 6) where the platform can hang, for the search.

    Each is a stable equilibrium of Eq. (9) (:func:`cdprlib.equilibria.solve_static`,
    :func:`cdprlib.equilibria.stability`) for a random tension vector, T_i = m g exp(u_i)
    with u_i uniform between the logarithms of the two ends of :data:`TENSION_RANGE`: a way to
    draw poses in the static workspace (below the pulleys along ``robot.gravity_vector``,
    every cable pulling, the orientation the platform takes there). These tensions are
    drawn, not read from any log. Each solve starts from a level pose (z' against gravity)
    below the centroid of the D_i by half their span along gravity; vectors whose
    equilibrium is not found or not stable are drawn again (in rounds, so the result is a
    deterministic function of the seed). Fewer than ``count`` poses come back only if 20
    rounds did not find enough.
    """
    if count <= 0:
        return np.zeros((0, 6))
    rng = np.random.default_rng(seed)
    L = robot.level_rotation.T  # level frame -> base frame: e_z to the up direction -g/|g|
    d = robot.d @ L  # the D_i in the level frame (third coordinate: height)
    span = float(max(np.ptp(d[:, :2], axis=0).max(), 0.5))
    c = np.array([d[:, 0].mean(), d[:, 1].mean(), d[:, 2].min() - 0.5 * span]) @ L.T
    start = np.concatenate([c, angles_from_rotation(L)])
    mg = robot.mass * robot.gravity
    lo, hi = np.log(TENSION_RANGE[0]), np.log(TENSION_RANGE[1])
    found: list = []
    have = 0
    for _ in range(20):
        T = mg * np.exp(rng.uniform(lo, hi, (2 * count, robot.n)))
        with np.errstate(all="ignore"):
            sol = solve_static(robot, T, np.tile(start, (2 * count, 1)))
            good = sol.converged.copy()
            if good.any():
                _, _, stable, _ = stability(robot, sol.poses[good], T[good])
                good[np.flatnonzero(good)[~stable]] = False
        found.append(sol.poses[good])
        have += int(good.sum())
        if have >= count:
            break
    P = np.concatenate(found)[:count]
    return np.concatenate([P[:, :3], canonical_angles(P[:, 3:])], axis=1)


def pose_guess(robot, log: MeasurementLog, p0, problem=None, split=None) -> tuple[CalibrationGuess, SearchSummary]:
    """The tension-free guess from one start pose ``p0`` (6,): the search of
    :func:`search_guess` with that start alone (module docstring).

    Raises ValueError when p0 is not 6 finite numbers or the solve from it does not converge.
    """
    guess, summary = search_guess(robot, log, starts=0, start_pose=p0, problem=problem, split=split)
    return dataclasses.replace(guess, source="pose"), summary


# ------------------------------------------------------------------ the batched solve

def _evaluate(problem: CalibrationProblem, s, P):
    """(r (b, lam, m) weighted, states, ok (b,)) at b points (s (b, 2n), P (b, lam, 6)).

    ``states`` is one :class:`~cdprlib.calibration.state.PoseState` of all the b lam poses
    when the model is defined at every point, else a list of b pose blocks (None where it is
    not); r is inf where it is not defined."""
    b, lam = P.shape[0], problem.lam
    st = problem.evaluate(P.reshape(-1, 6))
    if st is not None:
        r = problem.residual_at(s, st, check=False)
        ok = np.isfinite(r).all((1, 2))
        return r, st, ok
    ok = np.zeros(b, dtype=bool)
    r = np.full((b, lam, problem.m), np.inf)
    states: list = [None] * b
    # some point is outside the model's domain: the points where every cable can be
    # modelled, then halves of them until the bad ones are found (J_a singular: rare)
    valid = np.flatnonzero(inverse_kinematics(problem.robot, P.reshape(-1, 6), check=False).valid
                           .reshape(b, -1).all(1))
    todo = [valid] if valid.size else []
    while todo:
        g = todo.pop()
        st = problem.evaluate(P[g].reshape(-1, 6))
        if st is not None:
            r[g] = problem.residual_at(s[g], st, check=False)
            ok[g] = np.isfinite(r[g]).all((1, 2))
            B = _blocks(problem, st, g.size)
            for j, i in enumerate(g):
                states[i] = B[j]
        elif g.size > 1:
            todo += [g[: g.size // 2], g[g.size // 2:]]
    return r, states, ok


def _blocks(problem, states, b):
    """The pose blocks B (b, lam, m, 6) of Eq. (22), weighted, from :func:`_evaluate`'s states."""
    lam, m = problem.lam, problem.m
    if isinstance(states, list):  # per point: blocks already made, or None
        return np.stack([np.zeros((lam, m, 6)) if st is None else st for st in states])
    B = problem.pose_block(states, weighted=False).reshape(b, lam, m, 6)
    if problem.w is not None:
        B = B * problem.w[..., None]
    return B


def solve_starts(problem: CalibrationProblem, s, P, max_iter: int = SEARCH_MAX_ITER):
    """Solve Eq. (21) of ``problem`` (the paper's sensors) from S starting points (s (S, 2n), P (S, lam, 6))
    at once: :func:`cdprlib.calibration.solver.arrow_least_squares` over the points, each
    with its own damping (starting at 1e-3: the starts are far from a minimum), line search
    and termination (:data:`SEARCH_FTOL`, :data:`SEARCH_XTOL`, :data:`SEARCH_GTOL`, at most
    ``max_iter`` steps). Returns (s, P, cost (S,), status (S,)) with the status codes of
    :mod:`cdprlib.lm` (> 0 converged)."""
    def model(sb, Pb, idx):
        r, states, ok = _evaluate(problem, sb, Pb)
        return r, ok, states

    def blocks(states, mask):
        return problem.A, _blocks(problem, states, mask.size)[mask], np.ones(int(mask.sum()), bool)

    res = arrow_least_squares(model, blocks, s, P, ftol=SEARCH_FTOL, xtol=SEARCH_XTOL, gtol=SEARCH_GTOL,
                              max_iter=max_iter, mu0=1e-3)
    return res.s, res.P, res.cost, res.status


# ------------------------------------------------------------------ choosing the minimum

def admissible_minimum(problem: CalibrationProblem, p0, poses) -> bool:
    """Whether a solution is admissible: every tension of Eq. (12) at the start pose p0 (6,)
    and at the poses (lam, 6) is positive (as ``CalibrationResult.admissible``)."""
    st = problem.evaluate(np.vstack([np.asarray(p0, float)[None], np.asarray(poses, float)]))
    return bool(st is not None and np.isfinite(st.T).all() and (st.T > 0).all())


def choose_minimum(costs, admissible) -> tuple[int, int]:
    """Which of distinct minima to take: (index, how many lower ones were skipped).

    ``costs`` (M,) and ``admissible`` (M,) describe M distinct minima in any order. The
    lowest-cost admissible one is taken, and the lower inadmissible ones counted as
    skipped; when none is admissible, the lowest is taken (and nothing counted). ValueError
    when there is none.
    """
    costs = np.asarray(costs, float)
    admissible = np.asarray(admissible, bool)
    if costs.size == 0:
        raise ValueError("no minimum to choose from")
    order = np.argsort(costs, kind="stable")
    for rank, i in enumerate(order):
        if admissible[i]:
            return int(i), rank
    return int(order[0]), 0


def _distinct(s, cost, n, tol):
    """Group the solutions s (C, 2n) into distinct minima, lowest cost first: list of index arrays."""
    order = np.argsort(cost, kind="stable")
    left = list(order)
    groups = []
    while left:
        i = left[0]
        rest = np.array(left)
        d_sig = np.abs(wrap_angle(s[rest, :n] - s[i, :n])).max(1)
        d_l = np.abs(s[rest, n:] - s[i, n:]).max(1)
        same = (d_sig <= tol) & (d_l <= tol)
        groups.append(rest[same])
        left = [j for j in left if j not in set(rest[same].tolist())]
    return groups


def _sub_log(log: MeasurementLog, sets: int) -> tuple[MeasurementLog, np.ndarray]:
    """The log restricted to ``sets`` measurement sets spread evenly over k = 1..lam (and k = 0)."""
    ks = np.unique(np.round(np.linspace(1, log.lam, min(sets, log.lam))).astype(int))
    rows = np.r_[0, ks]
    return MeasurementLog(T=np.array(log.T)[rows], dl=np.array(log.dl)[rows], dsigma=np.array(log.dsigma)[rows],
                          source=log.source, tension_unit=log.tension_unit), ks


def search_guess(robot, log: MeasurementLog, starts: int = SEARCH_STARTS, seed: int = 0, problem=None,
                 start_pose=None, split=None, tol: float = SAME_MINIMUM_TOL) -> tuple[CalibrationGuess, SearchSummary]:
    """The guess from a multi-start search that uses no tension of the log (module docstring).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog (its T columns are not read: any unit).
    starts : number of start poses (:func:`sample_start_poses`), >= 1 unless ``start_pose``
        is given.
    seed : their seed; the result is a deterministic function of it.
    problem : the :class:`CalibrationProblem` of ``log`` to minimise (its weights and split),
        default the unweighted one.
    start_pose : (6,) optional, one more start (the first).
    tol : two solutions closer than this (sigma^0 in rad, l^0 in m) are the same minimum.

    Returns
    -------
    (CalibrationGuess, SearchSummary). The guess holds the chosen minimum: its sigma^0, l^0,
    poses and its start pose by Eq. (15).

    Raises
    ------
    ValueError when no start converged.
    """
    check_log(robot, log)
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 0:
        raise ValueError(f"starts must be a non-negative integer, got {starts!r}")
    problem = CalibrationProblem(robot, log, split=split) if problem is None else problem
    n, lam = robot.n, log.lam
    p0s = sample_start_poses(robot, int(starts), seed)
    if start_pose is not None:
        sp = np.asarray(start_pose, float)
        if sp.shape != (6,) or not np.isfinite(sp).all():
            raise ValueError(f"start pose must be 6 finite numbers [x, y, z, phi, theta, chi], got shape {sp.shape}")
        p0s = np.vstack([sp[None], p0s])
    S = p0s.shape[0]
    if S == 0:
        raise ValueError("the search needs at least one start (starts >= 1)")

    # stage 1: every start on a few sets (sigma0, l0 by the inverse kinematics at the start,
    # every pose at the start), all at once
    sub, ks = _sub_log(log, STAGE1_SETS)
    w = None if problem.w is None else problem.w[ks - 1]
    sub_problem = CalibrationProblem(robot, sub, split=problem.split, weights=w)
    kin = inverse_kinematics(robot, p0s, check=False)
    usable = kin.valid.reshape(S, -1).all(1) & np.isfinite(kin.sigma).all(1) & np.isfinite(kin.l).all(1)
    s1 = np.full((S, 2 * n), np.nan)
    P1 = np.full((S, ks.size, 6), np.nan)
    cost1 = np.full(S, np.inf)
    status1 = np.full(S, -2)
    u = np.flatnonzero(usable)
    if u.size:
        s_start = np.concatenate([wrap_angle(kin.sigma[u]), kin.l[u]], axis=1)
        s1[u], P1[u], cost1[u], status1[u] = solve_starts(sub_problem, s_start, np.repeat(p0s[u, None], ks.size, 1))
    conv = np.flatnonzero((status1 > 0) & np.isfinite(cost1))
    if conv.size == 0:
        raise SearchError(f"guess='search': none of the {S} starts (seed {seed}) converged; try more starts or "
                         "another seed, or give a start pose")
    groups1 = _distinct(s1[conv], cost1[conv], n, tol)

    # stage 2: the lowest few distinct minima with every set, each pose from the stage-1 pose
    # of the nearest set
    follow = groups1[:STAGE2_MINIMA]
    if ks.size == lam:  # stage 1 had every set already
        s2, P2, cost2, status2 = (s1[conv[[g[0] for g in follow]]], P1[conv[[g[0] for g in follow]]],
                                  cost1[conv[[g[0] for g in follow]]], status1[conv[[g[0] for g in follow]]])
    else:
        rep = conv[[g[0] for g in follow]]
        # each pose starts at the stage-1 pose of the nearest set (Eq. 15 solved for them
        # instead was seen to land on other solutions of Eq. 15 on the 4-cable example)
        k = np.arange(1, lam + 1)
        near = np.clip(np.searchsorted(ks, k), 0, ks.size - 1)
        near = np.where((near > 0) & (np.abs(ks[near - 1] - k) <= np.abs(ks[near] - k)), near - 1, near)
        P_start = P1[rep][:, near]  # (M, lam, 6)
        s2, P2, cost2, status2 = solve_starts(problem, s1[rep], P_start)
    ok2 = np.flatnonzero((status2 > 0) & np.isfinite(cost2))
    if ok2.size == 0:
        raise SearchError(f"guess='search': the {len(follow)} lowest minima of the first stage (of {S} starts, seed "
                         f"{seed}) did not converge with every set; try more starts or another seed")
    groups2 = _distinct(s2[ok2], cost2[ok2], n, tol)
    # which starts reached which full minimum: a start -> its stage-1 minimum -> its stage-2 solution
    reached = [sum(int(follow[j].size) for j in ok2[g]) for g in groups2]

    # each distinct minimum, lowest first: its start pose (Eq. 15), admissibility
    def describe(gi):
        i = ok2[groups2[gi][0]]
        s, P = s2[i], P2[i]
        sp = solve_start_pose(problem, s, P, fallback=P[0])
        adm = bool(sp.success) and admissible_minimum(problem, sp.x, P)
        return {"i": i, "cost": float(cost2[i]), "p0": sp.x, "admissible": adm, "count": reached[gi]}

    info = []
    for gi in range(len(groups2)):  # describe minima in cost order until an admissible one is found
        info.append(describe(gi))
        if info[-1]["admissible"]:
            break
    chosen, skipped = choose_minimum([d["cost"] for d in info], [d["admissible"] for d in info])
    best = info[chosen]
    other = 1 if chosen == 0 else 0  # the next-best distinct minimum: the lowest other one
    if other < len(groups2) and other >= len(info):
        info.append(describe(other))
    nxt = info[other] if other < len(info) else None
    dist = ang = None
    if nxt is not None:
        dist = float(np.linalg.norm(nxt["p0"][:3] - best["p0"][:3]))
        ang = float(rotation_distance(nxt["p0"][3:], best["p0"][3:]))
    i = best["i"]
    summary = SearchSummary(
        starts=S, converged=int(conv.size), reached_best=int(best["count"]), tolerance=float(tol),
        minima=len(groups2) + max(0, len(groups1) - len(follow)), best_cost=best["cost"],
        next_best_cost=None if nxt is None else nxt["cost"], next_best_p0_distance=dist, next_best_p0_angle=ang,
        skipped_inadmissible=int(skipped), admissible=bool(best["admissible"]), seed=int(seed))
    guess = CalibrationGuess(T=np.array(log.T), poses=np.vstack([best["p0"][None], P2[i]]),
                             sigma0=wrap_angle(s2[i, :n]), l0=np.array(s2[i, n:]),
                             margin=np.full(lam + 1, np.nan), source="search")
    return guess, summary

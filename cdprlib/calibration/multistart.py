r"""The multi-start of the tension-free search: start poses, the batched solves, the pool of minima.

The pieces that :func:`cdprlib.calibration.search.search_guess` puts together (its module
docstring says how): :func:`sample_start_poses` draws the start poses, :func:`solve_starts`
and :func:`solve_set_poses` solve many points at once, and :class:`MinimaPool` holds what the
search found over its rounds and judges it.

Start poses (:func:`sample_start_poses`)
----------------------------------------
Poses where the platform can hang: stable equilibria of Eq. (9) for random tension
vectors, drawn with a seed. Each vector is T_i = m g w_i / (cos(theta) sum_j w_j): relative
weights w_i with ln w_i uniform within +-ln :data:`TENSION_SPREAD`, and a total whose
vertical share carries the weight when the cables make the angle theta with the vertical,
theta uniform over :data:`START_CABLE_ANGLE`. So the poses cover the depths below the
pulleys whatever the number of cables. (Tensions drawn per cable in units of m g, as
before, sum to several times the weight with five cables: every pose then hung near the
pulleys, none near a start 1-2 m below them.) They lie below the pulleys along gravity
(``robot.gravity_vector``, whatever its direction), with every cable pulling and the
orientation the platform takes there. These tensions are a way to draw poses, not data:
the log's T columns are never read.

One start
---------
A start pose p0 gives sigma^0 and l^0 by the inverse kinematics at p0, and every pose p_k
starts at p0. Eq. (21) is solved from there first on :data:`STAGE1_SETS` measurement sets
spread evenly over the log (stage 1: a small problem, identifiable already, whose solution
is close to the full one), then on every set (stage 2). Stage 2 starts from the stage-1
poses: the sets between two stage-1 sets are solved at the stage-1 sigma^0, l^0, outwards
from the solved ones, each from its solved neighbours and from the stage-1 set of nearest
increments (:meth:`MinimaPool.march`), before the joint solve. (Each pose started at the
stage-1 pose of the nearest set, 0.1-0.3 m from it on a 5-cable robot, the joint solve left
the minimum of the stage-1 solution for a point 1 mm away where it stopped; solving Eq. (15)
for each p_k from p0 instead, with the sigma^0 + Delta sigma*_k and l^0 + Delta l*_k of the
start, was tried: on the 4-cable example it lands on other solutions of Eq. (15).)

The two stages weight the rows differently (the minimum of ideal data is the same for any
weights; only the way there changes). Stage 1 weights the swivel rows (rad) and the length
rows (m) by 1 and the equilibrium rows F3 by :data:`SEARCH_F3_WEIGHT` / (m g)
(:func:`search_weights`): a force row then reads as a fraction of the weight, a moment row
as a lever arm in m. Unweighted, the F3 rows (N, N m) dominate the cost far from a minimum
and Gauss-Newton crawls along them: on a 5-cable robot none of 32 starts converged in 60
steps, even the one 18 cm from the truth, which scipy's trf took 3000 evaluations to bring
in. Stage 2 solves the problem the calibration will solve (its weights: none, or the
declared noise's), so that its minima are the calibration's.

Every batch is solved by the calibration's own damped Gauss-Newton iteration,
:func:`cdprlib.calibration.solver.arrow_least_squares` (Schur complement of the arrow
structure of Eq. 22, Armijo line search), batched over the points in numpy, one damping
factor and one line search per point.

The pool (:class:`MinimaPool`)
------------------------------
The stage-1 solutions that converged are grouped into distinct minima (the same minimum:
sigma^0 within the tolerance in rad and l^0 within it in m); the lowest
:data:`STAGE2_MINIMA` not yet followed go to stage 2, whose solutions are grouped again.
Each full minimum is described by its start pose (Eq. 15), whether it is admissible (the
calibration's rule, :mod:`cdprlib.calibration.evidence.admissibility`), its chi-square against the
noise and the information matrix of sigma^0, l^0 (:meth:`MinimaPool.fit_statistics`). Two
minima closer than :func:`ambiguity_threshold` in the Mahalanobis distance of that
information matrix (:meth:`MinimaPool.separation`) are the same answer within the noise: a
noisy log has ripples of nearby minima, and the starts that reached any of them reached
the answer (:meth:`MinimaPool.reached`).

References: [IMC19]_, Secs. 3-4.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.special

from ..equilibria import solve_static, stability
from ..fgs import wrap_angle
from ..io.logs import MeasurementLog
from ..kinematics import inverse_kinematics
from ..lm import LIMIT
from ..noise import DEFAULT_NOISE, F3_WEIGHT, MeasurementModel, paper_rows, row_std
from ..rotation import angles_from_rotation, canonical_angles
from .evidence.admissibility import admissibility_at
from .evidence.consistency import CONSISTENCY_LEVEL, chi2_tail, noise_weighted_residuals
from .problem import CalibrationProblem
from .schur import normal_equations
from .solver import arrow_least_squares
from .start_pose import start_pose as solve_start_pose

__all__ = ["START_CABLE_ANGLE", "TENSION_SPREAD", "STAGE1_SETS", "STAGE2_MINIMA", "SEARCH_F3_WEIGHT", "MIN_REACHED",
           "AMBIGUITY_LEVEL", "SEARCH_MAX_ITER", "SEARCH_BACKTRACKS", "STAGE2_MAX_ITER", "SEARCH_FTOL", "SEARCH_XTOL",
           "SEARCH_GTOL", "sample_start_poses", "search_weights", "noise_weights", "ambiguity_threshold",
           "solve_starts", "solve_set_poses", "admissible_minimum", "choose_minimum", "MinimaPool"]

#: A chosen minimum reached by fewer starts than this, after every round, is ambiguous
#: ("few starts"); the search draws another round while it is.
MIN_REACHED = 3
#: The range of the mean angle of the cables from the vertical (degrees) for which the
#: random tensions of :func:`sample_start_poses` carry the platform's weight.
START_CABLE_ANGLE = (15.0, 75.0)
#: ln w_i of the random tensions of one start pose is uniform within +-ln of this.
TENSION_SPREAD = 2.0
#: Measurement sets of the first stage of the search (spread evenly over the log).
STAGE1_SETS = 12
#: Distinct minima of the first stage solved again with all the sets (per round, the lowest).
STAGE2_MINIMA = 4
#: The weight of the F3 rows in stage 1, times 1 / (m g) (module docstring).
SEARCH_F3_WEIGHT = 0.3
#: The level of the likelihood-ratio region inside which another minimum is close (ambiguous).
AMBIGUITY_LEVEL = 0.99
#: Iterations of the batched solve allowed per start, and the halvings of its line search.
SEARCH_MAX_ITER = 40
SEARCH_BACKTRACKS = 6
#: Iterations allowed in stage 2 (a few points, each started close to a minimum).
STAGE2_MAX_ITER = 200
#: Termination of the batched solve (as in scipy's least_squares; the chosen solution is
#: then solved again by calibrate with its own tolerances).
SEARCH_FTOL = SEARCH_XTOL = 1e-10
SEARCH_GTOL = 1e-12


def sample_start_poses(robot, count: int, seed=0) -> np.ndarray:
    """``count`` seeded start poses (count, 6) where the platform can hang, for the search.

    Each is a stable equilibrium of Eq. (9) (:func:`cdprlib.equilibria.solve_static`,
    :func:`cdprlib.equilibria.stability`) for a random tension vector (module docstring):
    T_i = m g w_i / (cos(theta) sum_j w_j), ln w_i uniform within +-ln :data:`TENSION_SPREAD`,
    theta uniform over :data:`START_CABLE_ANGLE`: a way to draw poses in the static workspace
    (below the pulleys along ``robot.gravity_vector``, every cable pulling, the orientation the
    platform takes there) at every depth. These tensions are drawn, not read from any log.
    Each solve starts from a level pose (z' against gravity) below the centroid of the D_i by
    half their span along gravity; vectors whose equilibrium is not found or not stable are
    drawn again (in rounds, so the result is a deterministic function of the seed: an int or
    a sequence of ints, as ``numpy.random.default_rng`` takes it). Fewer than ``count``
    poses come back only if 20 rounds did not find enough.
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
    spread = math.log(TENSION_SPREAD)
    lo, hi = np.radians(START_CABLE_ANGLE)
    found: list = []
    have = 0
    for _ in range(20):
        w = np.exp(rng.uniform(-spread, spread, (2 * count, robot.n)))
        theta = rng.uniform(lo, hi, 2 * count)
        T = mg * w / (np.cos(theta) * w.sum(1))[:, None]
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


def search_weights(robot) -> np.ndarray:
    """(6 + n,) the row weights of the search's first stage: 1 on the swivel (rad) and length
    (m) rows, :data:`SEARCH_F3_WEIGHT` / (m g) on the F3 rows (module docstring)."""
    n = robot.n
    return np.concatenate([np.ones(2 * n), np.full(6 - n, SEARCH_F3_WEIGHT / (robot.mass * robot.gravity))])


def noise_weights(n: int, noise: MeasurementModel | None = None) -> np.ndarray:
    """(6 + n,) the row weights of the noise that judges the minima: 1/std of ``noise`` (default
    :data:`cdprlib.noise.DEFAULT_NOISE`; an encoder the noise leaves at 0 takes the default's)
    on the swivel and length rows, without the quantization term (as the consistency test),
    and :data:`cdprlib.noise.F3_WEIGHT` on the F3 rows."""
    rows = paper_rows(n)
    sd = row_std(rows, 6 + n, noise, quantization=False)
    default = row_std(rows, 6 + n, DEFAULT_NOISE, quantization=False)
    sd = np.where(sd > 0, sd, default)
    w = np.full(6 + n, F3_WEIGHT)
    w[: 2 * n] = 1.0 / sd[: 2 * n]
    return w


def ambiguity_threshold(ns: int, level: float = AMBIGUITY_LEVEL) -> float:
    """The quantile ``level`` of the chi-square with ``ns`` degrees of freedom: a scaled chi-square
    difference below it puts another minimum inside the likelihood-ratio confidence region
    of that level (module docstring)."""
    return float(scipy.special.chdtri(ns, 1.0 - level))


# ------------------------------------------------------------------ the batched solve

def _evaluate(problem: CalibrationProblem, s, P, readings=None, w=None):
    """(r (b, lam, m) weighted, states, ok (b,)) at b points (s (b, 2n), P (b, lam, 6)).

    ``states`` is one :class:`~cdprlib.calibration.state.PoseState` of all the b lam poses
    when the model is defined at every point, else a list of b pose blocks (None where it is
    not); r is inf where it is not defined. ``readings`` ({kind: (b, lam, rows)}) and ``w``
    (m,) replace the problem's readings and weights: points whose poses are other sets than
    the problem's (:func:`solve_set_poses`)."""
    b, lam = P.shape[:2]

    def residual(g, st):
        if readings is None:
            return problem.residual_at(s[g], st, check=False)
        return problem.residual_at(s[g], st, weighted=False, readings={k: v[g] for k, v in readings.items()},
                                   check=False) * w

    st = problem.evaluate(P.reshape(-1, 6))
    if st is not None:
        r = residual(slice(None), st)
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
            r[g] = residual(g, st)
            ok[g] = np.isfinite(r[g]).all((1, 2))
            B = _blocks(problem, st, g.size, lam, w)
            for j, i in enumerate(g):
                states[i] = B[j]
        elif g.size > 1:
            todo += [g[: g.size // 2], g[g.size // 2:]]
    return r, states, ok


def _blocks(problem, states, b, lam, w=None):
    """The pose blocks B (b, lam, m, 6) of Eq. (22), weighted (by ``w`` (m,) when given, else
    as the problem), from :func:`_evaluate`'s states."""
    m = problem.m
    if isinstance(states, list):  # per point: blocks already made, or None
        return np.stack([np.zeros((lam, m, 6)) if st is None else st for st in states])
    B = problem.pose_block(states, weighted=False).reshape(b, lam, m, 6)
    w = problem.w if w is None else w
    if w is not None:
        B = B * w[..., None]
    return B


def solve_starts(problem: CalibrationProblem, s, P, max_iter: int = SEARCH_MAX_ITER, mu0: float | None = 1e-3):
    """Solve Eq. (21) of ``problem`` (the paper's sensors) from S starting points (s (S, 2n), P (S, lam, 6))
    at once: :func:`cdprlib.calibration.solver.arrow_least_squares` over the points, each
    with its own damping (starting at ``mu0``: 1e-3 for starts far from a minimum, None for
    the solver's near-Gauss-Newton start from close to one), line search and termination
    (:data:`SEARCH_FTOL`, :data:`SEARCH_XTOL`, :data:`SEARCH_GTOL`, at most ``max_iter`` steps
    of at most :data:`SEARCH_BACKTRACKS` halvings). Returns (s, P, cost (S,), status (S,))
    with the status codes of :mod:`cdprlib.lm` (> 0 converged)."""
    def model(sb, Pb, idx):
        r, states, ok = _evaluate(problem, sb, Pb)
        return r, ok, states

    def blocks(states, mask):
        return problem.A, _blocks(problem, states, mask.size, P.shape[1])[mask], np.ones(int(mask.sum()), bool)

    res = arrow_least_squares(model, blocks, s, P, ftol=SEARCH_FTOL, xtol=SEARCH_XTOL, gtol=SEARCH_GTOL,
                              max_iter=max_iter, mu0=mu0, max_backtracks=SEARCH_BACKTRACKS)
    return res.s, res.P, res.cost, res.status


def solve_set_poses(problem: CalibrationProblem, s, P, readings, w,
                    max_iter: int = SEARCH_MAX_ITER) -> tuple[np.ndarray, np.ndarray]:
    """Poses solved one set each, with the shared unknowns held: point j is the pose P[j] (6,)
    of a set whose readings are ``readings`` ({kind: (b, rows)}, e.g. rows of
    ``problem.readings``) at the shared unknowns s[j] (ns,), its rows weighted by w (m,).
    Each is its own small problem (6 unknowns, m rows: the forward geometrico-static problem
    of the set), solved by :func:`cdprlib.calibration.solver.arrow_least_squares` without
    shared unknowns, all at once. Returns the poses (b, 6) (the last iterates where a point
    did not converge) and their costs (b,)."""
    s = np.asarray(s, float)
    P = np.asarray(P, float)[:, None]
    readings = {k: np.asarray(v, float)[:, None] for k, v in readings.items()}
    no_shared = np.zeros((1, problem.m, 0))

    def model(_sb, Pb, idx):
        r, states, ok = _evaluate(problem, s[idx], Pb, readings={k: v[idx] for k, v in readings.items()}, w=w)
        return r, ok, states

    def blocks(states, mask):
        return no_shared, _blocks(problem, states, mask.size, 1, w)[mask], np.ones(int(mask.sum()), bool)

    res = arrow_least_squares(model, blocks, np.zeros((s.shape[0], 0)), P, ftol=SEARCH_FTOL, xtol=SEARCH_XTOL,
                              gtol=SEARCH_GTOL, max_iter=max_iter, max_backtracks=SEARCH_BACKTRACKS)
    return res.P[:, 0], res.cost


# ------------------------------------------------------------------ choosing the minimum

def admissible_minimum(problem: CalibrationProblem, p0, poses, s, noise=None) -> bool:
    """Whether a solution (s, poses (lam, 6), p0 (6,)) is admissible under ``noise``: the rule of
    ``CalibrationResult.admissible`` (:func:`cdprlib.calibration.evidence.admissibility_at`)."""
    x = np.concatenate([np.asarray(s, float), np.asarray(poses, float).ravel()])
    return bool(admissibility_at(problem, x, p0, noise).admissible)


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


# ------------------------------------------------------------------ the pool of minima

def _log_rows(log: MeasurementLog, ks) -> MeasurementLog:
    """The log of the sets ks (1..lam, ascending) and the start row k = 0."""
    rows = np.r_[0, ks]
    return MeasurementLog(T=np.array(log.T)[rows], dl=np.array(log.dl)[rows], dsigma=np.array(log.dsigma)[rows],
                          source=log.source, tension_unit=log.tension_unit)


def _sub_log(log: MeasurementLog, sets: int) -> tuple[MeasurementLog, np.ndarray]:
    """The log restricted to ``sets`` measurement sets spread evenly over k = 1..lam (and k = 0)."""
    ks = np.unique(np.round(np.linspace(1, log.lam, min(sets, log.lam))).astype(int))
    return _log_rows(log, ks), ks


class MinimaPool:
    """What one search found over its rounds (module docstring): the stage-1 solutions of every
    start, the stage-2 solutions of the stage-1 minima followed so far, and the problems they
    solve.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    split : the J_a wrench coordinates of Eq. (13), or None (the robot's default).
    noise : the noise that judges the minima (:func:`noise_weights`), or None (the default).
    tol : two solutions closer than this (sigma^0 in rad, l^0 in m) are the same minimum.
    weights : the row weights of stage 2 (those of the problem the calibration solves), or None.
    """

    def __init__(self, robot, log: MeasurementLog, split, noise, tol: float, weights=None) -> None:
        self.robot, self.n, self.lam, self.tol, self.log, self.split = robot, robot.n, log.lam, tol, log, split
        sub, self.ks = _sub_log(log, STAGE1_SETS)
        self.stage1 = CalibrationProblem(robot, sub, split=split, weights=search_weights(robot))
        self.stage2 = CalibrationProblem(robot, log, split=split, weights=weights)
        self.plain = CalibrationProblem(robot, log, split=split)  # Eq. (15), the tensions, the chi-square
        self.noise, self.w_noise = noise, noise_weights(robot.n, noise)
        m = 2 * robot.n
        self.s1, self.P1 = np.zeros((0, m)), np.zeros((0, self.ks.size, 6))
        self.cost1, self.status1 = np.zeros(0), np.zeros(0, int)
        self.rep = np.zeros((0, m))  # the stage-1 minima followed to stage 2
        self.s2, self.P2 = np.zeros((0, m)), np.zeros((0, log.lam, 6))
        self.cost2, self.status2 = np.zeros(0), np.zeros(0, int)
        self.described: dict = {}

    @property
    def starts(self) -> int:
        """The start poses solved so far."""
        return int(self.s1.shape[0])

    def run_stage1(self, p0s) -> None:
        """Stage 1 from the start poses p0s (S, 6): sigma0, l0 by the inverse kinematics at
        each, every pose at it; the solutions join the pool."""
        S, n, K = p0s.shape[0], self.n, self.ks.size
        kin = inverse_kinematics(self.robot, p0s, check=False)
        usable = kin.valid.reshape(S, -1).all(1) & np.isfinite(kin.sigma).all(1) & np.isfinite(kin.l).all(1)
        s1, P1 = np.full((S, 2 * n), np.nan), np.full((S, K, 6), np.nan)
        cost1, status1 = np.full(S, np.inf), np.full(S, -2)
        u = np.flatnonzero(usable)
        if u.size:
            s_start = np.concatenate([wrap_angle(kin.sigma[u]), kin.l[u]], axis=1)
            s1[u], P1[u], cost1[u], status1[u] = solve_starts(self.stage1, s_start, np.repeat(p0s[u, None], K, 1))
        self.s1, self.P1 = np.vstack([self.s1, s1]), np.concatenate([self.P1, P1])
        self.cost1, self.status1 = np.r_[self.cost1, cost1], np.r_[self.status1, status1]

    def run_stage1_again(self) -> bool:
        """The starts of the pool stopped by the iteration limit, continued from where they
        stopped for another :data:`SEARCH_MAX_ITER` steps (a start that crawls is often in a
        minimum's basin); False when there is none."""
        again = np.flatnonzero((self.status1 == LIMIT) & np.isfinite(self.cost1))
        if not again.size:
            return False
        self.s1[again], self.P1[again], self.cost1[again], self.status1[again] = solve_starts(
            self.stage1, self.s1[again], self.P1[again])
        return True

    def settled(self, minima, chosen: int, before=None) -> bool:
        """Whether the search may stop at the chosen minimum (an index into ``minima``, those of
        :meth:`full_minima`): admissible, reached by :data:`MIN_REACHED` starts or more
        (:meth:`reached`), and consistent with the noise or the same minimum as ``before``
        (the shared unknowns (2n,) of the one chosen after the previous round, or None): a
        round of new starts found nothing lower (residuals that the noise does not explain,
        as model error leaves them on a real robot, would otherwise draw every round)."""
        best = minima[chosen]
        d = self.describe(best["i"])
        same = before is not None and bool(self._same(self.s2[best["i"]][None], np.asarray(before)[None])[0, 0])
        return bool(d["admissible"] and self.reached(minima, chosen) >= MIN_REACHED
                    and (self.test(d["chi2"])[1] >= CONSISTENCY_LEVEL or same))

    def converged1(self) -> np.ndarray:
        """The indices of the starts whose stage 1 converged."""
        return np.flatnonzero((self.status1 > 0) & np.isfinite(self.cost1))

    def _same(self, a, b) -> np.ndarray:
        """(A, B) whether solutions a (A, 2n) and b (B, 2n) are the same minimum."""
        n = self.n
        d_sig = np.abs(wrap_angle(a[:, None, :n] - b[None, :, :n])).max(-1, initial=0.0)
        d_l = np.abs(a[:, None, n:] - b[None, :, n:]).max(-1, initial=0.0)
        return (d_sig <= self.tol) & (d_l <= self.tol)

    def follow(self) -> list:
        """The stage-1 minima (index arrays into the pool, lowest first), the lowest
        :data:`STAGE2_MINIMA` of them solved with every set (stage 2) unless they were already."""
        conv = self.converged1()
        groups = [conv[g] for g in _distinct(self.s1[conv], self.cost1[conv], self.n, self.tol)]
        new = [g[0] for g in groups[:STAGE2_MINIMA]
               if not (self.rep.shape[0] and self._same(self.s1[g[:1]], self.rep).any())]
        if new:
            new = np.array(new)
            s2, P2, cost2, status2 = solve_starts(self.stage2, self.s1[new], self.march(self.s1[new], self.P1[new]),
                                                  max_iter=STAGE2_MAX_ITER, mu0=None)
            self.rep = np.vstack([self.rep, self.s1[new]])
            self.s2, self.P2 = np.vstack([self.s2, s2]), np.concatenate([self.P2, P2])
            self.cost2, self.status2 = np.r_[self.cost2, cost2], np.r_[self.status2, status2]
        return groups

    def march(self, s, P1) -> np.ndarray:
        """The start poses (b, lam, 6) of stage 2 from the stage-1 poses P1 (b, STAGE1_SETS, 6)
        at the stage-1 shared unknowns s (b, 2n).

        The sets between the stage-1 sets are solved (:func:`solve_set_poses`) outwards from
        the solved ones, a step at a time: each set next to a solved one from up to three
        poses, its solved neighbours' (consecutive sets are one tension step apart) and the
        pose of the stage-1 set whose increments are nearest to its own (a set-point the
        acquisition comes back to has the same pose, and the same increments), keeping the
        solution of lowest cost. (From a neighbour alone, a set at the top of a ramp of
        large steps landed on another solution of its equations.) Each step solves every
        candidate of every point at once, each set its own problem."""
        b, lam = s.shape[0], self.lam
        w = search_weights(self.robot)
        P = np.full((b, lam, 6), np.nan)
        P[:, self.ks - 1] = P1
        done = np.zeros(lam, bool)
        done[self.ks - 1] = True
        read = np.concatenate([v for v in self.plain.readings.values()], axis=1)  # (lam, 2n): increments
        nearest = (self.ks - 1)[np.argmin(np.abs(read[:, None] - read[None, self.ks - 1]).max(-1), axis=1)]
        while not done.all():
            todo = np.flatnonzero(~done & (np.r_[False, done[:-1]] | np.r_[done[1:], False]))
            sets, src = [], []
            for k in todo:
                for j in dict.fromkeys(j for j in (k - 1, k + 1, nearest[k]) if 0 <= j < lam and done[j]):
                    sets.append(k)
                    src.append(j)
            sets, src = np.array(sets), np.array(src)
            C = sets.size
            readings = {kind: np.tile(v[sets], (b, 1)) for kind, v in self.plain.readings.items()}
            new, cost = solve_set_poses(self.plain, np.repeat(s, C, axis=0), P[:, src].reshape(b * C, 6),
                                        readings, w)
            new, cost = new.reshape(b, C, 6), cost.reshape(b, C)
            for k in todo:  # the candidate of lowest cost of each set
                c = np.flatnonzero(sets == k)
                best = c[np.argmin(cost[:, c], axis=1)]
                P[:, k] = new[np.arange(b), best]
            done[todo] = True
        return P

    def full_minima(self, groups) -> tuple[list, int]:
        """The distinct minima of the full problem, lowest first: dicts with the stage-2
        solution ``i`` and ``count`` (the starts that reached it); and the number of stage-1
        minima not followed to stage 2."""
        ok = np.flatnonzero((self.status2 > 0) & np.isfinite(self.cost2))
        count = np.zeros(self.s2.shape[0], int)
        unfollowed = 0
        for g in groups:
            hit = np.flatnonzero(self._same(self.s1[g[:1]], self.rep)[0]) if self.rep.shape[0] else []
            if len(hit):
                count[hit[0]] += g.size
            else:
                unfollowed += 1
        minima = [{"i": int(ok[h[0]]), "cost": float(self.cost2[ok[h[0]]]), "count": int(count[ok[h]].sum())}
                  for h in _distinct(self.s2[ok], self.cost2[ok], self.n, self.tol)]
        return minima, unfollowed

    def describe(self, i: int) -> dict:
        """Stage-2 solution i: its start pose (Eq. 15), whether it is admissible, its chi-square
        and the information matrix of its shared unknowns (:meth:`fit_statistics`), cached."""
        if i not in self.described:
            s, P = self.s2[i], self.P2[i]
            sp = solve_start_pose(self.plain, s, P, fallback=P[0])
            adm = bool(sp.success) and admissible_minimum(self.stage2, sp.x, P, s, self.noise)
            chi2, info = self.fit_statistics(s, P)
            self.described[i] = {"p0": sp.x, "admissible": adm, "chi2": chi2, "info": info}
        return self.described[i]

    def fit_statistics(self, s, P) -> tuple[float, np.ndarray]:
        """(chi-square, information matrix (2n, 2n)) of a solution (s, P) against the noise.

        The chi-square is the one the consistency test of
        :mod:`cdprlib.calibration.evidence.consistency` computes for the calibration's answer:
        the measured rows weighted by :func:`noise_weights`, one Gauss-Newton step of the
        weighted problem from (s, P), linearized (an unweighted fit is not the weighted one's
        minimum: measured on noisy logs of random 4- and 5-cable robots, this estimate was
        within 3 % of the weighted minimum, while the residual evaluated at the stepped point
        was off by up to 3000 times in the stiff F3 rows). The information matrix is the
        inverse covariance of s under that noise, the Schur complement of the poses in the
        weighted J^T J at (s, P). (inf, NaN) where the model is not defined."""
        nan = (math.inf, np.full((2 * self.n, 2 * self.n), np.nan))
        st = self.plain.evaluate(P)
        if st is None:
            return nan
        r = self.plain.residual_at(s, st, check=False)
        w = self.w_noise
        A, B = self.plain.A, self.plain.pose_block(st, weighted=False)
        with np.errstate(all="ignore"):
            moved = noise_weighted_residuals(r, A, B, w)
            U, Wt, V, _, _ = normal_equations(A * w[:, None], B * w[:, None], r * w)
            try:
                info = U - np.einsum("kji,kjl->il", Wt, np.linalg.solve(V, Wt))
            except np.linalg.LinAlgError:  # a pose not determined: no covariance
                info = nan[1]
        r = r if moved is None else moved
        chi2 = float(np.sum((r[:, : 2 * self.n] * w[: 2 * self.n]) ** 2))
        return (chi2, info) if math.isfinite(chi2) else nan

    def separation(self, i: int, j: int) -> float:
        """The squared Mahalanobis distance of stage-2 solution j from i under the noise (the
        information matrix at i), over the variance factor max(1, chi2_i / dof); inf where
        the information matrix is not defined."""
        d = self.describe(i)
        ds = self.s2[j] - self.s2[i]
        ds[: self.n] = wrap_angle(ds[: self.n])
        sep = float(ds @ d["info"] @ ds) / self.variance_factor(d["chi2"])
        return sep if math.isfinite(sep) else math.inf

    def reached(self, minima, chosen: int) -> int:
        """The starts that reached the chosen minimum or one that is the same answer within the
        noise (separated from it by less than :func:`ambiguity_threshold`)."""
        q, c = ambiguity_threshold(2 * self.n), minima[chosen]["i"]
        return int(sum(d["count"] for j, d in enumerate(minima) if j == chosen or self.separation(c, d["i"]) < q))

    def variance_factor(self, chi2: float) -> float:
        """max(1, chi2 / dof): how much more the residuals spread than the noise says."""
        dof, _ = self.test(chi2)
        return max(1.0, chi2 / dof) if dof > 0 and math.isfinite(chi2) else 1.0

    def choose(self, minima) -> tuple[int, int, int | None]:
        """(the chosen minimum, the lower ones skipped, the competitor or None): indices into
        ``minima``, described in cost order until they are found. The competitor is the
        lowest other admissible minimum that is a different answer: separated from the
        chosen one by at least :func:`ambiguity_threshold` (:meth:`separation`; closer ones
        are the same answer within the noise)."""
        info = []
        for d in minima:  # in cost order until an admissible one is found
            info.append(self.describe(d["i"])["admissible"])
            if info[-1]:
                break
        chosen, skipped = choose_minimum([d["cost"] for d in minima[:len(info)]], info)
        q, c = ambiguity_threshold(2 * self.n), minima[chosen]["i"]
        rival = next((j for j in range(len(minima)) if j != chosen and self.describe(minima[j]["i"])["admissible"]
                      and self.separation(c, minima[j]["i"]) >= q), None)
        return chosen, skipped, rival

    def test(self, chi2: float) -> tuple[int, float]:
        """(degrees of freedom n (lam - 2), p-value) of a chi-square."""
        dof = self.n * (self.lam - 2)
        return dof, (chi2_tail(chi2, dof) if dof > 0 else 1.0)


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
        taken = set(rest[same].tolist())
        left = [j for j in left if j not in taken]
    return groups



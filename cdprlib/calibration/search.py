r"""A guess that needs no tension: a seeded, adaptive multi-start over the start pose (``guess="search"``).

The calibration (Eq. 21) uses no tension (footnote 3 of [IMC19]_): the tensions only lead
the platform to its poses. The guess of Eq. (29) does use them, to compute the equilibria
the set-points should reach; a log whose T columns are not cable tensions in newtons (a
controller's torques in per mille, say) cannot give it. This module builds a guess from
the measured increments alone, with the pieces of :mod:`cdprlib.calibration.multistart`.

The search (:func:`search_guess`)
---------------------------------
Seeded start poses where the platform can hang
(:func:`~cdprlib.calibration.multistart.sample_start_poses`), each solved from there in two
stages, a few sets then every set (:mod:`cdprlib.calibration.multistart`), all at once. Of
the distinct minima found, the lowest *admissible* one is chosen (no tension of Eq. (12)
negative beyond its uncertainty at its start pose, from Eq. (15), or at its poses;
:func:`~cdprlib.calibration.multistart.choose_minimum`); a lower one that is not admissible
is skipped, and said.

The starts come in rounds of ``starts`` (default :data:`SEARCH_STARTS`), at most
:data:`SEARCH_ROUNDS` of them. After each round the starts stopped by the iteration limit
are continued once, and after each of these the minima found so far are grouped and chosen
again. The search stops when the chosen minimum is admissible, was reached by at least
:data:`~cdprlib.calibration.multistart.MIN_REACHED` starts
(:meth:`~cdprlib.calibration.multistart.MinimaPool.reached`) and its residuals are
consistent with the noise (the p-value of its chi-square on n (lam - 2) degrees of freedom
at least :data:`cdprlib.calibration.evidence.CONSISTENCY_LEVEL`: a minimum whose residuals
the noise does not explain may hide a lower one), or it is the minimum chosen after the
previous round as well (a round of new starts found nothing lower: the residuals of a real
robot, with its model error, are never consistent). Round r > 0 draws its start poses with the
seed (seed, r). The chosen solution is the guess that :func:`cdprlib.calibration.calibrate`
then solves as usual (the method, Jacobian, weights and loss asked for); what the search
found is its :class:`SearchSummary`. Deterministic for a given seed.

An ambiguous minimum
--------------------
The chosen minimum is *ambiguous* (``SearchSummary.ambiguous``; the calibration's
``checks_failed`` then holds ``ambiguous_minimum`` and ``success`` is False) when

* ``"few starts"``: fewer than :data:`~cdprlib.calibration.multistart.MIN_REACHED` starts
  reached it, after every round: its basin is small, and a lower minimum may have a basin no
  start fell into; or
* ``"close minimum"``: another admissible minimum that is a different answer is as good a
  fit. The chi-square is that of the fit weighted by the noise (declared, or
  :data:`cdprlib.noise.DEFAULT_NOISE`), as the consistency test computes it; the difference
  of the two chi-squares, over the variance factor max(1, chi2 / dof) of the chosen one, is
  below the quantile :data:`~cdprlib.calibration.multistart.AMBIGUITY_LEVEL` of the
  chi-square with 2n degrees of freedom
  (:func:`~cdprlib.calibration.multistart.ambiguity_threshold`): the other minimum lies inside
  the likelihood-ratio confidence region of that level. It is a different answer when it
  lies outside the confidence ellipsoid of the same level (its squared Mahalanobis distance
  under the noise, :meth:`~cdprlib.calibration.multistart.MinimaPool.separation`, is at
  least the same quantile): the data cannot tell the two apart, and they differ by more
  than the noise.

With ``guess="pose"`` (:func:`pose_guess`) the same runs from one given start pose, in one
round; one start says nothing about other minima, so only a close minimum (none, with one
start) could make it ambiguous.

References: [IMC19]_, Secs. 3-4.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..fgs import wrap_angle
from ..io.logs import MeasurementLog
from ..noise import MeasurementModel
from ..rotation import rotation_distance
from .guess import CalibrationGuess
from .multistart import MIN_REACHED, MinimaPool, ambiguity_threshold, sample_start_poses
from .problem import check_log

__all__ = ["SearchError", "SEARCH_STARTS", "SEARCH_ROUNDS", "SAME_MINIMUM_TOL", "SearchSummary", "summarize",
           "search_guess", "pose_guess"]


class SearchError(ValueError):
    """The search found no answer to start from (no start converged): not bad input, but no
    result (the command line's exit status 1)."""


#: Start poses of a round of the search (the default ``starts``).
SEARCH_STARTS = 32
#: Rounds of starts the search may draw (module docstring).
SEARCH_ROUNDS = 8
#: Two solutions are the same minimum when their sigma^0 agree within this (rad) and their
#: l^0 within this (m).
SAME_MINIMUM_TOL = 1e-4


@dataclass(frozen=True)
class SearchSummary:
    """What the search of :func:`search_guess` found.

    Attributes
    ----------
    starts : start poses tried, over every round (those
        :func:`~cdprlib.calibration.multistart.sample_start_poses` drew, plus ``start_pose``
        if one was given).
    converged : starts whose stage 1 converged.
    reached_best : converged starts that reached the chosen minimum, or a minimum that is the
        same answer within the noise (:meth:`~cdprlib.calibration.multistart.MinimaPool.reached`).
    tolerance : :data:`SAME_MINIMUM_TOL` (rad for sigma^0, m for l^0).
    minima : distinct minima found: those of the full problem (stage 2), plus the stage-1
        minima that were not solved with every set.
    best_cost : the chosen minimum's cost 0.5 ||G||^2, G weighted as the problem the
        calibration solves (unweighted unless a noise or weights are given).
    next_best_cost : the cost of the next best different answer (the lowest other admissible
        minimum separated from the chosen one by ``threshold`` or more), or None if there is none.
    next_best_p0_distance : the distance between its start pose (Eq. 15) and the chosen one:
        positions, m (None if there is none).
    next_best_p0_angle : the same for the orientations, rad (geodesic angle).
    skipped_inadmissible : lower minima skipped because some tension of Eq. (12) is not
        positive there (0: the chosen minimum is the lowest).
    admissible : the chosen minimum is admissible (False only when none is).
    seed : the seed of the start poses.
    rounds : rounds of starts drawn (module docstring).
    chi2, dof, p_value : the chosen minimum's chi-square against the noise
        (:meth:`~cdprlib.calibration.multistart.MinimaPool.fit_statistics`), its degrees of
        freedom n (lam - 2) and its tail probability.
    chi2_gap : the next best's chi-square less the chosen one's, over the variance factor
        max(1, chi2 / dof), or None if there is none.
    separation : the next best's squared Mahalanobis distance from the chosen one, over the
        same factor (:meth:`~cdprlib.calibration.multistart.MinimaPool.separation`), or None.
    threshold : :func:`~cdprlib.calibration.multistart.ambiguity_threshold` of 2n: a
        ``chi2_gap`` below it is close, a ``separation`` at or above it another answer.
    ambiguous : the chosen minimum is ambiguous (module docstring); ambiguity : why
        (``"few starts"``, ``"close minimum"``, both joined by ``" and "``, or ``""``).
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
    rounds: int = 1
    chi2: float = math.nan
    dof: int = 0
    p_value: float = math.nan
    chi2_gap: float | None = None
    separation: float | None = None
    threshold: float = math.nan
    ambiguous: bool = False
    ambiguity: str = ""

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
                "seed": int(self.seed), "rounds": int(self.rounds), "chi2": num(self.chi2), "dof": int(self.dof),
                "p_value": num(self.p_value), "chi2_gap": num(self.chi2_gap), "separation": num(self.separation),
                "threshold": num(self.threshold),
                "ambiguous": bool(self.ambiguous), "ambiguity": str(self.ambiguity)}


def pose_guess(robot, log: MeasurementLog, p0, problem=None, split=None,
               noise: MeasurementModel | None = None) -> tuple[CalibrationGuess, SearchSummary]:
    """The tension-free guess from one start pose ``p0`` (6,): the search of
    :func:`search_guess` with that start alone (module docstring).

    Raises ValueError when p0 is not 6 finite numbers or the solve from it does not converge.
    """
    guess, summary = search_guess(robot, log, starts=0, start_pose=p0, problem=problem, split=split, noise=noise)
    return dataclasses.replace(guess, source="pose"), summary


def _start_poses(robot, starts: int, seed: int, start_pose, r: int) -> np.ndarray:
    """The start poses of round r: ``start_pose`` first in round 0, then ``starts`` drawn with
    the seed (seed for round 0, (seed, r) after)."""
    p0s = sample_start_poses(robot, int(starts), seed if r == 0 else (seed, r))
    if start_pose is not None and r == 0:
        p0s = np.vstack([start_pose[None], p0s])
    return p0s


def summarize(pool: MinimaPool, minima, chosen: int, skipped: int, rival, *, unfollowed: int, rounds: int, seed: int,
              few_applies: bool) -> SearchSummary:
    """The :class:`SearchSummary` of a pool's full minima after the last round (module docstring).

    ``minima``, ``chosen``, ``skipped`` and ``rival`` are those of
    :meth:`~cdprlib.calibration.multistart.MinimaPool.full_minima` and
    :meth:`~cdprlib.calibration.multistart.MinimaPool.choose`; ``unfollowed`` the stage-1
    minima not solved with every set; ``few_applies``: whether "few starts" can make the
    minimum ambiguous (not for one given start alone).
    """
    nxt = rival
    best = minima[chosen]
    chi2 = pool.describe(best["i"])["chi2"]
    dof, p = pool.test(chi2)
    threshold = ambiguity_threshold(2 * pool.n)
    dist = ang = gap = sep = None
    if nxt is not None:
        other, mine = pool.describe(minima[nxt]["i"]), pool.describe(best["i"])
        dist = float(np.linalg.norm(other["p0"][:3] - mine["p0"][:3]))
        ang = float(rotation_distance(other["p0"][3:], mine["p0"][3:]))
        gap = abs(other["chi2"] - chi2) / pool.variance_factor(chi2)
        sep = pool.separation(best["i"], minima[nxt]["i"])
    reached = pool.reached(minima, chosen)
    why = [w for w, bad in (("few starts", few_applies and reached < MIN_REACHED),
                            ("close minimum", gap is not None and gap < threshold)) if bad]
    return SearchSummary(
        starts=pool.starts, converged=int(pool.converged1().size), reached_best=reached,
        tolerance=float(pool.tol), minima=len(minima) + unfollowed, best_cost=best["cost"],
        next_best_cost=None if nxt is None else minima[nxt]["cost"], next_best_p0_distance=dist,
        next_best_p0_angle=ang, skipped_inadmissible=int(skipped),
        admissible=bool(pool.describe(best["i"])["admissible"]), seed=int(seed), rounds=int(rounds),
        chi2=float(chi2), dof=int(dof), p_value=float(p), chi2_gap=gap, separation=sep, threshold=threshold,
        ambiguous=bool(why), ambiguity=" and ".join(why))


def search_guess(robot, log: MeasurementLog, starts: int = SEARCH_STARTS, seed: int = 0, problem=None,
                 start_pose=None, split=None, tol: float = SAME_MINIMUM_TOL, noise: MeasurementModel | None = None,
                 rounds: int = SEARCH_ROUNDS) -> tuple[CalibrationGuess, SearchSummary]:
    """The guess from a multi-start search that uses no tension of the log (module docstring).

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog (its T columns are not read: any unit).
    starts : start poses per round (:func:`~cdprlib.calibration.multistart.sample_start_poses`),
        >= 1 unless ``start_pose`` is given (``starts=0``: that start alone, one round).
    seed : their seed; the result is a deterministic function of it.
    problem : the :class:`~cdprlib.calibration.problem.CalibrationProblem` of ``log`` that
        calibrate will solve (the paper's sensors): the search takes its split and the
        weights of its stage 2 from it; default the unweighted one (with ``split``).
    start_pose : (6,) optional, one more start (the first).
    tol : two solutions closer than this (sigma^0 in rad, l^0 in m) are the same minimum.
    noise : the noise that judges the minima (:func:`~cdprlib.calibration.multistart.noise_weights`;
        default :data:`cdprlib.noise.DEFAULT_NOISE`).
    rounds : the most rounds of ``starts`` start poses (default :data:`SEARCH_ROUNDS`).

    Returns
    -------
    (CalibrationGuess, SearchSummary). The guess holds the chosen minimum: its sigma^0, l^0,
    poses and its start pose by Eq. (15).

    Raises
    ------
    SearchError (a ValueError) when no start converged; ValueError for bad arguments.
    """
    check_log(robot, log)
    for name, v, low in (("starts", starts, 0), ("rounds", rounds, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    if start_pose is not None:
        start_pose = np.asarray(start_pose, float)
        if start_pose.shape != (6,) or not np.isfinite(start_pose).all():
            raise ValueError(f"start pose must be 6 finite numbers [x, y, z, phi, theta, chi], got shape "
                             f"{start_pose.shape}")
    elif starts == 0:
        raise ValueError("the search needs at least one start (starts >= 1)")
    split = problem.split if problem is not None else split
    pool = MinimaPool(robot, log, split, noise, tol, weights=None if problem is None else problem.w)
    n_rounds = 1 if starts == 0 else int(rounds)
    minima: list = []
    done, before = False, None
    for r in range(n_rounds):
        pool.run_stage1(_start_poses(robot, starts, seed, start_pose, r))
        for more in (False, True):  # the round's starts, then those still converging continued
            if more and not pool.run_stage1_again():
                break
            minima, unfollowed = pool.full_minima(pool.follow())
            if minima:
                chosen, skipped, nxt = pool.choose(minima)
                done = pool.settled(minima, chosen, before)
            if done:
                break
        if done:
            break
        before = pool.s2[minima[chosen]["i"]].copy() if minima else None
    if not pool.converged1().size:
        raise SearchError(f"guess='search': none of the {pool.starts} starts (seed {seed}) converged; try more "
                          "starts or another seed, or give a start pose")
    if not minima:
        raise SearchError(f"guess='search': the lowest minima of the first stage (of {pool.starts} starts, seed "
                          f"{seed}) did not converge with every set; try more starts or another seed")
    summary = summarize(pool, minima, chosen, skipped, nxt, unfollowed=unfollowed, rounds=r + 1, seed=seed,
                       few_applies=starts > 0)
    i = minima[chosen]["i"]
    guess = CalibrationGuess(T=np.array(log.T), poses=np.vstack([pool.describe(i)["p0"][None], pool.P2[i]]),
                             sigma0=wrap_angle(pool.s2[i, :robot.n]), l0=np.array(pool.s2[i, robot.n:]),
                             margin=np.full(log.lam + 1, np.nan), source="search")
    return guess, summary

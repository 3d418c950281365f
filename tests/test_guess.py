"""Tests of the guesses: the batched continuation of Eq. (29) and the tension-free search."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.stats
from hypothesis import HealthCheck, given, settings

import cdprlib
from cdprlib import cli
from cdprlib import continuation as contmod
from cdprlib.continuation import AcquisitionError, follow_equilibria, start_equilibrium
from cdprlib.acquisition import tension_schedule
from cdprlib.calibration import (
    CalibrationGuess,
    SearchSummary,
    calibrate,
    choose_minimum,
    initial_guess,
    sample_start_poses,
    search_guess,
)
from cdprlib.calibration.multistart import MIN_REACHED
from cdprlib.calibration.search import summarize as summary_of
from cdprlib.equilibria import static_equilibria, stability
from cdprlib.io.logs import write_log

from conftest import PAPER_ROBOT, ROOT, T0, T0_PERT, TM
from strategies import make_random_robot, seeds

EXAMPLE4 = ROOT / "data" / "robots" / "example_4cables.toml"
T0_4, TM_4 = np.full(4, 20.0), np.full(4, 35.0)


@pytest.fixture(scope="module")
def robot4():
    return cdprlib.load_robot(EXAMPLE4)


@pytest.fixture(scope="module")
def ideal60(robot):
    return cdprlib.simulate_acquisition(robot, T0, TM, 60)


@pytest.fixture(scope="module")
def ideal56_4(robot4):
    return cdprlib.simulate_acquisition(robot4, T0_4, TM_4, 56)


# ------------------------------------------------------------------ the batched continuation

@pytest.mark.parametrize("lam", [12, 60, 372])
def test_batched_continuation_equals_the_sequential_one_paper(robot, lam):
    T = tension_schedule(T0_PERT, TM, lam)
    p0 = start_equilibrium(robot, T[0])
    pb, mb = follow_equilibria(robot, T, p0)
    ps, ms = follow_equilibria(robot, T, p0, batched=False)
    assert np.abs(pb - ps).max() < 1e-9
    np.testing.assert_allclose(mb, ms, rtol=1e-6, atol=1e-9)
    assert pb[0].tolist() == p0.tolist()


@pytest.mark.parametrize("lam", [8, 48, 96])
def test_batched_continuation_equals_the_sequential_one_4_cables(robot4, lam):
    T = tension_schedule(T0_4, TM_4, lam)
    p0 = start_equilibrium(robot4, T[0])
    pb, _ = follow_equilibria(robot4, T, p0)
    ps, _ = follow_equilibria(robot4, T, p0, batched=False)
    assert np.abs(pb - ps).max() < 1e-9


def test_the_guess_of_eq29_is_the_sequential_one(robot, ideal60, monkeypatch):
    log = ideal60.to_log()
    fast = initial_guess(robot, log, guess_T0=T0_PERT)
    sequential = contmod.follow_equilibria

    def follow_sequential(*a, **k):
        return sequential(*a, **dict(k, batched=False))

    monkeypatch.setattr("cdprlib.calibration.guess.follow_equilibria", follow_sequential)
    slow = initial_guess(robot, log, guess_T0=T0_PERT)
    assert np.abs(fast.x - slow.x).max() < 1e-9
    assert fast.source == "eq29"


def test_repeated_set_points_keep_the_pose_exactly(robot):
    T = tension_schedule(T0, TM, 12)
    T = np.repeat(T, 2, axis=0)  # every set-point twice
    p0 = start_equilibrium(robot, T[0])
    P, _ = follow_equilibria(robot, T, p0)
    assert (P[1::2] == P[0::2]).all()
    assert np.abs(P - follow_equilibria(robot, T, p0, batched=False)[0]).max() < 1e-9


def test_arbitrary_set_points_batched_equals_sequential(robot):
    # not a schedule of Sec. 4: a random walk of the set-points
    rng = np.random.default_rng(3)
    T = np.vstack([T0, T0 + np.cumsum(rng.uniform(-3, 4, (40, 3)), axis=0)])
    T = np.clip(T, 15.0, None)
    p0 = start_equilibrium(robot, T[0])
    pb, _ = follow_equilibria(robot, T, p0)
    ps, _ = follow_equilibria(robot, T, p0, batched=False)
    assert np.abs(pb - ps).max() < 1e-9


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds)
def test_batched_continuation_equals_the_sequential_one_random_robots(seed):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, int(rng.integers(2, 5)))
    T0r = np.full(robot.n, robot.mass * robot.gravity / robot.n) * rng.uniform(0.8, 1.5, robot.n)
    stable = [e for e in static_equilibria(robot, T0r, starts=60, seed=seed % 1000) if e.stable]
    if not stable:
        return
    T = tension_schedule(T0r, T0r * 1.4, 4 * robot.n)
    outcomes = []
    for batched in (True, False):
        try:
            outcomes.append(follow_equilibria(robot, T, stable[0].pose, batched=batched)[0])
        except AcquisitionError as exc:
            outcomes.append((exc.k, str(exc)))
    if isinstance(outcomes[1], tuple):
        assert outcomes[0] == outcomes[1]  # the same error, naming the same k
    else:
        assert not isinstance(outcomes[0], tuple)
        assert np.abs(outcomes[0] - outcomes[1]).max() < 1e-9


@pytest.mark.parametrize("batched", [True, False])
def test_lost_equilibrium_names_k_both_ways(robot, batched):
    # pulling cable 1 to 200 N drags the platform into pulley 1 (the cable model ends there)
    T = tension_schedule(T0, [200.0, 41.0, 41.0], 6)
    p0 = start_equilibrium(robot, T[0])
    with pytest.raises(AcquisitionError, match=r"^k = 1: the equilibrium was lost") as exc:
        follow_equilibria(robot, T, p0, batched=batched)
    assert exc.value.k == 1
    T = tension_schedule(T0, [41.0, 41.0, 300.0], 6)
    with pytest.raises(AcquisitionError, match=r"^k = 5:") as exc:
        follow_equilibria(robot, T, p0, batched=batched)
    assert exc.value.k == 5


@pytest.mark.parametrize("batched", [True, False])
def test_unstable_equilibrium_names_k_both_ways(robot, batched):
    unstable = [e for e in static_equilibria(robot, T0) if not e.stable][0]
    T = np.stack([T0, T0 + 1.0, T0 + 2.0])
    with pytest.raises(AcquisitionError, match="k = 0.*not stable") as exc:
        follow_equilibria(robot, T, unstable.pose, batched=batched)
    assert exc.value.k == 0


def test_the_guess_of_eq29_still_reports_an_ambiguous_start(robot, ideal60, monkeypatch):
    from cdprlib.equilibria import Equilibrium

    p0 = start_equilibrium(robot, T0_PERT)

    def fake(pose):
        return Equilibrium(pose=np.asarray(pose, float), l=np.ones(3), sigma=np.zeros(3), tension=np.array(T0_PERT),
                           residual_max=0.0, stable=True, stable_locked=True, min_eigenvalue=1.0,
                           min_eigenvalue_locked=1.0, eigenvalues=np.ones(6), potential=0.0)

    monkeypatch.setattr(contmod, "static_equilibria", lambda *a, **k: [fake(p0), fake(p0 + 0.3)])
    cdprlib.continuation.clear_start_cache()  # the multi-start must run again, on the fake equilibria
    with pytest.raises(AcquisitionError, match="initial guess .*k = 0: 2 stable equilibria") as exc:
        initial_guess(robot, ideal60.to_log(), guess_T0=T0_PERT)
    assert exc.value.k == 0


def test_the_batched_equilibria_are_stable_and_solve_eq9(robot):
    T = tension_schedule(T0_PERT, TM, 60)
    P, margin = follow_equilibria(robot, T, start_equilibrium(robot, T[0]))
    _, _, st, _ = stability(robot, P, T)
    assert st.all() and (margin > 0).all()
    kin = cdprlib.inverse_kinematics(robot, P)
    assert np.abs(cdprlib.statics.wrench_residual(robot, kin, T)).max() < 1e-8


# ------------------------------------------------------------------ the search

def _permille(log):
    return dataclasses.replace(log, tension_unit="permille")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_search_recovers_the_truth_paper(robot, ideal60, seed):
    res = calibrate(robot, _permille(ideal60.to_log()), guess="search", seed=seed)
    assert res.answered and np.abs(res.p0 - ideal60.p0).max() < 1e-8
    sm = res.search
    assert isinstance(sm, SearchSummary) and res.guess.source == "search"
    assert 1 <= sm.reached_best <= sm.converged <= sm.starts and sm.admissible and sm.skipped_inadmissible == 0
    assert sm.best_cost < 1e-18


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_search_recovers_the_truth_4_cables(robot4, ideal56_4, seed):
    res = calibrate(robot4, _permille(ideal56_4.to_log()), guess="search", seed=seed)
    assert res.answered and np.abs(res.p0 - ideal56_4.p0).max() < 1e-8
    assert res.search.admissible and res.admissible


def test_search_is_deterministic_for_a_seed(robot, ideal60):
    log = ideal60.to_log()
    a, sa = search_guess(robot, log, seed=5)
    b, sb = search_guess(robot, log, seed=5)
    assert a.x.tolist() == b.x.tolist() and sa == sb
    assert sample_start_poses(robot, 10, seed=5).tolist() == sample_start_poses(robot, 10, seed=5).tolist()


def test_start_poses_hang_below_the_pulleys_whatever_the_gravity_direction(robot):
    P = sample_start_poses(robot, 20, seed=1)
    assert P.shape == (20, 6) and (P[:, 2] < robot.d[:, 2].min()).all()
    # the same robot in a base frame turned by 90 degrees about x: gravity along +y
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    turned = dataclasses.replace(robot, d=robot.d @ R.T, frames=robot.frames @ R.T, gravity=robot.gravity,
                                 gravity_vector=R @ robot.gravity_vector)
    Q = sample_start_poses(turned, 20, seed=1)
    g = turned.gravity_vector / np.linalg.norm(turned.gravity_vector)
    assert ((Q[:, :3] @ g) > (turned.d @ g).max()).all()  # below every pulley along gravity


def test_a_log_not_in_newtons_search_works_eq29_is_an_error(robot, ideal60):
    log = _permille(ideal60.to_log())
    with pytest.raises(ValueError, match="not newtons"):
        calibrate(robot, log, guess="eq29")
    with pytest.raises(ValueError, match="not newtons"):
        calibrate(robot, log)  # the default is Eq. (29) without a start pose
    res = calibrate(robot, log, guess="search")
    assert res.answered and np.abs(res.p0 - ideal60.p0).max() < 1e-8


def test_an_explicit_start_pose_with_a_log_not_in_newtons(robot, ideal60):
    log = _permille(ideal60.to_log())
    start = ideal60.p0 + np.array([0.2, -0.15, 0.1, 0.05, -0.05, 0.2])
    res = calibrate(robot, log, start_pose=start)  # the tension-free guess from that pose
    assert res.guess.source == "pose" and res.search.starts == 1
    assert res.answered and np.abs(res.p0 - ideal60.p0).max() < 1e-8
    same = calibrate(robot, log, guess="pose", start_pose=start)
    assert same.x.tolist() == res.x.tolist()
    with pytest.raises(ValueError, match="needs the start pose"):
        calibrate(robot, log, guess="pose")
    with pytest.raises(ValueError, match="guess_T0"):
        calibrate(robot, log, guess="search", guess_T0=T0_PERT)
    with pytest.raises(ValueError, match="guess must be one of"):
        calibrate(robot, log, guess="magic")


def test_a_start_pose_with_a_newton_log_still_picks_the_eq29_start(robot, ideal60):
    log = ideal60.to_log()
    res = calibrate(robot, log, start_pose=ideal60.p0 + 1e-3)
    assert res.guess.source == "eq29" and res.search is None and res.answered


def test_a_precomputed_guess_still_works(robot, ideal60):
    log = ideal60.to_log()
    g = initial_guess(robot, log, guess_T0=T0_PERT)
    res = calibrate(robot, log, guess=g)
    assert res.guess is g and res.answered and res.search is None
    g2, _ = search_guess(robot, _permille(log), seed=0)
    assert isinstance(g2, CalibrationGuess) and calibrate(robot, _permille(log), guess=g2).success


def test_choose_minimum_prefers_the_lowest_admissible():
    assert choose_minimum([0.5, 0.1, 0.3], [True, True, True]) == (1, 0)
    assert choose_minimum([0.5, 0.1, 0.3], [True, False, True]) == (2, 1)
    assert choose_minimum([0.5, 0.1, 0.3], [True, False, False]) == (0, 2)
    assert choose_minimum([0.5, 0.1, 0.3], [False, False, False]) == (1, 0)  # none admissible: the lowest
    with pytest.raises(ValueError):
        choose_minimum([], [])


def test_a_lower_inadmissible_minimum_is_skipped_and_said(robot, ideal60, monkeypatch):
    """The lowest minimum (the truth) declared not admissible, every other one admissible: the
    search takes the next one and says so."""
    from cdprlib.calibration import multistart

    def rigged(problem, p0, poses, s, noise=None):
        return bool(np.abs(np.asarray(poses)[:, :3] - ideal60.poses[1:, :3]).max() > 1e-6)  # the truth: not

    monkeypatch.setattr(multistart, "admissible_minimum", rigged)
    log = _permille(ideal60.to_log())
    guess, sm = search_guess(robot, log, seed=0)  # seed 0 finds a second minimum (tested below)
    assert sm.minima >= 2 and sm.skipped_inadmissible == 1
    assert sm.best_cost > 1e-6 and sm.admissible  # the skipped truth has cost ~0
    assert sm.next_best_cost is None or sm.next_best_cost >= sm.best_cost  # the next best is admissible
    assert np.abs(guess.poses[1:] - ideal60.poses[1:]).max() > 1e-3
    res = calibrate(robot, log, guess="search", seed=0, max_nfev=200)  # (a local minimum: no need to polish it)
    assert res.search.skipped_inadmissible == 1 and "1 lower minimum skipped: not admissible" in res.message


def test_choose_minimum_with_synthetic_candidates():
    costs = np.array([3e-4, 2e-28, 5e-5, 2e-28 * 1.5])
    adm = np.array([True, False, True, False])
    i, skipped = choose_minimum(costs, adm)
    assert (i, skipped) == (2, 2)


def test_search_summary_is_strict_json(robot, ideal60):
    res = calibrate(robot, _permille(ideal60.to_log()), guess="search", seed=0)
    doc = res.to_json()
    assert doc["guess"] == "search"
    text = json.dumps(doc, allow_nan=False)  # no NaN anywhere
    s = json.loads(text)["search"]
    assert set(s) >= {"starts", "converged", "reached_best", "tolerance", "next_best_cost", "next_best_p0_distance",
                      "skipped_inadmissible", "admissible", "seed"}
    one = calibrate(robot, _permille(ideal60.to_log()), start_pose=ideal60.p0)
    assert json.loads(json.dumps(one.to_json(), allow_nan=False))["search"]["next_best_cost"] is None


# ------------------------------------------------------------------ an ambiguous minimum

def _few_starts(monkeypatch):
    """calibrate's search made to draw one round of 2 starts (too few to trust its minimum)."""
    import importlib

    calmod = importlib.import_module("cdprlib.calibration.calibrate")  # the module (the package exports the function)
    real = calmod.search_guess

    def few(robot, log, **kw):
        kw["starts"] = 2
        return real(robot, log, rounds=1, **kw)

    monkeypatch.setattr(calmod, "search_guess", few)


def test_a_minimum_reached_by_few_starts_is_ambiguous(robot, ideal60):
    log = _permille(ideal60.to_log())
    _, sm = search_guess(robot, log, starts=2, rounds=1)
    assert sm.starts == 2 and sm.rounds == 1 and sm.reached_best <= 2 < MIN_REACHED
    assert sm.ambiguous and sm.ambiguity == "few starts"
    _, clean = search_guess(robot, log)  # the default rounds: settled, clean
    assert not clean.ambiguous and clean.ambiguity == "" and clean.reached_best >= MIN_REACHED
    assert clean.p_value >= 1e-3 and clean.dof == robot.n * (ideal60.lam - 2)
    # one given start alone is the pose guess: it says nothing about other minima, and is not ambiguous
    _, one = search_guess(robot, log, starts=0, start_pose=ideal60.p0)
    assert one.starts == 1 and not one.ambiguous


def test_an_ambiguous_minimum_is_not_an_answer(robot, ideal60, monkeypatch):
    _few_starts(monkeypatch)
    res = calibrate(robot, _permille(ideal60.to_log()), guess="search")
    assert np.abs(res.p0 - ideal60.p0).max() < 1e-8  # the truth, but not found often enough to trust
    assert res.converged and not res.answered
    assert res.checks_failed == ["ambiguous_minimum"]
    assert "AMBIGUOUS MINIMUM" in res.message and "try more starts" in res.message
    doc = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert doc["success"] is False and doc["p0"] is None and doc["checks_failed"] == ["ambiguous_minimum"]
    assert doc["search"]["ambiguous"] is True and doc["search"]["ambiguity"] == "few starts"


def test_a_close_minimum_that_is_another_answer_is_ambiguous(robot, ideal60):
    """Two stage-2 minima put in a pool by hand: the truth, and another answer (separated from
    it beyond the threshold) whose chi-square is made close to the truth's, then far from it."""
    from cdprlib.calibration import multistart

    log = ideal60.to_log()
    pool = multistart.MinimaPool(robot, log, None, None, 1e-4)
    truth = np.r_[ideal60.sigma0, ideal60.l0]
    other = truth + np.r_[np.zeros(robot.n), np.full(robot.n, 0.05)]  # 5 cm longer cables: another answer
    pool.s2, pool.P2 = np.vstack([truth, other]), np.stack([ideal60.poses[1:]] * 2)
    pool.cost2, pool.status2 = np.array([0.0, 1e-3]), np.array([1, 1])
    minima = [{"i": 0, "cost": 0.0, "count": 10}, {"i": 1, "cost": 1e-3, "count": 10}]
    q = multistart.ambiguity_threshold(2 * robot.n)
    assert q == pytest.approx(scipy.stats.chi2.ppf(0.99, 2 * robot.n), rel=1e-9)
    assert pool.separation(0, 1) > q  # a different answer
    for chi2_other, close in ((0.5 * q, True), (2.0 * q, False)):
        pool.describe(1)["chi2"] = chi2_other
        pool.describe(1)["admissible"] = True
        chosen, skipped, rival = pool.choose(minima)
        assert (chosen, skipped, rival) == (0, 0, 1)
        sm = summary_of(pool, minima, chosen, skipped, rival, unfollowed=0, rounds=1, seed=0, few_applies=True)
        assert sm.ambiguous is close and sm.ambiguity == ("close minimum" if close else "")
        assert sm.chi2_gap == pytest.approx(chi2_other, rel=1e-6) and sm.separation > q
    # a nearby minimum within the noise is the same answer: not a rival, and its starts count
    pool.s2[1] = truth + 1e-9
    assert pool.separation(0, 1) < q and pool.choose(minima)[2] is None and pool.reached(minima, 0) == 20


# ------------------------------------------------------------------ the CLI

@pytest.fixture(scope="module")
def permille_log_file(tmp_path_factory, ideal60):
    path = tmp_path_factory.mktemp("search") / "log.csv"
    write_log(_permille(ideal60.to_log()), path)
    return path


def test_cli_guess_search_json(permille_log_file, ideal60, capsys):
    status = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(permille_log_file), "--guess", "search",
                       "--seed", "3", "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    doc = json.loads(out)
    assert doc["guess"] == "search" and doc["search"]["seed"] == 3
    assert {"starts", "converged", "reached_best", "next_best_cost", "next_best_p0_distance",
            "skipped_inadmissible"} <= set(doc["search"])
    assert np.abs(np.array(doc["p0"]) - ideal60.p0).max() < 1e-8
    assert "search over" in err


def test_cli_eq29_on_a_log_not_in_newtons_exits_2(permille_log_file, capsys):
    for extra in ([], ["--guess", "eq29"]):
        status = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(permille_log_file), *extra])
        out, err = capsys.readouterr()
        assert status == 2 and out == "" and "not newtons" in err and "--guess search" in err


def test_cli_start_pose_on_a_log_not_in_newtons(permille_log_file, ideal60, capsys):
    start = [f"{v:.6f}" for v in ideal60.p0 + 0.05]
    status = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(permille_log_file), "--start-pose",
                       *start, "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    doc = json.loads(out)
    assert doc["guess"] == "pose" and doc["search"]["starts"] == 1
    assert math.isclose(doc["p0"][0], ideal60.p0[0], abs_tol=1e-8)


def test_cli_an_ambiguous_minimum_exits_1(permille_log_file, monkeypatch, capsys):
    _few_starts(monkeypatch)
    status = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(permille_log_file), "--guess", "search",
                       "--json"])
    out, err = capsys.readouterr()
    assert status == 1, err
    doc = json.loads(out)
    assert doc["success"] is False and doc["checks_failed"] == ["ambiguous_minimum"] and doc["p0"] is None
    assert "AMBIGUOUS MINIMUM" in err

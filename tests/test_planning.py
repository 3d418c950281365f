"""The acquisition planner (cdprlib.planning): its predictions against direct computations, and its safety checks."""

from __future__ import annotations

import math

import pathlib
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from cdprlib.acquisition import simulate_acquisition, tension_schedule
from cdprlib.calibration import calibrate
from cdprlib.calibration.evidence.covariance import shared_covariance
from cdprlib.continuation import follow_equilibria, start_equilibrium
from cdprlib.noise import MeasurementModel
from cdprlib.planning import (MIN_POSE_DETERMINACY, PlanningError, SafetyLimits, Target, TimeModel, candidate_equilibria,
                              candidate_pool, check_poses, design_model, determined, evaluate_setpoints, move, plan_acquisition,
                              pose_determinacy, safe_candidates, set_information, tension_determinacy)
from cdprlib.planning.setpoints import MOVE_KINDS

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "experiments"))

from _random_robots import UnusableSpec, build_case, robot_specs  # noqa: E402

NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
T0 = np.array([40.0, 40.0, 40.0])


@pytest.fixture(scope="module")
def paper_plan(paper_robot):
    limits = SafetyLimits.make(3, 40.0, 80.0)
    return plan_acquisition(paper_robot, T0, limits, NOISE, Target(1.5e-3, 1.5e-3), random=60)


def _verify_safe(robot, plan, limits):
    """An independent check of a plan: the set-points followed one after the other by the
    sequential continuation (the simulator's path), each pose stable, clear and in the box."""
    acq = simulate_acquisition(robot, setpoints=plan.T)
    assert np.abs(acq.poses - plan.poses).max() < 1e-7
    assert (acq.margin[1:] > 0).all()
    assert limits.holds_tensions(plan.T).all()
    clear, inside, _ = check_poses(robot, acq.poses, limits)
    assert clear.all() and inside.all()
    # every straight move, refined: the poses along each one clear and inside too
    for a, b in zip(plan.T[:-1], plan.T[1:]):
        path = a[None, :] + np.linspace(0, 1, 9)[:, None] * (b - a)[None, :]
        poses, margin = follow_equilibria(robot, path, acq.poses[np.flatnonzero((plan.T == a).all(1))[0]])
        c2, i2, _ = check_poses(robot, poses, limits)
        assert c2.all() and i2.all() and (margin > 0).all()


def test_set_information_sums_to_the_calibration_covariance(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    T = tension_schedule(T0, 2 * T0, 12)
    P, _ = follow_equilibria(paper_robot, T, p0)
    dm = design_model(paper_robot, T0, p0, T[1:], P[1:], NOISE)
    # the sum of the per-set terms is the one covariance path's S and covariance
    cov_s, S = shared_covariance(dm.A, dm.B, dm.whole.row_std)
    S_k, Om_k = set_information(dm.A, dm.B, dm.whole.row_std)
    np.testing.assert_allclose(S_k.sum(0), S, rtol=1e-10, atol=1e-12 * np.abs(S).max())
    np.testing.assert_allclose(dm.covariance(np.arange(12)), dm.whole.cov_p0, rtol=1e-8,
                               atol=1e-10 * np.abs(dm.whole.cov_p0).max())


def test_plan_prediction_matches_the_calibration_of_its_log(paper_robot, paper_plan):
    """The report's p0 std is what calibrate reports for the plan's own (simulated) log."""
    acq = simulate_acquisition(paper_robot, setpoints=paper_plan.T)
    res = calibrate(paper_robot, acq.to_log(), noise=NOISE)
    np.testing.assert_allclose(paper_plan.rmse_p0, res.p0_std, rtol=1e-6)  # std and bias in quadrature, as calibrate reports
    rep = paper_plan.report()
    assert rep["sets"] == paper_plan.T.shape[0] - 1
    assert rep["met"] is True and rep["reason"] == "target met"
    assert max(rep["p0_rmse"]) <= 1.5e-3
    np.testing.assert_allclose(rep["acquisition_time_s"], TimeModel().seconds(paper_plan.T))
    steps = np.abs(np.diff(paper_plan.T, axis=0)).max(1)
    assert rep["acquisition_time_s"] == pytest.approx(4.0 * steps.size + 0.05 * steps.sum())
    assert rep["tension_range_N"][0] == pytest.approx(paper_plan.T[1:].min(0).tolist())
    assert rep["min_swivel_clearance_rad"] == pytest.approx(paper_plan.clearances.min())


def test_plan_is_safe_by_an_independent_check(paper_robot, paper_plan):
    _verify_safe(paper_robot, paper_plan, SafetyLimits.make(3, 40.0, 80.0))


def test_no_repeated_setpoint(paper_plan):
    T = np.round(paper_plan.T[1:], 9)
    assert len(np.unique(T, axis=0)) == T.shape[0]


def test_box_reroutes_the_plan(paper_robot):
    """A box whose face cuts through the candidates' poses: the plan keeps inside it."""
    p0 = start_equilibrium(paper_robot, T0)
    free = SafetyLimits.make(3, 40.0, 80.0)
    pool = candidate_pool(T0, free, random=60)
    poses, ok = candidate_equilibria(paper_robot, T0, p0, pool)
    lo, hi = np.full(3, -50.0), np.full(3, 50.0)
    med = np.median(poses[ok, 0])
    if med > p0[0]:
        hi[0] = max(med, p0[0] + 1e-3)  # a face through the middle of the candidates, the start inside
    else:
        lo[0] = min(med, p0[0] - 1e-3)
    limits = SafetyLimits.make(3, 40.0, 80.0, box=(lo, hi))
    plan = plan_acquisition(paper_robot, T0, limits, NOISE, Target(1.5e-3, 1.5e-3), random=60, max_sets=40)
    assert plan.pool_safe < 0.8 * plan.pool_size  # a good part of the candidates is outside
    _verify_safe(paper_robot, plan, limits)


def test_start_outside_the_box_or_too_close_to_an_axis_is_refused(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    box = (p0[:3] + 0.1, p0[:3] + 0.2)
    with pytest.raises(PlanningError, match="outside the box"):
        plan_acquisition(paper_robot, T0, SafetyLimits.make(3, 40, 80, box=box), NOISE, Target(1e-3, 1e-3))
    with pytest.raises(PlanningError, match="swivel axis"):
        plan_acquisition(paper_robot, T0, SafetyLimits.make(3, 40, 80, min_clearance=math.radians(85)), NOISE,
                         Target(1e-3, 1e-3))
    with pytest.raises(PlanningError, match="outside the tension limits"):
        plan_acquisition(paper_robot, T0, SafetyLimits.make(3, 45, 80), NOISE, Target(1e-3, 1e-3))


def test_clearance_limit_is_kept(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    c0 = check_poses(paper_robot, p0, SafetyLimits.make(3, 40, 80))[2][0]
    limits = SafetyLimits.make(3, 40.0, 80.0, min_clearance=c0 - math.radians(1.0))
    plan = plan_acquisition(paper_robot, T0, limits, NOISE, Target(3e-3, 3e-3), random=60, max_sets=30)
    assert plan.pool_safe < plan.pool_size
    assert (plan.clearances >= limits.min_clearance).all()
    _verify_safe(paper_robot, plan, limits)


def test_slack_or_inverted_limits_are_refused():
    with pytest.raises(ValueError):
        SafetyLimits.make(3, 0.0, 80.0)  # a slack cable
    with pytest.raises(ValueError):
        SafetyLimits.make(3, -5.0, 80.0)
    with pytest.raises(ValueError, match="must exceed"):
        SafetyLimits.make(3, 80.0, 40.0)
    with pytest.raises(ValueError):
        SafetyLimits.make(3, 40.0, 80.0, box=([0, 0, 0], [0, 1, 1]))
    with pytest.raises(ValueError):
        Target(0.0, 1e-3)
    with pytest.raises(ValueError):
        Target(1e-3, float("nan"))


def test_move_refuses_a_jump_an_ambiguous_end_and_tensions_out_of_limits(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    wide = SafetyLimits.make(3, 0.5, 400.0)
    # out of the limits
    assert not move(paper_robot, T0, p0, np.array([40.0, 40.0, 90.0]), SafetyLimits.make(3, 40, 80)).ok
    # an end pose other than the set-point's own: ambiguous
    mv = move(paper_robot, T0, p0, np.array([60.0, 40.0, 40.0]), wide, expected=p0)
    assert not mv.ok and "ambiguous" in mv.reason
    # a set-point whose equilibrium is lost on the way (a fold: the platform would jump)
    mv = move(paper_robot, T0, p0, np.array([0.5, 400.0, 0.5]), SafetyLimits.make(3, 0.5, 400.0, min_clearance=0.0))
    assert not mv.ok and "jump" in mv.reason and np.isnan(mv.pose).all()


def test_plan_routes_around_unreachable_setpoints(paper_robot):
    """With limits so wide that many set-points lose the equilibrium, the plan uses only reachable ones."""
    limits = SafetyLimits.make(3, 5.0, 400.0, min_clearance=0.0)
    plan = plan_acquisition(paper_robot, T0, limits, NOISE, Target(1.5e-3, 1.5e-3), random=60, max_sets=30)
    assert plan.pool_safe < plan.pool_size
    _verify_safe(paper_robot, plan, limits)


def test_unreachable_candidates_are_dropped(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    wide = SafetyLimits.make(3, 0.5, 400.0)
    pool = candidate_pool(T0, wide, random=20)
    poses, ok = candidate_equilibria(paper_robot, T0, p0, pool)
    assert ok.any()
    assert np.isnan(poses[~ok]).all()
    # each reachable one is reached by the continuation along its straight move
    for i in np.flatnonzero(ok)[:5]:
        path = T0[None, :] + np.linspace(0, 1, 5)[:, None] * (pool[i] - T0)[None, :]
        np.testing.assert_allclose(follow_equilibria(paper_robot, path, p0)[0][-1], poses[i], atol=1e-8)


def test_unmeetable_target_says_so_with_the_best_std(paper_robot):
    limits = SafetyLimits.make(3, 40.0, 80.0)
    plan = plan_acquisition(paper_robot, T0, limits, NOISE, Target(1e-6, 1e-6), random=40, max_sets=10)
    assert not plan.met
    assert "cannot be met within the limits" in plan.reason
    rep = plan.report()
    assert all(v > 1e-6 for v in rep["pool"]["p0_std_all_usable"][:3])
    assert rep["sets"] == 10
    # the best std is that of every usable candidate, the plan's own sets included: recomputed here
    p0 = start_equilibrium(paper_robot, T0)
    pool, poses, _ = safe_candidates(paper_robot, T0, p0, limits, random=40)
    dm = design_model(paper_robot, T0, p0, pool, poses, NOISE)
    fixed, _ = determined(dm, limits.min_tension_z, limits.min_pose_determinacy)
    best = np.sqrt(np.diag(dm.covariance(np.flatnonzero(fixed))))
    np.testing.assert_allclose(plan.pool_std, best, rtol=1e-9)
    assert f"every one of the {int(fixed.sum())} usable candidates" in plan.reason


def test_sequential_continues_a_measured_acquisition(paper_robot):
    limits = SafetyLimits.make(3, 40.0, 80.0)
    acq = simulate_acquisition(paper_robot, T0, 2 * T0, 12)
    nxt = plan_acquisition(paper_robot, T0, limits, NOISE, Target(1e-4, 1e-4), measured=acq.T[1:], max_new=1)
    assert nxt.measured == 12 and nxt.sets == 13
    np.testing.assert_array_equal(nxt.T[:13], acq.T)
    assert "proposed" in nxt.reason
    done = plan_acquisition(paper_robot, T0, limits, NOISE, Target(1.0, 1.0), measured=acq.T[1:], max_new=1)
    assert done.met and done.sets == 12


def test_estimated_group_changes_the_plan(paper_robot):
    """With winch-scale estimated, the same target needs more sets (or is not met)."""
    limits = SafetyLimits.make(3, 40.0, 80.0)
    base = plan_acquisition(paper_robot, T0, limits, NOISE, Target(2e-3, 2e-3), random=40, max_sets=60)
    ws = plan_acquisition(paper_robot, T0, limits, NOISE, Target(2e-3, 2e-3), random=40, max_sets=60,
                          estimate=("winch-scale",))
    assert base.met
    assert ws.sets > base.sets or not ws.met
    assert np.all(ws.std_p0 >= 0)


def test_bad_sensors_refused(paper_robot):
    with pytest.raises(ValueError, match="sensors"):
        plan_acquisition(paper_robot, T0, SafetyLimits.make(3, 40, 80), NOISE, Target(1e-3, 1e-3),
                         sensors=("swivel", "inclinometer"))


@settings(max_examples=4, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(spec=robot_specs())
def test_plans_on_random_robots_are_safe_and_predict_their_calibration(spec):
    """Random robots (2 to 5 cables, any layout and swivel axes): every planned set-point passes the
    independent check, and the report's std is what calibrate says for the plan's own log."""
    try:
        case = build_case(spec)
    except UnusableSpec:
        return
    limits = SafetyLimits.make(spec.n, case.T0, case.Tm)
    sched = evaluate_setpoints(case.robot, tension_schedule(case.T0, case.Tm, spec.lam), limits, NOISE,
                               Target(1.0, 1.0))
    target = Target(float(sched.rmse_p0[:3].max()), float(sched.rmse_p0[3:].max()))
    plan = plan_acquisition(case.robot, case.T0, limits, NOISE, target, random=40)
    _verify_safe(case.robot, plan, limits)
    if plan.sets:  # every planned set's own readings determine its pose and its tensions
        dm = design_model(case.robot, plan.T[0], plan.poses[0], plan.T[1:], plan.poses[1:], NOISE)
        assert (pose_determinacy(dm) >= MIN_POSE_DETERMINACY).all()
        assert (tension_determinacy(dm) >= limits.min_tension_z).all()
        np.testing.assert_allclose(plan.tension_z, tension_determinacy(dm), rtol=1e-9)
    if plan.met and plan.sets >= 3:
        acq = simulate_acquisition(case.robot, setpoints=plan.T)
        res = calibrate(case.robot, acq.to_log(), noise=NOISE)
        np.testing.assert_allclose(plan.rmse_p0, res.p0_std, rtol=1e-4)
    else:
        assert plan.reason != "target met"


def test_tension_determinacy_against_a_sampled_pose_error(paper_robot):
    """The std of Eq. (12)'s tensions that a set's own readings leave, against sampling: reading
    errors e ~ N(0, C_k) (scaled small), the pose moved by the least-squares step -B_k^+ e, and the
    tensions evaluated there by the model itself."""
    p0 = start_equilibrium(paper_robot, T0)
    pool = np.array([[60.0, 40.0, 40.0], [40.0, 80.0, 55.0], [80.0, 80.0, 40.0]])
    poses, ok = candidate_equilibria(paper_robot, T0, p0, pool)
    assert ok.all()
    dm = design_model(paper_robot, T0, p0, pool, poses, NOISE)
    z = tension_determinacy(dm)
    pb = dm.problem
    s, P = pb.split_x(dm.x)
    w = np.ones((pb.lam, pb.m)) if pb.w is None else pb.w
    rng = np.random.default_rng(3)
    eps = 1e-3  # small errors: the linear regime
    for k in range(pool.shape[0]):
        e = rng.normal(size=(4000, pb.m)) * (eps * w[k] * dm.row_sd)[None, :]
        dp = -(np.linalg.pinv(dm.B[k]) @ e.T).T
        T_k = pb.evaluate(P[k][None, :] + dp, s).T  # (4000, n)
        sd = T_k.std(axis=0) / eps
        np.testing.assert_allclose(pool[k], pb.evaluate(P[k][None, :], s).T[0], rtol=1e-6)
        np.testing.assert_allclose(z[k], (pool[k] / sd).min(), rtol=0.06)


def test_pose_determinacy_sees_an_undetermined_pose_and_ignores_units(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    pool = np.array([[60.0, 40.0, 40.0], [40.0, 80.0, 55.0], [80.0, 80.0, 40.0]])
    poses, _ = candidate_equilibria(paper_robot, T0, p0, pool)
    dm = design_model(paper_robot, T0, p0, pool, poses, NOISE)
    d = pose_determinacy(dm)
    assert (d > MIN_POSE_DETERMINACY).all()
    # a unit change of a pose coordinate (mm for m) scales its column: the determinacy is the same
    B = dm.B.copy()
    B[:, :, 0] *= 1e-3
    np.testing.assert_allclose(pose_determinacy(type(dm)(**{**dm.__dict__, "B": B})), d, rtol=1e-9)
    # a direction no row sees (two columns proportional): not determined
    B[:, :, 1] = 2.0 * B[:, :, 0]
    assert (pose_determinacy(type(dm)(**{**dm.__dict__, "B": B})) < 1e-12).all()


def test_undetermined_candidates_are_not_used(paper_robot):
    """A tension determinacy no candidate reaches leaves no usable candidate: no set is planned and
    the plan says so; 0 turns the check off."""
    high = SafetyLimits.make(3, 40.0, 80.0, min_tension_z=1e12)
    plan = plan_acquisition(paper_robot, T0, high, NOISE, Target(1.5e-3, 1.5e-3), random=20)
    assert plan.sets == 0 and not plan.met and plan.pool_determined == 0 and plan.pool_safe > 0
    assert plan.reason.startswith("no candidate set-point left")
    off = plan_acquisition(paper_robot, T0, SafetyLimits.make(3, 40.0, 80.0, min_tension_z=0.0), NOISE,
                           Target(1.5e-3, 1.5e-3), random=20)
    assert off.met and off.pool_determined == off.pool_safe
    with pytest.raises(ValueError, match="min_tension_z"):
        SafetyLimits.make(3, 40.0, 80.0, min_tension_z=-1.0)
    with pytest.raises(ValueError, match="min_pose_determinacy"):
        SafetyLimits.make(3, 40.0, 80.0, min_pose_determinacy=2.0)


def test_safe_candidates_and_move_kinds(paper_robot):
    p0 = start_equilibrium(paper_robot, T0)
    everything, _ = candidate_equilibria(paper_robot, T0, p0, candidate_pool(T0, SafetyLimits.make(3, 40.0, 80.0),
                                                                                  random=30))
    hi = np.full(3, 50.0)
    hi[2] = max(float(np.median(everything[np.isfinite(everything[:, 2]), 2])), p0[2] + 1e-3)  # a face through them
    limits = SafetyLimits.make(3, 40.0, 80.0, box=(np.full(3, -50.0), hi))
    pool, poses, drawn = safe_candidates(paper_robot, T0, p0, limits, random=30)
    assert 0 < pool.shape[0] < drawn
    clear, inside, _ = check_poses(paper_robot, poses, limits)
    assert clear.all() and inside.all()
    mv = move(paper_robot, T0, p0, np.array([90.0, 40.0, 40.0]), limits)
    assert not mv.ok and mv.kind == MOVE_KINDS[0]
    assert move(paper_robot, T0, p0, pool[0], limits).kind == ""

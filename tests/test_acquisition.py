"""Tests of cdprlib.acquisition: the tension schedule and the simulated acquisition of Sec. 4."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib import design
from cdprlib import continuation as contmod
from cdprlib.continuation import AcquisitionError, follow_equilibria, start_equilibrium
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition, tension_schedule
from cdprlib.io.logs import format_log
from cdprlib.equilibria import Equilibrium, static_equilibria
from cdprlib.kinematics import inverse_kinematics
from cdprlib.statics import wrench_residual

from conftest import P0_PAPER, PAPER_ROBOT, T0, TM

ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py




@pytest.fixture(scope="module")
def acq12(robot):
    return simulate_acquisition(robot, T0, TM, 12)


# --------------------------------------------------------------------- schedule

def test_schedule_paper_lambda_12():
    T = tension_schedule(T0, TM, 12)
    expected = np.array([
        [40, 40, 40],
        [60, 40, 40], [80, 40, 40], [60, 40, 40], [40, 40, 40],
        [40, 60, 40], [40, 80, 40], [40, 60, 40], [40, 40, 40],
        [40, 40, 60], [40, 40, 80], [40, 40, 60], [40, 40, 40],
    ], dtype=float)
    np.testing.assert_array_equal(T, expected)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 5),
    m=st.integers(1, 7),
    data=st.data(),
)
def test_schedule_structure(n, m, data):
    T0v = np.array(data.draw(st.lists(st.floats(1.0, 100.0), min_size=n, max_size=n)))
    gap = np.array(data.draw(st.lists(st.floats(0.5, 100.0), min_size=n, max_size=n)))
    Tmv = T0v + gap
    lam = 2 * n * m
    T = tension_schedule(T0v, Tmv, lam)
    assert T.shape == (lam + 1, n)
    np.testing.assert_array_equal(T[0], T0v)
    dT = 2 * n * (Tmv - T0v) / lam
    for j in range(n):
        block = T[1 + 2 * m * j: 1 + 2 * m * (j + 1)]
        others = np.delete(block, j, axis=1)
        np.testing.assert_array_equal(others, np.broadcast_to(np.delete(T0v, j), others.shape))
        levels = np.r_[np.arange(1, m + 1), np.arange(m - 1, -1, -1)]
        np.testing.assert_allclose(block[:, j], T0v[j] + levels * dT[j], rtol=1e-12)
        assert block[m - 1, j] == Tmv[j]  # the top of each ramp is exactly Tm
        assert block[-1, j] == T0v[j]  # and each ramp ends exactly at T0


@pytest.mark.parametrize("lam", [0, -6, 5, 13, 20, 7.5, True])
def test_schedule_rejects_lambda_not_multiple_of_2n(lam):
    with pytest.raises(ValueError, match="lambda"):
        tension_schedule(T0, TM, lam)


def test_schedule_rejects_bad_tensions():
    with pytest.raises(ValueError, match="Tm must exceed T0.*cable 2"):
        tension_schedule(T0, [80.0, 40.0, 80.0], 12)
    with pytest.raises(ValueError, match="> 0 N"):
        tension_schedule([40.0, 0.0, 40.0], TM, 12)
    with pytest.raises(ValueError, match="finite"):
        tension_schedule([40.0, np.nan, 40.0], TM, 12)
    with pytest.raises(ValueError, match="3 values"):
        tension_schedule(T0, [80.0, 80.0], 12)


# --------------------------------------------------------------------- simulation

def test_simulation_ideal_paper(robot, acq12):
    acq = acq12
    assert acq.lam == 12 and acq.n == 3
    np.testing.assert_array_equal(acq.T, tension_schedule(T0, TM, 12))
    np.testing.assert_array_equal(acq.T_actual, acq.T)
    # the start pose is the paper's (Sec. 5.1), within the errata's 1.5 mm / 1 mrad
    np.testing.assert_allclose(acq.p0, P0_PAPER, atol=2e-3)
    # every recorded pose is an equilibrium for its set-point, and stable
    kin = inverse_kinematics(robot, acq.poses)
    res = np.abs(wrench_residual(robot, kin, acq.T)).max()
    assert res < 1e-8
    assert (acq.margin > 1.0).all()
    # ideal measurements: the exact increments, zero at k = 0
    np.testing.assert_allclose(acq.dl, kin.l - kin.l[0], atol=1e-15)
    np.testing.assert_allclose(acq.dsigma, acq.sigma - acq.sigma[0], atol=1e-15)
    np.testing.assert_array_equal(acq.dl[0], 0.0)
    np.testing.assert_array_equal(acq.dsigma[0], 0.0)
    # the end of each ramp is back at T0, hence at p0 (continuation stays on the branch)
    for k in (4, 8, 12):
        np.testing.assert_allclose(acq.poses[k], acq.p0, atol=1e-9)
    truth = acq.truth()
    assert set(truth) == {"p0", "sigma0", "l0", "poses"}
    assert len(truth["poses"]) == 12 and len(truth["poses"][0]) == 6
    np.testing.assert_allclose(truth["l0"], [1.470, 1.509, 1.543], atol=3e-3)


def test_continuation_stays_on_the_unique_stable_branch(robot, acq12):
    # at the top of the first ramp, the multi-start finds the same (unique) stable pose
    eqs = [e for e in static_equilibria(robot, acq12.T[2]) if e.stable]
    assert len(eqs) == 1
    np.testing.assert_allclose(eqs[0].pose, acq12.poses[2], atol=1e-8)


def test_log_of_a_simulation(acq12):
    log = acq12.to_log()
    np.testing.assert_array_equal(log.T, acq12.T)
    np.testing.assert_array_equal(log.dl, acq12.dl)
    assert log.lam == 12 and log.n == 3


def _rotated_robot(robot, beta):
    """The paper robot with pulley 1's frame turned by beta about its swivel axis (sigma_1 shifts by -beta)."""
    return design.rotate_pulleys(robot, [[0.0, 0.0, beta], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def test_swivel_increments_are_unwrapped(robot, acq12):
    # put sigma_1 just above -pi: the path then crosses the atan2 cut
    beta = acq12.sigma0[0] - (-np.pi + 0.1)
    r2 = _rotated_robot(robot, beta)
    acq = simulate_acquisition(r2, T0, TM, 12)
    wrapped = inverse_kinematics(r2, acq.poses).sigma[:, 0]
    assert np.abs(np.diff(wrapped)).max() > np.pi  # the model's sigma jumps by 2 pi ...
    assert np.abs(np.diff(acq.dsigma[:, 0])).max() < 0.5  # ... the encoder increments do not
    assert acq.dsigma[:, 0].min() < -0.1 - 1e-3  # and they go past -pi - sigma0
    # the same increments as on the original robot (a frame rotation about k only shifts sigma)
    np.testing.assert_allclose(acq.dsigma, acq12.dsigma, atol=1e-10)


def test_quantization(robot):
    model = MeasurementModel(quantize=True, drum_radius=0.03)
    qs, ql = model.swivel_resolution, model.length_resolution
    assert qs == pytest.approx(2 * np.pi / 2 ** 16)
    assert ql == pytest.approx(2 * np.pi * 0.03 / 2 ** 20)
    a = simulate_acquisition(robot, T0, TM, 12, model=model, seed=1)
    b = simulate_acquisition(robot, T0, TM, 12, model=model, seed=1)
    c = simulate_acquisition(robot, T0, TM, 12, model=model, seed=2)
    np.testing.assert_array_equal(a.dl, b.dl)  # seeded
    assert not np.array_equal(a.dl, c.dl)
    el, es = a.dl - (a.l - a.l[0]), a.dsigma - (a.sigma - a.sigma[0])
    assert np.abs(el).max() < ql and np.abs(es).max() < qs
    assert np.abs(el).max() > 0.05 * ql  # it does quantize
    np.testing.assert_allclose(a.dl / ql, np.round(a.dl / ql), atol=1e-6)  # whole counts
    np.testing.assert_allclose(a.dsigma / qs, np.round(a.dsigma / qs), atol=1e-6)


def test_gaussian_noise(robot):
    model = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    a = simulate_acquisition(robot, T0, TM, 60, model=model, seed=5)
    el = (a.dl - (a.l - a.l[0]))[1:]
    es = (a.dsigma - (a.sigma - a.sigma[0]))[1:]
    assert np.std(el) == pytest.approx(1e-4, rel=0.2)
    assert np.std(es) == pytest.approx(1e-3, rel=0.2)
    np.testing.assert_array_equal(a.dl[0], 0.0)
    # the effects draw from independent streams: adding another effect keeps these draws
    b = simulate_acquisition(robot, T0, TM, 60, model=MeasurementModel(dl_std=1e-4), seed=5)
    np.testing.assert_allclose((b.dl - (b.l - b.l[0]))[1:], el, atol=1e-15)


def test_tension_error(robot):
    a = simulate_acquisition(robot, T0, TM, 12, model=MeasurementModel(tension_std=2.0), seed=0)
    assert not np.allclose(a.T_actual, a.T)
    np.testing.assert_array_equal(a.to_log().T, a.T)  # the log records the commanded set-points
    kin = inverse_kinematics(robot, a.poses)
    assert np.abs(wrench_residual(robot, kin, a.T_actual)).max() < 1e-8
    assert np.abs(a.p0 - start_equilibrium(robot, T0)).max() > 1e-4  # the real start moved


def test_measurement_model_validation():
    with pytest.raises(ValueError, match="drum radius"):
        MeasurementModel(quantize=True)
    with pytest.raises(ValueError, match="dl_std"):
        MeasurementModel(dl_std=-1.0)
    with pytest.raises(ValueError, match="swivel_bits"):
        MeasurementModel(swivel_bits=0)
    with pytest.raises(ValueError, match="drum_radius"):
        MeasurementModel(drum_radius=0.0)
    assert MeasurementModel().ideal and not MeasurementModel(dsigma_std=1e-3).ideal


# --------------------------------------------------------------------- errors

def _fake_equilibrium(pose, stable):
    return Equilibrium(pose=np.asarray(pose, float), l=np.ones(3), sigma=np.zeros(3), tension=T0.copy(),
                       residual_max=0.0, stable=stable, stable_locked=stable, min_eigenvalue=1.0 if stable else -1.0,
                       min_eigenvalue_locked=1.0, eigenvalues=np.ones(6), potential=0.0)


def test_several_stable_starts_are_an_error_unless_a_start_pose_is_given(robot, monkeypatch):
    p0 = start_equilibrium(robot, T0)
    other = p0 + np.array([0.3, 0, 0, 0, 0, 0])
    monkeypatch.setattr(contmod, "static_equilibria",
                        lambda *a, **k: [_fake_equilibrium(p0, True), _fake_equilibrium(other, True)])
    cdprlib.continuation.clear_start_cache()  # the multi-start must run again, on the fake equilibria
    with pytest.raises(AcquisitionError, match="2 stable equilibria") as exc:
        simulate_acquisition(robot, T0, TM, 12)
    assert exc.value.k == 0
    acq = simulate_acquisition(robot, T0, TM, 12, start_pose=p0 + 1e-3)
    np.testing.assert_allclose(acq.p0, p0, atol=1e-9)


def test_no_stable_start_is_an_error(robot, monkeypatch):
    monkeypatch.setattr(contmod, "static_equilibria", lambda *a, **k: [_fake_equilibrium(np.zeros(6), False)])
    cdprlib.continuation.clear_start_cache()  # the multi-start must run again, on the fake equilibria
    with pytest.raises(AcquisitionError, match="no stable equilibrium"):
        start_equilibrium(robot, T0)


def test_the_start_pose_is_found_once_per_robot_and_T0(robot, monkeypatch):
    """Sec. 4: the start pose for T0 is computed once; a later call with the same robot numbers,
    T0 and multi-start arguments returns the same bits without running the multi-start."""
    cdprlib.continuation.clear_start_cache()
    p0 = start_equilibrium(robot, T0)
    calls = []

    def counted(*args, **kwargs):
        calls.append(args[1])
        return static_equilibria(*args, **kwargs)

    monkeypatch.setattr(contmod, "static_equilibria", counted)
    again = start_equilibrium(robot, T0)
    assert calls == [] and again.tobytes() == p0.tobytes()
    again[0] += 1.0  # a copy: the kept pose is not changed through it
    assert start_equilibrium(robot, T0).tobytes() == p0.tobytes()
    twin = cdprlib.load_robot(ROBOT)  # another object, the same numbers
    assert start_equilibrium(twin, T0).tobytes() == p0.tobytes() and calls == []
    # what the pose depends on is in the key: T0, the robot's numbers, the multi-start's arguments
    start_equilibrium(robot, T0 + 1.0)
    start_equilibrium(cdprlib.Robot.from_dict({**robot.to_dict(), "platform": {
        **robot.to_dict()["platform"], "mass": robot.mass * 1.01}}), T0)
    start_equilibrium(robot, T0, starts=50)
    start_equilibrium(robot, T0, seed=1)
    assert len(calls) == 4
    cdprlib.continuation.clear_start_cache()
    np.testing.assert_array_equal(start_equilibrium(robot, T0), p0)  # the same deterministic multi-start
    assert len(calls) == 5


def test_an_ambiguous_start_is_not_kept(robot, monkeypatch):
    cdprlib.continuation.clear_start_cache()
    p0 = start_equilibrium(robot, T0)
    monkeypatch.setattr(contmod, "static_equilibria",
                        lambda *a, **k: [_fake_equilibrium(p0 + 0.1, True), _fake_equilibrium(p0 + 0.3, True)])
    cdprlib.continuation.clear_start_cache()
    for _ in range(2):  # raised again: an error is not kept
        with pytest.raises(AcquisitionError, match="2 stable equilibria"):
            start_equilibrium(robot, T0)
    monkeypatch.undo()
    np.testing.assert_array_equal(start_equilibrium(robot, T0), p0)


def test_unstable_start_pose_is_an_error(robot):
    unstable = [e for e in static_equilibria(robot, T0) if not e.stable][0]
    with pytest.raises(AcquisitionError, match="k = 0.*not stable"):
        start_equilibrium(robot, T0, start_pose=unstable.pose)
    with pytest.raises(AcquisitionError, match="k = 0.*not stable") as exc:
        follow_equilibria(robot, np.stack([T0, T0 + 1.0]), unstable.pose)
    assert exc.value.k == 0


def test_lost_equilibrium_names_k(robot):
    # pulling cable 1 to 200 N drags the platform into pulley 1 (the cable model ends there)
    with pytest.raises(AcquisitionError, match=r"^k = 1: the equilibrium was lost") as exc:
        simulate_acquisition(robot, T0, [200.0, 41.0, 41.0], 6)
    assert exc.value.k == 1
    with pytest.raises(AcquisitionError, match=r"^k = 5:") as exc:
        simulate_acquisition(robot, T0, [41.0, 41.0, 300.0], 6)
    assert exc.value.k == 5


def test_simulation_rejects_wrong_sizes(robot):
    with pytest.raises(ValueError, match="cables"):
        simulate_acquisition(robot, [40.0, 40.0], [80.0, 80.0], 8)
    with pytest.raises(ValueError, match="multiple of 2n"):
        simulate_acquisition(robot, T0, TM, 10)


# ------------------------------------------------------------ explicit set-points (a plan)

_ACQ_ARRAYS = ("T", "T_actual", "poses", "sigma", "l", "dl", "dsigma", "margin")


def test_setpoints_of_the_schedule_give_the_same_acquisition(robot):
    """The set-points of Sec. 4 passed explicitly: every array bit-identical, noise and pulleys included."""
    kw = dict(model=MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, tension_std=0.5), seed=4,
              swivel_torque=[0.01, -0.02, 0.0, 0.01, 0.02, 0.0], swivel_friction=[0.005, 0.0, 0.01])
    a = simulate_acquisition(robot, T0, TM, 12, **kw)
    b = simulate_acquisition(robot, setpoints=tension_schedule(T0, TM, 12), **kw)
    for name in _ACQ_ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert b.lam == 12 and b.truth() == a.truth()
    assert format_log(b.to_log()) == format_log(a.to_log())


def test_setpoints_along_another_path(robot):
    """Two cables at once, a repeated row, a way back that is not the way out: equilibria at every row."""
    T = np.array([T0, [55.0, 45.0, 40.0], [55.0, 45.0, 40.0], [70.0, 45.0, 60.0], [40.0, 65.0, 50.0], T0])
    a = simulate_acquisition(robot, setpoints=T)
    assert a.lam == 5 and a.poses.shape == (6, 6) and a.dl.shape == (6, 3)
    np.testing.assert_array_equal(a.T, T)
    kin = inverse_kinematics(robot, a.poses)
    assert np.abs(wrench_residual(robot, kin, T)).max() < 1e-8
    np.testing.assert_array_equal(a.poses[2], a.poses[1])  # a repeated set-point keeps the pose
    np.testing.assert_allclose(a.poses[5], a.p0, atol=1e-9)  # back at T0: the start pose (unique, stable)
    assert (a.margin > 0).all() and not a.dl[0].any() and not a.dsigma[0].any()
    log = a.to_log(source="plan")
    np.testing.assert_array_equal(log.T, T)
    np.testing.assert_array_equal(log.dl, a.dl)
    assert log.lam == 5


def test_setpoints_are_checked(robot):
    good = tension_schedule(T0, TM, 6)
    with pytest.raises(ValueError, match="setpoints replace T0, Tm and lam; T0, Tm, lam given too"):
        simulate_acquisition(robot, T0, TM, 6, setpoints=good)
    with pytest.raises(ValueError, match="setpoints replace T0, Tm and lam; lam given too"):
        simulate_acquisition(robot, lam=6, setpoints=good)
    with pytest.raises(ValueError, match="needs T0, Tm and lam"):
        simulate_acquisition(robot, T0, TM)
    for bad in (good[:, :2], good[:1], good[0], np.zeros((3, 3, 1))):
        with pytest.raises(ValueError, match=r"shape \(K \+ 1, n\) = \(K \+ 1, 3\)"):
            simulate_acquisition(robot, setpoints=bad)
    for value, where in ((np.nan, "row k = 2, cable 3 is nan"), (-5.0, "row k = 2, cable 3 is -5.0"),
                         (0.0, "row k = 2, cable 3 is 0.0")):
        bad = good.copy()
        bad[2, 2] = value
        with pytest.raises(ValueError, match=where):
            simulate_acquisition(robot, setpoints=bad)
    with pytest.raises(ValueError, match="array of numbers"):
        simulate_acquisition(robot, setpoints=[[40.0, "x", 40.0], [41.0, 40.0, 40.0]])

"""Tests of cdprlib.design: pulley-frame rotations, the spin invariance, the conditioning metric."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib import design
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import noisy_log
from cdprlib.calibration import calibrate
from cdprlib.fgs import wrap_angle
from cdprlib.studies import tasks as study_tasks
from cdprlib.studies.tasks import ENCODER_NOISE
from cdprlib.calibration.evidence import conditioning
from cdprlib.calibration.layout import truth_x

from conftest import PAPER_ROBOT, T0, TM

ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py
LAM = 12

angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)




@pytest.fixture(scope="module")
def paper_acq(robot):
    return cdprlib.simulate_acquisition(robot, T0, TM, LAM)


@settings(max_examples=60, deadline=None)
@given(angle, angle, angle)
def test_rotated_frames_are_proper_rotations(a, b, c):
    rob = cdprlib.load_robot(ROBOT)
    for F in rob.frames:
        G = design.rotate_frame(F, a, b, c)
        np.testing.assert_allclose(G @ G.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(G) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(np.cross(G[0], G[1]), G[2], atol=1e-12)


def test_rotation_axes_meaning(robot):
    F = robot.frames[0]
    a = 0.3
    G = design.rotate_frame(F, a)  # tilt of k about i: i kept
    np.testing.assert_allclose(G[0], F[0], atol=1e-15)
    np.testing.assert_allclose(G[2], math.cos(a) * F[2] - math.sin(a) * F[1], atol=1e-15)
    G = design.rotate_frame(F, 0.0, 0.0, a)  # spin about k: k kept, i turned towards j
    np.testing.assert_allclose(G[2], F[2], atol=1e-15)
    np.testing.assert_allclose(G[0], math.cos(a) * F[0] + math.sin(a) * F[1], atol=1e-15)
    # zeros give the robot back; the turned robot is a valid Robot with D_i kept
    r0 = design.rotate_pulleys(robot, np.zeros((3, 2)))
    np.testing.assert_array_equal(r0.frames, robot.frames)
    r1 = design.rotate_pulleys(robot, np.full((3, 3), 0.4))
    np.testing.assert_array_equal(r1.d, robot.d)
    with pytest.raises(ValueError):
        design.rotate_pulleys(robot, np.zeros((2, 2)))


def test_spin_shifts_sigma_only(robot, paper_acq):
    """gamma about k: same p0 and poses from the same log, sigma0 shifted by -gamma."""
    gamma = np.array([0.7, -2.5, 3.0])
    ang = np.zeros((3, 3))
    ang[:, 2] = gamma
    spun = design.rotate_pulleys(robot, ang)
    kin_a = cdprlib.inverse_kinematics(robot, paper_acq.poses)
    kin_b = cdprlib.inverse_kinematics(spun, paper_acq.poses)
    np.testing.assert_allclose(wrap_angle(kin_b.sigma - kin_a.sigma + gamma), 0.0, atol=1e-12)
    np.testing.assert_allclose(kin_b.l, kin_a.l, atol=1e-13)
    log = noisy_log(paper_acq, ENCODER_NOISE, 1)
    ra = calibrate(robot, log)
    rb = calibrate(spun, log)
    assert ra.answered and rb.answered
    np.testing.assert_allclose(rb.p0, ra.p0, atol=1e-9)
    np.testing.assert_allclose(rb.poses, ra.poses, atol=1e-9)
    np.testing.assert_allclose(rb.l0, ra.l0, atol=1e-10)
    np.testing.assert_allclose(wrap_angle(rb.sigma0 - ra.sigma0 + gamma), 0.0, atol=1e-9)
    # and the conditioning metric does not see the spin
    xa = truth_x(paper_acq)
    xb = xa.copy()
    xb[:3] = wrap_angle(xb[:3] - gamma)
    ma = conditioning(robot, paper_acq.to_log(), xa, ENCODER_NOISE, p0=paper_acq.p0)
    mb = conditioning(spun, paper_acq.to_log(), xb, ENCODER_NOISE, p0=paper_acq.p0)
    assert mb["kappa"] == pytest.approx(ma["kappa"], rel=1e-9)
    assert mb["p0_std"] == pytest.approx(ma["p0_std"], rel=1e-9)


@pytest.fixture(scope="module")
def paper_acq60(robot):
    return cdprlib.simulate_acquisition(robot, T0, TM, 60)


def test_conditioning_known_case(robot, paper_acq60):
    """The paper's robot and Sec. 4 acquisition at lam = 60 under the encoder-level noise:
    the known answer is the one the pulley-orientation study reports for the paper's frames
    (kappa = 510.07, predicted |e_p| spread 0.117 mm, which its 240-run Monte Carlo confirms
    with an RMS |e_p| of 0.113 mm). The metric is linear in the noise and free of its units."""
    acq = paper_acq60
    m = conditioning(robot, acq.to_log(), truth_x(acq), ENCODER_NOISE, p0=acq.p0)
    assert m["kappa"] == pytest.approx(510.07, rel=1e-4)
    assert m["p0_std"] == pytest.approx(1.1742e-4, rel=1e-3)
    assert m["smax"] >= 1.0 and m["kappa"] == pytest.approx(m["smax"] / m["smin"], rel=1e-12)
    double = MeasurementModel(dl_std=2 * ENCODER_NOISE.dl_std, dsigma_std=2 * ENCODER_NOISE.dsigma_std)
    m2 = conditioning(robot, acq.to_log(), truth_x(acq), double, p0=acq.p0)
    assert m2["p0_std"] == pytest.approx(2 * m["p0_std"], rel=1e-9)
    assert m2["kappa"] == m["kappa"]
    # without p0, Eq. (15) is solved from x as the calibration does: the same answer
    m3 = conditioning(robot, acq.to_log(), truth_x(acq), ENCODER_NOISE)
    assert m3["p0_std"] == pytest.approx(m["p0_std"], rel=1e-8)


def test_tasks_report_failures_instead_of_raising(robot):
    # tilting the swivel axis of pulley 2 by alpha = -75 deg, beta = 60 deg points it almost
    # along its cable (clearance below 1 deg): the task reports it, the clearance-constrained
    # objective refuses it
    tilt = np.radians([[0.0, 0.0], [-75.0, 60.0], [0.0, 0.0]])
    r = study_tasks.orientation_task({"robot": str(ROBOT), "angles": np.c_[tilt, np.zeros(3)].tolist(),
                                      "lam": LAM, "reps": 0}, 0)
    assert r["ok"] and r["clearance"][1] < math.radians(1.0) < min(r["clearance"][0], r["clearance"][2])
    v, metric = design.orientation_objective(robot, tilt, np.array(T0), np.array(TM), LAM, ENCODER_NOISE,
                                             math.radians(80.0), "kappa", design.MIN_CLEARANCE)
    assert v == math.inf and metric is None
    # the same tilt is accepted without the clearance constraint
    v, metric = design.orientation_objective(robot, tilt, np.array(T0), np.array(TM), LAM, ENCODER_NOISE,
                                             math.radians(80.0), "kappa", 0.0)
    assert math.isfinite(v) and metric["kappa"] == pytest.approx(10 ** v)
    # an acquisition that cannot be done (Tm below T0) is a failed task, not an exception
    r = study_tasks.orientation_task({"robot": str(ROBOT), "angles": np.zeros((3, 3)).tolist(), "lam": LAM,
                                      "Tm": [30.0, 30.0, 30.0], "reps": 0}, 0)
    assert not r["ok"] and "ValueError" in r["error"]


def test_basin_task_exact_guess_converges():
    r = study_tasks.basin_task({"robot": str(ROBOT), "lam": LAM, "delta": [0.0, 0.0, 0.0],
                           "strategies": ["eq29", "static"]}, 0)
    assert r["eq29.ok"] and r["static.ok"]
    assert r["eq29.ep"] < 1e-9

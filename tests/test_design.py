"""Tests of cdprlib.design: pulley-frame rotations, the spin invariance, the conditioning metric."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib import design
from cdprlib.calibration import CalibrationProblem, calibrate
from cdprlib.fgs import wrap_angle
from cdprlib.logs import MeasurementLog

from conftest import PAPER_ROBOT

ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py
T0, TM, LAM = [40.0, 40.0, 40.0], [80.0, 80.0, 80.0], 12

angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@pytest.fixture(scope="module")
def robot():
    return cdprlib.load_robot(ROBOT)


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
    rng = np.random.default_rng(1)
    log = design.noisy_log(paper_acq, design.DEFAULT_NOISE, rng)
    ra = calibrate(robot, log)
    rb = calibrate(spun, log)
    assert ra.success and rb.success
    np.testing.assert_allclose(rb.p0, ra.p0, atol=1e-9)
    np.testing.assert_allclose(rb.poses, ra.poses, atol=1e-9)
    np.testing.assert_allclose(rb.l0, ra.l0, atol=1e-10)
    np.testing.assert_allclose(wrap_angle(rb.sigma0 - ra.sigma0 + gamma), 0.0, atol=1e-9)
    # and the conditioning metric does not see the spin
    xa = np.concatenate([paper_acq.sigma0, paper_acq.l0, paper_acq.poses[1:].ravel()])
    xb = xa.copy()
    xb[:3] = wrap_angle(xb[:3] - gamma)
    ma = design.conditioning(robot, paper_acq.to_log(), xa, p0=paper_acq.p0)
    mb = design.conditioning(spun, paper_acq.to_log(), xb, p0=paper_acq.p0)
    assert mb["kappa"] == pytest.approx(ma["kappa"], rel=1e-9)
    assert mb["p0_std"] == pytest.approx(ma["p0_std"], rel=1e-9)


def test_conditioning_known_case(robot, paper_acq):
    """kappa and smin are those of the column-equilibrated Jacobian (22), and the linearised
    p0 spread scales with the noise and matches an explicit dense propagation."""
    log = paper_acq.to_log()
    x = np.concatenate([paper_acq.sigma0, paper_acq.l0, paper_acq.poses[1:].ravel()])
    m = design.conditioning(robot, log, x, p0=paper_acq.p0)
    J = CalibrationProblem(robot, log).jacobian(x).toarray()
    Js = J / np.linalg.norm(J, axis=0)
    s = np.linalg.svd(Js, compute_uv=False)
    assert m["kappa"] == pytest.approx(s[0] / s[-1], rel=1e-10)
    assert m["smin"] == pytest.approx(s[-1], rel=1e-10)
    # column equilibration: every column of J_s has unit norm, so smax >= 1; kappa >= 1
    assert m["smax"] >= 1.0 and m["kappa"] >= 1.0
    # the scaled kappa does not depend on the units of the unknowns (e.g. mm for l0)
    Jmm = J.copy()
    Jmm[:, 3:6] /= 1e3
    Jmm_s = Jmm / np.linalg.norm(Jmm, axis=0)
    s2 = np.linalg.svd(Jmm_s, compute_uv=False)
    assert s2[0] / s2[-1] == pytest.approx(m["kappa"], rel=1e-8)
    # linear in the noise
    m2 = design.conditioning(robot, log, x, design.NoiseLevel(2 * design.DEFAULT_NOISE.dl_std,
                                                             2 * design.DEFAULT_NOISE.dsigma_std), p0=paper_acq.p0)
    assert m2["p0_std"] == pytest.approx(2 * m["p0_std"], rel=1e-9)
    # dense propagation: dX = -J^+ dr, dp0 = F_p^+ [dsigma0; dl0; 0]
    n, mrows = 3, 9
    std = np.tile(np.r_[[design.DEFAULT_NOISE.dsigma_std] * n, [design.DEFAULT_NOISE.dl_std] * n, [0.0] * 3], LAM)
    L = np.linalg.pinv(J)[: 2 * n] * std
    Fp = cdprlib.fgs.fgs_jacobian(robot, cdprlib.inverse_kinematics(robot, paper_acq.p0[None]))[0]
    G = np.linalg.pinv(Fp)[:, : 2 * n]
    cov = G @ L @ L.T @ G.T
    assert m["p0_std"] == pytest.approx(math.sqrt(np.trace(cov[:3, :3])), rel=1e-6)


def test_noisy_log_statistics(paper_acq):
    rng = np.random.default_rng(0)
    noise = design.NoiseLevel(1e-3, 2e-3)
    log = design.noisy_log(paper_acq, noise, rng)
    assert isinstance(log, MeasurementLog)
    np.testing.assert_array_equal(log.dl[0], 0.0)
    el, es = log.dl[1:] - paper_acq.dl[1:], log.dsigma[1:] - paper_acq.dsigma[1:]
    assert np.std(el) == pytest.approx(1e-3, rel=0.35)
    assert np.std(es) == pytest.approx(2e-3, rel=0.35)


def test_tasks_report_failures_instead_of_raising():
    # a tilt that turns the swivel axis of pulley 2 towards its cable: the acquisition or the
    # clearance fails, and the task says so
    r = design.orientation_task({"robot": str(ROBOT), "angles": [[0, 0, 0], [0, 0, 0], [0, 0, 0]],
                                 "lam": LAM, "reps": 0}, 0)
    assert r["ok"] and r["kappa"] > 1 and len(r["clearance"]) == 3
    v, metric = design._objective(cdprlib.load_robot(ROBOT), np.zeros((3, 2)), np.array(T0), np.array(TM), LAM,
                                  design.DEFAULT_NOISE, 1.0, "kappa", math.radians(89.0))
    assert v == math.inf and metric is None  # the paper's clearance is below 89 deg


def test_basin_task_exact_guess_converges():
    r = design.basin_task({"robot": str(ROBOT), "lam": LAM, "delta": [0.0, 0.0, 0.0],
                           "strategies": ["eq29", "static"]}, 0)
    assert r["eq29.ok"] and r["static.ok"]
    assert r["eq29.ep"] < 1e-9

"""Gravity as a vector: a base frame that is not levelled.

The robot file's ``gravity`` may be a 3-vector. These tests check that everything that uses
gravity takes the vector: the wrench and its derivative (against finite differences, on
random robots whose gravity is up to 15 degrees from -z), the calibration's fused block,
the equilibria (a robot and its copy with the base frame rotated, gravity rotated with it,
have the same equilibria, rotated), and the calibration itself (the truth recovered on a
tilted robot, and a measurable error when the tilt is ignored).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import CalibrationProblem, calibrate, pose_block_reference
from cdprlib.equilibria import static_equilibria
from cdprlib.kinematics import inverse_kinematics
from cdprlib.io.logs import MeasurementLog
from cdprlib.rotation import alignment_rotation, angles_from_rotation, rotation_distance, rotation_matrix
from cdprlib.statics import dW_dp, external_wrench, potential, tensions, wrench_residual

from conftest import PAPER_ROBOT, T0, TM
from strategies import MAX_GRAVITY_TILT_DEG, make_random_robot, random_gravity, random_poses, well_conditioned

GRAVITY_TILTED_1DEG = (9.80665 * np.array([np.sin(np.radians(1.0)) * np.cos(0.7),
                                           np.sin(np.radians(1.0)) * np.sin(0.7),
                                           -np.cos(np.radians(1.0))])).tolist()


def tilted(robot, gravity):
    return dataclasses.replace(robot, gravity=gravity, gravity_vector=None, name=robot.name + " (tilted)")


def test_wrench_of_a_vector_gravity():
    """W = m [g; p'_G x g]; the weight is m |g| along g, whatever the frame."""
    robot = tilted(cdprlib.load_robot(PAPER_ROBOT), GRAVITY_TILTED_1DEG)
    kin = inverse_kinematics(robot, np.array([0.1, -0.2, -0.9, 0.1, -0.2, 0.3]))
    W = external_wrench(robot, kin)
    np.testing.assert_allclose(W[:3], robot.mass * np.asarray(GRAVITY_TILTED_1DEG), rtol=1e-15)
    np.testing.assert_allclose(W[3:], np.cross(kin.g_rel, W[:3]), rtol=1e-14)


def test_random_gravity_directions_stay_within_the_stated_cone():
    rng = np.random.default_rng(0)
    tilts = []
    for _ in range(400):
        g = random_gravity(rng)
        if isinstance(g, float):
            continue
        g = np.asarray(g)
        tilts.append(np.degrees(np.arccos(-g[2] / np.linalg.norm(g))))
    assert 0 < max(tilts) <= MAX_GRAVITY_TILT_DEG and len(tilts) > 200


@given(st.integers(0, 2**32 - 1), st.integers(1, 5))
@settings(max_examples=30, deadline=None)
def test_dW_dp_and_potential_match_finite_differences_for_tilted_gravity(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n, gravity=random_gravity(rng, 15.0) if rng.random() < 0.5 else
                              (9.81 * np.array([0.2, -0.1, -0.97]) / np.linalg.norm([0.2, -0.1, -0.97])).tolist())
    P = random_poses(rng, 8)
    kin = inverse_kinematics(robot, P, check=False)
    P = P[well_conditioned(kin)]
    if P.shape[0] == 0:
        return
    kin = inverse_kinematics(robot, P)
    h = 1e-6
    D = dW_dp(robot, kin)
    T = rng.uniform(1.0, 50.0, n)
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        Wp = external_wrench(robot, inverse_kinematics(robot, P + e))
        Wm = external_wrench(robot, inverse_kinematics(robot, P - e))
        fd = (Wp - Wm) / (2 * h)
        np.testing.assert_allclose(D[..., j], fd, atol=1e-6 * robot.mass * robot.gravity)
    # the potential's gradient (pose-coordinate rows) is D^T (J^T T - W): checked through Eq. (9)
    V0 = potential(robot, kin, T)
    for j in range(3):  # translation: dV/dx_j is the force row j of J^T T - W (Eq. 9)
        e = np.zeros(6)
        e[j] = h
        fd = (potential(robot, inverse_kinematics(robot, P + e), T)
              - potential(robot, inverse_kinematics(robot, P - e), T)) / (2 * h)
        np.testing.assert_allclose(fd, wrench_residual(robot, kin, T)[:, j], rtol=1e-6,
                                   atol=1e-6 * (robot.mass * robot.gravity + T.sum()))
    assert np.isfinite(V0).all()


@given(st.integers(0, 2**32 - 1), st.integers(2, 5))
@settings(max_examples=20, deadline=None)
def test_fused_calibration_block_takes_the_gravity_vector(seed, n):
    """The fused block of Eq. (22) (with -dW/dp of Eq. 25 inside) equals the core functions' one."""
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n, gravity=random_gravity(rng, 15.0))
    P = random_poses(rng, 12)
    kin = inverse_kinematics(robot, P, check=False)
    P = P[well_conditioned(kin)]
    if P.shape[0] == 0:
        return
    prob = CalibrationProblem(robot, MeasurementLog(T=np.full((4, n), 10.0), dl=np.zeros((4, n)),
                                                     dsigma=np.zeros((4, n))))
    fused = prob.pose_block(prob.evaluate(P), weighted=False)
    ref = pose_block_reference(robot, P)
    scale = np.abs(ref).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(fused / scale, ref / scale, atol=1e-10)


def rotated_robot(robot, Q):
    """The same robot described in a base frame rotated by Q (3, 3): every base-frame vector v -> Q v."""
    return dataclasses.replace(
        robot, name=robot.name + " (rotated base)", d=robot.d @ Q.T, frames=robot.frames @ Q.T,
        gravity=(Q @ robot.gravity_vector).tolist(), gravity_vector=None)


def rotate_pose(pose, Q):
    return np.concatenate([Q @ pose[:3], angles_from_rotation(Q @ rotation_matrix(pose[3:]))])


@pytest.mark.parametrize("case", [("paper", 0.3), ("paper", 2.0), (4, 0.5), (2, 1.0)])
def test_rotating_the_base_frame_rotates_the_equilibria(case):
    """A robot and its copy with the base frame rotated (gravity rotated with it): same equilibria, rotated."""
    which, angle = case
    rng = np.random.default_rng(7)
    if which == "paper":
        robot = cdprlib.load_robot(PAPER_ROBOT)
        T = np.asarray(T0, float)
    else:
        robot = make_random_robot(rng, which, gravity=random_gravity(rng, 10.0))
        T = robot.mass * robot.gravity * rng.uniform(0.6, 1.0, which)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    Q = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    other = rotated_robot(robot, Q)
    a = static_equilibria(robot, T, starts=300, seed=1)
    b = static_equilibria(other, T, starts=300, seed=1)
    assert a, "the robot should have an equilibrium for these tensions"
    stable_a = sorted(e.stable for e in a)
    assert stable_a == sorted(e.stable for e in b)
    for e in a:
        want = rotate_pose(e.pose, Q)
        dist = [np.abs(f.pose[:3] - want[:3]).max() + float(rotation_distance(f.pose[3:], want[3:])) for f in b]
        j = int(np.argmin(dist))
        assert dist[j] < 1e-7, (e.pose, want, b[j].pose)
        assert b[j].stable == e.stable
        np.testing.assert_allclose(tensions(other, inverse_kinematics(other, b[j].pose))[0],
                                   tensions(robot, inverse_kinematics(robot, e.pose))[0], rtol=1e-7)


def test_calibration_recovers_the_truth_on_a_tilted_robot_and_ignoring_the_tilt_costs_millimetres():
    robot = tilted(cdprlib.load_robot(PAPER_ROBOT), GRAVITY_TILTED_1DEG)
    acq = simulate_acquisition(robot, T0, TM, 60)
    log = acq.to_log()
    res = calibrate(robot, log)
    assert res.answered, res.message
    assert np.abs(res.p0 - acq.p0).max() < 1e-8
    level = dataclasses.replace(robot, gravity=robot.gravity, gravity_vector=None)  # the same |g| along -z
    assert level.gravity_along_minus_z
    wrong = calibrate(level, log)
    err = np.abs(wrong.p0[:3] - acq.p0[:3]).max()
    assert 1e-3 < err < 0.5, err  # a 1 degree tilt is not negligible: millimetres or more of p0


def test_alignment_rotation():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        Q = alignment_rotation(a, b)
        np.testing.assert_allclose(Q @ Q.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(Q) == pytest.approx(1.0)
        np.testing.assert_allclose(Q @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-14)
    np.testing.assert_array_equal(alignment_rotation([0, 0, -2.0], [0, 0, -1.0]), np.eye(3))
    Q = alignment_rotation([0, 0, 1.0], [0, 0, -1.0])
    np.testing.assert_allclose(Q @ [0, 0, 1.0], [0, 0, -1.0], atol=1e-15)
    robot = tilted(cdprlib.load_robot(PAPER_ROBOT), GRAVITY_TILTED_1DEG)
    np.testing.assert_allclose(robot.level_rotation @ robot.gravity_vector, [0, 0, -robot.gravity], atol=1e-12)

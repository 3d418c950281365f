"""The static problem with assigned tensions (Eq. 9): all equilibria, stability."""

import numpy as np
import pytest
from hypothesis import given, settings

from cdprlib.equilibria import solve_static, stability, static_equilibria, sample_poses
from cdprlib.kinematics import inverse_kinematics
from cdprlib.rotation import rotation_distance
from cdprlib.statics import potential_gradient, wrench_residual
from strategies import cable_counts, make_random_robot, seeds


def test_every_equilibrium_is_a_critical_point_of_V(paper_robot):
    T = np.array([40.0, 40.0, 40.0])
    eqs = static_equilibria(paper_robot, T, starts=300)
    assert len(eqs) >= 2
    for e in eqs:
        kin = inverse_kinematics(paper_robot, e.pose)
        assert np.abs(potential_gradient(paper_robot, kin, T)).max() < 1e-8
        assert e.residual_max < 1e-8
        np.testing.assert_allclose(e.l, kin.l)
        np.testing.assert_allclose(e.sigma, kin.sigma)
    # distinct: no two share position and rotation
    for i, a in enumerate(eqs):
        for b in eqs[i + 1:]:
            assert np.abs(a.pose[:3] - b.pose[:3]).max() > 1e-6 or rotation_distance(a.pose[3:], b.pose[3:]) > 1e-6


def test_ordering_and_stability_consistency(paper_robot):
    eqs = static_equilibria(paper_robot, [40, 40, 40], starts=300)
    flags = [(not e.stable, not e.stable_locked) for e in eqs]
    assert flags == sorted(flags)  # stable ones first
    for e in eqs:
        assert e.stable == (e.min_eigenvalue > 0)
        if e.stable:  # tension-control stability implies locked stability
            assert e.stable_locked
        assert e.eigenvalues[0] == pytest.approx(e.min_eigenvalue)


def test_equivalent_angle_triples_are_merged(paper_robot):
    eq = static_equilibria(paper_robot, [40, 40, 40], starts=20)[0]
    p = eq.pose
    alt = np.concatenate([p[:3], [p[3] + np.pi, np.pi - p[4], p[5] + np.pi]])
    alt2 = p + np.array([0, 0, 0, 2 * np.pi, 0, -2 * np.pi])
    eqs = static_equilibria(paper_robot, [40, 40, 40], starts=0, guesses=np.stack([alt, alt2, p]))
    stable = [e for e in eqs if e.stable]
    assert len(stable) == 1
    np.testing.assert_allclose(stable[0].pose, p, atol=1e-9)


def test_multistart_is_deterministic_in_the_seed(paper_robot):
    a = static_equilibria(paper_robot, [40, 40, 40], starts=100, seed=5)
    b = static_equilibria(paper_robot, [40, 40, 40], starts=100, seed=5)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.pose, y.pose)
    np.testing.assert_array_equal(sample_poses(paper_robot, 10, 1), sample_poses(paper_robot, 10, 1))


def test_solve_static_batched_and_nearby(paper_robot):
    T = [40.0, 40.0, 40.0]
    p0 = static_equilibria(paper_robot, T, starts=20)[0].pose
    guesses = p0 + 0.02 * np.random.default_rng(0).normal(size=(2, 3, 6))
    res = solve_static(paper_robot, T, guesses)
    assert res.poses.shape == (2, 3, 6) and res.converged.shape == (2, 3)
    assert res.converged.all()
    np.testing.assert_allclose(res.poses, np.broadcast_to(p0, (2, 3, 6)), atol=1e-9)


def test_locked_stability_is_weaker_than_tension_stability(paper_robot):
    eqs = static_equilibria(paper_robot, [40, 40, 40], starts=300)
    poses = np.stack([e.pose for e in eqs])
    eig, eig_l, st, st_l = stability(paper_robot, poses, [40, 40, 40])
    assert eig.shape == (len(eqs), 6) and eig_l.shape == (len(eqs), 3)
    # Cauchy interlacing: the restricted Hessian's smallest eigenvalue >= the full one's
    assert (eig_l[:, 0] >= eig[:, 0] - 1e-9).all()


@pytest.mark.parametrize("bad", [[40, 40], [40, -1, 40], [40, 0, 40], [40, np.nan, 40]])
def test_bad_tensions_are_rejected(paper_robot, bad):
    with pytest.raises(ValueError, match="tension"):
        static_equilibria(paper_robot, bad)


@given(seeds, cable_counts)
@settings(max_examples=15, deadline=None)
def test_random_robots_equilibria_satisfy_eq9(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    mg = robot.mass * robot.gravity
    T = mg * (np.ones(1) if n == 1 else rng.uniform(0.6, 1.2, n))
    eqs = static_equilibria(robot, T, starts=60, seed=seed % 1000)
    for e in eqs:
        kin = inverse_kinematics(robot, e.pose)
        assert np.abs(wrench_residual(robot, kin, T)).max() < 1e-7 * mg
        assert np.isfinite(e.min_eigenvalue)

"""The forward geometrico-static problem, Eq. (15)."""

import numpy as np
import pytest
from hypothesis import given, settings

from cdprlib.equilibria import static_equilibria
from cdprlib.fgs import fgs_jacobian, fgs_residual, solve_fgs, wrap_angle
from cdprlib.kinematics import inverse_kinematics
from strategies import make_random_robot, seeds
from test_kinematics import central_difference, rel_err


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([0.0, np.pi + 0.1, -np.pi - 0.1, 4 * np.pi + 0.2]), [0, -np.pi + 0.1, np.pi - 0.1, 0.2], atol=1e-12)


def test_fgs_recovers_an_equilibrium_with_and_without_guess(paper_robot):
    eq = static_equilibria(paper_robot, [46.6, 23.9, 32.6], starts=50)[0]
    for guess in (None, eq.pose + np.array([0.05, -0.05, 0.05, 0.1, -0.1, 0.1])):
        res = solve_fgs(paper_robot, eq.sigma, eq.l, guess=guess)
        assert bool(res.success), res.message
        np.testing.assert_allclose(res.pose, eq.pose, atol=1e-9)
        assert res.residual_norm < 1e-9
        np.testing.assert_allclose(res.tension, [46.6, 23.9, 32.6], atol=1e-7)


def test_fgs_swivel_angles_are_compared_modulo_2pi(paper_robot):
    eq = static_equilibria(paper_robot, [40, 40, 40], starts=20)[0]
    res = solve_fgs(paper_robot, eq.sigma + 2 * np.pi, eq.l, guess=eq.pose + 0.02)
    np.testing.assert_allclose(res.pose, eq.pose, atol=1e-9)


def test_fgs_batch(paper_robot):
    eqs = [static_equilibria(paper_robot, T, starts=30)[0] for T in ([40, 40, 40], [60, 40, 40], [40, 60, 50])]
    sig = np.stack([e.sigma for e in eqs])
    lng = np.stack([e.l for e in eqs])
    guess = np.stack([e.pose for e in eqs]) + 0.01
    res = solve_fgs(paper_robot, sig, lng, guess=guess)
    assert res.pose.shape == (3, 6) and res.success.all()
    np.testing.assert_allclose(res.pose, np.stack([e.pose for e in eqs]), atol=1e-9)


@given(seeds)
@settings(max_examples=20, deadline=None)
def test_fgs_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, 3)
    eqs = static_equilibria(robot, rng.uniform(0.5, 1.0, 3) * robot.mass * 9.81, starts=40)
    if not eqs:
        return
    p = eqs[0].pose
    kin = inverse_kinematics(robot, p)
    sig, lng = kin.sigma + 0.01, kin.l - 0.01
    f = lambda q: fgs_residual(robot, inverse_kinematics(robot, q), sig, lng)
    assert rel_err(fgs_jacobian(robot, kin)[None], central_difference(f, p[None])) < 1e-6


@pytest.mark.parametrize("sigma,length,msg", [([0.1, 0.2], [1, 1, 1], "sigma"), ([0, 0, 0], [1, -1, 1], "> 0"), ([0, np.inf, 0], [1, 1, 1], "finite")])
def test_fgs_input_validation(paper_robot, sigma, length, msg):
    with pytest.raises(ValueError, match=msg):
        solve_fgs(paper_robot, sigma, length)


@pytest.mark.parametrize("noise", [1e-5, 1e-3, 1e-2])
def test_fgs_converges_on_inconsistent_data(paper_robot, noise):
    """Noisy sigma and l: no exact zero, the least-squares minimum is reported as success."""
    eq = static_equilibria(paper_robot, [40, 40, 40], starts=20)[0]
    rng = np.random.default_rng(1)
    sig = eq.sigma + noise * rng.normal(size=3)
    lng = eq.l + noise * rng.normal(size=3)
    for guess in (None, eq.pose):
        res = solve_fgs(paper_robot, sig, lng, guess=guess)
        assert bool(res.success), res.message
        assert 0 < res.residual_norm < 10 * noise
        # a minimum: the gradient J^T F vanishes
        kin = inverse_kinematics(paper_robot, res.pose)
        g = fgs_jacobian(paper_robot, kin).T @ fgs_residual(paper_robot, kin, sig, lng)
        assert np.abs(g).max() < 1e-8

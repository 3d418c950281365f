"""Statics, Eqs. (9)-(13), and the derivatives (25), (28)."""

import numpy as np
import pytest
from hypothesis import given, settings

from cdprlib.equilibria import static_equilibria
from cdprlib.kinematics import inverse_kinematics
from cdprlib.statics import (
    complement,
    dF3_dp,
    dJT_dp,
    dW_dp,
    default_split,
    external_wrench,
    geometric_jacobian,
    potential,
    potential_gradient,
    potential_hessian,
    static_residual,
    tensions,
    tensions_lstsq,
    wrench_residual,
    wrench_residual_jacobian,
)
from strategies import cable_counts, make_random_robot, random_poses, seeds, well_conditioned
from test_kinematics import central_difference, rel_err

from conftest import P0_PAPER

P0 = P0_PAPER


def test_jacobian_rows_and_gravity_wrench(paper_robot):
    kin = inverse_kinematics(paper_robot, P0)
    J = geometric_jacobian(kin)
    np.testing.assert_allclose(J[:, :3], kin.t)
    np.testing.assert_allclose(J[:, 3:], np.cross(kin.a_rel, kin.t))
    W = external_wrench(paper_robot, kin)
    mg = paper_robot.mass * paper_robot.gravity
    np.testing.assert_allclose(W[:3], [0, 0, -mg])
    np.testing.assert_allclose(W[3:], np.cross(kin.g_rel, [0, 0, -mg]))


def test_default_split_of_the_paper_robot_is_the_force_columns(paper_robot):
    assert default_split(paper_robot) == (0, 1, 2)
    assert complement((0, 1, 2)) == (3, 4, 5)


def test_split_validation(paper_robot):
    kin = inverse_kinematics(paper_robot, P0)
    for bad in [(0, 1), (0, 1, 1), (0, 1, 6)]:
        with pytest.raises(ValueError, match="split"):
            static_residual(paper_robot, kin, split=bad)


def test_F3_zero_at_equilibrium_for_any_invertible_split(paper_robot):
    eq = static_equilibria(paper_robot, [40, 40, 40], starts=50)[0]
    kin = inverse_kinematics(paper_robot, eq.pose)
    for split in [(0, 1, 2), (0, 2, 4), (2, 3, 5), (1, 2, 3)]:
        np.testing.assert_allclose(static_residual(paper_robot, kin, split), 0, atol=1e-9)
        np.testing.assert_allclose(tensions(paper_robot, kin, split), [40, 40, 40], atol=1e-9)
    np.testing.assert_allclose(tensions_lstsq(paper_robot, kin), [40, 40, 40], atol=1e-9)


@given(seeds, cable_counts)
@settings(max_examples=60, deadline=None)
def test_static_derivatives_match_finite_differences(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = random_poses(rng, 8)
    kin = inverse_kinematics(robot, poses, check=False)
    keep = well_conditioned(kin)
    split = default_split(robot)
    Ja = geometric_jacobian(kin)[..., list(split)]
    with np.errstate(invalid="ignore"):
        keep &= np.nan_to_num(np.linalg.cond(Ja), nan=np.inf) < 1e3
    poses = poses[keep]
    if poses.shape[0] == 0:
        return
    kin = inverse_kinematics(robot, poses)
    T = rng.uniform(5, 50, n)
    ik = lambda p: inverse_kinematics(robot, p)
    JT = lambda p: np.swapaxes(geometric_jacobian(ik(p)), -1, -2)  # (B, 6, n)
    num = central_difference(JT, poses)  # (B, 6, n, 6)
    assert (rel_err(dJT_dp(kin), np.moveaxis(num, 2, 1)) < 1e-6).all()  # Eq. (25)
    W = lambda p: external_wrench(robot, ik(p))
    assert (rel_err(dW_dp(robot, kin), central_difference(W, poses)) < 1e-6).all()  # Eq. (25)
    K = lambda p: wrench_residual(robot, ik(p), T)
    assert (rel_err(wrench_residual_jacobian(robot, kin, T), central_difference(K, poses)) < 1e-6).all()
    # the contracted K (Eq. 25 summed with the tensions first) is the per-cable Eq. (25) summed
    K_sum = np.einsum("n,bnij->bij", T, dJT_dp(kin)) - dW_dp(robot, kin)
    scale = np.abs(K_sum).max((1, 2), keepdims=True)
    assert (np.abs(wrench_residual_jacobian(robot, kin, T) - K_sum) <= 1e-13 * scale).all()
    Tb = rng.uniform(5, 50, (poses.shape[0], n))  # a tension vector per pose
    K_b = np.einsum("bn,bnij->bij", Tb, dJT_dp(kin)) - dW_dp(robot, kin)
    assert (np.abs(wrench_residual_jacobian(robot, kin, Tb) - K_b) <= 1e-13 * np.abs(K_b).max((1, 2), keepdims=True)).all()
    if n < 6:
        F3 = lambda p: static_residual(robot, ik(p))
        assert (rel_err(dF3_dp(robot, kin), central_difference(F3, poses)) < 1e-6).all()  # Eq. (28)


@given(seeds, cable_counts)
@settings(max_examples=30, deadline=None)
def test_potential_gradient_is_D_transpose_wrench_residual(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = random_poses(rng, 6)
    poses = poses[well_conditioned(inverse_kinematics(robot, poses, check=False))]
    T = rng.uniform(5, 50, n)
    kin = inverse_kinematics(robot, poses)
    V = lambda p: potential(robot, inverse_kinematics(robot, p), T)
    assert (rel_err(potential_gradient(robot, kin, T), central_difference(V, poses)) < 1e-6).all()


def test_two_cable_force_block_is_singular_at_equilibrium():
    """With n = 2, cables and gravity are coplanar at an equilibrium, so the
    horizontal-force columns of J are singular; the default split avoids them."""
    rng = np.random.default_rng(3)
    robot = make_random_robot(rng, 2, gravity=9.81)  # the horizontal plane is the x-y plane
    split = default_split(robot)
    assert 2 in split and split != (0, 1)
    eqs = static_equilibria(robot, [0.8 * robot.mass * 9.81] * 2, starts=200)
    assert eqs, "a 2-cable equilibrium should exist"
    kin = inverse_kinematics(robot, eqs[0].pose)
    J = geometric_jacobian(kin)
    s = np.linalg.svd(J[:, [0, 1]], compute_uv=False)
    assert s[-1] < 1e-8 * s[0]
    assert np.linalg.cond(J[:, list(split)]) < 1e6
    np.testing.assert_allclose(static_residual(robot, kin), 0, atol=1e-8)


def test_hessian_is_symmetric_at_equilibrium(paper_robot):
    for eq in static_equilibria(paper_robot, [40, 40, 40], starts=100):
        kin = inverse_kinematics(paper_robot, eq.pose)
        K = wrench_residual_jacobian(paper_robot, kin, eq.tension)
        D = np.eye(6)
        D[3:, 3:] = kin.H
        Hv = D.T @ K
        assert np.abs(Hv - Hv.T).max() < 1e-8 * np.abs(Hv).max()
        # and it equals the finite-difference Hessian of V
        V = lambda p: potential_gradient(paper_robot, inverse_kinematics(paper_robot, p), eq.tension)
        np.testing.assert_allclose(potential_hessian(paper_robot, kin, eq.tension), central_difference(V, eq.pose), atol=1e-5)

"""Inverse kinematics, Eqs. (1)-(8), and the derivatives (23), (26), (27)."""

import numpy as np
import pytest
from hypothesis import given, settings

from cdprlib.kinematics import (
    KinematicsError,
    dl_dp,
    dpsi_dp,
    dsigma_dp,
    dt_dp,
    inverse_kinematics,
)
from cdprlib.pulleys import pulley_geometry
from cdprlib.rotation import (
    angular_velocity_map,
    canonical_angles,
    rotation_distance,
    rotation_matrix,
    skew,
)
from strategies import cable_counts, make_random_robot, random_poses, seeds, well_conditioned

from conftest import P0_PAPER

P0 = P0_PAPER


def central_difference(f, poses, h=1e-6):
    """d f / d p by central differences, f: (B, 6) -> (B, ...); returns (B, ..., 6)."""
    cols = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        cols.append((f(poses + e) - f(poses - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def rel_err(a, b):
    """Max-norm relative error per pose, shape (B,)."""
    axes = tuple(range(1, a.ndim))
    return np.abs(a - b).max(axis=axes) / np.maximum(np.abs(b).max(axis=axes), 1e-300)


# --- rotation and H (Eq. 24) ------------------------------------------------------------


def test_rotation_is_rx_ry_rz():
    phi, th, chi = 0.3, -0.7, 1.1
    Rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    Ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    Rz = np.array([[np.cos(chi), -np.sin(chi), 0], [np.sin(chi), np.cos(chi), 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation_matrix([phi, th, chi]), Rx @ Ry @ Rz, atol=1e-15)


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_H_maps_angle_rates_to_angular_velocity(seed):
    rng = np.random.default_rng(seed)
    eps = rng.uniform(-1.4, 1.4, 3)
    rate = rng.normal(size=3)
    h = 1e-6
    Rdot = (rotation_matrix(eps + h * rate) - rotation_matrix(eps - h * rate)) / (2 * h)
    omega_skew = Rdot @ rotation_matrix(eps).T
    np.testing.assert_allclose(omega_skew, skew(angular_velocity_map(eps) @ rate), atol=1e-8)


def test_canonical_angles_identify_equivalent_triples():
    eps = np.array([0.4, 0.3, -2.0])
    alt = np.array([eps[0] + np.pi, np.pi - eps[1], eps[2] + np.pi])
    np.testing.assert_allclose(rotation_matrix(alt), rotation_matrix(eps), atol=1e-14)
    np.testing.assert_allclose(canonical_angles(alt), eps, atol=1e-12)
    assert rotation_distance(alt, eps) < 1e-7


# --- IK invariants ------------------------------------------------------------------------


@given(seeds, cable_counts)
@settings(max_examples=40, deadline=None)
def test_ik_invariants(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    kin = inverse_kinematics(robot, random_poses(rng, 10), check=False)
    ok = kin.ok
    assert ok.sum() >= 5
    v = kin.a[ok] - robot.d
    r = robot.radius
    dot = lambda x, y: np.einsum("...i,...i->...", x, y)
    np.testing.assert_allclose(dot(kin.w[ok], v), 0, atol=1e-12)  # Eq. (3)
    np.testing.assert_allclose(dot(kin.n[ok], kin.rho[ok]), 0, atol=1e-12)  # Eq. (7)
    np.testing.assert_allclose(kin.rho_norm[ok] + r * (np.pi - kin.psi[ok]), kin.l[ok], atol=1e-13)  # Eq. (6)
    np.testing.assert_allclose(kin.rho[ok], kin.rho_norm[ok][..., None] * kin.t[ok], atol=1e-12)  # Eq. (5)
    np.testing.assert_allclose(np.linalg.norm(kin.rho[ok], axis=-1), kin.rho_norm[ok], atol=1e-12)  # Eq. (8)
    assert (dot(kin.rho[ok], kin.t[ok]) > 0).all()  # the cable points away from the pulley
    assert (dot(kin.u[ok], v) >= 0).all()
    for vec in (kin.u, kin.w, kin.n, kin.t):
        np.testing.assert_allclose(np.linalg.norm(vec[ok], axis=-1), 1, atol=1e-13)
    assert ((kin.psi[ok] > -np.pi) & (kin.psi[ok] < np.pi)).all()
    # Eq. (1): a = p + R Pa'
    np.testing.assert_allclose(
        kin.a[ok], kin.poses[ok][:, None, :3] + np.einsum("bij,nj->bni", kin.R[ok], robot.attachment), atol=1e-13
    )
    # psi agrees with the half-angle closed form psi = 2 atan(v + sqrt(1 - 2r/s + v^2)), v = h/s
    h = dot(v, robot.frames[:, 2])
    s = kin.s[ok]
    vv = h / s
    np.testing.assert_allclose(
        np.cos(kin.psi[ok]), np.cos(2 * np.arctan(vv + np.sqrt(1 - 2 * r / s + vv**2))), atol=1e-9
    )


def test_paper_pose_lengths_and_swivel_angles(paper_robot):
    kin = inverse_kinematics(paper_robot, P0)
    np.testing.assert_allclose(kin.l, [1.470, 1.509, 1.543], atol=2e-3)
    # sigma at the paper's p0 by Eq. (3): not the printed sigma0 (the open swivel-angle
    # offset of 0.04-0.11 rad per pulley, see the equilibria chapter)
    np.testing.assert_allclose(kin.sigma, [0.848, 0.689, -0.759], atol=2e-3)


# --- batch shapes ---------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(), (1,), (7,), (2, 3), (2, 1, 4)])
def test_batch_shapes(paper_robot, shape):
    rng = np.random.default_rng(1)
    poses = P0 + 0.05 * rng.normal(size=shape + (6,))
    kin = inverse_kinematics(paper_robot, poses)
    n = paper_robot.n
    assert kin.sigma.shape == shape + (n,) and kin.l.shape == shape + (n,) and kin.psi.shape == shape + (n,)
    assert kin.t.shape == shape + (n, 3) and kin.a.shape == shape + (n, 3)
    assert kin.R.shape == shape + (3, 3)
    assert dsigma_dp(kin).shape == shape + (n, 6)
    assert dt_dp(kin).shape == shape + (n, 3, 6)
    # a batch gives the same numbers as one pose at a time
    flat = poses.reshape(-1, 6)
    one = np.array([inverse_kinematics(paper_robot, p).l for p in flat]).reshape(shape + (n,))
    np.testing.assert_allclose(kin.l, one, rtol=0, atol=1e-15)
    d_one = np.array([dl_dp(inverse_kinematics(paper_robot, p)) for p in flat]).reshape(shape + (n, 6))
    np.testing.assert_allclose(dl_dp(kin), d_one, atol=1e-15)


def test_bad_pose_shape_is_rejected(paper_robot):
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        inverse_kinematics(paper_robot, [0.0, 1.0, 2.0])


# --- invalid configurations are reported, never NaN silently ------------------------------


def _pose_with_attachment_at(robot, cable, point):
    """A pose (orientation zero) that puts A_cable at ``point`` (base frame)."""
    return np.concatenate([point - robot.attachment[cable], np.zeros(3)])


def test_attachment_inside_pulley_circle_is_reported(paper_robot):
    rob = paper_robot
    c = 1
    # the pulley centre C = D + r u for sigma = 0 (u = i)
    centre = rob.d[c] + rob.radius[c] * rob.frames[c, 0]
    pose = _pose_with_attachment_at(rob, c, centre + 0.2 * rob.radius[c] * rob.frames[c, 2])
    with pytest.raises(KinematicsError, match="cable 2: .*inside the pulley circle"):
        inverse_kinematics(rob, pose)
    kin = inverse_kinematics(rob, pose, check=False)
    assert not kin.valid[c] and kin.invalid_reason[c] == 2
    assert np.isnan(kin.l[c]) and np.isfinite(kin.l[[0, 2]]).all()


def test_attachment_on_swivel_axis_is_reported(paper_robot):
    rob = paper_robot
    pose = _pose_with_attachment_at(rob, 0, rob.d[0] + 0.5 * rob.frames[0, 2])
    with pytest.raises(KinematicsError, match="cable 1: .*swivel axis"):
        inverse_kinematics(rob, pose)


@given(seeds)
@settings(max_examples=30, deadline=None)
def test_wrap_angle_limits_along_the_swivel_axis(seed):
    """psi stays in (-pi, pi); the wrap pi - psi tends to 0 with A_i on the axis above D_i
    (+k side: l -> |A - D|), and to pi with A_i straight below the far side of the pulley
    (-k side, A = D + 2 r i - L k: the cable leaves vertically, l = L + pi r)."""
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, 1)
    r, d, (fi, fj, fk) = robot.radius[0], robot.d[0], robot.frames[0]
    L = rng.uniform(0.05, 1.0)
    off = 10.0 ** rng.uniform(-8, -3)
    above = d + L * fk + off * fi
    kin = inverse_kinematics(robot, _pose_with_attachment_at(robot, 0, above))
    assert -np.pi < kin.psi[0] < np.pi
    assert abs(kin.l[0] - L) < 2 * np.sqrt(off * r)
    below = d + (2 * r + off) * fi - L * fk
    kin = inverse_kinematics(robot, _pose_with_attachment_at(robot, 0, below))
    assert abs(kin.psi[0]) < 2 * off / L + 1e-12
    assert abs(kin.l[0] - (L + np.pi * r)) < 2 * off
    np.testing.assert_allclose(kin.t[0], -fk, atol=2 * off / L + 1e-12)


def test_wrap_boundary_is_continuous(paper_robot):
    """Approaching the zero-wrap boundary from the valid side, l tends to |A - D|."""
    rob = paper_robot
    c = 0
    for k in (1e-3, 1e-5):
        # A along +k from D, pushed slightly towards +u (tiny positive wrap)
        point = rob.d[c] + 1.0 * rob.frames[c, 2] + k * rob.frames[c, 0]
        kin = inverse_kinematics(rob, _pose_with_attachment_at(rob, c, point))
        assert kin.valid[c]
        assert abs(kin.l[c] - np.linalg.norm(point - rob.d[c])) < 10 * k


def test_non_finite_pose_is_reported(paper_robot):
    with pytest.raises(KinematicsError, match="not finite"):
        inverse_kinematics(paper_robot, [np.nan, 0, 0, 0, 0, 0])


# --- derivatives against central finite differences --------------------------------------


@given(seeds, cable_counts)
@settings(max_examples=60, deadline=None)
def test_kinematic_derivatives_match_finite_differences(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = random_poses(rng, 8)
    kin = inverse_kinematics(robot, poses, check=False)
    poses = poses[well_conditioned(kin)]
    assert poses.shape[0] >= 4
    kin = inverse_kinematics(robot, poses)
    ik = lambda p: inverse_kinematics(robot, p)
    for analytic, f in (
        (dsigma_dp(kin), lambda p: ik(p).sigma),
        (dl_dp(kin), lambda p: ik(p).l),
        (dpsi_dp(kin), lambda p: ik(p).psi),
        (dt_dp(kin), lambda p: ik(p).t),
    ):
        assert (rel_err(analytic, central_difference(f, poses)) < 1e-6).all()


@pytest.mark.parametrize("sa,sb,axis", [((5, 3), (2, 5, 3), -1), ((4, 3, 1), (4, 3, 6), -2), ((3,), (7, 3), -1)])
def test_cross_matches_numpy(sa, sb, axis):
    from cdprlib.rotation import cross

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=sa), rng.normal(size=sb)
    np.testing.assert_allclose(cross(a, b, axis=axis), np.cross(a, b, axis=axis), atol=1e-15)


def test_rotation_distance_small_and_large_angles():
    eps = np.array([0.3, -0.2, 1.0])
    for angle in (1e-12, 1e-6, 0.5, 3.0):
        axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
        K = skew(axis)
        dR = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K  # Rodrigues
        from cdprlib.rotation import angles_from_rotation

        other = angles_from_rotation(dR @ rotation_matrix(eps))
        assert rotation_distance(eps, other) == pytest.approx(angle, rel=1e-6, abs=1e-15)


@pytest.mark.parametrize("x", [1e300, -1e300, 1e155])
def test_pose_too_far_for_floating_point_is_reported_not_nan(paper_robot, x):
    """A finite pose whose model overflows (l or psi not finite) is invalid, never a silent NaN."""
    pose = [x, 0.0, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(KinematicsError, match=r"cable 1: .*floating point") as info:
        inverse_kinematics(paper_robot, pose)
    assert "np.float64" not in str(info.value) and f"pose [{x!r}, 0.0" in str(info.value)
    kin = inverse_kinematics(paper_robot, pose, check=False)
    assert not kin.valid.any() and (kin.invalid_reason == 3).all()
    assert np.isnan(kin.l).all()


def test_pulley_geometry_points(paper_robot):
    """The drawing points of each pulley: the circle in the swivel plane through D_i, the
    wrapped arc from D_i to the tangent point B_i, of length r_i (pi - psi_i) (Eq. 6)."""
    kin = inverse_kinematics(paper_robot, P0)
    for i in range(paper_robot.n):
        g = pulley_geometry(paper_robot, kin, i, npts=720)
        r, k = paper_robot.radius[i], paper_robot.frames[i, 2]
        assert g["circle"].shape == (720, 3) and g["B"].shape == g["C"].shape == g["D"].shape == (3,)
        np.testing.assert_allclose(g["D"], paper_robot.d[i])
        np.testing.assert_allclose(g["C"], g["D"] + r * kin.u[i], atol=1e-15)
        for pts in (g["circle"], g["arc"]):
            np.testing.assert_allclose(np.linalg.norm(pts - g["C"], axis=1), r, rtol=1e-12)
            np.testing.assert_allclose((pts - g["C"]) @ kin.w[i], 0.0, atol=1e-15)  # in the plane (u_i, k_i)
        np.testing.assert_allclose(g["circle"][0], g["C"] + r * kin.u[i], atol=1e-15)
        np.testing.assert_allclose(g["arc"][0], g["D"], atol=1e-15)
        np.testing.assert_allclose(g["arc"][-1], g["B"], atol=1e-14)
        np.testing.assert_allclose(g["B"], g["C"] + r * kin.n[i], atol=1e-14)  # B_i = C_i + r_i n_i
        assert abs(k @ kin.u[i]) < 1e-15
        chords = np.linalg.norm(np.diff(g["arc"], axis=0), axis=1).sum()
        np.testing.assert_allclose(chords, r * (np.pi - kin.psi[i]), rtol=1e-4)
        assert len(g["arc"]) == max(8, int(720 * (np.pi - kin.psi[i]) / (2 * np.pi)))

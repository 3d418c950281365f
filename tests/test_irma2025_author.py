"""experiments/irma2025_author.py: the author's formulation of the IRMA4U 2025 runs, the lab's reference pose.

Synthetic cases (always): the orientation metrics on rotations of known angle, the
pose-coordinate statics against cdprlib.statics at an exact equilibrium, the author's
problem and the reference pose on exact data of a 4-cable robot with the lab's layout (a
geometry of its own). The lab's files: only when the environment variable IRMA4U_DATA
names their folder (they are not distributed); then the author's stored estimate and
reference pose are reproduced to the tolerances of the module.
"""

import json
import os
import pathlib
import sys

import numpy as np
import pytest
from scipy.optimize import least_squares

from cdprlib.kinematics import inverse_kinematics
from cdprlib.robot import Robot
from cdprlib.rotation import angles_from_rotation, rotation_matrix
from cdprlib.statics import static_residual, tensions

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

import irma2025_author as ia  # noqa: E402

DATA = os.environ.get("IRMA4U_DATA")
real = pytest.mark.skipif(not DATA, reason="IRMA4U_DATA does not name the folder of the lab's 2025 files")


def _axis_rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.fixture(scope="module")
def square_robot():
    """Four cables on a rectangle above a square platform, swivel axes horizontal (the lab's layout)."""
    sx, sy = np.array([1, 1, -1, -1.0]), np.array([-1, 1, 1, -1.0])
    d = np.stack([1.0 * sx, 1.1 * sy, np.full(4, 1.8)], -1)
    frames = np.array([[[0, 0, -1.0], [0, s, 0], [s, 0, 0]] for s in sx])
    attachment = np.stack([0.08 * sx, 0.08 * sy, np.full(4, 0.25)], -1)
    return Robot(name="square-4", gravity=9.81, mass=10.0, center_of_mass=np.array([0.0, 0.0, 0.15]), d=d,
                 radius=np.full(4, 0.03), attachment=attachment, frames=frames)


def _equilibrium(robot, x, y, z, psi):
    """The pose with these controlled coordinates whose free angles (phi, theta) balance the model."""
    def f(ang):
        kin = inverse_kinematics(robot, np.r_[x, y, z, ang, psi])
        return static_residual(robot, kin, split=ia.CONTROLLED)
    sol = least_squares(f, np.zeros(2), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.abs(sol.fun).max() < 1e-10
    return np.r_[x, y, z, sol.x, psi]


# ----------------------------------------------------------------------------- synthetic: metrics

def test_geodesic_of_a_known_relative_rotation():
    rng = np.random.default_rng(3)
    for _ in range(20):
        eps_b = rng.uniform(-0.5, 0.5, 3)
        angle = rng.uniform(1e-6, 2.5)
        eps_a = angles_from_rotation(_axis_rotation(rng.normal(size=3), angle) @ rotation_matrix(eps_b))
        assert ia.geodesic_deg(eps_a, eps_b) == pytest.approx(np.degrees(angle), rel=1e-9, abs=1e-10)
        assert ia.geodesic_deg(eps_b, eps_b) == 0.0


def test_author_metric_is_a_difference_of_angles_not_a_distance():
    # two rotations by the same angle about different axes: the author's metric says 0
    a, b = np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.2, 0.0])
    assert ia.author_angle_error_deg(a, b) == pytest.approx(0.0, abs=1e-12)
    assert ia.geodesic_deg(a, b) == pytest.approx(np.degrees(np.arccos((np.trace(
        rotation_matrix(a) @ rotation_matrix(b).T) - 1) / 2)), rel=1e-9)
    assert ia.author_angle_error_deg(np.array([0.3, 0, 0]), np.array([0.1, 0, 0])) == pytest.approx(
        np.degrees(0.2), rel=1e-12)
    assert ia.rotation_angle(np.zeros(3)) == 0.0


def test_pose_distance():
    d = ia.pose_distance([0, 0, 0, 0, 0, 0], [0.003, 0.004, 0, 0, 0, np.radians(2)])
    assert d["distance_mm"] == pytest.approx(5.0) and d["geodesic_deg"] == pytest.approx(2.0)


# ----------------------------------------------------------------------------- synthetic: statics

def test_pose_coordinate_statics_match_cdprlib_at_an_equilibrium(square_robot):
    robot = square_robot
    for x, y, z, psi in [(0.1, -0.2, 0.9, 0.05), (-0.3, 0.3, 1.2, -0.1), (0.0, 0.0, 0.6, 0.0)]:
        p = _equilibrium(robot, x, y, z, psi)
        kin = inverse_kinematics(robot, p)
        np.testing.assert_allclose(ia.pose_coordinate_tensions(robot, kin), tensions(robot, kin, split=ia.CONTROLLED),
                                   rtol=1e-9, atol=1e-9)
        e = ia.equilibrium_residuals(robot, p)
        assert e["F3_norm"][0] < 1e-9 and e["pose_unbalance_norm"][0] < 1e-9
    # away from an equilibrium the two tensions differ, and both residuals are nonzero
    p = _equilibrium(robot, 0.1, -0.2, 0.9, 0.05) + np.r_[0, 0, 0, 0.05, -0.04, 0]
    kin = inverse_kinematics(robot, p)
    assert np.abs(ia.pose_coordinate_tensions(robot, kin) - tensions(robot, kin, split=ia.CONTROLLED)).max() > 1e-6
    e = ia.equilibrium_residuals(robot, p)
    assert e["F3_norm"][0] > 0.1 and e["pose_unbalance_norm"][0] > 0.1


def test_pose_coordinate_tensions_balance_the_controlled_coordinates(square_robot):
    robot = square_robot
    p = np.array([[0.2, 0.1, 1.0, 0.07, -0.05, 0.03], [-0.1, 0.25, 0.7, -0.1, 0.12, -0.02]])
    kin = inverse_kinematics(robot, p)
    T = ia.pose_coordinate_tensions(robot, kin)
    # by finite differences of the lengths: A^T T on the controlled coordinates is D^T W there
    h = 1e-6
    A = np.stack([(inverse_kinematics(robot, p + h * np.eye(6)[j]).l - inverse_kinematics(robot, p - h * np.eye(6)[j]).l)
                  / (2 * h) for j in range(6)], -1)
    lhs = np.einsum("bni,bn->bi", A, T)
    np.testing.assert_allclose(lhs[:, list(ia.CONTROLLED)], ia.generalized_load(robot, kin)[:, list(ia.CONTROLLED)],
                               rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ia.pose_coordinate_unbalance(robot, kin, T),
                               (lhs - ia.generalized_load(robot, kin))[:, list(ia.FREE)], rtol=1e-6, atol=1e-6)


# ----------------------------------------------------------------------------- synthetic: the problems

def _exact_run(robot, poses):
    kin = inverse_kinematics(robot, poses)
    ws = {"lengths": kin.l, "swivels": kin.sigma, "incl": poses[:, 3:] + np.r_[0, 0, 0.0],
          "loadcells": ia.pose_coordinate_tensions(robot, inverse_kinematics(robot, poses[1:]))}
    return ws


def test_author_problem_on_exact_data(square_robot):
    robot = square_robot
    grid = [(0.3, 0.3, 1.1, 0.01), (-0.3, 0.3, 1.1, -0.01), (-0.3, -0.3, 0.8, 0.02), (0.1, -0.2, 0.9, 0.05),
            (0.0, 0.0, 0.7, -0.02), (-0.3, 0.3, 1.2, -0.1), (-0.2, 0.1, 0.9, 0.0)]
    poses = np.array([_equilibrium(robot, *g) for g in grid])
    ws = _exact_run(robot, poses)
    ws["incl"][:, 2] += 0.3  # the inclinometer's yaw has an offset of its own: only differences count
    meas = ia.author_measurements(ws)
    w = {"loadcell": 10.0, "length": 0.01, "swivel": np.radians(1), "incl": np.radians(2)}
    r = ia.author_residuals(robot, poses, meas, w)
    assert r.shape == (6 * 4 * 3 + 6 * 3,) and np.abs(r).max() < 1e-9
    rng = np.random.default_rng(1)
    X0 = poses + np.c_[rng.normal(0, 0.02, (7, 3)), rng.normal(0, np.radians(2), (7, 3))]
    s = ia.solve_author(robot, meas, w, X0)
    assert s["cost"] < 1e-16
    np.testing.assert_allclose(s["X"], poses, atol=1e-7)
    with pytest.raises(ValueError):
        ia.solve_author(robot, meas, w, X0, method="newton")


def test_reference_pose_stored_rule_and_converged(square_robot):
    robot = square_robot
    p = _equilibrium(robot, 0.3, 0.3, 1.1, 0.01)
    lengths, incl = inverse_kinematics(robot, p).l, p[3:].copy()
    nominal = np.r_[0.32, 0.28, 1.15, p[3:] + 0.01]
    conv = ia.reference_pose(robot, lengths, incl, nominal, mode="converged")
    np.testing.assert_allclose(conv["pose"], p, atol=1e-10)
    stored = ia.reference_pose(robot, lengths, incl, nominal, mode="stored")
    scales = ia.reference_scales()
    assert 0 <= stored["steps"] < conv["steps"]
    # it stops as soon as every residual is within 1.05 of its scale
    assert np.all(np.abs(stored["scaled_residuals"]) <= ia.REFERENCE_STOP["factor"])
    assert stored["scaled_residuals"].shape == scales.shape
    with pytest.raises(ValueError):
        ia.reference_pose(robot, lengths, incl, nominal, mode="loose")


def test_author_measurements_take_the_sets_given(square_robot):
    # the medium run's way: the start pick is the first set (zero increments), the last pick is left out
    robot = square_robot
    grid = [(0.3, 0.3, 1.1, 0.01), (-0.3, 0.3, 1.1, -0.01), (-0.3, -0.3, 0.8, 0.02), (0.1, -0.2, 0.9, 0.05)]
    poses = np.array([_equilibrium(robot, *g) for g in grid])
    ws = _exact_run(robot, poses)
    ws["loadcells"] = ia.pose_coordinate_tensions(robot, inverse_kinematics(robot, poses))  # at all 4 picks
    ws["stored_sets"] = np.arange(4)
    m = ia.author_measurements(ws, sets=np.arange(3))
    assert m["delta_length"].shape == (3, 4) and np.abs(m["delta_length"][0]).max() == 0.0
    np.testing.assert_array_equal(m["loadcells"], ws["loadcells"][:3])
    np.testing.assert_array_equal(m["sets"], [0, 1, 2])
    ws["fit_sets"] = np.arange(1, 4)  # the default: the workspace's own sets
    np.testing.assert_array_equal(ia.author_measurements(ws)["loadcells"], ws["loadcells"][1:])
    # the stored increments at the stored picks against the recomputed ones
    ws.update(delta_length=ws["lengths"] - ws["lengths"][0], delta_swivel=ws["swivels"] - ws["swivels"][0],
              roll=ws["incl"][:, 0], pitch=ws["incl"][:, 1], delta_yaw=ws["incl"][:, 2] - ws["incl"][0, 2])
    assert ia.stored_increments_gap(ws) == 0.0


def test_run_table():
    assert set(ia.RUNS) == {"sc_27_final", "sc_8_final", "sc_27_medium_a"}
    assert ia.run_spec(27) is ia.RUNS["sc_27_final"] and ia.run_spec("8").name == "sc_8_final"
    assert ia.run_spec("sc_27_medium_a").K == 27
    assert ia.workspace_file(27) == "ws_selfcalibration_27_final.mat"
    for name in ia.UNSCORED:
        with pytest.raises(ValueError, match="cannot be scored"):
            ia.run_spec(name)
    with pytest.raises(ValueError, match="unknown run"):
        ia.run_spec("sc_3_final")


def test_data_folder_errors(tmp_path, monkeypatch):
    monkeypatch.delenv("IRMA4U_DATA", raising=False)
    with pytest.raises(ValueError):
        ia.data_folder(None)
    with pytest.raises(ValueError):
        ia.data_folder(tmp_path / "missing")
    assert ia.data_folder(tmp_path) == tmp_path
    assert ia.main(["--out", str(tmp_path / "x.json")]) == 2
    assert ia.main(["--data", str(tmp_path), "--runs", "sc_8_medium_b", "--out", str(tmp_path / "x.json")]) == 2


# ----------------------------------------------------------------------------- the lab's files

@pytest.fixture(scope="module")
def real_robot():
    return ia.load_robot(DATA)


@real
@pytest.mark.parametrize("run", ia.RUNS)
def test_real_author_estimate_reproduced(real_robot, run):
    est = ia.author_estimate(DATA, run, robot=real_robot)
    d = est["solves"]["least_squares"]["vs_X_sol"]
    assert est["reproduced"]
    assert d["start_mm"] < ia.REPRODUCTION_TOL["mm"] and d["start_deg"] < ia.REPRODUCTION_TOL["deg"]
    # found: 4e-4 mm / 7e-5 deg (start), 2e-3 mm / 5e-4 deg (all poses); the medium run 8e-4 mm / 1.4e-4 deg,
    # 1.2e-3 mm / 3e-4 deg
    assert d["all_mm"] < 0.01 and d["all_deg"] < 0.005
    assert est["increments_vs_file"] < 1e-12
    # the stored estimate is (nearly) the minimum: its cost above ours by at most 1e-6 relative
    assert est["solves"]["least_squares"]["cost"] <= est["cost_at_X_sol"] * (1 + 1e-9)
    assert est["cost_at_X_sol"] - est["solves"]["least_squares"]["cost"] < 1e-6 * est["cost_at_X_sol"]


@real
@pytest.mark.parametrize("run", ia.RUNS)
def test_real_lab_reference_reproduced(real_robot, run):
    ref = ia.lab_reference(DATA, run, robot=real_robot)
    assert ref["stored_vs_file_max"] < 1e-6
    assert ref["stored"]["steps"] < ref["converged"]["steps"]
    assert ref["distance_mm"] > 0.5  # the early stop leaves it mm away (1.9 mm, 13.5 mm; the medium run 0.7 mm)
    ws = ia.load_workspace(DATA, run)
    # the workspace's own metrics from its X_sol and zeta_0_real
    start, z0 = ws["X_sol"][0], ws["zeta_0_real"]
    assert np.linalg.norm(start[:3] - z0[:3]) == pytest.approx(ws["InitialPositionErrorNorm"], abs=1e-12)
    assert ia.author_angle_error_deg(start[3:], z0[3:]) == pytest.approx(ws["InitialOrientationError"], abs=1e-9)
    assert ia.rotation_angle(z0[3:]) == pytest.approx(ws["angle_init_real"], abs=1e-12)


@real
def test_real_picks_match_the_logs(real_robot):
    for run in ia.RUNS:
        c = ia.picks_check(DATA, run, robot=real_robot)
        assert c["length_m"] < 1e-12 and c["swivel_rad"] < 1e-12 and c["incl_rad"] < 1e-15 and c["loadcell_N"] == 0


@real
def test_real_main_writes_provenance(tmp_path):
    out = tmp_path / "author.json"
    assert ia.main(["--data", DATA, "--runs", "8", "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["source"]["commit"] == ia.SOURCE_COMMIT
    assert set(d["inputs"]) == {"IRMA4U_Mar25.mat", "ws_selfcalibration_8_final.mat", "sc_8_final.log"}
    assert all(len(v) == 64 for v in d["inputs"].values())
    assert d["runs"]["sc_8_final"]["author_estimate"]["reproduced"]


@real
def test_real_medium_run_takes_the_start_pick_as_its_first_set(real_robot):
    ws = ia.load_workspace(DATA, "sc_27_medium_a")
    assert ws["layout"] == "picks 1..K" and ws["loadcells"].shape == (27, 4) and ws["delta_length"].shape == (27, 4)
    np.testing.assert_array_equal(ws["fit_sets"], np.arange(26))
    assert ia.stored_increments_gap(ws) < 1e-12
    # with the final runs' sets (picks 2..K) the stored X_sol is not reproduced: its poses are one pick behind
    alt = ia.author_estimate(DATA, "sc_27_medium_a", robot=real_robot, ws=ws, sets=np.arange(1, 27))
    assert not alt["reproduced"] and alt["solves"]["least_squares"]["vs_X_sol"]["all_mm"] > 100.0
    # the final runs' workspaces store picks 2..K only
    assert ia.load_workspace(DATA, 27)["layout"] == "picks 2..K"


@real
def test_real_unscored_parsed_stream_is_the_other_runs():
    a, b = (pathlib.Path(DATA) / f"sc_8_medium_{x}_parsed.mat" for x in "ab")
    if not (a.is_file() and b.is_file()):
        pytest.skip("the 8-configuration medium runs' parsed streams are not in the folder")
    import scipy.io

    sa, sb = (scipy.io.loadmat(f, simplify_cells=True)["st"] for f in (a, b))
    assert set(sa) == set(sb)
    for field in sa:
        np.testing.assert_array_equal(sa[field], sb[field])


def test_bench_script_arguments_and_rows(tmp_path, monkeypatch):
    import bench_irma2025 as bench

    monkeypatch.delenv("IRMA4U_DATA", raising=False)
    for argv in ([], ["--data", str(tmp_path)], ["--data", str(tmp_path), "--repeat", "2"]):
        with pytest.raises(SystemExit) as exc:
            bench.main(argv)
        assert exc.value.code == 2
    calls = []
    out, times = bench.timed(lambda: calls.append(1) or len(calls), 5)
    assert out == 6 and len(times) == 5 and len(calls) == 6  # one warm-up call, not timed
    r = bench.row("sc_27_final", "read+detect", 27, [3.0, 1.0, 2.0])
    assert (r["median_s"], r["min_s"], r["max_s"], r["repeat"]) == (2.0, 1.0, 3.0, 3)

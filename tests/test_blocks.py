"""Every block of the calibration residual (cdprlib.calibration.blocks): its Jacobian against finite
differences, and, for the geometric ones, against the symbolic derivation (cdprlib.symbolic).

``FD_CASES`` names every block module with a choice of sensors and groups that exercises it;
tests/test_architecture.py checks that no module of the package is left out.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdprlib.calibration import CalibrationProblem
from cdprlib.calibration.blocks import GROUPS, MEASUREMENTS, inclinometer, inclinometer_mount
from cdprlib.calibration.calibrate import NEEDS_WEIGHTS
from cdprlib.calibration.evidence.consistency import RMS_KEYS, UNITS
from cdprlib.kinematics import inverse_kinematics
from cdprlib.noise import KIND_NOISE
from cdprlib.rotation import angles_from_rotation, angular_velocity_map, rotation_matrix
from cdprlib.symbolic import model
from cdprlib.io.logs import MeasurementLog
from cdprlib.symbolic.numeric import reference
from strategies import make_random_robot, random_poses, seeds, well_conditioned

#: block module -> (sensors, estimated groups) of a problem that has it.
FD_CASES = {
    "swivel": (("swivel", "length"), ()),
    "length": (("length", "accelerometer"), ()),
    "equilibrium": (("swivel",), ()),
    "accelerometer": (("length", "accelerometer"), ()),
    "tension": (("swivel", "tension"), ()),
    "inclinometer": (("length", "inclinometer"), ()),
    "yaw": (("swivel", "yaw"), ()),
    "load_cell": (("swivel", "load-cell"), ()),
    "winch_scale": (("swivel", "length"), ("winch-scale",)),
    "swivel_axis": (("swivel", "length", "accelerometer", "tension"), ("swivel-axis",)),
    "swivel_torque": (("swivel", "length"), ("swivel-torque",)),
    "swivel_friction": (("swivel", "length"), ("swivel-torque", "swivel-friction")),
    "load_cell_offset": (("swivel", "load-cell"), ("load-cell-offset",)),
    "inclinometer_mount": (("swivel", "inclinometer"), ("inclinometer-mount",)),
}

#: geometric measurement block -> the key of its pose Jacobian in cdprlib.symbolic.numeric.reference.
SYMBOLIC = {"swivel": "dsigma_dp", "length": "dl_dp", "equilibrium": "dF3_dp", "accelerometer": "dspecific_force_dp",
            "tension": "dT_dp", "load_cell": "dT_dp"}


def _kind(module: str) -> str:
    return module.replace("_", "-")


def _random_problem(seed: int, n: int, sensors, groups, sets: int = 3):
    """A problem of a random robot with ``sets`` random measurement sets, and a point x of it
    (random poses away from the singularities, random shared unknowns); None when unsuitable."""
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    P = random_poses(rng, 60)
    P = P[well_conditioned(inverse_kinematics(robot, P, check=False), 0.1)][:sets]
    if len(P) < sets:
        return None
    T = rng.uniform(5.0, 50.0, (sets + 1, n))
    inc = np.vstack([np.zeros((1, n)), rng.normal(0, 0.1, (sets, n))])
    log = MeasurementLog(T=T, dl=inc, dsigma=2 * inc, acc=rng.normal(0, 5.0, (sets + 1, 3)),
                         incl=rng.normal(0, 0.3, (sets + 1, 3)), tau=rng.uniform(5.0, 50.0, (sets + 1, n)))
    problem = CalibrationProblem(robot, log, sensors=sensors, estimate=groups, weights=rng.uniform(0.5, 2.0))
    st_ = problem.evaluate(P)
    if st_ is None or np.linalg.cond(np.linalg.inv(st_.Jinv)).max() > 1e4:
        return None
    s = problem.layout.pack_shared(rng.normal(0, 1, n), rng.uniform(1, 2, n), {"yaw0": rng.normal(0, 1, 1)},
                                   winch_scale=rng.uniform(0.95, 1.05, n),
                                   swivel_axis=rng.uniform(-0.05, 0.05, 2 * n),
                                   swivel_torque=rng.uniform(-0.01, 0.01, 2 * n),
                                   swivel_friction=rng.uniform(0.0, 0.005, n),
                                   load_cell_offset=rng.normal(0, 5.0, n),
                                   inclinometer_mount=rng.uniform(-0.05, 0.05, 2))
    x = problem.join_x(s, P)
    if not np.isfinite(problem.residual(x)).all():  # e.g. a pulley's torque above a slack cable's restoring one
        return None
    return problem, x


def _central(problem, x, cols, h=1e-6) -> np.ndarray:
    D = np.empty((problem.rows, len(cols)))
    for c, j in enumerate(cols):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        D[:, c] = (problem.residual(xp) - problem.residual(xm)) / (2 * h)
    return D


def _fd_error(problem, x, cols, J, rows=slice(None)) -> float:
    """The largest difference between J (rows x cols) and central differences, per column relative
    to the column's largest derivative (at least 1e-3). Where a strongly curved point (a pulley
    near its torque balance's limit) leaves the truncation error of h = 1e-6 above the tolerance,
    h = 1e-7 is tried as well: an analytic Jacobian that is right agrees better with the smaller
    step (truncation falls like h^2), a wrong one does not."""
    best = np.inf
    for h in (1e-6, 1e-7):
        D = _central(problem, x, cols, h=h)[rows]
        assert np.isfinite(D).all()
        scale = np.maximum(np.abs(D).max(axis=0), 1e-3)  # per column
        best = min(best, float((np.abs(J - D) / scale).max()))
        if best < 1e-5:
            break
    return best


@pytest.mark.parametrize("module", sorted(FD_CASES))
@settings(max_examples=15, deadline=None)
@given(seed=seeds, n=st.integers(2, 5))
def test_block_jacobian_matches_finite_differences(module, seed, n):
    """The analytic Jacobian of one block (its rows, for a measurement; its columns, for a group)
    against central differences, on random robots (n = 2..5), poses, shared unknowns and weights."""
    sensors, groups = FD_CASES[module]
    case = _random_problem(seed, n, sensors, groups)
    assume(case is not None)
    problem, x = case
    J = problem.jacobian(x).toarray()
    if _kind(module) in GROUPS:
        cols = list(range(*problem.shared_slices[_kind(module)].indices(problem.ns)))
        J, rows = J[:, cols], np.arange(problem.rows)
    else:
        cols = list(range(problem.size))
        sl = problem.row_slices[_kind(module)]
        rows = (np.arange(problem.lam)[:, None] * problem.m + np.arange(sl.start, sl.stop)[None, :]).ravel()
        J = J[rows]
    err = _fd_error(problem, x, cols, J, rows)
    assert err < 1e-5, (module, err)


#: Problems whose rows depend on the pose in more ways than one block's Jacobian shows, checked
#: whole (pose and shared columns): with swivel-torque the swivel rows depend on the pose also
#: through the misalignment delta (the tensions and the geometry in kappa), with the swivel-axis
#: tilts estimated too (their rates of kappa go through Rates.cable of the tilts); with
#: inclinometer-mount the inclinometer rows read the angles of R R_m, which depend on every angle
#: of the pose, with the yaw row (unchanged by the mount) there too.
WHOLE_CASES = {
    "swivel-torque, tilted pulleys": (("swivel", "length", "tension"),
                                      ("swivel-axis", "swivel-torque", "swivel-friction")),
    "mounted inclinometer": (("swivel", "length", "inclinometer", "yaw"), ("inclinometer-mount",)),
}


@pytest.mark.parametrize("case_name", sorted(WHOLE_CASES))
@settings(max_examples=15, deadline=None)
@given(seed=seeds, n=st.integers(2, 5))
def test_whole_jacobian_matches_finite_differences(case_name, seed, n):
    """The whole Jacobian of the problems of WHOLE_CASES, pose and shared columns, against central
    differences on random robots (n = 2..5)."""
    case = _random_problem(seed, n, *WHOLE_CASES[case_name])
    assume(case is not None)
    problem, x = case
    J = problem.jacobian(x).toarray()
    err = _fd_error(problem, x, list(range(problem.size)), J)
    assert err < 1e-5, (case_name, err)


def test_mounted_inclinometer_matches_the_symbolic_derivation():
    """phi(R R_m), theta(R R_m) derived with sympy from the convention of cdprlib.symbolic.model
    (R = Rx Ry Rz, R_m = Rx(alpha) Ry(beta), phi = atan2(-M[1, 2], M[2, 2]), theta = asin(M[0, 2])):
    the block's readings, its pose rates (angle_rates of omega = H) and the group's columns at
    random points equal the lambdified derivatives to rounding."""
    alpha, beta = sp.symbols("alpha beta", real=True)
    M = model.rotation_matrix(*model.EPS) * model.rot_x(alpha) * model.rot_y(beta)
    angles = sp.Matrix([sp.atan2(-M[1, 2], M[2, 2]), sp.asin(M[0, 2])])
    args = (*model.EPS, alpha, beta)
    value, deriv = sp.lambdify(args, angles, "numpy"), sp.lambdify(args, angles.jacobian(sp.Matrix(args)), "numpy")
    rng = np.random.default_rng(5)
    eps, mount = rng.uniform(-0.6, 0.6, (20, 3)), rng.uniform(-0.1, 0.1, (20, 2))
    R = rotation_matrix(eps)
    Mn = R @ inclinometer.mount_rotation(mount)
    pose = inclinometer.angle_rates(Mn, angular_velocity_map(eps))
    for k in range(len(eps)):
        inp = SimpleNamespace(state=SimpleNamespace(kin=SimpleNamespace(R=R[k:k + 1])),
                              shared={inclinometer_mount.NAME: mount[k]})
        cols = inclinometer_mount.point_columns(inp, "inclinometer")[0]
        ref = np.array(deriv(*eps[k], *mount[k]), float)
        np.testing.assert_allclose(pose[k], ref[:, :3], atol=1e-12)
        np.testing.assert_allclose(cols, ref[:, 3:], atol=1e-12)
        np.testing.assert_allclose(angles_from_rotation(Mn[k])[:2],
                                   np.array(value(*eps[k], *mount[k]), float).ravel(), atol=1e-12)


@pytest.mark.parametrize("module", sorted(SYMBOLIC))
@settings(max_examples=10, deadline=None)
@given(seed=seeds, n=st.integers(2, 5))
def test_geometric_block_matches_the_symbolic_derivation(module, seed, n):
    """A geometric block's pose Jacobian (its rows of B_k, Eq. 22) and, where it reads the model,
    its residual equal the lambdified sympy derivation of cdprlib.symbolic to rounding."""
    sensors = ("swivel", "length", "accelerometer", "tension", "load-cell")
    case = _random_problem(seed, n, sensors, (), sets=4)
    assume(case is not None)
    problem, x = case
    s, P = problem.split_x(x)
    st_ = problem.evaluate(P, s)
    B = problem.pose_block(st_, weighted=False)[:, problem.row_slices[_kind(module)]]
    ref = reference(problem.robot, P, problem.split)
    R = ref[SYMBOLIC[module]]
    np.testing.assert_allclose(B, R, rtol=0, atol=1e-9 * max(1.0, np.abs(R).max()))
    if module == "accelerometer":
        np.testing.assert_allclose(problem.residual_at(s, st_, weighted=False)[:, problem.row_slices[module]]
                                   + problem.readings[module], ref["specific_force"], atol=1e-12)
    if module in ("tension", "load_cell"):
        np.testing.assert_allclose(st_.T, ref["T"], rtol=1e-10, atol=1e-10 * np.abs(ref["T"]).max())


def test_the_registry_lists_every_block_once():
    """The measurement blocks in row order, the groups in shared order, each module once."""
    assert list(MEASUREMENTS) == ["swivel", "length", "equilibrium", "accelerometer", "tension", "inclinometer",
                                  "yaw", "load-cell"]
    assert list(GROUPS) == ["winch-scale", "swivel-axis", "swivel-torque", "swivel-friction", "load-cell-offset",
                           "inclinometer-mount"]
    modules = [m.__name__.rsplit(".", 1)[1] for m in list(MEASUREMENTS.values()) + list(GROUPS.values())]
    assert sorted(modules) == sorted(FD_CASES)
    # the blocks whose rows read the angular rates (a wrong False would zero their rows of B_k,
    # which the finite-difference test above would see)
    assert all(isinstance(m.ANGULAR, bool) for m in MEASUREMENTS.values())
    assert [k for k, m in MEASUREMENTS.items() if m.ANGULAR] == ["accelerometer", "inclinometer", "yaw"]


def test_the_tables_by_kind_are_the_blocks_attributes():
    """The tables of the modules that the blocks cannot be read from (cdprlib.noise is below the
    blocks) agree with the blocks; those derived from them keep the names the JSON uses."""
    assert KIND_NOISE == {k: m.NOISE for k, m in MEASUREMENTS.items() if m.NOISE is not None}
    assert NEEDS_WEIGHTS == ("inclinometer", "yaw", "load-cell")
    assert UNITS == {"swivel": "rad", "length": "m", "accelerometer": "m/s^2", "tension": "N", "inclinometer": "rad",
                     "yaw": "rad", "load-cell": "N"}
    assert RMS_KEYS == {"swivel": "swivel_rad", "length": "length_m", "equilibrium": "equilibrium",
                        "accelerometer": "accelerometer_ms2", "tension": "tension_n",
                        "inclinometer": "inclinometer_rad", "yaw": "yaw_rad", "load-cell": "load_cell_n"}


@pytest.mark.parametrize("module", sorted(FD_CASES))
def test_the_pattern_stores_no_structural_zero(module):
    """The bordered pattern of Eq. (22) holds exactly the entries a block can make nonzero: at a
    generic point every stored entry is nonzero, and nothing outside it is (e.g. the paper's
    sensors: a swivel or length row has its sigma^0 or l^0 column and the 6 pose columns)."""
    sensors, groups = FD_CASES[module]
    case = None
    for seed in range(50):
        case = _random_problem(seed, 3, sensors, groups)
        if case is not None:
            break
    problem, x = case
    A, B = problem.blocks(x)
    J = problem.jacobian(x)
    dense = np.zeros(J.shape)
    for k in range(problem.lam):
        rows = slice(k * problem.m, (k + 1) * problem.m)
        dense[rows, :problem.ns] = A[k]
        dense[rows, problem.ns + 6 * k: problem.ns + 6 * k + 6] = B[k]
    stored = J.toarray() != 0
    assert J.nnz == np.count_nonzero(J.data) == problem.pattern.nnz  # every stored entry is nonzero
    np.testing.assert_array_equal(stored, dense != 0)  # and nothing nonzero is left out

"""Measurement blocks and parameter groups of the calibration: Jacobians, recoveries, refusals."""

import dataclasses
import json

import numpy as np
import pytest

from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import CalibrationProblem, calibrate
from cdprlib.calibration.evidence import identifiability_report, precheck
from cdprlib.calibration.evidence import IdentifiabilityError
from cdprlib.calibration.layout import equation_count
from cdprlib.acquisition import sensor_log
from cdprlib.statics import specific_force
from cdprlib.calibration.blocks.swivel_axis import tilted_frames
from cdprlib.cli import main
from cdprlib.kinematics import inverse_kinematics
from cdprlib.io.logs import LogError, MeasurementLog, format_log, parse_log
from conftest import PAPER_ROBOT, T0, TM

LAM = 60


@pytest.fixture(scope="module")
def acq(paper_robot):
    """The Sec. 5.1 acquisition at lam = 60, ideal measurements."""
    return simulate_acquisition(paper_robot, T0, TM, LAM)


@pytest.fixture(scope="module")
def tilted(paper_robot):
    """The paper robot with every swivel axis tilted by 1 degree (both angles), and its acquisition."""
    tilts = np.radians(1.0) * np.array([1, 1, -1, 1, 1, -1], float)
    robot = dataclasses.replace(paper_robot, frames=tilted_frames(paper_robot.frames, tilts))
    return tilts, simulate_acquisition(robot, T0, TM, LAM)


# ------------------------------------------------------------------ the layout (the Jacobians of every block: tests/test_blocks.py)

def test_a_group_at_its_nominal_values_changes_nothing(paper_robot, acq):
    """The winch scales at 1: the same residual and pose blocks as the paper's block set, bit for bit."""
    log = acq.to_log()
    default = CalibrationProblem(paper_robot, log)
    generic = CalibrationProblem(paper_robot, log, estimate=("winch-scale",))
    assert default.layout.paper and not generic.layout.paper
    rng = np.random.default_rng(1)
    P = acq.poses[1:] + rng.normal(0, 0.01, (LAM, 6))
    s = np.concatenate([acq.sigma0, acq.l0]) + rng.normal(0, 0.01, 6)
    st_ = default.evaluate(P)
    np.testing.assert_array_equal(generic.pose_block(st_), default.pose_block(st_))
    np.testing.assert_array_equal(generic.residual_at(np.concatenate([s, np.ones(3)]), st_),
                                  default.residual_at(s, st_))


def test_default_problem_is_the_papers(paper_robot, acq):
    """The default layout: 6 + n rows, 2n shared unknowns, the arrow pattern without structural zeros
    (a swivel or length row: its sigma^0 or l^0 column and the 6 pose columns; an F3 row: the pose)."""
    p = CalibrationProblem(paper_robot, acq.to_log())
    assert p.sensors == ("swivel", "length") and p.estimate == () and p.layout.paper
    assert (p.m, p.ns, p.size) == (9, 6, 6 + 6 * LAM)
    assert p.pattern.nnz == LAM * (2 * 3 * 7 + 3 * 6)


def test_accelerometer_model(paper_robot):
    """f = R^T [0, 0, 9.81] for gravity along -z: at the level pose it reads +g on z."""
    f = specific_force(paper_robot, np.eye(3)[None])
    np.testing.assert_allclose(f, [[0, 0, 9.81]])
    kin = inverse_kinematics(paper_robot, np.array([[0, 0, 0, 0.1, -0.2, 0.3]]))
    np.testing.assert_allclose(np.linalg.norm(specific_force(paper_robot, kin.R)), 9.81)


def test_swivel_offset_is_the_sigma0_column(paper_robot, acq):
    """Why 'swivel-offset' is refused: turning a pulley frame about its swivel axis moves sigma_i(p_k)
    by the same constant at every pose and changes nothing else, i.e. its Jacobian column equals
    minus the column of sigma^0_i."""
    P = acq.poses[1:]
    base = inverse_kinematics(paper_robot, P)
    h = 1e-6
    F = np.array(paper_robot.frames)
    k = F[0, 2]
    c, s_ = np.cos(h), np.sin(h)
    Rk = c * np.eye(3) + s_ * np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]) + (1 - c) * np.outer(k, k)
    F[0] = F[0] @ Rk.T
    turned = inverse_kinematics(dataclasses.replace(paper_robot, frames=F), P)
    d_sigma = (turned.sigma - base.sigma) / h
    np.testing.assert_allclose(d_sigma[:, 0], -1.0, atol=1e-6)  # = the sigma^0_1 column (-1) of Eq. (22)
    np.testing.assert_allclose(d_sigma[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(turned.l, base.l, atol=1e-12)
    np.testing.assert_allclose(turned.t, base.t, atol=1e-12)
    with pytest.raises(ValueError, match="absorbed by the unknown start angles sigma"):
        CalibrationProblem(paper_robot, acq.to_log(), estimate=["swivel-offset"])
    with pytest.raises(ValueError, match="absorbed by the unknown start lengths"):
        calibrate(paper_robot, acq.to_log(), estimate="length-offset")


# ------------------------------------------------------------------ recoveries (perfect data)

def test_winch_scale_recovery(paper_robot, acq):
    """dl_1 logged 1.5 % short: --estimate winch-scale finds the factors within 1e-6, p0 within 1e-8."""
    dl = np.array(acq.dl)
    dl[:, 0] *= 0.985
    log = MeasurementLog(T=acq.T, dl=dl, dsigma=acq.dsigma)
    plain = calibrate(paper_robot, log)
    assert np.abs(plain.p0 - acq.p0).max() > 1e-4  # the scale error biases the plain calibration
    res = calibrate(paper_robot, log, estimate=["winch-scale"])
    assert res.answered, res.message
    np.testing.assert_allclose(res.parameters["winch-scale"], [1 / 0.985, 1, 1], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.p0, acq.p0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.l0, acq.l0, rtol=0, atol=1e-8)
    std = res.parameters_std["winch-scale"]
    assert std.shape == (3,) and np.isfinite(std).all() and (std > 0).all()
    rep = res.precheck
    assert rep.identifiable and rep.condition_number < 1e5 and rep.shared_singular_values.shape == (9,)


def test_swivel_axis_recovery(paper_robot, tilted):
    """A log simulated with the swivel axes tilted by 1 degree, calibrated on the nominal robot with
    --estimate swivel-axis: the tilts within 1e-6 rad, p0 within 1e-8."""
    tilts, acq_t = tilted
    log = acq_t.to_log()
    plain = calibrate(paper_robot, log)
    assert np.abs(plain.p0[:3] - acq_t.p0[:3]).max() > 1e-3  # mm-level error without the tilts
    res = calibrate(paper_robot, log, estimate=["swivel-axis"])
    assert res.answered, res.message
    np.testing.assert_allclose(res.parameters["swivel-axis"], tilts, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.p0, acq_t.p0, rtol=0, atol=1e-8)


def test_accelerometer_without_swivel_encoders(paper_robot, acq):
    """A log with acc_x..z and no dsigma_i columns is calibrated from the lengths and the
    accelerometer (the default for such a log), p0 within 1e-8."""
    log = parse_log(format_log(sensor_log(acq, paper_robot, sensors=("length", "accelerometer"))))
    assert log.dsigma is None and log.acc is not None
    res = calibrate(paper_robot, log)
    assert res.answered, res.message
    assert res.sensors == ("length", "accelerometer")
    np.testing.assert_allclose(res.p0, acq.p0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.l0, acq.l0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.sigma0, acq.sigma0, rtol=0, atol=1e-8)  # sigma at p0


def test_accelerometer_without_winch_encoders(paper_robot, acq):
    res = calibrate(paper_robot, sensor_log(acq, paper_robot, sensors=("swivel", "accelerometer")))
    assert res.answered, res.message
    np.testing.assert_allclose(res.p0, acq.p0, rtol=0, atol=1e-8)


def test_all_sensors_and_groups(paper_robot, tilted):
    tilts, acq_t = tilted
    robot_t = dataclasses.replace(paper_robot, frames=tilted_frames(paper_robot.frames, tilts))
    log = sensor_log(acq_t, robot_t, sensors=("swivel", "length", "accelerometer"))
    res = calibrate(paper_robot, log, sensors="swivel,length,accelerometer,tension",
                    estimate=("winch-scale", "swivel-axis"))
    assert res.answered, res.message
    np.testing.assert_allclose(res.parameters["swivel-axis"], tilts, atol=1e-6)
    np.testing.assert_allclose(res.parameters["winch-scale"], 1.0, atol=1e-6)
    np.testing.assert_allclose(res.p0, acq_t.p0, atol=1e-8)


def test_noisy_accelerometer_with_declared_noise(paper_robot):
    model = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, acc_std=1e-2)
    acq_n = simulate_acquisition(paper_robot, T0, TM, LAM, model=model, seed=3)
    log = sensor_log(acq_n, paper_robot, sensors=("length", "accelerometer"), seed=3)
    res = calibrate(paper_robot, log, noise=model)
    assert res.answered, res.message
    err = np.abs(res.l0 - acq_n.l0)
    assert (err < 5 * res.l0_std + 1e-5).all()


# ------------------------------------------------------------------ refusals

@pytest.mark.parametrize("sensors", [("length",), ("swivel",)])
def test_one_increment_sensor_alone_is_refused_with_the_count(paper_robot, acq, sensors):
    log = sensor_log(acq, paper_robot, sensors=sensors)
    c = equation_count(3, LAM, sensors)
    assert (c["equations"], c["unknowns"]) == (6 * LAM, 6 * LAM + 3) and not c["enough"]
    with pytest.raises(IdentifiabilityError, match=r"360 equations .* for 363 unknowns"):
        calibrate(paper_robot, log)


def test_rank_deficient_group_is_refused_with_the_reason(paper_robot, acq):
    """A cable whose length never changes carries no information on its winch scale."""
    dl = np.array(acq.dl)
    dl[:, 1] = 0.0
    log = MeasurementLog(T=acq.T, dl=dl, dsigma=acq.dsigma)
    with pytest.raises(IdentifiabilityError, match="winch-scale"):
        calibrate(paper_robot, log, estimate=["winch-scale"])
    problem = CalibrationProblem(paper_robot, log, estimate=["winch-scale"])
    x = problem.join_x(problem.layout.pack_shared(acq.sigma0, acq.l0), acq.poses[1:])
    assert not identifiability_report(problem, x).identifiable
    with pytest.raises(IdentifiabilityError):
        precheck(problem, x)


def test_sensor_without_its_columns_is_an_error(paper_robot, acq):
    log = sensor_log(acq, paper_robot, sensors=("length", "accelerometer"))
    with pytest.raises(LogError, match="dsigma_1"):
        calibrate(paper_robot, log, sensors=("swivel", "length"))
    with pytest.raises(ValueError, match="winch encoders"):
        calibrate(paper_robot, sensor_log(acq, paper_robot, sensors=("swivel", "accelerometer")),
                  estimate=["winch-scale"])
    with pytest.raises(ValueError, match="unknown sensor"):
        calibrate(paper_robot, acq.to_log(), sensors=("gyro", "length"))


# ------------------------------------------------------------------ logs

def test_log_columns_optional(paper_robot, acq):
    log = sensor_log(acq, paper_robot, sensors=("swivel", "accelerometer"))
    text = format_log(log)
    assert text.splitlines()[1] == "k,T_1,T_2,T_3,dsigma_1,dsigma_2,dsigma_3,acc_x,acc_y,acc_z"
    back = parse_log(text)
    assert back.dl is None and back.sensors == ("swivel", "accelerometer")
    np.testing.assert_array_equal(back.acc, log.acc)
    lines = format_log(acq.to_log()).splitlines()
    cut = [",".join(x for j, x in enumerate(line.split(",")) if j != 7) for line in lines]  # drop dsigma_1
    with pytest.raises(LogError, match="missing column") as exc:
        parse_log("\n".join(cut) + "\n")
    assert exc.value.column == "dsigma_1"
    only_T = [",".join(line.split(",")[:4]) for line in lines]
    with pytest.raises(LogError, match="missing column"):
        parse_log("\n".join(only_T) + "\n")


# ------------------------------------------------------------------ CLI

def test_cli_sensors_and_estimate(tmp_path, capsys, paper_robot, acq):
    dl = np.array(acq.dl)
    dl[:, 0] *= 0.985
    path = tmp_path / "log.csv"
    path.write_text(format_log(MeasurementLog(T=acq.T, dl=dl, dsigma=acq.dsigma)))
    code = main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--estimate", "winch-scale",
                 "--sensors", "swivel,length", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    d = json.loads(out.out)
    assert d["success"] and d["estimate"] == ["winch-scale"] and d["sensors"] == ["swivel", "length"]
    np.testing.assert_allclose(d["parameters"]["winch-scale"], [1 / 0.985, 1, 1], atol=1e-6)
    assert len(d["parameters_std"]["winch-scale"]) == 3 and all(v > 0 for v in d["parameters_std"]["winch-scale"])
    assert d["identifiability"]["identifiable"] and d["identifiability"]["condition_number"] > 1
    assert "predicted std" in out.err
    code = main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--sensors", "length", "--json"])
    out = capsys.readouterr()
    assert code == 2 and "not identifiable" in out.err and "363 unknowns" in out.err
    code = main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--estimate", "swivel-offset"])
    out = capsys.readouterr()
    assert code == 2 and "absorbed" in out.err

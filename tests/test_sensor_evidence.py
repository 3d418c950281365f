"""The evidence of a calibration with other sensors or estimated parameter groups: diagnose() for any choice.

Noisy simulated logs of the paper robot (lam = 60): the predicted p0_std covers the actual
error, the chi-square test is consistent under the correctly declared noise, an outlier in an
accelerometer row is named, and the JSON / CLI report the standard deviations.
"""

import json

import numpy as np
import pytest

from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import CalibrationProblem, calibrate, initial_guess
from cdprlib.calibration.evidence import RMS_KEYS
from cdprlib.noise import row_std
from cdprlib.acquisition import sensor_log
from cdprlib.cli import main
from cdprlib.io.logs import MeasurementLog, format_log
from cdprlib.calibration.evidence import dense_covariance, problem_covariance
from cdprlib.calibration.layout import truth_x
from conftest import PAPER_ROBOT, T0, TM

LAM = 60
NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, acc_std=1e-2, tension_std=0.5)
SEEDS = 40
CHOICES = {
    "length+accelerometer": (("length", "accelerometer"), ()),
    "all, winch-scale": (("swivel", "length", "accelerometer", "tension"), ("winch-scale",)),
}


@pytest.fixture(scope="module")
def guess(paper_robot):
    """The guess of Eq. (29) of the ideal acquisition (the same set-points in every noisy log)."""
    ideal = simulate_acquisition(paper_robot, T0, TM, LAM)
    return initial_guess(paper_robot, ideal.to_log(), start_pose=ideal.p0)


def _noisy(robot, sensors, seed):
    acq = simulate_acquisition(robot, T0, TM, LAM, model=NOISE, seed=seed + 1)
    return acq, sensor_log(acq, robot, sensors=tuple(x for x in sensors if x != "tension"), seed=seed + 1000)


@pytest.mark.parametrize("label", list(CHOICES))
def test_p0_std_covers_the_error_and_chi_square_is_consistent(paper_robot, guess, label):
    """Over SEEDS noisy logs, |p0 - p0,true| <= 2 p0_std for >= 85 % of them, per component (95 %
    expected); the chi-square test accepts the declared noise and chi2 / dof averages to 1."""
    sensors, estimate = CHOICES[label]
    inside, ratio, consistent = [], [], []
    for seed in range(SEEDS):
        acq, log = _noisy(paper_robot, sensors, seed)
        res = calibrate(paper_robot, log, guess=guess, noise=NOISE, sensors=sensors, estimate=estimate)
        assert res.answered, res.message
        d = res.evidence
        assert d is not None and d.identifiable and d.noise_declared
        assert np.isfinite(res.p0_std).all() and (res.p0_std > 0).all()
        assert np.isfinite(res.l0_std).all() and np.isfinite(res.sigma0_std).all()  # sigma0 at p0 without swivel
        for g in estimate:
            assert np.isfinite(res.parameters_std[g]).all() and (res.parameters_std[g] > 0).all()
        assert res.uncertainty_source in ("declared noise", "jackknife")
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
        ratio.append(d.chi2 / d.dof)
        consistent.append(d.consistent)
    cover = np.mean(inside, axis=0)
    assert (cover >= 0.85).all(), cover
    assert np.mean(consistent) >= 0.9
    assert 0.9 < np.mean(ratio) < 1.1, np.mean(ratio)


def test_undeclared_noise_p0_std_covers_the_error(paper_robot, guess):
    """Without a declared noise (unweighted fit) the uncertainty comes from the residuals, per
    kind (the accelerometer's too): it still covers the error."""
    sensors = ("length", "accelerometer")
    inside = []
    for seed in range(30):
        acq, log = _noisy(paper_robot, sensors, seed)
        res = calibrate(paper_robot, log, guess=guess, sensors=sensors)
        assert res.answered, res.message
        assert res.uncertainty_source in ("residuals", "jackknife")
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
    cover = np.mean(inside, axis=0)
    assert (cover >= 0.85).all(), cover


def test_residuals_per_kind_and_dof(paper_robot, guess):
    """Every kind present has its RMS, in its unit; the degrees of freedom count every measured
    row (the 3 accelerometer rows too) less n per pose and the shared unknowns."""
    sensors, estimate = CHOICES["all, winch-scale"]
    acq, log = _noisy(paper_robot, sensors, 0)
    res = calibrate(paper_robot, log, guess=guess, noise=NOISE, sensors=sensors, estimate=estimate)
    d = res.evidence
    assert set(d.residual_rms) == {RMS_KEYS[k] for k in ("swivel", "length", "equilibrium", "accelerometer",
                                                         "tension")}
    assert 0.7e-2 < d.residual_rms["accelerometer_ms2"] < 1.3e-2 and 0.35 < d.residual_rms["tension_n"] < 0.65
    n = 3
    assert d.dof == LAM * (3 * n + 3) - (3 * n + n * LAM)
    assert d.standardized.shape == (LAM, 3 * n + 6) and np.isnan(d.standardized[:, 2 * n:n + 6]).all()
    assert not np.isnan(d.standardized[:, :2 * n]).any() and not np.isnan(d.standardized[:, n + 6:]).any()


def test_outlier_in_an_accelerometer_row_is_named(paper_robot, guess):
    sensors = ("length", "accelerometer")
    acq, log = _noisy(paper_robot, sensors, 3)
    acc = np.array(log.acc)
    acc[17, 1] += 0.2  # 20 sigma on acc_y of set k = 17
    log = MeasurementLog(T=log.T, dl=log.dl, dsigma=None, acc=acc)
    res = calibrate(paper_robot, log, guess=guess, noise=NOISE, sensors=sensors)
    assert res.answered, res.message
    assert 17 in res.outliers and res.evidence.rows[16]["measurement"] == "acc_y"
    assert not res.consistent and "k = 17" in res.message
    # the robust loss down-weights it: p0 closer to the answer without the outlier
    clean = calibrate(paper_robot, _noisy(paper_robot, sensors, 3)[1], guess=guess, noise=NOISE, sensors=sensors)
    robust = calibrate(paper_robot, log, guess=guess, noise=NOISE, sensors=sensors, loss="cauchy")
    assert robust.answered, robust.message
    assert np.linalg.norm(robust.p0[:3] - clean.p0[:3]) < 0.5 * np.linalg.norm(res.p0[:3] - clean.p0[:3])
    assert np.isfinite(robust.p0_std).all()


def test_undeclared_noise_gives_finite_std_in_strict_json(paper_robot, guess, tmp_path, capsys):
    sensors = ("length", "accelerometer")
    acq, log = _noisy(paper_robot, sensors, 5)
    res = calibrate(paper_robot, log, guess=guess, sensors=sensors)
    assert res.answered, res.message
    assert res.uncertainty_source in ("residuals", "jackknife")
    assert np.isfinite(res.p0_std).all() and np.isfinite(res.l0_std).all() and np.isfinite(res.sigma0_std).all()
    d = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert all(isinstance(v, float) for v in d["p0_std"] + d["l0_std"] + d["sigma0_std"])
    assert "accelerometer_ms2" in d["residual_rms"] and d["consistent"] is not None
    path = tmp_path / "log.csv"
    path.write_text(format_log(log))
    code = main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path)])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "p0 std [m, rad]" in out.out and "l0 std [m]" in out.out and "accelerometer" in out.out


def test_problem_covariance_is_the_dense_sandwich(paper_robot):
    """The one covariance path: cov_s equals the dense sandwich (J^T J)^-1 J^T C J (J^T J)^-1 of the
    whole Jacobian, for the paper's sensors and for lengths + accelerometer."""
    acq = simulate_acquisition(paper_robot, T0, TM, 24)
    for sensors in (("swivel", "length"), ("length", "accelerometer")):
        log = sensor_log(acq, paper_robot, sensors=sensors, acc_std=0.0)
        problem = CalibrationProblem(paper_robot, log, sensors=sensors)
        x = problem.join_x(problem.layout.pack_shared(acq.sigma0, acq.l0), acq.poses[1:])
        A, B = problem.blocks(x)
        sd = row_std(problem.row_slices, problem.m, NOISE)
        gen = problem_covariance(problem, A, B, problem.split_x(x)[0], acq.p0, sd)
        dense = dense_covariance(problem.assemble(A, B), np.tile(sd, problem.lam))[:problem.ns, :problem.ns]
        np.testing.assert_allclose(gen.cov_s, dense, rtol=1e-6, atol=1e-9 * np.abs(dense).max())

def test_the_jackknife_keeps_the_noise_of_the_start_reading():
    """With an accelerometer the start's own reading sets p0's tilt, and no set that the
    jackknife leaves out carries its noise: the jackknife's spread of p0 keeps that part of
    the covariance (on the 4-cable example, seeds 1 and 3 were 20 sigma off in the angles
    when the jackknife, a tenth of the covariance there, was chosen without it), and the
    errors stay within 3 p0_std."""
    from cdprlib.acquisition import noisy_log
    from cdprlib.kinematics import inverse_kinematics
    from cdprlib.robot import load_robot
    from cdprlib.statics import specific_force
    from conftest import ROOT
    robot = load_robot(ROOT / "data" / "robots" / "example_4cables.toml")
    acq = simulate_acquisition(robot, [20.0] * 4, [35.0] * 4, 56)
    g = initial_guess(robot, acq.to_log())
    acc_true = specific_force(robot, inverse_kinematics(robot, acq.poses).R)
    noise = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, acc_std=1e-2)
    for seed in (1, 3):
        enc = noisy_log(acq, MeasurementModel(dl_std=1e-4, dsigma_std=1e-3), seed)
        acc = acc_true + np.random.default_rng([7, seed]).normal(0.0, 1e-2, acc_true.shape)
        log = MeasurementLog(T=enc.T, dl=enc.dl, dsigma=enc.dsigma, acc=acc)
        res = calibrate(robot, log, guess=g, sensors=("length", "accelerometer"), noise=noise)
        assert res.answered, res.message
        ev = res.evidence
        assert np.all(ev.p0_std_jackknife[3:] >= 0.5 * ev.p0_std_covariance[3:]), ev.p0_std_jackknife
        assert np.all(np.abs(res.p0 - acq.p0) <= 3 * res.p0_std), (seed, (res.p0 - acq.p0) / res.p0_std)

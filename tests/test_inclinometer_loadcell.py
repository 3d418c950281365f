"""Calibration with an inclinometer (roll, pitch absolute; its yaw relative, a sensor of its own
with its offset a shared unknown) and load cells (with their offsets estimated), on simulated runs: the answer comes
back within its stated uncertainty, and the offsets are found; an inclinometer mounted turned on the platform
biases the plain fit, and its mounting rotation is found (inclinometer-mount)."""

from __future__ import annotations

import numpy as np
import pytest

from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import calibrate
from cdprlib.io.logs import MeasurementLog
from cdprlib.noise import MeasurementModel
from cdprlib.robot import load_robot
from cdprlib.rotation import angles_from_rotation, rotation_matrix
from conftest import ROOT

NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, incl_std=2e-3, load_cell_std=0.5)


@pytest.fixture(scope="module")
def run():
    robot = load_robot(ROOT / "data" / "robots" / "example_4cables.toml")
    acq = simulate_acquisition(robot, [20.0] * 4, [35.0] * 4, 24, model=MeasurementModel(dl_std=1e-4, dsigma_std=1e-3),
                               seed=3)
    log = acq.to_log()
    rng = np.random.default_rng(7)
    P = acq.poses  # (lam + 1, 6): the start, then the sets
    incl = P[:, 3:6] + rng.normal(0, 2e-3, (len(P), 3))
    incl[:, 2] -= 0.7  # the yaw's own zero
    offset = np.array([4.0, -6.0, 2.5, 9.0])
    tau = log.T + offset + rng.normal(0, 0.5, log.T.shape)  # ideal set-points: the true tensions
    return robot, acq, MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, incl=incl, tau=tau), offset


@pytest.mark.parametrize("sensors", ["swivel,length,inclinometer", "swivel,length,inclinometer,yaw",
                                     "length,inclinometer,yaw"])
def test_inclinometer_answer_is_within_its_uncertainty(run, sensors):
    robot, acq, log, _ = run
    res = calibrate(robot, log, sensors=sensors, noise=NOISE)
    assert res.success, res.message
    z = np.abs(res.p0 - acq.p0) / res.p0_std
    assert z.max() < 4.0, z
    assert res.residual_rms["inclinometer_rad"] < 3e-3
    if "yaw" in sensors:
        assert res.residual_rms["yaw_rad"] < 3e-3


def test_the_inclinometer_sharpens_the_angles(run):
    robot, _, log, _ = run
    paper = calibrate(robot, log, sensors="swivel,length", noise=NOISE)
    more = calibrate(robot, log, sensors="swivel,length,inclinometer,yaw", noise=NOISE)
    assert (more.p0_std[3:] < 0.7 * paper.p0_std[3:]).all(), (more.p0_std, paper.p0_std)


def test_load_cell_offsets_are_found(run):
    robot, acq, log, offset = run
    res = calibrate(robot, log, sensors="swivel,length,inclinometer,yaw,load-cell", estimate="load-cell-offset",
                    noise=NOISE)
    assert res.success, res.message
    found = res.parameters["load-cell-offset"]
    std = res.parameters_std["load-cell-offset"]
    assert (np.abs(found - offset) < 4 * std + 1e-9).all(), (found, std)
    assert (np.abs(res.p0 - acq.p0) / res.p0_std).max() < 4.0


def test_unweighted_load_cells_are_weighted_by_default(run):
    """Rows in newtons next to rows in metres and radians: without a declared noise they are
    weighted by the default noise, not added as they are."""
    robot, acq, log, _ = run
    res = calibrate(robot, log, sensors="swivel,length,load-cell", estimate="load-cell-offset")
    assert np.abs(res.p0[:3] - acq.p0[:3]).max() < 0.01


def test_the_inclinometer_mount_is_found(run):
    """The sensor turned on the platform by R_m = Rx(1.5 deg) Ry(-1 deg) reads the angles of
    R(p) R_m: the plain fit is biased beyond its uncertainty (its inclinometer rows cannot
    follow), the fit with ``estimate="inclinometer-mount"`` finds alpha, beta within 4 std and
    p0 within its uncertainty."""
    robot, acq, log, _ = run
    mount = np.radians([1.5, -1.0])
    angles = angles_from_rotation(rotation_matrix(acq.poses[:, 3:6]) @ rotation_matrix([mount[0], mount[1], 0.0]))
    rng = np.random.default_rng(11)
    incl = np.column_stack([angles[:, :2], acq.poses[:, 5]]) + rng.normal(0, 2e-3, (len(acq.poses), 3))
    mounted = MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, incl=incl)
    plain = calibrate(robot, mounted, sensors="swivel,length,inclinometer", noise=NOISE)
    assert (np.abs(plain.p0 - acq.p0) / plain.p0_std).max() > 5.0  # 6 std, against its own (jackknife) std
    assert plain.residual_rms["inclinometer_rad"] > 3 * NOISE.incl_std
    res = calibrate(robot, mounted, sensors="swivel,length,inclinometer", estimate="inclinometer-mount", noise=NOISE)
    assert res.success, res.message
    found, std = res.parameters["inclinometer-mount"], res.parameters_std["inclinometer-mount"]
    assert (np.abs(found - mount) < 4 * std).all(), (np.degrees(found), np.degrees(std))
    assert (np.abs(res.p0 - acq.p0) / res.p0_std).max() < 4.0
    assert res.residual_rms["inclinometer_rad"] < 3e-3

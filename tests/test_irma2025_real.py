"""The lab's real 2025 runs, read, detected and calibrated: run only when the environment variable
IRMA4U_DATA names the folder of the files (they are not distributed: their repository has no
license); CI skips these tests."""

from __future__ import annotations

import os
import pathlib
import warnings

import numpy as np
import pytest

from cdprlib.calibration import calibrate
from cdprlib.io.irma2025 import read_irma_log_2025, read_irma_mat_robot, read_targets, run_log
from cdprlib.noise import MeasurementModel
from cdprlib.rotation import rotation_distance

DATA = pathlib.Path(os.environ.get("IRMA4U_DATA", "/nonexistent"))
pytestmark = pytest.mark.skipif(not (DATA / "sc_27_final.log").is_file(),
                                reason="IRMA4U_DATA does not name the folder of the lab's 2025 files")
#: The runs with the author's workspace: K, the targets' file, the workspace's file.
RUNS = {"sc_27_final": (27, "sc_control_target_27_final.mat", "ws_selfcalibration_27_final.mat"),
        "sc_8_final": (8, "sc_control_target_8_final.mat", "ws_selfcalibration_8_final.mat"),
        "sc_27_medium_a": (27, "sc_control_target_27.mat", "sc_27_medium_a_workspace.mat")}
#: The configurations whose set-point saturated short of its target (0-based), by run.
UNREACHED = {"sc_27_final": [0, 9], "sc_8_final": [0, 4], "sc_27_medium_a": [9, 18]}
NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, incl_std=2e-3, load_cell_std=0.5)


def _mat(name, *variables):
    import scipy.io

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scipy.io.loadmat(DATA / name, squeeze_me=True, variable_names=list(variables))


def _geodesic_deg(a, b) -> float:
    """The geodesic angle of R(a) R(b)^T, degrees, of two poses (6,)."""
    return float(np.degrees(rotation_distance(np.asarray(a, float)[3:], np.asarray(b, float)[3:])))


@pytest.fixture(scope="module")
def robot():
    path = DATA / "IRMA4U_Mar25.mat"  # next to the logs, or where the repository keeps it
    return read_irma_mat_robot(path if path.is_file() else DATA / "libs" / "config" / path.name)[0]


@pytest.fixture(scope="module", params=sorted(RUNS))
def run(request, robot):
    name = request.param
    K, targets_file, ws_file = RUNS[name]
    if not all((DATA / f).is_file() for f in (f"{name}.log", targets_file, ws_file)):
        pytest.skip(f"the files of {name} are not in the folder")
    stream, _, _ = read_irma_log_2025(DATA / f"{name}.log", robot)
    targets = read_targets(DATA / targets_file, robot.n)
    ws = _mat(ws_file, "meas_idx", "zeta_0_real")
    return name, K, stream, targets, np.asarray(ws["meas_idx"], int) - 1, np.asarray(ws["zeta_0_real"], float)


def test_one_equilibrium_per_configuration(run):
    name, K, stream, targets, author, _ = run
    log, det = run_log(stream, targets=targets)
    assert len(det.equilibria) == K and log.lam == K  # the start also as the first set
    assert [e.target for e in det.equilibria] == list(range(K))
    assert sorted(u.target for u in det.unreached) == UNREACHED[name]
    assert all(det.equilibria[u.target].status == "saturated" for u in det.unreached)
    # each detected equilibrium lies after the author's pick of the configuration before it
    assert all(author[k - 1] < e.pick for k, e in enumerate(det.equilibria) if k > 0)


def test_calibration_is_within_the_stated_distance_of_the_reference(robot, run):
    _, K, stream, targets, author, ref = run
    results = {}
    for label, kw in (("detected", {}), ("author", {"picks": author})):
        log, _ = run_log(stream, targets=targets, **kw)
        res = calibrate(robot, log, sensors="swivel,length,inclinometer", noise=NOISE)
        assert res.answered and res.status > 0  # exit 0 or 3
        assert np.linalg.norm(res.p0[:3] - ref[:3]) < 0.020 and _geodesic_deg(res.p0, ref) < 3.0
        paper = calibrate(robot, log, sensors="swivel,length", noise=NOISE)
        assert np.linalg.norm(paper.p0[:3] - ref[:3]) < 0.030 and _geodesic_deg(paper.p0, ref) < 6.0
        results[label] = res.p0
    assert np.linalg.norm(results["detected"][:3] - results["author"][:3]) < 0.010

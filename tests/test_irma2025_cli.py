"""The 2025 controller log through the cdpr command, on simulated runs (CI has no real files):
``simulate --format irma-log-2025`` writes one, ``import-log --format irma-log-2025`` finds its
equilibria (or takes explicit picks) and writes the measurement log, and ``calibrate`` with the
inclinometer and the load cells recovers the start pose and the load cells' offsets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdprlib.cli import main
from cdprlib.io.logs import read_log
from conftest import ROOT

ROBOT = str(ROOT / "data" / "robots" / "example_4cables.toml")
OFFSET = [3.0, -2.0, 1.0, 4.0]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A simulated 2025 log of the 4-cable example (lambda = 16, quantized encoders, load cells with
    offsets, an inclinometer, set 5 cut short) and its truth."""
    d = tmp_path_factory.mktemp("irma2025")
    code = main(["simulate", "--robot", ROBOT, "--T0", "20", "20", "20", "20", "--Tm", "35", "35", "35", "35",
                 "--lambda", "16", "--quantize", "--drum-radius", "0.05", "--format", "irma-log-2025",
                 "--load-cell-std", "0.5", "--load-cell-offset", *map(str, OFFSET), "--incl-std", "5e-4",
                 "--unsettled", "5", "--out", str(d / "run.log"), "--truth", str(d / "truth.json")])
    assert code == 0
    return d, json.loads((d / "truth.json").read_text())


def _import(capsys, d, truth, *extra, out="run.csv"):
    home = [repr(float(x)) for x in truth["stream"]["home_pose"]]
    return run(capsys, "import-log", "--format", "irma-log-2025", d / "run.log", "--robot", ROBOT, "--home-pose",
               *home, "--out", d / out, *extra)


def test_simulated_log_is_read_and_its_equilibria_found(capsys, simulated):
    d, truth = simulated
    code, out, err = _import(capsys, d, truth, "--json")
    assert code == 0, err
    doc = json.loads(out)
    det = doc["detection"]
    assert len(det["equilibria"]) == 17  # the start and the 16 sets
    holds = truth["stream"]["holds"]
    for e, (a, b) in zip(det["equilibria"], holds):
        assert a <= e["pick"] < b  # each pick in its own hold
    log = read_log(d / "run.csv")
    assert log.lam == 17 and log.sensors == ("swivel", "length", "inclinometer", "load-cell")
    assert "equilibria" in doc["detection"] and doc["read"]["n_experiment"] > 0


def test_calibration_of_the_simulated_log(capsys, simulated):
    d, truth = simulated
    assert _import(capsys, d, truth)[0] == 0
    code, out, err = run(capsys, "calibrate", "--robot", ROBOT, "--log", d / "run.csv", "--sensors",
                         "swivel,length,inclinometer,yaw,load-cell", "--estimate", "load-cell-offset",
                         "--sigma-length", "1e-5", "--sigma-swivel", "1e-4", "--sigma-incl", "5e-4",
                         "--sigma-load-cell", "0.5", "--json")
    assert code in (0, 3), err
    res = json.loads(out)
    p0 = np.array(truth["p0"])
    assert np.abs(np.array(res["p0"][:3]) - p0[:3]).max() < 1e-3
    np.testing.assert_allclose(res["parameters"]["load-cell-offset"], OFFSET, atol=0.6)


def test_explicit_picks(capsys, simulated, tmp_path):
    d, truth = simulated
    picks = [b - 1 for _, b in truth["stream"]["holds"]]  # the last sample of every hold
    (tmp_path / "picks.txt").write_text(", ".join(str(p + 1) for p in picks))
    code, out, err = _import(capsys, d, truth, "--picks", tmp_path / "picks.txt", "--one-based", out="picked.csv")
    assert code == 0, err
    assert "explicit picks" in err
    log = read_log(d / "picked.csv")
    assert log.lam == len(picks)


def test_bad_inputs_exit_2(capsys, simulated, tmp_path):
    d, truth = simulated
    (tmp_path / "bad.txt").write_text("1, x, 3")
    code, _, err = _import(capsys, d, truth, "--picks", tmp_path / "bad.txt", out="x.csv")
    assert code == 2 and "--picks" in err
    (tmp_path / "t.csv").write_text("1,2,3\n")
    code, _, err = _import(capsys, d, truth, "--targets", tmp_path / "t.csv", out="y.csv")
    assert code == 2 and "targets" in err
    code, _, err = run(capsys, "import-log", "--format", "irma-log", d / "run.log", "--robot", ROBOT,
                       "--targets", tmp_path / "t.csv", "--out", tmp_path / "z.csv")
    assert code == 2 and "goes with --format irma-log-2025" in err

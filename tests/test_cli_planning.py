"""``cdpr plan``: the plan file and report, the sequential mode, exit codes and errors; a plan simulated and calibrated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdprlib.acquisition import simulate_acquisition, tension_schedule
from cdprlib.io.logs import format_log
from cdprlib.io.plan import read_plan
from cdprlib import load_robot
from conftest import PAPER_ROBOT, T0, TM, run_cli

BASE = ["plan", "--robot", PAPER_ROBOT, "--tension-min", "40", "--tension-max", "80", "--sigma-length", "1e-4",
        "--sigma-swivel", "1e-3", "--candidates", "60"]


run = run_cli


def test_plan_meets_its_target_and_the_plan_simulates_and_calibrates(capsys, tmp_path):
    plan, rep = tmp_path / "plan.csv", tmp_path / "rep.json"
    code, out, err = run(capsys, *BASE, "--T0", *T0, "--target-p0-std", "1.5e-3", "1.5e-3", "--out", plan,
                         "--report", rep, "--json")
    assert code == 0, err
    doc = json.loads(rep.read_text())
    assert json.loads(out) == doc
    assert doc["met"] and doc["reason"] == "target met"
    T = read_plan(plan, n=3)
    assert T.shape == (doc["sets"] + 1, 3)
    np.testing.assert_array_equal(T[0], T0)
    assert doc["min_swivel_clearance_rad"] >= np.radians(10.0)
    assert doc["min_stability_margin"] > 0
    assert doc["min_tension_z"] >= 1.0 and 0 < doc["pool"]["determined"] <= doc["pool"]["safe"]
    # the plan, simulated with the declared noise and calibrated: the std the report predicted
    log, truth = tmp_path / "log.csv", tmp_path / "truth.json"
    code, _, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", plan, "--out", log, "--truth", truth)
    assert code == 0, err
    code, out, err = run(capsys, "calibrate", "--robot", PAPER_ROBOT, "--log", log, "--sigma-length", "1e-4",
                         "--sigma-swivel", "1e-3", "--json")
    assert code == 0, err
    res = json.loads(out)
    np.testing.assert_allclose(res["p0_std"], doc["p0_rmse"], rtol=1e-5)


def test_unmeetable_target_exits_3_with_the_best_std(capsys, tmp_path):
    code, out, err = run(capsys, *BASE, "--T0", *T0, "--target-p0-std", "1e-7", "1e-7", "--max-sets", "8",
                         "--out", tmp_path / "p.csv", "--json")
    assert code == 3, err
    doc = json.loads(out)
    assert not doc["met"] and "cannot be met within the limits" in doc["reason"]
    assert doc["sets"] == 8 and (tmp_path / "p.csv").exists()


def test_unsafe_start_exits_1(capsys, tmp_path):
    code, _, err = run(capsys, *BASE, "--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--min-clearance", "89",
                       "--out", tmp_path / "p.csv")
    assert code == 1
    assert "no plan" in err and "swivel axis" in err
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("extra, message", [
    (["--T0", *T0, "--target-p0-std", "0", "1e-3"], "target"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--sensors", "swivel,inclinometer"], "--sensors"),
    (["--T0", 40, 40, "--target-p0-std", "1e-3", "1e-3"], "--T0 takes 3 values"),
    (["--target-p0-std", "1e-3", "1e-3"], "--T0 is required"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--min-clearance", "95"], "--min-clearance"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--min-tension-z", "-1"], "--min-tension-z"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--min-tension-z", "nan"], "--min-tension-z"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--box", 0, 0, 0, -1, 1, 1], "box"),
    (["--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--settle-s", "-1"], "--settle-s"),
])
def test_bad_input_exits_2(capsys, extra, message):
    code, _, err = run(capsys, *BASE[:-2], "--candidates", "20", *extra)
    assert code == 2
    assert message in err


def test_half_declared_noise_exits_2(capsys):
    code, _, err = run(capsys, *BASE[:-4], "--T0", *T0, "--target-p0-std", "1e-3", "1e-3")
    assert code == 2 and "go together" in err


def test_bad_limits_exit_2(capsys):
    code, _, err = run(capsys, "plan", "--robot", PAPER_ROBOT, "--T0", *T0, "--tension-min", "80",
                       "--tension-max", "40", "--target-p0-std", "1e-3", "1e-3")
    assert code == 2 and "must exceed" in err
    code, _, err = run(capsys, "plan", "--robot", PAPER_ROBOT, "--T0", *T0, "--tension-min", "0",
                       "--tension-max", "80", "--target-p0-std", "1e-3", "1e-3")
    assert code == 2


def test_outputs_never_overwrite_inputs(capsys, tmp_path):
    code, _, err = run(capsys, *BASE, "--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--out", PAPER_ROBOT)
    assert code == 2
    p = tmp_path / "same.json"
    code, _, err = run(capsys, *BASE, "--T0", *T0, "--target-p0-std", "1e-3", "1e-3", "--out", p, "--report", p)
    assert code == 2


@pytest.fixture
def partial_log(tmp_path):
    robot = load_robot(PAPER_ROBOT)
    acq = simulate_acquisition(robot, T0, TM, 12)
    path = tmp_path / "partial.csv"
    path.write_text(format_log(acq.to_log()))
    return path


def test_sequential_proposes_the_next_setpoint(capsys, tmp_path, partial_log):
    out_plan = tmp_path / "next.csv"
    code, out, err = run(capsys, *BASE, "--log", partial_log, "--target-p0-std", "1e-4", "1e-4", "--out", out_plan,
                         "--json")
    assert code == 0, err
    seq = json.loads(out)["sequential"]
    assert seq["measured_sets"] == 12 and not seq["stop"]
    T = read_plan(out_plan, n=3)
    np.testing.assert_array_equal(T[:13], tension_schedule(T0, TM, 12))
    assert T[13].tolist() == seq["next_setpoint"]
    assert seq["calibration"]["success"]


def test_sequential_says_stop_when_the_target_is_met(capsys, partial_log):
    code, out, err = run(capsys, *BASE, "--log", partial_log, "--target-p0-std", "0.05", "0.05", "--json")
    assert code == 0, err
    seq = json.loads(out)["sequential"]
    assert seq["stop"] and seq["next_setpoint"] is None


def test_sequential_refuses_a_different_T0(capsys, partial_log):
    code, _, err = run(capsys, *BASE, "--log", partial_log, "--T0", 41, 40, 40, "--target-p0-std", "1e-3", "1e-3")
    assert code == 2 and "--T0 differs" in err

"""``cdpr simulate --plan``: the set-points of a plan file instead of the schedule of --T0, --Tm, --lambda;
and ``--incl-offset`` of ``--format irma-log-2025``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdprlib import load_robot
from cdprlib.acquisition import tension_schedule
from cdprlib.io.irma2025 import read_irma_log_2025
from cdprlib.io.logs import read_log
from cdprlib.io.plan import write_plan
from conftest import PAPER_ROBOT, ROOT, T0, TM, run_cli

SCHEDULE = ["--T0", *map(str, T0), "--Tm", *map(str, TM), "--lambda", "12"]
ROBOT4 = str(ROOT / "data" / "robots" / "example_4cables.toml")


run = run_cli


@pytest.fixture
def plan12(tmp_path):
    """The schedule of Sec. 4 (lambda = 12) as a plan file."""
    path = tmp_path / "plan.csv"
    write_plan(path, tension_schedule(T0, TM, 12), comment_lines=["the schedule of Sec. 4, lambda = 12"])
    return path


@pytest.mark.parametrize("options", [
    [],
    ["--dl-std", "1e-4", "--dsigma-std", "1e-3", "--tension-std", "0.5", "--seed", "5"],
    ["--sensors", "swivel,length,accelerometer", "--acc-std", "1e-3", "--quantize", "--drum-radius", "0.05"],
    ["--swivel-torque", "0.01", "-0.02", "0", "0.01", "0.02", "0", "--swivel-friction", "0.005", "0", "0.01"],
])
def test_the_schedule_as_a_plan_gives_the_same_files(capsys, tmp_path, plan12, options):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    code, _, err_a = run(capsys, "simulate", "--robot", PAPER_ROBOT, *SCHEDULE, *options, "--out", a,
                         "--truth", tmp_path / "a.json")
    assert code == 0, err_a
    code, _, err_b = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", plan12, *options, "--out", b,
                         "--truth", tmp_path / "b.json")
    assert code == 0, err_b
    assert a.read_text() == b.read_text()
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()
    assert "lambda = 12" in err_a.splitlines()[0]
    assert err_b.splitlines()[0].startswith(f"cdpr simulate: plan {plan12}, 12 sets, T0 = [40.0, 40.0, 40.0] N")


def test_the_stream_format_reads_a_plan(capsys, tmp_path):
    T = tension_schedule([20.0] * 4, [35.0] * 4, 8)
    write_plan(tmp_path / "plan.csv", T)
    common = ["--format", "irma-log-2025", "--load-cell-std", "0.5", "--incl-std", "1e-4"]
    assert run(capsys, "simulate", "--robot", ROBOT4, "--T0", *["20"] * 4, "--Tm", *["35"] * 4, "--lambda", "8",
               *common, "--out", tmp_path / "a.log")[0] == 0
    assert run(capsys, "simulate", "--robot", ROBOT4, "--plan", tmp_path / "plan.csv", *common,
               "--out", tmp_path / "b.log")[0] == 0
    assert (tmp_path / "a.log").read_text() == (tmp_path / "b.log").read_text()


def test_a_plan_off_the_schedule(capsys, tmp_path):
    T = np.array([T0, [55.0, 45.0, 40.0], [55.0, 45.0, 40.0], [70.0, 45.0, 60.0], [40.0, 65.0, 50.0], T0])
    write_plan(tmp_path / "plan.csv", T)
    code, _, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", tmp_path / "plan.csv",
                       "--out", tmp_path / "log.csv", "--truth", tmp_path / "truth.json")
    assert code == 0, err
    assert "5 sets" in err.splitlines()[0]
    log = read_log(tmp_path / "log.csv")
    np.testing.assert_array_equal(log.T, T)
    poses = json.loads((tmp_path / "truth.json").read_text())["poses"]
    assert len(poses) == 5 and poses[0] == poses[1]  # a repeated set-point keeps the pose


@pytest.mark.parametrize("text, message", [
    ("k,T_1,T_2,T_3\n0,40,40,40\n2,60,40,40\n", "plan.csv: line 3: column 'k': k must be 1"),
    ("k,T_1,T_2,T_3\n0,40,40,40\n1,60,-1,40\n", "plan.csv: line 3 (k = 1): column 'T_2': tension is not > 0 N"),
    ("0,40,40,40\n1,60,40,40\n", "plan.csv: line 1: column 'k': the header must be k,T_1,...,T_n"),
    ("k,T_1,T_2\n0,40,40\n1,60,40\n", "plan.csv: line 1: the plan has columns for n = 2 cables, the robot has 3"),
    ("", "plan.csv: empty plan"),
])
def test_a_bad_plan_exits_2_naming_the_line_and_the_column(capsys, tmp_path, text, message):
    (tmp_path / "plan.csv").write_text(text)
    code, out, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", tmp_path / "plan.csv",
                         "--out", tmp_path / "log.csv")
    assert (code, out) == (2, "")
    assert err.startswith("cdpr: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "log.csv").exists()


@pytest.mark.parametrize("extra, said", [
    (["--T0", "40", "40", "40"], "(--T0 given with --plan)"),
    (SCHEDULE, "(--T0, --Tm, --lambda given with --plan)"),
    (["--lambda", "12"], "(--lambda given with --plan)"),
])
def test_plan_and_schedule_options_are_one_or_the_other(capsys, tmp_path, plan12, extra, said):
    code, out, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", plan12, *extra,
                         "--out", tmp_path / "log.csv")
    assert (code, out) == (2, "")
    assert err == f"cdpr: error: --plan replaces --T0, --Tm and --lambda: give one or the other, not both {said}\n"
    assert not (tmp_path / "log.csv").exists()


@pytest.mark.parametrize("given, missing", [([], "--T0, --Tm, --lambda"), (SCHEDULE[:8], "--lambda")])
def test_neither_plan_nor_schedule_is_an_error(capsys, tmp_path, given, missing):
    code, out, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, *given, "--out", tmp_path / "log.csv")
    assert (code, out) == (2, "")
    assert "needs --T0, --Tm and --lambda (the schedule of Sec. 4) or --plan PLAN.csv" in err
    assert f"({missing} missing)" in err and not (tmp_path / "log.csv").exists()


def test_the_plan_is_an_input_never_overwritten(capsys, plan12):
    before = plan12.read_text()
    code, _, err = run(capsys, "simulate", "--robot", PAPER_ROBOT, "--plan", plan12, "--out", plan12)
    assert code == 2 and "is the same file as --plan" in err and plan12.read_text() == before


def test_incl_offset_moves_roll_and_pitch_of_the_stream(capsys, tmp_path):
    """--incl-offset adds its roll and pitch to every inclinometer sample (the yaw is read relative to the
    homing part's: its offset cancels); nothing else changes."""
    offset = [0.01, -0.02, 0.03]
    argv = ["simulate", "--robot", ROBOT4, "--T0", *["20"] * 4, "--Tm", *["35"] * 4, "--lambda", "8",
            "--format", "irma-log-2025", "--incl-std", "1e-4"]
    assert run(capsys, *argv, "--out", tmp_path / "a.log", "--truth", tmp_path / "a.json")[0] == 0
    assert run(capsys, *argv, "--incl-offset", *offset, "--out", tmp_path / "b.log")[0] == 0
    robot = load_robot(ROBOT4)
    home = json.loads((tmp_path / "a.json").read_text())["stream"]["home_pose"]
    exp_a, home_a, _ = read_irma_log_2025(tmp_path / "a.log", robot, home_pose=home)
    exp_b, home_b, _ = read_irma_log_2025(tmp_path / "b.log", robot, home_pose=home)
    for a, b in ((exp_a, exp_b), (home_a, home_b)):
        np.testing.assert_allclose(b.incl - a.incl, np.broadcast_to([*offset[:2], 0.0], a.incl.shape), atol=1e-6)
        np.testing.assert_array_equal(b.length, a.length)
        np.testing.assert_array_equal(b.swivel, a.swivel)
    code, out, err = run(capsys, *argv, "--incl-offset", "0.01", "nan", "0", "--out", tmp_path / "c.log")
    assert (code, out) == (2, "") and "--incl-offset must be finite numbers" in err
    code, out, err = run(capsys, *argv, "--incl-offset", "0.01", "--out", tmp_path / "c.log")
    assert (code, out) == (2, "") and "argument --incl-offset: expected 3 arguments" in err

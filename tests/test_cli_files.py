"""No file is ever lost: the ``cdpr`` commands never write over their inputs, write each file
atomically (a temporary file, then a rename), and write the two files of ``simulate`` both
or neither (cdprlib.cli.outputs; the writers themselves: tests/test_files.py)."""

from __future__ import annotations

import os
import pathlib

import pytest

from cdprlib.cli import main
from conftest import PAPER_ROBOT, run_cli

ROOT = pathlib.Path(__file__).resolve().parents[1]
REAL = ROOT / "data" / "real" / "grab33_2019"
SIM = ["--T0", "40", "40", "40", "--Tm", "80", "80", "80", "--lambda", "12", "--starts", "50"]


run = run_cli


@pytest.fixture()
def inputs(tmp_path):
    """Copies of the inputs in tmp_path/in: the paper robot, the IRMA configuration and log."""
    d = tmp_path / "in"
    d.mkdir()
    files = {"robot": d / "robot.toml", "config": d / "config.json", "irma": d / "data.log",
             "grab": d / "grab33.toml"}
    files["robot"].write_bytes(PAPER_ROBOT.read_bytes())
    files["config"].write_bytes((REAL / "Grab_prototype_33.json").read_bytes())
    files["irma"].write_bytes((REAL / "data.log").read_bytes())
    files["grab"].write_bytes((REAL / "grab33.toml").read_bytes())
    return files


def snapshot(folder: pathlib.Path) -> dict:
    """Every file under ``folder`` and its bytes."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def same_path_cases(f, tmp_path):
    """(argv, the option named in the message) of commands whose output is one of their inputs,
    spelled in other ways too: relative, through '..', through a symbolic link."""
    link = tmp_path / "link.csv"
    link.symlink_to(f["irma"])
    rel = os.path.relpath(f["robot"])
    dotted = f["robot"].parent / ".." / "in" / "robot.toml"
    return [
        (["import-log", "--format", "irma-log", f["irma"], "--robot", f["grab"], "--out", f["irma"]], "--out"),
        (["import-log", "--format", "irma-log", f["irma"], "--robot", f["grab"], "--out", link], "--out"),
        (["import-log", "--format", "irma-log", f["irma"], "--robot", f["grab"], "--out", f["grab"]], "--out"),
        (["import-log", "--format", "irma-log", f["irma"], "--robot", f["grab"], "--config", f["config"],
          "--out", f["config"]], "--out"),
        (["import-robot", "--format", "irma-json", f["config"], "--out", f["config"]], "--out"),
        (["simulate", "--robot", f["robot"], *SIM, "--out", rel], "--out"),
        (["simulate", "--robot", f["robot"], *SIM, "--out", tmp_path / "log.csv", "--truth", dotted], "--truth"),
        (["simulate", "--robot", f["robot"], *SIM, "--out", tmp_path / "log.csv", "--truth", tmp_path / "log.csv"],
         "--truth"),
    ]


@pytest.mark.parametrize("case", range(8))
def test_an_output_that_is_an_input_is_refused_and_the_input_kept(capsys, tmp_path, inputs, case):
    argv, option = same_path_cases(inputs, tmp_path)[case]
    before = snapshot(tmp_path)
    code, out, err = run(capsys, *argv)
    assert (code, out) == (2, ""), err
    last = err.strip().splitlines()[-1]
    assert last.startswith("cdpr: error: ") and option in last and "Traceback" not in err
    assert snapshot(tmp_path) == before  # nothing changed, nothing added


def test_simulate_with_a_bad_truth_path_writes_nothing(capsys, tmp_path, inputs):
    out = tmp_path / "log.csv"
    code, _, err = run(capsys, "simulate", "--robot", inputs["robot"], *SIM, "--out", out,
                       "--truth", tmp_path / "no-such-folder" / "truth.json")
    assert code == 2 and "no-such-folder" in err.strip().splitlines()[-1]
    assert not out.exists() and not list(tmp_path.glob(".tmp-*"))
    out.write_text("the old log\n")  # an existing log stays as it was
    code, _, err = run(capsys, "simulate", "--robot", inputs["robot"], *SIM, "--out", out,
                       "--truth", tmp_path)  # a folder: no file can be written there
    assert code == 2 and out.read_text() == "the old log\n"


def test_simulate_writes_both_files_or_neither_when_interrupted(capsys, tmp_path, inputs, monkeypatch):
    """Interrupted just before its renames (as a kill would), simulate leaves both old files."""
    out, truth = tmp_path / "log.csv", tmp_path / "truth.json"
    out.write_text("the old log\n")
    truth.write_text("the old truth\n")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main([str(a) for a in ("simulate", "--robot", inputs["robot"], *SIM, "--out", out, "--truth", truth)])
    capsys.readouterr()
    assert out.read_text() == "the old log\n" and truth.read_text() == "the old truth\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in", "log.csv", "truth.json"]  # no temporary left
    monkeypatch.undo()
    code, _, err = run(capsys, "simulate", "--robot", inputs["robot"], *SIM, "--out", out, "--truth", truth)
    assert code == 0, err
    assert out.read_text().startswith("# tension_unit: N\nk,") and truth.read_text().startswith("{")


@pytest.mark.parametrize("command", ["import-robot", "import-log"])
def test_imports_are_atomic(capsys, tmp_path, inputs, monkeypatch, command):
    target = tmp_path / ("robot.toml" if command == "import-robot" else "log.csv")
    target.write_text("the old file\n")
    argv = (["import-robot", "--format", "irma-json", inputs["config"]] if command == "import-robot" else
            ["import-log", "--format", "irma-log", inputs["irma"], "--robot", inputs["grab"]])

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main([str(a) for a in argv + ["--out", target]])
    assert target.read_text() == "the old file\n" and not list(tmp_path.glob(".tmp-*"))
    monkeypatch.undo()
    code, _, err = run(capsys, *argv, "--out", target)
    assert code == 0 and target.read_text() != "the old file\n", err

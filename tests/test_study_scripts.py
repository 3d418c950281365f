"""The study scripts of experiments/: where their outputs go, and how they treat a study folder in use.

Each script runs in a subprocess inside a copy of the repository (the scripts, cdprlib, the
robot and paper data; no results), so that a script that writes where it should not
writes into the copy, never into this checkout's data/results/.
"""

from __future__ import annotations

import fcntl
import pathlib
import shutil
import subprocess
import sys

import pytest

from cdprlib.studies import run_study
from cdprlib.studies.toy import toy_task, toy_tasks

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

import _provenance  # noqa: E402

TIMEOUT = 300


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """A copy of the repository without data/results/."""
    root = tmp_path_factory.mktemp("repo")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "deps.mk")
    for name in ("experiments", "cdprlib"):
        shutil.copytree(ROOT / name, root / name, ignore=ignore)
    for name in ("robots", "paper"):
        shutil.copytree(ROOT / "data" / name, root / "data" / name, ignore=ignore)
    return root


def run_script(sandbox, name, *args):
    proc = subprocess.run([sys.executable, str(sandbox / "experiments" / f"{name}.py"), *map(str, args)],
                          cwd=sandbox, capture_output=True, text=True, timeout=TIMEOUT)
    return proc.returncode, proc.stdout, proc.stderr


def files(folder):
    """{relative path: bytes} of every file below folder (the lock file aside)."""
    folder = pathlib.Path(folder)
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def other_study(folder):
    """A finished study of another identity in ``folder`` (the toy study)."""
    run_study(toy_task, toy_tasks(3, n=10), folder, serial=True, progress=False)
    return files(folder)


def test_results_dir_is_data_results_only_for_the_default_study_folder(tmp_path):
    default = _provenance.RESULTS / "convergence_basin"
    assert _provenance.results_dir(default, default) == _provenance.RESULTS
    assert _provenance.results_dir(str(default), default) == _provenance.RESULTS
    assert _provenance.results_dir("auto", "auto") == _provenance.RESULTS
    assert _provenance.results_dir(tmp_path / "scratch", default) == tmp_path / "scratch"
    assert _provenance.results_dir(tmp_path / "scratch", "auto") == tmp_path / "scratch"


BASIN_SMALL = ["--sizes", "0.1", "--reps", "1", "--lam", "12", "--serial", "--no-progress"]


def test_basin_with_out_writes_every_output_there_and_nothing_into_data_results(sandbox, tmp_path):
    out = tmp_path / "scratch" / "basin"
    code, _, err = run_script(sandbox, "convergence_basin_study", *BASIN_SMALL, "--out", out)
    assert code == 0, err
    assert files(sandbox / "data" / "results") == {}
    written = files(out)
    assert {"convergence_basin.csv", "convergence_basin.meta.json", "manifest.json", "tasks.jsonl"} <= set(written)
    assert written["convergence_basin.csv"].startswith(b"task_id,size,")
    # the same run again: up to date, from the meta file in the same folder
    code, stdout, _ = run_script(sandbox, "convergence_basin_study", *BASIN_SMALL, "--out", out)
    assert code == 0 and "up to date" in stdout and files(out) == written
    # other parameters in the same folder: the study is replaced (by the runner, under its lock)
    code, _, err = run_script(sandbox, "convergence_basin_study", "--sizes", "0.2", *BASIN_SMALL[2:],
                              "--out", out)
    assert code == 0, err
    assert b"s0.2_0" in files(out)["tasks.jsonl"] and b"s0.1_0" not in files(out)["tasks.jsonl"]


@pytest.mark.parametrize("script,args,stage", [
    ("convergence_basin_study", BASIN_SMALL, ""),
    ("pulley_orientation_study", ["--grid", "1", "--sweep-reps", "1", "--confirm-reps", "1", "--confirm-tasks", "1",
                                  "--maxfev", "2", "--serial", "--no-progress"], "spin"),
    ("identifiability_study", ["--serial", "--no-progress"], ""),
])
def test_a_study_folder_another_run_holds_is_refused_untouched_in_one_line(sandbox, tmp_path, script, args, stage):
    """A second run with other parameters on a folder in use: exit 2, one line, nothing deleted."""
    out = tmp_path / "study"
    folder = out / stage if stage else out
    before = other_study(folder)
    with open(folder / ".lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, _, err = run_script(sandbox, script, *args, "--out", out)
    assert code == 2, err
    assert err.count("\n") == 1 and "another process is running a study here" in err and "Traceback" not in err
    assert files(folder) == before
    assert files(sandbox / "data" / "results") == {}


def test_a_damaged_study_folder_is_refused_in_one_line(sandbox, tmp_path):
    out = tmp_path / "study"
    code, _, err = run_script(sandbox, "convergence_basin_study", *BASIN_SMALL, "--out", out)
    assert code == 0, err
    part = sorted((out / "parts").glob("part-*.jsonl"))[0]
    part.write_bytes(part.read_bytes()[:-3])
    code, _, err = run_script(sandbox, "convergence_basin_study", *BASIN_SMALL, "--out", out, "--force")
    assert code == 2 and err.count("\n") == 1 and "truncated" in err and "Traceback" not in err
    assert part.exists()

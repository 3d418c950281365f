"""cdprlib.studies: seeded tasks, identical results on any number of workers, resume, failures.

The Dask tests share one 2-worker LocalCluster (module fixture, reached by its scheduler
address); one test also lets run_study start its own. The task function is the toy Monte
Carlo of cdprlib.studies, importable by the workers.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import signal
import subprocess
import sys
import time
from collections import Counter

import numpy as np
import pandas as pd
import pytest

from cdprlib.studies import (
    StudyError,
    StudyLockedError,
    StudyMismatchError,
    THREAD_ENV,
    add_study_arguments,
    atomic_write_text,
    collect,
    failures,
    run_study,
    study_options,
    task_seed,
)
from cdprlib.studies.toy import main as toy_main
from cdprlib.studies.toy import toy_task, toy_tasks

RESULT_COLUMNS = ["lambda_max", "mean", "quartiles", "std"]


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", worker_dashboard_address=None,
                                  silence_logs=logging.WARNING, env=dict(THREAD_ENV)) as c:
        yield c


def parts(out_dir):
    return sorted((out_dir / "parts").glob("part-*.jsonl"))


# --- seeds ---------------------------------------------------------------------------------


def test_task_seed_depends_on_study_seed_and_task_id_only():
    # pinned: a change of the derivation would silently change every study's numbers
    assert task_seed(0, 0) == 0x876D91CBFDB9CD736CB3D055F1B8E995
    assert task_seed(0, 0) == task_seed(0, 0)
    seeds = {task_seed(0, 3), task_seed(0, "3"), task_seed(1, 3), task_seed(0, 4)}
    assert len(seeds) == 4
    assert all(0 <= s < 2**128 for s in seeds)
    with pytest.raises(ValueError):
        task_seed(-1, 0)


def test_a_task_alone_reproduces_its_row(tmp_path):
    tasks = toy_tasks(5, n=100)
    run_study(toy_task, tasks, tmp_path, seed=7, serial=True, progress=False)
    row = collect(tmp_path).set_index("task_id").loc[3]
    alone = toy_task(tasks[3], task_seed(7, 3))
    assert row["mean"] == alone["mean"] and row["lambda_max"] == alone["lambda_max"]
    assert row["quartiles"] == list(alone["quartiles"])


# --- serial and Dask give the same numbers -------------------------------------------------


@pytest.mark.parametrize("where", ["scheduler", "local cluster"])
def test_serial_and_two_workers_give_identical_results(tmp_path, cluster, where):
    tasks = toy_tasks(40, n=500)
    serial = run_study(toy_task, tasks, tmp_path / "serial", seed=3, serial=True, chunk=1,
                       progress=False)
    kwargs = {"scheduler": cluster.scheduler_address} if where == "scheduler" else {"workers": 2}
    dask = run_study(toy_task, tasks, tmp_path / "dask", seed=3, chunk=3, progress=False, **kwargs)
    assert serial.complete and dask.complete and dask.exit_status == 0
    assert len(parts(tmp_path / "serial")) == 40 and len(parts(tmp_path / "dask")) == 14
    a, b = collect(tmp_path / "serial"), collect(tmp_path / "dask")
    assert list(a["task_id"]) == list(range(40))
    assert list(a.columns) == ["task_id", "mu", "n", "sigma"] + RESULT_COLUMNS
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # the work was spread over both workers
    assert collect(tmp_path / "dask", meta=True)["pid"].nunique() == 2


# --- kill and resume -----------------------------------------------------------------------


def test_killed_study_resumes_without_losing_or_redoing_finished_tasks(tmp_path, cluster):
    out, log = tmp_path / "study", tmp_path / "calls"
    log.mkdir()
    n_tasks = 60
    cmd = [sys.executable, "-m", "cdprlib.studies", "--tasks", str(n_tasks), "--n", "200",
           "--sleep", "0.05", "--chunk", "3", "--serial", "--no-progress",
           "--out", str(out), "--log-dir", str(log)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 600  # a generous wait, not a timing: the machine may be loaded
        while not (out / "parts").is_dir() or len(parts(out)) < 4:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no parts written in time"
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL

    # every visible part is complete: three valid records of consecutive tasks
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in parts(out)}
    done_before = set()
    for p in parts(out):
        rows = [json.loads(line) for line in p.read_text().splitlines()]
        ids = [r["task_id"] for r in rows]
        assert len(rows) == 3 and ids == list(range(ids[0], ids[0] + 3)), p.name
        assert all(r["status"] == "ok" and set(r["result"]) == set(RESULT_COLUMNS) for r in rows)
        done_before.update(ids)
    assert 12 <= len(done_before) < n_tasks
    # a kill in the middle of a write leaves at most a hidden temporary file behind
    (out / "parts" / ".tmp-part-0001-99999.jsonl-1-deadbeef").write_text('{"task_id": 0, "sta')

    tasks = toy_tasks(n_tasks, n=200, sleep=0.05, log_dir=str(log))
    resumed = run_study(toy_task, tasks, out, scheduler=cluster.scheduler_address,
                        progress=False)
    assert resumed.n_skipped == len(done_before)
    assert resumed.n_computed == n_tasks - len(done_before)
    assert resumed.complete and resumed.exit_status == 0
    assert not list((out / "parts").glob(".tmp-*"))
    # the parts of the killed run are untouched, and their tasks were not run again
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in parts(out) if p.name in before} == before
    calls = Counter(f.name.split("-")[1] for f in log.iterdir())
    seeds = {tid: f"{task_seed(0, tid):032x}" for tid in range(n_tasks)}
    assert all(calls[seeds[tid]] == 1 for tid in done_before)
    assert all(calls[seeds[tid]] >= 1 for tid in range(n_tasks))
    manifest = json.loads((out / "manifest.json").read_text())
    assert [r["run"] for r in manifest["runs"]] == [1, 2]

    # the same numbers as an uninterrupted serial run
    reference = run_study(toy_task, toy_tasks(n_tasks, n=200), tmp_path / "reference",
                          serial=True, progress=False)
    assert reference.complete
    columns = ["task_id", "mu", "sigma", "n"] + RESULT_COLUMNS
    pd.testing.assert_frame_equal(collect(out)[columns], collect(tmp_path / "reference")[columns],
                                  check_exact=True)


# --- another study in the same directory ---------------------------------------------------


def _other_task(params, seed):
    return {"x": 1.0}


def test_a_different_study_in_the_same_directory_is_refused(tmp_path):
    tasks = toy_tasks(6, n=50)
    first = run_study(toy_task, tasks, tmp_path, seed=1, params={"noise": 1e-3}, serial=True,
                      progress=False)
    assert first.n_computed == 6
    snapshot = {p.name: p.read_bytes() for p in parts(tmp_path)}
    changed = [
        (dict(seed=2, params={"noise": 1e-3}), "seed: 1 on disk, 2 now"),
        (dict(seed=1, params={"noise": 1e-4}), "params"),
        (dict(seed=1, params=None), "params"),
    ]
    for kwargs, message in changed:
        with pytest.raises(StudyMismatchError, match=message):
            run_study(toy_task, tasks, tmp_path, serial=True, progress=False, **kwargs)
    with pytest.raises(StudyMismatchError, match="task list differs"):
        run_study(toy_task, toy_tasks(6, n=51), tmp_path, seed=1, params={"noise": 1e-3},
                  serial=True, progress=False)
    with pytest.raises(StudyMismatchError, match="task list differs"):
        run_study(toy_task, toy_tasks(7, n=50), tmp_path, seed=1, params={"noise": 1e-3},
                  serial=True, progress=False)
    with pytest.raises(StudyMismatchError, match="function"):
        run_study(_other_task, tasks, tmp_path, seed=1, params={"noise": 1e-3}, serial=True,
                  progress=False)
    assert {p.name: p.read_bytes() for p in parts(tmp_path)} == snapshot  # nothing was mixed in
    # the same study again: everything is already done
    again = run_study(toy_task, tasks, tmp_path, seed=1, params={"noise": 1e-3}, serial=True,
                      progress=False)
    assert (again.n_skipped, again.n_computed, again.complete) == (6, 0, True)


def test_a_directory_in_use_is_refused(tmp_path):
    tasks = toy_tasks(2, n=10)
    run_study(toy_task, tasks, tmp_path, serial=True, progress=False)
    with open(tmp_path / ".lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(StudyLockedError):
            run_study(toy_task, tasks, tmp_path, serial=True, progress=False)


def test_a_damaged_part_is_an_error_not_a_guess(tmp_path):
    run_study(toy_task, toy_tasks(4, n=10), tmp_path, serial=True, chunk=2, progress=False)
    p = parts(tmp_path)[0]
    p.write_bytes(p.read_bytes()[:-20])
    with pytest.raises(StudyError, match="part-0001-00000"):
        collect(tmp_path)
    with pytest.raises(StudyError, match="part-0001-00000"):
        run_study(toy_task, toy_tasks(4, n=10), tmp_path, serial=True, progress=False)


# --- failures --------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["serial", "scheduler"])
def test_a_failing_task_is_recorded_with_its_message(tmp_path, cluster, where):
    tasks = toy_tasks(10, n=50, fail=[4])
    kwargs = {"serial": True} if where == "serial" else {"scheduler": cluster.scheduler_address}
    result = run_study(toy_task, tasks, tmp_path, chunk=3, progress=False, **kwargs)
    assert (result.n_ok, result.n_failed, result.n_missing, result.exit_status) == (9, 1, 0, 1)
    assert result.failures == [{"task_id": 4, "error": "ValueError: toy task asked to fail (mu=0.04)"}]
    assert "1 failed" in result.summary() and "toy task asked to fail" in result.summary()
    df = collect(tmp_path)
    assert 4 not in set(df["task_id"]) and len(df) == 9
    assert (df.attrs["n_failed"], df.attrs["n_missing"]) == (1, 0)
    failed = failures(tmp_path)
    assert list(failed["task_id"]) == [4]
    assert "Traceback" in failed["traceback"][0] and "toy_task" in failed["traceback"][0]
    # a failed task counts as done when resuming, unless asked to retry it
    assert run_study(toy_task, tasks, tmp_path, progress=False, **kwargs).n_computed == 0
    retried = run_study(toy_task, tasks, tmp_path, retry_failed=True, progress=False, **kwargs)
    assert (retried.n_computed, retried.n_failed) == (1, 1)


def _flaky_task(params, seed):
    if params.get("bad"):
        return {"x": object()}  # not JSON-serialisable
    if params.get("not_a_dict"):
        return [1.0]
    return {"x": np.float32(0.5), "v": np.arange(3), "nan": float("nan")}


def test_results_must_be_json_values(tmp_path):
    tasks = [{"bad": True}, {"not_a_dict": True}, {}]
    result = run_study(_flaky_task, tasks, tmp_path, serial=True, progress=False)
    assert [f["task_id"] for f in result.failures] == [0, 1]
    assert "not JSON-serialisable" in result.failures[0]["error"]
    assert "not a dict" in result.failures[1]["error"]
    row = collect(tmp_path).iloc[0]
    assert row["x"] == 0.5 and row["v"] == [0, 1, 2] and np.isnan(row["nan"])


# --- tasks, files, command line --------------------------------------------------------------


def test_task_ids(tmp_path):
    tasks = [{"task_id": name, "mu": mu} for name, mu in [("b", 1.0), ("a", 2.0)]]
    run_study(toy_task, tasks, tmp_path / "named", serial=True, progress=False)
    df = collect(tmp_path / "named")
    assert list(df["task_id"]) == ["a", "b"] and list(df["mu"]) == [2.0, 1.0]
    with pytest.raises(ValueError, match="duplicate"):
        run_study(toy_task, [{"task_id": 1}, {"task_id": 1}], tmp_path / "x", serial=True)
    with pytest.raises(TypeError, match="all ints or all strs"):
        run_study(toy_task, [{"task_id": "a"}, {}], tmp_path / "x", serial=True)
    with pytest.raises(TypeError, match="JSON"):
        run_study(toy_task, [{"f": object()}], tmp_path / "x", serial=True)


def test_atomic_write_leaves_no_temporary_file_on_error(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "old\n")
    with pytest.raises(TypeError):
        atomic_write_text(tmp_path / "a.txt", None)
    assert (tmp_path / "a.txt").read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_study_arguments():
    parser = argparse.ArgumentParser()
    add_study_arguments(parser)
    args = parser.parse_args(["--workers", "2", "--out", "d", "--no-progress", "--chunk", "50"])
    opts = study_options(args)
    assert opts == {"out_dir": opts["out_dir"], "workers": 2, "scheduler": None, "serial": False,
                    "chunk": 50, "retry_failed": False, "progress": False}
    assert str(opts["out_dir"]) == "d"
    assert study_options(parser.parse_args(["--serial", "--out", "d"]))["serial"] is True
    for bad in (["--serial", "--workers", "2", "--out", "d"], ["--workers", "0", "--out", "d"], []):
        with pytest.raises(SystemExit):
            parser.parse_args(bad)


def test_demo_exit_status_counts_failed_tasks(tmp_path, capsys):
    status = toy_main(["--tasks", "8", "--n", "20", "--fail", "2", "5", "--serial",
                         "--no-progress", "--out", str(tmp_path)])
    assert status == 2
    assert "6/8 tasks ok" in capsys.readouterr().err


def test_a_chunk_lost_with_its_worker_is_reported_not_recorded(tmp_path):
    """A worker that dies takes its running chunk along: reported, left for the next run."""
    import dask

    tasks = toy_tasks(8, n=20)
    tasks[5]["crash"] = True
    # the scheduler (in this process) gives up on a task at the first worker death
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        result = run_study(toy_task, tasks, tmp_path, workers=1, chunk=2, progress=False)
    # the scheduler also blames the chunk queued on the same worker (it holds up to
    # worker-saturation x threads tasks), so chunk [6, 7] may be lost along with [4, 5]
    lost = sorted(t for chunk in result.lost for t in chunk["task_ids"])
    assert {4, 5} <= set(lost) and all("KilledWorker" in c["error"] for c in result.lost)
    assert (result.n_failed, result.n_missing, result.exit_status) == (0, len(lost), len(lost))
    assert result.n_ok == 8 - len(lost) and f"{len(lost)} not done" in result.summary()
    assert list(collect(tmp_path)["task_id"]) == [t for t in range(8) if t not in lost]
    assert failures(tmp_path).empty


# --- a fresh directory, asked of the runner under the lock ---------------------------------


def _snapshot(out_dir):
    return {str(p.relative_to(out_dir)): p.read_bytes() for p in sorted(out_dir.rglob("*")) if p.is_file()
            and p.name != ".lock"}


def test_replace_clears_another_study_under_the_lock_and_only_the_runners_files(tmp_path):
    tasks = toy_tasks(4, n=20)
    run_study(toy_task, tasks, tmp_path, seed=1, params={"v": 1}, serial=True, chunk=1, progress=False)
    (tmp_path / "notes.txt").write_text("mine\n")
    (tmp_path / "parts" / "README").write_text("not a part\n")
    with pytest.raises(StudyMismatchError):  # without replace: refused, as before
        run_study(toy_task, tasks, tmp_path, seed=1, params={"v": 2}, serial=True, progress=False)
    res = run_study(toy_task, tasks, tmp_path, seed=1, params={"v": 2}, serial=True, chunk=2, progress=False,
                    replace=True)
    assert (res.n_skipped, res.n_computed, res.complete) == (0, 4, True)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["identity"]["params"] == {"v": 2} and [r["run"] for r in manifest["runs"]] == [1]
    assert [p.name for p in parts(tmp_path)] == ["part-0001-00000.jsonl", "part-0001-00001.jsonl"]
    assert (tmp_path / "notes.txt").read_text() == "mine\n"  # not the runner's: kept
    assert (tmp_path / "parts" / "README").read_text() == "not a part\n"


def test_replace_resumes_the_same_study(tmp_path):
    tasks = toy_tasks(4, n=20)
    run_study(toy_task, tasks, tmp_path, seed=1, serial=True, progress=False)
    again = run_study(toy_task, tasks, tmp_path, seed=1, serial=True, progress=False, replace=True)
    assert (again.n_skipped, again.n_computed) == (4, 0)


def test_replace_clears_a_damaged_directory_but_not_a_damaged_part_of_this_study(tmp_path):
    tasks = toy_tasks(4, n=20)
    run_study(toy_task, tasks, tmp_path / "a", serial=True, chunk=2, progress=False)
    (tmp_path / "a" / "manifest.json").write_text("{not json")
    assert run_study(toy_task, tasks, tmp_path / "a", serial=True, progress=False, replace=True).n_computed == 4
    (tmp_path / "a" / "manifest.json").unlink()  # parts without a manifest
    assert run_study(toy_task, tasks, tmp_path / "a", serial=True, progress=False, replace=True).n_computed == 4
    p = parts(tmp_path / "a")[0]
    p.write_bytes(p.read_bytes()[:-5])  # this study's own part, damaged: an error, not a reason to delete
    with pytest.raises(StudyError, match="truncated"):
        run_study(toy_task, tasks, tmp_path / "a", serial=True, progress=False, replace=True)
    assert p.exists()


def test_replace_never_touches_a_directory_another_run_holds(tmp_path):
    tasks = toy_tasks(4, n=20)
    run_study(toy_task, tasks, tmp_path, seed=1, params={"v": 1}, serial=True, progress=False)
    before = _snapshot(tmp_path)
    with open(tmp_path / ".lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(StudyLockedError, match="another process"):
            run_study(toy_task, tasks, tmp_path, seed=1, params={"v": 2}, serial=True, progress=False,
                      replace=True)
    assert _snapshot(tmp_path) == before


def test_a_manifest_that_is_not_one_is_a_study_error(tmp_path):
    tasks = toy_tasks(2, n=10)
    run_study(toy_task, tasks, tmp_path, serial=True, progress=False)
    (tmp_path / "manifest.json").write_text("[1, 2]\n")
    with pytest.raises(StudyError, match="not a study manifest"):
        run_study(toy_task, tasks, tmp_path, serial=True, progress=False)
    assert run_study(toy_task, tasks, tmp_path, serial=True, progress=False, replace=True).n_computed == 2

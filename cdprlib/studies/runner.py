"""Scale-out of Monte Carlo and design studies: seeded tasks, atomic parts, resume, Dask.

A *study* is a list of independent tasks, each a JSON-serialisable dict of parameters,
and one task function ``fn(params, seed) -> dict`` applied to each of them. This module
runs a study serially or on Dask distributed (a local cluster, or an existing one), and
writes its results to a directory so that a killed study can be resumed::

    from cdprlib.studies import run_study, collect

    tasks = [{"noise": s, "rep": r} for s in (1e-4, 1e-3) for r in range(1000)]
    result = run_study(simulate, tasks, "data/results/noise_study", workers=2)
    df = collect("data/results/noise_study")        # one row per finished task

Seeds
-----
Each task gets its own seed, derived from the study seed and the task's id only:

    seed(task) = SeedSequence(entropy=study_seed, spawn_key=H(task_id)).generate_state(4)

with ``H`` the SHA-256 of the JSON text of the task id, read as eight 32-bit words, and the
four generated words read as one 128-bit integer (:func:`task_seed`). It never depends on
the worker, the order in which tasks run or how they are chunked, so a study gives the same
numbers, bit for bit, serially and on any number of workers, provided the task function
depends on nothing but its parameters and its seed (``np.random.default_rng(seed)``; the
seed is a non-negative Python ``int``). The task function is
also run with the BLAS/OpenMP thread pools limited to one thread (threadpoolctl), in the
driver as on the workers: a multi-threaded BLAS may sum in a different order, and two
single-threaded worker processes on two cores should not each start two BLAS threads.

Directory layout and atomicity
------------------------------
::

    out_dir/manifest.json     what the study is (identity) and one entry per run
    out_dir/tasks.jsonl       the task list: one {"task_id", "params"} object a line
    out_dir/parts/part-RRRR-KKKKK.jsonl   results of one chunk of tasks (run R, chunk K)
    out_dir/.lock             held (flock) by the running driver

Every file is written *atomically*: to a hidden temporary file ``.tmp-*`` in the same
directory, flushed and ``fsync``-ed, then renamed over its final name with ``os.replace``
(atomic on POSIX within one file system), and the directory is ``fsync``-ed. A reader
therefore sees either a complete part or none; the temporary files of a killed run are
ignored, and removed by the next run. Only the driver writes files: workers compute a
chunk and return its rows, and the driver writes one part per chunk as the chunks finish
(``as_completed``). Killing the driver or a worker loses at most the chunks that were
running (a local cluster's worker processes end with their driver).

A part holds one JSON object per task: ``{"task_id", "status": "ok", "result": {...},
"elapsed_s", "host", "pid"}``, or ``"status": "failed"`` with ``"error"`` (the exception's
one-line message) and ``"traceback"`` in place of ``"result"``. Floats are written with
Python's shortest round-trip ``repr``, so reading a part gives back the very floats the task
returned (NaN and infinities included, as ``NaN``/``Infinity``).

Resume
------
On start, :func:`run_study` reads the manifest. If there is none, it writes the task list
and then the manifest (the manifest last: its presence means the task list is complete).
If there is one, the study's *identity* — the task function's qualified name, the study
seed, the task list's SHA-256 and the study parameters ``params`` — must be the one on
disk, or :class:`StudyMismatchError` is raised: results of two different studies are
never mixed in one directory. The parts on disk are then read, and every task with a
record (``ok``, or ``failed`` unless ``retry_failed``) is skipped; the remaining tasks are
chunked afresh (chunk boundaries need not match the earlier run's, since seeds do not
depend on them). A change of the code version between runs (cdprlib version, git
revision) is allowed but warned about and recorded in the manifest's ``runs``.

Failures
--------
An exception raised by the task function is caught on the worker and recorded in the
part as a failed task with its message and traceback; it does not stop the study. A
chunk that is lost as a whole (a worker killed too often, an unpicklable function) is
reported in :class:`StudyResult` but not recorded, so that the next run computes it.
:attr:`StudyResult.exit_status` is the number of tasks without a successful result
(capped at 125) and :meth:`StudyResult.summary` says which.

Dask
----
Unless ``serial``, tasks run on ``distributed``: an existing scheduler when ``scheduler``
is given (``Client(address)``; cdprlib and the task function's module must be importable
on its workers), else a ``LocalCluster(n_workers=workers, threads_per_worker=1,
processes=True)`` started for the study and closed after it, with ``OMP_NUM_THREADS=1``
and friends in the workers' environment. A local cluster starts its workers with the
``spawn`` method, which re-imports the calling script: a script must guard its entry
point with ``if __name__ == "__main__":``. Task functions should be top-level functions
of an importable module (functions of a ``__main__`` script are shipped by value by
cloudpickle, which also works).

The study directory (its files, the lock, the scan of the parts) is
:mod:`cdprlib.studies.store`; the seeds, the chunks and where they run (this process or
Dask) are :mod:`cdprlib.studies.execution`; this module puts them together.

Experiment scripts add the standard options with :func:`add_study_arguments` and pass
``**study_options(args)`` to :func:`run_study`; ``python -m cdprlib.studies`` runs a toy
study with those options, as an example (:mod:`cdprlib.studies.toy`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .execution import (
    MAX_CHUNK,
    THREAD_ENV,
    auto_chunk,
    available_cpus,
    check_seed,
    one_line,
    run_chunk,
    run_on_dask,
    task_seed,
)
from ..progress import progress_bar
from .files import code_version
from .store import (
    FORMAT,
    LOCK,
    MANIFEST,
    PARTS,
    TASKS,
    StudyError,
    StudyLockedError,
    StudyMismatchError,
    TaskId,
    locked,
    normalise_tasks,
    open_study,
    part_paths,
    read_tasks,
    scan_parts,
    study_identity,
    utc_now,
    write_manifest,
    write_part,
)

__all__ = [
    "FORMAT", "MANIFEST", "TASKS", "PARTS", "LOCK", "MAX_CHUNK", "THREAD_ENV",
    "StudyError", "StudyMismatchError", "StudyLockedError", "StudyCodeChangedWarning", "StudyResult",
    "task_seed", "run_study", "collect", "failures", "positive_int", "add_study_arguments", "study_options",
]


class StudyCodeChangedWarning(UserWarning):
    """A study is resumed with another code version than the one that started it."""


# --- running a study -----------------------------------------------------------------------


@dataclasses.dataclass
class StudyResult:
    """What one call of :func:`run_study` did, and the state of the study after it.

    ``n_skipped`` tasks had a record at the start and were not run; ``n_computed`` were
    run and recorded now. ``failures`` lists ``{"task_id", "error"}`` of every task whose
    record is ``failed`` (from this run or an earlier one); ``lost`` lists
    ``{"task_ids", "error"}`` of chunks lost as a whole in this run (not recorded: the
    next run computes them). ``n_missing`` counts tasks with no record at all.
    """

    out_dir: Path
    n_tasks: int
    n_skipped: int
    n_computed: int
    n_ok: int
    failures: list[dict]
    lost: list[dict]
    n_missing: int
    elapsed_s: float
    mode: str

    @property
    def n_failed(self) -> int:
        """Number of tasks whose record is a failure."""
        return len(self.failures)

    @property
    def complete(self) -> bool:
        """Every task has a successful result."""
        return self.n_ok == self.n_tasks

    @property
    def exit_status(self) -> int:
        """Process exit status: the number of tasks without a successful result, capped at 125."""
        return min(self.n_tasks - self.n_ok, 125)

    def summary(self) -> str:
        """One paragraph for a log: tasks ok, run now, skipped, failed (with their errors), lost chunks."""
        text = (f"{self.out_dir}: {self.n_ok}/{self.n_tasks} tasks ok "
                f"({self.n_computed} run now, {self.n_skipped} already done; {self.mode}, "
                f"{self.elapsed_s:.1f} s)")
        if self.failures:
            shown = "; ".join(f"{f['task_id']!r}: {f['error']}" for f in self.failures[:5])
            more = f" (and {self.n_failed - 5} more)" if self.n_failed > 5 else ""
            text += f"\n  {self.n_failed} failed: {shown}{more}"
        if self.n_missing:
            text += f"\n  {self.n_missing} not done"
            if self.lost:
                errors = dict.fromkeys(_shorten(l["error"]) for l in self.lost)  # unique, ordered
                text += f"; {len(self.lost)} chunks lost: " + "; ".join(list(errors)[:3])
            text += " (run again to compute them)"
        return text


def _shorten(text: str, limit: int = 160) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def run_study(
    fn: Callable[[Mapping, int], Mapping],
    tasks: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike,
    *,
    params: Any = None,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    serial: bool = False,
    chunk: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    desc: str | None = None,
    replace: bool = False,
) -> StudyResult:
    """Run ``fn(params, seed)`` over ``tasks``, writing results to ``out_dir``; resumable.

    Parameters
    ----------
    fn
        The task function, ``fn(params, seed) -> dict`` of JSON-serialisable values
        (numbers, strings, lists, numpy scalars and arrays). A top-level function of an
        importable module, so that workers can unpickle it. ``seed`` is the task's seed
        (:func:`task_seed`); ``fn`` must draw all its randomness from it.
    tasks
        The tasks: a sequence of JSON-serialisable dicts. A task's id is its
        ``"task_id"`` entry (int or str, unique) if it has one, else its index in the
        sequence (then the order of the list is part of the study).
    out_dir
        The study directory (created if needed); see the module docstring for its layout.
    params
        Study-level parameters (JSON-serialisable, e.g. the script's options): recorded
        in the manifest and part of the study's identity.
    seed
        The study seed, a non-negative int; task seeds derive from it and the task ids.
    workers, scheduler, serial
        Where tasks run (give at most one): in this process if ``serial``; on the Dask
        scheduler at address ``scheduler``; else on a new ``LocalCluster`` of ``workers``
        processes (default: the number of CPUs this process may use). The results do
        not depend on the choice.
    chunk
        Tasks per chunk (one Dask task and one part file each); default about eight
        chunks per worker, at most :data:`MAX_CHUNK` tasks each.
    retry_failed
        Run again the tasks recorded as failed (by default they count as done).
    progress, desc
        A tqdm progress bar on stderr, and its label.
    replace
        When ``out_dir`` holds another study (a mismatch) or a damaged one (an unreadable
        manifest, parts without a manifest), clear it and start afresh, instead of raising.
        This is done under the lock, so a directory that another run holds is never
        touched (:class:`StudyLockedError`), and only the runner's own files go (the
        manifest, the task list, the parts and temporary files); a damaged part of *this*
        study is still an error.

    Returns
    -------
    StudyResult
        Counts, failures and lost chunks; ``exit_status`` for a script's ``sys.exit``.

    Raises
    ------
    StudyMismatchError
        ``out_dir`` holds a study with another function, seed, task list or ``params``.
    StudyLockedError
        Another process is running a study in ``out_dir``.
    StudyError
        A damaged study directory.
    """
    t_start = time.perf_counter()
    check_seed(seed)
    _check_where(workers, scheduler, serial, chunk)
    task_list = normalise_tasks(tasks)
    identity = study_identity(fn, task_list, seed, params)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # to hold the lock file: nothing else before the lock

    with locked(out_dir):
        manifest, records = open_study(out_dir, identity, task_list, replace=replace)
        todo = [(tid, p, task_seed(seed, tid)) for tid, p in task_list
                if not _finished(records.get(tid), retry_failed)]
        n_skipped = len(task_list) - len(todo)
        mode, n_workers = _where(workers, scheduler, serial)
        run_entry = _start_run(out_dir, manifest, mode, n_skipped, len(todo))

        # An existing cluster's size is not known before connecting: assume a large one.
        size = int(chunk) if chunk is not None else auto_chunk(len(todo), n_workers or 16)
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]

        bar = progress_bar(progress, desc or out_dir.name, "task", total=len(task_list), initial=n_skipped,
                           notebook=True)
        run = _Run(out_dir, run_entry["run"], records, chunks, bar)
        try:
            if not chunks:
                pass
            elif serial:
                for k, items in enumerate(chunks):
                    run.record(k, run_chunk(fn, items))
            else:
                run_on_dask(fn, chunks, n_workers, scheduler, run.record, run.lose)
        finally:
            bar.close()
            run_entry.update(finished=utc_now(), computed=run.n_computed,
                             lost=sum(len(l["task_ids"]) for l in run.lost))
            with contextlib.suppress(OSError):
                write_manifest(out_dir, manifest)

    return _result(out_dir, task_list, records, n_skipped, run, time.perf_counter() - t_start, mode)


def _check_where(workers, scheduler, serial, chunk) -> None:
    """The options of run_study that say where and in what chunks the tasks run."""
    if sum([bool(serial), scheduler is not None, workers is not None]) > 1:
        raise ValueError("give at most one of serial=True, scheduler= and workers=")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) < 1):
        raise ValueError(f"chunk must be a positive int, got {chunk!r}")


def _where(workers, scheduler, serial) -> tuple[str, int | None]:
    """(mode, number of workers): the run's description, and None for an existing cluster."""
    if serial:
        return "serial", 1
    if scheduler:
        return f"scheduler {scheduler}", None
    n_workers = int(workers) if workers is not None else available_cpus()
    return f"local cluster of {n_workers} workers", n_workers


def _finished(record: dict | None, retry_failed: bool) -> bool:
    """Whether a task with this record (None: none) is done: ok, or failed and not retried."""
    return record is not None and (record["status"] == "ok" or not retry_failed)


def _start_run(out_dir: Path, manifest: dict, mode: str, n_skipped: int, n_todo: int) -> dict:
    """Append this run's entry to the manifest and write it; warn when the code changed."""
    code = code_version()
    previous = [r.get("code") for r in manifest["runs"]]
    if previous and previous[-1] != code:
        # stacklevel 3: the caller of run_study
        warnings.warn(f"{out_dir}: resuming a study started with code {previous[-1]} "
                      f"under code {code}", StudyCodeChangedWarning, stacklevel=3)
    run_entry = {"run": len(manifest["runs"]) + 1, "started": utc_now(), "code": code, "mode": mode,
                 "skipped": n_skipped, "to_run": n_todo}
    manifest["runs"].append(run_entry)
    write_manifest(out_dir, manifest)
    return run_entry


class _Run:
    """The driver's side of one run: a part written as each chunk comes back, and the counts.

    ``records`` (the record of each task, from the parts) is updated in place; ``bar`` is
    the progress bar.
    """

    def __init__(self, out_dir: Path, run_no: int, records: dict, chunks: list[list], bar) -> None:
        self.out_dir, self.run_no, self.records, self.chunks, self.bar = out_dir, run_no, records, chunks, bar
        self.lost: list[dict] = []
        self.n_computed = 0
        self.n_bad = sum(r["status"] != "ok" for r in records.values())

    def record(self, k: int, rows: list[dict]) -> None:
        """Write the rows of chunk ``k`` as a part, and count them."""
        write_part(self.out_dir, self.run_no, k, rows)
        self.n_computed += len(rows)
        for row in rows:
            prev = self.records.get(row["task_id"])
            self.n_bad += (row["status"] != "ok") - (prev is not None and prev["status"] != "ok")
            self.records[row["task_id"]] = row
        self.bar.update(len(rows))
        if self.n_bad:
            self.bar.set_postfix(failed=self.n_bad, refresh=False)

    def lose(self, k: int, exc: BaseException) -> None:
        """Chunk ``k`` was lost as a whole (not recorded: the next run computes it)."""
        self.lost.append({"task_ids": [t[0] for t in self.chunks[k]], "error": one_line(exc)})


def _result(out_dir: Path, task_list: list, records: dict, n_skipped: int, run: _Run, elapsed_s: float,
            mode: str) -> StudyResult:
    """The StudyResult of a run: the counts of ``run`` and the state of ``records``."""
    failed = [{"task_id": tid, "error": records[tid]["error"]}
              for tid, _ in task_list if tid in records and records[tid]["status"] != "ok"]
    n_ok = sum(1 for tid, _ in task_list if tid in records and records[tid]["status"] == "ok")
    return StudyResult(
        out_dir=out_dir, n_tasks=len(task_list), n_skipped=n_skipped, n_computed=run.n_computed,
        n_ok=n_ok, failures=failed, lost=run.lost,
        n_missing=sum(1 for tid, _ in task_list if tid not in records),
        elapsed_s=elapsed_s, mode=mode)


# --- reading results -----------------------------------------------------------------------


def _sort_key(tid: TaskId):
    return (isinstance(tid, str), tid)


def collect(out_dir: str | os.PathLike, *, params: bool = True, meta: bool = False):
    """The successful results of a study as a ``pandas.DataFrame``, sorted by task id.

    Columns: ``task_id``; the task's parameters (if ``params``; sorted by name); the
    result's entries (sorted by name; a result entry named like a parameter or
    ``task_id`` becomes ``result.NAME``); with ``meta`` also ``elapsed_s``, ``host``,
    ``pid`` and ``part`` (the file the row came from). Lists stay Python lists (object
    columns). ``df.attrs`` holds ``n_tasks``, ``n_failed`` and ``n_missing``. Failed tasks
    are in :func:`failures`. Can be called while a study is running (it sees the parts
    written so far).
    """
    import pandas as pd  # lazy: a heavy import (~0.5 s) that only the readers of results need

    out_dir = Path(out_dir)
    if not (out_dir / MANIFEST).exists():
        raise StudyError(f"{out_dir}: no {MANIFEST}; not a study directory")
    tasks = {row["task_id"]: row["params"] for row in read_tasks(out_dir)}
    records = scan_parts(out_dir, known=set(tasks))
    if meta:  # which part each record came from: scan again, cheaply, keeping names
        origin = {}
        for path in part_paths(out_dir):
            for line in path.read_text(encoding="utf-8").splitlines():
                row = json.loads(line)
                if records.get(row["task_id"]) == row:
                    origin.setdefault(row["task_id"], path.name)
    rows = []
    for tid in sorted((t for t, r in records.items() if r["status"] == "ok"), key=_sort_key):
        rec = records[tid]
        row = {"task_id": tid}
        if params:
            row.update((k, v) for k, v in tasks[tid].items() if k != "task_id")
        for k, v in rec["result"].items():
            row[f"result.{k}" if k in row else k] = v
        if meta:
            row.update(elapsed_s=rec.get("elapsed_s"), host=rec.get("host"), pid=rec.get("pid"),
                       part=origin.get(tid))
        rows.append(row)
    df = pd.DataFrame.from_records(rows) if rows else pd.DataFrame({"task_id": []})
    df.attrs.update(n_tasks=len(tasks),
                    n_failed=sum(r["status"] != "ok" for r in records.values()),
                    n_missing=len(tasks) - len(records))
    return df


def failures(out_dir: str | os.PathLike):
    """The failed tasks of a study: a DataFrame of ``task_id``, ``error``, ``traceback``."""
    import pandas as pd  # lazy: a heavy import (~0.5 s) that only the readers of results need

    out_dir = Path(out_dir)
    tasks = [row["task_id"] for row in read_tasks(out_dir)]
    records = scan_parts(out_dir, known=set(tasks))
    rows = [{"task_id": t, "error": records[t]["error"], "traceback": records[t].get("traceback")}
            for t in sorted(tasks, key=_sort_key) if t in records and records[t]["status"] != "ok"]
    return pd.DataFrame(rows, columns=["task_id", "error", "traceback"])


# --- command-line options for experiment scripts -------------------------------------------


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def add_study_arguments(parser: argparse.ArgumentParser, *, default_out: str | os.PathLike | None = None):
    """Add the options of :func:`run_study` to an experiment script's parser.

    ``--workers N`` (local Dask cluster of N processes; default: all CPUs),
    ``--scheduler ADDRESS`` (existing Dask scheduler) and ``--serial`` (in-process)
    exclude one another; ``--out DIR`` (required unless ``default_out``), ``--chunk N``,
    ``--retry-failed``, ``--no-progress``. Pass ``**study_options(args)`` to run_study.
    Returns the argument group.
    """
    group = parser.add_argument_group("study execution")
    where = group.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help="run on a local Dask cluster of N worker processes (default: one per CPU)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://host:8786")
    where.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    group.add_argument("--out", type=Path, metavar="DIR", default=default_out,
                       required=default_out is None,
                       help="study directory (results, manifest; resumed if it exists)"
                            + (f"; default {default_out}" if default_out is not None else ""))
    group.add_argument("--chunk", type=positive_int, metavar="N",
                       help=f"tasks per part file (default: about 8 per worker, at most {MAX_CHUNK})")
    group.add_argument("--retry-failed", action="store_true",
                       help="run again the tasks recorded as failed")
    group.add_argument("--no-progress", dest="progress", action="store_false",
                       help="no progress bar")
    return group


def study_options(args: argparse.Namespace) -> dict:
    """The :func:`run_study` keyword arguments from options added by add_study_arguments."""
    return {"out_dir": args.out, "workers": args.workers, "scheduler": args.scheduler,
            "serial": args.serial, "chunk": args.chunk, "retry_failed": args.retry_failed,
            "progress": args.progress}

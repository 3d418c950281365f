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

Experiment scripts add the standard options with :func:`add_study_arguments` and pass
``**study_options(args)`` to :func:`run_study`; ``python -m cdprlib.studies`` runs a toy
study with those options, as an example (:mod:`cdprlib.studies.toy`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import hashlib
import json
import math
import os
import socket
import sys
import time
import traceback
import uuid
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .files import TMP_PREFIX, atomic_write_text, code_version

__all__ = [
    "FORMAT", "MANIFEST", "TASKS", "PARTS", "LOCK", "MAX_CHUNK", "THREAD_ENV",
    "StudyError", "StudyMismatchError", "StudyLockedError", "StudyCodeChangedWarning", "StudyResult",
    "task_seed", "run_study", "collect", "failures", "positive_int", "add_study_arguments", "study_options",
]

FORMAT = "cdprlib-study/1"
MANIFEST = "manifest.json"
TASKS = "tasks.jsonl"
PARTS = "parts"
LOCK = ".lock"
#: Largest chunk chosen automatically (tasks per part file).
MAX_CHUNK = 200
#: Environment of local-cluster workers: one thread for every numeric library.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}

TaskId = int | str


class StudyError(RuntimeError):
    """A study directory that cannot be used as it is (damaged, locked, or another study)."""


class StudyMismatchError(StudyError):
    """The directory holds results of a study with another identity."""


class StudyLockedError(StudyError):
    """Another process is running a study in the directory."""


class StudyCodeChangedWarning(UserWarning):
    """A study is resumed with another code version than the one that started it."""


# --- JSON and atomic files ----------------------------------------------------------------


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable: {obj!r}")


def _dumps(obj: Any) -> str:
    """Canonical one-line JSON (sorted keys, no spaces); numpy scalars and arrays allowed."""
    return json.dumps(obj, default=_json_default, sort_keys=True, separators=(",", ":"),
                      allow_nan=True)


def _jsonl(objects) -> str:
    return "".join(_dumps(o) + "\n" for o in objects)


# --- tasks and seeds -----------------------------------------------------------------------


def task_seed(study_seed: int, task_id: TaskId) -> int:
    """The seed of one task: a 128-bit non-negative int from (study seed, task id) only.

    ``SeedSequence(entropy=study_seed, spawn_key=H)`` with ``H`` the SHA-256 of
    ``json.dumps(task_id)`` as eight little-endian 32-bit words (so the id ``3`` and the id
    ``"3"`` get different seeds); four words of its state, read little-endian, make the
    seed. Use it as ``np.random.default_rng(seed)`` (the legacy ``np.random.seed`` takes
    32-bit seeds only). Reproduce one task alone with ``fn(params, task_seed(seed, id))``.
    """
    _check_seed(study_seed)
    digest = hashlib.sha256(json.dumps(task_id).encode("utf-8")).digest()
    key = tuple(int(w) for w in np.frombuffer(digest, dtype="<u4"))
    state = np.random.SeedSequence(entropy=study_seed, spawn_key=key).generate_state(4, np.uint32)
    return int.from_bytes(state.astype("<u4").tobytes(), "little")


def _check_seed(seed: Any) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"the study seed must be a non-negative int, got {seed!r}")


def _normalise_tasks(tasks: Sequence[Mapping[str, Any]]) -> list[tuple[TaskId, Mapping]]:
    """[(task_id, params)]: ``params["task_id"]`` where given, else the index in ``tasks``."""
    if isinstance(tasks, Mapping) or isinstance(tasks, (str, bytes)):
        raise TypeError("tasks must be a sequence of parameter dicts")
    out = []
    for index, params in enumerate(tasks):
        if not isinstance(params, Mapping):
            raise TypeError(f"task {index}: parameters must be a dict, got {type(params).__name__}")
        tid = params.get("task_id", index)
        if isinstance(tid, np.integer):
            tid = int(tid)
        if isinstance(tid, bool) or not isinstance(tid, (int, str)):
            raise TypeError(f"task {index}: task_id must be an int or a str, got {tid!r}")
        try:
            _dumps(params)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"task {tid!r}: parameters are not JSON-serialisable: {exc}") from None
        out.append((tid, params))
    kinds = {type(tid) for tid, _ in out}
    if len(kinds) > 1:
        raise TypeError("task ids must be all ints or all strs, not a mixture")
    seen: set = set()
    for tid, _ in out:
        if tid in seen:
            raise ValueError(f"duplicate task_id {tid!r}")
        seen.add(tid)
    return out


def _task_lines(tasks: list[tuple[TaskId, Mapping]]) -> str:
    return _jsonl({"task_id": tid, "params": params} for tid, params in tasks)


def _function_name(fn: Callable) -> str:
    module = getattr(fn, "__module__", None) or "?"
    name = getattr(fn, "__qualname__", None) or getattr(fn, "__name__", None) or repr(fn)
    return f"{module}:{name}"


# --- the work of one chunk (runs on a worker, or in the driver when serial) ----------------


@contextlib.contextmanager
def _single_threaded():
    """Limit BLAS/OpenMP pools of this process to one thread (threadpoolctl), then restore."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a declared dependency; the env vars still apply
        yield
        return
    with threadpool_limits(limits=1):
        yield


def _one_line(exc: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(exc), exc)).strip()


def _run_chunk(fn: Callable, items: list[tuple[TaskId, Mapping, int]]) -> list[dict]:
    """Run ``fn(params, seed)`` for each (task_id, params, seed); one row per task.

    An exception of a task (an ``Exception``, not ``KeyboardInterrupt``/``SystemExit``)
    becomes a ``failed`` row. Results are normalised through JSON here, on the worker, so
    that the driver receives and writes plain values and a non-serialisable result is a
    failure of its task, not of the chunk.
    """
    host, pid = socket.gethostname(), os.getpid()
    rows = []
    with _single_threaded():
        for tid, params, seed in items:
            t0 = time.perf_counter()
            row: dict[str, Any] = {"task_id": tid}
            try:
                out = fn(params, seed)
                if not isinstance(out, Mapping):
                    raise TypeError(f"the task function returned {type(out).__name__}, not a dict")
                bad = [k for k in out if not isinstance(k, str)]
                if bad:
                    raise TypeError(f"result keys must be str, got {bad!r}")
                row.update(status="ok", result=json.loads(_dumps(dict(out))))
            except Exception as exc:  # noqa: BLE001 - recorded, reported, never dropped
                row.update(status="failed", error=_one_line(exc), traceback=traceback.format_exc())
            row.update(elapsed_s=time.perf_counter() - t0, host=host, pid=pid)
            rows.append(row)
    return rows


# --- the directory ------------------------------------------------------------------------


@contextlib.contextmanager
def _locked(out_dir: Path):
    """Hold an exclusive ``flock`` on out_dir/.lock (released by the OS if we are killed)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no protection against two drivers
        yield
        return
    f = open(out_dir / LOCK, "a+")
    try:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StudyLockedError(f"{out_dir}: another process is running a study here") from None
        yield
    finally:
        f.close()  # closing releases the lock


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: cannot be read ({exc})") from None


def _read_tasks(out_dir: Path) -> list[dict]:
    path = out_dir / TASKS
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise StudyError(f"{path}: cannot be read ({exc})") from None
    for lineno, line in enumerate(text.splitlines(), 1):
        try:
            rows.append(json.loads(line))
        except ValueError as exc:
            raise StudyError(f"{path}:{lineno}: not valid JSON ({exc})") from None
    return rows


def _identity(fn: Callable, tasks: list[tuple[TaskId, Mapping]], seed: int, params: Any) -> dict:
    return {
        "format": FORMAT,
        "function": _function_name(fn),
        "seed": int(seed),
        "n_tasks": len(tasks),
        "tasks_sha256": hashlib.sha256(_task_lines(tasks).encode("utf-8")).hexdigest(),
        "params": json.loads(_dumps(params)),
    }


def _describe_mismatch(old: dict, new: dict) -> list[str]:
    diffs = []
    for key in new:
        if old.get(key) == new[key]:
            continue
        if key == "tasks_sha256":
            diffs.append(f"the task list differs (sha256 {str(old.get(key))[:12]}... on disk, "
                         f"{new[key][:12]}... now)")
        else:
            diffs.append(f"{key}: {old.get(key)!r} on disk, {new[key]!r} now")
    return diffs


def _open_manifest(out_dir: Path, identity: dict, tasks: list[tuple[TaskId, Mapping]]) -> dict:
    """Create the manifest (and task list), or check that the one on disk is this study's."""
    path = out_dir / MANIFEST
    if path.exists():
        manifest = _read_json(path)
        if not (isinstance(manifest, dict) and isinstance(manifest.get("identity"), dict)
                and isinstance(manifest.get("runs"), list)):
            raise StudyError(f"{path}: not a study manifest (no identity and runs); the file was damaged")
        diffs = _describe_mismatch(manifest["identity"], identity)
        if diffs:
            raise StudyMismatchError(
                f"{out_dir} holds another study: " + "; ".join(diffs)
                + ". Use another output directory, or delete this one to start afresh.")
        if not (out_dir / TASKS).exists():  # removed by hand: it is derived, write it again
            atomic_write_text(out_dir / TASKS, _task_lines(tasks))
        return manifest
    if any((out_dir / PARTS).glob("part-*.jsonl")):
        raise StudyError(f"{out_dir}: result parts without a manifest; refusing to add to them")
    manifest = {"identity": identity, "created": _now(), "runs": []}
    atomic_write_text(out_dir / TASKS, _task_lines(tasks))  # first: the manifest vouches for it
    atomic_write_text(path, json.dumps(manifest, indent=1) + "\n")
    return manifest


def _holds_study(out_dir: Path, identity: dict) -> bool:
    """True if out_dir is empty of study files or holds (a readable manifest of) this very study."""
    path = out_dir / MANIFEST
    if not path.exists():
        return not (out_dir / TASKS).exists() and not any((out_dir / PARTS).glob("part-*.jsonl"))
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    old = manifest.get("identity") if isinstance(manifest, dict) else None
    return isinstance(old, dict) and not _describe_mismatch(old, identity)


def _clear_study(out_dir: Path) -> None:
    """Remove the runner's files from out_dir (the caller holds the lock): the manifest first,
    so that a clear cut short leaves parts without a manifest, which no run adds to."""
    for path in (out_dir / MANIFEST, out_dir / TASKS):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    for path in (out_dir / PARTS).glob("part-*.jsonl"):
        path.unlink()
    _remove_stale_temporaries(out_dir)


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _part_paths(out_dir: Path) -> list[Path]:
    return sorted((out_dir / PARTS).glob("part-*.jsonl"))


def _scan_parts(out_dir: Path, known: set | None = None) -> dict[TaskId, dict]:
    """The record of each task found in the parts: ``{task_id: row}``.

    A later record supersedes a ``failed`` one (a retried task); an ``ok`` record is never
    superseded. A visible part that does not parse is an error: parts are written
    atomically, so it was damaged after it was written, and guessing would be worse.
    """
    records: dict[TaskId, dict] = {}
    for path in _part_paths(out_dir):
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise StudyError(f"{path}: cannot be read ({exc})") from None
        if text and not text.endswith("\n"):
            raise StudyError(f"{path}: truncated (no final newline); the file was damaged")
        for lineno, line in enumerate(text.splitlines(), 1):
            try:
                row = json.loads(line)
                tid, status = row["task_id"], row["status"]
            except (ValueError, KeyError, TypeError) as exc:
                raise StudyError(f"{path}:{lineno}: not a task record ({exc})") from None
            if status not in ("ok", "failed"):
                raise StudyError(f"{path}:{lineno}: unknown status {status!r}")
            if known is not None and tid not in known:
                raise StudyError(f"{path}:{lineno}: task_id {tid!r} is not in this study")
            prev = records.get(tid)
            if prev is None or prev["status"] != "ok":
                records[tid] = row
    return records


def _remove_stale_temporaries(out_dir: Path) -> None:
    for d in (out_dir, out_dir / PARTS):
        for tmp in d.glob(TMP_PREFIX + "*"):
            with contextlib.suppress(OSError):
                tmp.unlink()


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


def _auto_chunk(n_todo: int, n_workers: int) -> int:
    """About 8 chunks per worker, at most MAX_CHUNK tasks each: enough parts for balance and
    progress, few enough files for 10,000-task studies (>= 50 tasks a part when large)."""
    return max(1, min(MAX_CHUNK, math.ceil(n_todo / (8 * max(1, n_workers)))))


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
    _check_seed(seed)
    if sum([bool(serial), scheduler is not None, workers is not None]) > 1:
        raise ValueError("give at most one of serial=True, scheduler= and workers=")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) < 1):
        raise ValueError(f"chunk must be a positive int, got {chunk!r}")
    task_list = _normalise_tasks(tasks)
    identity = _identity(fn, task_list, seed, params)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # to hold the lock file: nothing else before the lock

    with _locked(out_dir):
        if replace and not _holds_study(out_dir, identity):
            _clear_study(out_dir)
        (out_dir / PARTS).mkdir(exist_ok=True)
        manifest = _open_manifest(out_dir, identity, task_list)
        _remove_stale_temporaries(out_dir)
        records = _scan_parts(out_dir, known={tid for tid, _ in task_list})

        def finished(tid):
            rec = records.get(tid)
            return rec is not None and (rec["status"] == "ok" or not retry_failed)

        todo = [(tid, p, task_seed(seed, tid)) for tid, p in task_list if not finished(tid)]
        n_skipped = len(task_list) - len(todo)

        if serial:
            mode, n_workers = "serial", 1
        elif scheduler:
            mode, n_workers = f"scheduler {scheduler}", None
        else:
            n_workers = int(workers) if workers is not None else _available_cpus()
            mode = f"local cluster of {n_workers} workers"

        code = code_version()
        previous = [r.get("code") for r in manifest["runs"]]
        if previous and previous[-1] != code:
            warnings.warn(f"{out_dir}: resuming a study started with code {previous[-1]} "
                          f"under code {code}", StudyCodeChangedWarning, stacklevel=2)
        run_no = len(manifest["runs"]) + 1
        run_entry = {"run": run_no, "started": _now(), "code": code, "mode": mode,
                     "skipped": n_skipped, "to_run": len(todo)}
        manifest["runs"].append(run_entry)
        atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")

        # An existing cluster's size is not known before connecting: assume a large one.
        size = int(chunk) if chunk is not None else _auto_chunk(len(todo), n_workers or 16)
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        lost: list[dict] = []
        n_computed = 0
        n_bad = sum(r["status"] != "ok" for r in records.values())

        from tqdm.auto import tqdm

        bar = tqdm(total=len(task_list), initial=n_skipped, desc=desc or out_dir.name,
                   unit="task", file=sys.stderr, disable=not progress, dynamic_ncols=True)

        def write_part(k: int, rows: list[dict]) -> None:
            nonlocal n_computed, n_bad
            atomic_write_text(out_dir / PARTS / f"part-{run_no:04d}-{k:05d}.jsonl", _jsonl(rows))
            n_computed += len(rows)
            for row in rows:
                prev = records.get(row["task_id"])
                n_bad += (row["status"] != "ok") - (prev is not None and prev["status"] != "ok")
                records[row["task_id"]] = row
            bar.update(len(rows))
            if n_bad:
                bar.set_postfix(failed=n_bad, refresh=False)

        def lose(k: int, exc: BaseException) -> None:
            lost.append({"task_ids": [t[0] for t in chunks[k]], "error": _one_line(exc)})

        try:
            if not chunks:
                pass
            elif serial:
                for k, items in enumerate(chunks):
                    write_part(k, _run_chunk(fn, items))
            else:
                _run_on_dask(fn, chunks, n_workers, scheduler, write_part, lose)
        finally:
            bar.close()
            run_entry.update(finished=_now(), computed=n_computed,
                             lost=sum(len(l["task_ids"]) for l in lost))
            with contextlib.suppress(OSError):
                atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")

    failed = [{"task_id": tid, "error": records[tid]["error"]}
              for tid, _ in task_list if tid in records and records[tid]["status"] != "ok"]
    n_ok = sum(1 for tid, _ in task_list if tid in records and records[tid]["status"] == "ok")
    return StudyResult(
        out_dir=out_dir, n_tasks=len(task_list), n_skipped=n_skipped, n_computed=n_computed,
        n_ok=n_ok, failures=failed, lost=lost,
        n_missing=sum(1 for tid, _ in task_list if tid not in records),
        elapsed_s=time.perf_counter() - t_start, mode=mode)


def _available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _run_on_dask(fn, chunks, n_workers, scheduler, on_done, on_lost) -> None:
    """Submit one Dask task per chunk; hand each chunk's rows to ``on_done`` as it finishes.

    Workers only compute; the rows come back to this (driver) process, which writes them.
    A chunk whose future errs (worker killed more than ``allowed-failures`` times, a
    pickling error) goes to ``on_lost``.
    """
    import logging

    from distributed import Client, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(Client(scheduler))
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=n_workers, threads_per_worker=1, processes=True,
                # the scheduler's HTTP server (the dashboard if bokeh is installed) on a free
                # port: two studies at once must not fight over 8787
                dashboard_address=":0", worker_dashboard_address=None,
                silence_logs=logging.WARNING, env=dict(THREAD_ENV)))
            client = stack.enter_context(Client(cluster))
        tag = uuid.uuid4().hex[:12]
        index = {}
        pending = as_completed()
        for k, items in enumerate(chunks):
            future = client.submit(_run_chunk, fn, items, key=f"cdprlib-study-{tag}-{k}", pure=False)
            index[future.key] = k
            pending.add(future)
        try:
            for future in pending:
                k = index.pop(future.key)
                try:
                    rows = future.result()
                except Exception as exc:  # noqa: BLE001 - reported as a lost chunk
                    on_lost(k, exc)
                else:
                    on_done(k, rows)
                future.release()
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(pending.futures))
            raise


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
    import pandas as pd

    out_dir = Path(out_dir)
    if not (out_dir / MANIFEST).exists():
        raise StudyError(f"{out_dir}: no {MANIFEST}; not a study directory")
    tasks = {row["task_id"]: row["params"] for row in _read_tasks(out_dir)}
    records = _scan_parts(out_dir, known=set(tasks))
    if meta:  # which part each record came from: scan again, cheaply, keeping names
        origin = {}
        for path in _part_paths(out_dir):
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
    import pandas as pd

    out_dir = Path(out_dir)
    tasks = [row["task_id"] for row in _read_tasks(out_dir)]
    records = _scan_parts(out_dir, known=set(tasks))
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



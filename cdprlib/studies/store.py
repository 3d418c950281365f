"""The on-disk study directory: its format, the task list, the manifest, the parts, the lock.

A study directory (see :mod:`cdprlib.studies.runner` for what a study is) holds::

    out_dir/manifest.json     what the study is (identity) and one entry per run
    out_dir/tasks.jsonl       the task list: one {"task_id", "params"} object a line
    out_dir/parts/part-RRRR-KKKKK.jsonl   results of one chunk of tasks (run R, chunk K)
    out_dir/.lock             held (flock) by the running driver

Every file is written atomically (:func:`cdprlib.io.files.atomic_write_text`), and
only by the driver. This module reads and writes these files and nothing else: the
canonical JSON of tasks and results, the task list and the study's identity (the task
function's name, the seed, the task list's SHA-256, the study parameters), the manifest
(created, or checked against the identity), the parts (written one per chunk, scanned
into one record per task), the lock, and the clearing of a directory for ``replace``.
The functions without a leading underscore that are not in ``__all__`` are the study
layer's own (:mod:`cdprlib.studies.runner`, :mod:`cdprlib.studies.execution`).
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .files import TMP_PREFIX, atomic_write_text

__all__ = [
    "FORMAT", "MANIFEST", "TASKS", "PARTS", "LOCK",
    "StudyError", "StudyMismatchError", "StudyLockedError",
]

FORMAT = "cdprlib-study/1"
MANIFEST = "manifest.json"
TASKS = "tasks.jsonl"
PARTS = "parts"
LOCK = ".lock"

TaskId = int | str


class StudyError(RuntimeError):
    """A study directory that cannot be used as it is (damaged, locked, or another study)."""


class StudyMismatchError(StudyError):
    """The directory holds results of a study with another identity."""


class StudyLockedError(StudyError):
    """Another process is running a study in the directory."""


# --- canonical JSON -----------------------------------------------------------------------


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable: {obj!r}")


def dumps(obj: Any) -> str:
    """Canonical one-line JSON (sorted keys, no spaces); numpy scalars and arrays allowed."""
    return json.dumps(obj, default=_json_default, sort_keys=True, separators=(",", ":"),
                      allow_nan=True)


def jsonl(objects) -> str:
    return "".join(dumps(o) + "\n" for o in objects)


# --- the task list and the study's identity -----------------------------------------------


def normalise_tasks(tasks: Sequence[Mapping[str, Any]]) -> list[tuple[TaskId, Mapping]]:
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
            dumps(params)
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


def task_lines(tasks: list[tuple[TaskId, Mapping]]) -> str:
    return jsonl({"task_id": tid, "params": params} for tid, params in tasks)


def function_name(fn: Callable) -> str:
    module = getattr(fn, "__module__", None) or "?"
    name = getattr(fn, "__qualname__", None) or getattr(fn, "__name__", None) or repr(fn)
    return f"{module}:{name}"


def study_identity(fn: Callable, tasks: list[tuple[TaskId, Mapping]], seed: int, params: Any) -> dict:
    return {
        "format": FORMAT,
        "function": function_name(fn),
        "seed": int(seed),
        "n_tasks": len(tasks),
        "tasks_sha256": hashlib.sha256(task_lines(tasks).encode("utf-8")).hexdigest(),
        "params": json.loads(dumps(params)),
    }


def describe_mismatch(old: dict, new: dict) -> list[str]:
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


# --- the directory: lock, manifest, task list ---------------------------------------------


@contextlib.contextmanager
def locked(out_dir: Path):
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


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: cannot be read ({exc})") from None


def read_tasks(out_dir: Path) -> list[dict]:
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


def open_manifest(out_dir: Path, identity: dict, tasks: list[tuple[TaskId, Mapping]]) -> dict:
    """Create the manifest (and task list), or check that the one on disk is this study's."""
    path = out_dir / MANIFEST
    if path.exists():
        manifest = read_json(path)
        if not (isinstance(manifest, dict) and isinstance(manifest.get("identity"), dict)
                and isinstance(manifest.get("runs"), list)):
            raise StudyError(f"{path}: not a study manifest (no identity and runs); the file was damaged")
        diffs = describe_mismatch(manifest["identity"], identity)
        if diffs:
            raise StudyMismatchError(
                f"{out_dir} holds another study: " + "; ".join(diffs)
                + ". Use another output directory, or delete this one to start afresh.")
        if not (out_dir / TASKS).exists():  # removed by hand: it is derived, write it again
            atomic_write_text(out_dir / TASKS, task_lines(tasks))
        return manifest
    if any((out_dir / PARTS).glob("part-*.jsonl")):
        raise StudyError(f"{out_dir}: result parts without a manifest; refusing to add to them")
    manifest = {"identity": identity, "created": utc_now(), "runs": []}
    atomic_write_text(out_dir / TASKS, task_lines(tasks))  # first: the manifest vouches for it
    write_manifest(out_dir, manifest)
    return manifest


def write_manifest(out_dir: Path, manifest: dict) -> None:
    """Write ``manifest`` (its ``identity``, ``created`` and ``runs``) to out_dir/manifest.json."""
    atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def open_study(out_dir: Path, identity: dict, tasks: list[tuple[TaskId, Mapping]], *,
               replace: bool = False) -> tuple[dict, dict[TaskId, dict]]:
    """Open the study directory (the caller holds the lock): ``(manifest, records)``.

    With ``replace``, a directory that holds another study or a damaged one is cleared
    first (:func:`holds_study`, :func:`clear_study`). The manifest and the task list are
    then created or checked (:func:`open_manifest`), the temporary files of a killed run
    removed, and the parts scanned (:func:`scan_parts`).
    """
    if replace and not holds_study(out_dir, identity):
        clear_study(out_dir)
    (out_dir / PARTS).mkdir(exist_ok=True)
    manifest = open_manifest(out_dir, identity, tasks)
    remove_stale_temporaries(out_dir)
    records = scan_parts(out_dir, known={tid for tid, _ in tasks})
    return manifest, records


def holds_study(out_dir: Path, identity: dict) -> bool:
    """True if out_dir is empty of study files or holds (a readable manifest of) this very study."""
    path = out_dir / MANIFEST
    if not path.exists():
        return not (out_dir / TASKS).exists() and not any((out_dir / PARTS).glob("part-*.jsonl"))
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    old = manifest.get("identity") if isinstance(manifest, dict) else None
    return isinstance(old, dict) and not describe_mismatch(old, identity)


def clear_study(out_dir: Path) -> None:
    """Remove the runner's files from out_dir (the caller holds the lock): the manifest first,
    so that a clear cut short leaves parts without a manifest, which no run adds to."""
    for path in (out_dir / MANIFEST, out_dir / TASKS):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    for path in (out_dir / PARTS).glob("part-*.jsonl"):
        path.unlink()
    remove_stale_temporaries(out_dir)


# --- the parts ----------------------------------------------------------------------------


def utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def write_part(out_dir: Path, run_no: int, k: int, rows: list[dict]) -> None:
    """Write the rows of chunk ``k`` of run ``run_no`` as out_dir/parts/part-RRRR-KKKKK.jsonl."""
    atomic_write_text(out_dir / PARTS / f"part-{run_no:04d}-{k:05d}.jsonl", jsonl(rows))


def part_paths(out_dir: Path) -> list[Path]:
    return sorted((out_dir / PARTS).glob("part-*.jsonl"))


def scan_parts(out_dir: Path, known: set | None = None) -> dict[TaskId, dict]:
    """The record of each task found in the parts: ``{task_id: row}``.

    A later record supersedes a ``failed`` one (a retried task); an ``ok`` record is never
    superseded. A visible part that does not parse is an error: parts are written
    atomically, so it was damaged after it was written, and guessing would be worse.
    """
    records: dict[TaskId, dict] = {}
    for path in part_paths(out_dir):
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


def remove_stale_temporaries(out_dir: Path) -> None:
    for d in (out_dir, out_dir / PARTS):
        for tmp in d.glob(TMP_PREFIX + "*"):
            with contextlib.suppress(OSError):
                tmp.unlink()


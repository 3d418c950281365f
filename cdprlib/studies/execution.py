"""Where a study's tasks run: their seeds, the chunks, this process or Dask distributed.

The seed of a task derives from the study seed and the task's id only (:func:`task_seed`),
so the results do not depend on where the tasks run or how they are chunked. A chunk (a
list of ``(task_id, params, seed)``) is run by ``run_chunk``, in the driver when a
study is serial, else on a Dask worker (``run_on_dask``: a local cluster started for
the study, or an existing scheduler); either way the rows come back to the driver, which
alone writes files (:mod:`cdprlib.studies.store`). The task function runs with the
BLAS/OpenMP pools limited to one thread, and local-cluster workers are started with the
environment :data:`THREAD_ENV`. The functions without a leading underscore that are not
in ``__all__`` are the study layer's own (:mod:`cdprlib.studies.runner`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import socket
import time
import traceback
import uuid
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .store import TaskId, dumps

__all__ = ["MAX_CHUNK", "THREAD_ENV", "task_seed"]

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


# --- seeds --------------------------------------------------------------------------------


def task_seed(study_seed: int, task_id: TaskId) -> int:
    """The seed of one task: a 128-bit non-negative int from (study seed, task id) only.

    ``SeedSequence(entropy=study_seed, spawn_key=H)`` with ``H`` the SHA-256 of
    ``json.dumps(task_id)`` as eight little-endian 32-bit words (so the id ``3`` and the id
    ``"3"`` get different seeds); four words of its state, read little-endian, make the
    seed. Use it as ``np.random.default_rng(seed)`` (the legacy ``np.random.seed`` takes
    32-bit seeds only). Reproduce one task alone with ``fn(params, task_seed(seed, id))``.
    """
    check_seed(study_seed)
    digest = hashlib.sha256(json.dumps(task_id).encode("utf-8")).digest()
    key = tuple(int(w) for w in np.frombuffer(digest, dtype="<u4"))
    state = np.random.SeedSequence(entropy=study_seed, spawn_key=key).generate_state(4, np.uint32)
    return int.from_bytes(state.astype("<u4").tobytes(), "little")


def check_seed(seed: Any) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"the study seed must be a non-negative int, got {seed!r}")


# --- the work of one chunk (runs on a worker, or in the driver when serial) ---------------


@contextlib.contextmanager
def single_threaded():
    """Limit BLAS/OpenMP pools of this process to one thread (threadpoolctl), then restore."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a declared dependency; the env vars still apply
        yield
        return
    with threadpool_limits(limits=1):
        yield


def one_line(exc: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(exc), exc)).strip()


def run_chunk(fn: Callable, items: list[tuple[TaskId, Mapping, int]]) -> list[dict]:
    """Run ``fn(params, seed)`` for each (task_id, params, seed); one row per task.

    An exception of a task (an ``Exception``, not ``KeyboardInterrupt``/``SystemExit``)
    becomes a ``failed`` row. Results are normalised through JSON here, on the worker, so
    that the driver receives and writes plain values and a non-serialisable result is a
    failure of its task, not of the chunk.
    """
    host, pid = socket.gethostname(), os.getpid()
    rows = []
    with single_threaded():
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
                row.update(status="ok", result=json.loads(dumps(dict(out))))
            except Exception as exc:  # noqa: BLE001 - recorded, reported, never dropped
                row.update(status="failed", error=one_line(exc), traceback=traceback.format_exc())
            row.update(elapsed_s=time.perf_counter() - t0, host=host, pid=pid)
            rows.append(row)
    return rows


# --- chunks and workers -------------------------------------------------------------------


def auto_chunk(n_todo: int, n_workers: int) -> int:
    """About 8 chunks per worker, at most MAX_CHUNK tasks each: enough parts for balance and
    progress, few enough files for 10,000-task studies (>= 50 tasks a part when large)."""
    return max(1, min(MAX_CHUNK, math.ceil(n_todo / (8 * max(1, n_workers)))))


def available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_on_dask(fn, chunks, n_workers, scheduler, on_done, on_lost) -> None:
    """Submit one Dask task per chunk; hand each chunk's rows to ``on_done`` as it finishes.

    Workers only compute; the rows come back to this (driver) process, which writes them.
    A chunk whose future errs (worker killed more than ``allowed-failures`` times, a
    pickling error) goes to ``on_lost``.
    """
    # distributed (Dask) is heavy to import: imported only when a study runs on it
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
            future = client.submit(run_chunk, fn, items, key=f"cdprlib-study-{tag}-{k}", pure=False)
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


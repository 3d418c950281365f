"""A toy study: a cheap seeded Monte Carlo task, for the tests and as an example of a study script.

``python -m cdprlib.studies`` runs it with the standard study options
(:func:`cdprlib.studies.add_study_arguments`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .runner import positive_int, add_study_arguments, run_study, study_options

__all__ = ["toy_task", "toy_tasks", "main"]


def toy_task(params: Mapping, seed: int) -> dict:
    """A cheap seeded Monte Carlo task: statistics of a normal sample and of a random matrix.

    ``params``: ``n`` (sample size, default 1000), ``mu``, ``sigma``; for tests also
    ``fail`` (raise ``ValueError``), ``crash`` (end the worker process abruptly, as a
    segfault or the out-of-memory killer would; only on a Dask worker, never in the
    driver), ``sleep`` (seconds) and ``log_dir`` (create one file
    ``call-<seed hex>-<uuid>`` there per call, to count calls).
    """
    if params.get("log_dir"):
        Path(params["log_dir"], f"call-{seed:032x}-{uuid.uuid4().hex}").touch()
    if params.get("sleep"):
        time.sleep(params["sleep"])
    mu, sigma, n = params.get("mu", 0.0), params.get("sigma", 1.0), int(params.get("n", 1000))
    if params.get("crash"):
        from distributed import get_worker

        get_worker()  # raises ValueError outside a Dask worker
        os._exit(70)
    if params.get("fail"):
        raise ValueError(f"toy task asked to fail (mu={mu})")
    rng = np.random.default_rng(seed)
    x = rng.normal(mu, sigma, size=n)
    a = rng.standard_normal((20, 20))
    return {
        "mean": x.mean(),
        "std": x.std(ddof=1),
        "quartiles": np.quantile(x, [0.25, 0.5, 0.75]),
        "lambda_max": np.linalg.eigvalsh(a @ a.T)[-1],  # BLAS and LAPACK
    }


def toy_tasks(n_tasks: int, *, n: int = 1000, sleep: float = 0.0, log_dir: str | None = None,
               fail: Sequence[int] = ()) -> list[dict]:
    """The task list of the toy study: ``mu = 0.01 i``, ``sigma = 1``; tasks ``fail`` raise."""
    tasks = []
    for i in range(n_tasks):
        task: dict[str, Any] = {"mu": 0.01 * i, "sigma": 1.0, "n": n}
        if sleep:
            task["sleep"] = sleep
        if log_dir:
            task["log_dir"] = str(log_dir)
        if i in fail:
            task["fail"] = True
        tasks.append(task)
    return tasks


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m cdprlib.studies``: run the toy study; exit status = tasks without a result."""
    parser = argparse.ArgumentParser(prog="python -m cdprlib.studies", description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=positive_int, default=100, help="number of tasks")
    parser.add_argument("--n", type=positive_int, default=1000, help="sample size per task")
    parser.add_argument("--sleep", type=float, default=0.0, help="seconds each task sleeps")
    parser.add_argument("--fail", type=int, nargs="*", default=[], help="indices of tasks that raise")
    parser.add_argument("--log-dir", help="record each call of the task function there")
    parser.add_argument("--seed", type=int, default=0, help="study seed")
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    tasks = toy_tasks(args.tasks, n=args.n, sleep=args.sleep, log_dir=args.log_dir, fail=args.fail)
    result = run_study(toy_task, tasks, seed=args.seed, desc="toy study", **study_options(args))
    print(result.summary(), file=sys.stderr)
    return result.exit_status


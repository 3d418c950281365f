"""Benchmark of the tension-free search on random robots at lam = 60. Not a test.

Run: ``python experiments/bench_search_random.py [--robots-per-n N] [--blas-threads T]``

The random robots of experiments/_random_robots.py (the ones experiments/search_random_robots.py
studies), with lam fixed at the largest multiple of 2n not above 60 (60 for n = 2, 3 and 5,
56 for n = 4): for each n = 2..5 the first ``--robots-per-n`` usable robots (default 10) of
the specs drawn from seeds 0, 1, 2, ... Each is timed once: the whole
``calibrate(robot, log, guess="search")`` call (the search, its rounds and the solve), on its
ideal log declared per mille (no tension can be read), wall clock: the study's
``ideal_run`` (experiments/search_random_robots.py). The median over robots
(all, and per n) is checked against the target of 1 s.

Machine caveat: 2 cores shared with other jobs; single runs move by tens of percent. BLAS is
pinned to one thread (experiments/_blas.py).

Writes data/results/bench_search_random.csv (one row per robot) and
data/results/bench_search_random.meta.json (parameters, versions, the medians, the target).
"""

from __future__ import annotations

import argparse
import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import dataclasses  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _random_robots import MAX_LAMBDA, UnusableSpec, build_case, lambdas, spec_from_seed  # noqa: E402
from search_random_robots import ideal_run  # noqa: E402  (the study's own timed search of an ideal log)

from cdprlib.studies import atomic_write_text, code_version  # noqa: E402

RESULTS = ROOT / "data" / "results"
NAME = "bench_search_random"
CABLES = (2, 3, 4, 5)
TARGET_S = 1.0  # median of calibrate(guess="search") at lam = 60
MAX_SPECS = 200  # specs tried per n before giving up


def cases(n: int, per_n: int) -> list:
    """The first ``per_n`` usable n-cable robots at the largest lam <= 60, specs from seeds 0, 1, ..."""
    lam = max(lambdas(n))
    out = []
    for seed in range(MAX_SPECS):
        if len(out) == per_n:
            return out
        spec = dataclasses.replace(spec_from_seed(n, seed), lam=lam)
        try:
            out.append(build_case(spec))
        except UnusableSpec:
            continue
    raise RuntimeError(f"only {len(out)} usable {n}-cable robots at lam = {lam} in {MAX_SPECS} specs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots-per-n", type=int, default=10, help="robots per number of cables (default 10)")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads (pinned before numpy is imported)")
    args = ap.parse_args(argv)
    if args.robots_per_n < 1:
        ap.error("--robots-per-n must be at least 1")
    rows = []
    for n in CABLES:
        for case in cases(n, args.robots_per_n):
            sp = case.spec
            row = {"n": n, "layout": sp.layout, "axes": sp.axes, "attachment": sp.attachment, "lam": sp.lam,
                   "spec_seed": sp.seed, "draw": case.draw}
            row.update(ideal_run(case))
            rows.append(row)
            print(f"n = {n}, seed {sp.seed}: {row['total_s']:.3f} s, recovered {row['recovered']}", file=sys.stderr)
    df = pd.DataFrame(rows)
    med = float(df.total_s.median())
    by_n = {str(n): float(df.total_s[df.n == n].median()) for n in CABLES}
    meta = {
        "name": NAME, "max_lambda": MAX_LAMBDA, "robots_per_n": args.robots_per_n, "robots": len(df),
        "recovered": int(df.recovered.sum()), "median_total_s": med, "median_total_s_by_n": by_n,
        "max_total_s": float(df.total_s.max()), "target_median_s": TARGET_S, "target_met": bool(med <= TARGET_S),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "code_version": code_version(), "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "machine": platform.machine(),
        "finished": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine_note": "2 shared cores; each robot timed once, wall clock; medians over robots",
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RESULTS / f"{NAME}.csv", df.to_csv(index=False, float_format="%.9g"))
    atomic_write_text(RESULTS / f"{NAME}.meta.json", json.dumps(meta, indent=2) + "\n")
    print(f"{NAME}: median {med:.3f} s over {len(df)} robots at lam <= 60 (target {TARGET_S} s: "
          f"{'met' if meta['target_met'] else 'NOT met'}); by n: "
          + ", ".join(f"{k}: {v:.3f} s" for k, v in by_n.items()) + f"; recovered {meta['recovered']}/{len(df)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of the symbolic check of Eqs. (23)-(28) (target: the full check <= 60 s).

Run: ``python experiments/bench_symbolic.py [--repeat N] [--fast] [--out FILE]``.

Each run is a fresh Python process that imports ``cdprlib.symbolic.check`` and times
``run_check()`` alone (the import of sympy and cdprlib is not timed): the check keeps its
symbolic derivatives in per-process caches, so a second run in the same process would
time the caches, not the check (``cdpr derive --check`` runs it once per process). Prints
each run and the median, min and max of ``--repeat`` runs (default 3) against the target;
the exit status is 1 if a run's check is not verified (a timing of a failing check means
nothing), not when the target is missed. Writes nothing unless ``--out FILE`` is given:
then a CSV of one row (name, median_s, min_s, max_s, repeats, target_s, git).

The check itself (every equation verified, 27 random robots and poses) is tested by
tests/test_symbolic.py; its time is measured here, not asserted in a test.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdprlib.studies import atomic_write_text, code_version  # noqa: E402

#: The target of the full check, s.
TARGET_S = 60.0

#: What one run executes, in a fresh interpreter: the check, timed, as one JSON line.
CHILD = """
import json, sys, time
sys.path.insert(0, {root!r})
from cdprlib.symbolic.check import run_check
t0 = time.perf_counter()
results = run_check(fast={fast!r})
seconds = time.perf_counter() - t0
print(json.dumps({{"seconds": seconds, "verified": all(r.verified for r in results),
                  "method": results[0].method}}))
"""


def one_run(fast: bool) -> dict:
    """Time ``run_check(fast=fast)`` in a fresh process: ``{"seconds", "verified", "method"}``."""
    proc = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT), fast=fast)],
                          check=True, capture_output=True, text=True, cwd=ROOT)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="number of runs (default 3)")
    ap.add_argument("--fast", action="store_true", help="time the fast check (4 points) instead")
    ap.add_argument("--out", type=pathlib.Path, help="write the summary as a CSV file here (default: nothing)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")

    name = "symbolic_check_fast" if args.fast else "symbolic_check_full"
    times, ok = [], True
    for k in range(args.repeat):
        run = one_run(args.fast)
        times.append(run["seconds"])
        ok = ok and run["verified"]
        print(f"run {k + 1}/{args.repeat}: {run['seconds']:.2f} s, "
              f"{'verified' if run['verified'] else 'NOT VERIFIED'} ({run['method']})", flush=True)
    row = {"name": name, "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
           "repeats": args.repeat, "target_s": TARGET_S if not args.fast else "", "git": code_version()["git"]}
    flag = "" if args.fast else ("  ok" if row["median_s"] <= TARGET_S else "  MISSED")
    target = "" if args.fast else f"   target {TARGET_S:.0f} s"
    print(f"{name}: median {row['median_s']:.2f} s   min {row['min_s']:.2f} s   max {row['max_s']:.2f} s"
          f"{target}{flag}")
    if args.out is not None:
        buf = io.StringIO(newline="")
        writer = csv.DictWriter(buf, fieldnames=list(row))
        writer.writeheader()
        writer.writerow(row)
        atomic_write_text(args.out, buf.getvalue())
        print(f"wrote {args.out}")
    if not ok:
        print("the check is not verified: the timing means nothing", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

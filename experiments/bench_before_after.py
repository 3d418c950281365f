"""Is a change slower? The calibration of bench_calibration.py timed with two checkouts, in one run. Not a test.

Run: ``python experiments/bench_before_after.py --before DIR [--after DIR] [--lambdas 60 372 10002]
[--rounds 3] [--write]``

``DIR`` is a checkout of cdprlib (a ``git worktree add DIR <commit>`` of an older commit, say);
``--after`` defaults to this checkout. The case is the one of ``bench_calibration.py`` (the
paper robot, T0 = [40, 40, 40] N, Tm = [80, 80, 80] N, ideal measurements, the guess of
Eq. (29) from T0,pert = [46.6, 23.9, 32.6] N computed once) with the default solver (Schur
path, analytic Jacobian); the time is the result's ``time_s`` (the NLLS solve of Eq. 21 and
the start pose of Eq. 15). Each round runs the two checkouts one after the other, each in a
fresh process importing cdprlib from its own directory, so that both see the same state of
this shared machine; the medians are over every timed solve of every round.

With ``--write``: data/results/bench_before_after.csv (one row per lam and checkout) and
data/results/bench_before_after.meta.json (the commits, parameters and ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
REPEATS = {60: 50, 372: 20}  # timed solves per round; 3 for larger lam
CHILD = r"""
import json, os, sys, time
import numpy as np
import cdprlib
where = os.path.realpath(os.path.dirname(cdprlib.__file__))
assert where.startswith(os.path.realpath(sys.argv[1])), f"cdprlib imported from {where}"
lam, repeat = int(sys.argv[2]), int(sys.argv[3])
robot = cdprlib.load_robot(os.path.join(sys.argv[1], "data", "robots", "cablecon2019.toml"))
log = cdprlib.simulate_acquisition(robot, [40.0] * 3, [80.0] * 3, lam).to_log()
guess = cdprlib.initial_guess(robot, log, guess_T0=[46.6, 23.9, 32.6])
for _ in range(2):
    cdprlib.calibrate(robot, log, guess=guess, diagnostics=False)  # warm-up
times = []
for _ in range(repeat):
    res = cdprlib.calibrate(robot, log, guess=guess, diagnostics=False)
    assert getattr(res, "answered", res.success), res.message  # older checkouts have no `answered`
    times.append(res.time_s)
print(json.dumps({"times": times, "nfev": int(res.nfev), "cost": float(res.cost)}))
"""


def commit_of(path: pathlib.Path) -> str:
    """The checkout's commit (with "+changes" when its library code, cdprlib/, differs from it), or "unknown"."""
    try:
        head = subprocess.run(["git", "-C", str(path), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(path), "status", "--porcelain", "--untracked-files=no", "--", "cdprlib"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")


def time_checkout(path: pathlib.Path, lam: int, repeat: int, blas_threads: str) -> dict:
    """The child's timings of ``repeat`` solves with cdprlib from ``path`` (a fresh process)."""
    env = dict(os.environ, PYTHONPATH=str(path))
    if blas_threads != "default":
        env.update(OPENBLAS_NUM_THREADS=blas_threads, OMP_NUM_THREADS=blas_threads, MKL_NUM_THREADS=blas_threads)
    out = subprocess.run([sys.executable, "-c", CHILD, str(path), str(lam), str(repeat)], env=env, cwd=str(path),
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"the solve with cdprlib from {path} failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def median(x: list[float]) -> float:
    y = sorted(x)
    n = len(y)
    return 0.5 * (y[(n - 1) // 2] + y[n // 2])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, type=pathlib.Path, help="the checkout to compare against")
    ap.add_argument("--after", type=pathlib.Path, default=ROOT, help="the checkout measured (default: this one)")
    ap.add_argument("--lambdas", type=int, nargs="+", default=[60, 372, 10002])
    ap.add_argument("--rounds", type=int, default=3, help="alternations of the two checkouts (>= 1)")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads of the children ('default': the environment's)")
    ap.add_argument("--write", action="store_true", help="write data/results/bench_before_after.{csv,meta.json}")
    args = ap.parse_args(argv)
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for name, path in trees.items():
        if not (path / "cdprlib" / "__init__.py").is_file():
            ap.error(f"--{name} {path}: not a checkout of cdprlib (no cdprlib/__init__.py)")
    if args.rounds < 1 or any(lam < 1 for lam in args.lambdas):
        ap.error("--rounds and --lambdas must be positive")
    commits = {name: commit_of(path) for name, path in trees.items()}
    rows = []
    for lam in args.lambdas:
        repeat = REPEATS.get(lam, 3)
        times = {name: [] for name in trees}
        last = {}
        for rnd in range(args.rounds):
            for name, path in trees.items():
                out = time_checkout(path, lam, repeat, args.blas_threads)
                times[name] += out["times"]
                last[name] = out
                print(f"lam {lam:6d} round {rnd + 1}/{args.rounds} {name:6s}: median {1e3 * median(out['times']):9.3f} ms",
                      file=sys.stderr, flush=True)
        for name in trees:
            rows.append({"lam": lam, "checkout": name, "commit": commits[name], "median_ms": 1e3 * median(times[name]),
                         "min_ms": 1e3 * min(times[name]), "solves": len(times[name]), "nfev": last[name]["nfev"],
                         "cost": last[name]["cost"]})
    ratios = {}
    print(f"{'lam':>6} {'before ms':>10} {'after ms':>10} {'after/before':>13}")
    for lam in args.lambdas:
        b, a = (next(r for r in rows if r["lam"] == lam and r["checkout"] == c) for c in ("before", "after"))
        ratios[str(lam)] = a["median_ms"] / b["median_ms"]
        print(f"{lam:6d} {b['median_ms']:10.3f} {a['median_ms']:10.3f} {ratios[str(lam)]:13.3f}")
    if args.write:
        out = ROOT / "data" / "results"
        header = list(rows[0])
        lines = [",".join(header)] + [",".join(f"{r[h]:.6g}" if isinstance(r[h], float) else str(r[h]) for h in header)
                                      for r in rows]
        (out / "bench_before_after.csv").write_text("\n".join(lines) + "\n")
        meta = {"commits": commits, "lambdas": args.lambdas, "rounds": args.rounds, "blas_threads": args.blas_threads,
                "repeats_per_round": {str(lam): REPEATS.get(lam, 3) for lam in args.lambdas},
                "time": "CalibrationResult.time_s (NLLS of Eq. 21 + start pose of Eq. 15), diagnostics off",
                "after_over_before": ratios, "python": platform.python_version(), "machine": platform.machine()}
        (out / "bench_before_after.meta.json").write_text(json.dumps(meta, indent=2) + "\n")
        print(f"wrote {out / 'bench_before_after.csv'} and .meta.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of the core model (against its speed targets). Run: ``make bench`` or
``python experiments/bench_core.py [--repeat N]``.

Measures, medians of repeated runs in one process:

* IK + J + F3 (Eqs. 1-13) for 10,000 poses of the paper robot (target <= 20 ms);
* one static solve (Eq. 9) from a guess 1 cm / 0.01 rad away (target <= 2 ms);
* ``cdpr static`` for T0 = [40, 40, 40] N with the default number of starts, as a
  subprocess (target <= 10 s).

Writes data/results/bench_core.csv (name, median_s, min_s, repeats, target_s) and prints it.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.statics import geometric_jacobian, static_residual  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"


def timeit(fn, repeat: int) -> list[float]:
    fn()  # warm-up
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--out", default=str(ROOT / "data" / "results" / "bench_core.csv"))
    args = ap.parse_args(argv)

    robot = cdprlib.load_robot(ROBOT)
    T0 = np.array([40.0, 40.0, 40.0])
    p0 = cdprlib.static_equilibria(robot, T0)[0].pose
    poses = p0 + 0.02 * np.random.default_rng(0).normal(size=(10_000, 6))

    def ik_j_f3():
        kin = cdprlib.inverse_kinematics(robot, poses)
        J = geometric_jacobian(kin)
        static_residual(robot, kin, J=J)

    guess = p0 + np.array([0.01, 0.01, 0.01, 0.01, 0.01, 0.01])

    def static_solve():
        res = cdprlib.solve_static(robot, T0, guess)
        assert bool(res.converged)

    def cli_static():
        subprocess.run([sys.executable, "-m", "cdprlib", "static", "--robot", str(ROBOT), "--tension", "40", "40", "40", "--json"],
                       check=True, capture_output=True, cwd=ROOT)

    rows = []
    for name, fn, rep, target in (
        ("ik_j_f3_10000_poses", ik_j_f3, args.repeat, 0.020),
        ("static_solve_nearby", static_solve, 5 * args.repeat, 0.002),
        ("cli_static_default_starts", cli_static, max(3, args.repeat // 7), 10.0),
    ):
        ts = timeit(fn, rep)
        rows.append({"name": name, "median_s": float(np.median(ts)), "min_s": float(np.min(ts)), "repeats": rep, "target_s": target})
        r = rows[-1]
        flag = "ok" if r["median_s"] <= target else "MISSED"
        print(f"{name:28s} median {r['median_s'] * 1e3:10.3f} ms   min {r['min_s'] * 1e3:10.3f} ms   target {target * 1e3:8.1f} ms  {flag}")
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of the planner's sequential mode: the next set-point after 60 measured sets. Not a test.

Run: ``python experiments/bench_plan.py [--repeat N] [--write] [--blas-threads T]``

A controller calls the planner between equilibria, so what counts is the time from the
sets measured so far to the next set-point. The acquisition measured so far is the Sec. 4
schedule of the paper's robot, lambda = 60 (T0 = 40 N, Tm = 80 N, ideal measurements,
``cdpr simulate``), and the target is 10 times smaller than that schedule's predicted std
(0.1 mm and 1 mrad declared), so that a next set-point is always proposed. Two cases, each
the median of ``--repeat`` runs (default 11) after one untimed run:

* ``library``: ``cdprlib.planning.plan_acquisition(robot, T0, limits, noise, target,
  measured=T[1:], max_new=1)`` in this process (the start equilibrium's multi-start is kept
  by the library after the first call, as in a controller's long-running process);
* ``process``: ``cdpr plan --log LOG --json ...`` as a whole process (imports, the start
  equilibrium's multi-start, the candidates, the proposal, and the calibration of the 60 sets
  the sequential mode reports as evidence).

The target (median, this shared 2-core machine): the next set-point within 1 s. BLAS is
pinned to one thread unless ``--blas-threads`` says otherwise. Prints the medians; with
``--write`` also writes data/results/bench_plan.json (the medians, every run, whether the
target was met) and data/results/bench_plan.meta.json (provenance); the Makefile makes them
when missing and ``make bench-plan`` measures them again.
"""

from __future__ import annotations

import argparse
import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import json  # noqa: E402
import pathlib  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

import numpy as np  # noqa: E402

from _provenance import RESULTS, Provenance  # noqa: E402
import cdprlib  # noqa: E402
from cdprlib.acquisition import simulate_acquisition  # noqa: E402
from cdprlib.io.logs import format_log  # noqa: E402
from cdprlib.noise import MeasurementModel  # noqa: E402
from cdprlib.planning import SafetyLimits, Target, evaluate_setpoints, plan_acquisition  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "bench_plan"
ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
T0, TM, LAM = 40.0, 80.0, 60
NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
TARGET_S = 1.0


def _cdpr() -> list[str]:
    exe = shutil.which("cdpr", path=str(pathlib.Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "cdprlib"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=11, help="timed runs per case (default 11)")
    ap.add_argument("--write", action="store_true", help="write data/results/bench_plan.json and its meta")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads (default 1; 'default' leaves it)")
    args = ap.parse_args(argv)
    robot = cdprlib.load_robot(ROBOT)
    n = robot.n
    acq = simulate_acquisition(robot, np.full(n, T0), np.full(n, TM), LAM)
    limits = SafetyLimits.make(n, T0, TM)
    sched = evaluate_setpoints(robot, acq.T, limits, NOISE, Target(1.0, 1.0))
    target = Target(0.1 * float(sched.rmse_p0[:3].max()), 0.1 * float(sched.rmse_p0[3:].max()))

    def call():
        return plan_acquisition(robot, acq.T[0], limits, NOISE, target, measured=acq.T[1:], max_new=1)

    first = call()
    assert first.sets == LAM + 1, "the benchmark's target must leave a next set-point to propose"
    lib = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        call()
        lib.append(time.perf_counter() - t)
    with tempfile.TemporaryDirectory() as tmp:
        log = pathlib.Path(tmp) / "log.csv"
        log.write_text(format_log(acq.to_log()))
        cmd = _cdpr() + ["plan", "--robot", str(ROBOT), "--log", str(log), "--tension-min", str(T0),
                         "--tension-max", str(TM), "--sigma-length", "1e-4", "--sigma-swivel", "1e-3",
                         "--target-p0-std", repr(target.position), repr(target.angle), "--json"]
        proc = []
        for i in range(args.repeat + 1):
            t = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True)
            dt = time.perf_counter() - t
            if out.returncode != 0:
                raise SystemExit(f"{NAME}: cdpr plan exited {out.returncode}: {out.stderr}")
            if i:
                proc.append(dt)
        nxt = json.loads(out.stdout)["sequential"]["next_setpoint"]
    med = {"library": statistics.median(lib), "process": statistics.median(proc)}
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    for k, v in med.items():
        print(f"{NAME}: {k}: median {v * 1e3:.0f} ms over {args.repeat} runs (target {TARGET_S:g} s)")
    print(f"{NAME}: next set-point {np.round(nxt, 3).tolist()} N; load average {load}")
    if args.write:
        doc = {"measured_sets": LAM, "median_s": med, "runs_s": {"library": lib, "process": proc},
               "target_s": TARGET_S, "met": {k: v <= TARGET_S for k, v in med.items()}, "next_setpoint": nxt,
               "target_p0_std": [target.position, target.angle], "load_average": load,
               "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default")}
        atomic_write_text(RESULTS / f"{NAME}.json", json.dumps(doc, indent=1) + "\n")
        Provenance(NAME, script=__file__, data=[ROBOT], params={"repeat": args.repeat}).write_meta(
            extra={"outputs": [f"{NAME}.json"], "machine_note": "2 shared cores; one run, indicative only"})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: 10,000 Monte Carlo calibrations at lam = 60 (target: <= 5 min on 2 cores). Not a test.

Run: ``python experiments/bench_montecarlo.py [--n 10000] [--workers 2 | --scheduler ADDR | --serial]``

The Sec. 5.1 case at lam = 60 with Gaussian noise (dl_std = 0.5 mm, dsigma_std = 1 mrad),
weighted by the noise model, each calibration a task of :func:`cdprlib.studies.run_study`
(:func:`cdprlib.studies.tasks.monte_carlo_task`): the ideal acquisition and the guess of
Eq. (29) are built once per worker process, each task draws its noise and calibrates
(solver tolerances 1e-10). The wall time covers everything from the call of run_study to
its return: starting the local Dask cluster, the per-worker set-up, the calibrations and
the part files. The study goes to a fresh directory under ``data/results/cache/`` that is
removed afterwards (``--keep`` keeps it), so every run measures the whole study, never a
resumed one.

The machine may be shared: the script records the load average before and after, and the
CPU time of the workers (sum of the tasks' own wall times) next to the wall time.

Appends one row to ``data/results/bench_montecarlo.csv`` and writes
``data/results/bench_montecarlo.meta.json`` (the last run, the target, whether it was met;
the Monte Carlo std of p0 next to the predicted one, as a sanity check).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import io
import os
import pathlib
import platform
import shutil
import sys
import time

import numpy as np

import cdprlib
from cdprlib.calibration.evidence import predict_covariance
from cdprlib.calibration.layout import truth_x
from cdprlib.noise import F3_WEIGHT, measurement_weights
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition
from cdprlib.studies import add_study_arguments, atomic_write_text, code_version, collect, run_study, study_options
from cdprlib.studies import tasks as study_tasks

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _provenance import RESULTS, ROOT, Provenance  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
T0, TM, T0_PERT = [40.0, 40.0, 40.0], [80.0, 80.0, 80.0], [46.6, 23.9, 32.6]
TARGET_S = 300.0
FIELDS = ("date", "n", "lam", "mode", "wall_s", "per_calibration_ms", "task_cpu_s", "ok", "failed",
          "calibrations_failed", "load_before", "load_after", "cpus", "git")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="number of calibrations")
    ap.add_argument("--lam", type=int, default=60)
    ap.add_argument("--dl-std", type=float, default=5e-4)
    ap.add_argument("--dsigma-std", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", action="store_true", help="keep the study directory")
    add_study_arguments(ap, default_out="auto")
    args = ap.parse_args(argv)
    if args.workers is None and args.scheduler is None and not args.serial:
        args.workers = 2
    stamp = datetime.datetime.now().strftime("%Y%m%dT%H%M%S")
    if str(args.out) == "auto":
        args.out = RESULTS / "cache" / f"bench_montecarlo-{stamp}-{os.getpid()}"
    if pathlib.Path(args.out).exists():
        ap.error(f"{args.out} exists: the benchmark needs a fresh study directory")
    base = {"robot": str(ROBOT), "T0": T0, "Tm": TM, "guess_T0": T0_PERT, "lam": args.lam,
            "dl_std": args.dl_std, "dsigma_std": args.dsigma_std, "weighting": "measurement", "tol": 1e-10}
    tasks = [dict(base, task_id=i) for i in range(args.n)]
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    result = run_study(study_tasks.monte_carlo_task, tasks, seed=args.seed, desc="bench MC", **study_options(args))
    wall = time.perf_counter() - t0
    load_after = os.getloadavg()
    print(result.summary(), file=sys.stderr)
    df = collect(args.out, meta=True)
    if not args.keep:
        shutil.rmtree(args.out, ignore_errors=True)
    ok = df["success"].astype(bool).to_numpy() if len(df) else np.zeros(0, bool)
    err = np.array(df.loc[ok, "e_p0"].tolist()) if ok.any() else np.zeros((0, 6))
    # the prediction, for a sanity check of the numbers the benchmark produced
    robot = cdprlib.load_robot(ROBOT)
    model = MeasurementModel(dl_std=args.dl_std, dsigma_std=args.dsigma_std)
    acq = simulate_acquisition(robot, T0, TM, args.lam)
    pred = predict_covariance(robot, acq.to_log(), truth_x(acq), acq.p0, model,
                                measurement_weights(model, robot.n))
    prov = Provenance("bench_montecarlo", script=__file__, data=[ROBOT],
                      params={k: getattr(args, k) for k in ("n", "lam", "dl_std", "dsigma_std", "seed")})
    row = {"date": stamp, "n": args.n, "lam": args.lam, "mode": result.mode, "wall_s": round(wall, 3),
           "per_calibration_ms": round(1e3 * wall / max(args.n, 1), 4),
           "task_cpu_s": round(float(df["elapsed_s"].sum()), 3) if len(df) else 0.0,
           "ok": result.n_ok, "failed": result.n_failed, "calibrations_failed": int((~ok).sum()),
           "load_before": " ".join(f"{x:.2f}" for x in load_before),
           "load_after": " ".join(f"{x:.2f}" for x in load_after), "cpus": os.cpu_count(),
           "git": code_version()["git"]}
    out = RESULTS / "bench_montecarlo.csv"
    old = out.read_text(encoding="utf-8") if out.exists() else ""
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
    if not old:
        wr.writeheader()
    wr.writerow(row)
    atomic_write_text(out, old + buf.getvalue())
    cmd = "python experiments/bench_montecarlo.py " + " ".join(argv if argv is not None else sys.argv[1:])
    prov.write_meta(extra={
        "script": "experiments/bench_montecarlo.py", "command": cmd.strip(), "last_run": row,
        "target_s": TARGET_S, "met": bool(wall <= TARGET_S and result.complete),
        "numpy": np.__version__, "python_impl": platform.python_implementation(),
        "mc_std_p0": err.std(axis=0, ddof=1).tolist() if len(err) > 1 else None,
        "predicted_std_p0": pred.std_p0.tolist(),
        "note": "wall time on a machine shared with other jobs; see load_before / load_after",
    })
    print(f"{args.n} calibrations at lam = {args.lam}: {wall:.1f} s wall ({result.mode}), "
          f"{1e3 * wall / max(args.n, 1):.2f} ms per calibration; target {TARGET_S:.0f} s: "
          f"{'met' if wall <= TARGET_S and result.complete else 'NOT met'}; load {row['load_before']} -> "
          f"{row['load_after']}")
    return result.exit_status


if __name__ == "__main__":
    sys.exit(main())

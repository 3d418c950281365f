"""Benchmark of the calibration with other sensors and estimated parameter groups. Not a test.

Run: ``python experiments/bench_sensors.py [--repeat N] [--lambda L] [--default-only]``

The Sec. 5.1 case at lam = 60 (paper robot, T0 = [40, 40, 40] N, Tm = [80, 80, 80] N, the
guess of Eq. (29) from T0,pert = [46.6, 23.9, 32.6] N, computed once and not timed). For each
choice of sensors and parameter groups it times ``calibrate(..., guess=guess)`` and reports
the median of ``time_s`` (the NLLS of Eq. 21 plus the start pose) over ``--repeat`` runs, and
for the choices other than the paper's also the pre-check (the identifiability report at the
guess, ``timings["guess_s"]`` less the guess itself is not separated: it is timed on its own
here). The logs are ideal; those with an estimated group are made so that the group matters
(dl_1 logged 1.5 % short for winch-scale, the swivel axes tilted by 1 degree for swivel-axis).

``--default-only`` times only the paper's choice (to compare the fast path with another
checkout: ``PYTHONPATH=<checkout> python experiments/bench_sensors.py --default-only``).
Prints a table; writes nothing. One BLAS thread (experiments/_blas.py).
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
import pathlib  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]

import cdprlib  # noqa: E402
from cdprlib.acquisition import simulate_acquisition  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.io.logs import MeasurementLog  # noqa: E402

T0, TM, T0_PERT = [40.0, 40.0, 40.0], [80.0, 80.0, 80.0], [46.6, 23.9, 32.6]


def _median_time(robot, log, guess, repeat, **kw):
    times, res = [], None
    for _ in range(repeat):
        res = calibrate(robot, log, guess=guess, **kw)
        times.append(res.time_s)
    return statistics.median(times), res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--lambda", dest="lam", type=int, default=60)
    ap.add_argument("--default-only", action="store_true")
    ap.add_argument("--blas-threads", default="1")
    args = ap.parse_args(argv)
    robot = cdprlib.load_robot(ROOT / "data" / "robots" / "cablecon2019.toml")
    acq = simulate_acquisition(robot, T0, TM, args.lam)
    log = acq.to_log()
    guess = initial_guess(robot, log, guess_T0=T0_PERT)
    rows = []
    t, res = _median_time(robot, log, guess, args.repeat)
    rows.append(("swivel,length (default)", "-", t, res))
    if not args.default_only:
        from cdprlib.calibration.evidence import precheck
        from cdprlib.calibration.problem import CalibrationProblem
        from cdprlib.acquisition import sensor_log
        from cdprlib.calibration.blocks.swivel_axis import tilted_frames

        dl = np.array(acq.dl)
        dl[:, 0] *= 0.985
        log_ws = MeasurementLog(T=acq.T, dl=dl, dsigma=acq.dsigma)
        tilts = np.radians(1.0) * np.ones(6)
        robot_t = dataclasses.replace(robot, frames=tilted_frames(robot.frames, tilts))
        log_t = simulate_acquisition(robot_t, T0, TM, args.lam).to_log()
        log_la = sensor_log(acq, robot, sensors=("length", "accelerometer"))
        log_all = sensor_log(acq, robot, sensors=("swivel", "length", "accelerometer"))
        cases = [
            ("swivel,length + winch-scale (an exact log)", log, {"estimate": ("winch-scale",)}),
            ("swivel,length + winch-scale (dl_1 1.5 % short)", log_ws, {"estimate": ("winch-scale",)}),
            ("swivel,length + swivel-axis (1 degree tilts)", log_t, {"estimate": ("swivel-axis",)}),
            ("length,accelerometer", log_la, {}),
            ("all four sensors + both groups", log_all,
             {"sensors": ("swivel", "length", "accelerometer", "tension"), "estimate": ("winch-scale", "swivel-axis")}),
        ]
        for name, lg, kw in cases:
            t, res = _median_time(robot, lg, guess, args.repeat, **kw)
            problem = CalibrationProblem(robot, lg, sensors=kw.get("sensors"), estimate=kw.get("estimate", ()))
            x0 = problem.x_from_guess(guess)
            pre = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                precheck(problem, x0)
                pre.append(time.perf_counter() - t0)
            rows.append((name, f"{1e3 * statistics.median(pre):.1f}", t, res))
    print(f"lambda = {args.lam}, medians of {args.repeat} runs, guess of Eq. (29) from T0,pert (not timed)")
    print(f"{'choice':58s} {'precheck ms':>11s} {'solve ms':>9s} {'nfev':>5s} {'njev':>5s}  |p0 - true|")
    for name, pre, t, res in rows:
        err = float(np.abs(res.p0 - acq.p0).max()) if "tilt" not in name else float("nan")
        print(f"{name:58s} {pre:>11s} {1e3 * t:9.2f} {res.nfev:5d} {res.njev:5d}  {err:.1e}  {res.answered}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

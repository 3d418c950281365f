"""Benchmark of the initial guesses: Eq. (29) (sequential and batched continuation) and the search. Not a test.

Run: ``python experiments/bench_guess.py [--repeat N] [--big-repeat M] [--blas-threads T]``

The Sec. 5.1 case of experiments/bench_calibration.py: the paper robot, T0 = [40, 40, 40] N,
Tm = [80, 80, 80] N, ideal measurements, the guess of Eq. (29) from T0,pert = [46.6, 23.9,
32.6] N. For lam = 60, 372 and 10,002 it times (medians of repeated runs, wall clock):

* ``eq29_sequential``: the guess of Eq. (29) as it was computed before the continuation was
  batched: the start equilibrium (the 400-start multi-start) and the continuation one
  set-point after the other (``follow_equilibria(..., batched=False)``, the fallback of
  the batched one), then sigma0, l0 at p_0,comp;
* ``eq29``: :func:`cdprlib.calibration.initial_guess` (the batched continuation), called
  again and again in one process, as a study or a series of logs calls it: the start
  equilibrium's 400-start multi-start (which checks that T0 has one stable equilibrium) ran
  in the first call, and :func:`cdprlib.acquisition.start_equilibrium` returns the pose it
  found for the same robot and T0 (Sec. 4 of the paper computes the start pose "off-line
  and just once");
* ``eq29_cold``: the same guess as the first call of a process
  (:func:`cdprlib.acquisition.clear_start_cache` before each call): the multi-start included;
* its two parts: ``eq29_start``, the start equilibrium, cold (the multi-start: the same work
  at every lam) and ``eq29_follow``, the batched continuation over the set-points;
* ``eq29_given_start``: the same guess with the start pose given
  (``initial_guess(..., start_pose=p_0,comp)``: one static solve from it and its stability
  check instead of the multi-start, then the continuation);
* ``solve``: ``calibrate(robot, log, guess=guess).time_s`` (the NLLS of Eq. 21 and the start
  pose of Eq. 15, as in bench_calibration.py);
* ``search``: the whole ``calibrate(robot, log, guess="search")`` call (guess and solve), at
  lam = 60 and 372 on the paper robot and at lam = 56 on the 4-cable example (its nearest
  multiple of 2n = 8 below 60), on logs whose T columns are declared per mille.

The ratios are reported for ``eq29``, ``eq29_cold`` and ``eq29_given_start``; the target (at
most 3x the solve at every lam) is checked for each.

``--repeat`` runs (default 7) at lam <= 372, ``--big-repeat`` (default 3) at lam = 10,002, where
the sequential continuation (about 10 s a run) is run once. The ratios are of medians: the
guess over the solve (the target is at most 3 at every lam), and before over after.

Machine caveat: 2 cores shared with other jobs; the timings move by tens of percent from
one moment to the next. BLAS is pinned to one thread (as in bench_calibration.py).

Writes data/results/bench_guess.csv (one row per case and lam) and
data/results/bench_guess.meta.json (parameters, versions, the ratios, the target).
"""

from __future__ import annotations

import argparse
import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import csv  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.continuation import clear_start_cache, follow_equilibria, start_equilibrium  # noqa: E402
from cdprlib.acquisition import tension_schedule  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.kinematics import inverse_kinematics  # noqa: E402
from cdprlib.studies import code_version  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
ROBOT4 = ROOT / "data" / "robots" / "example_4cables.toml"
T0 = [40.0, 40.0, 40.0]
TM = [80.0, 80.0, 80.0]
T0_PERT = [46.6, 23.9, 32.6]
LAMBDAS = (60, 372, 10002)
SEARCH_LAMBDAS = (60, 372)
TARGET_RATIO = 3.0  # guess / solve, medians, at every lam
TARGET_SEARCH_S = 1.0  # calibrate(guess="search") at lam = 60, median


def eq29_sequential(robot, log, guess_T0):
    """The guess of Eq. (29) with the continuation one set-point after the other (as before)."""
    T = tension_schedule(guess_T0, log.Tm, log.lam)
    clear_start_cache()  # as before: the multi-start at every call
    p0 = start_equilibrium(robot, T[0])
    poses, margin = follow_equilibria(robot, T, p0, what="guess set-point", batched=False)
    kin = inverse_kinematics(robot, poses[0])
    return poses, kin.sigma, kin.l


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return times, out


def row(case, lam, times, **extra):
    r = {"case": case, "lam": lam, "median_s": float(np.median(times)), "min_s": float(np.min(times)),
         "max_s": float(np.max(times)), "repeats": len(times)}
    r.update(extra)
    print(f"lam {lam:6d} {case:16s} median {r['median_s'] * 1e3:10.1f} ms  (min {r['min_s'] * 1e3:9.1f}, "
          f"{len(times)} runs)", flush=True)
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per case at lam <= 372 (>= 3)")
    ap.add_argument("--big-repeat", type=int, default=3, help="timed runs per case at lam = 10,002 (>= 1)")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads ('default' leaves the environment alone)")
    ap.add_argument("--out", default=str(ROOT / "data" / "results" / "bench_guess.csv"))
    args = ap.parse_args(argv)
    if args.repeat < 3 or args.big_repeat < 1:
        ap.error("--repeat must be >= 3 and --big-repeat >= 1")

    robot = cdprlib.load_robot(ROBOT)
    rows = []
    medians = {}
    for lam in LAMBDAS:
        big = lam > 1000
        rep = args.big_repeat if big else args.repeat
        acq = cdprlib.simulate_acquisition(robot, T0, TM, lam)
        log = acq.to_log()
        initial_guess(robot, log, guess_T0=T0_PERT)  # warm-up (imports, caches)
        t_seq, (P_seq, _, _) = timed(lambda: eq29_sequential(robot, log, T0_PERT), 1 if big else rep)
        t_new, guess = timed(lambda: initial_guess(robot, log, guess_T0=T0_PERT), rep)
        diff = float(np.abs(guess.poses - P_seq).max())
        t_cold, g_cold = timed(lambda: (clear_start_cache(), initial_guess(robot, log, guess_T0=T0_PERT))[1], rep)
        diff_cold = float(np.abs(g_cold.poses - guess.poses).max())
        # its two parts: the start equilibrium (a 400-start multi-start, the same for every lam)
        # and the batched continuation over the set-points
        T = tension_schedule(T0_PERT, log.Tm, log.lam)
        t_start, p_start = timed(lambda: (clear_start_cache(), start_equilibrium(robot, T[0]))[1], rep)
        t_follow, _ = timed(lambda: follow_equilibria(robot, T, p_start, what="guess set-point"), rep)
        # the start equilibrium computed once beforehand (Sec. 4: "this calculation may be done
        # off-line and just once"), given as the start pose: one static solve from it, its
        # stability checked, then the continuation
        t_given, g_given = timed(lambda: initial_guess(robot, log, guess_T0=T0_PERT, start_pose=p_start), rep)
        diff_given = float(np.abs(g_given.poses - guess.poses).max())
        calibrate(robot, log, guess=guess)  # warm-up
        t_solve, res = [], None
        for _ in range(rep):
            res = calibrate(robot, log, guess=guess)
            t_solve.append(res.time_s)
        rows.append(row("eq29_sequential", lam, t_seq))
        rows.append(row("eq29", lam, t_new, max_pose_diff_to_sequential=diff))
        rows.append(row("eq29_cold", lam, t_cold, max_pose_diff_to_sequential=diff_cold))
        rows.append(row("eq29_start", lam, t_start))
        rows.append(row("eq29_follow", lam, t_follow))
        rows.append(row("eq29_given_start", lam, t_given, max_pose_diff_to_sequential=diff_given))
        rows.append(row("solve", lam, t_solve, p0_error=float(np.abs(res.p0 - acq.p0).max()),
                        success=bool(res.answered)))
        medians[lam] = {k: float(np.median(v)) for k, v in
                        (("eq29_sequential", t_seq), ("eq29", t_new), ("eq29_cold", t_cold), ("eq29_start", t_start),
                         ("eq29_follow", t_follow), ("eq29_given_start", t_given), ("solve", t_solve))}
        if lam in SEARCH_LAMBDAS:
            plog = dataclasses.replace(log, tension_unit="permille")
            calibrate(robot, plog, guess="search")  # warm-up
            t_search, sres = timed(lambda: calibrate(robot, plog, guess="search"), rep if lam <= 60 else 3)
            rows.append(row("search", lam, t_search, p0_error=float(np.abs(sres.p0 - acq.p0).max()),
                            success=bool(sres.answered), starts=sres.search.starts,
                            reached_best=sres.search.reached_best))
            medians[lam]["search"] = float(np.median(t_search))
    robot4 = cdprlib.load_robot(ROBOT4)
    acq4 = cdprlib.simulate_acquisition(robot4, [20.0] * 4, [35.0] * 4, 56)
    log4 = dataclasses.replace(acq4.to_log(), tension_unit="permille")
    calibrate(robot4, log4, guess="search")
    t4, r4 = timed(lambda: calibrate(robot4, log4, guess="search"), args.repeat)
    rows.append(row("search_4cables", 56, t4, p0_error=float(np.abs(r4.p0 - acq4.p0).max()),
                    success=bool(r4.answered), starts=r4.search.starts, reached_best=r4.search.reached_best))

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fields = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)

    ratios = {}
    for lam, m in medians.items():
        ratios[f"eq29_over_solve_lam{lam}"] = m["eq29"] / m["solve"]
        ratios[f"sequential_over_batched_lam{lam}"] = m["eq29_sequential"] / m["eq29"]
        ratios[f"sequential_over_solve_lam{lam}"] = m["eq29_sequential"] / m["solve"]
        ratios[f"follow_over_solve_lam{lam}"] = m["eq29_follow"] / m["solve"]
        ratios[f"cold_over_solve_lam{lam}"] = m["eq29_cold"] / m["solve"]
        ratios[f"given_start_over_solve_lam{lam}"] = m["eq29_given_start"] / m["solve"]
    met = {f"eq29_within_{TARGET_RATIO:g}x_solve_lam{lam}": bool(ratios[f"eq29_over_solve_lam{lam}"] <= TARGET_RATIO)
           for lam in medians}
    met.update({f"eq29_cold_within_{TARGET_RATIO:g}x_solve_lam{lam}":
                bool(ratios[f"cold_over_solve_lam{lam}"] <= TARGET_RATIO) for lam in medians})
    met.update({f"eq29_given_start_within_{TARGET_RATIO:g}x_solve_lam{lam}":
                bool(ratios[f"given_start_over_solve_lam{lam}"] <= TARGET_RATIO) for lam in medians})
    met["search_lam60_within_1s"] = bool(medians[60]["search"] <= TARGET_SEARCH_S)
    met["search_4cables_lam56_within_1s"] = bool(float(np.median(t4)) <= TARGET_SEARCH_S)
    meta = {
        "script": "experiments/bench_guess.py",
        "command": " ".join([os.path.basename(sys.executable), "experiments/bench_guess.py", *(argv or sys.argv[1:])]),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "git_commit": code_version()["git"],
        "cdprlib": cdprlib.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "case": {"robot": "data/robots/cablecon2019.toml", "T0": T0, "Tm": TM, "guess_T0": T0_PERT,
                 "lambdas": list(LAMBDAS), "measurements": "ideal",
                 "search_4cables": {"robot": "data/robots/example_4cables.toml", "T0": [20.0] * 4,
                                    "Tm": [35.0] * 4, "lam": 56}},
        "timing": "wall clock, medians; solve = CalibrationResult.time_s (NLLS of Eq. 21 + start pose of Eq. 15); "
                  "search = the whole calibrate(guess='search') call; eq29 = repeated calls in one process (the start "
                  "pose of the multi-start kept by start_equilibrium), eq29_cold = the first call of a process",
        "repeats": {"lam<=372": args.repeat, "lam10002": args.big_repeat, "lam10002_sequential": 1},
        "medians_s": {str(k): v for k, v in medians.items()},
        "search_4cables_lam56_median_s": float(np.median(t4)),
        "ratios": ratios, "targets": {"eq29_over_solve": TARGET_RATIO, "search_lam60_s": TARGET_SEARCH_S},
        "met": met,
        "machine_note": "2 cores shared with other jobs: timings move by tens of percent between runs",
    }
    with open(out.with_suffix(".meta.json"), "w") as fh:
        json.dump(meta, fh, indent=2)
        fh.write("\n")
    print("\nratios (of medians):")
    for k, v in ratios.items():
        print(f"  {k:36s} {v:8.2f}")
    for k, v in met.items():
        print(f"  {k:36s} {'ok' if v else 'MISSED'}")
    print(f"wrote {out} and {out.with_suffix('.meta.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of the self-calibration solve (the timings of Sec. 5.1). Not a test.

Run: ``python experiments/bench_calibration.py [--repeat N] [--dense-max-lambda L] [--routes] [--profile]``

The Sec. 5.1 case: the paper robot, T0 = [40, 40, 40] N, Tm = [80, 80, 80] N, ideal
measurements, the guess of Eq. (29) from T0,pert = [46.6, 23.9, 32.6] N. For each lam in
12, 18, 60, 120, 372 it times ``calibrate(..., guess=guess)`` (``time_s``: the NLLS solve
of Eq. 21 plus the start pose of Eq. 15; the guess is computed once, outside the timing)
for every method x Jacobian:

* ``schur`` (the default arrow-structured solver) with ``analytic``, ``fd-sparse`` and ``fd``;
* ``scipy`` (least_squares, trf) with ``analytic``, ``fd-sparse`` and ``fd``.

Dense finite differences (``fd``) are run up to ``--dense-max-lambda`` (default 120 for
the Schur path and 60 for scipy, whose exact trust-region solver takes an SVD of the dense
Jacobian at every iteration). Medians of ``--repeat`` runs (default 7, at least 5).

BLAS threads: the machine these targets are set for has 2 cores, shared with other jobs.
OpenBLAS's threads then oversubscribe them (the dense scipy run at lam = 60 took 7-17 s
with threads, 2.6 s without), so the script pins BLAS to one thread unless
``--blas-threads`` says otherwise. The Schur path does not call multithreaded BLAS.

``--routes`` also times the alternatives that were measured before choosing the Schur
path's globalization (a Levenberg-Marquardt damping schedule instead of the line search,
and variable projection), at lam = 60 and 372: bench_calibration_routes.csv.
``--profile`` prints where the time of the default path goes (cProfile, lam = 60 and 372).

Writes data/results/bench_calibration.csv (one row per lam, method, Jacobian) and
data/results/bench_calibration.meta.json (parameters, versions, the targets and whether
they were met), and prints a summary.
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
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.calibration import CalibrationProblem, calibrate, initial_guess  # noqa: E402
from cdprlib.studies import code_version  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
T0 = [40.0, 40.0, 40.0]
TM = [80.0, 80.0, 80.0]
T0_PERT = [46.6, 23.9, 32.6]
LAMBDAS = (12, 18, 60, 120, 372)
TARGETS = {
    "analytic_lam60_s": 0.010,
    "analytic_lam372_s": 0.050,
    "growth_372_over_60": 8.0,
    "fd_sparse_over_analytic": 5.0,
}


def bench_case(robot, log, guess, method, jacobian, repeat):
    calibrate(robot, log, guess=guess, method=method, jacobian=jacobian)  # warm-up
    times, res = [], None
    for _ in range(repeat):
        res = calibrate(robot, log, guess=guess, method=method, jacobian=jacobian)
        times.append(res.time_s)
    return times, res


# ------------------------------------------------------------------ alternative routes

def _lm_nielsen(problem, s, P, tol=1e-12, max_iter=500):
    """The Schur elimination with a Levenberg-Marquardt damping schedule (Nielsen's rule)."""
    out = problem.residual_state(s, P)
    r, st = out
    A, B = (problem.A, problem.pose_block(st))
    nfev = njev = 1
    F = 0.5 * float((r * r).sum())
    mu, nu, ns = 1e-3, 2.0, s.size
    Ds = np.einsum("kmi,kmi->i", A, A)
    Dp = np.einsum("kmi,kmi->ki", B, B)
    for _ in range(max_iter):
        U = np.einsum("kmi,kmj->ij", A, A)
        Wt = np.swapaxes(B, 1, 2) @ A
        V = np.swapaxes(B, 1, 2) @ B
        gs, gp = np.einsum("kmi,km->i", A, r), np.einsum("kmi,km->ki", B, r)
        if max(np.abs(gs).max(), np.abs(gp).max()) < tol:
            break
        sol = np.linalg.solve(V + mu * Dp[:, :, None] * np.eye(6), np.concatenate([Wt, gp[:, :, None]], axis=2))
        Y, z = sol[..., :ns], sol[..., ns]
        S = U + mu * np.diag(Ds) - np.einsum("kji,kjl->il", Wt, Y)
        ds = np.linalg.solve(S, -gs + np.einsum("kji,kj->i", Wt, z))
        dp = -z - np.einsum("kij,j->ki", Y, ds)
        pred = 0.5 * (mu * (Ds @ (ds * ds) + (Dp * dp * dp).sum()) - gs @ ds - (gp * dp).sum())
        trial = problem.residual_state(s + ds, P + dp)
        nfev += 1
        rho = -1.0
        if trial is not None:
            Fn = 0.5 * float((trial[0] ** 2).sum())
            rho = (F - Fn) / pred if pred > 0 else -1.0
        if rho > 0:
            s, P, (r, st), F = s + ds, P + dp, trial, Fn
            A, B = (problem.A, problem.pose_block(st))
            njev += 1
            Ds = np.maximum(Ds, np.einsum("kmi,kmi->i", A, A))
            Dp = np.maximum(Dp, np.einsum("kmi,kmi->ki", B, B))
            mu *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
            nu = 2.0
            if math.sqrt(ds @ ds + (dp * dp).sum()) < 1e-12:
                break
        else:
            mu *= nu
            nu *= 2.0
    return s, F, nfev, njev


def _residual_and_blocks(problem, s, P):
    """(r, B) at (s, P): the weighted residual and the pose blocks of Eq. (22)."""
    r, st = problem.residual_state(s, P)
    return r, problem.pose_block(st)


def _varpro(problem, s, P, tol=1e-12, max_outer=60):
    """Variable projection: for fixed (sigma0, l0) the poses solve lam independent problems
    of Eq. (15) (batched Gauss-Newton); the outer Gauss-Newton works on the 2n shared unknowns
    with the projected Jacobian (I - B B^+) A."""
    nev = [0]

    def inner(s, P):
        mu = np.full(P.shape[0], 1e-3)
        r, B = _residual_and_blocks(problem, s, P)
        nev[0] += 1
        f = (r * r).sum(1)
        for _ in range(60):
            V = np.swapaxes(B, 1, 2) @ B
            g = np.einsum("kmi,km->ki", B, r)
            d = np.einsum("kii->ki", V)
            dp = -np.linalg.solve(V + mu[:, None, None] * d[:, :, None] * np.eye(6), g[..., None])[..., 0]
            out = _residual_and_blocks(problem, s, P + dp)
            nev[0] += 1
            rn, Bn = out
            fn = (rn * rn).sum(1)
            acc = fn < f
            P = np.where(acc[:, None], P + dp, P)
            r = np.where(acc[:, None], rn, r)
            B = np.where(acc[:, None, None], Bn, B)
            f = np.where(acc, fn, f)
            mu = np.where(acc, mu / 3, mu * 2)
            if np.abs(dp).max() < 1e-10:
                break
        return P, r, B

    A = problem.A
    mu = 1e-3
    P, r, B = inner(s, P)
    F = 0.5 * float((r * r).sum())
    for _ in range(max_outer):
        V = np.swapaxes(B, 1, 2) @ B
        Jr = A - B @ np.linalg.solve(V, np.swapaxes(B, 1, 2) @ A)
        H = np.einsum("kmi,kmj->ij", Jr, Jr)
        g = np.einsum("kmi,km->i", Jr, r)
        if np.abs(g).max() < tol:
            break
        ds = -np.linalg.solve(H + mu * np.diag(np.diag(H)), g)
        Pp = P - np.linalg.solve(V, np.einsum("kmi,km->ki", B, r + A @ ds)[..., None])[..., 0]
        Pn, rn, Bn = inner(s + ds, Pp)
        Fn = 0.5 * float((rn * rn).sum())
        if Fn < F:
            done = F - Fn < 1e-12 * F or np.abs(ds).max() < 1e-12
            s, P, r, B, F = s + ds, Pn, rn, Bn, Fn
            mu /= 3
            if done:
                break
        else:
            mu *= 2
    return s, F, nev[0], nev[0]


def bench_routes(robot, cases, repeat):
    rows = []
    for lam in (60, 372):
        acq, log, guess = cases[lam]
        problem = CalibrationProblem(robot, log)
        s0, P0 = problem.split_x(guess.x)
        for name, fn in (("schur_line_search", None), ("schur_lm_nielsen", _lm_nielsen), ("variable_projection", _varpro)):
            times = []
            for _ in range(repeat):
                t = time.perf_counter()
                if fn is None:
                    res = calibrate(robot, log, guess=guess)
                    cost, nfev, njev, l0 = res.cost, res.nfev, res.njev, res.l0
                    times.append(res.timings["nlls_s"])
                    continue
                s, cost, nfev, njev = fn(problem, s0.copy(), P0.copy())
                times.append(time.perf_counter() - t)
                l0 = s[3:]
            rows.append({"lam": lam, "route": name, "median_s": float(np.median(times)), "repeats": repeat,
                         "nfev": nfev, "njev": njev, "cost": cost,
                         "l0_error": float(np.abs(np.asarray(l0) - acq.l0).max())})
            r = rows[-1]
            print(f"  route {name:22s} lam {lam:4d}: {r['median_s'] * 1e3:9.2f} ms  nfev {nfev:4d} njev {njev:4d}"
                  f"  cost {cost:.1e}")
    return rows


def profile_default(robot, cases):
    import cProfile
    import io
    import pstats

    for lam in (60, 372):
        acq, log, guess = cases[lam]
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(20):
            calibrate(robot, log, guess=guess)
        pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
        print(f"--- profile, default path, lam = {lam} (20 runs) ---")
        print("\n".join(buf.getvalue().splitlines()[:32]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per case (>= 5; the median is reported)")
    ap.add_argument("--dense-max-lambda", type=int, default=120,
                    help="largest lam for dense finite differences on the Schur path (scipy: min(this, 60))")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads ('default' leaves the environment alone)")
    ap.add_argument("--routes", action="store_true", help="also time the alternative solver routes")
    ap.add_argument("--profile", action="store_true", help="profile the default path")
    ap.add_argument("--out", default=str(ROOT / "data" / "results" / "bench_calibration.csv"))
    args = ap.parse_args(argv)
    if args.repeat < 5:
        ap.error("--repeat must be >= 5 (medians of at least 5 runs)")

    robot = cdprlib.load_robot(ROBOT)
    cases = {}
    for lam in LAMBDAS:
        acq = cdprlib.simulate_acquisition(robot, T0, TM, lam)
        log = acq.to_log()
        cases[lam] = (acq, log, initial_guess(robot, log, guess_T0=T0_PERT))

    rows = []
    for lam in LAMBDAS:
        acq, log, guess = cases[lam]
        for method in ("schur", "scipy"):
            for jacobian in ("analytic", "fd-sparse", "fd"):
                dense_max = args.dense_max_lambda if method == "schur" else min(args.dense_max_lambda, 60)
                if jacobian == "fd" and lam > dense_max:
                    continue
                rep = args.repeat
                times, res = bench_case(robot, log, guess, method, jacobian, rep)
                row = {
                    "lam": lam, "method": method, "jacobian": jacobian,
                    "median_s": float(np.median(times)), "min_s": float(np.min(times)), "max_s": float(np.max(times)),
                    "repeats": rep, "nfev": res.nfev, "njev": res.njev, "cost": res.cost,
                    "p0_error": float(np.abs(res.p0 - acq.p0).max()), "success": bool(res.answered),
                    "unknowns": 6 * lam + 6, "equations": 9 * lam,
                }
                rows.append(row)
                print(f"lam {lam:4d} {method:6s} {jacobian:10s} median {row['median_s'] * 1e3:10.2f} ms"
                      f"  (min {row['min_s'] * 1e3:9.2f})  nfev {res.nfev:3d} njev {res.njev:3d}"
                      f"  cost {res.cost:.1e}  |p0 err| {row['p0_error']:.1e}", flush=True)

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    def t(lam, method="schur", jacobian="analytic"):
        for r in rows:
            if (r["lam"], r["method"], r["jacobian"]) == (lam, method, jacobian):
                return r["median_s"]
        return math.nan

    fd_sparse_ratio = max(t(lam, jacobian="fd-sparse") / t(lam) for lam in LAMBDAS)
    measured = {
        "analytic_lam60_s": t(60),
        "analytic_lam372_s": t(372),
        "growth_372_over_60": t(372) / t(60),
        "fd_sparse_over_analytic": fd_sparse_ratio,
    }
    verdict = {k: bool(measured[k] <= TARGETS[k]) for k in TARGETS}
    ratios = {
        f"dense_fd_over_analytic_lam{lam}_{m}": t(lam, m, "fd") / t(lam)
        for lam in LAMBDAS for m in ("schur", "scipy") if not math.isnan(t(lam, m, "fd"))
    }
    ratios.update({f"scipy_analytic_over_schur_analytic_lam{lam}": t(lam, "scipy") / t(lam) for lam in LAMBDAS})

    routes = []
    if args.routes:
        print("alternative routes (NLLS only):")
        routes = bench_routes(robot, cases, args.repeat)
        rpath = out.with_name(out.stem + "_routes.csv")
        with open(rpath, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(routes[0]))
            w.writeheader()
            w.writerows(routes)

    meta = {
        "script": "experiments/bench_calibration.py",
        "command": " ".join([os.path.basename(sys.executable), "experiments/bench_calibration.py", *(argv or sys.argv[1:])]),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "git_commit": code_version()["git"],
        "cdprlib": cdprlib.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "case": {"robot": "data/robots/cablecon2019.toml", "T0": T0, "Tm": TM, "guess_T0": T0_PERT,
                 "lambdas": list(LAMBDAS), "measurements": "ideal"},
        "timing": "CalibrationResult.time_s (NLLS of Eq. 21 + start pose of Eq. 15; the guess is not timed), "
                  f"median of {args.repeat} runs after one warm-up",
        "targets": TARGETS, "measured": measured, "met": verdict, "ratios": ratios,
        "paper": {"analytic_lam60_s": 2.5, "fd_lam60_s": 16 * 60.0,
                  "note": "MATLAB lsqnonlin on the authors' machine (Sec. 5.2)"},
    }
    with open(out.with_suffix(".meta.json"), "w") as fh:
        json.dump(meta, fh, indent=2)
        fh.write("\n")

    print("\ntargets:")
    for k in TARGETS:
        unit = " s" if k.endswith("_s") else ""
        print(f"  {k:26s} measured {measured[k]:.4g}{unit}  target <= {TARGETS[k]:g}{unit}  "
              f"{'ok' if verdict[k] else 'MISSED'}")
    for k, v in ratios.items():
        print(f"  {k:44s} {v:10.1f}")
    print(f"wrote {out} and {out.with_suffix('.meta.json')}")
    if args.profile:
        profile_default(robot, cases)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Fig. 3 of the paper: solve time and start-pose error of the calibration against lam.

Run: ``python experiments/lambda_sweep.py [--force] [--dense-max-lambda L] [--scipy-dense-max-lambda L]``

The Sec. 5.1 case: the paper robot (``data/robots/cablecon2019.toml``), T0 = [40, 40, 40] N,
Tm = [80, 80, 80] N, ideal measurements, the initial guess of Eq. (29) built from the
perturbed start tension T0,pert = [46.6, 23.9, 32.6] N (the printed 46.9 is a probable
typo, see the errata). For lam = 12, 18, ..., 372 (every multiple of 2n = 6 in the paper's
range) the script simulates the acquisition of Sec. 4, builds the guess once, and times
``calibrate(..., guess=guess)`` (``CalibrationResult.time_s``: the NLLS of Eq. 21 plus the
start pose of Eq. 15; the guess is not timed) for

* ``schur`` (the default arrow-structured solver) with ``analytic``, ``fd-sparse`` and
  dense ``fd`` (the last only up to ``--dense-max-lambda``, default 120);
* ``scipy`` (least_squares, trf; the reference path, closest to MATLAB's lsqnonlin) with
  ``analytic`` and dense ``fd`` (the last only up to ``--scipy-dense-max-lambda``,
  default 60: it takes an SVD of the dense Jacobian at every iteration).

The dense cut-offs keep the whole script near 3-4 minutes (unloaded) on the 2-core machine the book
is built on (dense fd costs grow like lam^1.6 on the Schur path and faster on scipy's);
nothing is measured beyond them. Timings are medians: ``--repeat-fast`` runs (default 5)
after one untimed warm-up for the Schur analytic and fd-sparse cases (a few ms each),
``--repeat`` runs (default 3) for the others. The machine is shared, so absolute times are
noisy; the repeats' minimum and maximum are kept next to the median.

Error: e = p0 - p0,opt (the 6-vector of the paper, m and rad mixed), with the true p0 of
the simulation; |e| is its Euclidean norm. The position and the rotation errors are
written too.

BLAS is pinned to one thread (``--blas-threads``), as in ``bench_calibration.py``: on 2
shared cores, OpenBLAS threads oversubscribe them and make the dense timings erratic.

Resumable: every finished case is appended (with the input digest) to
``data/results/.lambda_sweep.partial.jsonl``; a rerun with the same inputs skips those
cases. At the end ``data/results/lambda_sweep.csv`` is written atomically together with
``lambda_sweep.meta.json`` (experiments/_provenance.py), and the partial file is removed.
A rerun with unchanged inputs returns at once; ``--force`` recomputes.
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
import io  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from tqdm import tqdm  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

import cdprlib  # noqa: E402
from cdprlib.continuation import start_equilibrium  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.paperdata import read_paper_values  # noqa: E402
from cdprlib.rotation import rotation_matrix  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

from _provenance import RESULTS, Provenance  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PAPER_CSV = ROOT / "data" / "paper" / "section5.csv"
NAME = "lambda_sweep"

COLUMNS = [
    "lam", "method", "jacobian", "repeats", "median_s", "min_s", "max_s", "nlls_median_s",
    "nfev", "njev", "iterations", "status", "success", "cost",
    "e_norm", "e_position_m", "e_rotation_rad", "sigma0_error_rad", "l0_error_m",
    "guess_e_norm", "unknowns", "equations", "setup_s",
]


def cases_for(lam, args):
    """(method, jacobian, repeats, warm-up) measured at this lam, in order."""
    out = [("schur", "analytic", args.repeat_fast, True), ("schur", "fd-sparse", args.repeat_fast, True)]
    if lam <= args.dense_max_lambda:
        out.append(("schur", "fd", args.repeat, False))
    out.append(("scipy", "analytic", args.repeat, False))
    if lam <= args.scipy_dense_max_lambda:
        out.append(("scipy", "fd", args.repeat, False))
    return out


def rotation_error(eps_a, eps_b) -> float:
    """Geodesic angle between R(eps_a) and R(eps_b), rad, accurate for tiny angles.

    |R_a - R_b|_F = 2 sqrt(2) sin(theta / 2); the arccos of the trace
    (cdprlib.rotation.rotation_distance) cannot resolve angles below about 1e-8 rad.
    """
    d = np.linalg.norm(rotation_matrix(eps_a) - rotation_matrix(eps_b))
    return float(2.0 * np.arcsin(min(1.0, d / (2.0 * np.sqrt(2.0)))))


def run_case(robot, acq, log, guess, method, jacobian, repeat, warmup):
    if warmup:
        calibrate(robot, log, guess=guess, method=method, jacobian=jacobian)
    times, nlls, res = [], [], None
    for _ in range(repeat):
        res = calibrate(robot, log, guess=guess, method=method, jacobian=jacobian)
        times.append(res.time_s)
        nlls.append(res.timings["nlls_s"])
    e = res.p0 - acq.p0
    return {
        "repeats": repeat, "median_s": float(np.median(times)), "min_s": float(np.min(times)),
        "max_s": float(np.max(times)), "nlls_median_s": float(np.median(nlls)),
        "nfev": int(res.nfev), "njev": int(res.njev), "iterations": int(res.iterations),
        "status": int(res.status), "success": bool(res.answered), "cost": float(res.cost),
        "e_norm": float(np.linalg.norm(e)), "e_position_m": float(np.linalg.norm(e[:3])),
        "e_rotation_rad": rotation_error(res.p0[3:], acq.p0[3:]),
        "sigma0_error_rad": float(np.abs(np.angle(np.exp(1j * (res.sigma0 - acq.sigma0)))).max()),
        "l0_error_m": float(np.abs(res.l0 - acq.l0).max()),
        "guess_e_norm": float(np.linalg.norm(guess.p0 - acq.p0)),
        "unknowns": int(6 * log.lam + 2 * robot.n), "equations": int(log.lam * (6 + robot.n)),
    }


def read_partial(path, digest):
    """Rows already computed with these inputs (lines of another digest are dropped)."""
    done = {}
    try:
        lines = pathlib.Path(path).read_text(encoding="utf-8").splitlines()
    except OSError:
        return done
    for ln in lines:
        try:
            rec = json.loads(ln)
        except ValueError:
            continue  # a line cut short by an interruption
        if rec.get("digest") == digest:
            r = rec["row"]
            done[(r["lam"], r["method"], r["jacobian"])] = r
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lam-min", type=int, default=12)
    ap.add_argument("--lam-max", type=int, default=372)
    ap.add_argument("--lam-step", type=int, default=6)
    ap.add_argument("--repeat-fast", type=int, default=5, help="timed runs of the Schur analytic / fd-sparse cases")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of the other cases (>= 3)")
    ap.add_argument("--dense-max-lambda", type=int, default=120, help="largest lam for dense fd on the Schur path")
    ap.add_argument("--scipy-dense-max-lambda", type=int, default=60, help="largest lam for dense fd on scipy")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads ('default' leaves the environment alone)")
    ap.add_argument("--force", action="store_true", help="recompute even if the results are up to date")
    ap.add_argument("--out", default=str(RESULTS / f"{NAME}.csv"))
    args = ap.parse_args(argv)
    if args.repeat < 3 or args.repeat_fast < 3:
        ap.error("medians need at least 3 runs")

    out = pathlib.Path(args.out)
    prov = Provenance(NAME, script=__file__, data=[ROBOT, PAPER_CSV], params=vars(args),
                      results_dir=out.parent)
    if prov.is_fresh(outputs=[out]) and not args.force:
        return 0
    partial = out.parent / f".{NAME}.partial.jsonl"
    done = {} if args.force else read_partial(partial, prov.digest)
    if args.force and partial.exists():
        partial.unlink()

    pv = read_paper_values(PAPER_CSV)
    T0, Tm, T0_pert = pv["T0"], pv["Tm"], pv["T0_pert"]
    robot = cdprlib.load_robot(ROBOT)
    lams = list(range(args.lam_min, args.lam_max + 1, args.lam_step))
    todo = [(lam, m, j) for lam in lams for (m, j, _, _) in cases_for(lam, args)]
    load0 = os.getloadavg()
    t_start = time.perf_counter()

    # The start equilibria by the multi-start once; every lam then starts from them.
    p0 = start_equilibrium(robot, T0)
    p0_comp = start_equilibrium(robot, T0_pert)
    # one untimed pass of every solver path, so that the first timed case pays no import costs
    acq = cdprlib.simulate_acquisition(robot, T0, Tm, lams[0], start_pose=p0)
    guess = initial_guess(robot, acq.to_log(), guess_T0=T0_pert, start_pose=p0_comp)
    for m in ("schur", "scipy"):
        for j in ("analytic", "fd-sparse", "fd"):
            calibrate(robot, acq.to_log(), guess=guess, method=m, jacobian=j)

    resumed = sum(1 for key in todo if key in done)
    bar = tqdm(total=len(todo), initial=resumed, desc=NAME, unit="case", file=sys.stderr, dynamic_ncols=True)
    with open(partial, "a", encoding="utf-8") as part:
        for lam in lams:
            cases = [c for c in cases_for(lam, args) if (lam, c[0], c[1]) not in done]
            if not cases:
                continue
            ts = time.perf_counter()
            acq = cdprlib.simulate_acquisition(robot, T0, Tm, lam, start_pose=p0)
            log = acq.to_log()
            guess = initial_guess(robot, log, guess_T0=T0_pert, start_pose=p0_comp)
            setup = time.perf_counter() - ts
            for method, jacobian, repeat, warmup in cases:
                bar.set_postfix_str(f"lam {lam} {method} {jacobian}")
                row = {"lam": lam, "method": method, "jacobian": jacobian}
                row.update(run_case(robot, acq, log, guess, method, jacobian, repeat, warmup))
                row["setup_s"] = setup
                done[(lam, method, jacobian)] = row
                part.write(json.dumps({"digest": prov.digest, "row": row}) + "\n")
                part.flush()
                os.fsync(part.fileno())
                bar.update(1)
    bar.close()
    wall = time.perf_counter() - t_start

    rows = [done[key] for key in todo]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out, buf.getvalue())
    bad = [f"{r['lam']} {r['method']} {r['jacobian']}" for r in rows if not r["success"]]
    prov.write_meta(extra={
        "outputs": [out.name],
        "rows": len(rows),
        "wall_s_this_run": wall,
        "cases_resumed": resumed,
        "failed_cases": bad,
        "lambdas": [lams[0], lams[-1], args.lam_step],
        "case": {"robot": "data/robots/cablecon2019.toml", "T0": T0.tolist(), "Tm": Tm.tolist(),
                 "guess_T0": T0_pert.tolist(), "measurements": "ideal"},
        "timing": "CalibrationResult.time_s (NLLS of Eq. 21 + start pose of Eq. 15; the guess is not timed); "
                  "median of the repeats",
        "cpus": os.cpu_count(), "loadavg_start": load0, "loadavg_end": os.getloadavg(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "cdprlib": cdprlib.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
    })
    partial.unlink(missing_ok=True)
    print(f"{NAME}: {len(rows)} cases ({resumed} resumed) in {wall:.0f} s; wrote {out}"
          + (f"; NOT converged: {', '.join(bad)}" if bad else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

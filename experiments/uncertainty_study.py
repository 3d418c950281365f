"""Uncertainty of the calibrated start pose: predicted covariance against Monte Carlo.

Run: ``python experiments/uncertainty_study.py [--workers N | --scheduler ADDR | --serial] [--force]``

The Sec. 5.1 case (the paper's robot, T0 = [40, 40, 40] N, Tm = [80, 80, 80] N, the guess
of Eq. (29) from T0,pert = [46.6, 23.9, 32.6] N) with Gaussian noise on the measured
increments (default dl_std = 0.5 mm, dsigma_std = 1 mrad: assumed values, the paper gives
none). The guess and the ideal acquisition are computed once per lam and worker
(:func:`cdprlib.studies.tasks.monte_carlo_case`); each Monte Carlo task draws the noise from
its seed and calibrates (:func:`cdprlib.studies.tasks.monte_carlo_task`).

Monte Carlo groups (task ids ``group/lam/weighting/scale/rep``):

* ``main``: lam = 60, weights from the noise model, ``--reps`` (default 2000) calibrations;
* ``unweighted``: lam = 60, unweighted as in the paper, ``--reps-unweighted`` (1000);
* ``lam``: lam = 12, 24, 120, 240, 372, weighted, ``--reps-lam`` (400) each;
* ``scale``: lam = 60, weighted, the noise times 0.1, 10 and 30, ``--reps-scale`` (300)
  each: where the linearisation stops holding.

Predictions (in the driver), next to the paper's own experiment (ideal data, unweighted,
one calibration per lam): the linearised covariance of p0 at the truth for every lam,
weighted (F3 weight :data:`cdprlib.noise.F3_WEIGHT`, and the constrained limit) and
unweighted; its dependence on the F3 weight; and, for lam = 60, from the final Jacobian of
one noisy calibration, and the solver's effort on one noisy log for F3 weights 1e2 ... 1e8
(at most 5000 residual evaluations each).

Writes ``data/results/uncertainty_mc.csv`` (one row per calibration),
``data/results/uncertainty_pred.csv`` (one row per prediction) and
``data/results/uncertainty_study.meta.json`` (parameters, input digest, run time, the
noise model). The study directory (resumable parts) is
``data/results/cache/uncertainty_study-<key>/``, the key a digest of the library, the data
files, the task list and the parameters (:func:`mc_key`). Skips when the inputs are unchanged
(``--force`` reruns). With ``--out DIR`` the study and every output go into DIR: only the
default run writes the results the book reads. A locked or damaged study folder is refused
with a one-line error, exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import pathlib
import sys
import time

import numpy as np

import cdprlib
from cdprlib.calibration.evidence import predict_covariance
from cdprlib.calibration.layout import truth_x
from cdprlib.noise import F3_WEIGHT, measurement_weights
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import noisy_log, simulate_acquisition
from cdprlib.calibration import calibrate, initial_guess
from cdprlib.paperdata import read_paper_values
from cdprlib.rotation import rotation_distance
from cdprlib.studies import StudyError, add_study_arguments, atomic_write_text, collect, run_study, study_options
from cdprlib.studies import tasks as study_tasks

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _provenance import RESULTS, ROOT, Provenance, files_digest, library_files, results_dir  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"
LAMBDAS = (12, 24, 60, 120, 240, 372)
SCALES = (0.1, 10.0, 30.0)
F3_SWEEP = (1.0, 10.0, 100.0, 1e3, 1e4, 1e6)
SOLVER_F3 = (1e2, 1e3, 1e4, 1e6, 1e8)
SOLVER_MAX_NFEV = 5_000
COMP = ("x", "y", "z", "phi", "theta", "chi")


def case(args):
    pv = read_paper_values(PAPER)
    return {"robot": str(ROBOT), "T0": pv["T0"].tolist(), "Tm": pv["Tm"].tolist(), "guess_T0": pv["T0_pert"].tolist()}


def build_tasks(args) -> list[dict]:
    base = dict(case(args), tol=args.tol, f3_weight=F3_WEIGHT)
    tasks = []

    def add(group, lam, weighting, scale, reps):
        for r in range(reps):
            tasks.append(dict(base, task_id=f"{group}/{lam}/{weighting}/{scale:g}/{r:05d}", group=group, lam=lam,
                              weighting=weighting, scale=scale, rep=r, dl_std=args.dl_std * scale,
                              dsigma_std=args.dsigma_std * scale))

    add("main", 60, "measurement", 1.0, args.reps)
    add("unweighted", 60, "none", 1.0, args.reps_unweighted)
    for lam in LAMBDAS:
        if lam != 60:
            add("lam", lam, "measurement", 1.0, args.reps_lam)
    for s in SCALES:
        add("scale", 60, "measurement", s, args.reps_scale)
    return tasks


def predictions(args) -> list[dict]:
    """Linearised predictions at the truth (and one at a noisy solution), one row each."""
    c = case(args)
    robot = cdprlib.load_robot(ROBOT)
    model = MeasurementModel(dl_std=args.dl_std, dsigma_std=args.dsigma_std)
    rows = []

    def row(lam, weighting, f3, where, pr, cond=None):
        d = {"lam": lam, "weighting": weighting, "f3_weight": f3, "where": where,
             "rms_position_m": pr.rms_position_error, "rms_angle_rad": pr.rms_angle_error}
        d.update({f"std_{k}": float(v) for k, v in zip(COMP, pr.std_p0)})
        d.update({f"std_sigma0_{i + 1}": float(np.sqrt(pr.cov_s[i, i])) for i in range(robot.n)})
        d.update({f"std_l0_{i + 1}": float(np.sqrt(pr.cov_s[robot.n + i, robot.n + i])) for i in range(robot.n)})
        rows.append(d)

    w = measurement_weights(model, robot.n)
    for lam in LAMBDAS:
        acq = simulate_acquisition(robot, c["T0"], c["Tm"], lam)
        log, x = acq.to_log(), truth_x(acq)
        row(lam, "measurement", F3_WEIGHT, "truth", predict_covariance(robot, log, x, acq.p0, model, w))
        row(lam, "measurement", float("inf"), "truth",
            predict_covariance(robot, log, x, acq.p0, model, w, exact_limit=True))
        row(lam, "none", 1.0, "truth", predict_covariance(robot, log, x, acq.p0, model, None))
        # the paper's experiment: ideal data, unweighted, from the guess of Sec. 5.1
        guess = initial_guess(robot, log, guess_T0=c["guess_T0"])
        ideal = calibrate(robot, log, guess=guess)
        rows.append({"lam": lam, "weighting": "none", "f3_weight": 1.0, "where": "ideal data",
                     "ideal_e_p_m": float(np.linalg.norm(ideal.p0[:3] - acq.p0[:3])),
                     "ideal_e_rot_rad": float(rotation_distance(ideal.p0[3:], acq.p0[3:])),
                     "ideal_success": bool(ideal.answered)})
        if lam == 60:
            for f3 in F3_SWEEP:
                wf = measurement_weights(model, robot.n, f3)
                row(lam, "measurement", f3, "truth (F3 sweep)", predict_covariance(robot, log, x, acq.p0, model, wf))
            # from the final Jacobian of one noisy calibration, at its solution
            res = calibrate(robot, noisy_log(acq, model, 0), guess=guess, weights=w)
            row(lam, "measurement", F3_WEIGHT, "solution (final Jacobian, seed 0)",
                predict_covariance(robot, log, res.x, res.p0, model, w, jac=res.jac))
            # what a large F3 weight does to the solver: one noisy log (seed 0), capped effort
            for f3 in SOLVER_F3:
                t = time.perf_counter()
                r = calibrate(robot, noisy_log(acq, model, 0), guess=guess,
                              weights=measurement_weights(model, robot.n, f3), ftol=args.tol, xtol=args.tol,
                              gtol=args.tol, max_nfev=SOLVER_MAX_NFEV)
                rows.append({"lam": lam, "weighting": "measurement", "f3_weight": f3, "where": "solver",
                             "solver_nfev": int(r.nfev), "solver_success": bool(r.answered),
                             "solver_s": time.perf_counter() - t, "solver_max_nfev": SOLVER_MAX_NFEV})
    return rows


def mc_key(tasks, params) -> str:
    """Name of the Monte Carlo's study directory: what its results depend on, not this script.

    The library, the robot and paper files, the task list and the parameters: editing the
    predictions or the output format of this script keeps the finished calibrations, a
    change of the library or of the tasks starts a new directory.
    """
    h = hashlib.sha256(files_digest(library_files(__file__) + [ROBOT, PAPER]).encode())
    h.update(json.dumps([tasks, params], sort_keys=True).encode())
    return h.hexdigest()[:12]


def _rel(path) -> str:
    path = pathlib.Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def write_csv(path, rows) -> None:
    fields = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n", restval="")
    wr.writeheader()
    for r in rows:
        wr.writerow({k: (f"{v:.7g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dl-std", type=float, default=5e-4, help="std of the cable-length increments, m")
    ap.add_argument("--dsigma-std", type=float, default=1e-3, help="std of the swivel-angle increments, rad")
    ap.add_argument("--reps", type=int, default=2000)
    ap.add_argument("--reps-unweighted", type=int, default=1000)
    ap.add_argument("--reps-lam", type=int, default=400)
    ap.add_argument("--reps-scale", type=int, default=300)
    ap.add_argument("--tol", type=float, default=1e-10, help="ftol = xtol = gtol of each calibration")
    ap.add_argument("--seed", type=int, default=0, help="study seed")
    ap.add_argument("--force", action="store_true", help="rerun even if the inputs are unchanged")
    add_study_arguments(ap, default_out="auto")
    args = ap.parse_args(argv)
    keep = ("dl_std", "dsigma_std", "reps", "reps_unweighted", "reps_lam", "reps_scale", "tol", "seed")
    where = results_dir(args.out, "auto")
    prov = Provenance("uncertainty_study", script=__file__, data=[ROBOT, PAPER],
                      params={k: getattr(args, k) for k in keep}, results_dir=where)
    out_mc, out_pred = where / "uncertainty_mc.csv", where / "uncertainty_pred.csv"
    if prov.is_fresh([out_mc, out_pred]) and not args.force:
        return 0
    tasks = build_tasks(args)
    if str(args.out) == "auto":
        args.out = RESULTS / "cache" / f"uncertainty_study-{mc_key(tasks, {k: getattr(args, k) for k in keep})}"
    t0 = time.perf_counter()
    pred = predictions(args)
    t_pred = time.perf_counter() - t0
    write_csv(out_pred, pred)
    try:
        result = run_study(study_tasks.monte_carlo_task, tasks, params={k: getattr(args, k) for k in keep},
                           seed=args.seed, desc="uncertainty MC", **study_options(args))
        print(result.summary(), file=sys.stderr)
        df = collect(args.out, meta=True)
    except (StudyError, OSError) as exc:
        print(f"uncertainty_study: error: {exc}", file=sys.stderr)
        return 2
    rows = []
    for r in df.itertuples(index=False):
        d = {"group": r.group, "lam": int(r.lam), "weighting": r.weighting, "scale": float(r.scale), "rep": int(r.rep),
             "success": bool(r.success), "nfev": int(r.nfev)}
        d.update({f"e_{k}": float(v) for k, v in zip(COMP, r.e_p0)})
        d.update({f"own_std_{k}": float(v) for k, v in zip(COMP, r.p0_std)})  # the result's own uncertainty
        d["uncertainty_source"] = r.uncertainty_source
        d.update(e_p=float(r.e_p), e_rot=float(r.e_rot), elapsed_s=float(r.elapsed_s))
        rows.append(d)
    write_csv(out_mc, rows)
    prov.write_meta(extra={
        "script": "experiments/uncertainty_study.py",
        "case": case(args) | {"robot": str(ROBOT.relative_to(ROOT))},
        "noise": {"dl_std_m": args.dl_std, "dsigma_std_rad": args.dsigma_std},
        "f3_weight": F3_WEIGHT,
        "lambdas": list(LAMBDAS), "scales": list(SCALES),
        "tasks": result.n_tasks, "ok": result.n_ok, "failed": result.n_failed,
        "calibrations_failed": int((~df["success"].astype(bool)).sum()) if len(df) else None,
        "prediction_s": t_pred, "study_s": result.elapsed_s, "mode": result.mode,
        "study_dir": _rel(args.out),
        "cdprlib": cdprlib.__version__,
    })
    print(f"wrote {_rel(out_mc)} ({len(rows)} rows), {_rel(out_pred)} ({len(pred)} rows)")
    return result.exit_status


if __name__ == "__main__":
    sys.exit(main())

"""Identifiability of the calibration: the spectrum of the Jacobian (22) against lam and the design.

Run: ``python experiments/identifiability_study.py [--workers N | --scheduler ADDR | --serial] [--force]``

For each acquisition design the ideal log is simulated (:func:`cdprlib.design.ideal_log`)
and the Jacobian of Eq. (22) is taken at the solution, which for ideal data is the truth
X* (for the Sec. 4 design at lam = 60 the script also calibrates from the perturbed guess
of Sec. 5.1 and records how far the final Jacobian of the solver is from the one at X*).
Two row scalings: the paper's unweighted problem, and the weights of the noise model
(1/dsigma_std, 1/dl_std, F3 weight :data:`cdprlib.noise.F3_WEIGHT`; default noise
dl_std = 0.5 mm, dsigma_std = 1 mrad). Columns in SI units (m, rad). For each: singular
values, condition number, the weakest direction of X (its shares in sigma^0, l^0, pose
positions and angles), the eigenvalues of the reduced information S on [sigma^0; l^0] and
its weakest eigenvector, and the predicted standard deviations of p0 (weighted).

One task per design (:func:`cdprlib.studies.tasks.design_spectrum_task`); T0 = [40, 40, 40] N:

* ``lam``: the Sec. 4 design (one actuator at a time), Tm = 80 N, lam = 12 ... 372;
* ``Tm``: the Sec. 4 design at lam = 60 with Tm = 50 ... 120 N (80 N is in ``lam``);
* ``order``: the Sec. 4 design at lam = 60 with the actuators in each of the 6 orders;
* ``kind``: other schedules at lam = 60, Tm = 80 N: simultaneous ramps, paired ramps,
  up-only ramps, random set-points (3 seeds).

A design whose equilibria cannot be followed (a fold, an unstable pose) is recorded with
its error. Writes ``data/results/identifiability.csv`` (one row per design and scaling),
``data/results/identifiability.json`` (the same with the singular values) and
``data/results/identifiability.meta.json``; skips when the inputs are unchanged. With
``--out DIR`` the study and every output go into DIR: only the default run writes the
results the book reads. A locked or damaged study folder is refused with a one-line error,
exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import json
import pathlib
import sys

import numpy as np

from cdprlib.studies import StudyError, add_study_arguments, atomic_write_text, collect, run_study, study_options
from cdprlib.studies.tasks import design_spectrum_task

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _provenance import RESULTS, ROOT, Provenance, results_dir  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
LAMBDAS = (12, 24, 36, 60, 120, 240, 372)
TMS = (50.0, 60.0, 70.0, 90.0, 95.0, 100.0, 120.0)
T0 = (40.0, 40.0, 40.0)
T0_PERT = (46.6, 23.9, 32.6)
COMP = ("x", "y", "z", "phi", "theta", "chi")


def build_tasks(args) -> list[dict]:
    base = {"robot": str(ROBOT), "T0": list(T0), "dl_std": args.dl_std, "dsigma_std": args.dsigma_std,
            "guess_T0": list(T0_PERT)}
    tasks = []
    for lam in LAMBDAS:
        tasks.append(dict(base, task_id=f"lam/{lam}", group="lam", kind="one-at-a-time", lam=lam, Tm=80.0,
                          label=f"Sec. 4, lam = {lam}", check_final_jacobian=lam == 60))
    for tm in TMS:
        tasks.append(dict(base, task_id=f"Tm/{tm:g}", group="Tm", kind="one-at-a-time", lam=60, Tm=tm,
                          label=f"Sec. 4, Tm = {tm:g} N"))
    for order in itertools.permutations(range(3)):
        tasks.append(dict(base, task_id="order/" + "".join(str(j + 1) for j in order), group="order",
                          kind="one-at-a-time", lam=60, Tm=80.0, order=list(order),
                          label="order " + "-".join(str(j + 1) for j in order)))
    for kind in ("simultaneous", "pairs", "up-only"):
        tasks.append(dict(base, task_id=f"kind/{kind}", group="kind", kind=kind, lam=60, Tm=80.0, label=kind))
    for s in range(3):
        tasks.append(dict(base, task_id=f"kind/random-{s}", group="kind", kind="random", lam=60, Tm=80.0,
                          design_seed=s, label=f"random set-points (seed {s})"))
    return tasks


def main(argv=None) -> int:

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dl-std", type=float, default=5e-4, help="std of the cable-length increments, m")
    ap.add_argument("--dsigma-std", type=float, default=1e-3, help="std of the swivel-angle increments, rad")
    ap.add_argument("--force", action="store_true", help="rerun even if the inputs are unchanged")
    add_study_arguments(ap, default_out="auto")
    args = ap.parse_args(argv)
    keep = {"dl_std": args.dl_std, "dsigma_std": args.dsigma_std}
    where = results_dir(args.out, "auto")
    prov = Provenance("identifiability", script=__file__, data=[ROBOT], params=keep, results_dir=where)
    out_csv, out_json = where / "identifiability.csv", where / "identifiability.json"
    if prov.is_fresh([out_csv, out_json]) and not args.force:
        return 0
    if str(args.out) == "auto":
        args.out = RESULTS / "cache" / f"identifiability-{prov.digest[:12]}"
    tasks = build_tasks(args)
    try:
        result = run_study(design_spectrum_task, tasks, params=keep, desc="identifiability", **study_options(args))
        print(result.summary(), file=sys.stderr)
        df = collect(args.out)
    except (StudyError, OSError) as exc:
        print(f"identifiability_study: error: {exc}", file=sys.stderr)
        return 2
    records, rows = [], []
    for r in df.to_dict("records"):
        rec = {k: r[k] for k in ("task_id", "group", "kind", "lam", "Tm", "label", "feasible", "error")}
        for k in ("order", "design_seed", "travel_m", "travel_rad", "final_jacobian_rel_diff"):
            v = r.get(k)
            rec[k] = None if (v is None or (isinstance(v, float) and np.isnan(v))) else v
        for name in ("unweighted", "weighted"):
            sp = r.get(name)
            if not isinstance(sp, dict):
                continue
            rec[name] = sp
            row = {k: rec[k] for k in ("task_id", "group", "kind", "lam", "Tm", "label")}
            row.update(scaling=name, condition=sp["condition"], sv_max=sp["singular_values"][0],
                       sv_min=sp["singular_values"][-1], S_condition=sp["S_condition"],
                       S_min=sp["S_eigenvalues"][0], S_max=sp["S_eigenvalues"][-1],
                       rms_position_m=sp["rms_position_m"], rms_angle_rad=sp["rms_angle_rad"],
                       position_axis_std_m=sp["position_axis_std_m"])
            row.update({f"weakest_{k}": v for k, v in sp["weakest_parts"].items()})
            row.update({f"std_{c}": v for c, v in zip(COMP, sp["std_p0"])})
            row.update({f"S_weakest_{i}": v for i, v in enumerate(sp["S_weakest"])})
            rows.append(row)
        records.append(rec)
    infeasible = [{k: r[k] for k in ("task_id", "label", "error")} for r in records if not r["feasible"]]
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow({k: (f"{v:.7g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(out_csv, buf.getvalue())
    atomic_write_text(out_json, json.dumps({"designs": records}, indent=1) + "\n")
    prov.write_meta(extra={"script": "experiments/identifiability_study.py", "tasks": result.n_tasks,
                           "ok": result.n_ok, "infeasible": infeasible, "study_s": result.elapsed_s,
                           "mode": result.mode, "T0_N": list(T0), "guess_T0_N": list(T0_PERT)})
    print(f"wrote {out_csv} ({len(rows)} rows) and {out_json.name}")
    return result.exit_status


if __name__ == "__main__":
    sys.exit(main())

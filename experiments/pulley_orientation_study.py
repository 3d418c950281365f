"""Swivel-pulley orientation against conditioning and Monte Carlo error.

The paper's robot and acquisition (T0 = 40 N, Tm = 80 N, lam = 60) with the pulley frames
of Table 1 turned in their own axes (:mod:`cdprlib.design`: tilt alpha of k about i, beta
about j, spin gamma of i, j about k; D_i fixed). Noise: encoder level,
:data:`cdprlib.studies.tasks.ENCODER_NOISE` (2 pi / 2**16 rad on each Delta sigma*, 10 um on each
Delta l*). Four stages, each a :func:`cdprlib.studies.run_study` (resumable) in
``data/results/pulley_orientation/<stage>/``:

1. ``spin``: gamma on all pulleys (four values): p0, poses and kappa unchanged, sigma0
   shifted by -gamma (the same noisy logs calibrated with both robots);
2. ``sweep``: one pulley at a time, (alpha, beta) on a grid of ``--grid`` values in
   [-``--max-tilt``, ``--max-tilt``] deg, the conditioning at the true solution and a small
   Monte Carlo (``--sweep-reps`` noisy calibrations) per orientation;
3. ``search``: Nelder-Mead over the six tilts on log10 kappa, from the paper's frames and
   from the best single-pulley tilts combined, with a cable-to-axis clearance of at least
   ``--min-clearance`` deg (:data:`cdprlib.design.MIN_CLEARANCE`) everywhere in the
   acquisition; one more search without the clearance shows where the metric alone leads;
4. ``confirm``: a larger Monte Carlo (``--confirm-reps``) on the paper's frames and on the
   best orientation found.

Outputs: ``data/results/pulley_orientation.csv`` (stages 1-2, one row per orientation),
``data/results/pulley_orientation.json`` (stages 1, 3, 4) and
``data/results/pulley_orientation.meta.json`` (provenance; the script returns at once when
its inputs are unchanged, ``--force`` reruns). A stage folder of other inputs is replaced,
under the stage's lock, never while another run holds it; a locked or damaged folder is
refused with a one-line error, exit status 2. With ``--out DIR`` every output goes into
DIR (the stages and the CSV, JSON and meta files): only the default run writes the results
the book reads.

Run: ``python experiments/pulley_orientation_study.py --workers 2``. Sized for at most
5 min on two shared cores: 145 sweep orientations x 10 draws, two searches of 100
evaluations and one of 50, 3 x 240 draws for the confirmation (measured times in the
meta file).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _provenance import RESULTS, Provenance, results_dir  # noqa: E402

import cdprlib  # noqa: E402
from cdprlib import design  # noqa: E402
from cdprlib.studies import (  # noqa: E402
    StudyError, add_study_arguments, atomic_write_text, collect, run_study, study_options)
from cdprlib.studies import tasks as study_tasks  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
NAME = "pulley_orientation"
STUDY_KEYS = ("grid", "max_tilt", "sweep_reps", "confirm_reps", "confirm_tasks", "maxfev", "min_clearance",
              "seed", "lam")


def _run(fn, tasks, root, stage, prov, args, desc):
    """One stage in ``root/stage``; a folder of other inputs is replaced (by the runner, under its lock)."""
    opts = study_options(args)
    opts["out_dir"] = root / stage
    res = run_study(fn, tasks, params={"input_digest": prov.digest}, seed=args.seed, desc=desc, replace=True,
                    **opts)
    print(f"{stage}: {res.summary()}", file=sys.stderr)
    if not res.complete:
        raise SystemExit(f"{stage}: {res.n_tasks - res.n_ok} tasks without a result")
    return collect(opts["out_dir"])


def main(argv=None) -> int:
    try:
        return _main(argv)
    except (StudyError, OSError) as exc:  # a locked or damaged stage folder: one line, no traceback
        print(f"{NAME}: error: {exc}", file=sys.stderr)
        return 2


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=7, help="tilt values per axis in the sweep (odd: includes 0)")
    ap.add_argument("--max-tilt", type=float, default=60.0, help="largest tilt of the sweep and the search, deg")
    ap.add_argument("--sweep-reps", type=int, default=10, help="noisy calibrations per sweep orientation")
    ap.add_argument("--confirm-reps", type=int, default=240, help="noisy calibrations per confirmed orientation")
    ap.add_argument("--confirm-tasks", type=int, default=4, help="tasks the confirmation is split into")
    ap.add_argument("--maxfev", type=int, default=100,
                    help="evaluations per constrained Nelder-Mead search (half of it for the unconstrained one)")
    ap.add_argument("--min-clearance", type=float, default=math.degrees(design.MIN_CLEARANCE),
                    help="smallest cable-to-swivel-axis angle allowed in the search, deg")
    ap.add_argument("--lam", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0, help="study seed")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    add_study_arguments(ap, default_out=RESULTS / NAME)
    args = ap.parse_args(argv)

    where = results_dir(args.out, RESULTS / NAME)
    csv_out, json_out = where / f"{NAME}.csv", where / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, data=[ROBOT], params={k: getattr(args, k) for k in STUDY_KEYS},
                      results_dir=where)
    if not args.force and prov.is_fresh([csv_out, json_out]):
        return 0
    t_start = time.perf_counter()
    root = pathlib.Path(args.out)
    base = {"robot": str(ROBOT.relative_to(ROOT)), "lam": args.lam}
    timings = {}

    # 1. spin of i, j about k
    t = time.perf_counter()
    gammas = [math.radians(g) for g in (-90.0, -30.0, 45.0, 150.0)]
    spin_tasks = [dict(base, task_id=f"spin{k}", gamma=[g, -0.5 * g, 0.25 * g + 0.3], reps=5)
                  for k, g in enumerate(gammas)]
    spin = _run(study_tasks.spin_task, spin_tasks, root, "spin", prov, args, "spin about k")
    timings["spin_s"] = time.perf_counter() - t

    # 2. one pulley at a time
    t = time.perf_counter()
    vals = np.radians(np.linspace(-args.max_tilt, args.max_tilt, args.grid))
    tasks = [dict(base, task_id="paper", pulley=0, alpha=0.0, beta=0.0, angles=np.zeros((3, 3)).tolist(),
                  reps=args.sweep_reps)]
    for i in range(3):
        for a in vals:
            for b in vals:
                if a == 0 and b == 0:
                    continue
                ang = np.zeros((3, 3))
                ang[i, :2] = a, b
                tasks.append(dict(base, task_id=f"p{i + 1}_{math.degrees(a):+.0f}_{math.degrees(b):+.0f}",
                                  pulley=i + 1, alpha=float(a), beta=float(b), angles=ang.tolist(),
                                  reps=args.sweep_reps))
    sweep = _run(study_tasks.orientation_task, tasks, root, "sweep", prov, args, "single-pulley sweep")
    timings["sweep_s"] = time.perf_counter() - t

    # 3. joint search: start from the paper's frames and from the best single-pulley tilts
    t = time.perf_counter()
    clear = math.radians(args.min_clearance)
    feas = sweep[sweep["ok"]].copy()
    feas["clear_min"] = [min(c) for c in feas["clearance"]]
    feas = feas[feas["clear_min"] >= clear]
    combo = np.zeros((3, 2))
    for i in range(3):
        rows = feas[(feas["pulley"] == i + 1) | (feas["task_id"] == "paper")]
        best = rows.loc[rows["kappa"].idxmin()]
        combo[i] = (best["alpha"], best["beta"]) if best["task_id"] != "paper" else (0.0, 0.0)
    search_base = dict(base, bound=math.radians(max(args.max_tilt, 75.0)), maxfev=args.maxfev, step=math.radians(15))
    search_tasks = [
        dict(search_base, task_id="from_paper", start=np.zeros((3, 2)).tolist(), key="kappa", min_clearance=clear),
        dict(search_base, task_id="from_sweep", start=combo.tolist(), key="kappa", min_clearance=clear),
        dict(search_base, task_id="unconstrained", start=np.zeros((3, 2)).tolist(), key="kappa", min_clearance=0.0,
             maxfev=max(1, args.maxfev // 2)),
    ]
    search = _run(study_tasks.optimise_task, search_tasks, root, "search", prov, args, "joint search")
    timings["search_s"] = time.perf_counter() - t
    cons = search[search["task_id"] != "unconstrained"]
    best_row = cons.loc[cons["log10_value"].idxmin()]
    best_tilts = np.array(best_row["tilts"])

    # 4. Monte Carlo confirmation, paper vs best
    t = time.perf_counter()
    conf_tasks = []
    for label, tilts in (("paper", np.zeros((3, 2))), ("best", best_tilts), ("sweep_combo", combo)):
        ang = np.concatenate([tilts, np.zeros((3, 1))], axis=1)
        for k in range(args.confirm_tasks):
            conf_tasks.append(dict(base, task_id=f"{label}_{k}", label=label, angles=ang.tolist(),
                                   reps=int(math.ceil(args.confirm_reps / args.confirm_tasks))))
    conf = _run(study_tasks.orientation_task, conf_tasks, root, "confirm", prov, args, "Monte Carlo confirmation")
    timings["confirm_s"] = time.perf_counter() - t

    # the per-draw errors are not kept by the task; pool the task statistics
    confirm = {}
    for label, g in conf.groupby("label"):
        g = g[g["ok"]]
        first = g.iloc[0]
        confirm[label] = {
            "kappa": float(first["kappa"]), "smin": float(first["smin"]), "p0_std": float(first["p0_std"]),
            "clearance": list(first["clearance"]), "sigma_range": list(first["sigma_range"]),
            "margin_min": float(first["margin_min"]), "p0": list(first["p0"]),
            "reps": int(g["mc_reps"].sum()), "success": int(g["mc_success"].sum()),
            # median of the task medians (each of an equal number of draws) and the pooled RMS
            "ep_median": float(np.median(g["ep_median"])),
            "ep_rms": float(np.sqrt(np.average(g["ep_rms"] ** 2, weights=g["mc_success"]))),
            "ep_p90": float(np.median(g["ep_p90"])),
            "ea_median": float(np.median(g["ea_median"])),
        }

    # outputs
    keep = ["task_id", "pulley", "alpha", "beta", "ok", "error", "kappa", "smin", "p0_std", "p0_std_angle",
            "margin_min", "mc_reps", "mc_success", "ep_median", "ep_p90", "ep_rms", "ea_median"]
    df = sweep[[c for c in keep if c in sweep.columns]].copy()
    for j in range(3):
        df[f"clearance_{j + 1}"] = [c[j] if isinstance(c, list) else np.nan for c in sweep["clearance"]]
        df[f"sigma_range_{j + 1}"] = [c[j] if isinstance(c, list) else np.nan for c in sweep["sigma_range"]]
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    summary = {
        "noise": study_tasks.ENCODER_NOISE.to_json(),
        "T0": [40.0, 40.0, 40.0], "Tm": [80.0, 80.0, 80.0], "lam": args.lam,
        "spin": spin[["task_id", "dp0", "dposes", "dsigma0_shift", "dlog", "kappa", "kappa_turned",
                      "p0_std", "p0_std_turned"]].to_dict(orient="records"),
        "spin_gamma": [t["gamma"] for t in spin_tasks],
        "sweep_combo": combo.tolist(),
        "search": search[["task_id", "tilts", "log10_value", "nfev", "history", "metric", "search_s"]]
        .to_dict(orient="records"),
        "best": {"task_id": best_row["task_id"], "tilts": best_tilts.tolist(),
                 "frames": design.rotate_pulleys(cdprlib.load_robot(ROBOT), best_tilts).frames.tolist()},
        "min_clearance": clear,
        "confirm": confirm,
        "timings_s": timings,
    }
    atomic_write_text(json_out, json.dumps(summary, indent=1, default=float, allow_nan=True) + "\n")
    total = time.perf_counter() - t_start
    prov.write_meta(extra={"outputs": [csv_out.name, json_out.name], "elapsed_s": total, "timings_s": timings,
                           "workers": args.workers, "scheduler": args.scheduler})
    print(f"{NAME}: wrote {csv_out.name}, {json_out.name} in {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

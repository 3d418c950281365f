"""Convergence basin of the calibration against the start-tension error of the guess.

The paper's robot and acquisition (T0 = 40 N, Tm = 80 N, lam = 60, ideal measurements: the
basin, not the noise, is studied). The guess assumes the start tension T0 (1 + delta),
delta_i ~ U(-s, s) independently per cable, for growing bounds s (``--sizes``, ``--reps``
draws each), plus the paper's own T0,pert = [46.6, 23.9, 32.6] N as one fixed delta. Three
guess strategies are run on every draw (:func:`cdprlib.studies.tasks.basin_task`):

* ``eq29``: the paper's Eq. (29), the schedule rebuilt from the assumed T0 up to Tm and
  followed by continuation (how Sec. 5.1 builds its guess);
* ``static``: p_0,comp for the assumed T0, every p_k set to it (no continuation);
* ``setpoints``: the log's own set-points scaled by (1 + delta), followed by continuation.

A run counts as a success when the solver reports success and |P0 - P0,true| < 1 mm
(:data:`cdprlib.studies.tasks.SUCCESS_TOL`); a guess that cannot be built (no unique stable start
equilibrium for the assumed tension, or a lost continuation) counts as a failure and is
reported separately.

Outputs: ``data/results/convergence_basin.csv`` (one row per draw and strategy),
``data/results/convergence_basin.meta.json`` (provenance; the script returns at once when
its inputs are unchanged, ``--force`` reruns); the study directory
``data/results/convergence_basin/`` (resumable; a folder of other inputs is replaced, under
the study's lock, never while another run holds it). With ``--out DIR`` every output goes
into DIR (the study and ``convergence_basin.csv``, ``.meta.json``): only the default run
writes the results the book reads. A study folder that is locked or damaged is refused
with a one-line error, exit status 2.

Run: ``python experiments/convergence_basin_study.py --workers 2`` (about 2 min on two
shared cores with the defaults).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _provenance import RESULTS, Provenance, results_dir  # noqa: E402

from cdprlib import design  # noqa: E402
from cdprlib.studies import (  # noqa: E402
    StudyError, add_study_arguments, atomic_write_text, collect, run_study, study_options)
from cdprlib.studies import tasks as study_tasks  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
NAME = "convergence_basin"
T0 = [40.0, 40.0, 40.0]
T0_PERT = [46.6, 23.9, 32.6]
STUDY_KEYS = ("sizes", "reps", "seed", "lam")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9],
                    help="bounds s of the relative start-tension error delta_i ~ U(-s, s)")
    ap.add_argument("--reps", type=int, default=20, help="draws of delta per size")
    ap.add_argument("--lam", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0, help="study seed")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    add_study_arguments(ap, default_out=RESULTS / NAME)
    args = ap.parse_args(argv)

    where = results_dir(args.out, RESULTS / NAME)
    csv_out = where / f"{NAME}.csv"
    prov = Provenance(NAME, script=__file__, data=[ROBOT], params={k: getattr(args, k) for k in STUDY_KEYS},
                      results_dir=where)
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    t0 = time.perf_counter()
    base = {"robot": str(ROBOT.relative_to(ROOT)), "lam": args.lam, "strategies": list(design.GUESS_STRATEGIES)}
    tasks = [dict(base, task_id="paper_T0pert", size=None, delta=[t / T - 1.0 for t, T in zip(T0_PERT, T0)])]
    tasks += [dict(base, task_id=f"s{s:g}_{r}", size=s) for s in args.sizes for r in range(args.reps)]

    opts = study_options(args)
    out_dir = pathlib.Path(opts["out_dir"])
    try:  # results of other inputs are never resumed: replaced, under the lock
        res = run_study(study_tasks.basin_task, tasks, params={"input_digest": prov.digest}, seed=args.seed,
                        desc="convergence basin", replace=True, **opts)
        print(res.summary(), file=sys.stderr)
        if not res.complete:
            return res.exit_status
        df = collect(out_dir)
    except (StudyError, OSError) as exc:
        print(f"{NAME}: error: {exc}", file=sys.stderr)
        return 2

    rows = []
    for _, r in df.iterrows():
        for s in design.GUESS_STRATEGIES:
            rows.append({
                "task_id": r["task_id"], "size": r["size"], "delta_1": r["delta"][0], "delta_2": r["delta"][1],
                "delta_3": r["delta"][2], "delta_max": r["delta_max"], "strategy": s,
                "guess_ok": r[f"{s}.guess_ok"], "solver_success": r[f"{s}.success"], "ok": r[f"{s}.ok"],
                "ep": r[f"{s}.ep"], "guess_ep": r[f"{s}.guess_ep"], "nfev": r[f"{s}.nfev"],
                "error": r[f"{s}.error"],
            })
    out = pd.DataFrame(rows)
    atomic_write_text(csv_out, out.to_csv(index=False, float_format="%.9g"))
    elapsed = time.perf_counter() - t0
    prov.write_meta(extra={"outputs": [csv_out.name], "rows": len(out), "elapsed_s": elapsed,
                           "success_tol_m": study_tasks.SUCCESS_TOL, "T0": T0, "T0_pert": T0_PERT,
                           "workers": args.workers, "scheduler": args.scheduler})
    print(f"{NAME}: wrote {csv_out.name} ({len(out)} rows) in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Recovery of the start pose by the tension-free search (``calibrate(..., guess="search")``).

Two robots, each with an ideal (noise-free) simulated log of Sec. 4:

* the paper's robot (data/robots/cablecon2019.toml), T0 = [40, 40, 40] N, Tm = [80, 80, 80] N,
  lam = 60;
* the 4-cable example (data/robots/example_4cables.toml), T0 = [20, 20, 20, 20] N,
  Tm = [35, 35, 35, 35] N, lam = 56 (60 is not a multiple of 2n = 8; 56 is the nearest
  below).

For each robot the log is simulated once (ideal measurements have no random draw), and
``calibrate(robot, log, guess="search", seed=s)`` is run for the search seeds s = 0 ..
``--seeds`` - 1 (default 100) with the default number of starts. A seed recovers the truth
when the calibrated p0 is within 1e-8 (max over the coordinates, m and rad) of the true one.
The search reads no tension: the logs are given ``tension_unit = "permille"`` here, so that
a search that touched the T columns could not pass for one that does not.

Outputs: ``data/results/search_recovery.csv`` (one row per robot and seed: the error, the
search's summary, the time of the guess and of the whole call) and
``data/results/search_recovery.meta.json`` (provenance; the counts per robot; the script
returns at once when its inputs are unchanged, ``--force`` reruns). Times are of one run
on a machine of 2 shared cores: indicative only (experiments/bench_guess.py measures them
with repeats).

Run: ``python experiments/search_recovery.py`` (about 2-3 min).
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _cases import ROBOTS  # noqa: E402
from _provenance import RESULTS, Provenance  # noqa: E402

import cdprlib  # noqa: E402
from cdprlib.calibration import SEARCH_STARTS, calibrate  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "search_recovery"
CASES = ROBOTS
#: The calibrated p0 recovers the truth when within this (max over the coordinates, m and rad).
RECOVERY_TOL = 1e-8


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="search seeds per robot (0 .. seeds - 1)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    csv_out = RESULTS / f"{NAME}.csv"
    prov = Provenance(NAME, script=__file__, data=[c[0] for c in CASES.values()], params={"seeds": args.seeds})
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    t_all = time.perf_counter()
    rows = []
    counts = {}
    for name, (path, T0, Tm, lam) in CASES.items():
        robot = cdprlib.load_robot(path)
        acq = cdprlib.simulate_acquisition(robot, T0, Tm, lam)
        log = dataclasses.replace(acq.to_log(), tension_unit="permille")
        ok = 0
        for seed in range(args.seeds):
            t = time.perf_counter()
            res = calibrate(robot, log, guess="search", seed=seed)
            elapsed = time.perf_counter() - t
            err = float(np.abs(res.p0 - acq.p0).max()) if res.answered else float("nan")
            good = bool(res.answered and err < RECOVERY_TOL)
            ok += good
            sm = res.search
            rows.append({"robot": name, "lam": lam, "seed": seed, "recovered": good, "p0_error": err,
                         "success": bool(res.answered), "cost": res.cost, **{f"search_{k}": v for k, v in
                                                                            sm.to_json().items() if k != "seed"},
                         "guess_s": res.timings["guess_s"], "total_s": elapsed})
            print(f"{name} seed {seed:3d}: {'ok ' if good else 'MISS'} |p0 err| {err:.1e}, "
                  f"{sm.reached_best}/{sm.starts} starts reached it, {elapsed * 1e3:.0f} ms", flush=True)
        counts[name] = {"recovered": ok, "seeds": args.seeds}
    df = pd.DataFrame(rows)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={
        "outputs": [csv_out.name], "rows": len(df), "elapsed_s": elapsed, "starts": SEARCH_STARTS,
        "recovery_tol": RECOVERY_TOL, "recovered": counts,
        "cases": {k: {"robot": str(v[0].relative_to(ROOT)), "T0": v[1], "Tm": v[2], "lam": v[3]}
                  for k, v in CASES.items()},
        "median_total_s": {k: float(df.loc[df.robot == k, "total_s"].median()) for k in CASES},
        "machine_note": "2 shared cores; times of single runs, indicative only"})
    for k, c in counts.items():
        print(f"{NAME}: {k}: recovered {c['recovered']} / {c['seeds']}")
    print(f"{NAME}: wrote {csv_out.name} ({len(df)} rows) in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The equilibria of Sec. 5.1 that the book shows: every equilibrium for the start tensions.

The paper's robot (data/robots/cablecon2019.toml, Table 1 corrected) and the same robot
with Table 1 as printed (data/robots/cablecon2019_as_printed.toml); the tensions of
data/paper/section5.csv. Every search is ``cdprlib.static_equilibria(robot, T,
starts=..., seed=0)`` (stable equilibria first). Three parts:

* ``cases``: all equilibria for T0, T0,pert and T0,pert as printed (corrected robot) and
  for T0 (printed robot), with 4000 starts (the equilibria, model, acquisition and
  experiments chapters, and the reproduction summary);
* ``T1_scan``: the stable equilibrium (exactly one, else the script fails) for the first
  component of T0,pert from T0,pert_1 - 0.6 N to T0,pert,printed_1 + 0.6 N in steps of
  0.1 N, the other two as printed, 200 starts each (the equilibria chapter's erratum);
* ``table2``: at each measured start pose of Table 2 (data/paper/table2.csv, the erratum
  column applied, mm and deg made m and rad), the tensions of Eq. (12), the equilibrium
  that ``solve_static`` reaches for them from that pose, and every equilibrium for them,
  400 starts (the experiments chapter).

Each equilibrium is written with every field of ``cdprlib.Equilibrium`` (pose (6,) m and
rad, l and sigma (n,) m and rad, tension (n,) N, residual_max, stability flags and margins,
eigenvalues (6,), potential J), as JSON numbers that read back bit for bit.

Outputs: ``data/results/start_equilibria.json`` and ``start_equilibria.meta.json``
(provenance; the counts per case; the script returns at once when its inputs are
unchanged, ``--force`` reruns).

Run: ``python experiments/start_equilibria.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _provenance import RESULTS, Provenance  # noqa: E402

import cdprlib  # noqa: E402
from cdprlib.paperdata import read_paper_table, read_paper_values  # noqa: E402
from cdprlib.statics import tensions  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "start_equilibria"
ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
ROBOT_PRINTED = ROOT / "data" / "robots" / "cablecon2019_as_printed.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"
TABLE2 = ROOT / "data" / "paper" / "table2.csv"
#: (robot: "corrected" or "printed", tension quantity of section5.csv) of each case
CASES = {"T0": ("corrected", "T0"), "T0_pert": ("corrected", "T0_pert"),
         "T0_pert_printed": ("corrected", "T0_pert_printed"), "printed_robot_T0": ("printed", "T0")}
#: step (N) and half-margin (steps) of the scan of T0,pert's first component, and its starts
SCAN_STEP, SCAN_MARGIN, SCAN_STARTS = 0.1, 6, 200
TABLE2_STARTS = 400


def equilibrium_json(e: cdprlib.Equilibrium) -> dict:
    """Every field of an Equilibrium, as JSON (``Equilibrium(**...)`` rebuilds it, arrays as lists)."""
    return {**e.to_json(), "tension": e.tension.tolist(), "eigenvalues": e.eigenvalues.tolist()}


def the_stable_one(eqs, what: str) -> cdprlib.Equilibrium:
    """The one stable equilibrium of ``eqs``; a RuntimeError unless there is exactly one."""
    stable = [e for e in eqs if e.stable]
    if len(stable) != 1:
        raise RuntimeError(f"{what}: expected exactly one stable equilibrium, found {len(stable)}")
    return stable[0]


def t1_scan(robot, pv, seed: int) -> dict:
    """The stable equilibrium as the first component of T0,pert moves past the printed value."""
    tp, tp_pr = pv["T0_pert"], pv["T0_pert_printed"]
    t1 = np.round(np.arange(tp[0] - SCAN_MARGIN * SCAN_STEP, tp_pr[0] + (SCAN_MARGIN + 0.1) * SCAN_STEP,
                            SCAN_STEP), 1)
    stable = [the_stable_one(cdprlib.static_equilibria(robot, np.array([t, *tp[1:]]), starts=SCAN_STARTS,
                                                        seed=seed), f"T1 = {t} N")
              for t in t1]
    return {"step_N": SCAN_STEP, "starts": SCAN_STARTS, "seed": seed, "T1": t1.tolist(),
            "stable": [equilibrium_json(e) for e in stable]}


def table2_start_poses(path) -> dict[int, np.ndarray]:
    """{experiment: measured start pose (6,), m and rad} of Table 2, the erratum column applied."""
    mmdeg: dict[int, list[float]] = {}
    for row in read_paper_table(path):
        if row["quantity"] == "p0":
            erratum = (row.get("erratum") or "").strip()
            mmdeg.setdefault(int(row["experiment"]), []).append(float(erratum) if erratum else float(row["value"]))
    return {e: np.concatenate([np.asarray(p[:3], float) / 1e3, np.radians(np.asarray(p[3:], float))])
            for e, p in sorted(mmdeg.items())}


def table2_equilibria(robot, seed: int) -> dict:
    """At each measured start pose q: T of Eq. (12), solve_static's equilibrium from q, all equilibria."""
    out = []
    for exp, q in table2_start_poses(TABLE2).items():
        T12 = np.ravel(tensions(robot, cdprlib.inverse_kinematics(robot, q)))
        sol = cdprlib.solve_static(robot, T12, q[None])
        eqs = cdprlib.static_equilibria(robot, T12, starts=TABLE2_STARTS, seed=seed)
        out.append({"experiment": exp, "pose": q.tolist(), "T12": T12.tolist(), "nearest": sol.poses[0].tolist(),
                    "nearest_converged": bool(sol.converged[0]), "equilibria": [equilibrium_json(e) for e in eqs]})
    return {"starts": TABLE2_STARTS, "seed": seed, "experiments": out}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=4000, help="multi-start size of the cases")
    ap.add_argument("--seed", type=int, default=0, help="seed of every multi-start")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    out = RESULTS / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, data=[ROBOT, ROBOT_PRINTED, PAPER, TABLE2],
                      params={"starts": args.starts, "seed": args.seed})
    if not args.force and prov.is_fresh([out]):
        return 0
    t_all = time.perf_counter()
    robots = {"corrected": cdprlib.load_robot(ROBOT), "printed": cdprlib.load_robot(ROBOT_PRINTED)}
    files = {"corrected": ROBOT, "printed": ROBOT_PRINTED}
    pv = read_paper_values(PAPER)
    cases = {}
    for name, (which, tkey) in CASES.items():
        eqs = cdprlib.static_equilibria(robots[which], pv[tkey], starts=args.starts, seed=args.seed)
        the_stable_one(eqs, name)
        cases[name] = {"robot": str(files[which].relative_to(ROOT)), "tension": tkey, "T": pv[tkey].tolist(),
                       "starts": args.starts, "seed": args.seed, "equilibria": [equilibrium_json(e) for e in eqs]}
        print(f"{NAME}: {name}: {len(eqs)} equilibria, {sum(e.stable for e in eqs)} stable", flush=True)
    result = {"cases": cases, "T1_scan": t1_scan(robots["corrected"], pv, args.seed),
              "table2": table2_equilibria(robots["corrected"], args.seed)}
    atomic_write_text(out, json.dumps(result, indent=1) + "\n")
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={
        "outputs": [out.name], "elapsed_s": elapsed,
        "equilibria": {k: len(c["equilibria"]) for k, c in cases.items()},
        "stable": {k: sum(e["stable"] for e in c["equilibria"]) for k, c in cases.items()},
        "T1_scan_points": len(result["T1_scan"]["T1"]),
        "machine_note": "2 shared cores; elapsed time of one run, indicative only"})
    print(f"{NAME}: wrote {out.name} in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

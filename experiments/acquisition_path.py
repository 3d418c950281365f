"""The acquisition of Sec. 4 for lambda = 60 on the paper's robot: set-points, poses, margins.

The paper's robot (data/robots/cablecon2019.toml), T0 and Tm of data/paper/section5.csv,
lam = 60, ideal sensors: ``cdprlib.simulate_acquisition(robot, T0, Tm, 60,
start_pose=p0)``, started at the stable equilibrium p0 for T0 that
experiments/start_equilibria.py found (data/results/start_equilibria.json, case ``T0``),
so that the path starts from the pose the book shows. The reproduction summary reads the
tension steps, the stability margins and the ranges of the poses from it.

Outputs: ``data/results/acquisition_path.json`` (robot, T0, Tm, lam, the start pose (6,);
per set-point k = 0 .. lam: ``T`` (lam + 1, n) N, ``poses`` (lam + 1, 6) m and rad,
``margin`` (lam + 1,), the smallest eigenvalue of the Hessian of the potential) and
``acquisition_path.meta.json`` (provenance; the script returns at once when its inputs
are unchanged, ``--force`` reruns).

Run: ``python experiments/acquisition_path.py`` (a few seconds).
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
from cdprlib.paperdata import read_paper_values  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "acquisition_path"
ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"
EQUILIBRIA = RESULTS / "start_equilibria.json"
LAM = 60


def start_pose(path) -> np.ndarray:
    """The stable equilibrium for T0 of experiments/start_equilibria.py, (6,) m and rad."""
    eqs = json.loads(pathlib.Path(path).read_text(encoding="utf-8"))["cases"]["T0"]["equilibria"]
    stable = [e for e in eqs if e["stable"]]
    if len(stable) != 1:
        raise RuntimeError(f"{path.name}: expected exactly one stable equilibrium for T0, found {len(stable)}")
    return np.array(stable[0]["pose"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    out = RESULTS / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, data=[ROBOT, PAPER, EQUILIBRIA], params={"lam": LAM})
    if not args.force and prov.is_fresh([out]):
        return 0
    t_all = time.perf_counter()
    robot = cdprlib.load_robot(ROBOT)
    pv = read_paper_values(PAPER)
    p0 = start_pose(EQUILIBRIA)
    acq = cdprlib.simulate_acquisition(robot, pv["T0"], pv["Tm"], LAM, start_pose=p0)
    result = {"robot": str(ROBOT.relative_to(ROOT)), "T0": pv["T0"].tolist(), "Tm": pv["Tm"].tolist(), "lam": LAM,
              "start_pose": p0.tolist(), "T": acq.T.tolist(), "poses": acq.poses.tolist(),
              "margin": acq.margin.tolist()}
    atomic_write_text(out, json.dumps(result, indent=1) + "\n")
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={"outputs": [out.name], "elapsed_s": elapsed, "set_points": LAM + 1,
                           "stable": int((acq.margin > 0).sum()),
                           "machine_note": "2 shared cores; elapsed time of one run, indicative only"})
    print(f"{NAME}: {int((acq.margin > 0).sum())} of {LAM + 1} poses stable, min margin {acq.margin.min():.2f}")
    print(f"{NAME}: wrote {out.name} in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

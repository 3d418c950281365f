"""The method on a robot that is not the paper's: the 4-cable example, ideal log, wrong guess.

SIMULATED. The example robot of the "own robot" chapter (data/robots/example_4cables.toml),
T0 = [20, 20, 20, 20] N, Tm = [35, 35, 35, 35] N, lam = 48, ideal sensors:
``cdprlib.simulate_acquisition(robot, T0, Tm, 48)``, then ``cdprlib.calibrate(robot,
acq.to_log(), guess_T0=GUESS_T0)`` with the guess of Eq. (29) rebuilt from a deliberately
wrong start tension GUESS_T0 = [24, 17, 22, 19] N (as Sec. 5.1 does with T0,pert). The
chapter takes the example's tensions and lambda from this file, and the reproduction
summary the distance of the guess from the truth and the error of the calibrated p0.

Outputs: ``data/results/own_robot_example.json`` (the robot file, T0, Tm, lam, guess_T0;
the true p0, the guessed p0 and the calibrated one (6,) m and rad, null when the
calibration failed; success, message, cost, nfev) and ``own_robot_example.meta.json``
(provenance; the script returns at once when its inputs are unchanged, ``--force``
reruns).

Run: ``python experiments/own_robot_example.py`` (a few seconds).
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
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "own_robot_example"
ROBOT = ROOT / "data" / "robots" / "example_4cables.toml"
#: start and maximum tensions (N), lambda, and the deliberately wrong start tension of the guess (N)
T0, TM, LAM = (20.0, 20.0, 20.0, 20.0), (35.0, 35.0, 35.0, 35.0), 48
GUESS_T0 = (24.0, 17.0, 22.0, 19.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    out = RESULTS / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, data=[ROBOT],
                      params={"T0": T0, "Tm": TM, "lam": LAM, "guess_T0": GUESS_T0})
    if not args.force and prov.is_fresh([out]):
        return 0
    t_all = time.perf_counter()
    robot = cdprlib.load_robot(ROBOT)
    acq = cdprlib.simulate_acquisition(robot, np.array(T0), np.array(TM), LAM)
    res = cdprlib.calibrate(robot, acq.to_log(), guess_T0=np.array(GUESS_T0))
    result = {"robot": str(ROBOT.relative_to(ROOT)), "n": robot.n, "T0": list(T0), "Tm": list(TM), "lam": LAM,
              "guess_T0": list(GUESS_T0), "p0_true": acq.p0.tolist(), "guess_p0": res.guess.p0.tolist(),
              "p0": res.p0.tolist() if res.answered else None, "success": bool(res.answered),
              "message": res.message, "cost": float(res.cost), "nfev": int(res.nfev)}
    atomic_write_text(out, json.dumps(result, indent=1) + "\n")
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={"outputs": [out.name], "elapsed_s": elapsed, "success": bool(res.answered),
                           "machine_note": "2 shared cores; elapsed time of one run, indicative only"})
    err = float(np.abs(res.p0 - acq.p0).max()) if res.answered else float("nan")
    print(f"{NAME}: guess {np.linalg.norm(res.guess.p0[:3] - acq.p0[:3]) * 1e3:.0f} mm off, "
          f"max |p0 - truth| {err:.1e} (m, rad)")
    print(f"{NAME}: wrote {out.name} in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

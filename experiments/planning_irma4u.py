"""Planning the acquisition on the lab's 2025 IRMA4U geometry. SIMULATED (the robot's model, not its runs).

Run: ``python experiments/planning_irma4u.py --data FOLDER [--seeds N] [--force]`` (or the
folder in the environment variable ``IRMA4U_DATA``; ``make irma2025 IRMA4U_DATA=FOLDER`` runs
it after the accuracy script).

Input: the robot model ``IRMA4U_Mar25.mat`` and the targets of the final 27-configuration run
``sc_control_target_27_final.mat`` of the public repository fzoffoli/UACDPR_SelfCalibration at
commit d6f1681a4f946dff3c00203bf0f95f9950878d4b. That repository has no license: the files are
read and never copied; the output holds only numbers derived from them, with the sha256 of
each input.

The robot is read with ``cdprlib.io.irma2025.read_irma_mat_robot`` (gravity 9.81 m/s^2 along
-z, assumed). The design compared with is the lab's own: its 27 target set-points in visiting
order, the first as the start T0 (the lab's runs take their increments from the first
equilibrium). They are not a box (the lab computed them from 27 poses, so the cables'
tensions go together): the tension limits are the box they span, cable by cable, and the
planner drops the candidates of that box with no reachable stable equilibrium. Then the same
case as ``experiments/planning_study.py`` (:func:`planning_study.robot_case`): the lab's design
judged as a plan and its target, the plan, a Monte Carlo of both designs (``--seeds`` each,
default 200), the sequential run and the criteria, at the default noise (0.1 mm, 1 mrad), with the paper's
sensors and with an accelerometer for the inclinometer the robot carries (the planner's
sensors are those a simulated log records; an accelerometer of 0.01 m/s^2 reads the tilt to
about 1 mrad), and with the paper's sensors without the planner's determinacy checks (each
set's pose and tensions determined by its own readings) and with a swivel clearance of 20 deg
instead of the planner's default of 10 deg.

Output: ``data/results/planning_irma4u.json`` (per variant, the case's summary as in the
planning study) and ``data/results/planning_irma4u.meta.json`` (provenance, the inputs'
sha256).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

from tqdm import tqdm

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from cdprlib.io.irma2025 import read_targets  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402
from _provenance import RESULTS, Provenance  # noqa: E402
import _irma2025_files as files  # noqa: E402  (the data folder, the robot, the run table, sha256)
import planning_study as ps  # noqa: E402  (the planning case)

NAME = "planning_irma4u"
SOURCE = "github.com/fzoffoli/UACDPR_SelfCalibration @ d6f1681a4f946dff3c00203bf0f95f9950878d4b"
#: The run whose targets are the lab's design (its 27 set-points).
RUN = "sc_27_final"
#: Unused by the lab's design (the Sec. 4 schedule's lam in the shared case function).
LAM = 32
#: The variants: name -> (the calibration's sensors, the swivel clearance in deg or None for the
#: planner's default, whether the planner's determinacy checks are on).
SENSORS = {"paper": (("swivel", "length"), None, True),
           "paper, no determinacy checks": (("swivel", "length"), None, False),
           "paper, clearance 20 deg": (("swivel", "length"), 20.0, True),
           "with an accelerometer": (("swivel", "length", "accelerometer"), None, True)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="the folder of the lab's files (default: $IRMA4U_DATA)")
    ap.add_argument("--seeds", type=int, default=200, help="Monte Carlo simulations per design (default 200)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    folder = files.data_folder(args.data)
    robot_path, targets_path = files.robot_file(folder), folder / files.run_spec(RUN).targets
    inputs = {p.name: files.sha256(p) for p in (robot_path, targets_path)}
    out = RESULTS / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, params={"seeds": args.seeds, "lam": LAM, "inputs": inputs})
    if not args.force and prov.is_fresh([out]):
        return 0
    t_all = time.perf_counter()
    robot = files.load_robot(folder)
    targets = read_targets(targets_path, robot.n)
    T0, Tm = targets[0], targets.max(0)
    lo = targets.min(0)
    doc = {"source": SOURCE, "T0": T0.tolist(), "tension_min": lo.tolist(), "tension_max": Tm.tolist(),
           "lab_design_sets": int(targets.shape[0] - 1), "sensors": {}}
    bar = tqdm(total=2 * args.seeds * len(SENSORS), desc=NAME, unit="cal", file=sys.stderr, dynamic_ncols=True)
    for name, (sensors, clearance, checks) in SENSORS.items():
        res, _ = ps.robot_case(robot, lo, Tm, LAM, DEFAULT_NOISE, args.seeds, bar, sensors=sensors, design=targets,
                               start=T0, min_clearance=None if clearance is None else math.radians(clearance),
                               checks=checks)
        doc["sensors"][name] = res | {"sensor_list": list(sensors)}
    bar.close()
    atomic_write_text(out, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    prov.write_meta(extra={"outputs": [out.name], "inputs_sha256": inputs, "source": SOURCE,
                           "elapsed_s": time.perf_counter() - t_all})
    for name, c in doc["sensors"].items():
        print(f"{NAME}: {name}: schedule {c['schedule']['sets']} sets, plan {c['plan']['sets']} sets; Monte Carlo "
              f"meets the target: schedule {c['mc_schedule']['meets_target']}, plan {c['mc_plan']['meets_target']}")
    print(f"{NAME}: wrote {out.name} in {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

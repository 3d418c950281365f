"""What other sensors and estimated systematic parameters buy: identifiability, a SIMULATED prototype, the real run.

Run: ``python experiments/sensors_study.py [--seeds 20] [--force]``

Three parts, one script (:mod:`cdprlib.calibration.blocks`, :mod:`cdprlib.calibration.evidence`):

* **Identifiability** (``sensors_identifiability.csv``): the Sec. 4 acquisition of the paper
  robot (``data/robots/cablecon2019.toml``; T0, Tm of ``data/paper/section5.csv``), ideal
  measurements, lam = 24, 60, 120, for the sensor sets of :data:`SENSOR_SETS` and the
  parameter groups of :data:`GROUP_SETS`: the pre-check
  (:func:`cdprlib.calibration.evidence.precheck`) at the truth, i.e. the count of
  equations and unknowns, then the scaled singular values of the Jacobian (22). Each row:
  identifiable or refused (the reason's first words), the condition number, and the
  predicted standard deviation of p0 under :data:`NOISE` (0.1 mm on the lengths, 1 mrad on
  the swivel angles, 0.01 m/s^2 on each accelerometer axis): the covariance of the shared
  unknowns (sandwich form) carried to p0 through the start set's rows (Eq. 15 with these
  sensors, linearised at the true p0; the start's own accelerometer reading adds its noise):
  the library's :func:`cdprlib.calibration.evidence.problem_covariance`, the covariance behind
  ``calibrate``'s ``p0_std`` for any sensors, reported as the root sum of squares
  of the three position components (mm) and of the three angles (mrad).
* **SIMULATED prototype** (``sensors_virtual_prototype.csv``): NOT the paper's Table 2
  prototype and NOT the project's fuller virtual prototype (experiments/virtual_prototype.py),
  but a simpler stand-in with only the two systematic errors the groups model: the paper
  robot with every swivel axis tilted by 1 deg in a random direction (normal to the axis)
  and every winch scale off by 1 % (random sign), Gaussian noise of :data:`NOISE` on the
  logged increments. Calibrated with the NOMINAL robot and the guess of Eq. (29), with the
  paper's sensors and with the accelerometer added, estimating nothing, the winch scales,
  the swivel-axis tilts, or both: |e_p| = |p0,true - p0,opt| (mm) and the rotation error
  (deg), per seed.
* **The real 2019 GRAB run** (``sensors_real_robot.csv``; ``data/real/grab33_2019/``: lengths
  and swivel angles only, T columns in per mille of the rated torque): the search guess
  (no tension used) built once per formulation with the paper's sensors, then calibrated
  (unweighted, as the real-robot chapter's default) estimating nothing / winch-scale /
  swivel-axis / both, with the start as a measured set (``start-as-set``: the committed
  ``grab33_log.csv`` as read, the importer's default reading, every one of the 27 logged
  equilibria a measured set, row 0 the start = row 1) and in the paper's formulation
  (``paper``: the same log without its row 1, i.e. the importer's
  ``first_equilibrium="start"`` reading, lam = 26: :func:`cdprlib.io.logs.without_start_set`,
  which checks that row 1 repeats row 0 exactly): residual
  RMS, the move of p0 from the answer
  without estimated groups, the estimated factors and tilts with their predicted standard
  deviations (under the default noise, and rescaled by the residuals), whether the
  pre-check calls the choice identifiable, and the library's p0 standard deviation
  (``p0_std``, root sum of squares of the position components, mm) with its source.

``sensors_study.meta.json``: input digest, parameters, timings and the median errors of the
SIMULATED prototype. A rerun with unchanged inputs returns at once
(experiments/_provenance.py); ``--force`` recomputes. About half a minute.
"""

from __future__ import annotations

import os

# One BLAS thread: the machine is shared and the problems are small (see bench_calibration.py).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _cases import SENSOR_SETS  # noqa: E402
from cdprlib.noise import MeasurementModel  # noqa: E402
from cdprlib.acquisition import simulate_acquisition  # noqa: E402
from cdprlib.calibration import CalibrationProblem, calibrate, initial_guess  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE  # noqa: E402
from cdprlib.calibration.evidence import precheck  # noqa: E402
from cdprlib.noise import row_std, row_weights  # noqa: E402
from cdprlib.calibration.evidence import IdentifiabilityError  # noqa: E402
from cdprlib.statics import specific_force  # noqa: E402
from cdprlib.calibration.blocks.swivel_axis import tilted_frames  # noqa: E402
from cdprlib.fgs import wrap_angle  # noqa: E402
from cdprlib.kinematics import inverse_kinematics  # noqa: E402
from cdprlib.io.logs import MeasurementLog, read_log, without_start_set  # noqa: E402
from cdprlib.paperdata import read_paper_values  # noqa: E402
from cdprlib.robot import load_robot  # noqa: E402
from cdprlib.rotation import rotation_distance  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402
from cdprlib.calibration.evidence import problem_covariance  # noqa: E402

from _provenance import RESULTS, Provenance  # noqa: E402

NAME = "sensors_study"
ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"
REAL = ROOT / "data" / "real" / "grab33_2019"
REAL_ROBOT = REAL / "grab33.toml"
REAL_LOG = REAL / "grab33_log.csv"

#: The noise of the identifiability table and of the SIMULATED prototype.
NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, acc_std=1e-2)
LAMS = (24, 60, 120)
LAM_PROTOTYPE = 60
#: The SIMULATED prototype's systematic errors: swivel-axis tilt (deg) and winch scale error (fraction).
TILT_DEG, SCALE_ERROR = 1.0, 0.01

#: label -> estimated groups
GROUP_SETS = {
    "none": (),
    "winch-scale": ("winch-scale",),
    "swivel-axis": ("swivel-axis",),
    "both": ("winch-scale", "swivel-axis"),
}
#: The sensor sets of the SIMULATED prototype.
PROTOTYPE_SENSORS = ("swivel+length (paper)", "all (swivel+length+accelerometer)")


def first_words(text: str, k: int = 12) -> str:
    """The first k words of a message; of a refusal by the count, its conclusion too (after the last ';')."""
    text = str(text).replace("\n", " ")
    words = text.split()
    head = " ".join(words[:k]) + (" ..." if len(words) > k else "")
    if text.startswith("not identifiable: with") and ";" in text:
        head = " ".join(words[:2]) + " ...; " + text.rsplit(";", 1)[1].strip()
    return head


def with_acc(log: MeasurementLog, acc) -> MeasurementLog:
    return MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, source=log.source, acc=acc)


def p0_covariance(problem: CalibrationProblem, s, poses, p0, noise) -> np.ndarray:
    """(6, 6) covariance of p0 predicted under ``noise``, linearised at (s, poses, p0): the
    library's (:func:`cdprlib.calibration.evidence.problem_covariance`, what ``calibrate``'s evidence
    reports as ``p0_std``): the sandwich covariance of the shared unknowns carried to p0
    through the start set's rows, plus the noise of the start's own readings."""
    A, B = problem.blocks(problem.join_x(s, poses))
    return problem_covariance(problem, A, B, s, p0, row_std(problem.row_slices, problem.m, noise, quantization=False)).cov_p0


# --- a. identifiability ---------------------------------------------------------------------

def identifiability_rows(robot, T0, TM) -> list[dict]:
    rows = []
    for lam in LAMS:
        acq = simulate_acquisition(robot, T0, TM, lam)
        acc = specific_force(robot, inverse_kinematics(robot, acq.poses).R)
        log = with_acc(acq.to_log(), acc)
        for slabel, sensors in SENSOR_SETS.items():
            for glabel, groups in GROUP_SETS.items():
                row = {"lam": lam, "sensors": slabel, "estimate": glabel, "identifiable": False, "reason": "",
                       "condition_number": math.nan, "p0_std_pos_mm": math.nan, "p0_std_rot_mrad": math.nan,
                       "shared": math.nan, "per_set": math.nan}
                try:
                    pr = CalibrationProblem(robot, log, sensors=sensors, estimate=groups)
                    pr = CalibrationProblem(robot, log, sensors=sensors, estimate=groups,
                                            weights=row_weights(pr.row_slices, pr.m, NOISE))
                except ValueError as exc:  # a group whose sensor is missing
                    row["reason"] = first_words(exc)
                    rows.append(row)
                    continue
                s = pr.layout.pack_shared(wrap_angle(acq.sigma[0]), acq.l[0])
                x = pr.join_x(s, acq.poses[1:])
                try:
                    rep = precheck(pr, x, NOISE)
                except IdentifiabilityError as exc:
                    row["reason"] = first_words(exc)
                    if exc.report is not None and math.isfinite(exc.report.condition_number):
                        row["condition_number"] = exc.report.condition_number
                    row.update(shared=pr.ns)
                    rows.append(row)
                    continue
                cov = p0_covariance(pr, s, acq.poses[1:], acq.poses[0], NOISE)
                d = np.sqrt(np.clip(np.diag(cov), 0, None))
                row.update(identifiable=True, condition_number=rep.condition_number,
                           p0_std_pos_mm=float(np.linalg.norm(d[:3]) * 1e3),
                           p0_std_rot_mrad=float(np.linalg.norm(d[3:]) * 1e3), shared=pr.ns,
                           per_set=rep.count["per_set"])
                for g in groups:  # the predicted std of the group, its largest component
                    v = np.asarray(rep.std[g])
                    row[f"{g}_std_max"] = float(v.max() * (100 if g == "winch-scale" else math.degrees(1.0)))
                rows.append(row)
    return rows


# --- b. the SIMULATED prototype -------------------------------------------------------------

def prototype_rows(robot, T0, TM, seeds: int) -> list[dict]:
    n = robot.n
    ideal = simulate_acquisition(robot, T0, TM, LAM_PROTOTYPE)
    p0_nom = ideal.poses[0]
    guess = initial_guess(robot, ideal.to_log(), start_pose=p0_nom)  # the same set-points in every log
    rows = []
    for seed in range(seeds):
        rng = np.random.default_rng([20190, seed])
        phi = rng.uniform(0, 2 * np.pi, n)
        tilts = math.radians(TILT_DEG) * np.stack([np.cos(phi), np.sin(phi)], 1).ravel()
        scale = 1.0 + SCALE_ERROR * rng.choice([-1.0, 1.0], n)
        true = dataclasses.replace(robot, frames=tilted_frames(robot.frames, tilts), source=None)
        acq = simulate_acquisition(true, T0, TM, LAM_PROTOTYPE, model=NOISE, seed=seed + 1, start_pose=p0_nom)
        acc = specific_force(true, inverse_kinematics(true, acq.poses).R)
        acc = acc + rng.normal(0.0, NOISE.acc_std, acc.shape)
        log = MeasurementLog(T=acq.T, dl=acq.dl / scale, dsigma=acq.dsigma, acc=acc)
        for slabel in PROTOTYPE_SENSORS:
            for glabel, groups in GROUP_SETS.items():
                row = {"seed": seed, "sensors": slabel, "estimate": glabel, "success": False, "message": "",
                       "e_p_mm": math.nan, "e_rot_deg": math.nan, "tilt_error_max_deg": math.nan,
                       "scale_error_max_pct": math.nan}
                t = time.perf_counter()
                try:
                    res = calibrate(robot, log, guess=guess, noise=NOISE, sensors=SENSOR_SETS[slabel],
                                    estimate=groups)
                except ValueError as exc:
                    row["message"] = first_words(exc)
                    rows.append(row)
                    continue
                row.update(success=bool(res.answered), message=first_words(res.message), time_s=time.perf_counter() - t)
                if res.answered:
                    row["e_p_mm"] = float(np.linalg.norm(res.p0[:3] - acq.poses[0][:3]) * 1e3)
                    row["e_rot_deg"] = float(np.degrees(rotation_distance(res.p0[3:], acq.poses[0][3:])))
                    if "swivel-axis" in groups:
                        row["tilt_error_max_deg"] = float(np.degrees(np.abs(res.parameters["swivel-axis"] - tilts).max()))
                    if "winch-scale" in groups:
                        row["scale_error_max_pct"] = float(100 * np.abs(res.parameters["winch-scale"] - scale).max())
                rows.append(row)
    return rows


# --- c. the real run ------------------------------------------------------------------------

def residual_rms(problem: CalibrationProblem, res) -> dict:
    r = np.asarray(res.fun)
    rs = problem.row_slices
    out = {"rms_length_mm": math.nan, "rms_swivel_deg": math.nan}
    if "length" in rs:
        out["rms_length_mm"] = float(np.sqrt(np.mean(r[:, rs["length"]] ** 2)) * 1e3)
    if "swivel" in rs:
        out["rms_swivel_deg"] = float(np.degrees(np.sqrt(np.mean(r[:, rs["swivel"]] ** 2))))
    # the residuals in units of the default noise: the factor that rescales the predicted std
    sd = row_std(problem.row_slices, problem.m, None)
    meas = sd > 0
    z = r[:, meas] / sd[meas]
    dof = problem.rows - problem.size
    out["noise_factor"] = float(np.sqrt(np.sum(z ** 2) / dof)) if dof > 0 else math.nan
    return out


def real_rows(seed: int) -> list[dict]:
    robot = load_robot(REAL_ROBOT)
    committed = read_log(REAL_LOG, robot=robot)  # every logged equilibrium a set: the start-as-set formulation
    rows = []
    for form, log in (("paper", without_start_set(committed)), ("start-as-set", committed)):
        ref = calibrate(robot, log, guess="search", seed=seed)
        guess = ref.guess
        for glabel, groups in GROUP_SETS.items():
            row = {"formulation": form, "estimate": glabel, "success": False, "message": "", "precheck": "",
                   "condition_number": math.nan}
            pr = CalibrationProblem(robot, log, estimate=groups)
            try:
                res = ref if not groups else calibrate(robot, log, guess=guess, estimate=groups)
            except IdentifiabilityError as exc:
                row.update(precheck="refused: " + first_words(exc), message=first_words(exc))
                rows.append(row)
                continue
            pre = res.precheck
            row["precheck"] = "identifiable" if (pre is None or pre.identifiable) else "refused"
            row.update(success=bool(res.answered), message=first_words(res.message, 20),
                       condition_number=float(res.condition_number))
            row.update(residual_rms(pr, res))
            for c, v in zip(("x", "y", "z", "phi", "theta", "chi"), res.p0):
                row[f"p0_{c}"] = float(v)
            row["dp0_mm"] = float(np.linalg.norm(res.p0[:3] - ref.p0[:3]) * 1e3)
            row["drot_deg"] = float(np.degrees(rotation_distance(res.p0[3:], ref.p0[3:])))
            row["p0_std_mm"] = float(np.linalg.norm(res.p0_std[:3]) * 1e3)  # the library's evidence
            row["uncertainty_source"] = res.uncertainty_source
            for g in groups:  # predicted std under the default noise (the report at the solution)
                v = np.asarray(res.parameters[g])
                sd = np.asarray(res.evidence.report.std[g] if res.evidence is not None else res.parameters_std[g])
                if g == "winch-scale":
                    for i in range(robot.n):
                        row[f"scale_{i + 1}_pct"] = float(100 * (v[i] - 1))
                        row[f"scale_{i + 1}_std_pct"] = float(100 * sd[i])
                else:
                    for i in range(robot.n):
                        for a, name in enumerate(("alpha", "beta")):
                            row[f"{name}_{i + 1}_deg"] = float(np.degrees(v[2 * i + a]))
                            row[f"{name}_{i + 1}_std_deg"] = float(np.degrees(sd[2 * i + a]))
            rows.append(row)
    return rows


def csv_text(rows) -> str:
    buf = io.StringIO()
    pd.DataFrame(rows).to_csv(buf, index=False, float_format="%.10g", lineterminator="\n")
    return buf.getvalue()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds of the SIMULATED prototype")
    ap.add_argument("--seed", type=int, default=0, help="seed of the real run's search guess")
    ap.add_argument("--force", action="store_true", help="recompute even when the results are up to date")
    args = ap.parse_args(argv)
    outs = {k: RESULTS / f"sensors_{k}.csv" for k in ("identifiability", "virtual_prototype", "real_robot")}
    prov = Provenance(NAME, script=__file__, data=[ROBOT, PAPER, REAL_ROBOT, REAL_LOG],
                      params={**vars(args), "noise": dataclasses.asdict(NOISE), "lams": LAMS,
                              "tilt_deg": TILT_DEG, "scale_error": SCALE_ERROR})
    if prov.is_fresh(list(outs.values())) and not args.force:
        return 0
    pv = read_paper_values(PAPER)
    T0, TM = np.asarray(pv["T0"], float), np.asarray(pv["Tm"], float)
    robot = load_robot(ROBOT)
    timings = {}
    t = time.perf_counter()
    ident = identifiability_rows(robot, T0, TM)
    timings["identifiability_s"] = time.perf_counter() - t
    t = time.perf_counter()
    proto = prototype_rows(robot, T0, TM, args.seeds)
    timings["virtual_prototype_s"] = time.perf_counter() - t
    t = time.perf_counter()
    real = real_rows(args.seed)
    timings["real_robot_s"] = time.perf_counter() - t
    for key, rows in (("identifiability", ident), ("virtual_prototype", proto), ("real_robot", real)):
        atomic_write_text(outs[key], csv_text(rows))
    df = pd.DataFrame(proto)
    med = df.groupby(["sensors", "estimate"])["e_p_mm"].median()
    prov.write_meta(extra={"timings": timings, "noise": dataclasses.asdict(NOISE),
                           "default_noise": dataclasses.asdict(DEFAULT_NOISE),
                           "virtual_prototype": "SIMULATED (swivel axes tilted, winch scales off, Gaussian noise)",
                           "median_e_p_mm": {f"{a} / {b}": float(v) for (a, b), v in med.items()}})
    print(f"{NAME}: wrote {', '.join(p.name for p in outs.values())} "
          f"({', '.join(f'{k} {v:.0f} s' for k, v in timings.items())})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

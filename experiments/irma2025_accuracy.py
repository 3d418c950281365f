"""The lab's 2025 IRMA4U runs: cdprlib's calibration against the lab's reference start pose, method by method.

Run: ``python experiments/irma2025_accuracy.py --data FOLDER [--force]`` (or the folder in the
environment variable ``IRMA4U_DATA``; ``make irma2025 IRMA4U_DATA=FOLDER``).

Inputs: the files of the public repository fzoffoli/UACDPR_SelfCalibration at commit
d6f1681a4f946dff3c00203bf0f95f9950878d4b: the robot model ``IRMA4U_Mar25.mat`` and, for each
run of :data:`RUNS` (the table of ``experiments/_irma2025_files.py``), its log, its targets,
the author's workspace and the author's parsed stream:

* ``sc_27_final``, ``sc_8_final`` (27 and 8 equilibria): ``sc_<K>_final.log``,
  ``sc_control_target_<K>_final.mat``, ``ws_selfcalibration_<K>_final.mat``,
  ``sc_<K>_final_parsed.mat``;
* ``sc_27_medium_a`` (27 equilibria on another grid, another start pose):
  ``sc_27_medium_a.log``, ``sc_control_target_27.mat`` (the same set-points as the struct
  ``out`` of its workspace: ``targets_vs_workspace_n`` in the JSON),
  ``sc_27_medium_a_workspace.mat`` (its picks ``meas_idx``, its reference ``zeta_0_real``),
  ``sc_27_medium_a_parsed.mat``.

Not scored: ``sc_8_medium_a`` and ``sc_8_medium_b``. The repository has no workspace for
them, so no reference start pose and no picks: there is nothing to score a calibration
against, and none is made up here. (``sc_8_medium_b.log`` has no inclinometer lines either,
and ``sc_8_medium_b_parsed.mat`` holds the numbers of ``sc_8_medium_a_parsed.mat``.) The JSON
lists them under ``unscored`` with the reason.

That repository has no license: its files are read here and never copied; the outputs hold
only numbers derived from them, with the sha256 of every input file
(``irma2025_accuracy.meta.json``).

For each run, each choice of the equilibria (``author``: the author's hand-picked samples;
``detected``: :func:`cdprlib.io.detect.detect_equilibria` with the run's targets) and each
method:

* ``paper``: the paper's sensors, swivel + length (+ the equilibrium, always);
* ``+inclinometer``: with the inclinometer's roll and pitch;
* ``+load cells``: with the load cells instead;
* ``all``: swivel, length, roll and pitch, the relative yaw and the load cells;
* ``all + offsets``: the same, estimating the load cells' offsets (the one parameter group
  the load cells make identifiable, checked by the library before the fit);
* ``+inclinometer + mount``, ``all + offsets + mount``: estimating the inclinometer's mounting
  rotation too (its roll and pitch about the platform's axes);

the calibration (declared noise :data:`NOISE`, the library's default guess) is compared
with the lab's reference start pose, stored (``zeta_0_real``) and fully converged (the
author's comparator, ``irma2025_author.lab_reference``): the position error (mm), the
orientation error as the geodesic angle of R_est R_ref^T (deg), the predicted p0 standard
deviation (the calibration's own, and the total with the model spread) and whether it
covers the error (within 2 standard deviations of the position, as a norm), the exit
status with its checks, the residual RMS per kind, the equilibrium residual (Eq. 13) and
the solve time (the median of :data:`REPEATS` calls, evidence included). The author's own
formulation (``irma2025_author.author_estimate``, on the sets the stored estimate was fit to)
is one more row per run, with its picks; for the medium run, whose stored estimate takes the
start pick as its first set (``irma2025_author``), the JSON also has the same formulation with
the final runs' sets (``author.sets_2_to_K``).

Outputs (``data/results/``): ``irma2025_accuracy.csv`` (one row per run, picks and method;
``run`` the run's name, ``K`` its number of equilibria),
``irma2025_accuracy.json`` (the references, the detection summaries, the author's
reproduction), ``irma2025_accuracy.meta.json`` (provenance).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from cdprlib.calibration import calibrate  # noqa: E402
from cdprlib.calibration.model_spread import model_spread  # noqa: E402
from cdprlib.io.irma2025 import read_irma_log_2025, read_irma_mat_robot, read_targets, run_log  # noqa: E402
from cdprlib.noise import MeasurementModel  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402
from _provenance import RESULTS, Provenance  # noqa: E402
import irma2025_author as author  # noqa: E402  (the comparator, next to this script)

#: The source of the files.
SOURCE = "github.com/fzoffoli/UACDPR_SelfCalibration @ d6f1681a4f946dff3c00203bf0f95f9950878d4b"
#: The runs, by name (the ones with the author's workspace: :data:`irma2025_author.RUNS`).
RUNS = tuple(author.RUNS)
#: The declared noise: 0.1 mm per length, 1 mrad per swivel angle, 2 mrad per inclinometer
#: angle, 0.5 N per load cell (the sensors' resolutions, not the model's errors).
NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, incl_std=2e-3, load_cell_std=0.5)
#: The methods: label -> (sensors, estimated groups).
METHODS = {
    "paper": ("swivel,length", ()),
    "+inclinometer": ("swivel,length,inclinometer", ()),
    "+load cells": ("swivel,length,load-cell", ()),
    "all": ("swivel,length,inclinometer,yaw,load-cell", ()),
    "all + offsets": ("swivel,length,inclinometer,yaw,load-cell", ("load-cell-offset",)),
    "+inclinometer + mount": ("swivel,length,inclinometer", ("inclinometer-mount",)),
    "all + offsets + mount": ("swivel,length,inclinometer,yaw,load-cell", ("load-cell-offset", "inclinometer-mount")),
}
#: Calls per calibration for its solve time (the median is reported).
REPEATS = 5
#: An error is covered when it is within this many predicted standard deviations (position norm).
COVER = 2.0


def input_files(data: pathlib.Path) -> list[pathlib.Path]:
    """The files the study reads, in a fixed order (the robot model next to the logs or in the
    repository's ``libs/config/``)."""
    files = [author.robot_file(data)]
    for name in RUNS:
        files += [data / f for f in author.run_spec(name).files()]
    return files


def errors(p0, refs: dict) -> dict:
    """``err_<ref>_mm`` and ``err_<ref>_deg`` of the pose p0 (6,) against each reference pose
    (position distance, and the geodesic angle of R_est R_ref^T: :func:`irma2025_author.pose_distance`)."""
    out = {}
    for name, ref in refs.items():
        d = author.pose_distance(p0, ref)
        out[f"err_{name}_mm"], out[f"err_{name}_deg"] = d["distance_mm"], d["geodesic_deg"]
    return out


def reproduction(data: pathlib.Path, spec, robot, stream) -> dict:
    """The largest difference between the reader's experiment stream and the author's parsed data
    (``st`` of the run's ``*_parsed.mat``), field by field: with the reader's default lengths
    (the integer motor counts) and with the controller's logged ratios (the author's reading)."""
    import scipy.io

    from cdprlib.io.irma2025 import LOGGED_WINCH_RATIOS

    st = scipy.io.loadmat(data / spec.parsed, squeeze_me=True, struct_as_record=False)["st"]
    logged, _, _ = read_irma_log_2025(data / spec.log, robot, logged_ratios=LOGGED_WINCH_RATIOS)

    def gap(a, b):
        return float(np.abs(np.asarray(a, float) - np.asarray(b, float)).max())
    return {"samples": int(stream.N), "author_samples": int(np.asarray(st.t).size),
            "length_m": gap(stream.length, np.asarray(st.cable_length).T),
            "length_logged_ratios_m": gap(logged.length, np.asarray(st.cable_length).T),
            "swivel_rad": gap(stream.swivel, np.asarray(st.swivel).T),
            "incl_rad": gap(stream.incl, np.asarray(st.epsilon).T),
            "load_cells_n": gap(stream.tau, np.asarray(st.tensions).T),
            "setpoints_n": gap(stream.setpoint, np.asarray(st.target_tensions).T)}


def yaw_drift(stream, idx, res, log) -> dict:
    """The inclinometer's yaw against the pose the fit gives (``res`` without the yaw rows), over
    the run: the least-squares slope of psi_k - yaw*_k on the pick's time, deg/min, and its span, deg."""
    t = stream.t[np.asarray(idx)]
    d = np.unwrap(np.asarray(res.poses)[:, 5] - np.asarray(log.incl)[1:, 2])
    t = np.concatenate([t[:1], t])[: d.size]  # rows: the start twice, then the sets
    slope = np.polyfit((t - t[0]) / 60.0, np.degrees(d), 1)[0]
    return {"slope_deg_per_min": float(slope), "span_deg": float(np.degrees(d.max() - d.min())),
            "duration_min": float((t[-1] - t[0]) / 60.0)}


def motion(det, picks: str) -> dict:
    """The cables' length rate at the picks (mm/s): median, largest, and how many exceed 1 mm/s."""
    if picks == "author":
        m = np.array([p.motion["length"] for p in det.pick_reports], float)
    else:
        m = np.array([e.motion["length"] for e in det.equilibria], float)
    return {"median_mm_s": float(np.median(m)), "max_mm_s": float(m.max()), "over_1_mm_s": int((m > 1.0).sum())}


def timed(fn, repeats: int = REPEATS):
    """(the last result, the median time of ``repeats`` calls, s)."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, float(np.median(times))


def row_of(res, refs: dict, t: float, spread) -> dict:
    """One CSV row of a calibration result against the references."""
    status = 0 if res.success else (3 if res.answered else 1)
    row = {"exit": status, "checks": " ".join(res.checks_failed), "time_s": round(t, 4)}
    p0 = np.asarray(res.p0, float)
    row.update(errors(p0, refs))
    std = np.asarray(res.p0_std, float)
    row["std_mm"] = float(np.linalg.norm(std[:3]) * 1e3)
    row["std_deg"] = float(np.degrees(np.linalg.norm(std[3:])))
    row["std_total_mm"] = float(np.linalg.norm(np.asarray(spread.total_std)[:3]) * 1e3) if spread else float("nan")
    row["covered"] = bool(row["err_stored_mm"] <= COVER * row["std_mm"])
    row["covered_total"] = bool(row["err_stored_mm"] <= COVER * row["std_total_mm"]) if spread else False
    row["spread_largest"] = spread.largest if spread else ""
    for kind, v in res.residual_rms.items():
        row[f"rms_{kind}"] = float(v)
    for g, v in res.parameters.items():  # the estimated groups: offsets in N, the mount in deg
        v = np.degrees(v) if g == "inclinometer-mount" else np.asarray(v)
        row[f"param_{g}"] = " ".join(f"{x:.4g}" for x in v)
    row["p0"] = " ".join(f"{x:.6f}" for x in p0)
    return row


def run_methods(robot, log, refs: dict, spec, picks: str) -> list[dict]:
    """The rows of every method on one log (``spec``: the run, :class:`_irma2025_files.Run`)."""
    rows = []
    for label, (sensors, estimate) in METHODS.items():
        res, t = timed(lambda: calibrate(robot, log, sensors=sensors, estimate=estimate, noise=NOISE))
        spread = None
        if res.answered:
            spread = model_spread(robot, log, res, noise=NOISE)
        row = {"run": spec.name, "K": spec.K, "picks": picks, "method": label, "sensors": sensors,
               "estimate": ",".join(estimate),
               **row_of(res, refs, t, spread)}
        if res.answered:
            row["f3_p0_nm"] = float(author.equilibrium_residuals(robot, res.p0)["F3_norm"][0])
        rows.append(row)
    return rows


def targets_vs_workspace(data: pathlib.Path, spec, targets) -> float:
    """The largest difference (N) of the run's targets (K, n) from the set-points of the struct
    ``out`` the author's workspace holds (``static_tensions``): which targets the run was driven to."""
    import scipy.io

    out = scipy.io.loadmat(data / spec.workspace, squeeze_me=True, struct_as_record=False, variable_names=["out"])
    return float(np.abs(np.asarray(out["out"].static_tensions, float).T - targets).max())


def author_part(data: pathlib.Path, robot, spec, ws: dict, refs: dict) -> tuple[dict, dict]:
    """The author's formulation on a run: its CSV row (its start pose against the references) and
    its summary (with the workspace's own metrics of the stored estimate, ``file_metrics``: its
    position error, mm, and the author's orientation metric, deg). When the stored estimate's sets are not picks 2..K (the medium run), the summary
    also has ``sets_2_to_K``: the same formulation with the final runs' sets, against the references."""
    est = author.author_estimate(data, spec.name, robot=robot, ws=ws)
    p0 = np.asarray(est["start_pose"], float)
    solve = est["solves"]["least_squares"]
    eq = author.equilibrium_residuals(robot, p0)
    row = {"run": spec.name, "K": spec.K, "picks": "author", "method": "author's formulation",
           "sensors": "load-cell,length,swivel,inclinometer,yaw (no equilibrium rows)", "estimate": "",
           "exit": "", "checks": "", "time_s": round(float(solve["time_s"]), 4),
           **errors(p0, refs),
           "f3_p0_nm": float(eq["F3_norm"][0]), "p0": " ".join(f"{x:.6f}" for x in p0)}
    summary = {"reproduced": est["reproduced"], "vs_X_sol": solve["vs_X_sol"],
               "time_s": solve["time_s"], "stored_time_s": est["comp_time_file_s"],
               "cost_at_X_sol": est["cost_at_X_sol"], "cost": solve["cost"],
               "residual_rms": est["residual_rms"], "weights": est["weights"],
               "sets": est["sets"], "workspace_layout": ws["layout"],
               "file_metrics": {"position_error_mm": ws["InitialPositionErrorNorm"] * 1e3,
                                "orientation_error_deg": ws["InitialOrientationError"]},
               "f3_p0_nm": float(eq["F3_norm"][0]),
               "f3_poses_median_nm": float(np.median(author.equilibrium_residuals(robot, est["X"])["F3_norm"]))}
    final_sets = np.arange(1, spec.K)
    if not np.array_equal(est["sets"], final_sets):
        alt = author.author_estimate(data, spec.name, robot=robot, ws=ws, sets=final_sets)
        summary["sets_2_to_K"] = {"start_pose": alt["start_pose"], **errors(np.asarray(alt["start_pose"]), refs),
                                  "vs_X_sol": alt["solves"]["least_squares"]["vs_X_sol"]}
    return row, summary


def detection_part(robot, stream, targets, picks0, refs: dict, spec) -> tuple[list[dict], dict]:
    """The rows of every method on the author's picks and on the detected equilibria, and the
    detection summaries (``detection_<picks>``, ``yaw_drift_<picks>``, ``detection_lines``,
    ``author_vs_detected_mm``)."""
    rows, summary, p0s = [], {}, {}
    for picks, kw in (("author", {"picks": picks0}), ("detected", {})):
        log, det = run_log(stream, targets=targets, **kw)
        idx = picks0 if picks == "author" else det.picks
        summary[f"detection_{picks}"] = {"equilibria": len(det.equilibria), "settled": int(det.settled.sum()),
                                         "unreached": [int(u.target) for u in det.unreached],
                                         "unsettled_flags": len(log.flags), "motion": motion(det, picks),
                                         "picks": [int(i) for i in idx]}
        if picks == "detected":
            summary["detection_lines"] = det.lines()
        incl = calibrate(robot, log, sensors=METHODS["+inclinometer"][0], noise=NOISE)
        summary[f"yaw_drift_{picks}"] = yaw_drift(stream, idx, incl, log)
        new = run_methods(robot, log, refs, spec, picks)
        rows += new
        p0s[picks] = {r["method"]: np.array([float(x) for x in r["p0"].split()]) for r in new}
    summary["author_vs_detected_mm"] = {m: float(np.linalg.norm(p0s["author"][m][:3] - p0s["detected"][m][:3]) * 1e3)
                                        for m in METHODS}
    return rows, summary


def study_run(data: pathlib.Path, robot, name: str) -> tuple[list[dict], dict]:
    """All rows of a run (a name of :data:`RUNS`) and its summary."""
    spec = author.run_spec(name)
    ws = author.load_workspace(data, name)  # read once, for the picks, the reference and the comparator
    picks0 = ws["meas_idx"] - 1  # the author's picks, 0-based
    stream, homing, report = read_irma_log_2025(data / spec.log, robot)
    targets = read_targets(data / spec.targets, robot.n)
    lab = author.lab_reference(data, name, robot=robot, ws=ws)
    refs = {"stored": ws["zeta_0_real"], "converged": np.asarray(lab["converged"]["pose"], float)}
    gap = author.pose_distance(refs["converged"], refs["stored"])
    summary = {"run": spec.name, "K": spec.K,
               "files": dict(zip(("log", "targets", "workspace", "parsed"), spec.files())),
               "reference_stored": refs["stored"].tolist(),
               "reference_converged": refs["converged"].tolist(),
               "reference_gap_mm": gap["distance_mm"], "reference_gap_deg": gap["geodesic_deg"],
               "reference_stored_vs_file": lab["stored_vs_file_max"],
               "reference_steps": {m: lab[m]["steps"] for m in ("stored", "converged")},
               "samples": {"homing": homing.N, "experiment": stream.N},
               "targets_vs_workspace_n": targets_vs_workspace(data, spec, targets)}
    summary["reproduction"] = reproduction(data, spec, robot, stream)
    rows, det_summary = detection_part(robot, stream, targets, picks0, refs, spec)
    summary.update(det_summary)
    row, summary["author"] = author_part(data, robot, spec, ws, refs)
    rows.append(row)
    summary["reference_f3_nm"] = {r: float(author.equilibrium_residuals(robot, ref)["F3_norm"][0])
                                  for r, ref in refs.items()}
    return rows, summary


def write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("IRMA4U_DATA"),
                    help="the folder of the lab's 2025 files (default: $IRMA4U_DATA)")
    ap.add_argument("--force", action="store_true", help="recompute even if the results are up to date")
    args = ap.parse_args(argv)
    if not args.data:
        ap.error("give the folder of the lab's 2025 files: --data FOLDER or IRMA4U_DATA=FOLDER")
    data = pathlib.Path(args.data)
    files = input_files(data)
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        ap.error(f"{data}: missing {', '.join(missing)}")
    outs = [RESULTS / "irma2025_accuracy.csv", RESULTS / "irma2025_accuracy.json"]
    inputs = {f.name: author.sha256(f) for f in files}  # the files by content: their folder is the user's
    prov = Provenance("irma2025_accuracy", script=__file__, params={"runs": list(RUNS), "inputs": inputs})
    if prov.is_fresh(outs) and not args.force:
        return 0
    robot, robot_report = read_irma_mat_robot(files[0])
    rows, summaries = [], []
    for name in RUNS:
        print(f"irma2025_accuracy: run {name} ...", file=sys.stderr)
        r, s = study_run(data, robot, name)
        rows += r
        summaries.append(s)
    write_csv(outs[0], rows)
    doc = {"source": SOURCE, "noise": NOISE.to_json(), "cover": COVER, "repeats": REPEATS,
           "robot": {"n": robot.n, "mass": robot.mass, "gravity": robot.gravity_vector.tolist()}, "runs": summaries,
           "unscored": author.UNSCORED}
    atomic_write_text(outs[1], json.dumps(doc, indent=2, default=float) + "\n")
    prov.write_meta(extra={"source": SOURCE, "rows": len(rows)})
    print(f"irma2025_accuracy: {len(rows)} rows written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

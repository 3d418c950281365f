"""The 2019 homing run of the real 3-cable GRAB prototype, calibrated, and how much the answer depends on choices.

Run: ``python experiments/real_robot_study.py [--force] [--seed S]``

Inputs (``data/real/grab33_2019/``, GPL-3.0, see its README): the robot file and the
measurement log that ``cdpr import-robot`` / ``cdpr import-log`` make from the lab's
configuration and controller log, the configuration itself (for its stored pulley frames),
the controller log (read again in the paper's reading, below) and the lab's own answer for
the start pose (``results.json``). There is no ground truth for this run (no motion
capture): the lab's answer is another estimate from the same data.

The two formulations and their logs. The committed log ``grab33_log.csv`` is the
importer's default reading: every one of the 27 logged equilibria is a measured set (row 0
the start, row 1 the same again with zero increments, row e + 1 the logged equilibrium e),
as the lab's homing code fits them: that log, as read, is the ``start-as-set``
formulation. The ``paper`` formulation fits the log of the ``first_equilibrium="start"``
reading of ``data.log`` (row e = logged equilibrium e, lam = 26, p0 from Eq. 15 after the
fit); the script asserts that :func:`cdprlib.io.logs.with_start_as_set` of it is the
committed log exactly, so the two cannot drift apart.

Numbering: every ``k`` in the outputs is the logged equilibrium's number, k = 0 the first
logged one (the start), k = 1..26 the others in time order, whatever the row it has in a
formulation's log (row k of the paper's log, row k + 1 of the committed one).

What it computes
----------------
* **Variants** (``real_robot_variants.csv``): the start pose calibrated with the search
  guess (no tension is used: the log's T columns are motor torques in per mille) under
  every combination of four choices:

  - formulation: ``start-as-set`` (the default import: every logged equilibrium, the
    start included, is a measured set of the fit, which is how the lab's own homing code
    treats the run) or ``paper`` (Eq. 21 over the logged equilibria k = 1..26 only, then
    p0 from Eq. 15);
  - weighting: ``unweighted`` (Eq. 21 as printed, SI units: the default) or ``scaled``
    (1 mm on the lengths, 0.1 deg on the swivel angles and 1 % of the weight m g on the
    equilibrium rows as the scales of the three residual kinds);
  - pulley frames (the configuration's are orthonormal only to 2.5e-3): ``k-kept`` (the
    importer's, :func:`cdprlib.io.irma.orthonormal_frame`: swivel axis k kept,
    i = j x k, j = k x i: the frames of the committed robot file), ``ij-kept`` (i kept, j
    orthogonalised against it, k = i x j: the stored k's third component changes sign on
    drive 0) or ``nearest`` (the nearest rotation, by SVD);
  - gravity: ``tilted`` (the configuration's grav_ax, 0.98 deg from -z) or ``minus-z``
    (the same magnitude along -z of the base frame).

  Each row: p0, its difference from the lab's, the residual RMS per kind, the cost, the
  condition number, the reported p0 standard deviation and its source, admissibility and
  the search's own evidence (how many starts reached the minimum, the next-best one).
* **Residuals** (``real_robot_residuals.csv``): per equilibrium and per cable, the length
  residual (mm) and the swivel-angle residual (deg) of the two default variants
  (unweighted, k-kept frames, tilted gravity; paper: k = 1..26, start-as-set: k = 0..26).
* **Leave one out** (``real_robot_loo.csv``): each logged equilibrium k = 1..26 left out
  in turn and the calibration redone (search guess), for both formulations: the shift of
  p0. The start, k = 0, is never left out (in ``start-as-set`` it is rows 0 and 1 of the
  log; so leaving out k is dropping row k + 1 there, row k in the paper's log).
* ``real_robot.json``: the lab's p0, the summary numbers quoted by the chapter, the
  importer's findings (near-duplicate equilibria, by logged equilibrium k; the encoders'
  resolution). ``lam`` is 26, the logged equilibria after the first (the paper
  formulation's lam; the start-as-set formulation fits lam + 1 = 27 sets).

A rerun with unchanged inputs returns at once (experiments/_provenance.py); ``--force``
recomputes. About a minute on two cores.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import pathlib
import sys
import time

import numpy as np
from tqdm import tqdm

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from cdprlib.calibration import CalibrationProblem, calibrate  # noqa: E402
from cdprlib.calibration.layout import make_layout  # noqa: E402
from cdprlib.calibration.model_spread import SCALED, scaled_weights  # noqa: E402
from cdprlib.io.irma import orthonormal_frame, read_irma_log, read_irma_robot  # noqa: E402
from cdprlib.io.logs import MeasurementLog, read_log, with_start_as_set  # noqa: E402
from cdprlib.robot import load_robot  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

from _provenance import RESULTS, Provenance  # noqa: E402

REAL = ROOT / "data" / "real" / "grab33_2019"
ROBOT = REAL / "grab33.toml"
LOG = REAL / "grab33_log.csv"
CONFIG = REAL / "Grab_prototype_33.json"
RAW_LOG = REAL / "data.log"
LAB = REAL / "results.json"
NAME = "real_robot"


FORMULATIONS = ("paper", "start-as-set")
WEIGHTINGS = ("unweighted", "scaled")
FRAMES = ("k-kept", "ij-kept", "nearest")
GRAVITIES = ("tilted", "minus-z")
DEFAULT = {"weighting": "unweighted", "frames": "k-kept", "gravity": "tilted"}

VARIANT_COLUMNS = (
    ["formulation", "weighting", "frames", "gravity", "success", "message_head"]
    + [f"p0_{c}" for c in ("x", "y", "z", "phi", "theta", "chi")]
    + ["dpos_lab_mm", "drot_lab_deg", "dx_lab_mm", "dy_lab_mm", "dz_lab_mm",
       "dphi_lab_deg", "dtheta_lab_deg", "dchi_lab_deg",
       "rms_length_mm", "rms_swivel_deg", "rms_equilibrium", "max_length_mm", "max_swivel_deg",
       "cost", "condition_number", "p0_std_x_mm", "p0_std_y_mm", "p0_std_z_mm",
       "p0_std_phi_deg", "p0_std_theta_deg", "p0_std_chi_deg", "uncertainty_source",
       "consistent", "admissible", "min_tension", "search_starts", "search_reached_best", "search_minima",
       "search_next_best_cost", "search_next_best_distance_mm", "search_skipped_inadmissible", "time_s"]
)


def lab_pose() -> np.ndarray:
    """(6,) the lab's start pose [x, y, z, phi, theta, chi] (m, rad) from results.json."""
    raw = json.loads(LAB.read_text(encoding="utf-8"))["init_pose"]
    return np.array([float(np.ravel(v)[0]) for v in raw])


def frames_variant(stored: np.ndarray, which: str) -> np.ndarray:
    """(n, 3, 3) orthonormal pulley frames (rows i, j, k) from the stored ones, by ``which``."""
    out = []
    for fr in stored:
        i, j, k = (v / np.linalg.norm(v) for v in fr)
        if which == "k-kept":  # the importer's frames
            i, j, k = orthonormal_frame(fr)
        elif which == "ij-kept":
            j = j - (j @ i) * i
            j /= np.linalg.norm(j)
            k = np.cross(i, j)
        elif which == "nearest":
            U, _, Vt = np.linalg.svd(np.array(fr))
            Q = U @ Vt
            if np.linalg.det(Q) < 0:  # pragma: no cover - the stored frames are right-handed
                raise ValueError("stored frame is left-handed")
            i, j, k = Q
        else:
            raise ValueError(which)
        out.append([i, j, k])
    return np.array(out)


def robot_variant(robot, stored_frames, frames: str, gravity: str):
    """The robot with the chosen pulley frames and gravity (everything else unchanged)."""
    g = robot.gravity_vector if gravity == "tilted" else np.array([0.0, 0.0, -robot.gravity])
    return dataclasses.replace(robot, frames=frames_variant(stored_frames, frames), gravity=g.tolist(),
                               gravity_vector=None, name=f"{robot.name} [{frames}, gravity {gravity}]")


def weights_for(robot, weighting: str):
    """None (unweighted) or the (6 + n,) row weights of the ``scaled`` weighting."""
    if weighting == "unweighted":
        return None
    return scaled_weights(robot, make_layout(robot.n, 1, ("swivel", "length")))


def formulation_logs(robot) -> dict[str, MeasurementLog]:
    """The log each formulation fits: ``start-as-set`` the committed log as read, ``paper``
    the ``first_equilibrium="start"`` reading of the controller log. Asserts that the
    committed log is the paper's with its start as a set, exactly."""
    committed = read_log(LOG, robot)
    paper = read_irma_log(RAW_LOG, robot, config=CONFIG, first_equilibrium="start")[0]
    again = with_start_as_set(paper)
    for attr in ("T", "dl", "dsigma"):
        assert np.array_equal(getattr(again, attr), getattr(committed, attr)), \
            f"{LOG.name} is not the start-as-set reading of {RAW_LOG.name} ({attr}): rerun cdpr import-log"
    assert committed.tension_unit == paper.tension_unit and committed.acc is None
    return {"paper": paper, "start-as-set": committed}


#: The row of logged equilibrium k in each formulation's log.
ROW_SHIFT = {"paper": 0, "start-as-set": 1}


def solve(robot, log: MeasurementLog, weighting: str, seed: int):
    """The search-guess calibration of ``log`` (a formulation's log)."""
    return calibrate(robot, log, guess="search", seed=seed, weights=weights_for(robot, weighting))


def unweighted_residual(robot, log: MeasurementLog, res) -> np.ndarray:
    """(sets, 6 + n) the residual G of Eq. (20) at the solution, unweighted (rad, m, N or N m)."""
    prob = CalibrationProblem(robot, log)
    return prob.residual(res.x).reshape(prob.lam, prob.m)


def _f(x) -> str:
    return "" if x is None or (isinstance(x, float) and not math.isfinite(x)) else repr(float(x))


def variant_row(res, r, lab, formulation, weighting, frames, gravity) -> dict:
    """One row of the variants table; ``r`` the unweighted residual (sets, 6 + n)."""
    d = res.p0 - lab
    std = res.p0_std
    n = res.l0.size
    s = getattr(res, "search", None)
    rms = res.residual_rms
    return {
        "formulation": formulation, "weighting": weighting, "frames": frames, "gravity": gravity,
        "success": bool(res.answered), "message_head": res.message.split(";")[0][:120],
        **{f"p0_{c}": _f(v) for c, v in zip(("x", "y", "z", "phi", "theta", "chi"), res.p0)},
        "dpos_lab_mm": _f(1e3 * np.linalg.norm(d[:3])), "drot_lab_deg": _f(np.degrees(np.abs(d[3:]).max())),
        **{f"d{c}_lab_mm": _f(1e3 * v) for c, v in zip("xyz", d[:3])},
        **{f"d{c}_lab_deg": _f(np.degrees(v)) for c, v in zip(("phi", "theta", "chi"), d[3:])},
        "rms_length_mm": _f(1e3 * rms["length_m"]), "rms_swivel_deg": _f(np.degrees(rms["swivel_rad"])),
        "rms_equilibrium": _f(rms["equilibrium"]),
        "max_length_mm": _f(1e3 * np.abs(r[:, n:2 * n]).max()),
        "max_swivel_deg": _f(np.degrees(np.abs(r[:, :n]).max())),
        "cost": _f(res.cost), "condition_number": _f(res.condition_number),
        **{f"p0_std_{c}_mm": _f(1e3 * v) for c, v in zip("xyz", std[:3])},
        **{f"p0_std_{c}_deg": _f(np.degrees(v)) for c, v in zip(("phi", "theta", "chi"), std[3:])},
        "uncertainty_source": res.uncertainty_source, "consistent": bool(res.consistent),
        "admissible": bool(res.admissible), "min_tension": _f(res.min_tension),
        "search_starts": "" if s is None else s.starts,
        "search_reached_best": "" if s is None else s.reached_best,
        "search_next_best_cost": "" if s is None else _f(s.next_best_cost),
        "search_minima": "" if s is None else s.minima,
        "search_next_best_distance_mm": "" if s is None or s.next_best_p0_distance is None
        else _f(1e3 * s.next_best_p0_distance),
        "search_skipped_inadmissible": "" if s is None else s.skipped_inadmissible,
        "time_s": _f(res.time_s),
    }


def drop_set(log: MeasurementLog, k: int) -> MeasurementLog:
    """The log without its row k (a measurement set, 1..lam)."""
    keep = [j for j in range(log.lam + 1) if j != k]
    return MeasurementLog(T=log.T[keep], dl=log.dl[keep], dsigma=log.dsigma[keep], source=log.source,
                          tension_unit=log.tension_unit)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="seed of the search guess")
    ap.add_argument("--force", action="store_true", help="recompute even when the results are up to date")
    args = ap.parse_args(argv)

    outs = {k: RESULTS / f"{NAME}{k}" for k in ("_variants.csv", "_residuals.csv", "_loo.csv", ".json")}
    prov = Provenance(NAME, script=__file__, data=[ROBOT, LOG, CONFIG, RAW_LOG, LAB],
                      params={"seed": args.seed})
    if prov.is_fresh(list(outs.values())) and not args.force:
        print(f"{NAME}: up to date")
        return 0

    t_start = time.perf_counter()
    robot = load_robot(ROBOT)
    logs = formulation_logs(robot)
    log = logs["paper"]  # the logged equilibria as they come: row k = logged equilibrium k
    _, robot_report = read_irma_robot(CONFIG)
    _, log_report = read_irma_log(RAW_LOG, robot, config=CONFIG)
    stored = np.asarray(robot_report.raw_frames)
    lab = lab_pose()

    # ---- every combination of the four choices
    rows, results = [], {}
    combos = [(f, w, fr, g) for f in FORMULATIONS for w in WEIGHTINGS for fr in FRAMES for g in GRAVITIES]
    for f, w, fr, g in tqdm(combos, desc="variants", file=sys.stderr):
        rb = robot_variant(robot, stored, fr, g)
        res = solve(rb, logs[f], w, args.seed)
        results[(f, w, fr, g)] = res
        rows.append(variant_row(res, unweighted_residual(rb, logs[f], res), lab, f, w, fr, g))

    # ---- residuals per equilibrium and cable of the two default variants
    res_rows = []
    n = robot.n
    for f in FORMULATIONS:
        res = results[(f, "unweighted", "k-kept", "tilted")]
        r = unweighted_residual(robot, logs[f], res)
        ks = range(1 - ROW_SHIFT[f], log.lam + 1)  # the set in row j is logged equilibrium j - ROW_SHIFT
        assert len(ks) == len(r)
        for row, k in zip(r, ks):
            for i in range(n):
                res_rows.append({"formulation": f, "k": k, "cable": i + 1,
                                 "length_mm": _f(1e3 * row[n + i]), "swivel_deg": _f(np.degrees(row[i]))})

    # ---- each equilibrium left out in turn
    loo_rows = []
    for f in FORMULATIONS:
        full = results[(f, "unweighted", "k-kept", "tilted")].p0
        for k in tqdm(range(1, log.lam + 1), desc=f"leave one out ({f})", file=sys.stderr):
            res = solve(robot, drop_set(logs[f], k + ROW_SHIFT[f]), "unweighted", args.seed)
            d = res.p0 - full
            loo_rows.append({"formulation": f, "k": k, "success": bool(res.answered),
                             **{f"d{c}_mm": _f(1e3 * v) for c, v in zip("xyz", d[:3])},
                             **{f"d{c}_deg": _f(np.degrees(v)) for c, v in zip(("phi", "theta", "chi"), d[3:])},
                             "dpos_mm": _f(1e3 * np.linalg.norm(d[:3])),
                             "drot_deg": _f(np.degrees(np.abs(d[3:]).max()))})

    def write_csv(path, dict_rows, columns):
        buf = io.StringIO()
        wr = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
        wr.writeheader()
        wr.writerows(dict_rows)
        atomic_write_text(path, buf.getvalue())

    write_csv(outs["_variants.csv"], rows, VARIANT_COLUMNS)
    write_csv(outs["_residuals.csv"], res_rows, ["formulation", "k", "cable", "length_mm", "swivel_deg"])
    write_csv(outs["_loo.csv"], loo_rows, ["formulation", "k", "success", "dx_mm", "dy_mm", "dz_mm",
                                           "dphi_deg", "dtheta_deg", "dchi_deg", "dpos_mm", "drot_deg"])

    ctrl = log_report.controller_ratio
    summary = {
        "lab_p0": lab.tolist(),
        "robot": str(ROBOT.relative_to(ROOT)), "log": str(LOG.relative_to(ROOT)),
        "lam": log.lam, "n": n, "tension_unit": log.tension_unit,
        "gravity_tilt_deg": robot.gravity_tilt_deg,
        "frame_correction": float(robot_report.max_correction),
        "near_duplicates": [{"k": nd.equilibrium, "step": nd.step, "max_dl_m": nd.max_dl, "max_dsigma_rad": nd.max_dsigma}
                            for nd in log_report.near_duplicates],
        "duplicate_tolerance": list(log_report.duplicate_tolerance),
        "encoder_resolution": {"length_m_per_count": [c[0] for c in ctrl],
                               "swivel_rad_per_count": [c[1] for c in ctrl]},
        "scales": dict(SCALED),
        "seed": args.seed,
        "seconds": time.perf_counter() - t_start,
    }
    atomic_write_text(outs[".json"], json.dumps(summary, indent=1, allow_nan=False) + "\n")
    prov.write_meta(extra={"variants": len(rows), "loo": len(loo_rows)})
    print(f"{NAME}: {len(rows)} variants, {len(loo_rows)} leave-one-out fits in {summary['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Planning the acquisition: planned set-points against the schedule of Sec. 4, checked by Monte Carlo. SIMULATED.

For each robot case (:data:`CASES`: the paper's robot at the resolution of its encoders and
at the default noise, the 4-cable example, the GRAB prototype's geometry of
data/real/grab33_2019/), with the tension limits of its Sec. 4 schedule [T0, Tm]:

* the Sec. 4 schedule (``cdprlib.acquisition.tension_schedule``, lam of the case) judged as
  a plan (``cdprlib.planning.evaluate_setpoints``): its predicted p0 std and bias, time and
  safety margins; its predicted root mean square error per coordinate (std and bias in
  quadrature) sets the **target**, the largest of the position and of the angle coordinates;
* the plan for that target (``cdprlib.planning.plan_acquisition``, default candidates and
  criterion);
* how many sets the Sec. 4 schedule needs to meet the same target (the smallest lam, a
  multiple of 2n, whose prediction meets it);
* a Monte Carlo of both designs: ``simulate_acquisition(robot, setpoints=T, model=noise,
  seed=s)`` for s = 0 .. seeds - 1, each calibrated with the declared noise
  (``calibrate(robot, log, noise=noise)``, the default guess); the error of p0 per coordinate;
* the sequential mode run step by step (``plan_acquisition(measured=..., max_new=1)``) until it
  says stop; it must give the offline plan's set-points;
* the criteria compared on the same candidates: ``trace`` (the default), ``worst``, and a
  random order of the safe candidates (each taken when its move is safe) as the baseline.

On the paper's robot at the default noise, the effect of estimating a parameter group
(``winch-scale``): the plan made for it against the plan made without it, each predicted
under the calibration with the group, and a Monte Carlo of each calibrated with the group.

On random robots it has never seen (``experiments/_random_robots.py``, n = 2..5,
:data:`RANDOM_PER_N` each), at the default noise, with the target of the robot's own Sec. 4
schedule and a target :data:`HARD` times smaller: the plan either meets its target in the
Monte Carlo (at least 90 % of the p0 components within 2 target std) or says that it cannot.
Where the determinacy checks (``SafetyLimits.min_tension_z``, ``min_pose_determinacy``) drop
candidates, the hard plan is also made without them (both 0) and simulated the same way.

Outputs: ``data/results/planning_study.csv`` (one row per Monte Carlo calibration: case,
design, seed, success, exit-relevant checks, the error and p0_std per coordinate),
``data/results/planning_study.json`` (per case: the target, both designs' predictions, sets,
times, margins, the plan's set-points, the Monte Carlo summaries, the schedule's sets for the
target, the sequential run, the criteria; the winch-scale comparison; the random robots),
``data/results/planning_study.meta.json`` (provenance). Returns at once when its inputs are
unchanged; ``--force`` reruns. Run: ``python experiments/planning_study.py`` (a few minutes).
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
from tqdm import tqdm

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _provenance import RESULTS, Provenance  # noqa: E402
from _random_robots import UnusableSpec, build_case, draw_specs  # noqa: E402
import cdprlib  # noqa: E402
from cdprlib.acquisition import sensor_log, simulate_acquisition, tension_schedule  # noqa: E402
from cdprlib.calibration import calibrate  # noqa: E402
from cdprlib.continuation import AcquisitionError  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE, MeasurementModel  # noqa: E402
from cdprlib.planning import (PlanningError, SafetyLimits, Target, design_model, determined,  # noqa: E402
                              evaluate_setpoints, move, plan_acquisition, safe_candidates)
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "planning_study"
COMP = ("x", "y", "z", "phi", "theta", "chi")
ROBOTS = {"paper": ROOT / "data" / "robots" / "cablecon2019.toml",
          "4-cable example": ROOT / "data" / "robots" / "example_4cables.toml",
          "GRAB geometry": ROOT / "data" / "real" / "grab33_2019" / "grab33.toml"}
#: The paper's encoders (Sec. 5.2: 16 bits per swivel turn, 20 per motor turn) on an assumed
#: 30 mm winch drum (the paper gives none), quantization only.
PAPER_ENCODERS = MeasurementModel(quantize=True, drum_radius=0.03)
#: The cases: name -> (robot, T0, Tm, lam, noise name).
CASES = {
    "paper, encoders": ("paper", 40.0, 80.0, 60, "paper encoders"),
    "paper, default noise": ("paper", 40.0, 80.0, 60, "default"),
    "4-cable example": ("4-cable example", 20.0, 35.0, 48, "default"),
    "GRAB geometry": ("GRAB geometry", 35.0, 50.0, 60, "default"),
}
NOISES = {"paper encoders": PAPER_ENCODERS, "default": DEFAULT_NOISE}
#: Random robots per cable count, the study seed of their specs, and the harder target's factor.
RANDOM_PER_N, RANDOM_SEED, HARD = 3, 2026, 0.25
#: A coordinate's Monte Carlo "within 2 target std" share that counts as meeting the target.
WITHIN_2STD = 0.9
#: The share of a Monte Carlo's calibrations that must give an answer for a design to meet its target.
ANSWERED = 0.95


def _v(a) -> list:
    return [None if not math.isfinite(float(x)) else float(x) for x in np.ravel(a)]


def design_summary(plan) -> dict:
    """The prediction, size, time and margins of a plan or an evaluated schedule."""
    rep = plan.report()
    return {k: rep[k] for k in ("sets", "met", "reason", "p0_std", "p0_bias", "p0_rmse", "ratio_to_target",
                                "acquisition_time_s", "min_swivel_clearance_rad", "min_stability_margin", "min_tension_z",
                                "tension_range_N", "refused_moves")} | {"T": plan.T.tolist()}


def monte_carlo(robot, T, noise, seeds, calib, label, bar) -> list[dict]:
    """Calibrations of ``seeds`` noisy simulations along the set-points T (rows of the CSV); ``calib``
    the calibration's options (``sensors``: the log records those, an accelerometer with the
    noise's ``acc_std``)."""
    rows = []
    for s in range(seeds):
        acq = simulate_acquisition(robot, setpoints=T, model=noise, seed=s)
        sensors = calib.get("sensors", ("swivel", "length"))
        log = acq.to_log() if tuple(sensors) == ("swivel", "length") else sensor_log(acq, robot, sensors, seed=s)
        res = calibrate(robot, log, noise=noise, **calib)
        ok = bool(res.answered)
        err = res.p0 - acq.p0 if ok else np.full(6, np.nan)
        std = res.p0_std if ok else np.full(6, np.nan)
        rows.append({**label, "seed": s, "success": bool(res.success), "answered": ok,
                     "checks_failed": ";".join(res.checks_failed),
                     **{f"err_{c}": float(v) for c, v in zip(COMP, err)},
                     **{f"p0_std_{c}": float(v) for c, v in zip(COMP, std)}})
        bar.update()
    return rows


def mc_summary(rows: list[dict], target: Target, predicted) -> dict:
    """The Monte Carlo against the prediction and the target: empirical RMS error per coordinate
    (over the calibrations that answered), its ratio to the predicted one, the share of the
    components within 2 target std (a calibration that gave no answer counts as outside), and the
    verdicts: the target is met when at least :data:`ANSWERED` of the calibrations answered and
    every coordinate's RMS is within the target up to the sampling allowance of an RMS over N
    draws, 2 sqrt(1 / (2 N))."""
    E = np.array([[r[f"err_{c}"] for c in COMP] for r in rows if r["answered"]], float).reshape(-1, 6)
    n, total = E.shape[0], len(rows)
    rms = np.sqrt(np.mean(E ** 2, axis=0)) if n else np.full(6, np.nan)
    allow = 2.0 * math.sqrt(1.0 / (2.0 * max(n, 1)))
    ratio = rms / np.asarray(predicted, float)
    within = float((np.abs(E) <= 2.0 * target.scale[None, :]).sum() / (6.0 * total)) if total else math.nan
    answered = n / total if total else math.nan
    return {"calibrations": total, "answered": n, "answered_share": answered,
            "success": int(sum(r["success"] for r in rows)),
            "rms_error": _v(rms), "rms_over_predicted": _v(ratio), "sampling_allowance": allow,
            "prediction_matches": bool(n and (np.abs(ratio - 1.0) <= allow + 0.05).all()),
            "share_within_2_target_std": within,
            "meets_target": bool(n and answered >= ANSWERED and (rms <= target.scale * (1.0 + allow)).all()),
            "meets_within_2std_rule": bool(n and within >= WITHIN_2STD)}


def schedule_sets_for(robot, T0, Tm, limits, noise, target, lam_max: int = 600, sensors=("swivel", "length")):
    """The smallest lam (a multiple of 2n) whose Sec. 4 schedule's prediction meets the target, or None."""
    n = robot.n
    for lam in range(2 * n, lam_max + 1, 2 * n):
        try:
            ev = evaluate_setpoints(robot, tension_schedule(T0, Tm, lam), limits, noise, target, sensors=sensors)
        except PlanningError:
            continue
        if ev.met:
            return lam
    return None


def sequential_run(robot, T0, limits, noise, target, max_steps: int = 200, sensors=("swivel", "length")) -> dict:
    """The sequential mode step by step: the set-points it proposes until it says stop."""
    measured = np.zeros((0, robot.n))
    steps = 0
    while steps < max_steps:
        p = plan_acquisition(robot, T0, limits, noise, target, measured=measured, max_new=1, sensors=sensors)
        if p.sets == p.measured:
            return {"sets": int(p.sets), "stopped": bool(p.met), "reason": p.reason, "T": p.T.tolist()}
        measured = p.T[1:]
        steps += 1
    return {"sets": int(measured.shape[0]), "stopped": False, "reason": "step limit", "T": None}


def random_order(robot, T0, limits, noise, target, seed: int = 0, max_sets: int = 300,
                 sensors=("swivel", "length")) -> dict:
    """The baseline: the planner's candidates (each safe at its own equilibrium, its pose and
    tensions determined by its readings) in a random order,
    each taken when its move from the current set-point is safe, until the target is met (the
    prediction of the sets taken, checked with the bias by ``evaluate_setpoints``)."""
    p0 = plan_acquisition(robot, T0, limits, noise, target, max_sets=1, sensors=sensors).poses[0]
    pool, poses, _ = safe_candidates(robot, T0, p0, limits)
    dm = design_model(robot, T0, p0, pool, poses, noise, sensors=sensors)
    usable = determined(dm, limits.min_tension_z, limits.min_pose_determinacy)[0]
    chosen, T, P = [], [np.asarray(T0, float)], [p0]
    for c in np.random.default_rng(seed).permutation(pool.shape[0]):
        if not usable[c]:
            continue
        mv = move(robot, T[-1], P[-1], pool[c], limits, expected=poses[c])
        if not mv.ok:
            continue
        chosen.append(int(c))
        T.append(pool[c])
        P.append(mv.pose)
        try:
            std = np.sqrt(np.clip(np.diag(dm.covariance(chosen)), 0.0, None))
        except np.linalg.LinAlgError:
            continue
        if len(chosen) >= 3 and (std <= target.scale).all() and evaluate_setpoints(
                robot, np.asarray(T), limits, noise, target, sensors=sensors).met:
            return {"sets": len(chosen), "met": True}
        if len(chosen) >= max_sets:
            break
    return {"sets": len(chosen), "met": False}


def robot_case(robot, T0, Tm, lam, noise, seeds, bar, full: bool = True, sensors=("swivel", "length"),
               design=None, start=None, min_clearance=None, checks: bool = True) -> tuple[dict, list[dict]]:
    """One robot case (module docstring): the schedule, the target, the plan, the Monte Carlo of both;
    with ``full`` the schedule's sets for the target, the sequential run and the criteria too;
    ``sensors`` those of the calibration (and of the simulated logs); ``design`` (K + 1, n): other
    set-points to compare with instead of the Sec. 4 schedule of lam, and ``start`` (n,) the start
    tensions when they are not the lower limits T0 (the limits are [T0, Tm] either way);
    ``min_clearance`` (rad) instead of the planner's default swivel clearance; without ``checks`` the
    planner's determinacy checks are off (``min_tension_z`` and ``min_pose_determinacy`` 0)."""
    kw = {"sensors": tuple(sensors)}
    n = robot.n
    T0, Tm = np.full(n, T0) if np.ndim(T0) == 0 else np.asarray(T0, float), \
        np.full(n, Tm) if np.ndim(Tm) == 0 else np.asarray(Tm, float)
    limits = SafetyLimits.make(n, T0, Tm, **({} if min_clearance is None else {"min_clearance": min_clearance}),
                               **({} if checks else {"min_tension_z": 0.0, "min_pose_determinacy": 0.0}))
    T_start = T0 if start is None else np.asarray(start, float)
    compared = tension_schedule(T0, Tm, lam) if design is None else np.asarray(design, float)
    sched = evaluate_setpoints(robot, compared, limits, noise, Target(1.0, 1.0), **kw)
    target = Target(float(sched.rmse_p0[:3].max()), float(sched.rmse_p0[3:].max()))
    sched = evaluate_setpoints(robot, sched.T, limits, noise, target, **kw)
    t = time.perf_counter()
    plan = plan_acquisition(robot, T_start, limits, noise, target, **kw)
    plan_s = time.perf_counter() - t
    out = {"n": n, "T0": T0.tolist(), "Tm": Tm.tolist(), "lam": lam, "noise": noise.to_json(),
           "min_clearance_rad": limits.min_clearance,
           "target": {"position_m": target.position, "angle_rad": target.angle},
           "schedule": design_summary(sched), "plan": design_summary(plan) | {"planning_s": plan_s},
           "pool": plan.report()["pool"]}
    rows = []
    for which, T in (("schedule", sched.T), ("plan", plan.T)):
        r = monte_carlo(robot, T, noise, seeds, kw, {"design": which}, bar)
        out[f"mc_{which}"] = mc_summary(r, target, (sched if which == "schedule" else plan).rmse_p0)
        rows += r
    if full:
        out["schedule_sets_for_target"] = (None if design is not None else
                                           schedule_sets_for(robot, T0, Tm, limits, noise, target, **kw))
        seq = sequential_run(robot, T_start, limits, noise, target, **kw)
        same = seq["T"] is not None and np.shape(seq["T"]) == plan.T.shape and np.allclose(seq["T"], plan.T)
        out["sequential"] = seq | {"same_as_plan": bool(same)}
        worst = plan_acquisition(robot, T_start, limits, noise, target, criterion="worst", **kw)
        out["criteria"] = {"trace": {"sets": plan.sets, "met": plan.met},
                           "worst": {"sets": worst.sets, "met": worst.met},
                           "random order": random_order(robot, T_start, limits, noise, target, **kw)}
    return out, rows


def winch_scale_case(robot, base: dict, seeds, bar) -> tuple[dict, list[dict]]:
    """The plan made for a calibration that estimates ``winch-scale`` against the plan made without
    it, both predicted under that calibration, and a Monte Carlo of each calibrated with the group."""
    T0, Tm = np.asarray(base["T0"]), np.asarray(base["Tm"])
    target = Target(base["target"]["position_m"], base["target"]["angle_rad"])
    limits = SafetyLimits.make(robot.n, T0, Tm)
    ws = {"estimate": ("winch-scale",)}
    plan_ws = plan_acquisition(robot, T0, limits, DEFAULT_NOISE, target, **ws)
    designs = {"plan without the group": np.asarray(base["plan"]["T"]), "plan for the group": plan_ws.T,
               "schedule": np.asarray(base["schedule"]["T"])}
    out, rows = {"target": base["target"]}, []
    for name, T in designs.items():
        ev = evaluate_setpoints(robot, T, limits, DEFAULT_NOISE, target, **ws)
        out[name] = {"sets": ev.sets, "predicted_with_group": design_summary(ev)}
        if name != "schedule":
            r = monte_carlo(robot, T, DEFAULT_NOISE, seeds, ws, {"design": f"winch-scale: {name}"}, bar)
            out[name]["mc_with_group"] = mc_summary(r, target, ev.rmse_p0)
            rows += r
    return out, rows


def random_robots(seeds, bar) -> tuple[list[dict], list[dict]]:
    """Robots never seen (module docstring): the easy target (the robot's own schedule's) and a hard one."""
    out, rows = [], []
    for n in range(2, 6):
        for spec in draw_specs(n, RANDOM_PER_N, RANDOM_SEED):
            try:
                case = build_case(spec)
            except UnusableSpec as exc:
                out.append({"n": n, "seed": spec.seed, "usable": False, "why": str(exc)})
                continue
            label = {"case": f"random n={n} seed={spec.seed}"}
            try:
                res, r = robot_case(case.robot, case.T0, case.Tm, spec.lam, DEFAULT_NOISE, seeds, bar, full=False)
            except (PlanningError, AcquisitionError, ValueError) as exc:
                out.append({"n": n, "seed": spec.seed, "usable": True, "planned": False, "why": str(exc)})
                continue
            rows += [x | label for x in r]
            limits = SafetyLimits.make(n, case.T0, case.Tm)
            hard = Target(HARD * res["target"]["position_m"], HARD * res["target"]["angle_rad"])
            ph = plan_acquisition(case.robot, case.T0, limits, DEFAULT_NOISE, hard)
            entry = {"n": n, "seed": spec.seed, "usable": True, "planned": True, "lam": spec.lam,
                     "layout": spec.layout, "axes": spec.axes, "easy": res,
                     "hard": {"target": {"position_m": hard.position, "angle_rad": hard.angle},
                              "plan": design_summary(ph), "pool": ph.report()["pool"]}}
            if ph.met:
                rh = monte_carlo(case.robot, ph.T, DEFAULT_NOISE, seeds, {}, {"design": "plan (hard)"} | label, bar)
                entry["hard"]["mc_plan"] = mc_summary(rh, hard, ph.rmse_p0)
                rows += rh
            if ph.pool_determined < ph.pool_safe:  # what the determinacy checks change
                off = SafetyLimits.make(n, case.T0, case.Tm, min_tension_z=0.0, min_pose_determinacy=0.0)
                pu = plan_acquisition(case.robot, case.T0, off, DEFAULT_NOISE, hard)
                entry["hard"]["unchecked"] = {"plan": design_summary(pu)}
                if pu.met:
                    ru = monte_carlo(case.robot, pu.T, DEFAULT_NOISE, seeds, {},
                                     {"design": "plan (hard, no determinacy checks)"} | label, bar)
                    entry["hard"]["unchecked"]["mc_plan"] = mc_summary(ru, hard, pu.rmse_p0)
                    rows += ru
            out.append(entry)
    return out, rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200, help="Monte Carlo simulations per design (default 200)")
    ap.add_argument("--random-seeds", type=int, default=100, help="the same on the random robots (default 100)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    csv_out, json_out = RESULTS / f"{NAME}.csv", RESULTS / f"{NAME}.json"
    prov = Provenance(NAME, script=__file__, data=list(ROBOTS.values()),
                      params={"seeds": args.seeds, "random_seeds": args.random_seeds, "cases": CASES,
                              "random_per_n": RANDOM_PER_N, "random_seed": RANDOM_SEED, "hard": HARD})
    if not args.force and prov.is_fresh([csv_out, json_out]):
        return 0
    t_all = time.perf_counter()
    robots = {k: cdprlib.load_robot(v) for k, v in ROBOTS.items()}
    total = args.seeds * (2 * len(CASES) + 2) + args.random_seeds * 3 * 4 * RANDOM_PER_N
    bar = tqdm(total=total, desc=NAME, unit="cal", file=sys.stderr, dynamic_ncols=True)
    doc, rows = {"cases": {}}, []
    for name, (rname, T0, Tm, lam, noise) in CASES.items():
        res, r = robot_case(robots[rname], T0, Tm, lam, NOISES[noise], args.seeds, bar)
        doc["cases"][name] = res | {"robot": str(ROBOTS[rname].relative_to(ROOT)), "noise_name": noise}
        rows += [x | {"case": name} for x in r]
    doc["winch_scale"], r = winch_scale_case(robots["paper"], doc["cases"]["paper, default noise"], args.seeds, bar)
    rows += [x | {"case": "paper, default noise"} for x in r]
    doc["random_robots"], r = random_robots(args.random_seeds, bar)
    rows += r
    bar.close()
    df = pd.DataFrame(rows)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    atomic_write_text(json_out, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={"outputs": [csv_out.name, json_out.name], "rows": len(df), "elapsed_s": elapsed,
                           "machine_note": "2 shared cores; elapsed time of one run, indicative only"})
    for name, c in doc["cases"].items():
        print(f"{NAME}: {name}: schedule {c['schedule']['sets']} sets, plan {c['plan']['sets']} sets; Monte Carlo "
              f"meets the target: schedule {c['mc_schedule']['meets_target']}, plan {c['mc_plan']['meets_target']}")
    print(f"{NAME}: wrote {csv_out.name} ({len(df)} rows) and {json_out.name} in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

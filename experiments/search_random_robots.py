"""The tension-free search (``calibrate(..., guess="search")``) on random robots of every layout.

Robots: ``--robots-per-n`` usable random robots (default 80) for each number of cables n =
2, 3, 4, 5, drawn by the hypothesis strategy of ``experiments/_random_robots.py`` (the one
the tests sample; its docstring describes the robots and when a drawn one is drawn again):
pulleys on regular polygons and on rectangles, swivel axes horizontal, tilted and vertical,
platforms attached above or below their centre of mass, lam a multiple of 2n from 2n to 60,
the acquisition of Sec. 4 (:func:`cdprlib.simulate_acquisition`). The specs are drawn by
hypothesis's generation phase seeded with ``STUDY_SEED + n`` (deterministic for a
hypothesis version, recorded); a spec whose 40 draws of the geometry are all unusable is
replaced by the next one, and counted.

For each robot, default settings (32 starts a round, seed 0) on logs whose T columns are
declared per mille (so that a search that read them could not pass):

* ideal measurements: the search recovers the truth when the calibration succeeds (every
  check passed, the minimum not ambiguous) with p0 within :data:`RECOVERY_TOL` of the truth
  (max over the coordinates, m and rad); the target is :data:`TARGET` of the robots;
* the default noise of :mod:`cdprlib.noise` (:data:`cdprlib.noise.DEFAULT_NOISE`: 0.1 mm,
  1 mrad, 0.5 N on the set-points; ``simulate_acquisition(..., seed=NOISE_SEED)``), and as
  reference the calibration started at the truth (its sigma0, l0 and poses): the search
  finds the reference's minimum when its p0 is within 1e-6 of the reference's, or its cost
  is not above the reference's (a noisy log has ripples of nearby minima; one lower than
  the one the truth leads to is as good an answer).

A *false flag* is ``ambiguous_minimum`` on an answer that is right: the truth (ideal) or the
reference's minimum when the reference passed every check (noisy). The study reports the
false-flag rates of both, the recovery per n, layout, swivel axes and attachment, every
failure with its reason, the redrawn robots and why, and the times of the guess.

Outputs: ``data/results/search_random_robots.csv`` (one row per robot) and
``data/results/search_random_robots.meta.json`` (provenance, the counts; the script
returns at once when its inputs are unchanged, ``--force`` reruns). Times are of one run
on a machine of 2 shared cores: indicative only (experiments/bench_guess.py measures the
search's time with repeats).

Run: ``python experiments/search_random_robots.py`` (about 20 min).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import pathlib
import sys
import time

import hypothesis
import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _provenance import RESULTS, Provenance  # noqa: E402
from _random_robots import (AXES, ATTACHMENTS, LAYOUTS, REDRAW_REASONS, UnusableSpec, build_case, draw_specs,  # noqa: E402
                            truth_guess)

import cdprlib  # noqa: E402
from cdprlib.calibration import SEARCH_STARTS, SearchError, calibrate  # noqa: E402
from cdprlib.continuation import AcquisitionError  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE  # noqa: E402
from cdprlib.progress import progress_bar  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "search_random_robots"
#: The calibrated p0 recovers the truth when within this (max over the coordinates, m and rad).
RECOVERY_TOL = 1e-8
#: The search's answer is the reference's minimum (noisy logs) when its p0 is within this of it.
SAME_MINIMUM = 1e-6
#: The fraction of the robots (ideal measurements) whose truth the search must recover.
TARGET = 0.99
STUDY_SEED = 2019
NOISE_SEED = 1
CABLES = (2, 3, 4, 5)


def _search_fields(res, prefix: str) -> dict:
    sm = res.search
    keep = ("starts", "rounds", "converged", "reached_best", "minima", "chi2", "dof", "p_value", "chi2_gap",
            "separation", "ambiguous", "ambiguity")
    doc = sm.to_json() if sm is not None else {}
    return {f"{prefix}search_{k}": doc.get(k) for k in keep}


def ideal_run(case) -> dict:
    """The search on the ideal log of a case."""
    acq = case.acquisition
    log = dataclasses.replace(acq.to_log(), tension_unit="permille")
    t = time.perf_counter()
    try:
        res = calibrate(case.robot, log, guess="search")
    except SearchError as exc:
        return {"recovered": False, "success": False, "checks_failed": "search_failed", "p0_error": math.nan,
                "failure": f"search_failed: {exc}", "total_s": time.perf_counter() - t}
    total = time.perf_counter() - t
    err = float(np.abs(res.p0 - acq.p0).max()) if np.isfinite(res.p0).all() else math.nan
    recovered = bool(res.success and err < RECOVERY_TOL)
    why = "" if recovered else (",".join(res.checks_failed) or f"p0 {err:.2e} from the truth")
    return {"recovered": recovered, "success": bool(res.success), "checks_failed": ",".join(res.checks_failed),
            "p0_error": err, "right_answer": bool(err < RECOVERY_TOL), "failure": why, **_search_fields(res, ""),
            "guess_s": res.timings["guess_s"], "total_s": total}


def noisy_run(case) -> dict:
    """The search on a log with the default noise, against the calibration started at the truth."""
    try:
        acq = cdprlib.simulate_acquisition(case.robot, case.T0, case.Tm, case.lam, model=DEFAULT_NOISE,
                                           seed=NOISE_SEED)
    except AcquisitionError as exc:
        return {"noisy_acquired": False, "noisy_failure": f"acquisition: {exc}"[:200]}
    log = dataclasses.replace(acq.to_log(), tension_unit="permille")
    ref = calibrate(case.robot, log, guess=truth_guess(acq))
    out = {"noisy_acquired": True, "ref_success": bool(ref.success), "ref_checks_failed": ",".join(ref.checks_failed),
           "ref_p0_error": float(np.abs(ref.p0 - acq.p0).max()) if ref.converged else math.nan}
    t = time.perf_counter()
    try:
        res = calibrate(case.robot, log, guess="search")
    except SearchError as exc:
        out.update(noisy_success=False, noisy_checks_failed="search_failed", noisy_same_minimum=False,
                   noisy_failure=f"search_failed: {exc}", noisy_total_s=time.perf_counter() - t)
        return out
    total = time.perf_counter() - t
    finite = np.isfinite(res.p0).all() and ref.converged
    d = float(np.abs(res.p0 - ref.p0).max()) if finite else math.nan
    same = bool(finite and (d < SAME_MINIMUM or res.cost <= ref.cost * (1 + 1e-6)))
    out.update(noisy_success=bool(res.success), noisy_checks_failed=",".join(res.checks_failed),
               noisy_p0_vs_ref=d, noisy_cost_over_ref=float(res.cost / ref.cost) if ref.cost > 0 else math.nan,
               noisy_p0_error=float(np.abs(res.p0 - acq.p0).max()) if np.isfinite(res.p0).all() else math.nan,
               noisy_same_minimum=same, noisy_failure="" if same else f"p0 {d:.2e} from the reference's, cost "
               f"{res.cost / ref.cost:.6f} of it", **_search_fields(res, "noisy_"), noisy_total_s=total)
    return out


def usable_cases(n: int, per_n: int) -> tuple[list, list]:
    """``per_n`` usable n-cable robots ((case, spec index) pairs, in the order of the specs) and
    the specs given up (none of their draws usable: a dict each, with why they were drawn again)."""
    specs = draw_specs(n, 2 * per_n, STUDY_SEED)
    out, given_up = [], []
    for j, spec in enumerate(specs):
        if len(out) == per_n:
            break
        try:
            out.append((build_case(spec), j))
        except UnusableSpec as exc:
            given_up.append({**dataclasses.asdict(spec), "redraws": exc.redraws})
    if len(out) < per_n:
        raise RuntimeError(f"only {len(out)} usable {n}-cable robots in {len(specs)} specs")
    return out, given_up


def given_up_summary(given_up: list) -> dict:
    """The specs given up: how many per n and per (layout, axes), and why their draws were drawn again."""
    why = collections.Counter()
    for g in given_up:
        why.update(g["redraws"])
    return {"specs": len(given_up), "by_n": dict(collections.Counter(str(g["n"]) for g in given_up)),
            "by_layout_axes": dict(collections.Counter(f"{g['layout']}, {g['axes']}" for g in given_up)),
            "redraws": {k: int(why.get(k, 0)) for k in REDRAW_REASONS}}


def _rate(df, mask, col) -> dict:
    sub = df[mask]
    return {"robots": int(len(sub)), "yes": int(sub[col].sum()), "rate": float(sub[col].mean()) if len(sub) else None}


def summarize(df: pd.DataFrame) -> dict:
    """The counts of the meta file (module docstring)."""
    rec = {"all": _rate(df, df.n > 0, "recovered")}
    for col, values in (("n", CABLES), ("layout", LAYOUTS), ("axes", AXES), ("attachment", ATTACHMENTS)):
        rec[col] = {str(v): _rate(df, df[col] == v, "recovered") for v in values}
    right = df.right_answer.fillna(False).astype(bool)
    ideal_flag = df.search_ambiguous.fillna(False).astype(bool)
    clean = df.noisy_acquired.fillna(False).astype(bool) & df.ref_success.fillna(False).astype(bool)
    noisy_right = clean & df.noisy_same_minimum.fillna(False).astype(bool)
    noisy_flag = df.noisy_search_ambiguous.fillna(False).astype(bool)
    redraws = collections.Counter()
    for r in df.redraws:
        redraws.update(json.loads(r))
    fails = df[~df.recovered][["robot", "n", "layout", "axes", "attachment", "lam", "failure"]]
    return {
        "recovered": rec, "target": TARGET, "target_met": bool(rec["all"]["rate"] >= TARGET),
        "false_flags": {
            "ideal": {"right_answers": int(right.sum()), "flagged": int((right & ideal_flag).sum()),
                      "rate": float((right & ideal_flag).sum() / max(int(right.sum()), 1))},
            "noisy": {"clean_references": int(clean.sum()), "right_answers": int(noisy_right.sum()),
                      "flagged": int((noisy_right & noisy_flag).sum()),
                      "rate": float((noisy_right & noisy_flag).sum() / max(int(noisy_right.sum()), 1))}},
        "flagged_wrong": {"ideal": int((~right & ideal_flag).sum()),
                          "noisy": int((clean & ~noisy_right & noisy_flag).sum())},
        "noisy": {"acquired": int(df.noisy_acquired.fillna(False).astype(bool).sum()),
                  "clean_references": int(clean.sum()),
                  "same_minimum_of_clean": _rate(df, clean, "noisy_same_minimum"),
                  "reference_checks_failed": dict(collections.Counter(
                      c for cs in df.ref_checks_failed.dropna() for c in cs.split(",") if c))},
        "redraws": {k: int(redraws.get(k, 0)) for k in REDRAW_REASONS}, "redraw_reasons": REDRAW_REASONS,
        "robots_drawn_again": int((df.draw > 0).sum()),
        "failures": fails.to_dict(orient="records"),
        "median_guess_s": float(df.guess_s.median()), "median_total_s": float(df.total_s.median()),
        "median_total_s_by_n": {str(n): float(df.total_s[df.n == n].median()) for n in CABLES},
        "median_noisy_total_s": float(df.noisy_total_s.median()),
        "rounds": {str(k): int(v) for k, v in df.search_rounds.value_counts().sort_index().items()},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots-per-n", type=int, default=80, help="usable robots per number of cables (2..5)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    ap.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="a progress bar on stderr (default: when stderr is a terminal)")
    args = ap.parse_args(argv)
    csv_out = RESULTS / f"{NAME}.csv"
    params = {"robots_per_n": args.robots_per_n, "study_seed": STUDY_SEED, "noise_seed": NOISE_SEED,
              "hypothesis": hypothesis.__version__}
    prov = Provenance(NAME, script=__file__, params=params)
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    t_all = time.perf_counter()
    bar = progress_bar(sys.stderr.isatty() if args.progress is None else args.progress, NAME, "robot",
                       total=len(CABLES) * args.robots_per_n)
    rows, given_up = [], []
    for n in CABLES:
        todo, lost = usable_cases(n, args.robots_per_n)
        given_up += lost
        for case, j in todo:
            sp, robot = case.spec, case.robot
            row = {"robot": len(rows), "n": sp.n, "layout": sp.layout, "axes": sp.axes, "attachment": sp.attachment,
                   "lam": sp.lam, "spec_seed": sp.seed, "spec_index": j, "draw": case.draw,
                   "redraws": json.dumps(case.redraws, sort_keys=True), "mass": robot.mass,
                   "T0_over_mg_mean": float(np.mean(case.T0) / (robot.mass * robot.gravity)),
                   "depth": float(robot.d[:, 2].min() - case.acquisition.p0[2])}
            row.update(ideal_run(case))
            row.update(noisy_run(case))
            rows.append(row)
            bar.update(1)
            bar.set_postfix_str(f"recovered {sum(r['recovered'] for r in rows)}/{len(rows)}", refresh=False)
    bar.close()
    df = pd.DataFrame(rows)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    elapsed = time.perf_counter() - t_all
    counts = summarize(df)
    prov.write_meta(extra={"outputs": [csv_out.name], "rows": len(df), "elapsed_s": elapsed, "starts": SEARCH_STARTS,
                           "recovery_tol": RECOVERY_TOL, "same_minimum_tol": SAME_MINIMUM,
                           "specs_given_up": given_up_summary(given_up), **counts,
                           "machine_note": "2 shared cores; times of single runs, indicative only"})
    a = counts["recovered"]["all"]
    print(f"{NAME}: recovered {a['yes']} / {a['robots']} ({a['rate']:.1%}; target {TARGET:.0%}); "
          f"false flags: ideal {counts['false_flags']['ideal']['flagged']}, noisy "
          f"{counts['false_flags']['noisy']['flagged']}; wrote {csv_out.name} ({len(df)} rows) in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

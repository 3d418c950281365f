"""A labelled corpus of clean and corrupted logs, and what ``cdpr calibrate``'s exit status says about each (SIMULATED).

Exit status 0 is a promise: an answer a careful user would sign. This study measures the
promise on logs with a known truth. For each robot (:data:`ROBOT_NAMES`: the paper's robot
at lam = 60 and the 4-cable example at lam = 56 of experiments/_cases.py, and a 2-cable and
a 5-cable random robot of experiments/_random_robots.py at lam = 60, the first usable
robots of their spec seeds from 0 up), each seed and each kind of log below, a SIMULATED
acquisition (Sec. 4) with the default noise (0.1 mm, 1 mrad: that of
:data:`cdprlib.noise.DEFAULT_NOISE`) is written as a log, corrupted, and calibrated by the
command line itself (``cdpr calibrate --json``, run in this process), once without a
declared noise and once with the simulated noise declared (``--sigma-length 1e-4
--sigma-swivel 1e-3``), each from the guess of Eq. (29) (the default) and, for the first
``--search-seeds`` seeds, from the tension-free search too (``--guess search``; column
``guess``). The kinds (:data:`KINDS`):

* ``clean``: the log as simulated;
* ``swap_dl``: the dl columns of cables 1 and 2 swapped;
* ``swap_cables``: every column of cables 1 and 2 swapped (T, dl, dsigma: two drives
  numbered the other way round);
* ``flip_swivel`` / ``flip_length``: the sign of dsigma_1 / dl_1 flipped;
* ``dead_encoder``: dl_1 = 0 throughout (a dead winch encoder);
* ``winch_short``: dl_1 logged 1.5 % short;
* ``wrong_robot``: the log calibrated against another robot file (the paper's robot: the
  file with the paper's printed numbers, data/robots/cablecon2019_as_printed.toml; the
  others: pulley 1 moved 5 cm along x);
* ``copied``: each set written three times in a row;
* ``dl_cm``, ``dsigma_deg``: dl in cm, dsigma in degrees;
* ``jump``: one set's dsigma_1 off by 50 mrad (a slipped encoder reading);
* ``no_unit``: the ``# tension_unit:`` line missing.

Each answer is compared with the truth: ``wrong`` when its p0 error exceeds both 3 p0_std
(the reported uncertainty, per coordinate) and 5 mm in position (or 0.5 degrees in
orientation). The targets: no exit 0 that is wrong, and clean logs exit 0 in at least 95 %
of cases. The corpus is reproducible: the seeds are 0 .. ``--seeds`` - 1, the corruptions
deterministic.

Outputs: ``data/results/trust_corpus.csv`` (one row per case: robot, kind, seed, declared,
exit status, checks_failed, errors, p0_std, wrong) and ``trust_corpus.meta.json``
(provenance; the confusion table: counts of each exit status per kind; the two targets).

Run: ``python experiments/trust_corpus.py`` (about 20 min; ``--seeds``, ``--search-seeds``,
``--kinds``, ``--robots``).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import pathlib
import sys
import tempfile
import time

import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _cases import ROBOTS  # noqa: E402
from _provenance import RESULTS, Provenance  # noqa: E402
from _random_robots import UnusableSpec, build_case, lambdas, spec_from_seed  # noqa: E402

import cdprlib  # noqa: E402
from cdprlib.cli import main as cdpr  # noqa: E402
from cdprlib.io.logs import UNSTATED, MeasurementLog, format_log  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE, MeasurementModel  # noqa: E402
from cdprlib.progress import progress_bar  # noqa: E402
from cdprlib.robotfile import read_robot_file, robot_toml, write_robot_file  # noqa: E402
from cdprlib.rotation import rotation_distance  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "trust_corpus"
PRINTED = ROOT / "data" / "robots" / "cablecon2019_as_printed.toml"
KINDS = ("clean", "swap_dl", "swap_cables", "flip_swivel", "flip_length", "dead_encoder", "winch_short",
         "wrong_robot", "copied", "dl_cm", "dsigma_deg", "jump", "no_unit")
#: An answer is wrong when its error exceeds both 3 p0_std and these (m, rad).
WRONG_POSITION, WRONG_ANGLE = 5e-3, math.radians(0.5)
#: The share of clean logs that must exit 0.
CLEAN_TARGET = 0.95
#: The random robots of the corpus: name -> number of cables (at the largest lam <= 60).
RANDOM_ROBOTS = {"random_2cables": 2, "random_5cables": 5}
ROBOT_NAMES = tuple(ROBOTS) + tuple(RANDOM_ROBOTS)


def corrupt(log: MeasurementLog, kind: str) -> MeasurementLog:
    """``log`` with the corruption ``kind`` (module docstring); the robot file is chosen apart."""
    T, dl, ds = np.array(log.T), np.array(log.dl), np.array(log.dsigma)
    unit = log.tension_unit
    if kind == "swap_dl":
        dl[:, [0, 1]] = dl[:, [1, 0]]
    elif kind == "swap_cables":
        for a in (T, dl, ds):
            a[:, [0, 1]] = a[:, [1, 0]]
    elif kind == "flip_swivel":
        ds[:, 0] *= -1
    elif kind == "flip_length":
        dl[:, 0] *= -1
    elif kind == "dead_encoder":
        dl[:, 0] = 0.0
    elif kind == "winch_short":
        dl[:, 0] *= 0.985
    elif kind == "copied":
        rows = [0] + [k for k in range(1, log.lam + 1) for _ in range(3)]
        T, dl, ds = T[rows], dl[rows], ds[rows]
    elif kind == "dl_cm":
        dl *= 100.0
    elif kind == "dsigma_deg":
        ds *= 180.0 / math.pi
    elif kind == "jump":
        ds[log.lam // 3, 0] += 0.05
    elif kind == "no_unit":
        unit = UNSTATED
    return MeasurementLog(T=T, dl=dl, dsigma=ds, tension_unit=unit)


def random_robot(n: int):
    """The first usable n-cable random robot of the spec seeds 0, 1, ... at the largest lam <= 60:
    (robot, T0, Tm, lam, spec seed)."""
    for seed in range(200):
        spec = dataclasses.replace(spec_from_seed(n, seed), lam=max(lambdas(n)))
        try:
            case = build_case(spec)
        except UnusableSpec:
            continue
        return case.robot, case.T0.tolist(), case.Tm.tolist(), spec.lam, seed
    raise RuntimeError(f"no usable {n}-cable random robot in 200 spec seeds")


def corpus_robots(names, folder: pathlib.Path) -> dict:
    """name -> (robot file, T0, Tm, lam, where it came from) of the corpus's robots; the random
    ones written into ``folder``."""
    out = {}
    for name in names:
        if name in ROBOTS:
            path, T0, Tm, lam = ROBOTS[name]
            out[name] = (path, list(T0), list(Tm), lam, str(path.relative_to(ROOT)))
        else:
            robot, T0, Tm, lam, seed = random_robot(RANDOM_ROBOTS[name])
            path = folder / f"{name}.toml"
            path.write_text(robot_toml(robot.to_dict()), encoding="utf-8")
            out[name] = (path, T0, Tm, lam, f"experiments/_random_robots.py, n = {RANDOM_ROBOTS[name]}, "
                                            f"spec seed {seed}")
    return out


def wrong_robot_file(name: str, path: pathlib.Path, folder: pathlib.Path) -> pathlib.Path:
    """The other robot file of ``wrong_robot`` (module docstring)."""
    if name == "cablecon2019":
        return PRINTED
    data = read_robot_file(str(path))
    data["cables"][0]["d"] = [data["cables"][0]["d"][0] + 0.05] + list(data["cables"][0]["d"][1:])
    out = folder / f"{name}_pulley1_moved.toml"
    write_robot_file(out, data)
    return out


def run_cli(argv: list[str]) -> tuple[int, dict | None]:
    """``cdpr ARGV`` in this process: (exit status, the JSON document or None)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cdpr(argv)
    text = out.getvalue().strip()
    return status, (json.loads(text) if text.startswith("{") else None)


def assess(doc: dict | None, p0_true: np.ndarray) -> dict:
    """The answer's errors against the truth, its uncertainty and whether it is wrong."""
    if doc is None or doc.get("p0") is None:
        return {"has_answer": False}
    p0 = np.array(doc["p0"], float)
    std = np.array([np.nan if v is None else v for v in (doc.get("p0_std") or [None] * 6)], float)
    e = p0 - p0_true
    e_pos = float(np.linalg.norm(e[:3]))
    e_rot = float(rotation_distance(p0[3:], p0_true[3:]))
    beyond_std = bool(np.any(np.abs(e[:3]) > 3 * std[:3]) or np.any(np.abs(e[3:]) > 3 * std[3:])
                      or not np.isfinite(std).all())
    wrong = beyond_std and (e_pos > WRONG_POSITION or e_rot > WRONG_ANGLE)
    return {"has_answer": True, "e_pos_mm": e_pos * 1e3, "e_rot_deg": math.degrees(e_rot),
            "std_pos_mm": float(np.linalg.norm(std[:3])) * 1e3, "beyond_3std": beyond_std, "wrong": bool(wrong)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds per robot and kind (0 .. seeds - 1)")
    ap.add_argument("--search-seeds", type=int, default=3,
                    help="seeds also calibrated from the tension-free search (0 .. search-seeds - 1; default 3)")
    ap.add_argument("--kinds", default=",".join(KINDS), help="comma-separated kinds (default: all)")
    ap.add_argument("--robots", default=",".join(ROBOT_NAMES), help="comma-separated robots (default: all)")
    ap.add_argument("--out", default=str(RESULTS), help="folder of the outputs (default data/results)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    ap.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    args = ap.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]
    names = [r for r in args.robots.split(",") if r]
    bad = [k for k in kinds if k not in KINDS] + [r for r in names if r not in ROBOT_NAMES]
    if bad or args.seeds < 1 or args.search_seeds < 0 or not names:
        ap.error(f"unknown kinds or robots {bad}" if bad else "--seeds must be >= 1, --search-seeds >= 0, a robot")
    out_dir = pathlib.Path(args.out)
    csv_out = out_dir / f"{NAME}.csv"
    prov = Provenance(NAME, script=__file__, data=[c[0] for c in ROBOTS.values()] + [PRINTED],
                      params={"seeds": args.seeds, "search_seeds": args.search_seeds, "kinds": kinds,
                              "robots": names}, results_dir=out_dir)
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    noise = MeasurementModel(dl_std=DEFAULT_NOISE.dl_std, dsigma_std=DEFAULT_NOISE.dsigma_std)
    declared = ["--sigma-length", f"{noise.dl_std:g}", "--sigma-swivel", f"{noise.dsigma_std:g}"]
    t_all = time.perf_counter()
    rows = []
    total = len(names) * (args.seeds + min(args.search_seeds, args.seeds)) * len(kinds) * 2
    bar = progress_bar(sys.stderr.isatty() if args.progress is None else args.progress, NAME, "case", total=total)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        robots = corpus_robots(names, tmp)
        for name, (path, T0, Tm, lam, _) in robots.items():
            robot = cdprlib.load_robot(path)
            other = wrong_robot_file(name, path, tmp)
            for seed in range(args.seeds):
                acq = cdprlib.simulate_acquisition(robot, T0, Tm, lam, model=noise, seed=seed)
                guesses = ("eq29", "search") if seed < args.search_seeds else ("eq29",)
                for kind in kinds:
                    log_path = tmp / f"{name}_{kind}_{seed}.csv"
                    log_path.write_text(format_log(corrupt(acq.to_log(), kind)), encoding="utf-8")
                    robot_file = other if kind == "wrong_robot" else path
                    for guess in guesses:
                        for decl in (False, True):
                            t = time.perf_counter()
                            status, doc = run_cli(["calibrate", "--robot", str(robot_file), "--log", str(log_path),
                                                   "--json", "--no-progress", "--guess", guess]
                                                  + (declared if decl else []))
                            row = {"robot": name, "n": robot.n, "lam": lam, "kind": kind, "seed": seed,
                                   "guess": guess, "declared": decl, "exit": status,
                                   "checks_failed": " ".join((doc or {}).get("checks_failed") or []),
                                   **assess(doc, acq.p0), "time_s": time.perf_counter() - t}
                            rows.append(row)
                            bar.update(1)
    bar.close()
    df = pd.DataFrame(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.6g"))
    confusion = {k: {str(s): int(c) for s, c in g["exit"].value_counts().sort_index().items()}
                 for k, g in df.groupby("kind", sort=False)}
    wrong0 = df[(df.exit == 0) & (df.wrong.fillna(False).astype(bool))]
    clean = df[df.kind == "clean"]
    clean_rate = float((clean.exit == 0).mean()) if len(clean) else float("nan")
    by_guess = {g: {"cases": int(len(d)), "exit0_wrong": int(((d.exit == 0) & d.wrong.fillna(False).astype(bool)).sum()),
                    "clean_exit0_rate": float((d[d.kind == "clean"].exit == 0).mean()) if (d.kind == "clean").any()
                    else None} for g, d in df.groupby("guess", sort=False)}
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={
        "outputs": [csv_out.name], "rows": len(df), "elapsed_s": elapsed, "confusion": confusion,
        "exit0_wrong": len(wrong0), "clean_exit0_rate": clean_rate, "clean_target": CLEAN_TARGET,
        "by_guess": by_guess,
        "targets_met": {"no_wrong_exit0": len(wrong0) == 0, "clean_exit0": bool(clean_rate >= CLEAN_TARGET)},
        "wrong_limits": {"position_m": WRONG_POSITION, "angle_rad": WRONG_ANGLE, "std_factor": 3},
        "noise": {"dl_std": noise.dl_std, "dsigma_std": noise.dsigma_std},
        "cases": {k: {"robot": v[4], "T0": v[1], "Tm": v[2], "lam": v[3]} for k, v in robots.items()},
        "machine_note": "2 shared cores; times of single runs, indicative only"})
    print(f"{NAME}: {len(df)} cases in {elapsed:.0f} s; exit 0 and wrong: {len(wrong0)}; clean logs exit 0: "
          f"{clean_rate:.1%} (target {CLEAN_TARGET:.0%})")
    for k, c in confusion.items():
        print(f"  {k:13s} " + "  ".join(f"exit {s}: {n}" for s, n in c.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())

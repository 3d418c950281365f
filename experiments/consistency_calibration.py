"""Calibration of the consistency test and the outliers on clean SIMULATED logs.

Does ``consistent`` hold, and are the outliers as rare as they should be, when the log's
noise is exactly the noise the test assumes? For two robots, every sensor set of
:data:`SENSOR_SETS` and two fits, ``--seeds`` noisy logs each (default 200):

* robots: the paper's (data/robots/cablecon2019.toml, T0 = [40, 40, 40] N, Tm = [80, 80,
  80] N, lam = 60) and the 4-cable example (data/robots/example_4cables.toml, T0 = [20] x 4
  N, Tm = [35] x 4 N, lam = 56, the multiple of 2n nearest below 60);
* noise: the default one (:data:`cdprlib.noise.DEFAULT_NOISE`: 0.1 mm on each length
  increment, 1 mrad on each swivel increment, 0.01 m/s^2 on each accelerometer axis),
  Gaussian, drawn per seed (``noisy_log`` for the encoders; the accelerometer's noise from
  its own seeded stream); the set-points are the same in every log, so the guess of
  Eq. (29) is computed once per robot;
* fits: ``unweighted`` (no noise declared: Eq. 21 as printed, tested against the default
  noise through the noise-weighted fit, :mod:`cdprlib.calibration.evidence.consistency`)
  and ``weighted`` (the same noise declared: the fit is weighted by it).

Per case: the fraction of seeds ``consistent`` (the chi-square test at p >= 1e-3: 99.9 %
expected), the mean of chi2 / dof (1 expected), the fraction of the p-values below 0.05
(5 % expected) and the outlier rate: the sets with a residual above 4 sigma, per set,
against the nominal rate of independent unit-variance residuals, 1 - (1 - P(|N(0,1)| > 4))
^ rows (rows: the measured rows of a set). The residuals of a fit have variances below 1
(each set's share of the fitted unknowns), so the nominal rate is an upper bound.

Outputs: ``data/results/consistency_calibration.csv`` (one row per robot, sensor set, fit
and seed) and ``data/results/consistency_calibration.meta.json`` (provenance and the
summary per case). The script returns at once when its inputs are unchanged (``--force``
reruns).

Run: ``python experiments/consistency_calibration.py [--seeds N]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time

import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

from _cases import ROBOTS, SENSOR_SETS  # noqa: E402
from _provenance import RESULTS, Provenance  # noqa: E402

import cdprlib  # noqa: E402
from cdprlib.acquisition import noisy_log  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.calibration.evidence import CONSISTENCY_LEVEL, OUTLIER_THRESHOLD, IdentifiabilityError  # noqa: E402
from cdprlib.io.logs import MeasurementLog  # noqa: E402
from cdprlib.kinematics import inverse_kinematics  # noqa: E402
from cdprlib.noise import DEFAULT_NOISE, MeasurementModel  # noqa: E402
from cdprlib.statics import specific_force  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "consistency_calibration"
#: the noise of the logs: the default one, without the load cells (no tension error)
NOISE = MeasurementModel(dl_std=DEFAULT_NOISE.dl_std, dsigma_std=DEFAULT_NOISE.dsigma_std,
                         acc_std=DEFAULT_NOISE.acc_std)
ROWS_PER_SENSOR = {"swivel": "n", "length": "n", "accelerometer": 3}


def nominal_outlier_rate(rows: int) -> float:
    """P(max of ``rows`` independent |N(0, 1)| > OUTLIER_THRESHOLD)."""
    p = math.erfc(OUTLIER_THRESHOLD / math.sqrt(2.0))
    return 1.0 - (1.0 - p) ** rows


def measured_rows(sensors, n: int) -> int:
    return sum(n if ROWS_PER_SENSOR[s] == "n" else ROWS_PER_SENSOR[s] for s in sensors)


def case_rows(robot_name, robot, acq, guess, seeds: int) -> list[dict]:
    """Every sensor set and fit of one robot, ``seeds`` logs each."""
    acc_true = specific_force(robot, inverse_kinematics(robot, acq.poses).R)
    rows = []
    for seed in range(seeds):
        enc = noisy_log(acq, MeasurementModel(dl_std=NOISE.dl_std, dsigma_std=NOISE.dsigma_std), seed)
        acc = acc_true + np.random.default_rng([7, seed]).normal(0.0, NOISE.acc_std, acc_true.shape)
        log = MeasurementLog(T=enc.T, dl=enc.dl, dsigma=enc.dsigma, acc=acc)
        for slabel, sensors in SENSOR_SETS.items():
            for fit, noise in (("unweighted", None), ("weighted", NOISE)):
                row = {"robot": robot_name, "lam": acq.lam, "sensors": slabel, "fit": fit, "seed": seed,
                       "rows_per_set": measured_rows(sensors, robot.n)}
                try:
                    res = calibrate(robot, log, guess=guess, sensors=sensors, noise=noise)
                except IdentifiabilityError:  # refused before the solve: too few equations
                    rows.append({**row, "success": False, "identifiable": False})
                    continue
                ev = res.evidence
                row.update(success=bool(res.answered), identifiable=bool(res.identifiable))
                if ev is not None and res.identifiable:
                    row.update(consistent=bool(ev.consistent), p_value=float(ev.p_value), chi2=float(ev.chi2),
                               dof=int(ev.dof), outlier_sets=len(ev.outliers), tested=ev.consistency_tested,
                               e_p_mm=float(np.linalg.norm(res.p0[:3] - acq.p0[:3]) * 1e3),
                               within_3std=bool(np.all(np.abs(res.p0 - acq.p0) <= 3 * res.p0_std)))
                rows.append(row)
        if (seed + 1) % 20 == 0 or seed + 1 == seeds:
            print(f"{NAME}: {robot_name}: {seed + 1} / {seeds} seeds", flush=True)
    return rows


def summary(df: pd.DataFrame) -> list[dict]:
    out = []
    for (robot, sensors, fit), g in df.groupby(["robot", "sensors", "fit"], sort=False):
        ok = g[g.identifiable.astype(bool)]
        if ok.empty:
            out.append({"robot": robot, "sensors": sensors, "fit": fit, "seeds": len(g), "identifiable": 0})
            continue
        rows = int(g.rows_per_set.iloc[0])
        out.append({
            "robot": robot, "sensors": sensors, "fit": fit, "seeds": len(g), "identifiable": len(ok),
            "consistent_fraction": float(ok.consistent.astype(bool).mean()),
            "mean_chi2_over_dof": float((ok.chi2 / ok.dof).mean()),
            "p_below_0.05_fraction": float((ok.p_value < 0.05).mean()),
            "outlier_rate": float(ok.outlier_sets.sum() / (len(ok) * int(g.lam.iloc[0]))),
            "nominal_outlier_rate": nominal_outlier_rate(rows),
            "within_3std_fraction": float(ok.within_3std.astype(bool).mean()),
            "tested": str(ok.tested.iloc[0]),
        })
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200, help="noisy logs per robot (seeds 0 .. seeds - 1)")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be positive")
    csv_out = RESULTS / f"{NAME}.csv"
    prov = Provenance(NAME, script=__file__, data=[c[0] for c in ROBOTS.values()], params={"seeds": args.seeds})
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    t_all = time.perf_counter()
    rows = []
    for name, (path, T0, Tm, lam) in ROBOTS.items():
        robot = cdprlib.load_robot(path)
        acq = cdprlib.simulate_acquisition(robot, T0, Tm, lam)
        guess = initial_guess(robot, acq.to_log())
        rows += case_rows(name, robot, acq, guess, args.seeds)
    df = pd.DataFrame(rows)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    summ = summary(df)
    elapsed = time.perf_counter() - t_all
    prov.write_meta(extra={
        "outputs": [csv_out.name], "rows": len(df), "elapsed_s": elapsed, "SIMULATED": True,
        "noise": NOISE.to_json(), "consistency_level": CONSISTENCY_LEVEL, "outlier_threshold": OUTLIER_THRESHOLD,
        "cases": {k: {"robot": str(v[0].relative_to(ROOT)), "T0": v[1], "Tm": v[2], "lam": v[3]}
                  for k, v in ROBOTS.items()},
        "summary": summ})
    for s in summ:
        if s["identifiable"]:
            print(f"{s['robot']:16s} {s['sensors']:34s} {s['fit']:10s}: consistent {s['consistent_fraction']:.3f}, "
                  f"chi2/dof {s['mean_chi2_over_dof']:.3f}, p<0.05 {s['p_below_0.05_fraction']:.3f}, outliers "
                  f"{s['outlier_rate']:.2e} (nominal <= {s['nominal_outlier_rate']:.2e})")
        else:
            print(f"{s['robot']:16s} {s['sensors']:34s} {s['fit']:10s}: not identifiable")
    print(f"{NAME}: wrote {csv_out.name} ({len(df)} rows) in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

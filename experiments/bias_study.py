"""The bias of the calibrated start pose at a large noise, and whether ``p0_std`` covers it.

SIMULATED. The paper's robot (data/robots/cablecon2019.toml), T0 = [40, 40, 40] N,
Tm = [80, 80, 80] N (data/paper/section5.csv), the guess of Eq. (29) from the perturbed
start tension T0,pert of the same file (computed once per lam, from the ideal log).
Noise on the cable lengths only (``MeasurementModel(dl_std=...)``, drawn by
``cdprlib.acquisition.noisy_log(acq, model, seed)`` for the seeds 0 .. n - 1). Cases:

* lam in (60, 240) x dl_std in (0.0125, 0.025, 0.05) m, the noise *undeclared* (the
  default ``calibrate(robot, log, guess=guess)``: the uncertainty comes from the
  residuals, or the jackknife when that is larger);
* lam = 60, dl_std = 0.05 m *declared*: ``noise=MeasurementModel(dl_std=0.05,
  dsigma_std=1e-3)``.

Every calibration reports ``p0_std``, the root mean square error (its standard deviation
and the predicted second-order bias ``p0_bias`` in quadrature), and
``diagnostics.p0_std_covariance``. A component is *covered* when the error is within
2 ``p0_std``; "without the bias" uses 2 sqrt(max(p0_std^2 - p0_bias^2, 0)), the spread
that was reported before the bias was folded in.

Outputs: ``data/results/bias_study.csv`` (one row per calibration: case, lam, dl_std,
declared, seed, success, the error, ``p0_std``, ``p0_bias`` and ``p0_std_covariance``
per component (m, rad), ``uncertainty_source``) and ``data/results/bias_study.meta.json``
(provenance; per case the coverage per component with and without the bias, the mean
error, the mean predicted bias and their standard errors). The script returns at once
when its inputs are unchanged, ``--force`` reruns.

Run: ``python experiments/bias_study.py`` (about 1.5 min on 2 cores).
"""

from __future__ import annotations

import argparse
import json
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

import cdprlib  # noqa: E402
from cdprlib.noise import MeasurementModel  # noqa: E402
from cdprlib.acquisition import noisy_log  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.paperdata import read_paper_values  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

NAME = "bias_study"
ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"
COMP = ("x", "y", "z", "phi", "theta", "chi")
LAMBDAS = (60, 240)
DL_STDS = (0.0125, 0.025, 0.05)
#: the declared case: its lam, length noise and the swivel noise declared with it
DECLARED = (60, 0.05, 1e-3)


def cases(seeds60: int, seeds240: int) -> list[dict]:
    """The cases in order: name, lam, dl_std, declared, number of seeds."""
    n = {60: seeds60, 240: seeds240}
    out = [{"case": f"lam{lam}_dl{dl * 1e3:g}mm", "lam": lam, "dl_std": dl, "declared": False, "seeds": n[lam]}
           for lam in LAMBDAS for dl in DL_STDS]
    lam, dl, _ = DECLARED
    out.append({"case": f"lam{lam}_dl{dl * 1e3:g}mm_declared", "lam": lam, "dl_std": dl, "declared": True,
                "seeds": n[lam]})
    return out


def summary(d: pd.DataFrame) -> dict:
    """Coverage per component with and without the bias, mean error and mean predicted bias (with
    their standard errors) over the successful calibrations of one case."""
    ok = d[d.success]
    n = len(ok)
    E = ok[[f"err_{c}" for c in COMP]].to_numpy()
    S = ok[[f"p0_std_{c}" for c in COMP]].to_numpy()
    B = ok[[f"p0_bias_{c}" for c in COMP]].to_numpy()
    S_nobias = np.sqrt(np.clip(S ** 2 - B ** 2, 0.0, None))

    def per(v):
        return {c: float(x) for c, x in zip(COMP, v)}

    return {
        "calibrations": int(len(d)), "succeeded": int(n),
        "uncertainty_source": {str(k): int(v) for k, v in ok.uncertainty_source.value_counts().items()},
        "coverage_2std": per((np.abs(E) <= 2 * S).mean(0)),
        "coverage_2std_without_bias": per((np.abs(E) <= 2 * S_nobias).mean(0)),
        "mean_error": per(E.mean(0)),
        "mean_error_se": per(E.std(0, ddof=1) / np.sqrt(n)),
        "mean_predicted_bias": per(B.mean(0)),
        "mean_predicted_bias_se": per(B.std(0, ddof=1) / np.sqrt(n)),
        "error_std": per(E.std(0, ddof=1)),
        "median_p0_std": per(np.median(S, 0)),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds-60", type=int, default=200, help="noise seeds per case at lam = 60")
    ap.add_argument("--seeds-240", type=int, default=200, help="noise seeds per case at lam = 240")
    ap.add_argument("--force", action="store_true", help="recompute even if up to date")
    args = ap.parse_args(argv)
    csv_out = RESULTS / f"{NAME}.csv"
    prov = Provenance(NAME, script=__file__, data=[ROBOT, PAPER],
                      params={"seeds_60": args.seeds_60, "seeds_240": args.seeds_240})
    if not args.force and prov.is_fresh([csv_out]):
        return 0
    t_all = time.perf_counter()
    robot = cdprlib.load_robot(ROBOT)
    pv = read_paper_values(PAPER)
    todo = cases(args.seeds_60, args.seeds_240)
    setups = {}
    for lam in LAMBDAS:
        acq = cdprlib.simulate_acquisition(robot, pv["T0"], pv["Tm"], lam)
        setups[lam] = (acq, initial_guess(robot, acq.to_log(), guess_T0=pv["T0_pert"]))
    rows = []
    bar = tqdm(total=sum(c["seeds"] for c in todo), desc=NAME, unit="cal", file=sys.stderr, dynamic_ncols=True)
    for c in todo:
        acq, guess = setups[c["lam"]]
        model = MeasurementModel(dl_std=c["dl_std"])
        noise = MeasurementModel(dl_std=c["dl_std"], dsigma_std=DECLARED[2]) if c["declared"] else None
        for seed in range(c["seeds"]):
            res = calibrate(robot, noisy_log(acq, model, seed=seed), guess=guess, noise=noise)
            ok = bool(res.answered)
            nan6 = np.full(6, np.nan)
            err = res.p0 - acq.p0 if ok else nan6
            std, bias = (res.p0_std, res.p0_bias) if ok else (nan6, nan6)
            cov = res.evidence.p0_std_covariance if ok and res.evidence is not None else nan6
            rows.append({"case": c["case"], "lam": c["lam"], "dl_std": c["dl_std"], "declared": c["declared"],
                         "seed": seed, "success": ok,
                         **{f"err_{k}": float(v) for k, v in zip(COMP, err)},
                         **{f"p0_std_{k}": float(v) for k, v in zip(COMP, std)},
                         **{f"p0_bias_{k}": float(v) for k, v in zip(COMP, bias)},
                         **{f"p0_std_covariance_{k}": float(v) for k, v in zip(COMP, cov)},
                         "uncertainty_source": str(res.uncertainty_source) if ok else ""})
            bar.update()
    bar.close()
    df = pd.DataFrame(rows)
    atomic_write_text(csv_out, df.to_csv(index=False, float_format="%.9g"))
    elapsed = time.perf_counter() - t_all
    per_case = {c["case"]: {"lam": c["lam"], "dl_std": c["dl_std"], "declared": c["declared"],
                            **summary(df[df.case == c["case"]])} for c in todo}
    prov.write_meta(extra={
        "outputs": [csv_out.name], "rows": len(df), "elapsed_s": elapsed,
        "robot": str(ROBOT.relative_to(ROOT)), "T0": pv["T0"].tolist(), "Tm": pv["Tm"].tolist(),
        "guess_T0": pv["T0_pert"].tolist(), "declared_dsigma_std_rad": DECLARED[2],
        "coverage_rule": "|error| <= 2 p0_std; without the bias: 2 sqrt(max(p0_std^2 - p0_bias^2, 0))",
        "cases": per_case, "machine_note": "2 shared cores; elapsed time of one run, indicative only"})
    for k, s in per_case.items():
        cz, cz0 = s["coverage_2std"]["z"], s["coverage_2std_without_bias"]["z"]
        print(f"{NAME}: {k}: {s['succeeded']}/{s['calibrations']} ok, z error {s['mean_error']['z'] * 1e3:+.2f} mm, "
              f"predicted bias {s['mean_predicted_bias']['z'] * 1e3:+.2f} mm, z coverage {cz:.1%} "
              f"(without the bias {cz0:.1%}), min coverage {min(s['coverage_2std'].values()):.1%}")
    print(f"{NAME}: wrote {csv_out.name} ({len(df)} rows) in {elapsed:.0f} s")
    print(json.dumps({k: s["uncertainty_source"] for k, s in per_case.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

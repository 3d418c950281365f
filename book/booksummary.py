"""The reproduction summary of the introduction: one row per published claim, with its verdict.

Each row producer reads committed results (``data/results/``, written by the scripts of
``experiments/``) and the paper's numbers (``data/paper/``), and compares them under the
tolerances of ``data/paper/tolerances.csv`` (``bookverdicts``): nothing here solves,
simulates or calibrates. The producers are registered in the order of the chapters
(:func:`summary_rows`) and :func:`summary_table` collects their rows.

Also used by the lambda-sweep chapter: :func:`sweep_time` and :func:`fig3a_speedups`,
what ``data/results/lambda_sweep.csv`` says about Fig. 3a.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import numpy as np
import pandas as pd

import bookhelpers as bh
from bookhelpers import RESULTS, pose_difference, vec
from bookverdicts import SummaryRow, check, pose_checks, summary_row

_SUMMARY: list[Callable[[], list[SummaryRow]]] = []


def summary_rows(fn: Callable[[], list[SummaryRow]]):
    """Register a producer of summary rows (called, in registration order, by :func:`summary_table`).

    A chapter adds its rows by writing, in this module, one function that reads its
    results and compares them::

        @summary_rows
        def _calibration_rows():
            ours = pd.read_csv(RESULTS / "calibration.csv").sigma0.to_numpy()
            return [summary_row("sigma0,opt", ..., chapter="calibration",
                                checks=[check("sigma0", "all", ours, bh.paper()["sigma0"])])]
    """
    _SUMMARY.append(fn)
    return fn


def summary_table() -> pd.DataFrame:
    """All registered rows, in registration order; columns quantity, paper, cdprlib,
    cdprlib - paper, tolerance, status, chapter."""
    rows = [r for fn in _SUMMARY for r in fn()]
    df = pd.DataFrame([dataclasses.asdict(r) for r in rows])
    return df.rename(columns={"ours": "cdprlib", "difference": "cdprlib - paper"})


def _diff_pose(ours, paper_pose) -> str:
    dp, da = pose_difference(ours, paper_pose)
    return f"max {dp * 1e3:.1f} mm, {da * 1e3:.1f} mrad"


def _diff_vec(ours, ref, scale: float, unit: str, digits: int = 1) -> str:
    d = np.asarray(ours) - np.asarray(ref)
    return f"max |d| {np.abs(d).max() * scale:.{digits}f} {unit}"


@summary_rows
def start_pose_rows() -> list[SummaryRow]:
    """Sec. 5.1 start poses (chapter equilibria), from experiments/start_equilibria.py."""
    pv = bh.paper()
    e0, ec, ep = (bh.stable_equilibrium(bh.case_for(pv[k])) for k in ("T0", "T0_pert", "T0_pert_printed"))
    rows = []
    for label, e, pk, lk, sk in (("p0 (T0)", e0, "p0", "l0", "sigma0"),
                                 (f"p0,comp (T0,pert = {vec(pv['T0_pert'], 1)} N)", ec, "p0_comp", "l0_comp",
                                  "sigma0_comp")):
        sfx = label.split()[0][2:]  # "" or ",comp"
        rows += [
            summary_row(label, vec(pv[pk]), vec(e.pose), _diff_pose(e.pose, pv[pk]), "equilibria",
                        pose_checks(pk, e.pose, pv[pk])),
            summary_row(f"l0{sfx} [m]", vec(pv[lk]), vec(e.l), _diff_vec(e.l, pv[lk], 1e3, "mm"), "equilibria",
                        [check(lk, "all", e.l, pv[lk])]),
            summary_row(f"sigma0{sfx} [rad]", vec(pv[sk]), vec(e.sigma), _diff_vec(e.sigma, pv[sk], 1.0, "rad", 3),
                        "equilibria", [check(sk, "all", e.sigma, pv[sk])]),
        ]
    n0 = [e.stable for e in bh.equilibria(bh.case_for(pv["T0"]))]
    nc = [e.stable for e in bh.equilibria(bh.case_for(pv["T0_pert"]))]
    starts = bh.equilibrium_search(bh.case_for(pv["T0"]))["starts"]
    rows.append(summary_row(
        "stable equilibria for T0 / T0,pert", "one each (unique)",
        f"{sum(n0)} of {len(n0)} / {sum(nc)} of {len(nc)} found ({starts} starts)", "-", "equilibria",
        [check("stable_count", "all", [sum(n0), sum(nc)])]))
    dist_pr = np.linalg.norm(ep.pose[:3] - pv["p0_comp"][:3])
    dist_ok = np.linalg.norm(ec.pose[:3] - pv["p0_comp"][:3])
    rows.append(summary_row(
        "T0,pert first component [N]", f"{pv['T0_pert_printed'][0]:.1f}", f"{pv['T0_pert'][0]:.1f}",
        f"|P - P0,comp| {dist_pr * 1e3:.1f} mm with {pv['T0_pert_printed'][0]:.1f}, "
        f"{dist_ok * 1e3:.1f} mm with {pv['T0_pert'][0]:.1f}", "equilibria",
        pose_checks("p0_comp", ec.pose, pv["p0_comp"]), printed=pose_checks("p0_comp", ep.pose, pv["p0_comp"])))
    return rows


@summary_rows
def _attachment_row() -> list[SummaryRow]:
    """Table 1, attachment point 3 (chapter model), from experiments/start_equilibria.py."""
    pv = bh.paper()
    good, bad = bh.robot(), bh.robot(printed=True)
    e_good = bh.stable_equilibrium(bh.case_for(pv["T0"]))
    e_bad = bh.stable_equilibrium(bh.case_for(pv["T0"], printed=True))
    d23 = lambda r: np.linalg.norm(r.attachment[1] - r.attachment[2])  # noqa: E731
    return [summary_row(
        "Table 1: P a'_3 x [m]", f"{bad.attachment[2, 0]:+.3f}", f"{good.attachment[2, 0]:+.3f}",
        f"|A2 A3| {d23(bad) * 100:.0f} cm as printed vs {d23(good) * 100:.0f} cm; as printed, "
        f"p0 off by {np.linalg.norm(e_bad.pose[:3] - pv['p0'][:3]) * 1e3:.0f} mm",
        "model", pose_checks("p0", e_good.pose, pv["p0"]), printed=pose_checks("p0", e_bad.pose, pv["p0"]))]


@summary_rows
def _acquisition_rows() -> list[SummaryRow]:
    """Sec. 4 acquisition for lam = 60 (chapter acquisition), from experiments/acquisition_path.py."""
    pv, path = bh.paper(), bh.results_json("acquisition_path.json")
    lam, T, poses, margin = path["lam"], np.array(path["T"]), np.array(path["poses"]), np.array(path["margin"])
    dT_paper = 2 * T.shape[1] * (pv["Tm"] - pv["T0"]) / lam          # the formula of Sec. 4
    steps = np.abs(np.diff(T, axis=0))
    dT_ours = steps[steps > 0]
    rng = poses.max(0) - poses.min(0)
    return [
        summary_row(f"tension step dT at lambda = {lam} [N]", f"{dT_paper[0]:.1f} (2n (Tm - T0) / lambda, Sec. 4)",
                    f"{dT_ours.min():.1f} to {dT_ours.max():.1f}", f"{np.abs(dT_ours - dT_paper[0]).max():.0e} N",
                    "acquisition", [check("tension_step", "all", dT_ours, dT_paper[0])]),
        summary_row(f"acquisition path, lambda = {lam}: stable, every DoF varied",
                    "stable poses, every DoF varied (Sec. 4)",
                    f"{int((margin > 0).sum())} of {lam + 1} stable (min margin {margin.min():.1f}); "
                    f"ranges {rng[:3].min() * 1e3:.0f}-{rng[:3].max() * 1e3:.0f} mm, "
                    f"{np.degrees(rng[3:].min()):.1f}-{np.degrees(rng[3:].max()):.1f} deg", "-", "acquisition",
                    [check("acquisition_stable", "all", (margin > 0).mean()),
                     check("acquisition_range", "position", rng[:3]), check("acquisition_range", "angle", rng[3:])]),
    ]


def sweep_time(df: pd.DataFrame, method: str, jacobian: str, lam: int = 60) -> float:
    """Median solve time (s) of one case of data/results/lambda_sweep.csv (read as ``df``)."""
    d = df[(df.lam == lam) & (df.method == method) & (df.jacobian == jacobian)]
    return float(d.median_s.iloc[0])


def fig3a_speedups(df: pd.DataFrame) -> tuple[float, float]:
    """Fig. 3a from the lambda sweep ``df``: (smallest dense-fd / analytic time ratio over the
    solvers and the lambdas where dense fd was measured, growth of the Schur ratio from the
    smallest such lambda to the largest)."""
    ratios = {}
    for method in sorted(df.method.unique()):
        for lam in sorted(df[(df.method == method) & (df.jacobian == "fd")].lam.unique()):
            ratios[method, lam] = sweep_time(df, method, "fd", lam) / sweep_time(df, method, "analytic", lam)
    schur = [r for (m, _), r in sorted(ratios.items()) if m == "schur"]
    return min(ratios.values()), schur[-1] / schur[0]


@summary_rows
def _lambda_sweep_rows() -> list[SummaryRow]:
    """Fig. 3 and the lam = 60 timings (chapter lambda_sweep), from data/results/lambda_sweep.csv."""
    pv = bh.paper()
    df = pd.read_csv(RESULTS / "lambda_sweep.csv")
    t = functools.partial(sweep_time, df)

    pa, pf = float(pv["time_analytic_lambda60"][0]), float(pv["time_fd_lambda60"][0])
    r_scipy = t("scipy", "fd") / t("scipy", "analytic")
    r_schur = t("schur", "fd") / t("schur", "analytic")
    ok = bool(df.success.all())
    e_max = float(df.e_norm.max())
    lo, hi = int(df.lam.min()), int(df.lam.max())
    speedup, growth = fig3a_speedups(df)
    # a case that did not converge counts as an infinite error
    e_pos = np.where(df.success, df.e_position_m, np.inf)
    e_rot = np.where(df.success, df.e_rotation_rad, np.inf)
    return [
        summary_row("solve time, analytic J vs dense FD (Fig. 3a; lambda = 60 shown)",
                    f"{pa:.1f} s / {pf / 60:.0f} min (MATLAB lsqnonlin, Sec. 5.2)",
                    f"scipy trf {t('scipy', 'analytic'):.2f} s / {t('scipy', 'fd'):.1f} s; "
                    f"Schur {t('schur', 'analytic') * 1e3:.1f} ms / {t('schur', 'fd'):.2f} s",
                    f"absolute times not compared (software, hardware, data); dense FD at least {speedup:.0f}x "
                    f"slower on every solver and lambda, the Schur gap x {growth:.1f} from the smallest lambda "
                    "to the largest", "lambda_sweep",
                    [check("analytic_speedup", "all", speedup), check("analytic_speedup", "growth", growth)]),
        summary_row("dense FD / analytic time ratio, lambda = 60", f"{pf / pa:.0f}x",
                    f"{r_scipy:.0f}x (scipy trf), {r_schur:.0f}x (Schur)",
                    f"scipy / paper ratio {r_scipy / (pf / pa):.2f}; the ratio depends on the implementation "
                    "(one residual vs one analytic Jacobian)", "lambda_sweep",
                    [check("time_ratio_lambda60", "all", r_scipy, pf / pa)]),
        summary_row(f"|p0 - p0,opt|, ideal data, lambda = {lo}...{hi}",
                    "numerical zero for every lambda; no gain from more data (Fig. 3b)",
                    f"max {e_max:.1e} over {df.lam.nunique()} lambdas x {len(df.groupby(['method', 'jacobian']))} "
                    f"solver/Jacobian cases{'' if ok else ' (some did not converge)'}", "-", "lambda_sweep",
                    [check("ideal_data_error", "position", e_pos), check("ideal_data_error", "angle", e_rot)]),
    ]


def table2_norms(t2: dict, exps) -> tuple[np.ndarray, ...]:
    """Table 2's error norms recomputed from its printed poses, and as printed, per experiment.

    t2: {(experiment, quantity): array} in mm and deg (from :func:`bookhelpers.table2`); exps: the
    experiments. Returns (|e_p| recomputed, |e_eps| recomputed, |e_p| printed, |e_eps|
    printed), each of shape (len(exps),), in mm and deg."""
    ep = [np.linalg.norm(t2[(e, "p0")][:3] - t2[(e, "p0_opt")][:3]) for e in exps]
    ee = [np.linalg.norm(t2[(e, "p0")][3:] - t2[(e, "p0_opt")][3:]) for e in exps]
    return (np.array(ep), np.array(ee), np.array([t2[(e, "e_p")][0] for e in exps]),
            np.array([t2[(e, "e_eps")][0] for e in exps]))


@summary_rows
def _experiments_rows() -> list[SummaryRow]:
    """Table 2: the erratum, its internal consistency, the start poses against the nominal
    model (experiments/start_equilibria.py), and the SIMULATED virtual-prototype stand-in
    (chapter experiments)."""
    t2, t2p = bh.table2()
    exps = sorted({e for e, _ in t2})
    rows = []
    # the erratum of experiment 3: its measured z is printed +310 mm, every other z of the
    # table (and its own p0_opt) about -310 mm
    e3 = next(e for e in exps if not np.array_equal(t2[(e, "p0")], t2p[(e, "p0")]))
    c = int(np.flatnonzero(t2[(e3, "p0")] != t2p[(e3, "p0")])[0])
    n_pr = np.linalg.norm(t2p[(e3, "p0")][:3] - t2[(e3, "p0_opt")][:3])
    n_rd = np.linalg.norm(t2[(e3, "p0")][:3] - t2[(e3, "p0_opt")][:3])
    ep3 = t2[(e3, "e_p")][0]
    rows.append(summary_row(
        f"Table 2, exp. {e3}: measured p0 {'xyz'[c]} [mm]", f"{t2p[(e3, 'p0')][c]:.0f}", f"{t2[(e3, 'p0')][c]:.0f}",
        f"|e_p| from the poses {n_pr:.0f} mm as printed, {n_rd:.1f} mm as read (printed {ep3:.1f})",
        "experiments", [check("e_p", "norm", n_rd, ep3)], printed=[check("e_p", "norm", n_pr, ep3)]))
    # the printed norms against the norms recomputed from the printed (rounded) poses
    ep_re, ee_re, ep_pr, ee_pr = table2_norms(t2, exps)
    rows.append(summary_row(
        "Table 2: |e_p|, |e_eps| against the printed poses", "printed norms",
        "recomputed from the printed p0, p0,opt (erratum applied)",
        f"max {np.abs(ep_re - ep_pr).max():.2f} mm, {np.abs(ee_re - ee_pr).max():.2f} deg", "experiments",
        [check("e_p", "norm", ep_re, ep_pr), check("e_eps", "norm", ee_re, ee_pr)]))
    # the measured start poses against the nominal model's equilibrium for T0
    p0n = bh.stable_equilibrium(bh.case_for(bh.paper()["T0"])).pose
    dist = [np.linalg.norm(t2[(e, "p0")][:3] / 1e3 - p0n[:3]) * 1e3 for e in exps]
    z = [t2[(e, "p0")][2] for e in exps]
    # the measured poses in m and rad, and the tensions of Eq. (12) there
    near = bh.start_equilibria()["table2"]["experiments"]
    meas, T12 = np.array([x["pose"] for x in near]), np.array([x["T12"] for x in near])
    rel = (T12.mean() / np.mean(bh.paper()["T0"]) - 1) * 100
    rows.append(summary_row(
        "Table 2 measured p0 vs the model's p0 for T0", f"z {min(z):.0f} to {max(z):.0f} mm (measured)",
        f"z {p0n[2] * 1e3:.0f} mm (nominal model, T0)", f"|P| apart {min(dist):.0f}-{max(dist):.0f} mm; "
        f"Eq. (12) tensions there {T12.min():.0f}-{T12.max():.0f} N (mean {rel:+.0f} % vs T0)", "experiments",
        [check("measured_p0_vs_model", "position", meas[:, :3], p0n[:3])]))
    # the SIMULATED stand-in (the VICON data are not public)
    try:
        runs = pd.read_csv(RESULTS / "virtual_prototype_runs.csv")
        src = pd.read_csv(RESULTS / "virtual_prototype_sources.csv")
    except FileNotFoundError:
        return rows + [summary_row("Table 2 errors (SIMULATED virtual prototype)", "-", "results missing: run "
                                   "experiments/virtual_prototype.py", "-", "experiments",
                                   [check("virtual_prototype", "all", None)])]
    allsrc = src[src.source == "all"]
    for name, col, unit, pk, d in (("|e_p|", "e_p_mm", "mm", "e_p", 1), ("|e_eps|", "e_eps_deg", "deg", "e_eps", 2)):
        pap = np.array([t2[(e, pk)][0] for e in exps])
        rows.append(summary_row(
            f"Table 2 {name} [{unit}]: SIMULATED virtual prototype, not the VICON data",
            f"{pap.min():.1f}-{pap.max():.1f} (5 experiments)",
            f"SIMULATED {runs[col].min():.{d}f}-{runs[col].max():.{d}f} (5 runs); median "
            f"{allsrc[col].median():.{d}f} over {len(allsrc)}",
            "magnitudes only (assumed error budget)", "experiments", [check("virtual_prototype", "all", None)]))
    med = src[~src.source.isin(["all", "none", "pulley_tilt", "pulley_spin"])].groupby("label").e_p_mm.median()
    rows.append(summary_row(
        "dominant error source (SIMULATED virtual prototype)", "pulley axes 'crucial' for conditioning (Sec. 5.2)",
        f"{med.idxmax()}: median |e_p| {med.max():.1f} mm alone", f"next: {med.drop(med.idxmax()).idxmax()}, "
        f"{med.drop(med.idxmax()).max():.2f} mm", "experiments", [check("virtual_prototype", "all", None)]))
    return rows


@summary_rows
def _own_robot_rows() -> list[SummaryRow]:
    """The method on a robot that is not the paper's: 4 cables, ideal SIMULATED log, guess
    from a wrong start tension (chapter own_robot), from experiments/own_robot_example.py."""
    ex = bh.results_json("own_robot_example.json")
    truth = np.array(ex["p0_true"])
    dp, da = pose_difference(ex["p0"], truth) if ex["success"] else (np.inf, np.inf)
    g = np.linalg.norm(np.array(ex["guess_p0"])[:3] - truth[:3])
    return [summary_row(
        f"generic n < 6: SIMULATED {ex['n']}-cable example, ideal log", "simulations with n = 3 only (Sec. 5.1)",
        f"n = {ex['n']}: p0 recovered from a guess {g * 1e3:.0f} mm off", f"max {dp:.1e} m, {da:.1e} rad",
        "own_robot", [check("ideal_data_error", "position", dp), check("ideal_data_error", "angle", da)])]


@summary_rows
def _uncertainty_rows() -> list[SummaryRow]:
    """Sec. 5.1 (more sets, ideal data), Sec. 5.2 (lambda = 60) and Sec. 4 (conditioning) under
    the noise model of chapter uncertainty (the conditioning row: chapter identifiability); read
    from experiments/uncertainty_study.py and experiments/identifiability_study.py."""
    pred = pd.read_csv(RESULTS / "uncertainty_pred.csv")
    ident = pd.read_csv(RESULTS / "identifiability.csv")
    meta = bh.results_json("uncertainty_study.meta.json")
    noise = f"{meta['noise']['dl_std_m'] * 1e3:g} mm / {meta['noise']['dsigma_std_rad'] * 1e3:g} mrad"
    ideal = pred[pred["where"] == "ideal data"]
    w = pred[(pred["where"] == "truth") & (pred.weighting == "measurement")
             & np.isclose(pred.f3_weight, meta["f3_weight"])].set_index("lam")
    slope = np.polyfit(np.log(w.index.to_numpy(float)), np.log(w.rms_position_m.to_numpy()), 1)[0]
    cu = ident[(ident.group == "lam") & (ident.scaling == "unweighted")].set_index("lam")
    des = ident[ident.scaling == "weighted"].set_index("task_id")
    sim = des.loc["kind/simultaneous", "rms_position_m"] / des.loc["lam/60", "rms_position_m"]
    lams = f"{int(ideal.lam.min())}-{int(ideal.lam.max())}"
    return [
        summary_row("Sec. 5.1: |e_p| against lam, ideal data", "no gain from more sets",
                    f"max |e_p| {ideal.ideal_e_p_m.max():.0e} m over lam = {lams}", "-", "uncertainty",
                    [check("ideal_data_error", "position", ideal.ideal_e_p_m.to_numpy())]),
        summary_row(f"Sec. 5.2: lam = 60 as a trade-off (noise {noise})", "lam = 60 chosen",
                    f"rms |e_p| {w.loc[60, 'rms_position_m'] * 1e3:.2f} mm at 60, "
                    f"{w.loc[120, 'rms_position_m'] * 1e3:.2f} mm at 120; slope {slope:.2f} in lam (log-log)",
                    "-", "uncertainty", [check("lambda_slope", "all", slope)]),
        summary_row("Sec. 4: one actuator at a time keeps Eq. (21) well conditioned", "claimed",
                    f"cond(J) {cu.condition.min():.0f}-{cu.condition.max():.0f} for lam = {lams}; "
                    f"simultaneous ramps: {sim:.1f} x the spread of p0", "-", "identifiability",
                    [check("simultaneous_spread", "all", sim)]),
    ]


@summary_rows
def _design_rows() -> list[SummaryRow]:
    """Sec. 5.2 (pulley orientation) and Secs. 4 / 5.1 (the guess of Eq. 29), beyond the paper;
    read from experiments/pulley_orientation_study.py and experiments/convergence_basin_study.py
    (chapters pulley_orientation and convergence_basin)."""
    ori = bh.results_json("pulley_orientation.json")
    before, after = ori["confirm"]["paper"], ori["confirm"]["best"]
    tilts = np.round(np.degrees(ori["best"]["tilts"]), 0).astype(int).tolist()
    basin = pd.read_csv(RESULTS / "convergence_basin.csv")
    rand = basin[basin["task_id"] != "paper_T0pert"]
    eq = rand[rand["strategy"] == "eq29"]
    smax = float(rand["size"].max())
    built = eq[eq["guess_ok"]]
    pp = basin[(basin["task_id"] == "paper_T0pert") & (basin["strategy"] == "eq29")].iloc[0]
    gains = [before["kappa"] / after["kappa"], before["ep_median"] / after["ep_median"]]
    return [
        summary_row("Sec. 5.2: swivel-axis orientation decides the conditioning",
                    "observed; Table 1 orientation 'not optimal'",
                    f"kappa(J_s) {before['kappa']:.0f} -> {after['kappa']:.0f}, MC median |e_p| "
                    f"{before['ep_median'] * 1e6:.0f} -> {after['ep_median'] * 1e6:.0f} um with tilts {tilts} deg",
                    f"x {gains[0]:.1f} smaller kappa, x {gains[1]:.1f} smaller median error", "pulley_orientation",
                    [check("orientation_gain", "all", gains)]),
        summary_row("Sec. 5.1: Eq. (29) guess from a wrong T0 converges",
                    "one case (T0,pert)",
                    f"T0,pert: {'converged' if bool(pp['ok']) else 'failed'}; |delta_i| <= {smax:g}: "
                    f"{100 * eq['ok'].mean():.0f} % success, {100 * built['ok'].mean():.0f} % when the guess exists",
                    "-", "convergence_basin", [check("eq29_converges", "all", float(bool(pp["ok"])))]),
    ]

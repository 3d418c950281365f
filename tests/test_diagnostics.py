"""The evidence a calibration answer carries (cdprlib.calibration.evidence), and robust losses.

Known failure modes of an unguarded least-squares answer, each with the evidence that must
come with it: a log with no increments (not identifiable), a jump in one increment
(outliers, robust losses), swapped cables and a flipped swivel sign (inconsistent),
undeclared noise (uncertainty from the residuals), a cable that would have to push.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import cdprlib
from cdprlib import cli
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import noisy_log
from cdprlib.calibration import CalibrationProblem, blocks_from_jacobian, calibrate, initial_guess
from cdprlib.noise import DEFAULT_NOISE
from cdprlib.calibration.evidence import IDENTIFIABILITY_TOL, OUTLIER_THRESHOLD, diagnose
from cdprlib.io.logs import MeasurementLog, write_log
from cdprlib.calibration.evidence import identifiability, jackknife, jacobian_spectrum, start_map
from cdprlib.calibration.layout import truth_x

from conftest import PAPER_ROBOT, T0, T0_PERT, TM


@pytest.fixture(scope="module")
def case60(robot):
    acq = cdprlib.simulate_acquisition(robot, T0, TM, 60)
    return acq, initial_guess(robot, acq.to_log(), guess_T0=T0_PERT)


@pytest.fixture(scope="module")
def case24(robot):
    acq = cdprlib.simulate_acquisition(robot, T0, TM, 24)
    return acq, initial_guess(robot, acq.to_log(), guess_T0=T0_PERT)


def _with(log, dl=None, dsigma=None):
    return MeasurementLog(T=log.T, dl=log.dl if dl is None else dl, dsigma=log.dsigma if dsigma is None else dsigma)


def _ep(res, acq):
    return float(np.linalg.norm(res.p0[:3] - acq.p0[:3]))


def test_ideal_log_is_identifiable_consistent_admissible(robot, case60):
    acq, guess = case60
    res = calibrate(robot, acq.to_log(), guess=guess)
    assert res.answered and res.identifiable and res.consistent and res.admissible
    assert res.condition_number == pytest.approx(510.07, rel=1e-3)  # the pulley-orientation study's kappa
    assert res.outliers == [] and res.residual_rms["length_m"] < 1e-10
    assert res.min_tension > 0 and np.all(res.p0_std < 1e-9)  # perfect data, no uncertainty
    doc = json.dumps(res.to_json(), allow_nan=False)  # strict JSON
    assert json.loads(doc)["identifiable"] is True


def test_identifiability_estimate_matches_the_dense_svd(robot, case24):
    acq, _ = case24
    A, B = CalibrationProblem(robot, acq.to_log()).blocks(truth_x(acq))
    dA = np.sqrt(np.einsum("kmi,kmi->i", A, A))
    dB = np.sqrt(np.einsum("kmi,kmi->ki", B, B))
    dense = jacobian_spectrum(A / dA, B / dB[:, None, :])
    fast = identifiability(A, B)
    assert fast.condition_number == pytest.approx(dense.condition, rel=1e-4)
    assert abs(float(fast.weakest @ dense.weakest)) == pytest.approx(1.0, abs=1e-4)  # the same direction


def test_zero_increments_are_not_identifiable(robot, case60, tmp_path, capsys):
    acq, guess = case60
    log = acq.to_log()
    zero = _with(log, np.zeros_like(log.dl), np.zeros_like(log.dsigma))
    res = calibrate(robot, zero, guess=guess)
    assert not res.answered and res.identifiable is False
    assert res.condition_number > 1 / IDENTIFIABILITY_TOL
    assert "not identifiable" in res.message and "all increments are zero" in res.message
    assert np.isnan(res.p0_std).all() and res.uncertainty_source == "not identifiable"
    path = tmp_path / "zero.csv"
    write_log(zero, path)
    code = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--guess-T0",
                     *map(str, T0_PERT), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["success"] is False and out["identifiable"] is False and out["p0"] is None


@pytest.mark.parametrize("rows", [[30], [30, 45]])
def test_a_jump_is_named_and_a_robust_loss_removes_it(robot, case60, rows):
    acq, guess = case60
    log = acq.to_log()
    dl = log.dl.copy()
    for j, k in enumerate(rows):
        dl[k, j] += 0.2  # 0.2 m jump in one cable's increment at row k
    bad = _with(log, dl)
    plain = calibrate(robot, bad, guess=guess)
    assert plain.answered and not plain.consistent
    worst = sorted(plain.evidence.rows, key=lambda r: -r["max_standardized"])[: len(rows)]
    assert sorted(r["k"] for r in worst) == rows  # the jump rows stand out ...
    assert set(rows) <= set(plain.outliers)  # ... and are named among the outliers
    assert _ep(plain, acq) > 5e-3
    for method in ("schur", "scipy"):
        robust = calibrate(robot, bad, guess=guess, loss="cauchy", method=method)
        assert robust.answered and _ep(robust, acq) < 1e-3, method
        assert robust.outliers == rows  # only the jumps are left with large residuals
    soft = calibrate(robot, bad, guess=guess, loss="soft_l1")
    assert soft.answered and _ep(soft, acq) < 1.5e-3 and _ep(soft, acq) < 0.2 * _ep(plain, acq)


def test_robust_loss_on_clean_data_changes_nothing(robot, case24):
    acq, guess = case24
    res = calibrate(robot, acq.to_log(), guess=guess, loss="huber")
    assert res.answered and _ep(res, acq) < 1e-8


@pytest.mark.parametrize("mangle", ["swap", "flip"])
def test_swapped_cables_and_a_flipped_sign_are_inconsistent(robot, case24, mangle):
    acq, guess = case24
    log = acq.to_log()
    if mangle == "swap":
        bad = _with(log, log.dl[:, [1, 0, 2]], log.dsigma[:, [1, 0, 2]])
    else:
        bad = _with(log, None, -log.dsigma)
    res = calibrate(robot, bad, guess=guess, max_nfev=3000)
    if mangle == "swap":
        # the solver converges, to an answer that the evidence disowns: a cable would have to
        # push at one set (an isolated set: the answer kept, flagged, exit 3 and never 0), and
        # the residuals are far from the noise
        assert res.status > 0 and not res.success and res.admissible is False and "would have to push" in res.message
        assert res.consistent is False and "not consistent" in res.message
        return
    if res.answered:
        assert res.consistent is False and "not consistent" in res.message
        assert max(r["max_standardized"] for r in res.evidence.rows) > 100
        assert len(res.outliers) > res.poses.shape[0] // 2
    else:  # the flipped sign at lam = 24: no answer at all within the evaluation limit
        assert "did not converge" in res.message and res.to_json()["p0"] is None


def test_undeclared_noise_gives_an_uncertainty_from_the_residuals(robot, case60):
    acq, guess = case60
    res = calibrate(robot, noisy_log(acq, MeasurementModel(dl_std=1e-3, dsigma_std=1e-3), 7), guess=guess)
    assert res.answered and res.uncertainty_source in ("residuals", "jackknife")
    assert np.all(np.isfinite(res.p0_std)) and np.all(res.p0_std > 0)
    # the error is of the size of the stated uncertainty
    e = np.abs(res.p0 - acq.p0)
    assert np.all(e < 5 * res.p0_std)


def test_residual_variance_coefficients_match_the_dense_hat_matrix(robot, case24):
    """C[a, b] = ||W_a^-1 (I - H) W_b||_F^2, computed without H, equals the dense computation."""
    from cdprlib.calibration.evidence import residual_variance_coefficients
    acq, guess = case24
    log = noisy_log(acq, MeasurementModel(dl_std=1e-3, dsigma_std=1e-3), 3)
    n, lam = 3, 24
    for w in (None, np.r_[np.full(n, 1e3), np.full(n, 1e4), np.full(6 - n, 1e3)]):
        res = calibrate(robot, log, guess=guess, weights=w)
        prob = CalibrationProblem(robot, log, weights=w)
        jac = prob.jacobian(res.x)
        A, B = blocks_from_jacobian(jac, prob.layout)
        J = jac.toarray()
        M = np.eye(J.shape[0]) - J @ np.linalg.pinv(J.T @ J) @ J.T
        Wv = np.ones(J.shape[0]) if w is None else np.tile(w, lam)
        j = np.arange(6 + n)
        kinds = [j < n, (j >= n) & (j < 2 * n)]
        C = residual_variance_coefficients(A, B, None if w is None else np.broadcast_to(w, (lam, 6 + n)), kinds)
        for a, ka in enumerate(kinds):
            for b, kb in enumerate(kinds):
                ua = np.where(np.tile(ka, lam), 1 / Wv, 0.0)
                tb = np.where(np.tile(kb, lam), Wv, 0.0)
                dense = np.sum((ua[:, None] * M * tb[None, :]) ** 2)
                assert C[a, b] == pytest.approx(dense, rel=1e-8, abs=1e-12 * np.abs(C).max())


def test_undeclared_noise_on_one_kind_is_attributed_to_it(robot, case60):
    """Noise on the lengths only: the unweighted fit moves much of it onto the swivel rows; the
    estimate undoes that, and the reported uncertainty covers the errors (2 sigma, per component)."""
    acq, guess = case60
    from cdprlib.calibration.evidence import noise_from_residuals
    inside = []
    for seed in range(60):
        res = calibrate(robot, noisy_log(acq, MeasurementModel(dl_std=2e-3, dsigma_std=0.0), seed), guess=guess)
        assert res.answered
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
    cover = np.mean(inside, axis=0)
    assert (cover >= 0.85).all(), cover
    log = noisy_log(acq, MeasurementModel(dl_std=2e-3, dsigma_std=0.0), 0)
    res = calibrate(robot, log, guess=guess)
    prob = CalibrationProblem(robot, log)
    A, B = blocks_from_jacobian(prob.jacobian(res.x), prob.layout)
    j = np.arange(9)
    s_std, l_std = noise_from_residuals(A, B, res.fun, None, [j < 3, (j >= 3) & (j < 6)])
    assert 1.5e-3 < l_std < 2.5e-3 and s_std < 0.3 * l_std


def test_declared_noise_weights_the_fit_and_passes_the_chi_square(robot, case60):
    acq, guess = case60
    noise = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    res = calibrate(robot, noisy_log(acq, noise, 11), guess=guess, noise=noise)
    assert res.answered and res.consistent and res.evidence.noise_declared
    assert res.uncertainty_source in ("declared noise", "jackknife")
    d = res.evidence
    assert d.dof == 3 * (60 - 2) and 0.001 <= d.p_value <= 1.0
    assert d.kept is True
    with pytest.warns(DeprecationWarning, match="named kept"):
        assert d.admissible_p0 is True  # the former name
    # ten times less noise declared than there is: inconsistent, reported, still an answer
    res2 = calibrate(robot, noisy_log(acq, noise, 11), guess=guess, noise=MeasurementModel(dl_std=1e-5,
                                                                                          dsigma_std=1e-4))
    assert res2.answered and res2.consistent is False


def test_clean_logs_at_the_default_noise_are_consistent_without_declaring_it(robot, case60):
    """The unweighted fit (no noise declared) of a log whose noise is exactly the default one:
    consistent, no outlier, and the same chi-square as the fit weighted by that noise, to the
    linearisation (the test is made on the noise-weighted fit: cdprlib.calibration.evidence.consistency)."""
    acq, guess = case60
    encoders = MeasurementModel(dl_std=DEFAULT_NOISE.dl_std, dsigma_std=DEFAULT_NOISE.dsigma_std)
    for seed in (3, 4, 5):
        log = noisy_log(acq, encoders, seed)
        res = calibrate(robot, log, guess=guess)
        assert res.answered and res.consistent and res.outliers == [], (seed, res.p_value, res.outliers)
        assert res.to_json()["consistency_tested"] == "noise-weighted fit"
        weighted = calibrate(robot, log, guess=guess, noise=DEFAULT_NOISE)
        assert weighted.to_json()["consistency_tested"] == "fit"
        assert res.evidence.chi2 == pytest.approx(weighted.evidence.chi2, rel=2e-2)
        assert res.evidence.dof == weighted.evidence.dof
        # the answer reported is still the unweighted one
        assert np.abs(res.p0 - weighted.p0).max() > 1e-6


def test_noise_weighted_residuals_are_the_weighted_least_squares_residuals_of_a_linear_model():
    """For a linear model the one Gauss-Newton step is exact: the residuals equal those of the
    dense weighted least-squares fit of the same arrow-structured system."""
    from cdprlib.calibration.evidence.consistency import noise_weighted_residuals
    rng = np.random.default_rng(1)
    lam, m, ns = 7, 8, 4
    A, B = rng.normal(size=(lam, m, ns)), rng.normal(size=(lam, m, 6))
    w = rng.uniform(0.1, 10.0, m)
    J = np.zeros((lam * m, ns + 6 * lam))
    for k in range(lam):
        J[k * m:(k + 1) * m, :ns] = A[k]
        J[k * m:(k + 1) * m, ns + 6 * k:ns + 6 * k + 6] = B[k]
    y = rng.normal(size=lam * m)
    x_u = np.linalg.lstsq(J, y, rcond=None)[0]  # the unweighted fit
    r_u = (J @ x_u - y).reshape(lam, m)
    Wd = np.tile(w, lam)
    x_w = np.linalg.lstsq(Wd[:, None] * J, Wd * y, rcond=None)[0]
    r_w = (J @ x_w - y).reshape(lam, m)
    np.testing.assert_allclose(noise_weighted_residuals(r_u, A, B, w), r_w, rtol=1e-9, atol=1e-12)


def test_coverage_of_the_predicted_uncertainty_under_declared_noise(robot, case60):
    """Under a moderate declared noise the reported standard deviation covers the error: about
    95 % of 200 errors within 2 sigma, per component."""
    acq, guess = case60
    noise = MeasurementModel(dl_std=2e-4, dsigma_std=2e-3)
    inside = []
    for seed in range(200):
        res = calibrate(robot, noisy_log(acq, noise, seed), guess=guess, noise=noise)
        assert res.answered
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
    frac = np.mean(inside, axis=0)
    assert np.all(frac > 0.88), frac


def test_coverage_of_a_large_declared_noise(robot, case60):
    """The noisy log of the known failure list: 0.05 m of noise on every length increment. With
    the noise declared (the fit weighted by it) the reported standard deviation covers the
    error: at least 90 % of 200 errors within 2 sigma in every component (about 95 % seen)."""
    acq, guess = case60
    declared = MeasurementModel(dl_std=0.05, dsigma_std=1e-3)
    inside = []
    for seed in range(200):
        res = calibrate(robot, noisy_log(acq, MeasurementModel(dl_std=0.05), seed), guess=guess, noise=declared)
        assert res.answered
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
    frac = np.mean(inside, axis=0)
    assert np.all(frac >= 0.9), frac


def test_coverage_of_a_large_undeclared_noise_counts_the_bias(robot, case60):
    """The same log, the noise not declared (the paper's unweighted fit, its noise estimated
    from the residuals). At this noise the fit has a bias of about -26 mm in z that does not
    shrink with lam (each set brings its own pose). The result predicts it to second order
    (``p0_bias``) and its ``p0_std`` is the root mean square error: at least 90 % of 200
    errors within 2 sigma in every component (92.5-97.5 % seen; z was 80 % without the bias),
    and the predicted bias is, on average, the mean error within its sampling error."""
    acq, guess = case60
    inside, err, bias = [], [], []
    for seed in range(200):
        res = calibrate(robot, noisy_log(acq, MeasurementModel(dl_std=0.05), seed), guess=guess)
        assert res.answered
        inside.append(np.abs(res.p0 - acq.p0) <= 2 * res.p0_std)
        err.append(res.p0 - acq.p0)
        bias.append(res.p0_bias)
    frac = np.mean(inside, axis=0)
    assert np.all(frac >= 0.9), frac
    err, bias = np.array(err), np.array(bias)
    se = err.std(axis=0) / math.sqrt(len(err))
    assert err[:, 2].mean() < -15e-3  # the bias is there
    assert np.all(np.abs(bias.mean(axis=0) - err.mean(axis=0)) <= 3 * se + 0.2 * np.abs(err.mean(axis=0)))
    d = res.evidence  # the message says so when the bias is comparable with the spread
    said = any("biased" in note for note in d.notes)
    assert said == bool(np.linalg.norm(d.p0_bias[:3]) > 0.5 * np.linalg.norm(d.p0_std_covariance[:3]))
    assert not any("biased" in note for note in calibrate(robot, acq.to_log(), guess=guess).evidence.notes)


def test_linearised_jackknife_matches_leaving_a_set_out(robot, case24):
    acq, guess = case24
    log = noisy_log(acq, MeasurementModel(dl_std=1e-3, dsigma_std=1e-3), 5)
    res = calibrate(robot, log, guess=guess)
    prob = CalibrationProblem(robot, log)
    A, B = blocks_from_jacobian(res.jac, prob.layout)
    _, dp0 = jackknife(A, B, res.fun, start_map(prob, prob.split_x(res.x)[0], res.p0)[0])
    for k in (3, 11, 20):  # refit without set k (rows k of the log are 1-based sets)
        keep = [i for i in range(log.lam + 1) if i != k]
        sub = MeasurementLog(T=log.T[keep], dl=log.dl[keep], dsigma=log.dsigma[keep])
        g = initial_guess(robot, sub, start_pose=guess.p0)
        r = calibrate(robot, sub, guess=g)
        exact = r.p0 - res.p0
        assert np.linalg.norm(dp0[k - 1][:3] - exact[:3]) < 0.2 * np.linalg.norm(exact[:3]) + 1e-6


def test_a_cable_that_would_push_is_not_admissible(robot, case24):
    acq, guess = case24
    problem = CalibrationProblem(robot, acq.to_log())
    x = truth_x(acq)
    # a start pose where Eq. (12) needs a negative tension: far to the side of cable 1
    bad = None
    for dx in np.linspace(0.2, 2.0, 10):
        for sgn in (1.0, -1.0):
            p = acq.p0.copy()
            p[0] += sgn * dx
            st = problem.evaluate(p[None])
            if st is not None and (st.T < 0).any():
                bad = p
                break
        if bad is not None:
            break
    assert bad is not None
    d = diagnose(problem, x, problem.jacobian(x), bad, None)
    assert not d.admissible and d.min_tension < 0 and d.min_tension_at[0] == 0
    assert any("not admissible" in note and "at p0" in note for note in d.notes)


def test_failed_results_are_strict_json(robot, case24):
    acq, guess = case24
    res = calibrate(robot, acq.to_log(), guess=guess, max_nfev=2)
    assert not res.answered
    doc = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert doc["p0"] is None and doc["identifiable"] is None


def test_default_noise_and_threshold_are_stated():
    assert DEFAULT_NOISE.dl_std == 1e-4 and DEFAULT_NOISE.dsigma_std == 1e-3
    assert OUTLIER_THRESHOLD == 4.0 and math.isclose(IDENTIFIABILITY_TOL, 1e-6)


def test_diagnose_from_the_solver_blocks_equals_from_the_jacobian(robot, case24):
    acq, guess = case24
    log = noisy_log(acq, MeasurementModel(dl_std=1e-3, dsigma_std=1e-3), 2)
    res = calibrate(robot, log, guess=guess)
    problem = CalibrationProblem(robot, log)
    from_jac = diagnose(problem, res.x, res.jac, res.p0, None)
    from_blocks = diagnose(problem, res.x, res.jac, res.p0, None, blocks=blocks_from_jacobian(res.jac, CalibrationProblem(robot, log).layout))
    assert from_blocks.condition_number == pytest.approx(from_jac.condition_number, rel=1e-6)
    np.testing.assert_allclose(from_blocks.p0_std, from_jac.p0_std, rtol=1e-9)
    np.testing.assert_allclose(res.p0_std, from_jac.p0_std, rtol=1e-9)  # calibrate passes the solver's blocks


def test_an_answer_that_needs_a_pushing_cable_is_no_answer(robot, case24, capsys, tmp_path, monkeypatch):
    """A minimum where Eq. (12) needs a negative tension (a slack cable: -0.48 N on the 2025 run)
    is not an answer: success false, exit 1, the message naming the set and the cable. (Here the
    replaced check says so itself, kept False; an isolated set is the next test's.)"""
    import importlib
    from cdprlib.calibration.evidence.admissibility import Admissibility
    acq, guess = case24
    diag_mod = importlib.import_module("cdprlib.calibration.evidence.diagnose")

    def pushing(problem, s, p0, st, T_std=None):
        return Admissibility(admissible=False, min_tension=-0.48, min_tension_at=(7, 2),
                             note="not admissible: cable 2 would have to push at the pose of set k = 7 (tension "
                                  "-0.48 N by Eq. (12)): a slack cable, or the wrong minimum; no answer", kept=False)
    monkeypatch.setattr(diag_mod, "admissibility", pushing)
    res = calibrate(robot, acq.to_log(), guess=guess)
    assert not res.answered and res.admissible is False
    assert "cable 2 would have to push at the pose of set k = 7" in res.message
    assert res.to_json()["p0"] is None
    path = tmp_path / "log.csv"
    write_log(acq.to_log(), path)
    code = cli.main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--json"])
    out = capsys.readouterr()
    assert code == 1 and json.loads(out.out)["success"] is False


@pytest.mark.parametrize("unit", ["dl in cm", "dl in mm", "dsigma in degrees"])
def test_increments_no_robot_could_make_are_refused_naming_the_unit(robot, case24, unit):
    """A log in the wrong unit fails at once with the likely unit named (the solver spent tens
    of seconds on such logs before failing)."""
    acq, guess = case24
    log = acq.to_log()
    if unit == "dl in cm":
        bad, what = _with(log, dl=100.0 * log.dl), "in cm or mm"
    elif unit == "dl in mm":
        bad, what = _with(log, dl=1000.0 * log.dl), "in cm or mm"
    else:
        bad, what = _with(log, dsigma=np.degrees(log.dsigma)), "in degrees"
    with pytest.raises(ValueError, match=f"no robot makes that increment.*{what}"):
        calibrate(robot, bad, guess=guess)
    with pytest.raises(ValueError, match="no robot makes that increment"):
        calibrate(robot, bad, guess="search")


@pytest.mark.parametrize("loss", ["soft_l1", "huber", "cauchy"])
def test_robust_losses_converge_on_the_real_run(loss):
    """The GRAB homing run (systematic residuals): the reweighting settles (it stopped after 30
    rounds, exit 1, for every loss); the answer is robust-cost stationary."""
    from conftest import ROOT
    robot = cdprlib.load_robot(ROOT / "data" / "real" / "grab33_2019" / "grab33.toml")
    log = cdprlib.io.logs.read_log(ROOT / "data" / "real" / "grab33_2019" / "grab33_log.csv")
    res = calibrate(robot, log, guess="search", loss=loss)
    assert res.answered, res.message
    assert "reweighted" in res.message and "did not settle" not in res.message


# ------------------------------------------------------------------ tensions judged with their uncertainty

def _random_5cable():
    """The first usable 5-cable random robot at lam = 60 (experiments/_random_robots.py): its
    statics barely determine the tensions (J_a's smallest singular value about 0.005 m)."""
    import sys

    from conftest import ROOT

    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        from _random_robots import build_case, spec_from_seed
    finally:
        sys.path.remove(str(ROOT / "experiments"))
    import dataclasses as dc
    return build_case(dc.replace(spec_from_seed(5, 0), lam=60))


def test_tension_std_matches_the_spread_of_refits():
    """SIMULATED: on the 5-cable robot, 40 noisy logs, each fitted by the unweighted Eq. (21):
    the standard deviation of every tension of Eq. (12) (at p0 and at the 60 poses) that
    tension_std predicts under the simulated noise matches the spread of the refits'
    tensions (the ratio within 0.75..1.33 in median, 0.6..1.6 for 90 % of them; the arrow
    formula equals the dense sandwich covariance carried through dT/dX to rounding); and
    that spread is tens of newtons, so that the sign alone called most clean logs
    inadmissible."""
    from cdprlib.calibration.evidence import tension_std

    case = _random_5cable()
    robot, noise = case.robot, MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    Ts, pred = [], None
    simulate_acquisition = cdprlib.simulate_acquisition
    for seed in range(40):
        acq = simulate_acquisition(robot, case.T0, case.Tm, 60, model=noise, seed=seed)
        res = calibrate(robot, acq.to_log())  # the unweighted fit of Eq. (21), as its problem below
        assert res.answered, res.message
        problem = CalibrationProblem(robot, acq.to_log())
        s, P = problem.split_x(res.x)
        Ts.append(problem.evaluate(np.vstack([res.p0[None], P]), s).T)
        if pred is None:
            A, B = problem.pattern.blocks(problem.jacobian(res.x))
            pred = tension_std(problem, s, P, res.p0, A, B, noise)
    spread = np.std(Ts, axis=0)
    ratio = pred / spread
    assert 0.75 < np.median(ratio) < 1.33, np.median(ratio)  # measured: 0.91
    assert 0.6 < np.percentile(ratio, 5) and np.percentile(ratio, 95) < 1.6  # measured: 0.73, 1.26
    assert spread.max() > 20.0  # N: the tensions are poorly determined on this robot


def test_a_negative_tension_within_its_uncertainty_is_admissible_and_said():
    """A clean log of the 5-cable robot whose answer has a negative tension (the sign alone
    called it inadmissible: no answer): the tension is within 3 standard deviations of
    zero, so the answer stands, and the message says so; a swapped log's pushing cable
    stays inadmissible (test above)."""
    case = _random_5cable()
    noise = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    acq = cdprlib.simulate_acquisition(case.robot, case.T0, case.Tm, 60, model=noise, seed=0)
    res = calibrate(case.robot, acq.to_log())
    assert res.min_tension < 0 < res.min_tension_std and res.min_tension > -3 * res.min_tension_std
    assert res.answered and res.admissible and res.success, res.message
    assert "negative but within 3 standard deviations of zero" in res.message
    doc = res.to_json()
    assert doc["min_tension_std"] == pytest.approx(res.min_tension_std)
    assert np.abs(res.p0 - acq.p0)[:3].max() < 3 * np.asarray(res.p0_std)[:3].max()


def test_tension_std_equals_the_dense_covariance_through_dT():
    """The arrow formula of tension_std against the dense sandwich covariance of every unknown
    (dense_covariance) carried through dT/d(s, p_k), on a 5-cable log of 20 sets."""
    from cdprlib.calibration.evidence import dense_covariance, tension_std
    from cdprlib.calibration.evidence.admissibility import tension_jacobians
    from cdprlib.noise import F3_WEIGHT, row_std, row_weights

    case = _random_5cable()
    robot, noise, lam = case.robot, MeasurementModel(dl_std=1e-4, dsigma_std=1e-3), 20
    acq = cdprlib.simulate_acquisition(robot, case.T0, case.Tm, lam, model=noise, seed=0)
    res = calibrate(robot, acq.to_log(), noise=noise)  # weighted by the noise: the problem too
    plain = CalibrationProblem(robot, acq.to_log())
    problem = CalibrationProblem(robot, acq.to_log(),
                                 weights=row_weights(plain.row_slices, plain.m, noise, F3_WEIGHT))
    s, P = problem.split_x(res.x)
    jac = problem.jacobian(res.x)
    A, B = problem.pattern.blocks(jac)
    arrow = tension_std(problem, s, P, res.p0, A, B, noise)
    sd = row_std(problem.row_slices, problem.m, noise, fill=True)
    w = np.broadcast_to(np.asarray(problem.w, float), (lam, problem.m))
    cov = dense_covariance(jac.toarray(), (w * sd[None, :]).ravel())
    D, E = tension_jacobians(problem, P, s)
    ns = s.size
    for k in range(lam):
        Dk = np.zeros((robot.n, cov.shape[0]))
        Dk[:, :ns], Dk[:, ns + 6 * k: ns + 6 * k + 6] = E[k], D[k]
        np.testing.assert_allclose(arrow[k + 1], np.sqrt(np.diag(Dk @ cov @ Dk.T)), rtol=1e-6)


def test_one_set_that_needs_a_pushing_cable_is_flagged_not_refused(robot, case24):
    """A cable that would push at one measured set, p0's tensions admissible: the answer is kept,
    flagged inadmissible (exit 3); at more than ISOLATED_SETS of the sets it is no answer."""
    from cdprlib.calibration.evidence.admissibility import ISOLATED_SETS, admissibility
    acq, guess = case24
    res = calibrate(robot, acq.to_log(), guess=guess)
    problem = __import__("cdprlib.calibration.problem", fromlist=["CalibrationProblem"]).CalibrationProblem(
        robot, acq.to_log())
    x = problem.x_from_guess(guess)
    s, P = problem.split_x(x)
    st = problem.evaluate(P, s)
    lam = problem.lam
    for bad, kept in ((1, True), (max(1, int(ISOLATED_SETS * lam)) + 1, False)):
        T_std = np.full((lam + 1, robot.n), 1.0)
        T_std[1:bad + 1, 0] = -1e6  # margin T + 3 sd < 0 at these sets only
        adm = admissibility(problem, s, res.p0, st, T_std)
        assert adm.admissible is False and adm.kept is kept, bad
        with pytest.warns(DeprecationWarning, match="named kept"):
            assert adm.at_p0 is kept  # the former name
        assert ("the answer is kept, flagged" in adm.note) is kept

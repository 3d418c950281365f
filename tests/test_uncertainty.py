"""The uncertainty of an answer: weights (cdprlib.noise), the linearised covariance and the start-pose map
(cdprlib.calibration.evidence), Monte Carlo, designs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cdprlib
from cdprlib import design
from cdprlib import noise as noise_mod
from cdprlib.calibration import evidence as E
from cdprlib.calibration.layout import truth_x
from cdprlib.acquisition import noisy_log
from cdprlib.calibration import blocks_from_jacobian
from cdprlib.studies import tasks as study_tasks
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import CalibrationProblem, calibrate, initial_guess
from cdprlib.fgs import solve_fgs

from conftest import PAPER_ROBOT, T0, T0_PERT, TM

ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py
NOISE = MeasurementModel(dl_std=5e-4, dsigma_std=1e-3)




@pytest.fixture(scope="module")
def acq24(robot):
    return simulate_acquisition(robot, T0, TM, 24)


# ---------------------------------------------------------------------------- weights

def test_weights_are_inverse_standard_deviations_and_f3_gets_its_own():
    w = noise_mod.measurement_weights(NOISE, 3, f3_weight=123.0)
    np.testing.assert_array_equal(w, [1e3, 1e3, 1e3, 2e3, 2e3, 2e3, 123.0, 123.0, 123.0])
    std = noise_mod.residual_noise_std(NOISE, 2)
    np.testing.assert_array_equal(std, [1e-3, 1e-3, 5e-4, 5e-4, 0, 0, 0, 0])


def test_quantization_adds_its_average_variance():
    m = MeasurementModel(quantize=True, drum_radius=0.05, swivel_bits=12, motor_bits=14, dl_std=1e-4)
    std = noise_mod.residual_noise_std(m, 3)
    assert std[0] == pytest.approx(m.swivel_resolution / math.sqrt(6.0))
    assert std[3] == pytest.approx(math.sqrt(1e-8 + m.length_resolution ** 2 / 6.0))


def test_quantization_variance_is_q2_over_6_on_average():
    """The claim behind residual_noise_std: error of a random-phase encoder, variance q^2/6."""
    rng = np.random.default_rng(1)
    q = 1.0
    x = rng.uniform(0, 100, size=200_000)
    phase = rng.uniform(0, q, size=x.size)
    err = np.floor((x + phase) / q) * q - x
    assert abs(err.mean()) < 0.01
    assert err.var() == pytest.approx(q * q / 6.0, rel=0.02)


def test_weights_need_noise():
    with pytest.raises(ValueError, match="nonzero noise"):
        noise_mod.measurement_weights(MeasurementModel(dl_std=1e-4), 3)
    with pytest.raises(ValueError, match="f3_weight"):
        noise_mod.measurement_weights(NOISE, 3, f3_weight=0.0)


# ------------------------------------------------------------ linear toy problem, exact

def _toy(rng, lam=7, m=5, ns=3, p=2, exact_rows=1):
    """A linear arrow-structured least-squares problem: rows of set k = A_k s + B_k p_k."""
    A = rng.normal(size=(lam, m, ns))
    A[:, m - exact_rows:, :] = 0.0  # exact rows do not involve s, as F3
    B = rng.normal(size=(lam, m, p))
    std = np.r_[rng.uniform(0.5, 2.0, size=m - exact_rows), np.zeros(exact_rows)]
    return A, B, std


def _dense(A, B):
    lam, m, ns = A.shape
    p = B.shape[2]
    J = np.zeros((lam * m, ns + p * lam))
    for k in range(lam):
        J[k * m:(k + 1) * m, :ns] = A[k]
        J[k * m:(k + 1) * m, ns + p * k: ns + p * (k + 1)] = B[k]
    return J


def test_shared_covariance_of_a_linear_problem_is_exact():
    rng = np.random.default_rng(0)
    A, B, std = _toy(rng)
    w = np.r_[1.0 / std[:-1], 10.0]  # weights: inverse std, and 10 on the exact row
    Aw, Bw = A * w[None, :, None], B * w[None, :, None]
    row_std = w * std
    cov, S = E.shared_covariance(Aw, Bw, row_std)
    J = _dense(Aw, Bw)
    full = E.dense_covariance(J, np.tile(row_std, A.shape[0]))
    np.testing.assert_allclose(cov, full[:3, :3], rtol=1e-10, atol=1e-14)
    # and by its definition: the estimator is linear, x_hat - x = pinv(J) e exactly
    L = np.linalg.pinv(J)[:3]
    C = np.diag(np.tile(row_std, A.shape[0]) ** 2)
    np.testing.assert_allclose(cov, L @ C @ L.T, rtol=1e-10, atol=1e-14)
    # S^{-1} is the Gauss-Newton covariance (J^T J)^{-1} restricted to s
    np.testing.assert_allclose(np.linalg.inv(S), np.linalg.inv(J.T @ J)[:3, :3], rtol=1e-9)


def test_shared_covariance_matches_sampling_of_the_linear_estimator():
    rng = np.random.default_rng(2)
    A, B, std = _toy(rng)
    J = _dense(A, B)
    cov, _ = E.shared_covariance(A, B, std)
    e = rng.normal(size=(20000, J.shape[0])) * np.tile(std, A.shape[0])[None, :]
    est = np.linalg.lstsq(J, e.T, rcond=None)[0][:3].T
    np.testing.assert_allclose(np.cov(est.T), cov, rtol=0.05, atol=0.05 * np.abs(cov).max())


def test_exact_limit_is_the_limit_of_a_large_weight():
    rng = np.random.default_rng(3)
    A, B, std = _toy(rng, exact_rows=2, p=3)
    lim, _ = E.shared_covariance(A, B, std, exact_limit=True)
    for w3, tol in ((1e3, 1e-4), (1e6, 1e-9)):
        w = np.r_[np.ones(3), w3, w3]
        cov, _ = E.shared_covariance(A * w[None, :, None], B * w[None, :, None], w * std)
        np.testing.assert_allclose(cov, lim, rtol=tol, atol=tol * np.abs(lim).max())


# ------------------------------------------------------------- the calibration problem

def test_blocks_from_jacobian_inverts_assemble(robot, acq24):
    log = acq24.to_log()
    prob = CalibrationProblem(robot, log, weights=noise_mod.measurement_weights(NOISE, 3))
    A, B = prob.blocks(truth_x(acq24))
    A2, B2 = blocks_from_jacobian(prob.assemble(A, B), prob.layout)
    np.testing.assert_array_equal(A2, A)
    np.testing.assert_array_equal(B2, B)


def test_block_covariance_equals_dense_on_the_calibration_jacobian(robot, acq24):
    log = acq24.to_log()
    w = noise_mod.measurement_weights(NOISE, 3)
    prob = CalibrationProblem(robot, log, weights=w)
    A, B = prob.blocks(truth_x(acq24))
    row_std = w * noise_mod.residual_noise_std(NOISE, 3)
    cov, _ = E.shared_covariance(A, B, row_std)
    full = E.dense_covariance(prob.assemble(A, B), np.tile(row_std, log.lam))
    np.testing.assert_allclose(cov, full[:6, :6], rtol=1e-7, atol=1e-7 * np.abs(cov).max())


def test_start_pose_map_is_the_derivative_of_eq15(robot, acq24):
    prob = CalibrationProblem(robot, acq24.to_log())
    M = E.start_map(prob, np.r_[acq24.sigma0, acq24.l0], acq24.p0)[0]
    rng = np.random.default_rng(4)
    ds = 1e-6 * rng.normal(size=6)
    sol = solve_fgs(robot, acq24.sigma0 + ds[:3], acq24.l0 + ds[3:], guess=acq24.p0, tol=1e-14)
    np.testing.assert_allclose(sol.pose - acq24.p0, M @ ds, rtol=1e-3, atol=1e-11)


def test_final_jacobian_gives_the_same_prediction(robot, acq24):
    log = acq24.to_log()
    w = noise_mod.measurement_weights(NOISE, 3)
    res = calibrate(robot, noisy_log(acq24, NOISE, 0), weights=w, guess_T0=T0_PERT)
    assert res.answered
    a = E.predict_covariance(robot, log, res.x, res.p0, NOISE, w, jac=res.jac)
    b = E.predict_covariance(robot, log, res.x, res.p0, NOISE, w)
    np.testing.assert_allclose(a.cov_p0, b.cov_p0, rtol=1e-9)
    # at the solution of noisy data and at the truth: the same to first order
    c = E.predict_covariance(robot, log, truth_x(acq24), acq24.p0, NOISE, w)
    np.testing.assert_allclose(a.std_p0, c.std_p0, rtol=0.05)


def test_noisy_log_draws_what_simulate_acquisition_draws(robot, acq24):
    model = MeasurementModel(dl_std=1e-4, dsigma_std=2e-4, quantize=True, drum_radius=0.04,
                             swivel_bits=12, motor_bits=14)
    seed = 2 ** 100 + 7  # run_study seeds are 128-bit ints
    full = simulate_acquisition(robot, T0, TM, 24, model=model, seed=seed)
    fast = noisy_log(acq24, model, seed)
    np.testing.assert_array_equal(fast.dl, full.dl)
    np.testing.assert_array_equal(fast.dsigma, full.dsigma)
    with pytest.raises(ValueError, match="tension"):
        noisy_log(acq24, MeasurementModel(tension_std=0.1), 0)


def test_predicted_std_of_p0_matches_a_small_monte_carlo(robot, acq24):
    """250 noisy calibrations (fixed seeds): each std within 25 % (about 4 standard errors of
    a standard deviation estimated from 250 samples), each mean within 4 standard errors."""
    log = acq24.to_log()
    w = noise_mod.measurement_weights(NOISE, 3)
    guess = initial_guess(robot, log, guess_T0=T0_PERT)
    pred = E.predict_covariance(robot, log, truth_x(acq24), acq24.p0, NOISE, w)
    N = 250
    err = np.empty((N, 6))
    for i in range(N):
        res = calibrate(robot, noisy_log(acq24, NOISE, 1000 + i), guess=guess, weights=w,
                        ftol=1e-10, xtol=1e-10, gtol=1e-10)
        assert res.answered, res.message
        err[i] = res.p0 - acq24.p0
    std = err.std(axis=0, ddof=1)
    np.testing.assert_allclose(std, pred.std_p0, rtol=0.25)
    assert (np.abs(err.mean(axis=0)) < 4 * pred.std_p0 / math.sqrt(N)).all()


def test_monte_carlo_task_is_a_function_of_its_seed(robot):
    params = {"robot": str(ROBOT), "T0": T0.tolist(), "Tm": TM.tolist(), "lam": 12,
              "guess_T0": T0_PERT.tolist(), "dl_std": 5e-4, "dsigma_std": 1e-3}
    a = study_tasks.monte_carlo_task(params, 11)
    b = study_tasks.monte_carlo_task(params, 11)
    c = study_tasks.monte_carlo_task(dict(params, weighting="none"), 11)
    assert a == b and a["success"] and c["success"]
    assert set(a) >= {"e_p0", "e_sigma0", "e_l0", "e_p", "e_rot", "nfev"}
    assert a["e_p"] == pytest.approx(np.linalg.norm(a["e_p0"][:3]))
    assert a["e_p0"] != c["e_p0"]
    with pytest.raises(ValueError, match="weighting"):
        study_tasks.monte_carlo_task(dict(params, weighting="other"), 1)


# ------------------------------------------------------------------- designs, spectrum

@pytest.mark.parametrize("kind", design.SCHEDULES)
def test_schedules_record_lam_sets_from_T0(kind):
    T, rec = design.schedule(kind, T0, TM, 24)
    assert rec.sum() == 24 and not rec[0]
    np.testing.assert_array_equal(T[0], T0)
    assert (T >= T0 - 1e-12).all() and (T <= TM + 1e-12).all()


def test_paper_schedule_is_sec4_and_order_permutes_ramps():
    T, _ = design.schedule("one-at-a-time", T0, TM, 24)
    np.testing.assert_array_equal(T, cdprlib.tension_schedule(T0, TM, 24))
    Tp, _ = design.schedule("one-at-a-time", T0, TM, 24, order=[2, 0, 1])
    np.testing.assert_array_equal(Tp[1:9], T[17:25])
    with pytest.raises(ValueError, match="permutation"):
        design.schedule("one-at-a-time", T0, TM, 24, order=[0, 0, 1])


def test_actuator_order_does_not_change_the_spectrum(robot):
    spectra = []
    for order in ([0, 1, 2], [2, 1, 0]):
        log, x, p0 = design.ideal_log(robot, *design.schedule("one-at-a-time", T0, TM, 12, order=order))
        prob = CalibrationProblem(robot, log)
        spectra.append(E.jacobian_spectrum(*prob.blocks(x)))
    np.testing.assert_allclose(spectra[0].singular_values, spectra[1].singular_values, rtol=1e-7)


def test_ideal_log_of_the_paper_design_is_simulate_acquisition(robot, acq24):
    log, x, p0 = design.ideal_log(robot, *design.schedule("one-at-a-time", T0, TM, 24))
    np.testing.assert_allclose(log.dl, acq24.dl, atol=1e-9)
    np.testing.assert_allclose(log.dsigma, acq24.dsigma, atol=1e-9)
    np.testing.assert_allclose(x, truth_x(acq24), atol=1e-9)


def test_jacobian_spectrum_is_the_svd(robot, acq24):
    prob = CalibrationProblem(robot, acq24.to_log(), weights=noise_mod.measurement_weights(NOISE, 3))
    A, B = prob.blocks(truth_x(acq24))
    sp = E.jacobian_spectrum(A, B)
    sv = np.linalg.svd(prob.assemble(A, B).toarray(), compute_uv=False)
    np.testing.assert_allclose(sp.singular_values, sv, rtol=1e-9)
    assert sp.condition == pytest.approx(sv[0] / sv[-1])
    parts = sp.weakest_parts
    assert parts["sigma0"] + parts["l0"] + parts["positions"] + parts["angles"] == pytest.approx(1.0)
    _, S = E.shared_covariance(A, B, 1.0)
    np.testing.assert_allclose(sp.S_eigenvalues, np.linalg.eigvalsh(S), rtol=1e-9)


def _dense_box_bias(prob, x, row_std, h=1e-5):
    """Box's second-order bias of least squares, dense: every Hessian by central differences of
    the whole Jacobian along every unknown, every matrix formed (the reference)."""
    J = prob.jacobian(x).toarray()
    H = np.stack([(prob.jacobian(x + h * e).toarray() - prob.jacobian(x - h * e).toarray()) / (2 * h)
                  for e in np.eye(x.size)], axis=-1)  # H[i, j, k] = d^2 r_i / dx_j dx_k
    Sig = np.diag(np.asarray(row_std, float).ravel() ** 2)
    N = J.T @ J
    K = np.linalg.solve(N, J.T)
    cov = K @ Sig @ K.T
    G = K @ Sig @ (np.eye(J.shape[0]) - J @ K).T
    v = np.einsum("ijk,jk->i", H, cov)
    c = -np.einsum("ijk,ki->j", H, G)
    return -np.linalg.solve(N, 0.5 * J.T @ v + c)


@pytest.mark.parametrize("weighted", [False, True])
def test_second_order_bias_matches_the_dense_formula(robot, weighted):
    """The arrow-structured bias (forward differences of the blocks, per-set covariances)
    against the dense formula on the truth of a lam = 12 log: unweighted with noise on the
    lengths only (the paper's fit, mis-weighted: the c term counts), and weighted by the
    noise (c vanishes)."""
    acq = simulate_acquisition(robot, T0, TM, 12)
    n, m = robot.n, 6 + robot.n
    sd = np.zeros(m)
    sd[:n], sd[n:2 * n] = (1e-3, 2e-2) if weighted else (0.0, 5e-2)
    w = None
    if weighted:
        w = np.ones(m)
        w[:2 * n] = 1.0 / sd[:2 * n]
        w[2 * n:] = 10.0
    prob = CalibrationProblem(robot, acq.to_log(), weights=w)
    x = truth_x(acq)
    A, B = prob.blocks(x)
    row_std = np.broadcast_to((np.ones(m) if w is None else w) * sd, (12, m))
    got = E.second_order_bias(prob, x, A, B, row_std)
    ref = _dense_box_bias(prob, x, row_std)[: 2 * n]
    assert np.abs(ref).max() > 1e-4  # a bias worth comparing
    np.testing.assert_allclose(got, ref, rtol=2e-3, atol=1e-4 * np.abs(ref).max())


def test_per_row_variance_coefficients_sum_to_the_kinds(robot, acq24):
    prob = CalibrationProblem(robot, acq24.to_log())
    A, B = prob.blocks(truth_x(acq24))
    j = np.arange(9)
    kinds = [j < 3, (j >= 3) & (j < 6)]
    w = np.broadcast_to(np.r_[np.full(3, 1e3), np.full(3, 1e4), np.full(3, 10.0)], (24, 9))
    for ww in (None, w):
        C = E.residual_variance_coefficients(A, B, ww, kinds)
        c = E.residual_variance_coefficients(A, B, ww, kinds, per_row=True)
        for a, k in enumerate(kinds):
            np.testing.assert_allclose(c[:, k, :].sum(axis=(0, 1)), C[a], rtol=1e-9, atol=1e-12 * np.abs(C).max())


@pytest.mark.parametrize("sensors, estimate", [(("length", "accelerometer"), ()),
                                               (("swivel", "length", "accelerometer"), ("winch-scale",))])
def test_second_order_bias_of_other_sensors_matches_the_dense_formula(robot, sensors, estimate):
    """The same check for other sensors and an estimated group (other blocks, other shared
    unknowns), at the calibrated solution of an ideal lam = 12 log."""
    from cdprlib.acquisition import sensor_log

    acq = simulate_acquisition(robot, T0, TM, 12)
    log = sensor_log(acq, robot, sensors=sensors, seed=0)
    res = calibrate(robot, log, start_pose=acq.p0, sensors=sensors, estimate=estimate,
                    diagnostics=False)
    assert res.answered
    prob = CalibrationProblem(robot, log, sensors=sensors, estimate=estimate)
    A, B = prob.blocks(res.x)
    sd = np.zeros(prob.m)
    for kind, v in (("swivel", 2e-2), ("length", 3e-2), ("accelerometer", 0.3)):
        if kind in prob.row_slices:
            sd[prob.row_slices[kind]] = v
    row_std = np.broadcast_to(sd, (12, prob.m))
    got = E.second_order_bias(prob, res.x, A, B, row_std)
    ref = _dense_box_bias(prob, res.x, row_std)[: prob.ns]
    assert np.abs(ref).max() > 1e-5
    np.testing.assert_allclose(got, ref, rtol=2e-3, atol=1e-4 * np.abs(ref).max())

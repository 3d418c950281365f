"""Tests of cdprlib.calibration: Eqs. (20)-(22), (29), the Sec. 5.1 reproduction, round trips, CLI."""

from __future__ import annotations

import contextlib
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib import design
from cdprlib import cli
from cdprlib.continuation import AcquisitionError
from cdprlib.noise import MeasurementModel
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import (
    STRATEGIES,
    CalibrationProblem,
    EvaluatedPoint,
    calibrate,
    initial_guess,
    pose_block_reference,
)
from cdprlib.fgs import solve_fgs, wrap_angle
from cdprlib.io.logs import MeasurementLog, read_log
from cdprlib.statics import default_split

from conftest import P0_COMP_PAPER, P0_PAPER, PAPER_ROBOT, T0, T0_PERT, TM

ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py
LAMBDAS = (12, 18, 60, 120, 372)


# ------------------------------------------------------------------ robots of our own

def _frame(i, j):
    i, j = np.asarray(i, float), np.asarray(j, float)
    return np.array([i, j, np.cross(i, j)])


EX, EY, EZ = np.eye(3)


def robot_two_cables():
    """n = 2: a 1 kg bar-like platform hanging from two pulleys 2 m apart, centre of mass
    15 cm below the attachment line (so it hangs like a pendulum, stable under tension
    control); slightly asymmetric so that no motion is degenerate. Swivel axes horizontal,
    pointing away from the platform, as in Table 1."""
    return cdprlib.Robot(
        name="two-cables", gravity=9.81, mass=1.0, center_of_mass=[0.02, 0.01, -0.15],
        d=[[-1.0, 0.0, 1.0], [1.0, 0.25, 1.1]], radius=[0.02, 0.02],
        attachment=[[-0.2, 0.0, 0.05], [0.2, 0.02, 0.05]],
        frames=[_frame(EY, -EZ), _frame(EY, EZ)],
    )


def robot_four_cables():
    """n = 4: a 4 kg square platform (30 cm) under four corner pulleys of a 2 m square,
    centre of mass 12 cm below the attachment plane; swivel axes horizontal, pointing
    outwards along the sides."""
    return cdprlib.Robot(
        name="four-cables", gravity=9.81, mass=4.0, center_of_mass=[0.01, -0.02, -0.12],
        d=[[-1.0, -1.0, 1.0], [1.1, -0.9, 1.05], [1.0, 1.0, 0.95], [-0.95, 1.05, 1.0]], radius=[0.025] * 4,
        attachment=[[-0.15, -0.15, 0.05], [0.15, -0.15, 0.05], [0.15, 0.15, 0.05], [-0.15, 0.15, 0.05]],
        frames=[_frame(EY, -EZ), _frame(-EX, -EZ), _frame(-EY, -EZ), _frame(EX, -EZ)],
    )


OWN = {
    # robot, T0, Tm, guess_T0 (10 % off, unevenly)
    2: (robot_two_cables, [6.5, 6.5], [8.5, 8.5], [7.15, 5.85]),
    4: (robot_four_cables, [15.0] * 4, [25.0] * 4, [16.5, 15.5, 14.5, 13.5]),
}


# ------------------------------------------------------------------ fixtures



_CACHE: dict = {}


def paper_case(robot, lam):
    """(acquisition, log, guess from T0,pert) for the Sec. 5.1 simulation, cached."""
    if lam not in _CACHE:
        acq = simulate_acquisition(robot, T0, TM, lam)
        log = acq.to_log()
        _CACHE[lam] = (acq, log, initial_guess(robot, log, guess_T0=T0_PERT))
    return _CACHE[lam]


def _check_truth(res, acq, atol=1e-8):
    assert res.answered, res.message
    assert np.abs(res.p0 - acq.p0).max() < atol
    assert np.abs(res.l0 - acq.l0).max() < atol
    assert np.abs(wrap_angle(res.sigma0 - acq.sigma0)).max() < atol
    assert np.abs(res.poses - acq.poses[1:]).max() < atol


# ------------------------------------------------------------------ the paper's numbers

def test_start_poses_match_the_paper(robot):
    acq, log, guess = paper_case(robot, 12)
    np.testing.assert_allclose(acq.p0, P0_PAPER, atol=2e-3)
    np.testing.assert_allclose(guess.p0, P0_COMP_PAPER, atol=2e-3)
    np.testing.assert_allclose(guess.l0, [1.468, 1.914, 1.802], atol=3e-3)  # l0,comp of Sec. 5.1
    # the guess set-points are the schedule from T0,pert up to the log's Tm
    np.testing.assert_array_equal(guess.T, cdprlib.tension_schedule(T0_PERT, TM, 12))


# ------------------------------------------------------------------ Sec. 5.1 reproduced

# dense finite differences up to lam = 60 (the benchmark goes further)
SEC51_CASES = [(lam, jac) for lam in LAMBDAS for jac in ("analytic", "fd-sparse", "fd") if jac != "fd" or lam <= 60]


@pytest.mark.parametrize("lam,jacobian", SEC51_CASES)
def test_sec51_numerical_zero(robot, lam, jacobian):
    acq, log, guess = paper_case(robot, lam)
    res = calibrate(robot, log, guess=guess, jacobian=jacobian)
    assert res.cost < 1e-20
    _check_truth(res, acq)
    assert res.method == "schur" and res.jacobian == jacobian
    assert res.nfev >= res.njev >= 1 and res.time_s > 0


@pytest.mark.parametrize("lam", LAMBDAS)
@pytest.mark.parametrize("jacobian", ["analytic", "fd-sparse"])
def test_sec51_scipy_reference_agrees_with_the_fast_path(robot, lam, jacobian):
    acq, log, guess = paper_case(robot, lam)
    fast = calibrate(robot, log, guess=guess, jacobian=jacobian)
    ref = calibrate(robot, log, guess=guess, jacobian=jacobian, method="scipy")
    assert ref.cost < 1e-20
    _check_truth(ref, acq)
    assert np.abs(fast.x - ref.x).max() < 1e-8
    assert np.abs(fast.p0 - ref.p0).max() < 1e-8


def _one_blas_thread():
    """Pin BLAS to one thread where threadpoolctl is available: the dense trust-region
    solver's SVDs oversubscribe a shared 2-core machine (7-50 s instead of 2.6 s at lam = 60)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return contextlib.nullcontext()
    return threadpool_limits(1)


@pytest.mark.parametrize("lam", [lam for lam in LAMBDAS if lam <= 60])
def test_sec51_scipy_dense_fd(robot, lam):
    acq, log, guess = paper_case(robot, lam)
    with _one_blas_thread():
        ref = calibrate(robot, log, guess=guess, jacobian="fd", method="scipy")
    assert ref.cost < 1e-20
    _check_truth(ref, acq)


def test_guess_from_the_logs_own_set_points_is_exact_for_ideal_data(robot):
    acq, log, _ = paper_case(robot, 12)
    guess = initial_guess(robot, log)
    np.testing.assert_allclose(guess.poses, acq.poses, atol=1e-9)
    res = calibrate(robot, log, guess=guess)
    _check_truth(res, acq)


def test_noisy_log_fast_path_agrees_with_scipy(robot):
    model = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3, tension_std=1.0)
    acq = simulate_acquisition(robot, T0, TM, 60, model=model, seed=3)
    log = acq.to_log()
    guess = initial_guess(robot, log, guess_T0=T0_PERT)
    fast = calibrate(robot, log, guess=guess)
    ref = calibrate(robot, log, guess=guess, method="scipy")
    assert fast.answered and ref.answered
    assert fast.cost > 1e-6  # a true least-squares minimum, not a zero
    assert fast.cost == pytest.approx(ref.cost, rel=1e-9)
    assert np.abs(fast.x - ref.x).max() < 1e-8
    assert np.abs(fast.p0 - ref.p0).max() < 1e-8
    assert np.abs(fast.p0 - acq.p0).max() < 5e-3  # and the start pose is still found to mm


def test_quantized_log(robot):
    model = MeasurementModel(quantize=True, drum_radius=0.03)
    acq = simulate_acquisition(robot, T0, TM, 60, model=model, seed=3)
    res = calibrate(robot, acq.to_log(), guess_T0=T0_PERT)
    assert res.answered
    assert np.abs(res.p0[:3] - acq.p0[:3]).max() < 1e-3  # encoder resolution: sub-mm


def test_start_pose_agrees_with_solve_fgs(robot):
    acq, log, guess = paper_case(robot, 60)
    res = calibrate(robot, log, guess=guess)
    fgs = solve_fgs(robot, res.sigma0, res.l0, guess=guess.p0)
    assert bool(fgs.success)
    assert np.abs(fgs.pose - res.p0).max() < 1e-9


def _rotated_robot(robot, beta):
    """The paper robot with pulley 1's frame turned by beta about its swivel axis (sigma_1 shifts by -beta)."""
    return design.rotate_pulleys(robot, [[0.0, 0.0, beta], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def test_swivel_residuals_are_wrapped(robot):
    acq12 = paper_case(robot, 12)[0]
    r2 = _rotated_robot(robot, acq12.sigma0[0] - (-np.pi + 0.1))  # sigma_1 crosses -pi on the way
    acq = simulate_acquisition(r2, T0, TM, 12)
    res = calibrate(r2, acq.to_log(), guess_T0=T0_PERT)
    assert res.cost < 1e-20
    _check_truth(res, acq)
    assert -np.pi < res.sigma0[0] <= np.pi


# ------------------------------------------------------------------ round trips, n = 2 and n = 4

@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.parametrize("m", [2, 5])
def test_round_trip_own_robots(n, m):
    make, T0n, Tmn, guess_T0 = OWN[n]
    rb = make()
    assert rb.n == n
    lam = 2 * n * m
    acq = simulate_acquisition(rb, T0n, Tmn, lam)
    assert (acq.margin > 0).all()
    log = acq.to_log()
    for method in ("schur", "scipy"):
        res = calibrate(rb, log, guess_T0=guess_T0, method=method)
        assert res.cost < 1e-20
        _check_truth(res, acq)


def test_two_cable_split_contains_the_vertical_force():
    split = default_split(robot_two_cables())
    assert 2 in split and len(split) == 2


# ------------------------------------------------------------------ Jacobian (22)

def _random_poses(robot, lam, seed, scale=0.03):
    """lam poses scattered around the robot's start pose (the paper's p0 for n = 3)."""
    if robot.n in OWN:
        base = cdprlib.start_equilibrium(robot, OWN[robot.n][1])
    else:
        base = P0_PAPER
    return base + scale * np.random.default_rng(seed).normal(size=(lam, 6))


@pytest.mark.parametrize("which", ["paper", 2, 4])
def test_fused_block_matches_the_core_functions(robot, which):
    rb = robot if which == "paper" else OWN[which][0]()
    P = _random_poses(rb, 40, seed=1)
    prob = CalibrationProblem(rb, MeasurementLog(T=np.full((4, rb.n), 10.0), dl=np.zeros((4, rb.n)),
                                                  dsigma=np.zeros((4, rb.n))))
    fused = prob.pose_block(prob.evaluate(P), weighted=False)
    ref = pose_block_reference(rb, P)
    scale = np.abs(ref).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(fused / scale, ref / scale, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-0.08, 0.08), min_size=6, max_size=6))
def test_fused_block_matches_the_core_functions_hypothesis(dp):
    rb = cdprlib.load_robot(ROBOT)
    P = (P0_PAPER + np.asarray(dp))[None]
    prob = CalibrationProblem(rb, MeasurementLog(T=np.full((4, 3), 40.0), dl=np.zeros((4, 3)),
                                                  dsigma=np.zeros((4, 3))))
    fused = prob.pose_block(prob.evaluate(P), weighted=False)
    ref = pose_block_reference(rb, P)
    np.testing.assert_allclose(fused, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def _central_fd(f, x, h=1e-6):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("weighted", [False, True])
def test_analytic_sparse_jacobian_matches_finite_differences(robot, weighted):
    acq, log, guess = paper_case(robot, 12)
    w = np.linspace(0.5, 2.0, 9) if weighted else None
    prob = CalibrationProblem(robot, log, weights=w)
    x = guess.x + 1e-3 * np.random.default_rng(0).normal(size=guess.x.size)
    J = prob.jacobian(x)
    assert J.shape == (12 * 9, 6 + 72)
    D = _central_fd(prob.residual, x)
    np.testing.assert_allclose(J.toarray(), D, atol=1e-6 * np.abs(D).max())


def test_finite_difference_blocks_match_analytic(robot):
    acq, log, guess = paper_case(robot, 12)
    prob = CalibrationProblem(robot, log)
    s, P = prob.split_x(guess.x + 1e-3)
    point = EvaluatedPoint(s, P, *prob.residual_state(s, P))
    A, B = STRATEGIES["analytic"](prob, point)
    for name in ("fd-sparse", "fd"):
        Af, Bf = STRATEGIES[name](prob, point)
        np.testing.assert_allclose(Af, A, atol=1e-6)
        np.testing.assert_allclose(Bf, B, atol=1e-5 * np.abs(B).max())


def test_sparsity_pattern(robot):
    acq, log, guess = paper_case(robot, 60)
    prob = CalibrationProblem(robot, log)
    S = prob.sparsity()
    n = 3
    assert S.nnz == 60 * (2 * n * 7 + (6 - n) * 6)
    assert 1 - S.nnz / (S.shape[0] * S.shape[1]) > 0.97  # "98 % zeros" at lam = 60 (the arrow structure of Eq. 22)
    J = prob.jacobian(guess.x).toarray()
    assert not (J[S.toarray() == 0] != 0).any()  # nothing outside the pattern
    res = calibrate(robot, log, guess=guess)
    assert res.jac.shape == S.shape
    np.testing.assert_allclose(res.jac.toarray(), prob.jacobian(res.x).toarray(), atol=1e-12)


def test_weights_scale_rows(robot):
    acq, log, guess = paper_case(robot, 12)
    w = np.arange(1.0, 10.0)
    plain, weighted = CalibrationProblem(robot, log), CalibrationProblem(robot, log, weights=w)
    np.testing.assert_allclose(weighted.residual(guess.x), np.tile(w, 12) * plain.residual(guess.x))
    res = calibrate(robot, log, guess=guess, weights=w)
    _check_truth(res, acq)
    with pytest.raises(ValueError, match="weights"):
        CalibrationProblem(robot, log, weights=np.ones(5))
    with pytest.raises(ValueError, match="weights"):
        CalibrationProblem(robot, log, weights=-np.ones(9))


# ------------------------------------------------------------------ errors and failures

def test_lambda_not_a_multiple_of_2n_with_guess_T0(robot):
    acq, log, _ = paper_case(robot, 60)
    short = MeasurementLog(T=log.T[:21], dl=log.dl[:21], dsigma=log.dsigma[:21])  # lam = 20
    with pytest.raises(ValueError, match="multiple of 2n = 6"):
        calibrate(robot, short, guess_T0=T0_PERT)
    res = calibrate(robot, short)  # the log's own set-points need no schedule
    assert res.answered and res.cost < 1e-20
    assert np.abs(res.p0 - acq.p0).max() < 1e-8 and np.abs(res.l0 - acq.l0).max() < 1e-8


def test_guess_continuation_failure_names_k(robot):
    T = np.array([[40.0, 40.0, 40.0], [40.0, 40.0, 41.0], [200.0, 40.0, 40.0], [40.0, 40.0, 40.0]])
    log = MeasurementLog(T=T, dl=np.full((4, 3), 0.01) * (np.arange(4) > 0)[:, None], dsigma=np.zeros((4, 3)))
    with pytest.raises(AcquisitionError, match=r"initial guess \(Eq. 29\): k = 2: the equilibrium was lost") as exc:
        calibrate(robot, log)
    assert exc.value.k == 2


def test_non_converged_run_is_not_an_answer(robot, capsys):
    acq, log, guess = paper_case(robot, 12)
    for method in ("schur", "scipy"):
        res = calibrate(robot, log, guess=guess, method=method, max_nfev=3)
        assert not res.answered
        assert "did not converge" in res.message
        out = res.to_json()
        assert out["success"] is False
        assert out["p0"] is None and out["sigma0"] is None and out["l0"] is None and out["poses"] is None


def test_argument_checks(robot):
    acq, log, guess = paper_case(robot, 12)
    with pytest.raises(ValueError, match="jacobian"):
        calibrate(robot, log, guess=guess, jacobian="exact")
    with pytest.raises(ValueError, match="method"):
        calibrate(robot, log, guess=guess, method="lm")
    with pytest.raises(ValueError, match="ftol"):
        calibrate(robot, log, guess=guess, ftol=0.0)
    two = MeasurementLog(T=np.full((5, 2), 40.0), dl=np.zeros((5, 2)), dsigma=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="n = 2 cables"):
        calibrate(robot, two)


# ------------------------------------------------------------------ CLI

def test_cli_simulate_then_calibrate(tmp_path, capsys):
    log_path, truth_path = tmp_path / "log.csv", tmp_path / "truth.json"
    status = cli.main(["simulate", "--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80",
                       "--lambda", "18", "--out", str(log_path), "--truth", str(truth_path)])
    out, err = capsys.readouterr()
    assert status == 0 and out == "" and "log written" in err
    truth = json.loads(truth_path.read_text())
    assert len(truth["poses"]) == 18
    assert read_log(log_path, n=3).lam == 18

    status = cli.main(["calibrate", "--robot", str(ROBOT), "--log", str(log_path), "--guess-T0", "46.6", "23.9",
                       "32.6", "--json"])
    out, err = capsys.readouterr()
    assert status == 0
    res = json.loads(out)  # stdout is exactly one JSON document
    assert set(res) >= {"sigma0", "l0", "p0", "poses", "cost", "nfev", "njev", "time_s", "success", "message",
                        "identifiable", "condition_number", "p0_std", "l0_std", "sigma0_std", "residual_rms",
                        "outliers", "consistent", "admissible", "min_tension"}
    assert res["success"] is True and res["cost"] < 1e-20
    assert res["identifiable"] and res["consistent"] and res["admissible"] and res["outliers"] == []
    assert np.abs(np.array(res["p0"]) - truth["p0"]).max() < 1e-8
    assert np.abs(np.array(res["l0"]) - truth["l0"]).max() < 1e-8
    assert np.abs(np.array(res["poses"]) - truth["poses"]).max() < 1e-8
    assert "cdpr calibrate:" in err


@pytest.mark.parametrize("jacobian,method", [("fd-sparse", "schur"), ("analytic", "scipy")])
def test_cli_calibrate_options(tmp_path, capsys, robot, jacobian, method):
    acq, log, _ = paper_case(robot, 12)
    path = tmp_path / "log.csv"
    cdprlib.write_log(log, path)
    status = cli.main(["calibrate", "--robot", str(ROBOT), "--log", str(path), "--jacobian", jacobian,
                       "--method", method, "--json"])
    res = json.loads(capsys.readouterr().out)
    assert status == 0 and res["success"]
    assert np.abs(np.array(res["p0"]) - acq.p0).max() < 1e-8


def test_cli_simulate_noise_options(tmp_path, capsys):
    path = tmp_path / "noisy.csv"
    status = cli.main(["simulate", "--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80",
                       "--lambda", "12", "--seed", "4", "--dl-std", "1e-4", "--dsigma-std", "1e-3",
                       "--tension-std", "0.5", "--quantize", "--drum-radius", "0.03", "--out", str(path)])
    assert status == 0
    log = read_log(path, n=3)
    assert np.abs(log.dl[1:]).min() > 0


def test_cli_errors_exit_2(tmp_path, capsys):
    base = ["--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80"]
    status = cli.main(["simulate", *base, "--lambda", "10", "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert status == 2 and "multiple of 2n = 6" in err and "Traceback" not in err
    status = cli.main(["simulate", *base, "--lambda", "12", "--quantize", "--out", str(tmp_path / "x.csv")])
    assert status == 2 and "drum radius" in capsys.readouterr().err
    status = cli.main(["simulate", "--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "200", "41", "41",
                       "--lambda", "6", "--out", str(tmp_path / "x.csv")])
    assert status == 2 and "k = 1" in capsys.readouterr().err


def test_cli_not_converged_exits_1(tmp_path, capsys, robot, monkeypatch):
    acq, log, _ = paper_case(robot, 12)
    path = tmp_path / "log.csv"
    cdprlib.write_log(log, path)
    real = cdprlib.calibration.calibrate
    monkeypatch.setattr(cdprlib.calibration, "calibrate", lambda *a, **k: real(*a, **k, max_nfev=2))
    status = cli.main(["calibrate", "--robot", str(ROBOT), "--log", str(path), "--guess-T0", "46.6", "23.9",
                       "32.6", "--json"])
    out, err = capsys.readouterr()
    res = json.loads(out)
    assert status == 1
    assert res["success"] is False and res["p0"] is None and "did not converge" in res["message"]
    assert "NOT CONVERGED" in err
    assert math.isfinite(res["cost"])


@pytest.mark.parametrize("other", ["chi + 2 pi", "chi - 2 pi", "other triple"])
def test_p0_angles_are_canonical_whatever_the_start_pose(robot, other):
    """A start pose given with its angles a turn away (chi + 2 pi, or the other angle triple of
    the same rotation) leads to the same p0, written canonically: theta in [-pi/2, pi/2],
    phi and chi in (-pi, pi], as the equilibria are."""
    acq, log, _ = paper_case(robot, 12)
    start = acq.p0.copy()
    phi, theta, chi = start[3:]
    start[3:] = {"chi + 2 pi": (phi, theta, chi + 2 * np.pi), "chi - 2 pi": (phi, theta, chi - 2 * np.pi),
                 "other triple": (phi + np.pi, np.pi - theta, chi + np.pi)}[other]
    np.testing.assert_allclose(cdprlib.inverse_kinematics(robot, start).l, acq.l[0], atol=1e-12)  # the same pose
    res = calibrate(robot, log, start_pose=start)
    assert res.answered, res.message
    phi, theta, chi = res.p0[3:]
    assert -np.pi < phi <= np.pi and -np.pi / 2 <= theta <= np.pi / 2 and -np.pi < chi <= np.pi
    assert np.abs(res.p0 - acq.p0).max() < 1e-8


# ------------------------------------------------------------------ progress on stderr

@pytest.mark.parametrize("method", ["schur", "scipy"])
def test_progress_of_the_guess_and_the_solver_on_stderr_only_when_asked(robot, capsys, method):
    _, log, _ = paper_case(robot, 12)
    quiet = calibrate(robot, log, guess_T0=T0_PERT, method=method)
    out, err = capsys.readouterr()
    assert (out, err) == ("", "")  # the library is quiet by default
    loud = calibrate(robot, log, guess_T0=T0_PERT, method=method, progress=True)
    out, err = capsys.readouterr()
    assert out == ""
    assert "guess set-point" in err and "12/12" in err  # the continuation over the set-points
    assert "Eq. (21)" in err and "cost" in err  # the solver's iterations
    np.testing.assert_array_equal(loud.p0, quiet.p0)  # progress changes nothing else
    guess = initial_guess(robot, log, progress=True)
    assert "guess set-point" in capsys.readouterr().err and guess.poses.shape == (13, 6)


def test_cli_calibrate_progress_option(tmp_path, capsys, robot):
    _, log, _ = paper_case(robot, 12)
    path = tmp_path / "log.csv"
    cdprlib.write_log(log, path)
    argv = ["calibrate", "--robot", str(ROBOT), "--log", str(path), "--json"]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert "guess set-point" not in err  # stderr is not a terminal here
    assert cli.main(argv + ["--progress"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["success"] and "guess set-point" in err and "Eq. (21)" in err


def test_cli_simulate_progress_option(tmp_path, capsys):
    argv = ["simulate", "--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80", "--lambda", "12",
            "--out", str(tmp_path / "log.csv")]
    assert cli.main(argv) == 0 and "set-points" not in capsys.readouterr().err
    assert cli.main(argv + ["--progress"]) == 0 and "continuation over the set-points" in capsys.readouterr().err


# --------------------------------------------------------------------- the Schur step

def _dense_arrow(A, B):
    """The dense Jacobian [A_k | 0 .. B_k .. 0] of Eq. (22) from its blocks (lam, m, ns), (lam, m, 6)."""
    lam, m, ns = A.shape
    J = np.zeros((lam * m, ns + 6 * lam))
    for k in range(lam):
        J[k * m:(k + 1) * m, :ns] = A[k]
        J[k * m:(k + 1) * m, ns + 6 * k:ns + 6 * (k + 1)] = B[k]
    return J


@pytest.mark.parametrize("jacobian", ["analytic", "fd-sparse", "fd"])
def test_the_solve_uses_the_shared_block_of_its_last_point(robot, jacobian):
    """The normal equations are formed once for a constant shared block (the analytic -I) only:
    finite differences estimate A anew at every point, and the solve keeps the last one."""
    from cdprlib.calibration.solver import solve_schur

    acq, log, guess = paper_case(robot, 18)
    problem = CalibrationProblem(robot, log)
    rec = solve_schur(problem, problem.x_from_guess(guess), jacobian=jacobian)
    assert rec.success, rec.message
    s, P = problem.split_x(rec.x)
    r, state = problem.residual_state(s, P)
    A, B = STRATEGIES[jacobian](problem, EvaluatedPoint(s, P, r, state))
    np.testing.assert_array_equal(rec.blocks[0], A)
    np.testing.assert_array_equal(rec.blocks[1], B)
    if jacobian == "analytic":
        assert rec.blocks[0] is problem.A


@given(st.integers(0, 2**32 - 1), st.integers(0, 6), st.integers(1, 5), st.floats(1e-10, 1e2))
@settings(max_examples=40, deadline=None)
def test_schur_step_solves_the_damped_normal_equations(seed, ns, lam, mu):
    """normal_equations + schur_step = the dense solve of (J^T J + mu D) dX = -J^T G, D =
    diag(J^T J), for one point and for a batch (each point its own mu)."""
    from cdprlib.calibration.schur import normal_equations, schur_step

    rng = np.random.default_rng(seed)
    m = 9
    A, B, r = rng.normal(size=(3, lam, m, ns)), rng.normal(size=(3, lam, m, 6)), rng.normal(size=(3, lam, m))
    mus = mu * np.array([1.0, 0.1, 10.0])
    ds, dp = [], []
    for b in range(3):
        J = _dense_arrow(A[b], B[b])
        JtJ = J.T @ J
        damped = JtJ + mus[b] * np.diag(np.diag(JtJ))
        dense = np.linalg.solve(damped, -J.T @ r[b].ravel())
        U, Wt, V, gs, gp = normal_equations(A[b], B[b], r[b])
        d_s, d_p = schur_step(U, Wt, V, gs, gp, mus[b], np.diag(U), np.einsum("kii->ki", V))
        # both solves are backward stable: they agree to about eps times the condition number
        # (a tiny mu on a rank-deficient J, e.g. fewer rows than unknowns, makes it 1e10)
        scale = np.abs(dense).max() * max(1e-8, 1e-13 * np.linalg.cond(damped))
        np.testing.assert_allclose(np.concatenate([d_s, d_p.ravel()]), dense, atol=scale)
        ds.append(d_s)
        dp.append(d_p)
    U, Wt, V, gs, gp = normal_equations(A, B, r)  # batched over the three points
    d_s, d_p = schur_step(U, Wt, V, gs, gp, mus, np.einsum("bii->bi", U), np.einsum("bkii->bki", V))
    np.testing.assert_allclose(d_s, np.stack(ds), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d_p, np.stack(dp), rtol=1e-12, atol=1e-14)


def test_schur_step_is_nan_where_the_damped_system_is_singular():
    from cdprlib.calibration.schur import normal_equations, schur_step

    rng = np.random.default_rng(0)
    A, B, r = rng.normal(size=(2, 3, 9, 2)), rng.normal(size=(2, 3, 9, 6)), rng.normal(size=(2, 3, 9))
    B[1, 1] = 0.0  # point 1: a pose that no residual sees, and no damping can fix a zero diagonal
    U, Wt, V, gs, gp = normal_equations(A, B, r)
    Dp = np.einsum("bkii->bki", V)
    Dp[1] = 0.0
    d_s, d_p = schur_step(U, Wt, V, gs, gp, np.array([1e-3, 0.0]), np.einsum("bii->bi", U), Dp)
    assert np.isfinite(d_s[0]).all() and np.isfinite(d_p[0]).all()
    assert np.isnan(d_s[1]).all() and np.isnan(d_p[1]).all()

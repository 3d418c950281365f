"""The pulleys' torques (cdprlib.pulley_torque, the swivel-torque and swivel-friction groups), the priors
(cdprlib.calibration.prior: the MAP) and the model spread (cdprlib.calibration.model_spread).

Each is checked against an independent computation: the torque balance by substitution, the MAP
against scipy's least_squares on the residual with the prior's rows appended, the MAP's
covariance against the dense inverse of the augmented normal matrix, the groups on perfect
simulated data against the truth, and the rigid-motion description against a constructed swing.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from cdprlib import load_robot
from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import CalibrationProblem, calibrate
from cdprlib.calibration.evidence import IdentifiabilityError
from cdprlib.calibration.evidence.covariance import shared_covariance
from cdprlib.calibration.model_spread import describe_motion, model_spread
from cdprlib.calibration.prior import make_prior, prior_scales
from cdprlib.noise import DEFAULT_NOISE, MeasurementModel, row_weights
from cdprlib.pulley_torque import misalignment, swivel_motion
from cdprlib.rotation import rotation_matrix, angles_from_rotation
from conftest import PAPER_ROBOT, ROOT, T0, TM

EXAMPLE = ROOT / "data" / "robots" / "example_4cables.toml"
TORQUES = np.array([0.03, -0.02, 0.01, 0.04, -0.03, 0.02])
FRICTION = np.array([0.004, 0.002, 0.006])


@pytest.fixture(scope="module")
def paper():
    return load_robot(PAPER_ROBOT)


@pytest.fixture(scope="module")
def torque_acq(paper):
    """A SIMULATED paper-robot acquisition (lam = 60, perfect encoders) whose pulleys carry bracket
    torques and hinge friction."""
    return simulate_acquisition(paper, T0, TM, 60, swivel_torque=TORQUES, swivel_friction=FRICTION)


@settings(max_examples=50, deadline=None)
@given(sigma=st.floats(-3.1, 3.1), kappa=st.floats(0.2, 5.0), a=st.floats(-0.1, 0.1), b=st.floats(-0.1, 0.1),
       c=st.floats(-0.05, 0.05))
def test_the_misalignment_balances_the_torques(sigma, kappa, a, b, c):
    """delta of the closed form solves -kappa sin(delta) + a cos(sigma + delta) + b sin(sigma + delta) + c = 0."""
    d = misalignment(np.array(sigma), np.array(kappa), a, b, c)
    assert abs(-kappa * np.sin(d) + a * np.cos(sigma + d) + b * np.sin(sigma + d) + c) < 1e-12
    assert abs(d) < math.pi / 2  # the stable branch: the pulley turned by less than a quarter turn


def test_swivel_motion_signs_and_deadband():
    ds = np.array([[0.0, 0.0], [0.01, 1e-5], [0.005, 1e-5], [0.005, -0.2]])
    np.testing.assert_array_equal(swivel_motion(ds), [[0, 0], [1, 0], [-1, 0], [0, -1]])


def test_the_simulator_turns_the_pulleys_by_their_torques(paper, torque_acq):
    free = simulate_acquisition(paper, T0, TM, 60)
    np.testing.assert_allclose(torque_acq.poses, free.poses, atol=1e-12)  # the platform does not see them
    np.testing.assert_allclose(torque_acq.l, free.l, atol=1e-12)
    moved = np.degrees(np.abs(torque_acq.sigma - free.sigma))
    assert 0.3 < moved.max() < 5.0  # tens of mN m turn a pulley by degrees, not radians
    truth = torque_acq.truth()
    assert truth["swivel_torque"] == TORQUES.tolist() and truth["swivel_friction"] == FRICTION.tolist()


def test_the_torque_group_recovers_torques_and_p0_from_perfect_data(paper):
    """Without a prior the MAP is the least-squares solution: on perfect data it is the truth."""
    acq = simulate_acquisition(paper, T0, TM, 60, swivel_torque=TORQUES)
    log = acq.to_log()
    plain = calibrate(paper, log)
    assert "inconsistent" in plain.checks_failed and np.abs(plain.p0[:3] - acq.p0[:3]).max() > 5e-3
    res = calibrate(paper, log, estimate=("swivel-torque",), prior={"swivel-torque": None})
    assert res.success, res.message
    np.testing.assert_allclose(res.p0, acq.p0, atol=1e-8)
    np.testing.assert_allclose(res.parameters["swivel-torque"], TORQUES, atol=1e-8)
    assert res.evidence.prior is None


def test_torque_and_friction_together_on_perfect_data(torque_acq, paper):
    """With hinge friction the simulator holds a pulley that the net torque cannot move; the model
    takes the frictionless balance there (an error of at most f / kappa): p0 comes within a
    millimetre (0.57 mm measured), from 23 mm without the groups, and the frictions within a few mN m."""
    log = torque_acq.to_log()
    held = int((np.diff(torque_acq.dsigma, axis=0) == 0).sum())
    assert held > 0  # the acquisition does hold some pulleys
    res = calibrate(paper, log, estimate=("swivel-torque", "swivel-friction"),
                    prior={"swivel-torque": None, "swivel-friction": None})
    assert res.answered, res.message
    assert np.abs(res.p0[:3] - torque_acq.p0[:3]).max() < 1e-3
    np.testing.assert_allclose(res.parameters["swivel-friction"], FRICTION, atol=3e-3)


def test_the_group_recovers_a_four_cable_robot():
    robot = load_robot(EXAMPLE)
    T0_, Tm_ = np.full(4, 30.0), np.full(4, 45.0)
    tq = np.array([0.02, -0.01, 0.0, 0.015, -0.02, 0.01, 0.01, 0.0])
    try:
        acq = simulate_acquisition(robot, T0_, Tm_, 32, swivel_torque=tq)
    except ValueError as exc:  # the example's own tensions are in its robot file's notes
        pytest.skip(f"no acquisition at these tensions: {exc}")
    res = calibrate(robot, acq.to_log(), estimate=("swivel-torque",), prior={"swivel-torque": None})
    assert res.success, res.message
    np.testing.assert_allclose(res.p0, acq.p0, atol=1e-8)
    np.testing.assert_allclose(res.parameters["swivel-torque"], tq, atol=1e-8)


def test_the_map_equals_least_squares_with_the_prior_rows_appended(torque_acq, paper):
    """The Schur solver's MAP against scipy's least_squares on [G(X); (s - mean) / std] from the same start."""
    noisy = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    acq = simulate_acquisition(paper, T0, TM, 24, swivel_torque=TORQUES, model=noisy, seed=3)
    log = acq.to_log()
    res = calibrate(paper, log, estimate=("swivel-torque",), noise=noisy)
    assert res.answered, res.message
    problem = CalibrationProblem(paper, log, estimate=("swivel-torque",))
    problem = problem.with_weights(row_weights(problem.row_slices, problem.m, noisy))
    prior = make_prior(problem.layout)
    problem = problem.with_prior(prior)

    def fun(x):
        return np.concatenate([problem.residual(x), prior.rows(x[:problem.ns])[prior.information > 0]])

    ref = scipy.optimize.least_squares(fun, res.x + 1e-6, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(res.x, ref.x, atol=1e-8)
    np.testing.assert_allclose(res.cost, ref.cost, rtol=1e-8)


def test_the_map_covariance_is_the_inverse_of_the_augmented_information(torque_acq, paper):
    log = torque_acq.to_log()
    problem = CalibrationProblem(paper, log, estimate=("swivel-torque",))
    problem = problem.with_weights(row_weights(problem.row_slices, problem.m, DEFAULT_NOISE))
    prior = make_prior(problem.layout)
    s = problem.layout.pack_shared(torque_acq.sigma0, torque_acq.l0, swivel_torque=TORQUES)
    A, B = problem.blocks(problem.join_x(s, torque_acq.poses[1:]))
    cov, S = shared_covariance(A, B, 1.0, prior_information=prior.information)
    J = problem.assemble(A, B).toarray()
    Jp = np.zeros((problem.ns, J.shape[1]))
    Jp[:, :problem.ns] = np.diag(prior.weight)
    H = np.vstack([J, Jp])
    dense = np.linalg.inv(H.T @ H)[:problem.ns, :problem.ns]
    np.testing.assert_allclose(cov, dense, rtol=1e-7, atol=1e-12 * np.abs(dense).max())


def test_the_prior_decides_what_the_data_do_not(paper):
    """At lam = 6 torques and friction together are more than the log can tell (some pulleys held
    by their hinges leave rows out): without a prior the pre-check refuses, naming the
    undetermined groups; with the default prior there is an answer, and the evidence says the
    data alone do not identify it."""
    acq = simulate_acquisition(paper, T0, TM, 6, swivel_torque=TORQUES)
    est = ("swivel-torque", "swivel-friction")
    with pytest.raises(IdentifiabilityError, match="not identifiable"):
        calibrate(paper, acq.to_log(), estimate=est, prior={"swivel-torque": None, "swivel-friction": None})
    res = calibrate(paper, acq.to_log(), estimate=est)
    assert res.answered, res.message
    assert res.evidence.prior["identifiable_without_prior"] is False
    assert "identifiable only with the prior" in res.message


def test_the_evidence_reports_the_prior(torque_acq, paper):
    noisy = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)
    acq = simulate_acquisition(paper, T0, TM, 60, swivel_torque=TORQUES, model=noisy, seed=5)
    res = calibrate(paper, acq.to_log(), estimate=("swivel-torque",), noise=noisy)
    assert res.answered, res.message
    doc = res.evidence.prior
    assert doc["scales"] == {"swivel-torque": 0.03} and doc["identifiable_without_prior"]
    ratio = np.array(doc["variance_ratio"]["swivel-torque"])
    assert ((ratio > 0) & (ratio < 1)).all()  # the data narrow every torque, the prior bounds it
    out = json.loads(json.dumps(res.to_json()))
    assert out["prior"]["scales"] == {"swivel-torque": 0.03}
    assert np.abs(res.p0[:3] - acq.p0[:3]).max() < 4 * np.max(res.p0_std[:3])


def test_a_group_pushed_against_its_prior_is_flagged(torque_acq, paper):
    res = calibrate(paper, torque_acq.to_log(), estimate=("swivel-torque",), prior={"swivel-torque": 0.002})
    assert res.answered and "against_prior" in res.checks_failed and not res.success
    assert "pushed against its prior" in res.message


def test_prior_arguments_are_checked():
    assert prior_scales(("swivel-torque",)) == {"swivel-torque": 0.03}
    assert prior_scales(("winch-scale",)) == {}
    assert prior_scales(("swivel-torque",), {"swivel-torque": None}) == {}
    with pytest.raises(ValueError, match="not estimated"):
        prior_scales(("winch-scale",), {"swivel-torque": 0.03})
    with pytest.raises(ValueError, match="unknown parameter group"):
        prior_scales(("winch-scale",), {"pulley-radius": 0.03})
    for bad in (0.0, -1.0, math.inf, math.nan, True, "0.03"):
        with pytest.raises(ValueError, match="prior std"):
            prior_scales(("swivel-torque",), {"swivel-torque": bad})


def test_the_scipy_path_refuses_a_prior(torque_acq, paper):
    with pytest.raises(ValueError, match="does not take a prior"):
        calibrate(paper, torque_acq.to_log(), estimate=("swivel-torque",), method="scipy")


@settings(max_examples=30, deadline=None)
@given(angle=st.floats(0.01, 1.0), ax=st.floats(-1, 1), ay=st.floats(-1, 1), h=st.floats(0.2, 2.0),
       seed=st.integers(0, 10_000))
def test_describe_motion_finds_a_constructed_swing(paper, angle, ax, ay, h, seed):
    """A swing by ``angle`` about a horizontal axis through the point h above P is named as such."""
    axis = np.array([ax, ay, 0.0])
    if np.linalg.norm(axis) < 0.1:
        axis = np.array([1.0, 0.0, 0.0])
    axis /= np.linalg.norm(axis)
    rng = np.random.default_rng(seed)
    p_from = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.3, 0.3, 3)])
    up = -np.asarray(paper.gravity_vector, float) / np.linalg.norm(paper.gravity_vector)
    c = p_from[:3] + h * up
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    Rs = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    p_to = np.concatenate([c + Rs @ (p_from[:3] - c), angles_from_rotation(Rs @ rotation_matrix(p_from[3:]))])
    out = describe_motion(paper, p_from, p_to)
    assert out["angle_deg"] == pytest.approx(math.degrees(angle), abs=1e-7)
    assert abs(abs(np.dot(out["axis"], axis)) - 1) < 1e-9
    # the point on the axis nearest P: the constructed one less its component along the axis
    expect = c - ((c - p_from[:3]) @ axis) * axis
    np.testing.assert_allclose(out["point"], expect, atol=1e-7)


def test_model_spread_of_an_exact_model_is_negligible(paper):
    acq = simulate_acquisition(paper, T0, TM, 24)
    res = calibrate(paper, acq.to_log())
    ms = model_spread(paper, acq.to_log(), res)
    assert not ms.dominates and np.abs(ms.envelope).max() < 1e-7
    assert {a.name.split(" (")[0] for a in ms.alternatives} >= {"weights unweighted", "weights scaled",
                                                                   "swivel-torque", "winch-scale"}


def test_model_spread_of_a_missing_torque_dominates(paper, torque_acq):
    """A model that misses the pulleys' torques: the refits that add them move p0 by millimetres,
    far above the answer's own spread (4 mm), and the uncertainty that includes them covers the error
    (23 mm) within two of its standard deviations, where the statistical one alone is 6 of them away."""
    log = torque_acq.to_log()
    res = calibrate(paper, log, noise=MeasurementModel(dl_std=1e-5, dsigma_std=1e-4))
    ms = model_spread(paper, log, res)
    assert ms.dominates and ms.motion is not None
    err = np.abs(res.p0 - torque_acq.p0)
    assert (err[:3] <= 2 * ms.total_std[:3]).all()
    assert (err[:3] > 4 * ms.p0_std[:3]).any()


def test_cli_prior_and_model_spread(tmp_path, paper):
    from cdprlib.io.logs import write_log

    log = tmp_path / "log.csv"
    write_log(simulate_acquisition(paper, T0, TM, 60, swivel_torque=TORQUES).to_log(), log)
    base = [sys.executable, "-m", "cdprlib", "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(log), "--json"]
    out = subprocess.run(base + ["--estimate", "swivel-torque", "--prior", "swivel-torque=none"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    np.testing.assert_allclose(doc["parameters"]["swivel-torque"], TORQUES, atol=1e-8)
    assert doc["prior"] is None and doc["model_spread"] is None
    out = subprocess.run(base + ["--model-spread"], capture_output=True, text=True)
    assert out.returncode == 3, out.stderr
    doc = json.loads(out.stdout)
    assert "model_uncertainty" in doc["checks_failed"] and len(doc["p0_std_total"]) == 6
    assert "swing" in doc["model_spread"]["motion"]["text"] or "translation" in doc["model_spread"]["motion"]["text"]
    for bad in (["--prior", "swivel-torque"], ["--prior", "swivel-torque=abc"],
                ["--estimate", "swivel-torque", "--prior", "winch-scale=0.1"]):
        out = subprocess.run(base + bad, capture_output=True, text=True)
        assert out.returncode == 2 and "Traceback" not in out.stderr, (bad, out.stderr)

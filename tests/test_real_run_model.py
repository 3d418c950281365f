"""What the real 2019 GRAB run says about the model, as regression tests (the book's real-robot chapter
computes and shows the same): the pulleys' torque and friction groups with their default priors
explain most of the run's residual and most of the dependence on the weighting, with plausible
torques; without a prior the torques run off; the model spread's total uncertainty covers every
plausible extension; the run's noise floor is reported.

Measured (the chapter's table): the scaled cost 49.8 -> 6.50 (-87 %), the change of p0 between the
default-noise and the scaled weighting 202 mm -> 29 mm (0.15), torques at most 0.055 N m in the
scaled fit; the bounds below leave a margin.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdprlib import load_robot, read_log
from cdprlib.calibration import CalibrationProblem, calibrate
from cdprlib.calibration.blocks import GROUPS
from cdprlib.calibration.evidence import noise_floor
from cdprlib.calibration.guess import CalibrationGuess
from cdprlib.calibration.layout import make_layout
from cdprlib.calibration.model_spread import MODEL_PRIORS, model_spread, scaled_weights
from cdprlib.noise import DEFAULT_NOISE, row_weights
from conftest import ROOT

REAL = ROOT / "data" / "real" / "grab33_2019"
BOTH = ("swivel-torque", "swivel-friction")


@pytest.fixture(scope="module")
def run():
    robot = load_robot(REAL / "grab33.toml")
    log = read_log(REAL / "grab33_log.csv", robot)
    base = calibrate(robot, log, guess="search")
    warm = CalibrationGuess(T=log.T, poses=np.vstack([base.p0, base.poses]), sigma0=base.sigma0, l0=base.l0,
                            margin=np.full(log.lam + 1, np.nan), source="pose")
    return robot, log, base, warm


def _weights(robot, log, est, which):
    lay = make_layout(robot.n, log.lam, ("swivel", "length"), est)
    return row_weights(lay.row_slices, lay.m, DEFAULT_NOISE) if which == "default" else scaled_weights(robot, lay)


def _fit(run, est, which, prior="defaults"):
    robot, log, _, warm = run
    return calibrate(robot, log, guess=warm, estimate=est, weights=_weights(robot, log, est, which),
                     prior=None if prior == "defaults" else prior)


def _scaled_cost(run, res, est):
    robot, log, _, _ = run
    prob = CalibrationProblem(robot, log, estimate=est).with_weights(_weights(robot, log, est, "scaled"))
    r = prob.residual(res.x)
    return 0.5 * float(r @ r)


def test_the_pulleys_torques_explain_the_run(run):
    none_d, none_s = _fit(run, (), "default"), _fit(run, (), "scaled")
    both_d, both_s = _fit(run, BOTH, "default"), _fit(run, BOTH, "scaled")
    assert all(r.answered for r in (none_d, none_s, both_d, both_s))
    assert _scaled_cost(run, both_s, BOTH) <= 0.2 * _scaled_cost(run, none_s, ())  # at least 80 % less
    change_none = np.linalg.norm(none_d.p0[:3] - none_s.p0[:3])
    change_both = np.linalg.norm(both_d.p0[:3] - both_s.p0[:3])
    assert change_none > 0.15 and change_both <= 0.25 * change_none  # 202 mm -> 29 mm measured
    assert np.abs(both_d.p0[3:] - both_s.p0[3:]).max() <= 0.25 * np.abs(none_d.p0[3:] - none_s.p0[3:]).max()
    torque = GROUPS["swivel-torque"].deviation(both_s.parameters["swivel-torque"])
    assert torque.max() < 0.1  # N m: a bracket's weight, not something else
    assert np.abs(both_s.parameters["swivel-friction"]).max() < 0.01
    assert both_s.evidence.prior["identifiable_without_prior"]


def test_without_a_prior_the_torques_run_off(run):
    free = _fit(run, ("swivel-torque",), "default", prior={"swivel-torque": None})
    assert free.answered and "implausible_parameter" in free.checks_failed
    assert GROUPS["swivel-torque"].deviation(free.parameters["swivel-torque"]).max() > 0.2


def test_the_model_spread_covers_every_plausible_extension(run):
    robot, log, base, _ = run
    ms = model_spread(robot, log, base)
    assert ms.dominates  # the model, not the noise, limits this calibration
    counted = [a for a in ms.alternatives if a.answered and "implausible_parameter" not in a.checks_failed]
    assert len(counted) >= 4
    for a in counted:
        assert (np.abs(a.change) <= ms.total_std + 1e-12).all(), a.name
    # the scaled weighting's change is the pendulum mode: a swing about an axis above P
    assert ms.motion is not None and ms.motion["angle_deg"] > 3 and ms.motion["height_m"] > 0.5
    assert set(MODEL_PRIORS) == set(GROUPS)


def test_the_run_reports_its_noise_floor(run):
    _, log, _, _ = run
    floor = noise_floor(log)
    assert floor is not None and floor.n_groups >= 3
    assert 1e-4 < floor.length_std < 1e-3  # m: a third of a millimetre, not the encoder's 6e-8 m
    assert floor.swivel_std < 1e-4  # rad: the swivel angles repeat to a fraction of a count

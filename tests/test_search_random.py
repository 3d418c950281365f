"""The tension-free search on random robots of every layout (experiments/_random_robots.py: the
strategy that experiments/search_random_robots.py samples, one implementation)."""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from cdprlib.calibration import calibrate
from cdprlib.rotation import rotation_matrix

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

from _random_robots import REDRAW_REASONS, RobotSpec, build_case, lambdas, robot_specs  # noqa: E402


def _search(case):
    log = dataclasses.replace(case.acquisition.to_log(), tension_unit="permille")  # no tension can be read
    return calibrate(case.robot, log, guess="search")


def _recovered(case, res) -> None:
    assert res.success and res.checks_failed == [], res.message
    assert not res.search.ambiguous
    assert np.abs(res.p0 - case.acquisition.p0).max() < 1e-8


@settings(max_examples=4, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(spec=robot_specs())
def test_the_search_recovers_the_truth_of_random_robots(spec):
    case = build_case(spec)
    _recovered(case, _search(case))


@settings(max_examples=6, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(spec=robot_specs())
def test_random_robots_are_usable(spec):
    """What the strategy promises: lam a multiple of 2n within 2n..60, positive tensions, a
    platform hanging fairly level below and within the pulleys, every cable clear of its
    swivel axis; the same case for the same spec; the redraws named."""
    n = spec.n
    assert 2 <= n <= 5 and spec.lam in lambdas(n) and spec.lam % (2 * n) == 0 and 2 * n <= spec.lam <= 60
    case = build_case(spec)
    robot, acq = case.robot, case.acquisition
    assert robot.n == n and acq.lam == spec.lam and set(case.redraws) <= set(REDRAW_REASONS)
    assert (case.T0 > 0).all() and (case.Tm > case.T0).all()
    assert rotation_matrix(acq.p0[3:])[2, 2] >= math.cos(math.radians(45.0))
    assert (acq.poses[:, 2] < robot.d[:, 2].min() - 0.2).all()
    assert ((acq.l >= 0.3) & (acq.l <= 10.0)).all()
    again = build_case(spec)
    assert again.draw == case.draw and np.array_equal(again.acquisition.poses, acq.poses)


# Robots the search of 32 or 128 starts (the version before the rounds) missed: a 4-cable robot
# at lam = 16 on which no start converged, and a 5-cable one with its pulleys on a regular
# pentagon at lam = 20, where it took a minimum 0.19 m from the truth at which a cable pushes.
HARD = [RobotSpec(n=4, layout="polygon", axes="tilted", attachment="below", lam=16, seed=1227507580),
        RobotSpec(n=5, layout="polygon", axes="horizontal", attachment="above", lam=20, seed=67)]


@pytest.mark.parametrize("spec", HARD, ids=lambda s: f"{s.n}-{s.layout}-{s.axes}-{s.attachment}-lam{s.lam}")
def test_the_search_recovers_robots_it_used_to_miss(spec):
    case = build_case(spec)
    _recovered(case, _search(case))

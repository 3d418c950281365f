"""Tests of cdprlib.symbolic.torque: the derivation of the pulley's torque balance holds, it can
tell a wrong formula, and cdprlib.pulley_torque matches the lambdified derivation on random robots
and poses (hypothesis)."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from strategies import make_random_robot, random_poses, well_conditioned

from cdprlib import pulley_torque as PT
from cdprlib.kinematics import inverse_kinematics
from cdprlib.robot import Robot
from cdprlib.statics import default_split
from cdprlib.symbolic import model, numeric, points
from cdprlib.symbolic import torque as TQ

STIFFNESS_TOL = numeric.STIFFNESS_TOL
MISALIGNMENT_TOL = numeric.MISALIGNMENT_TOL
#: The numeric stiffness as written (the tests that replace it wrap this one).
good_stiffness = PT.stiffness


def _robot_from_point(pt):
    return Robot(name=f"exact-point-{pt.n}", **points.robot_arrays(pt))


# ------------------------------------------------------------------ the derivation's statements

def test_every_symbolic_statement_holds():
    statements = TQ.symbolic_statements()
    assert {s.name for s in statements} >= {"frame invariance", "|A - B'|", "M(delta)", "M(0)", "kappa",
                                            "delta = atan2(N, D)", "stability", "d delta (implicit)",
                                            "d delta (pulley_torque's formulas)"}
    for s in statements:
        assert s.ok, f"{s.name}: {s.detail}"
        assert s.method == TQ.SYMBOLIC


def _moment_function():
    c = model.cable_model(1)
    mm = TQ.moment_model()
    args = [c.sigma, c.psi, TQ.DELTA, c.r, TQ.RHO_NORM, TQ.TENSION] + list(c.d)
    return (sp.lambdify(args, mm.moment, "numpy"), sp.lambdify(args, mm.stiffness, "numpy"),
            sp.lambdify(args, sp.sqrt(mm.chord_sq), "numpy"))


def test_the_moment_is_restoring_and_its_slope_is_kappa_numerically():
    """The symbolic moment in numbers: M(delta) = -kappa sin(delta) ||rho|| / |A - B'|, and a central
    difference of M at delta = 0 gives -kappa (a check of the symbolic statements by other means)."""
    moment, kappa, chord = _moment_function()
    rng = np.random.default_rng(3)
    tried = 0
    while tried < 20:
        sigma, psi = rng.uniform(-np.pi, np.pi), rng.uniform(-1.0, 2.5)
        r, rho, T = rng.uniform(0.01, 0.05), rng.uniform(0.3, 2.0), rng.uniform(1.0, 100.0)
        if r * (1 + np.cos(psi)) + rho * np.sin(psi) <= 0:  # s <= 0: A beyond the swivel axis, not a cable
            continue
        tried += 1
        d = rng.uniform(-2, 2, 3)
        delta = rng.uniform(-0.3, 0.3)
        k = kappa(sigma, psi, 0.0, r, rho, T, *d)
        assert k > 0
        assert np.isclose(chord(sigma, psi, 0.0, r, rho, T, *d), rho, rtol=1e-14)
        expected = -k * np.sin(delta) * rho / chord(sigma, psi, delta, r, rho, T, *d)
        assert np.isclose(moment(sigma, psi, delta, r, rho, T, *d), expected, rtol=1e-12)
        assert moment(sigma, psi, 0.0, r, rho, T, *d) == pytest.approx(0.0, abs=1e-12 * k)
        h = 1e-6
        slope = (moment(sigma, psi, h, r, rho, T, *d) - moment(sigma, psi, -h, r, rho, T, *d)) / (2 * h)
        assert slope == pytest.approx(-k, rel=1e-7)


@pytest.mark.parametrize("wrong", ["2", "1 - cos psi", "no s"])
def test_a_wrong_stiffness_is_told_apart_from_the_derived_slope(wrong):
    c = model.cable_model(1)
    mm = TQ.moment_model()
    factor = {"2": 2, "1 - cos psi": 1 - sp.cos(c.psi), "no s": (1 + sp.cos(c.psi)) / mm.s}[wrong]
    kappa_wrong = TQ.TENSION * c.r * factor * mm.s / TQ.RHO_NORM
    dM0 = sp.diff(mm.moment, TQ.DELTA).subs(TQ.DELTA, 0)
    # at a numeric point, the derived slope is -kappa and not -kappa_wrong
    vals = {c.sigma: 0.3, c.psi: 1.1, c.r: 0.02, TQ.RHO_NORM: 1.3, TQ.TENSION: 40.0,
            **dict(zip(c.d, [0.1, -0.2, 1.5]))}
    assert float(dM0.subs(vals)) == pytest.approx(-float(mm.stiffness.subs(vals)), rel=1e-12)
    assert float(dM0.subs(vals)) != pytest.approx(-float(kappa_wrong.subs(vals)), rel=1e-3)


def test_a_wrong_partial_formula_fails_its_statement(monkeypatch):
    good = TQ.partial_formulas

    def wrong(sigma, kappa, a, b):
        out = good(sigma, kappa, a, b)
        out["kappa"] = -out["kappa"]
        return out

    monkeypatch.setattr(TQ, "partial_formulas", wrong)
    by_name = {s.name: s for s in TQ.symbolic_statements()}
    assert not by_name["d delta (pulley_torque's formulas)"].ok
    assert by_name["d delta (implicit)"].ok


def test_the_root_is_stable_for_any_stiffness():
    """delta = atan2(N, D) is the stable root even when kappa < sqrt(a^2 + b^2) (D may be < 0)."""
    rng = np.random.default_rng(5)
    sigma, kappa = rng.uniform(-np.pi, np.pi, 1000), rng.uniform(0.0, 0.5, 1000)
    a, b = rng.uniform(-1, 1, 1000), rng.uniform(-1, 1, 1000)
    delta = PT.misalignment(sigma, kappa, a, b)
    slope = -kappa * np.cos(delta) - a * np.sin(sigma + delta) + b * np.cos(sigma + delta)
    assert (slope < 0).all()
    D = kappa + a * np.sin(sigma) - b * np.cos(sigma)
    assert (D < 0).any()  # the sample covers the case the docstring's D > 0 leaves out


@pytest.mark.parametrize("n", [1, 3])
def test_the_closed_form_kappa_at_exact_points(n):
    pts = [points.random_exact_point(random.Random(40 + n + k), n) for k in range(2)]
    s = TQ.exact_stiffness_statement(pts, seed=1)
    assert s.ok, s.detail
    assert f"at {2 * n} cables of 2 points" in s.detail


# ------------------------------------------------------------------ numeric module vs the derivation

def _assert_small(errs, tol, context):
    bad = {k: float(np.max(v)) for k, v in errs.items() if not np.all(v < tol)}
    assert not bad, f"{context}: relative errors above {tol}: {bad}"


def _check_stiffness(robot, poses, rng, context):
    """The numeric stiffness and its gradient against the derivation at the well-conditioned ones
    of ``poses``, with random tensions."""
    kin = inverse_kinematics(robot, poses, check=False)
    good = poses[well_conditioned(kin)]
    assume(len(good) > 0)
    kin = inverse_kinematics(robot, good)
    T = rng.uniform(0.5, 300.0, (len(good), robot.n))
    _assert_small(numeric.compare_stiffness(robot, kin, T), STIFFNESS_TOL, context)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5))
def test_stiffness_matches_the_derivation_on_hanging_robots(seed, n):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = random_poses(rng, 8)
    _check_stiffness(robot, poses, rng, f"seed {seed}, n {n}")


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 2, 3, 4, 5]))
def test_stiffness_matches_the_derivation_at_exact_points(seed, n):
    """Arbitrary pulley frames and poses all around the pulleys (the exact-point generator)."""
    pt = points.random_exact_point(random.Random(seed), n)
    robot = _robot_from_point(pt)
    rng = np.random.default_rng(seed)
    poses = np.array(pt.floats["pose"]) + np.vstack([np.zeros(6), 0.01 * rng.standard_normal((3, 6))])
    _check_stiffness(robot, poses, rng, f"seed {seed}, n {n}")


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.01, 0.1, 1.0, 10.0]))
def test_misalignment_matches_the_derivation(seed, scale):
    rng = np.random.default_rng(seed)
    m = 500
    sigma = rng.uniform(-np.pi, np.pi, m)
    kappa = scale * rng.uniform(0.05, 20.0, m)
    a, b = rng.uniform(-1, 1, m), rng.uniform(-1, 1, m)
    _assert_small(numeric.compare_misalignment(sigma, kappa, a, b), MISALIGNMENT_TOL, f"seed {seed}")


def test_the_comparison_reports_a_wrong_stiffness(monkeypatch):
    rng = np.random.default_rng(2)
    robot = make_random_robot(rng, 3)
    kin = inverse_kinematics(robot, np.array([[0.0, 0.0, 0.3, 0.1, -0.1, 0.2]]))
    T = np.full((1, 3), 50.0)
    _assert_small(numeric.compare_stiffness(robot, kin, T), STIFFNESS_TOL, "as written")
    good = PT.stiffness_gradient

    def wrong_gradient(robot_, kin_, T_):
        dT, g = good(robot_, kin_, T_)
        return dT, g - 0.5 * (T_ * robot_.radius * np.sin(kin_.psi) * kin_.s / kin_.rho_norm ** 2)[..., None] * kin_.n

    monkeypatch.setattr(PT, "stiffness_gradient", wrong_gradient)  # the psi term halved
    monkeypatch.setattr(PT, "stiffness", lambda robot_, kin_, T_: T_ * robot_.radius * 2.0 * kin_.s / kin_.rho_norm)
    errs = numeric.compare_stiffness(robot, kin, T)
    assert errs["stiffness"].max() > 1e-3 and errs["stiffness_gradient"].max() > 1e-3


def test_the_comparison_reports_wrong_partials(monkeypatch):
    good = PT.misalignment_partials

    def wrong(sigma, kappa, a, b):
        out = dict(good(sigma, kappa, a, b))
        out["sigma"] = out["sigma"] + 1e-6
        return out

    monkeypatch.setattr(PT, "misalignment_partials", wrong)
    errs = numeric.compare_misalignment(0.3, 2.0, 0.1, -0.05)
    assert errs["misalignment_partials"] > MISALIGNMENT_TOL


def test_reference_includes_the_stiffness_at_the_derived_tensions():
    rng = np.random.default_rng(8)
    robot = make_random_robot(rng, 3)
    poses = random_poses(rng, 6)
    poses = poses[well_conditioned(inverse_kinematics(robot, poses, check=False))][:3]
    split = default_split(robot)
    ref = numeric.reference(robot, poses.reshape(len(poses), 1, 6), split)
    assert ref["kappa"].shape == (len(poses), 1, 3) and ref["dkappa_dA"].shape == (len(poses), 1, 3, 3)
    kin = inverse_kinematics(robot, poses)
    np.testing.assert_allclose(ref["kappa"][:, 0], PT.stiffness(robot, kin, ref["T"][:, 0]), rtol=1e-10)
    errs = numeric.compare_with_numeric(robot, poses, split)
    _assert_small({k: errs[k] for k in ("stiffness", "stiffness_gradient")}, STIFFNESS_TOL, "compare_with_numeric")


def test_the_check_statements_fail_on_a_wrong_numeric_module(monkeypatch):
    """numeric.torque_statements (what cdpr derive --check reports) with a wrong stiffness and a
    wrong partial: both statements fail, with their errors."""
    pts = [points.random_exact_point(random.Random(9), 2)]
    ok = numeric.torque_statements(pts, 0, STIFFNESS_TOL, MISALIGNMENT_TOL)
    assert [s.ok for s in ok] == [True, True]
    good = PT.misalignment_partials
    monkeypatch.setattr(PT, "stiffness", lambda robot_, kin_, T_: 1.01 * good_stiffness(robot_, kin_, T_))
    monkeypatch.setattr(PT, "misalignment_partials",
                        lambda *args: {**good(*args), "kappa": -good(*args)["kappa"]})
    bad = numeric.torque_statements(pts, 0, STIFFNESS_TOL, MISALIGNMENT_TOL)
    assert [s.ok for s in bad] == [False, False]
    assert "max relative error 1.0e-02" in bad[0].detail



def test_the_exact_statement_fails_on_a_wrong_closed_form(monkeypatch):
    sm = TQ.stiffness_model()
    wrong = dataclasses.replace(sm, kappa=sm.kappa * sp.Rational(101, 100))
    monkeypatch.setattr(TQ, "stiffness_model", lambda: wrong)
    s = TQ.exact_stiffness_statement([points.random_exact_point(random.Random(4), 1)], seed=0)
    assert not s.ok and "MISMATCH" in s.detail


# ------------------------------------------------------------------ the hinge's friction term c

def test_the_friction_term_of_the_balance_by_sympy():
    """With a torque c independent of the pulley's angle (the hinge's friction) the closed form
    delta = atan2(N, D) + asin(c / sqrt(N^2 + D^2)) solves the balance, and sympy's derivatives of
    it are cdprlib.pulley_torque.misalignment_partials at random points (c included)."""
    sg, kp, a, b, c = sp.symbols("sigma kappa a b c", real=True)
    N = a * sp.cos(sg) + b * sp.sin(sg)
    D = kp + a * sp.sin(sg) - b * sp.cos(sg)
    delta = sp.atan2(N, D) + sp.asin(c / sp.sqrt(N ** 2 + D ** 2))
    balance = -kp * sp.sin(delta) + a * sp.cos(sg + delta) + b * sp.sin(sg + delta) + c
    f_balance = sp.lambdify((sg, kp, a, b, c), balance, "numpy")
    grads = {name: sp.lambdify((sg, kp, a, b, c), sp.diff(delta, v), "numpy")
             for name, v in (("sigma", sg), ("kappa", kp), ("a", a), ("b", b), ("c", c))}
    rng = np.random.default_rng(7)
    x = (rng.uniform(-3, 3, 200), rng.uniform(0.3, 5.0, 200), rng.uniform(-0.1, 0.1, 200),
         rng.uniform(-0.1, 0.1, 200), rng.uniform(-0.05, 0.05, 200))
    assert np.abs(f_balance(*x)).max() < 1e-14
    np.testing.assert_allclose(PT.misalignment(*x), sp.lambdify((sg, kp, a, b, c), delta, "numpy")(*x),
                               rtol=0, atol=1e-15)
    P = PT.misalignment_partials(*x)
    for name, g in grads.items():
        np.testing.assert_allclose(P[name], g(*x), rtol=1e-12, atol=1e-14)

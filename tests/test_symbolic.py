"""Tests of cdprlib.symbolic: the check of Eqs. (23)-(28), that it can fail, the exact
points, the LaTeX writer, and the numeric library against the lambdified derivation."""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import random

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cdprlib.symbolic import check, model, numeric, paper, points
from cdprlib.symbolic.paper import PAPER

LABELS = ["(23)", "(24)", "(25)", "(26)", "(27)", "(28)"]


@pytest.fixture(scope="module")
def fast_results():
    return check.run_check(fast=True)


def _by_label(results):
    return {r.label: r for r in results}


# ------------------------------------------------------------------ the check itself

def test_fast_check_verifies_every_equation(fast_results):
    assert [r.label for r in fast_results] == LABELS + ["torque"]
    for r in fast_results:
        assert r.verified, f"Eq. {r.label} FAILED:\n{r.detail}"
        assert "exact rational arithmetic" in r.method
        assert r.covers and r.detail
    res = _by_label(fast_results)
    # the symbolic identities settle (23)-(27); (28) rests on exact points only
    for label in LABELS[:5]:
        assert "symbolic identity" in res[label].method
    assert "symbolic" not in res["(28)"].method


def test_the_torque_model_is_checked(fast_results):
    """The last result: cdprlib.pulley_torque against its derivation (cdprlib.symbolic.torque)."""
    r = _by_label(fast_results)["torque"]
    assert r.verified, r.detail
    assert check.result_name(r) == "Torque model"
    assert "symbolic identity" in r.method and "exact rational arithmetic at 4 random" in r.method
    for claim in ("M(delta) |A - B'(delta)| = -T r (1 + cos psi) s sin(delta)", "-dM/d delta (0)",
                  "g(atan2(N, D)) = 0", "misalignment_partials", "stiffness_gradient", "exactly at 12 cables"):
        assert claim in r.detail


def test_closed_form_cross_check_is_reported(fast_results):
    res = _by_label(fast_results)
    for label in ("(23)", "(26)", "(27)"):
        assert "closed-form" in res[label].detail and "MISMATCH" not in res[label].detail


def test_main_check_prints_one_line_per_equation(capsys):
    status = check.main_check(["--fast"])
    out = capsys.readouterr().out.splitlines()
    eq_lines = [line for line in out if line.startswith("Eq. (")]
    assert status == 0
    assert [line.split()[1] for line in eq_lines] == LABELS
    torque_lines = [line for line in out if line.startswith("Torque model")]
    assert len(torque_lines) == 1
    assert all(line.split(":")[-1].strip().startswith("verified") for line in eq_lines + torque_lines)


def _flipped_27(n, rho_norm, a_rel, H):
    # sign of the angular block flipped: [n^T, +n^T ã H] / |rho|
    return n.T.row_join(n.T * model.skew(a_rel) * H) / rho_norm


def _missing_term_26(w, n, sin_psi, dsigma, dpsi):
    return n * dpsi  # the swivel term w sin(psi) dsigma/dp left out


def _missing_term_28(J, W, dJT, dW, split):
    # the dW_a/dp term left out: the full form minus J_u^T J_a^{-T} dW_a/dp
    uc = model.complement(split)
    rows = list(range(J.rows))
    Ja, Ju = J.extract(rows, list(split)), J.extract(rows, list(uc))
    return paper.dF3_dp(J, W, dJT, dW, split) - Ju.T * Ja.T.inv() * dW.extract(list(split), list(range(6)))


def _wrong_24(phi, theta):
    H = paper.angular_velocity_map(phi, theta)
    H[1, 2] = -H[1, 2]
    return H


@pytest.mark.parametrize(
    "field, wrong, label",
    [
        ("dpsi_dp", _flipped_27, "(27)"),
        ("dt_dp", _missing_term_26, "(26)"),
        ("dF3_dp", _missing_term_28, "(28)"),
        ("angular_velocity_map", _wrong_24, "(24)"),
    ],
)
def test_a_wrong_formula_is_reported_failed(field, wrong, label):
    forms = dataclasses.replace(PAPER, **{field: wrong})
    res = _by_label(check.run_check(fast=True, forms=forms))
    assert not res[label].verified
    assert "MISMATCH" in res[label].detail or "FAILED" in res[label].detail
    # each equation is checked in isolation: the others still pass
    for other in LABELS + ["torque"]:
        if other != label:
            assert res[other].verified, f"{other} should not fail because of {label}"


def test_main_check_exit_status_on_failure(monkeypatch, capsys):
    forms = dataclasses.replace(PAPER, dpsi_dp=_flipped_27)
    monkeypatch.setattr(check, "run_check", functools.partial(check.run_check, forms=forms))
    status = check.main_check(["--fast"])
    out = capsys.readouterr().out
    assert status != 0
    line27 = next(line for line in out.splitlines() if line.startswith("Eq. (27)"))
    assert "FAILED" in line27


@pytest.mark.slow
def test_full_check_verifies_every_equation():
    # its time (target 60 s) is measured by experiments/bench_symbolic.py, not asserted here
    results = check.run_check(fast=False)
    assert all(r.verified for r in results), "\n".join(r.detail for r in results if not r.verified)
    assert "27 random robots/poses" in results[0].method


# ------------------------------------------------------------------ model and points

def test_derived_H_matches_eq24_and_is_angular_velocity():
    H, residual = model.derive_angular_velocity_map()
    assert residual == sp.zeros(3, 3)
    assert (H - paper.angular_velocity_map(model.phi, model.theta)).applyfunc(sp.simplify) == sp.zeros(3, 3)


def test_trig_normal_form_detects_non_identities():
    a = model.phi
    assert model.trig_normal_form(sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1, [a]) == 0
    assert model.trig_normal_form(sp.sin(a) ** 2 - sp.cos(a) ** 2, [a]) != 0


@pytest.mark.parametrize("n", [1, 3, 4])
def test_exact_points_satisfy_the_constraints(n):
    pt = points.random_exact_point(random.Random(7 + n), n)
    c = model.cable_model(1)
    for cs in pt.cable_subs:
        f = check.exact_value(c.constraints, {**pt.subs, **cs})
        assert f == sp.zeros(3, 1)  # Eqs. (3), (7), (8) hold exactly
    dv = check.derived_at_point(pt)
    assert dv["J"].shape == (n, 6)
    # u.(a - d) > 0 and the closed form's derivative agrees with the implicit one exactly
    for cb in dv["cables"]:
        assert (cb["u"].T * cb["e"])[0] > 0
        assert cb["cf_dq"] == cb["dq"]


def test_quaternion_frame_is_a_rotation():
    b, c, d = sp.symbols("b c d", real=True)
    Q = model.quaternion_frame(b, c, d)
    assert (Q * Q.T).applyfunc(sp.cancel) == sp.eye(3)
    assert sp.cancel(Q.det()) == 1


def test_write_latex(tmp_path, fast_results):
    paths = check.write_latex(tmp_path / "tex", fast_results)
    names = sorted(p.name for p in paths)
    assert names == sorted([f"eq{k}.md" for k in range(23, 29)] + ["torque.md", "index.md"])
    for k in range(23, 29):
        text = (tmp_path / "tex" / f"eq{k}.md").read_text()
        assert f"Eq. ({k})" in text and "$$" in text and "verified" in text
    index = (tmp_path / "tex" / "index.md").read_text()
    assert all(f"eq{k}.md" in index for k in range(23, 29))
    assert "| Torque model |" in index and "[torque.md](torque.md) | verified |" in index
    torque = (tmp_path / "tex" / "torque.md").read_text()
    # the derived slope -dM/d delta (0) is printed from sympy, and the check's outcome closes the file
    assert r"\|\rho\|" in torque and r"\cos{\left(\psi \right)}" in torque and "verified" in torque
    # the derived H is printed from sympy
    assert r"\sin{\left(\theta \right)}" in (tmp_path / "tex" / "eq24.md").read_text()


# ------------------------------------------------------------------ numeric library vs derivation

def _numeric_library_present() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("cdprlib.kinematics", "cdprlib.statics"))


needs_numeric = pytest.mark.skipif(
    not _numeric_library_present(), reason="cdprlib.kinematics / cdprlib.statics not written yet"
)

TOL = 1e-10


def _robot_from_point(pt):
    from cdprlib.robot import Robot

    return Robot(name=f"exact-point-{pt.n}", **points.robot_arrays(pt))


def _assert_close(errs, context):
    bad = {k: float(np.max(v)) for k, v in errs.items() if not np.all(v < TOL)}
    assert not bad, f"{context}: relative errors above {TOL}: {bad}"


def _valid_poses(robot, poses):
    from cdprlib.kinematics import inverse_kinematics

    kin = inverse_kinematics(robot, poses, check=False)
    ok = kin.ok & (np.nan_to_num(kin.s) > 0.05).all(-1) & (np.nan_to_num(kin.rho_norm) > 0.05).all(-1)
    return poses[ok]


def _well_conditioned(robot, poses, split, limit=1e4):
    from cdprlib.kinematics import inverse_kinematics
    from cdprlib.statics import geometric_jacobian

    if len(poses) == 0:
        return poses
    J = geometric_jacobian(inverse_kinematics(robot, poses))
    return poses[np.linalg.cond(J[..., list(split)]) < limit]


@needs_numeric
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 2, 3, 3, 4, 5]))
def test_numeric_matches_derivation_at_exact_points(seed, n):
    """Random robots with arbitrary pulley frames (the exact-point generator), n <= 5."""
    from cdprlib.statics import default_split

    pt = points.random_exact_point(random.Random(seed), n)
    robot = _robot_from_point(pt)
    rng = np.random.default_rng(seed)
    poses = np.array(pt.floats["pose"]) + np.vstack([np.zeros(6), 0.01 * rng.standard_normal((3, 6))])
    poses = _valid_poses(robot, poses)
    compared = 0
    for split in {default_split(robot), tuple(sorted(rng.choice(6, n, replace=False).tolist()))}:
        good = _well_conditioned(robot, poses, split)
        if len(good):
            _assert_close(numeric.compare_with_numeric(robot, good, split), f"seed {seed}, n {n}, split {split}")
            compared += len(good)
    assume(compared > 0)  # (rare) nothing well conditioned: draw another robot


@needs_numeric
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, numeric.MAX_CABLES))
def test_numeric_matches_derivation_on_hanging_robots(seed, n):
    """The suspended robots of tests/strategies.py, at poses below the pulleys."""
    from strategies import make_random_robot, random_poses

    from cdprlib.statics import default_split

    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = _valid_poses(robot, random_poses(rng, 6))
    split = default_split(robot)
    good = _well_conditioned(robot, poses, split)
    assume(len(good) > 0)
    _assert_close(numeric.compare_with_numeric(robot, good), f"seed {seed}, n {n}")


@needs_numeric
def test_numeric_matches_derivation_on_the_paper_robot(paper_robot):
    p0 = np.array([-1.363, 0.963, -0.460, -0.056, -0.069, -0.557])
    rng = np.random.default_rng(0)
    poses = p0 + np.vstack([np.zeros(6), 0.05 * rng.standard_normal((5, 6))])
    for split in [(0, 1, 2), (2, 3, 4), None]:
        _assert_close(numeric.compare_with_numeric(paper_robot, poses, split), f"paper robot, split {split}")


@needs_numeric
def test_numeric_comparison_is_batched():
    pt = points.random_exact_point(random.Random(11), 3)
    robot = _robot_from_point(pt)
    rng = np.random.default_rng(11)
    poses = np.array(pt.floats["pose"]) + 0.005 * rng.standard_normal((2, 3, 6))
    errs = numeric.compare_with_numeric(robot, poses, (0, 1, 2))
    assert all(v.shape == (2, 3) for v in errs.values())
    _assert_close(errs, "batched (2, 3) poses")
    ref = numeric.reference(robot, poses, (0, 1, 2))
    assert ref["dF3_dp"].shape == (2, 3, 3, 6) and ref["dJT_dp"].shape == (2, 3, 3, 6, 6)
    # the lambdified reference satisfies its own constraints and its two derivations agree
    assert np.abs(ref["constraint_residual"]).max() < 1e-12
    for k in ("dsigma_dp", "dpsi_dp", "dl_dp"):
        assert np.abs(ref["cf_" + k] - ref[k]).max() < 1e-12


def test_reference_reports_too_many_cables():
    with pytest.raises(ValueError, match="n <= 5"):
        numeric.statics_functions(6, (0, 1, 2, 3, 4, 5))


@pytest.mark.parametrize("split", [(0, 1, 2), (2, 3, 5)])
def test_robot_model_F3_at_an_exact_point(split):
    """The n-cable symbolic F3 (Eq. 13) equals F3 from the per-cable J and W, exactly."""
    pt = points.random_exact_point(random.Random(5), 3)
    rm = model.robot_model(3, split)
    subs = pt.robot_subs()
    dv = check.derived_at_point(pt)
    assert check.exact_value(rm.J, subs) == dv["J"]
    F3 = check.exact_value(rm.F3, subs)
    assert F3 == model.static_residual_of(dv["J"], dv["W"], split)
    T = check.exact_value(rm.T, subs)
    # Eq. (10): the "a" rows of J^T T - W vanish; Eq. (11) leaves F3
    resid = dv["J"].T * T - dv["W"]
    assert [resid[c] for c in split] == [0, 0, 0]
    assert [resid[c] for c in model.complement(split)] == list(F3)

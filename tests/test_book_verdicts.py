"""The book's verdicts are computed: cdprlib.paperdata.verdict under data/paper/tolerances.csv.

Checks the verdict function itself, that every quantity of data/paper has a tolerance and a
reason, that the start-pose allowances are what the rounding of Table 1 gives, that the
book's helper modules (book/*.py) write no status themselves and only load, compare and
draw, that the equilibria they read back are those the script wrote, and that the summary
rows follow their numbers.
"""

import ast
import dataclasses
import importlib
import json
import math
import pathlib
import sys

import numpy as np
import pytest

from cdprlib import inverse_kinematics, solve_static, static_equilibria
from cdprlib.paperdata import (KINDS, STATUSES, Tolerance, read_paper_table, read_tolerances,
                               verdict)
from conftest import ROOT

PAPER = ROOT / "data" / "paper"
BOOK = ROOT / "book"


def _tol(kind="abs", value=0.0017, reference=math.nan, if_not_met="not reproduced"):
    return Tolerance("text", "q", "all", kind, value, "m", reference, if_not_met, "a reason")


@pytest.fixture(scope="module")
def tolerances():
    return read_tolerances(PAPER / "tolerances.csv")


def _book_module(name):
    sys.path.insert(0, str(BOOK))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(BOOK))


@pytest.fixture(scope="module")
def bh():
    return _book_module("bookhelpers")


@pytest.fixture(scope="module")
def bv():
    return _book_module("bookverdicts")


@pytest.fixture(scope="module")
def bs():
    return _book_module("booksummary")


#: the book's helper modules
BOOK_MODULES = sorted(BOOK.glob("*.py"))


# --- the verdict function ----------------------------------------------------------------

def test_abs_tolerance_reproduced_within_and_not_beyond():
    t = _tol()
    assert verdict([(t, 1.0 + 0.0016, 1.0)]) == "reproduced"
    assert verdict([(t, 0.0017, 0.0)]) == "reproduced"  # the bound itself is within
    assert verdict([(t, 1.0 + 0.0018, 1.0)]) == "not reproduced"
    # every component must be within: one component beyond fails the row
    assert verdict([(t, [1.0, 2.0018], [1.0, 2.0])]) == "not reproduced"
    assert verdict([(_tol(if_not_met="open"), 0.5, 0.0)]) == "open"


def test_all_comparisons_must_hold_and_the_first_failure_gives_the_status():
    ok, bad_open, bad = _tol(), _tol(if_not_met="open"), _tol()
    assert verdict([(ok, 0.0, 0.0), (ok, 0.001, 0.0)]) == "reproduced"
    assert verdict([(ok, 0.0, 0.0), (bad_open, 1.0, 0.0), (bad, 1.0, 0.0)]) == "open"


def test_factor_above_rule_and_reference():
    f = _tol("factor", 3.0)
    assert verdict([(f, 2.9, 1.0)]) == verdict([(f, 1 / 2.9, 1.0)]) == "reproduced"
    assert verdict([(f, 3.1, 1.0)]) == verdict([(f, 1 / 3.1, 1.0)]) == "not reproduced"
    assert verdict([(f, -1.0, -1.0)]) == "not reproduced"  # a factor needs positive numbers
    a = _tol("above", 2.0)
    assert verdict([(a, 2.01, None)]) == "reproduced"
    assert verdict([(a, 2.0, None)]) == "not reproduced"
    # a rule never holds: a SIMULATED stand-in is "not reproduced" whatever its numbers
    assert verdict([(_tol("rule", math.nan), 0.0, 0.0)]) == "not reproduced"
    # ref None compares with the tolerance's reference (a claim made in words, e.g. "unique")
    u = _tol(value=0.0, reference=1.0)
    assert verdict([(u, 1, None)]) == "reproduced"
    assert verdict([(u, 2, None)]) == "not reproduced"
    with pytest.raises(ValueError):
        verdict([(_tol(), 0.0, None)])  # no reference to compare with


def test_nan_and_inf_never_pass():
    t = _tol()
    assert verdict([(t, np.nan, 0.0)]) == "not reproduced"
    assert verdict([(t, np.inf, 0.0)]) == "not reproduced"
    assert verdict([(_tol("above", 1.0), np.nan, None)]) == "not reproduced"


def test_erratum_needs_the_printed_reading_to_fail_and_the_corrected_to_hold():
    t = _tol()
    good, bad = [(t, 0.0005, 0.0)], [(t, 0.0125, 0.0)]
    assert verdict(good, printed=bad) == "erratum"
    assert verdict(good, printed=good) == "reproduced"  # the printed value needs no correction
    assert verdict(bad, printed=bad) == "not reproduced"


def test_verdict_refuses_no_comparison_and_inputs():
    with pytest.raises(ValueError):
        verdict([])
    with pytest.raises(ValueError):
        verdict([(_tol("input", math.nan), 1.0, 1.0)])


def test_a_tolerance_needs_a_reason_a_kind_and_a_status():
    for bad in (dict(reason=" "), dict(kind="close"), dict(if_not_met="agrees"), dict(value=math.nan)):
        with pytest.raises(ValueError):
            dataclasses.replace(_tol(), **bad)


# --- the tolerances file -----------------------------------------------------------------

def test_every_quantity_of_the_paper_files_has_a_tolerance_with_a_reason(tolerances):
    for name in ("section5.csv", "table2.csv"):
        quantities = {row["quantity"] for row in read_paper_table(PAPER / name)}
        stated = {q for f, q, _ in tolerances if f == name}
        assert quantities == stated, f"{name}: missing {quantities - stated}, unknown {stated - quantities}"
    for t in tolerances.values():
        assert t.kind in KINDS
        assert len(t.reason) > 20, t
        if t.kind != "input":
            assert t.if_not_met in STATUSES, t
        if t.kind in ("abs", "factor", "above"):
            assert math.isfinite(t.value) and t.value >= 0, t


def test_every_tolerance_the_summary_uses_is_stated_once(bv, tolerances):
    src = (BOOK / "booksummary.py").read_text(encoding="utf-8")
    used = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) in ("check", "tolerance", "pose_checks"):
            args = [a.value for a in node.args[:2] if isinstance(a, ast.Constant)]
            if node.func.id == "pose_checks":
                used |= {(args[0], "position"), (args[0], "angle")} if args else set()
            elif len(args) == 2:
                used.add(tuple(args))
    assert len(used) > 15
    comparable = [(q, c) for (_, q, c), t in tolerances.items() if t.kind != "input"]
    for key in used:
        assert comparable.count(key) == 1, key
        assert bv.tolerance(*key).reason


def test_start_pose_allowance_is_the_rounding_of_table1(paper_robot, paper, tolerances):
    """The header of tolerances.csv: tolerance = half a printed unit + 3 standard deviations
    (rounded up to 0.1 mm / 0.1 mrad) of the equilibrium's change when each of the 22 lengths
    that Table 1 prints to 1 mm carries an independent uniform rounding error of +-0.5 mm."""
    sd = []
    h = 1e-6
    for T in (paper["T0"], paper["T0_pert"]):
        st = [e for e in static_equilibria(paper_robot, T, starts=400) if e.stable]
        assert len(st) == 1

        def model(rob, pose=st[0].pose, T=T):
            p = solve_static(rob, T, pose[None]).poses[0]
            k = inverse_kinematics(rob, p)
            return np.concatenate([p, np.ravel(k.l), np.ravel(k.sigma)])

        y0, cols = model(paper_robot), []
        for field in ("d", "attachment", "center_of_mass", "radius"):
            arr = np.asarray(getattr(paper_robot, field), float)
            for idx in np.ndindex(arr.shape):
                if field == "center_of_mass" and idx != (2,):
                    continue  # printed as exact zeros
                a = arr.copy()
                a[idx] += h
                cols.append((model(dataclasses.replace(paper_robot, **{field: a})) - y0) / h)
        assert len(cols) == 22
        sd.append(np.sqrt((np.array(cols) ** 2).sum(0)) * 0.5e-3 / np.sqrt(3))
    sd = np.max(sd, axis=0)  # (12,): x y z phi theta chi, l1-3, sigma1-3
    groups = {("p0", "position"): sd[:3], ("p0", "angle"): sd[3:6], ("l0", "all"): sd[6:9],
              ("sigma0", "all"): sd[9:]}
    for (q, c), s in groups.items():
        expected = 0.5e-3 + math.ceil(3 * s.max() * 1e4 - 1e-9) / 1e4
        for qq in (q, f"{q}_comp"):
            t = tolerances[("section5.csv", qq, c)]
            assert t.value == pytest.approx(expected, abs=1e-9), (qq, c, t.value, expected)


# --- the book's helpers ------------------------------------------------------------------

@pytest.mark.parametrize("path", BOOK_MODULES, ids=lambda p: p.name)
def test_book_modules_write_no_status_literal(path):
    """Every status of the summary comes from verdict(): no status string in the source."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    keys = set()  # "erratum" is also a column of table2.csv: row["erratum"], row.get("erratum")
    for n in ast.walk(tree):
        if isinstance(n, ast.Subscript):
            keys.add(id(n.slice))
        elif isinstance(n, ast.Call) and getattr(n.func, "attr", None) == "get":
            keys |= {id(a) for a in n.args}
    literals = [(n.lineno, n.value) for n in ast.walk(tree)
                if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value.strip() in STATUSES
                and id(n) not in keys]
    assert literals == []


#: what the book's helpers must not call: they load results, compare and draw
SOLVERS = {"calibrate", "initial_guess", "simulate_acquisition", "follow_equilibria", "start_equilibrium",
           "static_equilibria", "solve_static", "solve_fgs", "noisy_log", "run_study"}


@pytest.mark.parametrize("path", BOOK_MODULES, ids=lambda p: p.name)
def test_book_modules_solve_nothing(path):
    """No solve, calibration, simulation or equilibrium search in book/*.py: the experiment
    scripts compute, the chapters read their results files."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert not names & SOLVERS


def test_equilibria_read_back_as_written(bh, paper_robot, paper):
    """experiments/start_equilibria.py writes every field of an Equilibrium; the book rebuilds it."""
    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        script = importlib.import_module("start_equilibria")
    finally:
        sys.path.remove(str(ROOT / "experiments"))
    for e in static_equilibria(paper_robot, paper["T0"], starts=50):
        back = bh.as_equilibrium(json.loads(json.dumps(script.equilibrium_json(e))))
        for f in dataclasses.fields(e):
            np.testing.assert_array_equal(getattr(back, f.name), getattr(e, f.name), err_msg=f.name)


def test_summary_table_statuses_are_verdicts(bs):
    table = bs.summary_table()
    assert len(table) > 20
    assert set(table.status) <= set(STATUSES)
    assert table.tolerance.str.len().min() > 0
    status = dict(zip(table.quantity, table.status))
    # the SIMULATED stand-ins are "not reproduced" by rule
    assert all(s == "not reproduced" for q, s in status.items() if "SIMULATED virtual prototype" in q)


def _row(rows, prefix):
    hits = [r for r in rows if r.quantity.startswith(prefix)]
    assert len(hits) == 1, [r.quantity for r in rows]
    return hits[0]


def test_start_pose_rows_follow_a_perturbed_paper_value(bh, bv, bs, monkeypatch):
    """Move the paper's p0 z to just within, then just beyond, its tolerance of our number."""
    pv = dict(bh.paper())
    ours = bh.stable_equilibrium("T0").pose
    tol = bv.tolerance("p0", "position").value
    for factor, expected in ((0.9, "reproduced"), (1.1, "not reproduced")):
        p0 = ours.copy()
        p0[2] += factor * tol
        monkeypatch.setattr(bh, "paper", lambda p0=p0: {**pv, "p0": p0})
        assert _row(bs.start_pose_rows(), "p0 (T0)").status == expected
    # sigma0 is open at the printed values and reproduced if the paper printed ours
    monkeypatch.setattr(bh, "paper", lambda: pv)
    assert _row(bs.start_pose_rows(), "sigma0 [rad]").status == "open"
    sigma = bh.stable_equilibrium("T0").sigma
    monkeypatch.setattr(bh, "paper", lambda: {**pv, "sigma0": sigma + 0.0005})
    assert _row(bs.start_pose_rows(), "sigma0 [rad]").status == "reproduced"


def test_erratum_row_follows_the_printed_value(bh, bs, monkeypatch):
    pv = dict(bh.paper())
    assert _row(bs.start_pose_rows(), "T0,pert first").status == "erratum"
    # had the paper printed 46.6 N, there would be nothing to correct
    monkeypatch.setattr(bh, "paper", lambda: {**pv, "T0_pert_printed": pv["T0_pert"]})
    assert _row(bs.start_pose_rows(), "T0,pert first").status == "reproduced"


def test_a_tightened_tolerance_turns_the_row_red(bv, bs, monkeypatch):
    tight = {k: (dataclasses.replace(t, value=1e-4) if k == ("section5.csv", "l0", "all") else t)
             for k, t in bv.tolerances().items()}
    monkeypatch.setattr(bv, "tolerances", lambda: tight)
    assert _row(bs.start_pose_rows(), "l0 [m]").status == "not reproduced"
    assert _row(bs.start_pose_rows(), "p0 (T0)").status == "reproduced"

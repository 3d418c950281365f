"""The acquisition plan's CSV format (cdprlib.io.plan): round trip and every refused input."""

from __future__ import annotations

import numpy as np
import pytest

from cdprlib.acquisition import tension_schedule
from cdprlib.io.logerrors import LogError
from cdprlib.io.plan import PlanError, format_plan, parse_plan, plan_columns, read_plan, write_plan

from conftest import T0, TM


def test_round_trip_is_bit_identical(tmp_path):
    T = tension_schedule(T0, TM, 12) + np.array([0.1, 1 / 3, 1e-7])  # numbers with many digits
    path = tmp_path / "plan.csv"
    write_plan(path, T, comment_lines=["made from the schedule", "# kept as it is"])
    text = path.read_text()
    assert text.splitlines()[:3] == ["# made from the schedule", "# kept as it is", "k,T_1,T_2,T_3"]
    back = read_plan(path)
    assert back.dtype == np.float64 and back.shape == (13, 3) and np.array_equal(back, T)
    assert np.array_equal(read_plan(text), T) and np.array_equal(read_plan(str(path)), T)
    assert not [p for p in tmp_path.iterdir() if p.name != "plan.csv"]  # no temporary file left


def test_comments_blank_lines_repeated_rows_and_spaces_are_read():
    text = "# a plan\n\n k , T_1 , T_2\n0, 40, 40\n# between\n1,40,40\n\n2,55.5,40\n"
    np.testing.assert_array_equal(parse_plan(text), [[40, 40], [40, 40], [55.5, 40]])
    assert plan_columns(2) == ["k", "T_1", "T_2"]


def test_the_robots_cable_count_is_checked():
    text = format_plan([[40, 40], [50, 40]])
    assert read_plan(text, n=2).shape == (2, 2)
    with pytest.raises(PlanError, match=r"line 1: the plan has columns for n = 2 cables, the robot has 3"):
        read_plan(text, n=3)


HEADER = "k,T_1,T_2,T_3\n"


@pytest.mark.parametrize("text, line, column, reason", [
    ("0,40,40,40\n1,60,40,40\n", 1, "k", "header line missing"),
    ("k,T_1,T_3\n0,40,40\n1,60,40\n", 1, "T_2", "expected column 'T_2'"),
    ("k\n0\n1\n", 1, "T_1", "no tension column"),
    (HEADER + "0,40,40,40\n2,60,40,40\n", 3, "k", "k must be 1"),
    (HEADER + "1,40,40,40\n2,60,40,40\n", 2, "k", "k must be 0"),
    (HEADER + "0,40,40,40\n1.0,60,40,40\n", 3, "k", "k must be 1"),
    (HEADER + "0,40,40,40\n1,60,nan,40\n", 3, "T_2", "not finite: 'nan'"),
    (HEADER + "0,40,40,40\n1,60,40,inf\n", 3, "T_3", "not finite"),
    (HEADER + "0,40,40,40\n1,-60,40,40\n", 3, "T_1", "not > 0 N"),
    (HEADER + "0,40,0,40\n1,60,40,40\n", 2, "T_2", "not > 0 N"),
    (HEADER + "0,40,40,40\n1,60,,40\n", 3, "T_2", "empty value"),
    (HEADER + "0,40,40,40\n1,sixty,40,40\n", 3, "T_1", "not a number"),
    (HEADER + "0,40,40,40\n1,60,40\n", 3, None, "expected 4 fields like the header, got 3"),
    (HEADER + "0,40,40,40\n1,60,40,40,40\n", 3, None, "expected 4 fields like the header, got 5"),
    (HEADER + "0,40,40,40\n", 2, None, "only the start row k = 0"),
    (HEADER, 1, None, "no rows after the header"),
    ("# only a comment\n\n", None, None, "empty plan: no header line"),
])
def test_bad_plans_name_the_line_and_the_column(tmp_path, text, line, column, reason):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(PlanError) as info:
        read_plan(path)
    err = info.value
    assert isinstance(err, LogError) and isinstance(err, ValueError)
    assert (err.line, err.column, err.source) == (line, column, str(path))
    assert reason in err.reason and str(err).startswith(str(path) + ": ")
    if line is not None:
        assert f"line {line}" in str(err)
    if column is not None:
        assert f"column '{column}'" in str(err)


def test_an_empty_or_binary_file_is_refused(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(PlanError, match="empty.csv: empty plan: no header line"):
        read_plan(empty)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"k,T_1\x00\xff")
    with pytest.raises(PlanError, match="NUL bytes"):
        read_plan(binary)
    latin = tmp_path / "latin.csv"
    latin.write_bytes("# caf\xe9\nk,T_1\n0,1\n1,2\n".encode("latin-1"))
    with pytest.raises(PlanError, match="not UTF-8"):
        read_plan(latin)
    with pytest.raises(FileNotFoundError):
        read_plan(tmp_path / "missing.csv")


@pytest.mark.parametrize("T, match", [
    ([[40.0, 40.0]], "at least one set"),
    ([40.0, 40.0], r"shape \(K \+ 1, n\)"),
    ([[40.0, 40.0], [40.0, np.nan]], "T_2.*not finite"),
    ([[40.0, 40.0], [-1.0, 40.0]], "T_1.*not > 0"),
])
def test_format_refuses_what_reading_would(T, match):
    with pytest.raises(PlanError, match=match):
        format_plan(T)


def test_a_comment_is_one_line():
    with pytest.raises(ValueError, match="one line"):
        format_plan([[1.0], [2.0]], comment_lines=["two\nlines"])

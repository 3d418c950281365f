"""Tests of cdprlib.io.logs: the measurement-log CSV format, one test per validation rule."""

from __future__ import annotations

import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest

import cdprlib
from cdprlib import cli
from cdprlib.io.logs import (
    LogError,
    LogWarning,
    MeasurementLog,
    format_log,
    log_columns,
    parse_log,
    read_log,
    write_log,
)

from conftest import PAPER_ROBOT

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROBOT = PAPER_ROBOT  # the shared path of tests/conftest.py


def _log(lam=6, n=3, seed=0) -> MeasurementLog:
    rng = np.random.default_rng(seed)
    T = 40.0 + 10.0 * rng.random((lam + 1, n))
    dl = rng.normal(0, 0.05, (lam + 1, n))
    ds = rng.normal(0, 0.3, (lam + 1, n))
    dl[0] = ds[0] = 0.0
    return MeasurementLog(T=T, dl=dl, dsigma=ds)


def _lines(log=None):
    """The log's lines without its unit line when it is N (the header is line 1: a file that
    states no unit, read as before but refused by the guess of Eq. 29)."""
    lines = format_log(log if log is not None else _log()).splitlines()
    return lines[1:] if lines[0] == "# tension_unit: N" else lines


def _text(lines):
    return "\n".join(lines) + "\n"


def _reject(text, *, n=3, match, line=None, column=None):
    with pytest.raises(LogError, match=match) as exc:
        parse_log(text, source="log.csv", n=n)
    err = exc.value
    assert isinstance(err, ValueError)
    if line is not None:
        assert err.line == line and f"line {line}" in str(err)
    if column is not None:
        assert err.column == column and f"column '{column}'" in str(err)
    assert str(err).startswith("log.csv: ")
    return err


def _set(lines, row, col, value):
    """lines with the field of header name ``col`` on file line ``row`` (1-based) replaced."""
    header = lines[0].split(",")
    j = header.index(col)
    out = list(lines)
    fields = out[row - 1].split(",")
    fields[j] = value
    out[row - 1] = ",".join(fields)
    return out


# ------------------------------------------------------------------ format

def test_header():
    assert log_columns(2) == ["k", "T_1", "T_2", "dl_1", "dl_2", "dsigma_1", "dsigma_2"]
    assert _lines()[0] == "k,T_1,T_2,T_3,dl_1,dl_2,dl_3,dsigma_1,dsigma_2,dsigma_3"


def test_round_trip_is_bit_identical(tmp_path):
    log = _log(lam=12)
    path = tmp_path / "log.csv"
    write_log(log, path)
    back = read_log(path, n=3)
    for name in ("T", "dl", "dsigma"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name))
    assert back.lam == 12 and back.source == str(path)
    np.testing.assert_array_equal(back.T0, log.T[0])
    np.testing.assert_array_equal(back.Tm, log.T.max(0))


def test_column_and_row_order_are_free():
    lines = _lines()
    header = lines[0].split(",")
    perm = list(reversed(range(len(header))))
    shuffled = [",".join(line.split(",")[j] for j in perm) for line in lines]
    body = shuffled[1:]
    text = _text([shuffled[0]] + body[::-1])
    back = parse_log(text, n=3)
    np.testing.assert_array_equal(back.dl, _log().dl)


def test_other_columns_are_ignored_with_a_notice():
    lines = _lines()
    lines = [lines[0] + ",temperature"] + [line + ",21.5" for line in lines[1:]]
    with pytest.warns(LogWarning, match="temperature"):
        back = parse_log(_text(lines), n=3)
    np.testing.assert_array_equal(back.T, _log().T)


def test_blank_lines_bom_and_crlf_are_accepted():
    lines = _lines()
    text = "\ufeff" + "\r\n".join(lines[:3] + [""] + lines[3:]) + "\r\n\r\n"
    back = parse_log(text, n=3)
    np.testing.assert_array_equal(back.dsigma, _log().dsigma)


# ------------------------------------------------------------------ one test per rule

def test_rejects_missing_column():
    lines = _lines()
    j = lines[0].split(",").index("dl_2")
    text = _text([",".join(f for i, f in enumerate(line.split(",")) if i != j) for line in lines])
    _reject(text, match="missing column", line=1, column="dl_2")


def test_rejects_missing_k_column():
    lines = _lines()
    text = _text([",".join(line.split(",")[1:]) for line in lines])
    _reject(text, match="missing column", line=1, column="k")


def test_rejects_repeated_column():
    lines = _lines()
    text = _text([line + "," + line.split(",")[1] for line in lines])
    _reject(text, match="repeated column", line=1, column="T_1")


def test_rejects_non_numeric_value():
    _reject(_text(_set(_lines(), 4, "T_2", "abc")), match="not a number: 'abc'", line=4, column="T_2")


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf", "1e999"])
def test_rejects_nan_and_infinite_values(value):
    _reject(_text(_set(_lines(), 5, "dsigma_3", value)), match="not finite", line=5, column="dsigma_3")


def test_rejects_empty_value():
    _reject(_text(_set(_lines(), 3, "dl_1", "")), match="empty value", line=3, column="dl_1")


def test_rejects_missing_k():
    lines = _lines()
    _reject(_text(lines[:4] + lines[5:]), match="k = 3 is missing", column="k")


def test_rejects_missing_start_row():
    lines = _lines()
    _reject(_text(lines[:1] + lines[2:]), match=r"k = 0 \(the start row\) is missing", column="k")


def test_rejects_repeated_k():
    lines = _lines()
    dup = _set(lines, 6, "k", "2")
    err = _reject(_text(dup), match="k = 2 is repeated", line=6, column="k")
    assert "first on line 4" in str(err)


@pytest.mark.parametrize("value", ["1.5", "-1", "one", ""])
def test_rejects_k_that_is_not_a_non_negative_integer(value):
    _reject(_text(_set(_lines(), 3, "k", value)), match="non-negative integer", line=3, column="k")


def test_rejects_n_that_differs_from_the_robot():
    text = format_log(_log(n=2))
    _reject(text, n=3, match="n = 2 cables.*robot has 3", line=2)  # line 1 is the unit line


@pytest.mark.parametrize("lam", [0, 1, 2])
def test_rejects_lambda_below_3(lam):
    lines = _lines()[: lam + 2]
    _reject(_text(lines), match=rf"only lam = {lam} measurement set.*lam >= 3.*not overdetermined")


def test_rejects_not_csv_text(tmp_path):
    binary = tmp_path / "image.png"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(LogError, match="not CSV text"):
        read_log(binary, n=3)
    latin = tmp_path / "latin1.csv"
    latin.write_bytes("k,T_1\n0,40\xe9\n".encode("latin-1"))
    with pytest.raises(LogError, match="not CSV text.*not UTF-8"):
        read_log(latin, n=3)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(LogError, match="empty log"):
        read_log(empty, n=3)
    prose = tmp_path / "notes.txt"
    prose.write_text("These are my notes about the robot.\nNothing here is a log.\n")
    with pytest.raises(LogError, match="missing column"):
        read_log(prose, n=3)


def test_rejects_header_only():
    _reject(_lines()[0] + "\n", match="no data rows", line=1)


def test_rejects_wrong_number_of_fields():
    lines = _lines()
    lines[2] = lines[2] + ",1.0"
    _reject(_text(lines), match="expected 10 fields", line=3)


def test_rejects_nonzero_increment_in_start_row():
    _reject(_text(_set(_lines(), 2, "dl_3", "0.001")), match="start row k = 0 must have zero increments",
            line=2, column="dl_3")


def test_rejects_non_positive_tension():
    _reject(_text(_set(_lines(), 4, "T_1", "-5")), match="tension must be > 0", line=4, column="T_1")


# ------------------------------------------------------------------ the object and the error

def test_measurement_log_validates_in_memory():
    with pytest.raises(LogError, match="row k = 0.*dl_1.*zero increments"):
        MeasurementLog(T=np.full((4, 3), 40.0), dl=np.ones((4, 3)), dsigma=np.zeros((4, 3)))
    with pytest.raises(LogError, match="shape"):
        MeasurementLog(T=np.full((4, 3), 40.0), dl=np.zeros((4, 2)), dsigma=np.zeros((4, 3)))
    log = _log()
    assert not log.T.flags.writeable


def test_log_error_pickles():
    err = LogError("bad", source="a.csv", line=3, k=2, column="T_1")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) == "a.csv: line 3 (k = 2): column 'T_1': bad"
    assert (back.line, back.k, back.column) == (3, 2, "T_1")


# ------------------------------------------------------------------ the CLI

def test_cli_rejects_bad_log_with_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(_text(_set(_lines(), 4, "dl_2", "oops")))
    status = cli.main(["calibrate", "--robot", str(ROBOT), "--log", str(bad), "--json"])
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ""
    assert err.strip().count("\n") == 0  # one line
    assert "line 4" in err and "column 'dl_2'" in err and "Traceback" not in err


def test_cli_rejects_wrong_n_with_status_2_in_a_subprocess(tmp_path):
    bad = tmp_path / "two.csv"
    write_log(_log(n=2), bad)
    proc = subprocess.run(
        [sys.executable, "-m", "cdprlib", "calibrate", "--robot", str(ROBOT), "--log", str(bad), "--json"],
        capture_output=True, text=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "robot has 3 cables" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_prints_a_notice_for_ignored_columns(tmp_path, capsys, monkeypatch):
    lines = _lines(_log(lam=6))
    lines = [lines[0] + ",note"] + [line + ",x" for line in lines[1:]]
    path = tmp_path / "extra.csv"
    path.write_text(_text(lines))

    def fake_calibrate(*a, **k):  # the notice is what is tested; stop right after reading
        raise ValueError("stop here")

    monkeypatch.setattr(cdprlib.calibration, "calibrate", fake_calibrate)
    status = cli.main(["calibrate", "--robot", str(ROBOT), "--log", str(path), "--json"])
    err = capsys.readouterr().err
    assert status == 2
    assert "cdpr: notice:" in err and "'note'" in err


def _peak_bytes(fn):
    import tracemalloc

    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


def test_a_large_k_is_rejected_in_bounded_memory():
    """k = 2,000,000 in place of k = 3 in a 7-row log: rejected without a set of 2e6 ints."""
    text = _text(_set(_lines(), 5, "k", "2000000"))  # line 5 is k = 3
    peak = _peak_bytes(lambda: _reject(text, match=r"k = 2000000 is out of range", line=5, column="k"))
    assert peak < 2_000_000, f"{peak} bytes to reject a 7-row log"


@pytest.mark.parametrize("value", ["99999999999999999999", "1" + "0" * 5000, "10"])
def test_an_absurd_k_is_rejected_at_once(value):
    """A k with more digits than the row count can have is out of range, before any int or set of that size."""
    text = _text(_set(_lines(), 4, "k", value))
    err = _reject(text, match=r"out of range: the log has 7 data rows, so k is in 0\.\.6", line=4, column="k")
    assert len(str(err)) < 300  # the message quotes a long k shortened


def test_a_k_just_past_the_rows_is_reported_as_the_missing_k():
    text = _text(_set(_lines(), 5, "k", "8"))  # 7 rows, k = 3 replaced by 8
    _reject(text, match=r"k = 3 is missing: rows must be k = 0\.\.lam without gaps, here lam = 8 and 2 k are missing",
            column="k")


# ------------------------------------------------------------------ tension unit
def test_tension_unit_round_trips_and_allows_signed_torques(tmp_path):
    base = _log()
    log = MeasurementLog(T=-base.T, dl=base.dl, dsigma=base.dsigma, tension_unit="permille_rated_torque")
    assert not log.in_newtons
    text = format_log(log)
    assert text.splitlines()[0] == "# tension_unit: permille_rated_torque"
    back = parse_log(text, source="log.csv", n=3)
    assert back.tension_unit == "permille_rated_torque"
    np.testing.assert_array_equal(back.T, log.T)
    assert parse_log(format_log(base), n=3).in_newtons  # no line: newtons


def test_tension_unit_newtons_still_needs_positive_tensions():
    lines = _set(_lines(), 3, "T_1", "-5.0")
    _reject(_text(["# tension_unit: N"] + lines), match="> 0 N", column="T_1")


def test_tension_unit_line_must_precede_the_header_and_be_a_unit():
    lines = _lines()
    _reject(_text(lines[:1] + ["# tension_unit: N"] + lines[1:]), match="before the header", line=2)
    _reject(_text(["# tension_unit: 4 N"] + lines), match="unit name", line=1)
    _reject(_text(["# tension_unit: N", "# tension_unit: N"] + lines), match="repeated", line=2)
    plain = parse_log(_text(["# a comment", lines[0], "# another"] + lines[1:]), n=3)
    assert plain.tension_unit == "unstated" and not plain.in_newtons and plain.lam == 6
    stated = parse_log(_text(["# tension_unit: N"] + lines), n=3)
    assert stated.in_newtons and np.array_equal(stated.T, plain.T)


def test_a_log_that_states_no_unit_is_not_read_as_newtons(robot):
    """A file without '# tension_unit:' does not say what its T columns are (a controller's
    torques read as newtons gave Eq. 29 a minimum 347 mm off): the guess of Eq. (29) refuses
    it and names the line that would state the unit; the writer always writes that line."""
    from cdprlib.calibration import initial_guess
    text = format_log(_log())
    assert text.splitlines()[0] == "# tension_unit: N"
    plain = parse_log(_text(_lines()), n=3)
    assert plain.tension_unit == "unstated"
    with pytest.raises(ValueError, match="does not state the unit.*'# tension_unit: N' before the header"):
        initial_guess(robot, plain)
    assert format_log(plain) == _text(_lines())  # round trip: still no unit line


def test_eq29_guess_refuses_a_log_not_in_newtons(robot):
    from cdprlib.calibration import initial_guess
    base = _log()
    log = MeasurementLog(T=base.T, dl=base.dl, dsigma=base.dsigma, tension_unit="permille_rated_torque")
    with pytest.raises(ValueError, match="not newtons.*search"):
        initial_guess(robot, log)


def test_with_start_as_set_repeats_the_start_row():
    from cdprlib.io.logs import with_start_as_set
    log = _log()
    aug = with_start_as_set(log)
    assert aug.lam == log.lam + 1 and aug.tension_unit == log.tension_unit
    for a, b in ((aug.T, log.T), (aug.dl, log.dl), (aug.dsigma, log.dsigma)):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[0])
        np.testing.assert_array_equal(a[2:], b[1:])


def test_without_start_set_inverts_with_start_as_set():
    from cdprlib.io.logs import with_start_as_set, without_start_set
    log = _log()
    back = without_start_set(with_start_as_set(log))
    assert back.lam == log.lam and back.tension_unit == log.tension_unit
    for a, b in ((back.T, log.T), (back.dl, log.dl), (back.dsigma, log.dsigma)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="does not repeat the start"):
        without_start_set(log)  # its row 1 is a measured set, not the start again


def test_a_value_too_small_for_a_double_is_refused_not_read_as_zero():
    lines = _lines()
    _reject(_text(_set(lines, 3, "dl_1", "1e-400")), match="too small for a double", line=3, column="dl_1")
    ok = parse_log(_text(_set(lines, 3, "dl_1", "0.0e-400")), n=3)  # a zero written so is a zero
    assert ok.dl[1, 0] == 0.0


def test_a_long_comment_line_does_not_refuse_the_log():
    lines = _lines()
    log = parse_log(_text(["# " + "x" * 200_000] + lines), n=3)
    assert log.lam == 6


# ------------------------------------------------------------------ flags (cdprlib.io.logflags)
FLAGS = ((3, "unsettled", "cable=2 drive=4 speed=8.41 mm/s (142747 counts/s)"),
         (0, "slack", "cable=1 drive=0 torque=4 permille_rated_torque: pushes"),
         (3, "slack", "cable=3 drive=6 torque=-2 permille_rated_torque: near zero, a, b"))


def _flagged(flags=FLAGS, lam=6):
    log = _log(lam=lam)
    return MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, flags=flags)


def test_a_log_without_flag_lines_has_none_and_writes_none():
    log = parse_log(_text(_lines()), n=3)
    assert log.flags == () and _log().flags == ()
    assert "unsettled" not in format_log(_log()) and "slack" not in format_log(_log())


def test_flags_are_written_as_comment_lines_and_read_back():
    log = _flagged()
    text = format_log(log)
    lines = text.splitlines()
    assert lines[0] == "# tension_unit: N"
    assert lines[1:4] == ["# unsettled: k=3 cable=2 drive=4 speed=8.41 mm/s (142747 counts/s)",
                          "# slack: k=0 cable=1 drive=0 torque=4 permille_rated_torque: pushes",
                          "# slack: k=3 cable=3 drive=6 torque=-2 permille_rated_torque: near zero, a, b"]
    assert lines[4].startswith("k,T_1")
    back = parse_log(text, n=3)
    assert back.flags == FLAGS  # in order, text with its commas
    for attr in ("T", "dl", "dsigma"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(log, attr))
    assert format_log(back) == text


def test_flags_round_trip_through_a_file(tmp_path):
    write_log(_flagged(), tmp_path / "f.csv")
    assert read_log(tmp_path / "f.csv", n=3).flags == FLAGS


def test_flag_lines_anywhere_and_other_comments_ignored():
    lines = _lines()
    text = _text(["# a remark: k=3 is not a flag", lines[0], "#slack:k=2", "#  unsettled :  k = 5   moving  ",
                  lines[1], "# slack", "# Slack: k=1 not this kind", "# slack: k=12x no k"] + lines[2:])
    log = parse_log(text, n=3)
    assert log.flags == ((2, "slack", ""), (5, "unsettled", "moving"))
    for attr in ("T", "dl", "dsigma"):  # the rows as without any comment
        np.testing.assert_array_equal(getattr(log, attr), getattr(parse_log(_text(lines), n=3), attr))


@pytest.mark.parametrize("k", ["7", "99", "1" + "0" * 30])
def test_a_flag_of_a_row_the_log_has_not_is_refused_at_its_line(k):
    lines = _lines()
    _reject(_text([lines[0], f"# slack: k={k} cable=1"] + lines[1:]), match=r"slack flag k = .*not a row of the log "
            r"\(k = 0\.\.6\)", line=2)


@pytest.mark.parametrize("flag, match", [
    ((7, "slack", ""), "not a row"), ((-1, "slack", ""), "not a row"), ((True, "slack", ""), "not a row"),
    ((1, "loose", ""), "flag kind 'loose'"), ((1, "slack", 'say "x"'), "double quote"),
    ((1, "slack", "two\nlines"), "one line"), ((1, "slack", " padded"), "spaces at its ends"),
    ((1, "slack", "x" * 401), "at most 400"), ((1, "slack"), "a tuple"), ("slack", "a tuple")])
def test_bad_flags_are_refused(flag, match):
    with pytest.raises(LogError, match=match):
        _flagged(flags=(flag,))


def test_flags_follow_their_rows():
    from cdprlib.io.logs import with_start_as_set, without_start_set
    from cdprlib.io.sets import without_sets

    log = _flagged(flags=((0, "slack", "start"), (2, "unsettled", "two"), (5, "slack", "five")))
    aug = with_start_as_set(log)  # the start is rows 0 and 1: its flag marks both
    assert aug.flags == ((0, "slack", "start"), (1, "slack", "start"), (3, "unsettled", "two"), (6, "slack", "five"))
    assert without_start_set(aug).flags == log.flags
    less, keep = without_sets(log, [2, 4])
    assert keep == [1, 3, 5, 6] and less.flags == ((0, "slack", "start"), (3, "slack", "five"))
    assert MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, flags=[[1, "slack", "a list"]]).flags == (
        (1, "slack", "a list"),)


def test_a_large_log_is_read_within_three_times_its_size(tmp_path):
    """A log is read in two passes over its text, never as rows of strings: the peak of the
    allocations stays within 3 times the file (it was 12 times: a 242 MB log took 3 GB)."""
    import tracemalloc

    from cdprlib.io.logs import read_log

    rng = np.random.default_rng(0)
    lam = 20_000
    T = 40 + 40 * rng.random((lam + 1, 3))
    inc = rng.normal(0, 0.05, (lam + 1, 6))
    inc[0] = 0.0
    lines = ["# tension_unit: N", "k,T_1,T_2,T_3,dl_1,dl_2,dl_3,dsigma_1,dsigma_2,dsigma_3"]
    lines += [",".join([str(k)] + [repr(float(x)) for x in np.concatenate([T[k], inc[k]])]) for k in range(lam + 1)]
    path = tmp_path / "large.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    size = path.stat().st_size
    tracemalloc.start()
    try:
        log = read_log(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert log.lam == lam and np.array_equal(log.dl[1:], inc[1:, :3])
    assert peak < 3 * size, f"peak {peak / size:.1f} x the file"

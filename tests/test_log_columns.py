"""The measurement log's optional absolute readings: the inclinometer (roll, pitch, yaw_rel) and
the load cells (tau_i), read, written and carried through every transform of a log's sets;
and a stream's equilibria made into a log (cdprlib.io.stream.stream_to_log)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cdprlib.calibration.wiring import relabelled
from cdprlib.io.logs import (LogError, MeasurementLog, format_log, log_columns, parse_log, with_start_as_set,
                             without_start_set)
from cdprlib.io.sets import repeated_sets, without_sets
from cdprlib.io.stream import SampleStream, stream_to_log


def _log(rng, n=3, lam=5, **kw):
    inc = np.vstack([np.zeros((1, n)), rng.normal(0, 0.01, (lam, n))])
    return MeasurementLog(T=rng.uniform(10, 50, (lam + 1, n)), dl=inc, dsigma=2 * inc,
                          incl=rng.normal(0, 0.1, (lam + 1, 3)), tau=rng.uniform(10, 50, (lam + 1, n)), **kw)


def test_header_order_and_round_trip():
    rng = np.random.default_rng(1)
    log = _log(rng)
    text = format_log(log)
    assert text.splitlines()[1] == ",".join(log_columns(3, inclinometer=True, load_cell=True))
    assert text.splitlines()[1].endswith("dsigma_3,roll,pitch,yaw_rel,tau_1,tau_2,tau_3")
    back = parse_log(text)
    assert back.sensors == ("swivel", "length", "inclinometer", "load-cell")
    for name in ("T", "dl", "dsigma", "incl", "tau"):
        assert np.array_equal(getattr(back, name), getattr(log, name)), name


def test_columns_may_come_in_any_order():
    rng = np.random.default_rng(2)
    log = _log(rng)
    lines = format_log(log).splitlines()
    rows = [ln.split(",") for ln in lines[1:]]
    order = list(reversed(range(len(rows[0]))))
    text = "\n".join([lines[0]] + [",".join(r[j] for j in order) for r in rows]) + "\n"
    back = parse_log(text)
    assert np.array_equal(back.incl, log.incl) and np.array_equal(back.tau, log.tau)


@pytest.mark.parametrize("drop", ["pitch", "yaw_rel", "tau_2"])
def test_a_group_comes_all_or_none(drop):
    rng = np.random.default_rng(3)
    lines = format_log(_log(rng)).splitlines()
    header = lines[1].split(",")
    j = header.index(drop)
    text = "\n".join([lines[0]] + [",".join(x for i, x in enumerate(ln.split(",")) if i != j) for ln in lines[1:]])
    with pytest.raises(LogError, match=f"missing column.*{drop}|{drop}.*missing"):
        parse_log(text)


def test_non_finite_reading_names_its_column():
    rng = np.random.default_rng(4)
    log = _log(rng)
    incl = np.array(log.incl)
    incl[2, 1] = np.nan
    with pytest.raises(LogError, match="pitch"):
        MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, incl=incl)
    with pytest.raises(LogError, match="tau must have shape"):
        MeasurementLog(T=log.T, dl=log.dl, dsigma=log.dsigma, tau=np.ones((log.lam + 1, 2)))


def test_transforms_carry_the_readings():
    rng = np.random.default_rng(5)
    log = _log(rng, flags=((2, "unsettled", "cable=1"),))
    two = with_start_as_set(log)
    assert np.array_equal(two.incl[1], log.incl[0]) and np.array_equal(two.tau[2:], log.tau[1:])
    back = without_start_set(two)
    assert np.array_equal(back.incl, log.incl) and np.array_equal(back.tau, log.tau)
    fewer, keep = without_sets(log, [2, 4])
    assert keep == [1, 3, 5] and np.array_equal(fewer.tau, log.tau[[0, 1, 3, 5]])
    moved = relabelled(log, [2, 0, 1])
    assert np.array_equal(moved.tau[:, [2, 0, 1]], log.tau) and np.array_equal(moved.incl, log.incl)
    copy = MeasurementLog(T=np.vstack([log.T, log.T[-1:]]), dl=np.vstack([log.dl, log.dl[-1:]]),
                          dsigma=np.vstack([log.dsigma, log.dsigma[-1:]]), incl=np.vstack([log.incl, log.incl[-1:]]),
                          tau=np.vstack([log.tau, log.tau[-1:] + 1.0]))
    assert repeated_sets(copy) == []  # the load cells differ: no copy


def test_stream_to_log_picks_and_windows():
    rng = np.random.default_rng(6)
    N, n = 80, 4
    stream = SampleStream(t=np.arange(N) * 0.1, setpoint=rng.uniform(10, 20, (N, n)),
                          length=rng.normal(size=(N, n)), swivel=rng.normal(size=(N, n)),
                          incl=rng.normal(size=(N, 3)), tau=rng.uniform(10, 20, (N, n)), source="s")
    picks = np.array([5, 20, 40, 60, 75])
    log = stream_to_log(stream, picks)
    assert log.lam == 4 and log.source == "s"
    np.testing.assert_array_equal(log.dl, stream.length[picks] - stream.length[5])
    np.testing.assert_array_equal(log.T, stream.setpoint[picks])
    np.testing.assert_array_equal(log.incl, stream.incl[picks])
    windows = np.stack([picks - 3, picks + 1], axis=1)
    avg = stream_to_log(stream, picks, windows)
    np.testing.assert_allclose(avg.tau[2], stream.tau[37:41].mean(axis=0))
    np.testing.assert_allclose(avg.dsigma[3], stream.swivel[57:61].mean(axis=0) - stream.swivel[2:6].mean(axis=0))
    with pytest.raises(ValueError, match="sample indices"):
        stream_to_log(stream, [0, 80])
    with pytest.raises(ValueError, match="windows"):
        stream_to_log(stream, picks, windows[:, ::-1])


def test_stream_to_log_takes_readings_computed_already():
    """``values`` (e.g. a Detection's readings) stand for the reading at the picks or over the windows."""
    rng = np.random.default_rng(7)
    N, n = 60, 3
    stream = SampleStream(t=np.arange(N) * 0.1, setpoint=rng.uniform(10, 20, (N, n)),
                          length=rng.normal(size=(N, n)), swivel=rng.normal(size=(N, n)),
                          incl=rng.normal(size=(N, 3)), tau=None)
    picks = np.array([4, 20, 41, 55])
    windows = np.stack([picks - 3, picks + 1], axis=1)
    means = {name: None if getattr(stream, name) is None else
             np.array([getattr(stream, name)[i:j].mean(axis=0) for i, j in windows])
             for name in ("length", "swivel", "tau", "incl")}
    given = stream_to_log(stream, picks, values=SimpleNamespace(**means))
    assert format_log(given) == format_log(stream_to_log(stream, picks, windows))
    with pytest.raises(ValueError, match="windows goes with no values"):
        stream_to_log(stream, picks, windows, values=SimpleNamespace(**means))
    with pytest.raises(ValueError, match="values.tau"):
        stream_to_log(stream, picks, values=SimpleNamespace(**dict(means, tau=np.zeros((4, n)))))
    with pytest.raises(ValueError, match=r"values.incl must have shape \(4, 3\)"):
        stream_to_log(stream, picks, values=SimpleNamespace(**dict(means, incl=means["incl"][:3])))


def test_stream_rejects_bad_input():
    with pytest.raises(LogError, match="increase strictly"):
        SampleStream(t=[0.0, 0.1, 0.1], setpoint=np.ones((3, 2)), length=np.zeros((3, 2)), swivel=None)
    with pytest.raises(LogError, match="not finite.*sample 1"):
        SampleStream(t=[0.0, 0.1, 0.2], setpoint=np.ones((3, 2)), length=[[0, 0], [np.nan, 0], [0, 0]], swivel=None)
    with pytest.raises(LogError, match="incl must have shape"):
        SampleStream(t=[0.0, 0.1], setpoint=np.ones((2, 2)), length=None, swivel=np.zeros((2, 2)), incl=np.zeros((2, 2)))
    with pytest.raises(LogError, match="lengths or the swivel"):
        SampleStream(t=[0.0, 0.1], setpoint=np.ones((2, 2)), length=None, swivel=None)

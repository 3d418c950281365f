"""Checks of the data that name a likely cause: copied sets, and estimated parameters no robot has.

* A copied set (the same equilibrium logged twice, or a stretch of the log written again)
  is found, reported (``repeated_sets``) and left out of the fit, so that it does not
  shrink the uncertainty; a set that only returns to an earlier set-point is no copy.
* Each parameter group has a plausible range; an estimate outside it is
  ``implausible_parameter`` (exit status 3), and the range can be changed.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from cdprlib.acquisition import simulate_acquisition
from cdprlib.calibration import calibrate
from cdprlib.calibration.blocks import swivel_axis, winch_scale
from cdprlib.calibration.blocks.swivel_axis import tilted_frames
from cdprlib.calibration.evidence import PLAUSIBLE, implausible_parameters, plausible_limits
from cdprlib.cli import main
from cdprlib.io.logs import MeasurementLog, write_log
from cdprlib.io.sets import repeated_sets
from cdprlib.noise import MeasurementModel
from conftest import PAPER_ROBOT, T0, TM

NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)


@pytest.fixture(scope="module")
def noisy(paper_robot):
    """The Sec. 5.1 acquisition at lam = 60 with the default noise (0.1 mm, 1 mrad)."""
    return simulate_acquisition(paper_robot, T0, TM, 60, model=NOISE, seed=3)


def _rows(log, rows):
    def take(a):
        return None if a is None else np.asarray(a)[rows]
    return MeasurementLog(T=take(log.T), dl=take(log.dl), dsigma=take(log.dsigma), acc=take(log.acc),
                          tension_unit=log.tension_unit)


# ------------------------------------------------------------------ copied sets

def test_each_set_logged_twenty_times_is_found(noisy):
    log = noisy.to_log()
    copied = _rows(log, [0] + [k for k in range(1, 61) for _ in range(20)])
    groups = repeated_sets(copied)
    assert len(groups) == 60
    assert groups[0] == tuple(range(1, 21)) and groups[-1] == tuple(range(1181, 1201))


def test_a_log_written_twice_is_found(noisy):
    log = noisy.to_log()
    twice = _rows(log, [0] + list(range(1, 61)) * 2)
    groups = repeated_sets(twice)
    assert groups == [(k, k + 60) for k in range(1, 61)]


def test_returns_to_a_set_point_are_no_copies(paper_robot, noisy):
    """The schedule of Sec. 4 returns to every set-point on the way down; with quantized
    encoders and no other noise the readings there are the same counts: not copies."""
    quantized = simulate_acquisition(paper_robot, T0, TM, 60,
                                     model=MeasurementModel(quantize=True, drum_radius=0.03), seed=3).to_log()
    cols = np.hstack([quantized.T, quantized.dl, quantized.dsigma])[1:]
    assert len({row.tobytes() for row in cols}) < 60  # the same readings do come back ...
    assert repeated_sets(quantized) == []  # ... and are no copies
    assert repeated_sets(noisy.to_log()) == []
    assert repeated_sets(simulate_acquisition(paper_robot, T0, TM, 60).to_log()) == []


def test_copies_do_not_shrink_the_uncertainty(paper_robot, noisy):
    log = noisy.to_log()
    plain = calibrate(paper_robot, log, noise=NOISE)
    assert plain.answered and plain.checks_failed == [] and plain.repeated_sets == []
    copied = _rows(log, [0] + [k for k in range(1, 61) for _ in range(20)])
    res = calibrate(paper_robot, copied, noise=NOISE)
    assert res.answered and "repeated_sets" in res.checks_failed
    np.testing.assert_allclose(res.p0_std, plain.p0_std, rtol=1e-9)  # not 1/sqrt(20) of it
    np.testing.assert_allclose(res.p0, plain.p0, rtol=0, atol=1e-10)
    assert res.set_numbers == [1 + 20 * j for j in range(60)] and len(res.poses) == 60
    assert "copies" in res.message
    doc = res.to_json()
    assert doc["repeated_sets"][0] == list(range(1, 21)) and "repeated_sets" in doc["checks_failed"]


def test_copies_with_a_rebuilt_schedule(paper_robot, noisy):
    """With guess_T0 the schedule of Sec. 4 is rebuilt for the whole log, then the copies are left out."""
    log = noisy.to_log()
    twice = _rows(log, [0] + [k for k in range(1, 61) for _ in range(2)])
    res = calibrate(paper_robot, twice, guess_T0=[46.6, 23.9, 32.6], noise=NOISE)
    assert res.answered and res.checks_failed == ["repeated_sets"], res.message
    np.testing.assert_allclose(res.p0, calibrate(paper_robot, log, guess_T0=[46.6, 23.9, 32.6], noise=NOISE).p0,
                               rtol=0, atol=1e-9)


def test_cli_copied_sets_exit_3_with_their_numbers(paper_robot, noisy, tmp_path, capsys):
    log = noisy.to_log()
    path = tmp_path / "copied.csv"
    write_log(_rows(log, [0] + [k for k in range(1, 61) for _ in range(3)]), path)
    args = ["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--json", "--sigma-length", "1e-4",
            "--sigma-swivel", "1e-3"]
    assert main(args) == 3
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert doc["checks_failed"] == ["repeated_sets"] and doc["p0"] is not None
    assert doc["set_numbers"] == [1 + 3 * j for j in range(60)]
    assert "REPEATED SETS" in out.err
    # with --exclude, set_numbers are the log's own numbers
    assert main(args + ["--exclude", "1", "2"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["set_numbers"][:2] == [3, 4] and doc["set_numbers"][2] == 7


# ------------------------------------------------------------------ plausible parameters

def test_swivel_tilt_is_the_angle_between_the_axes(paper_robot):
    rng = np.random.default_rng(0)
    tilts = rng.uniform(-0.3, 0.3, 6)
    k_true = tilted_frames(paper_robot.frames, tilts)[:, 2]
    k_nom = np.asarray(paper_robot.frames)[:, 2]
    angle = np.arccos(np.clip(np.sum(k_true * k_nom, axis=1), -1, 1))
    np.testing.assert_allclose(swivel_axis.deviation(tilts), angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(winch_scale.deviation([0.9, 1.0, 1.07]), [0.1, 0.0, 0.07], atol=1e-15)


def test_plausible_limits_checked():
    assert plausible_limits() == PLAUSIBLE == {"winch-scale": 0.05, "swivel-axis": math.radians(5), "swivel-torque": 0.1,
                                               "swivel-friction": 0.1, "load-cell-offset": 30.0,
                                               "inclinometer-mount": math.radians(5)}
    assert plausible_limits({"winch-scale": 0.2})["winch-scale"] == 0.2
    for bad in ({"winch": 0.1}, {"winch-scale": 0.0}, {"winch-scale": math.nan}, {"swivel-axis": True}):
        with pytest.raises(ValueError, match="plausible"):
            plausible_limits(bad)
    notes = implausible_parameters({"winch-scale": np.array([1.0, 0.83, np.nan])}, plausible_limits())
    assert len(notes) == 1 and "winch 2 factor 0.83 (-17.0 %)" in notes[0] and "winch 3" in notes[0]
    assert "absorbed something else" in notes[0]


def test_a_winch_factor_no_robot_has_is_implausible(paper_robot, tmp_path, capsys):
    """dl_1 logged 15 % short: the factor is found (it is in the data), and named implausible."""
    acq = simulate_acquisition(paper_robot, T0, TM, 60)
    dl = np.array(acq.dl)
    dl[:, 0] *= 0.85
    log = MeasurementLog(T=acq.T, dl=dl, dsigma=acq.dsigma)
    res = calibrate(paper_robot, log, estimate=["winch-scale"])
    assert res.answered and res.checks_failed == ["implausible_parameter"], res.message
    assert "winch 1 factor 1.176" in res.implausible[0] and res.to_json()["implausible"] == res.implausible
    assert calibrate(paper_robot, log, estimate=["winch-scale"], plausible={"winch-scale": 0.2}).checks_failed == []
    path = tmp_path / "short.csv"
    write_log(log, path)
    args = ["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--estimate", "winch-scale", "--json"]
    assert main(args) == 3
    out = capsys.readouterr()
    assert json.loads(out.out)["checks_failed"] == ["implausible_parameter"] and "IMPLAUSIBLE" in out.err
    assert main(args + ["--plausible", "winch-scale=0.2"]) == 0
    capsys.readouterr()
    for bad in ("winch-scale", "winch-scale=x", "axis=1", "winch-scale=-1"):
        assert main(args + ["--plausible", bad]) == 2
        assert "plausible" in capsys.readouterr().err


def test_a_swivel_tilt_beyond_the_range_is_implausible(paper_robot):
    """Swivel axes tilted by 4 degrees per angle (5.7 degrees between the axes): recovered, and
    implausible by default; plausible with --plausible swivel-axis=10deg."""
    tilts = np.radians(4.0) * np.array([1, 1, -1, 1, 1, -1], float)
    robot = dataclasses.replace(paper_robot, frames=tilted_frames(paper_robot.frames, tilts))
    log = simulate_acquisition(robot, T0, TM, 60).to_log()
    res = calibrate(paper_robot, log, estimate=["swivel-axis"])
    assert res.answered and res.checks_failed == ["implausible_parameter"], res.message
    np.testing.assert_allclose(res.parameters["swivel-axis"], tilts, atol=1e-6)
    assert "pulley 1 swivel axis tilted 5.65 deg" in res.implausible[0]
    ok = calibrate(paper_robot, log, estimate=["swivel-axis"], plausible={"swivel-axis": math.radians(10)})
    assert ok.checks_failed == []


# ------------------------------------------------------------------ failing fast

def test_a_crawling_solve_stops_at_the_iteration_limit(paper_robot, noisy):
    """Two cables' dl columns swapped: the solve crawled for 3,000 steps (15 s) to its evaluation
    limit; it stops at MAX_ITERATIONS steps, no answer. A clean log needs a handful."""
    from cdprlib.calibration.solver import MAX_ITERATIONS

    log = noisy.to_log()
    dl = np.array(log.dl)
    dl[:, [0, 1]] = dl[:, [1, 0]]
    res = calibrate(paper_robot, MeasurementLog(T=log.T, dl=dl, dsigma=log.dsigma), diagnostics=False)
    assert not res.answered and res.checks_failed == ["not_converged"]
    assert res.iterations == MAX_ITERATIONS and f"iteration limit ({MAX_ITERATIONS})" in res.message
    clean = calibrate(paper_robot, log)
    assert clean.answered and clean.iterations < 30


def test_a_loss_scale_that_makes_every_row_an_outlier_is_refused(paper_robot, noisy, tmp_path, capsys):
    from cdprlib.calibration.calibrate import LOSS_SCALE_MIN

    with pytest.raises(ValueError, match="f_scale"):
        calibrate(paper_robot, noisy.to_log(), loss="cauchy", f_scale=LOSS_SCALE_MIN / 2)
    path = tmp_path / "log.csv"
    write_log(noisy.to_log(), path)
    assert main(["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--loss", "cauchy",
                 "--loss-scale", "1e-6"]) == 2
    assert "--loss-scale must be a finite number >= 0.1" in capsys.readouterr().err


# ------------------------------------------------------------------ the wiring check

def _swapped(log, i, j):
    def swap(a):
        a = np.array(a)
        a[:, [i, j]] = a[:, [j, i]]
        return a
    return MeasurementLog(T=swap(log.T), dl=swap(log.dl), dsigma=swap(log.dsigma), tension_unit=log.tension_unit)


def test_relabelled_moves_a_cable_s_columns_together(noisy):
    from cdprlib.calibration.wiring import labellings, relabelled

    log = noisy.to_log()
    moved = relabelled(log, (1, 2, 0), flip_swivel=(False, True, False))
    np.testing.assert_array_equal(moved.dl[:, [1, 2, 0]], log.dl)  # log cable j is robot cable perm[j]
    np.testing.assert_array_equal(moved.T[:, [1, 2, 0]], log.T)
    np.testing.assert_array_equal(moved.dsigma[:, 1], -log.dsigma[:, 0])  # robot cable 2 = log cable 1, flipped
    assert len(list(labellings(3))) == 5 + 6 and len(list(labellings(4, swivel=False))) == 23 + 4
    with pytest.raises(ValueError, match="permutation"):
        relabelled(log, (0, 0, 1))


def test_the_wiring_check_names_a_swap_and_a_flipped_encoder(paper_robot, noisy, tmp_path, capsys):
    from cdprlib.calibration.wiring import wiring_check

    log = noisy.to_log()
    clean = wiring_check(paper_robot, log)
    assert clean.checks_failed == [] and clean.as_logged.success
    assert min(o.cost for o in clean.others) > 100 * clean.as_logged.cost
    swapped = wiring_check(paper_robot, _swapped(log, 0, 1))
    assert swapped.checks_failed == ["wiring"]
    assert swapped.better[0].label == "log cables 1..n are robot cables 2 1 3"
    assert swapped.better[0].cost < 1e-3 * swapped.as_logged.cost
    ds = np.array(log.dsigma)
    ds[:, 2] *= -1
    flipped = wiring_check(paper_robot, MeasurementLog(T=log.T, dl=log.dl, dsigma=ds))
    assert "wiring" in flipped.checks_failed and flipped.better[0].label == "swivel encoder 3 sign flipped"
    path = tmp_path / "swapped.csv"
    write_log(_swapped(log, 0, 1), path)
    assert main(["check-log", "--robot", str(PAPER_ROBOT), "--log", str(path), "--json"]) == 3
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert doc["better"][0] == "log cables 1..n are robot cables 2 1 3" and "wiring" in doc["checks_failed"]
    assert "WIRING" in out.err


def test_a_labelling_within_the_factor_is_ambiguous(paper_robot):
    """With the factor raised above the cost of a relabelling, the check calls the order ambiguous."""
    from cdprlib.calibration.wiring import wiring_check

    acq = simulate_acquisition(paper_robot, T0, TM, 60, model=NOISE, seed=5)
    check = wiring_check(paper_robot, acq.to_log(), factor=1e6)
    assert check.better == [] and "ambiguous_cable_order" in check.checks_failed
    with pytest.raises(ValueError, match="factor"):
        wiring_check(paper_robot, acq.to_log(), factor=1.0)


def test_calibrate_names_flagged_sets_among_the_worst_residuals(paper_robot, noisy):
    """A set flagged by the importer (a drive still moving) whose swivel reading is off by 50 mrad
    is named in the message; a flag on a quiet set is not."""
    log = noisy.to_log()
    ds = np.array(log.dsigma)
    ds[17, 1] += 0.05
    flags = ((17, "unsettled", "k=17 cable=2 speed=8.4 mm/s"), (40, "slack", "k=40 cable=1 torque=-3 permille"))
    res = calibrate(paper_robot, MeasurementLog(T=log.T, dl=log.dl, dsigma=ds, flags=flags), noise=NOISE)
    assert 17 in res.outliers
    assert "k = 17 (unsettled: k=17 cable=2 speed=8.4 mm/s)" in res.message
    assert "k = 40" not in res.message


# ------------------------------------------------------------------ the labelled corpus (a fast subset)

def test_a_corpus_subset_meets_the_targets(tmp_path):
    """experiments/trust_corpus.py on one seed of a few kinds: no exit 0 that is wrong, the
    clean logs exit 0, and each corruption exits non-zero."""
    import pandas as pd

    from conftest import ROOT

    sys_path = str(ROOT / "experiments")
    import sys

    sys.path.insert(0, sys_path)
    try:
        import trust_corpus
    finally:
        sys.path.remove(sys_path)
    assert trust_corpus.main(["--seeds", "1", "--search-seeds", "1", "--kinds",
                              "clean,swap_cables,copied,dsigma_deg,winch_short",
                              "--robots", "cablecon2019,random_2cables",
                              "--out", str(tmp_path), "--no-progress"]) == 0
    df = pd.read_csv(tmp_path / "trust_corpus.csv")
    meta = json.loads((tmp_path / "trust_corpus.meta.json").read_text())
    assert len(df) == 2 * 5 * 2 * 2 and set(df.guess) == {"eq29", "search"} and set(df.n) == {2, 3}
    assert meta["exit0_wrong"] == 0 and meta["clean_exit0_rate"] == 1.0
    assert (df[df.kind != "clean"].exit != 0).all()
    assert set(df[df.kind == "copied"].checks_failed) == {"repeated_sets"}


# ------------------------------------------------------------------ robust losses: the uncertainty against refits

def test_robust_p0_std_matches_the_spread_of_refits(paper_robot):
    """SIMULATED: 24 logs at the default noise, each with two swivel readings off by 20 mrad
    (20 sigma), fitted with the Cauchy loss: the reported p0_std (the covariance of the
    reweighted fit, the down-weighted rows with their weights) matches the spread of the
    refits' errors within a factor 1.6 on each position coordinate."""
    rng = np.random.default_rng(1)
    errors, stds = [], []
    for seed in range(24):
        acq = simulate_acquisition(paper_robot, T0, TM, 60, model=NOISE, seed=seed)
        log = acq.to_log()
        ds = np.array(log.dsigma)
        ds[rng.choice(np.arange(1, 61), 2, replace=False), rng.integers(0, 3, 2)] += 0.02
        res = calibrate(paper_robot, MeasurementLog(T=log.T, dl=log.dl, dsigma=ds), noise=NOISE, loss="cauchy")
        assert res.answered, res.message
        errors.append(res.p0[:3] - acq.p0[:3])
        stds.append(res.p0_std[:3])
    rmse = np.sqrt(np.mean(np.square(errors), axis=0))
    ratio = rmse / np.median(stds, axis=0)
    assert ((ratio > 1 / 1.6) & (ratio < 1.6)).all(), ratio

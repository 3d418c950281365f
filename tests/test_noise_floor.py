"""The noise floor from a log's near-repeated poses (cdprlib.calibration.evidence.noise_floor) and `--noise from-repeats`.

* a simulated log with known noise and repeated poses: the groups are the repeated set-points,
  and the pooled standard deviation is within its chi-square sampling range, on several seeds;
* a log without repeats, a noise-free one and one without swivel columns: no made-up number;
* the 2019 GRAB run: its five near-repeated poses, a length floor of a third of a millimetre
  (5000 times the winch encoder's resolution) and a swivel floor below one pulley count;
* the grouping against its definition on random points, and its speed;
* the command: the JSON's ``noise_floor``, the declared noise of ``--noise from-repeats``, exit 2.
"""

import json
import math
import time

import numpy as np
import pytest
import scipy.stats

import cdprlib.calibration
from cdprlib import load_robot
from cdprlib.acquisition import sensor_log, simulate_acquisition
from cdprlib.calibration.evidence import REPEAT_TOL, noise_floor
from cdprlib.calibration.evidence.noise_floor import MIN_DOF, near_repeats, reading_rows
from cdprlib.io.logs import MeasurementLog, read_log, with_start_as_set, write_log
from cdprlib.io.sets import without_sets
from conftest import PAPER_ROBOT, ROOT, T0, TM, run_cli

REAL = ROOT / "data" / "real" / "grab33_2019"
#: one count of the GRAB prototype's pulley encoders (2^18 counts per turn), rad
GRAB_COUNT = 2 * math.pi / 2 ** 18
#: the sets of the paper's schedule measured once more, as extra sets of the simulated log
DUPLICATED = [3, 6, 14, 18, 27, 30]
#: the noise of each reading in the simulated logs: m, and rad well below the tolerance
DL_STD, DSIGMA_STD = 5e-4, 1e-5


@pytest.fixture(scope="module")
def ideal():
    """The ideal acquisition of the paper's robot at lambda = 36 (Sec. 4: each level of a ramp is
    visited going up and coming down, and the start pose again after every ramp)."""
    return simulate_acquisition(load_robot(PAPER_ROBOT), T0, TM, 36)


def _noisy_repeats(acq, seed):
    """The log of ``acq`` with the sets DUPLICATED measured once more, every reading (the start's
    too) with Gaussian noise; an increment is a reading minus the start's reading."""
    rows = np.r_[np.arange(acq.lam + 1), DUPLICATED]
    rng = np.random.default_rng(seed)
    e_l = rng.normal(0.0, DL_STD, size=(rows.size, acq.n))
    e_s = rng.normal(0.0, DSIGMA_STD, size=(rows.size, acq.n))
    dl = (acq.l - acq.l[0])[rows] + e_l - e_l[0]
    ds = (acq.sigma - acq.sigma[0])[rows] + e_s - e_s[0]
    return MeasurementLog(T=acq.T[rows], dl=dl, dsigma=ds)


def _same_setpoint_groups(log):
    """The groups of rows with the same tension set-point, bit for bit: the same pose (the truth)."""
    groups = {}
    for k, row in enumerate(log.T):
        groups.setdefault(row.tobytes(), []).append(k)
    return sorted(tuple(g) for g in groups.values() if len(g) > 1)


def _chi2_range(nu, alpha=1e-3):
    """The central 1 - alpha range of s^2 / sigma^2 for a pooled variance s^2 on nu degrees of
    freedom of Gaussian noise: nu s^2 / sigma^2 is chi-square on nu."""
    return scipy.stats.chi2.ppf(alpha / 2, nu) / nu, scipy.stats.chi2.ppf(1 - alpha / 2, nu) / nu


# ------------------------------------------------------------------ simulated logs

@pytest.mark.parametrize("seed", range(5))
def test_the_pooled_std_recovers_the_known_noise(ideal, seed):
    log = _noisy_repeats(ideal, seed)
    floor = noise_floor(log)
    truth = _same_setpoint_groups(log)
    assert list(floor.groups) == truth
    assert floor.copies == ()
    # the schedule's 16 repeated poses (the start and its 3 returns; 5 levels of each of the 3 ramps, up and
    # down), 3 of them measured once more, and the 3 tops of the ramps (k = 6, 18, 30) measured twice
    assert floor.n_groups == 16 + 3 and floor.n_sets == 4 + 15 * 2 + 3 + 3 * 2
    nu = log.n * (floor.n_sets - floor.n_groups)
    assert floor.length.dof == floor.swivel.dof == nu == 72
    # each check holds with probability 0.999 when the estimator is right (10 checks: 1 % in all)
    lo, hi = _chi2_range(nu)
    assert lo <= (floor.length_std / DL_STD) ** 2 <= hi
    assert lo <= (floor.swivel_std / DSIGMA_STD) ** 2 <= hi
    noise = floor.to_noise()
    assert (noise.dl_std, noise.dsigma_std, noise.acc_std) == (floor.length_std, floor.swivel_std, 0.0)


def test_the_per_cable_floors_and_ranges(ideal):
    floor = noise_floor(_noisy_repeats(ideal, 7))
    nu = floor.dof
    lo, hi = _chi2_range(nu)
    for s, sd in ((floor.length, DL_STD), (floor.swivel, DSIGMA_STD)):
        assert len(s.column_std) == len(s.max_range) == 3
        assert all(lo <= (v / sd) ** 2 <= hi for v in s.column_std)
        assert all(0 < r < 8 * sd for r in s.max_range)  # the range of 2-4 normal draws: P(> 8 sd) < 1e-5
        # pooled over the cables = the mean of the per-cable variances (same dof each)
        assert s.std == pytest.approx(math.sqrt(np.mean(np.square(s.column_std))), rel=1e-12)


def test_a_log_without_repeats_has_no_floor(ideal):
    m = ideal.lam // 6  # the sets of one ramp: m up, m down; keep the way up only
    down = [k for j in range(3) for k in range(2 * m * j + m + 1, 2 * m * (j + 1) + 1)]
    log, _ = without_sets(ideal.to_log(), down)
    floor = noise_floor(log)
    assert floor.groups == () and floor.n_groups == floor.n_sets == floor.dof == 0
    for s in (floor.swivel, floor.length):
        assert s.std is None and s.column_std is None and s.max_range is None and s.dof == 0
    d = floor.to_dict()
    json.dumps(d, allow_nan=False)  # no NaN, no infinity
    assert d["groups"] == [] and d["length"]["std"] is None and d["accelerometer"] is None
    with pytest.raises(ValueError, match="no near-repeated poses"):
        floor.to_noise()


def test_too_few_repeats_give_none_not_a_number(ideal):
    log, _ = without_sets(ideal.to_log(), [k for k in range(1, ideal.lam + 1) if k not in (1, 11, 2)])
    floor = noise_floor(log)  # sets 1 and 11 (renumbered 1, 3) repeat one pose: 1 dof per cable, 3 in all
    assert floor.groups == ((1, 3),) and floor.dof == 1
    assert floor.length.std is not None and floor.length.dof == 3 >= MIN_DOF
    assert floor.length.column_std is None  # 1 degree of freedom per cable
    one_cable = MeasurementLog(T=log.T[:, :1], dl=log.dl[:, :1], dsigma=log.dsigma[:, :1])
    f1 = noise_floor(one_cable)
    assert f1.dof == 1 and f1.length.std is None and f1.swivel.std is None
    with pytest.raises(ValueError, match="too few repeats.*1 degree"):
        f1.to_noise()


def test_a_noise_free_log_and_one_without_swivels(ideal):
    log = ideal.to_log()
    floor = noise_floor(log)
    assert floor.n_groups == 16 and floor.length_std < 1e-11  # the continuation's rounding
    with pytest.raises(ValueError, match="outside"):  # no sensor is that quiet: not declared
        floor.to_noise()
    assert noise_floor(MeasurementLog(T=log.T, dl=log.dl, dsigma=None)) is None
    zero = MeasurementLog(T=log.T, dl=np.round(log.dl, 9), dsigma=np.round(log.dsigma, 9))
    with pytest.raises(ValueError, match="agree exactly"):
        noise_floor(zero).to_noise()


def test_the_accelerometer_floor(ideal):
    log = sensor_log(ideal, load_robot(PAPER_ROBOT), acc_std=1e-2, seed=4)  # noise on every reading, k = 0 too
    floor = noise_floor(log)
    assert floor.n_groups == 16 and floor.accelerometer.dof == 3 * floor.dof == 54
    lo, hi = _chi2_range(floor.accelerometer.dof)
    assert lo <= (floor.accelerometer.std / 1e-2) ** 2 <= hi
    noise = floor.to_noise(("accelerometer",))
    assert (noise.acc_std, noise.dl_std, noise.dsigma_std) == (floor.accelerometer.std, 0.0, 0.0)
    with pytest.raises(ValueError, match="outside"):  # the encoders are noise-free in this log
        floor.to_noise(("swivel", "length", "accelerometer"))
    assert floor.accelerometer.to_dict()["unit"] == "m/s^2"


def test_copies_are_one_reading(ideal):
    log = with_start_as_set(_noisy_repeats(ideal, 0))  # row 1 repeats row 0: the start counted as a set
    assert list(reading_rows(log)) == [0] + list(range(2, log.lam + 1))
    floor = noise_floor(log)
    assert floor.copies == (1,) and floor.groups[0] == (0, 13, 25, 37)  # the start and its returns, k + 1
    base = noise_floor(_noisy_repeats(ideal, 0))
    assert floor.length_std == base.length_std and floor.dof == base.dof
    copied = MeasurementLog(T=np.vstack([log.T, log.T[-1:]]), dl=np.vstack([log.dl, log.dl[-1:]]),
                            dsigma=np.vstack([log.dsigma, log.dsigma[-1:]]))  # the last set logged twice
    assert noise_floor(copied).copies == (1, log.lam + 1) and noise_floor(copied).dof == base.dof


def test_bad_tolerances_are_refused(ideal):
    for tol in (0.0, -1e-4, math.nan, math.inf, True, "1e-4"):
        with pytest.raises(ValueError, match="swivel_tol"):
            noise_floor(ideal.to_log(), tol)


# ------------------------------------------------------------------ the grouping

def _components(x, tol):
    """Brute force: the connected components of 'within tol in every column'."""
    near = (np.abs(x[:, None] - x[None]) <= tol).all(axis=2)
    label = -np.ones(len(x), int)
    for i in range(len(x)):
        if label[i] < 0:
            todo, label[i] = [i], i
            while todo:
                for v in np.flatnonzero(near[todo.pop()] & (label < 0)):
                    label[v] = i
                    todo.append(v)
    return label


def test_the_groups_follow_their_definition():
    rng = np.random.default_rng(0)
    tol = 1e-4
    for _ in range(300):
        N, c = int(rng.integers(1, 50)), int(rng.integers(1, 4))
        x = rng.integers(0, 6, size=(N, c)) * 1e-4 + rng.normal(0.0, 3e-5, size=(N, c))
        groups, label = near_repeats(x, tol), _components(x, tol)
        rows = np.concatenate(groups) if groups else np.zeros(0, int)
        assert rows.size == np.unique(rows).size  # disjoint
        assert [int(g[0]) for g in groups] == sorted(int(g[0]) for g in groups)
        for g in groups:  # every two members agree, all in one linked chain
            assert g.size >= 2 and (np.diff(g) > 0).all()
            assert (np.ptp(x[g], axis=0) <= tol).all() and np.unique(label[g]).size == 1
        for root in np.unique(label):  # a chain within the tolerance is one group, whole
            m = np.flatnonzero(label == root)
            if m.size > 1 and (np.ptp(x[m], axis=0) <= tol).all():
                assert any(np.array_equal(m, g) for g in groups)


def test_a_drifting_chain_is_cut():
    x = (np.arange(5) * 0.6e-4)[:, None]  # a pose that creeps by 0.6 tol a set: linked, 2.4 tol end to end
    groups = near_repeats(x, 1e-4)
    assert all(np.ptp(x[g]) <= 1e-4 for g in groups) and sum(g.size for g in groups) >= 4


def test_thousands_of_sets_take_milliseconds():
    rng = np.random.default_rng(1)
    lam = 3000
    poses = rng.uniform(-0.5, 0.5, size=(lam // 2, 3))
    ds = np.vstack([np.zeros((1, 3)), poses, poses]) + rng.normal(0.0, 1e-5, size=(lam + 1, 3))
    ds[0] = 0.0
    dl = rng.normal(0.0, 1e-3, size=(lam + 1, 3))
    dl[0] = 0.0
    log = MeasurementLog(T=np.full((lam + 1, 3), 40.0), dl=dl, dsigma=ds)
    noise_floor(log)
    t = time.perf_counter()
    floor = noise_floor(log)
    elapsed = time.perf_counter() - t
    assert floor.n_groups == lam // 2
    assert elapsed < 0.5, elapsed  # measured: 8 ms (1500 groups); an O(lam^2) Python loop takes seconds


# ------------------------------------------------------------------ the real run

@pytest.fixture(scope="module")
def grab():
    return read_log(REAL / "grab33_log.csv")


def test_the_real_run(grab):
    """The GRAB run: 5 near-repeated poses; the lengths repeat to a third of a millimetre, the swivels to a count.

    Measured: pooled length floor 0.313 mm on 45 degrees of freedom, 0.54 mm on cable 2, whose
    increments at the pose of sets 14-21 span 1.55 mm (the cable paid out as its torque was
    stepped back down, while no pulley moved more than one count); the other cables 0.02 mm.
    Swivel floor 1.2e-5 rad (half a count), largest range 3 counts (sets 5-8, cable 3).
    """
    floor = noise_floor(grab)
    assert floor.groups == ((0, 2), (5, 6, 7, 8), (9, 10, 11), (14, 15, 16, 17, 18, 19, 20, 21), (23, 24, 25))
    assert floor.copies == (1,)  # row 1 is the start again (the importer's default reading)
    assert floor.dof == 15 and floor.length.dof == 45
    encoder = 5.9936e-8  # m of cable per winch count (data/real/grab33_2019/README.md)
    assert 2e-4 < floor.length_std < 5e-4  # 0.313 mm: of the order of a millimetre, not of a count
    assert floor.length_std > 3000 * encoder
    assert 1.5e-3 < floor.length.max_range[1] < 1.6e-3 and max(floor.length.column_std) == floor.length.column_std[1]
    assert floor.swivel_std < GRAB_COUNT and floor.swivel_std < floor.length_std / 10
    assert max(floor.swivel.max_range) <= 3 * GRAB_COUNT + 2e-6  # the log's angles are rounded to 1e-6 rad
    noise = floor.to_noise()
    assert (noise.dl_std, noise.dsigma_std) == (floor.length_std, floor.swivel_std)


def test_the_real_run_groups_do_not_hang_on_the_tolerance(grab):
    """Any tolerance above the 3 counts within the groups and below the 7 counts to the nearest other set."""
    ref = noise_floor(grab).groups
    for counts in (3.5, 4.0, 5.0, 6.0, 6.9):
        assert noise_floor(grab, counts * GRAB_COUNT).groups == ref
    assert REPEAT_TOL / GRAB_COUNT == pytest.approx(4.17, abs=0.01)
    assert noise_floor(grab, 8 * GRAB_COUNT).groups != ref  # set 26 joins 23-25


# ------------------------------------------------------------------ the command

run = run_cli


def test_cli_from_repeats_on_the_real_run(capsys, monkeypatch):
    declared = []
    real = cdprlib.calibration.calibrate

    def spy(*args, **kwargs):
        declared.append(kwargs["noise"])
        return real(*args, **kwargs)

    monkeypatch.setattr(cdprlib.calibration, "calibrate", spy)
    code, out, err = run(capsys, "calibrate", "--robot", REAL / "grab33.toml", "--log", REAL / "grab33_log.csv",
                         "--guess", "search", "--noise", "from-repeats", "--json")
    d = json.loads(out)
    floor = d["noise_floor"]
    assert code == 3 and d["answered"] and d["checks_failed"] == ["inconsistent"]  # the model error is far larger
    assert len(floor["groups"]) == 5 and floor["copies"] == [1] and floor["swivel_tol"] == REPEAT_TOL
    assert (declared[0].dl_std, declared[0].dsigma_std) == (floor["length"]["std"], floor["swivel"]["std"])
    assert "noise floor from 5 near-repeated pose(s)" in err


def test_cli_json_always_has_the_floor(capsys, tmp_path, ideal):
    path = tmp_path / "log.csv"
    write_log(_noisy_repeats(ideal, 0), path)
    code, out, _ = run(capsys, "calibrate", "--robot", PAPER_ROBOT, "--log", path, "--json")
    d = json.loads(out)
    assert code in (0, 3) and d["noise_floor"]["n_groups"] == 19 and d["noise_floor"]["accelerometer"] is None
    no_swivels = tmp_path / "no_swivels.csv"  # lengths and an accelerometer: no repeats can be told
    write_log(sensor_log(ideal, load_robot(PAPER_ROBOT), sensors=("length", "accelerometer"), acc_std=1e-2),
              no_swivels)
    code, out, err = run(capsys, "calibrate", "--robot", PAPER_ROBOT, "--log", no_swivels, "--json")
    assert code in (0, 3) and json.loads(out)["noise_floor"] is None and "no swivel columns" in err


def test_cli_from_repeats_exits_2_without_repeats(capsys, tmp_path, ideal):
    m = ideal.lam // 6
    down = [k for j in range(3) for k in range(2 * m * j + m + 1, 2 * m * (j + 1) + 1)]
    path = tmp_path / "up.csv"
    write_log(without_sets(ideal.to_log(), down)[0], path)
    code, out, err = run(capsys, "calibrate", "--robot", PAPER_ROBOT, "--log", path, "--noise", "from-repeats",
                         "--json")
    assert (code, out) == (2, "")
    assert "no near-repeated poses" in err and "--sigma-length" in err and err.count("cdpr: error:") == 1
    swivel_free = tmp_path / "lengths.csv"
    log = ideal.to_log()
    write_log(MeasurementLog(T=log.T, dl=log.dl, dsigma=None), swivel_free)
    code, out, err = run(capsys, "calibrate", "--robot", PAPER_ROBOT, "--log", swivel_free, "--noise",
                         "from-repeats")
    assert (code, out) == (2, "") and "no swivel columns" in err


def test_cli_conflicting_options_exit_2(capsys, tmp_path, ideal):
    path = tmp_path / "log.csv"
    write_log(_noisy_repeats(ideal, 0), path)
    base = ["calibrate", "--robot", PAPER_ROBOT, "--log", path, "--json"]
    for extra in (["--sigma-length", "1e-3", "--sigma-swivel", "1e-3"], ["--sigma-swivel", "1e-3"],
                  ["--sigma-acc", "0.01"]):
        code, out, err = run(capsys, *base, "--noise", "from-repeats", *extra)
        assert (code, out) == (2, "")
        assert "--noise from-repeats" in err and extra[0] in err and "cannot go with" in err
    for tol in ("0", "-1e-4", "nan"):
        code, out, err = run(capsys, *base, "--repeat-tol", tol)
        assert (code, out) == (2, "") and "--repeat-tol" in err
    code, _, err = run(capsys, *base, "--noise", "from-the-data")
    assert code == 2 and "from-repeats" in err


def test_cli_help_says_what_it_does(capsys):
    code, out, _ = run(capsys, "calibrate", "--help")
    text = " ".join(out.split())
    assert code == 0 and "--noise {from-repeats}" in text and "near-repeated poses" in text
    assert "--repeat-tol RAD" in text and "noise_floor" in text

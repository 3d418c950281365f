"""The equilibrium detector (cdprlib.io.detect) on simulated streams (cdprlib.stream_simulation), a replayed real log, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import PAPER_ROBOT, ROOT, T0, TM
from strategies import make_random_robot
from cdprlib import load_robot
from cdprlib.acquisition import simulate_acquisition
from cdprlib.io.detect import HOLD_REL, Detection, detect_equilibria
from cdprlib.io.logerrors import LogError
from cdprlib.io.logs import read_log
from cdprlib.io.motion import find_plateaus, slope
from cdprlib.io.stream import SampleStream
from cdprlib.kinematics import inverse_kinematics
from cdprlib.stream_simulation import cosine_ramp, replay, simulate_stream

GRAB = ROOT / "data" / "real" / "grab33_2019"
SWING = (0.05, 2.0, 0.6)  # 5 % of the step, 2 s period, 0.6 s damping: settled 2 s into a 5 s hold


@pytest.fixture(scope="module")
def paper_acq():
    robot = load_robot(PAPER_ROBOT)
    return robot, simulate_acquisition(robot, T0, TM, 12)


def _sim(robot, acq, **kw):
    args = dict(oscillation=SWING, hold_s=5.0, cut_s=1.0, quantization=(1e-5, 2 * np.pi / 2**14),
                tau_noise=0.5, incl_noise=np.deg2rad(0.01), yaw_drift=1e-4)
    return simulate_stream(robot, acq.poses, acq.T, **(args | kw))


def _in_settled(truth, det) -> list[bool]:
    ranges = truth.settled_ranges()
    return [ranges[e.target] is not None and ranges[e.target][0] <= e.pick < ranges[e.target][1]
            for e in det.equilibria]


@pytest.mark.parametrize("mode", ["last", "mean"])
def test_paper_robot_one_equilibrium_per_configuration(paper_acq, mode):
    robot, acq = paper_acq
    stream, home, truth = _sim(robot, acq, homing=(acq.poses[0], 5.0))
    det = detect_equilibria(stream, targets=acq.T, mode=mode)
    assert [e.target for e in det.equilibria] == list(range(acq.T.shape[0]))
    assert all(e.status == "matched" and e.settled for e in det.equilibria)
    assert all(_in_settled(truth, det)) and det.unreached == () and det.unmatched == ()
    assert det.picks.dtype.kind == "i" and det.length.shape == (acq.T.shape[0], robot.n)
    # the equilibrium's lengths are those of the true pose to within the encoders' quantum and the residual motion
    true_l = inverse_kinematics(robot, truth.poses).l
    assert np.abs(det.length - true_l).max() < 5e-4
    assert home is not None and home.t[-1] < stream.t[0] and home.N == 50


def test_mean_mode_averages_the_window(paper_acq):
    robot, acq = paper_acq
    stream, _, _ = _sim(robot, acq, tau_noise=2.0)
    last = detect_equilibria(stream, targets=acq.T, mode="last")
    mean = detect_equilibria(stream, targets=acq.T, mode="mean")
    for e, tau in zip(mean.equilibria, mean.tau):
        s, t = e.window
        np.testing.assert_allclose(tau, stream.tau[s:t].mean(axis=0))
        assert e.pick == (s + t - 1) // 2
    # the load cells' noise (2 N) is averaged down by the window
    err_last = np.abs(last.tau - acq.T).mean()
    err_mean = np.abs(mean.tau - acq.T).mean()
    assert err_mean < 0.5 * err_last


def test_unsettled_and_saturated_configurations_are_reported(paper_acq):
    robot, acq = paper_acq
    stream, _, truth = _sim(robot, acq, unsettled=(3, 8), saturated=(6,))
    det = detect_equilibria(stream, targets=acq.T)
    by_target = {e.target: e for e in det.equilibria}
    assert sorted(by_target) == list(range(acq.T.shape[0]))
    assert [j for j, e in by_target.items() if not e.settled] == [3, 8]
    assert all(by_target[j].motion["length"] > 1.0 for j in (3, 8))  # mm/s, above the threshold
    assert by_target[6].status == "saturated" and by_target[6].settled
    (u,) = det.unreached
    short = 0.4 * np.abs(acq.T[6] - acq.T[5]).max()
    assert u.target == 6 and u.saturated is not None and u.distance == pytest.approx(short)
    assert by_target[6].distance == pytest.approx(short)
    text = "\n".join(det.lines())
    assert "UNSETTLED" in text and "target 6 never reached" in text and "saturated" in text
    json.dumps(det.to_dict())


def test_a_configuration_without_a_hold_is_unreached(paper_acq):
    robot, acq = paper_acq
    stream, _, truth = _sim(robot, acq)
    a, b = truth.holds[3]
    keep = np.r_[0:a - 20, b + 10:stream.N]  # configuration 3's hold and the ends of its ramps cut out
    cut = SampleStream(t=np.arange(keep.size) / 10.0, setpoint=stream.setpoint[keep], length=stream.length[keep],
                       swivel=stream.swivel[keep])
    det = detect_equilibria(cut, targets=acq.T)
    assert [e.target for e in det.equilibria] == [j for j in range(13) if j != 3]
    (u,) = det.unreached
    assert u.target == 3 and u.saturated is None and u.distance > 1.0


def test_explicit_picks_are_reported(paper_acq):
    robot, acq = paper_acq
    stream, _, truth = _sim(robot, acq)
    det0 = detect_equilibria(stream, targets=acq.T)
    moving = int(truth.holds[2][0] - 10)  # in the ramp before configuration 2
    early = int(truth.holds[4][0] + 2)  # in the hold of configuration 4, still settling
    det = detect_equilibria(stream, targets=acq.T, picks=[moving, early, *det0.picks[:2]])
    r = det.pick_reports
    assert r[0].equilibrium is None and r[0].motion["length"] > 1.0
    assert r[1].equilibrium == 4 and r[1].offset < 0 and not r[1].in_window and r[1].target == 4
    assert r[1].motion["length"] > r[2].motion["length"]
    assert r[2].offset == 0 and r[2].in_window and r[3].equilibrium == 1
    assert any(line.startswith("pick ") for line in det.lines())


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 5), K=st.integers(3, 7))
def test_random_robots(seed, n, K):
    rng = np.random.default_rng(seed)
    robot = make_random_robot(rng, n)
    poses = np.concatenate([rng.uniform(-0.3, 0.3, (K, 2)), rng.uniform(0.2, 0.8, (K, 1)),
                            rng.uniform(-0.15, 0.15, (K, 3))], axis=1)
    kin = inverse_kinematics(robot, poses, check=False)
    if not kin.valid.all():
        return
    T = rng.uniform(10.0, 100.0, (K, n))
    T[1:] = np.where(np.abs(T[1:] - T[:-1]).max(axis=1, keepdims=True) < 5.0, T[1:] + 20.0, T[1:])
    stream, _, truth = simulate_stream(robot, poses, T, oscillation=SWING, hold_s=5.0, seed=seed)
    det = detect_equilibria(stream, targets=T)
    assert [e.target for e in det.equilibria] == list(range(K))
    assert det.settled.all() and all(_in_settled(truth, det))
    # the same without targets: one plateau per configuration, in order
    bare = detect_equilibria(stream)
    np.testing.assert_array_equal(bare.picks, det.picks)
    assert {e.status for e in bare.equilibria} == {"plateau"}


def test_the_2019_replay_recovers_every_set():
    log = read_log(GRAB / "grab33_log.csv", robot=load_robot(GRAB / "grab33.toml"))
    stream, sets, holds = replay(log, oscillation=(0.05, 2.0, 0.6))
    assert stream.tension_unit == log.tension_unit != "N"
    assert sets.size == log.T.shape[0] - 1  # rows 0 and 1 of the log are the same set
    # hold_tol: half the log's resolution (1 per mille); the default band (1.8) merges sets 9/10 and 18/19,
    # whose logged torques (measured, not commanded) differ by 3 per mille or less
    det = detect_equilibria(stream, targets=log.T[sets], hold_tol=0.5, match_tol=0.5)
    assert [e.target for e in det.equilibria] == list(range(sets.size)) and det.settled.all()
    # every pick in its set's hold, or where the next ramp has moved the set-point by less than a
    # tenth of the band (two sets there differ by 3 per mille: the cosine's first samples)
    assert all(a <= e.pick < b or np.abs(stream.setpoint[e.pick] - log.T[k]).max() <= 0.05
               for e, (a, b), k in zip(det.equilibria, holds, sets))
    np.testing.assert_allclose(det.length, log.dl[sets], atol=1e-5)
    # the default band is relative: 0.5 % of the torques' span, in their own unit; it merges the two pairs
    default = detect_equilibria(stream, targets=log.T[sets])
    assert default.thresholds["hold_tol"] == pytest.approx(HOLD_REL * np.ptp(log.T, axis=0).max())
    assert len(default.equilibria) == sets.size - 2 and len(default.unreached) == 2


def test_bad_input():
    t = np.arange(100) / 10.0
    sp = np.where(t[:, None] < 5.0, 40.0, 60.0) * np.ones((1, 3))
    length = np.ones((100, 3))
    with pytest.raises(LogError, match="length has a value that is not finite"):
        SampleStream(t=t, setpoint=sp, length=np.where(t[:, None] > 3, np.nan, length), swivel=None)
    ok = SampleStream(t=t, setpoint=sp, length=length, swivel=None)
    short = detect_equilibria(ok.window(0, 5))
    assert short.equilibria == () and "fewer than one plateau" in short.reason
    flat = detect_equilibria(SampleStream(t=t, setpoint=np.full((100, 3), 50.0), length=length, swivel=None))
    assert flat.equilibria == () and "never changes" in flat.reason and "nothing detected" in "\n".join(flat.lines())
    noisy = SampleStream(t=t, setpoint=40.0 + 10.0 * np.random.default_rng(0).random((100, 3)), length=length, swivel=None)
    assert "no plateau" in detect_equilibria(noisy).reason
    assert len(detect_equilibria(ok).equilibria) == 2
    with pytest.raises(TypeError):
        detect_equilibria({"t": t})
    with pytest.raises(ValueError, match="mode"):
        detect_equilibria(ok, mode="median")
    with pytest.raises(ValueError, match="targets"):
        detect_equilibria(ok, targets=np.ones((2, 4)))
    with pytest.raises(ValueError, match="picks"):
        detect_equilibria(ok, picks=[100])
    with pytest.raises(ValueError, match="length_rate"):
        detect_equilibria(ok, length_rate=-1.0)
    assert isinstance(detect_equilibria(ok), Detection)


def test_building_blocks():
    t = np.arange(50) / 10.0
    x = np.stack([3.0 * t, t**2], axis=1)
    s = slope(t, x, 5)
    np.testing.assert_allclose(s[:, 0], 3.0)
    np.testing.assert_allclose(s[2:-2, 1], 2 * t[2:-2], atol=1e-12)
    sp = np.concatenate([np.full(20, 1.0), np.linspace(1.0, 2.0, 10), np.full(20, 2.0)])[:, None]
    assert find_plateaus(sp, 0.01, 10) == [(0, 21), (29, 50)]
    assert cosine_ramp(-1.0) == 0.0 and cosine_ramp(0.5) == pytest.approx(0.5) and cosine_ramp(2.0) == 1.0


def test_simulation_arguments(paper_acq):
    robot, acq = paper_acq
    with pytest.raises(ValueError, match="unsettled"):
        simulate_stream(robot, acq.poses, acq.T, unsettled=(0,))
    with pytest.raises(ValueError, match="reach"):
        simulate_stream(robot, acq.poses, acq.T, saturated=(2,), reach=1.5)
    with pytest.raises(ValueError, match="shape"):
        simulate_stream(robot, acq.poses[:, :3], acq.T)

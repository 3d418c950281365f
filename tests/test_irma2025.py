"""The IRMA lab's 2025 formats (cdprlib.io.irma2025): synthetic MAT files and logs, every error, the real files.

The synthetic robot has the layout of the lab's model file with a geometry of its own. The
logs are written by format_irma_log_2025 from streams made with the model. The tests on
the real files run only when the environment variable IRMA4U_DATA names a folder holding
them (they are not distributed; cdprlib.io.irma2025 names their source).
"""

import json
import os
import pathlib

import numpy as np
import pytest
import scipy.io

from cdprlib.cli import main
from cdprlib.io.irma import IrmaFormatError
from cdprlib.io.irma2025 import (
    HOME_POSE,
    LOGGED_WINCH_RATIOS,
    MAX_SPREAD,
    WINCH_RATIO,
    format_irma_log_2025,
    home_references,
    read_irma_log_2025,
    read_irma_mat_robot,
)
from cdprlib.io.stream import SampleStream
from cdprlib.kinematics import dl_dp, inverse_kinematics
from cdprlib.robot import load_robot
from cdprlib.statics import external_wrench, reference_pose, tensions
from strategies import make_random_robot

SPLIT = (0, 1, 2, 5)  # x, y, z, psi: the controlled coordinates of the synthetic struct


# ----------------------------------------------------------------------------------------- the MAT file
def _cell(items):
    out = np.empty(len(items), dtype=object)
    for i, x in enumerate(items):
        out[i] = x
    return out


def _struct(**change):
    """A struct s like the lab's model file (its own numbers); ``change`` replaces top-level parts."""
    sx, sy = (1, 1, -1, -1), (-1, 1, 1, -1)
    pulleys = [{"Id": i + 1, "r": 0.025, "CableEnterPosition": np.array([1.0 * sx[i], 1.1 * sy[i], 1.8]),
                "FixedFrame": _cell([np.array([0, 0, -1]), np.array([0, sx[i], 0]), np.array([sx[i], 0, 0])])}
               for i in range(4)]
    s = {"DependencyVect": np.array([1, 1, 1, 0, 0, 1], dtype=np.uint8),
         "EndEffector": {"Platform": {"m": 10.0, "PtoG": np.array([0.0, 0.0, 0.15]),
                                      "InertialMatrix": np.diag([0.2, 0.1, 0.2]),
                                      "points": _cell([np.array([0.08 * sx[i], 0.08 * sy[i], 0.25])
                                                       for i in range(4)])}},
         "Trasmission": {"Cable": np.arange(1, 5), "Winch": np.arange(1, 5), "Pulley": _cell(pulleys)},
         "GlobalForces": {"Forces": np.zeros(6), "Points": np.zeros(6)},
         "LocalForces": {"Forces": np.zeros(3), "Points": np.zeros(3)},
         "GlobalMoments": np.zeros(3)}
    s.update(change)
    return s


def _mat(tmp_path, s=None, name="model.mat"):
    path = tmp_path / name
    scipy.io.savemat(path, {"s": _struct() if s is None else s})
    return path


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    path = _mat(tmp_path_factory.mktemp("mat"))
    robot, report = read_irma_mat_robot(path)
    return path, robot, report


def test_mat_robot_reads_the_struct(synthetic):
    path, robot, report = synthetic
    assert robot.n == 4 and robot.name == "model" and robot.mass == 10.0
    np.testing.assert_array_equal(robot.center_of_mass, [0, 0, 0.15])
    np.testing.assert_array_equal(robot.attachment[2], [-0.08, 0.08, 0.25])
    np.testing.assert_array_equal(robot.d[3], [-1.0, -1.1, 1.8])
    np.testing.assert_array_equal(robot.radius, [0.025] * 4)
    np.testing.assert_array_equal(robot.frames[2], [[0, 0, -1], [0, -1, 0], [-1, 0, 0]])
    np.testing.assert_array_equal(robot.gravity_vector, [0, 0, -9.81])
    assert report.gravity_assumed and report.controlled == SPLIT and report.frame_errors == (0.0,) * 4
    text = "\n".join(report.lines())
    for word in ("ASSUMED", "InertialMatrix", "DependencyVect", "GlobalForces", "(all zero)",
                 "transmission ratios: none"):
        assert word in text
    d = json.loads(json.dumps(report.to_dict()))
    assert d["gravity_assumed"] and d["controlled"] == list(SPLIT) and not d["warnings"]


def test_mat_robot_gravity_option(synthetic):
    path = synthetic[0]
    robot, report = read_irma_mat_robot(path, gravity=9.80665)
    np.testing.assert_array_equal(robot.gravity_vector, [0, 0, -9.80665])
    assert not report.gravity_assumed and "as given" in report.lines()[1]
    robot, _ = read_irma_mat_robot(path, gravity=[0.1, 0.0, -9.8])
    np.testing.assert_array_equal(robot.gravity_vector, [0.1, 0.0, -9.8])
    for bad in (0.0, -9.81, float("nan"), [0, 0], [0, 0, 0], True):
        with pytest.raises(IrmaFormatError, match="gravity"):
            read_irma_mat_robot(path, gravity=bad)


def test_mat_robot_nonzero_loads_are_a_warning(tmp_path):
    _, report = read_irma_mat_robot(_mat(tmp_path, _struct(GlobalMoments=np.array([0.0, 0.5, 0.0]))))
    assert report.warnings == ("GlobalMoments holds nonzero values, which the robot leaves out",)
    assert "(NONZERO)" in "\n".join(report.lines())


def _platform(**change):
    p = dict(_struct()["EndEffector"]["Platform"])
    p.update(change)
    return {"Platform": p}


def _pulley0(**change):
    t = _struct()["Trasmission"]
    pulleys = list(t["Pulley"])
    pulleys[0] = {**pulleys[0], **change}
    return {**t, "Pulley": _cell(pulleys)}


@pytest.mark.parametrize("s, field, message", [
    (_struct(EndEffector={"Platform": {k: v for k, v in _platform()["Platform"].items() if k != "PtoG"}}),
     "EndEffector.Platform.PtoG", "missing"),
    (_struct(EndEffector=_platform(PtoG=np.array([0.0, 0.1]))), "EndEffector.Platform.PtoG", "3 numbers"),
    (_struct(EndEffector=_platform(m=float("nan"))), "EndEffector.Platform.m", "finite"),
    (_struct(EndEffector=_platform(m="heavy")), "EndEffector.Platform.m", "number"),
    (_struct(EndEffector=_platform(points=_cell([np.zeros(3)] * 3))), "EndEffector.Platform.points",
     "3 attachment points for 4 pulleys"),
    (_struct(Trasmission=_pulley0(r=np.array([0.02, 0.03]))), "Trasmission.Pulley{1}.r", "number"),
    (_struct(Trasmission=_pulley0(CableEnterPosition=np.array([1.0, np.inf, 1.8]))),
     "Trasmission.Pulley{1}.CableEnterPosition", "finite"),
    (_struct(Trasmission=_pulley0(FixedFrame=_cell([np.array([0, 0, -1]), np.array([0, 1, 0]),
                                                    np.array([0.9, 0, 0])]))),
     "Trasmission.Pulley{1}.FixedFrame", "orthonormal"),
    (_struct(Trasmission=_pulley0(FixedFrame=_cell([np.array([0, 0, -1]), np.array([0, 1, 0])]))),
     "Trasmission.Pulley{1}.FixedFrame", "3 vectors"),
    (_struct(Trasmission={"Cable": np.arange(1, 5)}), "Trasmission.Pulley", "missing"),
])
def test_mat_robot_errors_name_the_field(tmp_path, s, field, message):
    with pytest.raises(IrmaFormatError, match=message) as exc:
        read_irma_mat_robot(_mat(tmp_path, s))
    assert exc.value.field == field and str(exc.value).startswith(str(tmp_path / "model.mat"))


def test_mat_robot_errors_of_the_file(tmp_path):
    text = tmp_path / "robot.toml"
    text.write_text("name = 'x'\n")
    scipy.io.savemat(tmp_path / "other.mat", {"x": np.zeros(3)})
    for path, message in ((tmp_path / "none.mat", "does not exist"), (tmp_path, "directory"),
                          (text, "not a MAT v5 file"), (tmp_path / "other.mat", "no struct 's'")):
        with pytest.raises(IrmaFormatError, match=message):
            read_irma_mat_robot(path)
    with pytest.raises(IrmaFormatError, match="the robot refuses it"):
        read_irma_mat_robot(_mat(tmp_path, _struct(EndEffector=_platform(m=-1.0))))


def test_cli_import_robot_irma_mat(synthetic, tmp_path, capsys):
    path = synthetic[0]
    out = tmp_path / "r.toml"
    assert main(["import-robot", "--format", "irma-mat", str(path), "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "ASSUMED" in cap.out and "robot file written" in cap.err
    robot = load_robot(out)
    np.testing.assert_array_equal(robot.d, synthetic[1].d)
    np.testing.assert_array_equal(robot.gravity_vector, [0, 0, -9.81])
    assert main(["import-robot", "--format", "irma-mat", str(path), "--out", str(out), "--gravity", "9.8",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["gravity_vector"] == [0, 0, -9.8]
    assert load_robot(out).gravity == 9.8
    assert main(["import-robot", "--format", "irma-mat", str(path), "--out", str(out), "--gravity", "0.1", "0",
                 "-9.8"]) == 0
    np.testing.assert_array_equal(load_robot(out).gravity_vector, [0.1, 0, -9.8])
    capsys.readouterr()
    for argv in (["--gravity", "1", "2"], ["--format", "irma-json"]):
        fmt = [] if "--format" in argv else ["--format", "irma-mat"]
        extra = ["--gravity", "9.8"] if "--format" in argv else []
        assert main(["import-robot", *fmt, str(path), "--out", str(tmp_path / "x.toml"), *argv, *extra]) == 2
        assert "--gravity" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()


# ------------------------------------------------------------------------------------------------ logs
def _streams(robot, rng, home_pose=HOME_POSE, n_home=20, n_exp=60, incl=True, t0=50.0):
    """(experiment, homing): the homing part at home_pose (zero-mean noise), the experiment along a path."""
    n = robot.n
    l_home, s_home = home_references(robot, home_pose)

    def zero_mean(shape, scale):
        x = rng.normal(0, scale, shape)
        return x - x.mean(axis=0)

    th = t0 + 0.1 * np.arange(n_home)
    home = SampleStream(t=th, setpoint=np.full((n_home, n), 55.0), length=l_home + zero_mean((n_home, n), 1e-6),
                        swivel=s_home + zero_mean((n_home, n), 1e-4), tau=40 + rng.normal(0, 1, (n_home, n)),
                        incl=zero_mean((n_home, 3), 1e-3) if incl else None)
    s = np.linspace(0, 1, n_exp)[:, None]
    poses = np.asarray(home_pose) + s * np.array([0.1, -0.05, 0.3, 0.02, -0.03, 0.05])
    kin = inverse_kinematics(robot, poses)
    te = th[-1] + 40.0 + 0.1 * np.arange(n_exp)
    angles = poses[:, 3:] + np.array([0, 0, 0.2])
    exp = SampleStream(t=te, setpoint=50 + 20 * s + rng.normal(0, 0.1, (n_exp, n)), length=kin.l, swivel=kin.sigma,
                       tau=45 + rng.normal(0, 2, (n_exp, n)), incl=angles if incl else None)
    return exp, home


@pytest.fixture(scope="module")
def written(synthetic, tmp_path_factory):
    robot = synthetic[1]
    exp, home = _streams(robot, np.random.default_rng(1))
    path = tmp_path_factory.mktemp("log") / "run.log"
    path.write_text(format_irma_log_2025(exp, home, robot, logged_ratios=LOGGED_WINCH_RATIOS, extras=True))
    return robot, exp, home, path


def _close(a, b, what):
    """The stream a read back equals b to the print precision of the format."""
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.length, b.length, rtol=0, atol=5e-8 if what == "counts" else 3e-6)
    np.testing.assert_allclose(a.swivel, b.swivel, rtol=0, atol=2e-6)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-5, atol=0)
    np.testing.assert_allclose(a.setpoint, b.setpoint, rtol=1e-5, atol=0)
    if b.incl is None:
        assert a.incl is None
    else:
        np.testing.assert_allclose(a.incl, b.incl, rtol=0, atol=5e-6)


def test_log_round_trip(written):
    robot, exp, home, path = written
    e, h, report = read_irma_log_2025(path, robot, split=SPLIT)
    _close(e, exp, "counts")
    _close(h, home, "counts")
    assert e.sensors == ("swivel", "length", "load-cell", "inclinometer") and e.source == str(path)
    assert (report.n_homing, report.n_experiment) == (20, 60)
    assert report.lines_by_type == {3: 320, 5: 80, 6: 60} and report.n_lines == 460
    assert report.gap == pytest.approx(40.0) and report.first_experiment_line == 101
    assert report.dt_median == pytest.approx((0.1, 0.1)) and report.max_spread == 0.0
    assert report.op_modes == {"homing": {9: 80}, "experiment": {9: 240}}
    assert report.states == {"homing": {0: 80}, "experiment": {1: 240}}
    assert report.extras_all_zero and report.extras_lines == 60 and not report.warnings
    np.testing.assert_allclose(report.inferred_ratios, LOGGED_WINCH_RATIOS, rtol=1e-5)
    np.testing.assert_allclose(report.scale_factors, WINCH_RATIO / np.array(LOGGED_WINCH_RATIOS), rtol=1e-5)
    kin = inverse_kinematics(robot, np.array(HOME_POSE))
    np.testing.assert_allclose(report.home_model_tensions, tensions(robot, kin, split=SPLIT), rtol=1e-12)
    np.testing.assert_allclose(report.home_load_cells, home.tau.mean(axis=0), rtol=1e-5)
    text = "\n".join(report.lines())
    for word in ("20 samples", "60 samples", "all zero", "ASSUMED", "motor_position x winch_ratio", "0.97"):
        assert word in text, word
    assert json.loads(json.dumps(report.to_dict()))["n_experiment"] == 60


def test_log_options(written):
    robot, exp, home, path = written
    # the lab's way: the counts from cable_length / the controller's ratios (print precision of cable_length)
    e, _, report = read_irma_log_2025(path, robot, logged_ratios=LOGGED_WINCH_RATIOS)
    _close(e, exp, "cable_length")
    assert report.length_from == "cable_length / logged_ratios x winch_ratio"
    # no correction: the controller's lengths, referenced the same way, scale the changes by logged / winch ratio
    e, h, report = read_irma_log_2025(path, robot, correct_winch_ratio=False)
    l_home, _ = home_references(robot)
    scale = np.array(LOGGED_WINCH_RATIOS) / WINCH_RATIO
    np.testing.assert_allclose(e.length, l_home + (exp.length - l_home) * scale, atol=3e-6)
    assert not report.correct_winch_ratio and "no correction" in report.length_from
    # another winch ratio scales the length changes
    e, _, report = read_irma_log_2025(path, robot, winch_ratio=2 * WINCH_RATIO)
    np.testing.assert_allclose(e.length, l_home + 2 * (exp.length - l_home), atol=1e-7)
    # the swivel sign: the model's swivel is -pulley_angle; +1 reverses the changes
    e, _, _ = read_irma_log_2025(path, robot, swivel_sign=1)
    s_home = home_references(robot)[1]
    np.testing.assert_allclose(e.swivel, s_home - (exp.swivel - s_home), atol=2e-6)
    for bad in ({"swivel_sign": 0}, {"winch_ratio": 0.0}, {"winch_ratio": [1e-8, 1e-8]},
                {"logged_ratios": LOGGED_WINCH_RATIOS, "correct_winch_ratio": False}):
        with pytest.raises(ValueError):
            read_irma_log_2025(path, robot, **bad)


def test_log_home_pose_sign_and_gap_options(synthetic, tmp_path):
    robot = synthetic[1]
    pose = (0.05, -0.02, 0.1, 0.01, 0.0, 0.3)
    exp, home = _streams(robot, np.random.default_rng(2), home_pose=pose)
    path = tmp_path / "a.log"
    path.write_text(format_irma_log_2025(exp, home, robot, home_pose=pose, swivel_sign=1, t0=10.0, gap=1.5,
                                         yaw_offset_deg=33.0, angle_offset=0.4))
    with pytest.raises(IrmaFormatError, match="no time gap longer than 2 s"):
        read_irma_log_2025(path, robot)
    e, h, report = read_irma_log_2025(path, robot, home_pose=pose, swivel_sign=1, split_gap=1.0)
    _close(e.window(0, e.N), SampleStream(t=e.t, setpoint=exp.setpoint, length=exp.length, swivel=exp.swivel,
                                          tau=exp.tau, incl=exp.incl), "counts")
    assert h.t[0] == 10.0 and e.t[0] == pytest.approx(10.0 + 1.9 + 1.5)
    assert report.home_yaw_deg == pytest.approx(33.0, abs=1e-4) and report.gap == pytest.approx(1.5)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_log_round_trip_random_robots(n, tmp_path):
    rng = np.random.default_rng(100 + n)
    robot = make_random_robot(rng, n)
    pose = reference_pose(robot)
    exp, home = _streams(robot, rng, home_pose=pose, n_home=5, n_exp=15, incl=n % 2 == 0)
    path = tmp_path / "r.log"
    path.write_text(format_irma_log_2025(exp, home, robot, home_pose=pose, winch_ratio=rng.uniform(1e-8, 3e-8, n)))
    e, h, _ = read_irma_log_2025(path, robot, home_pose=pose, winch_ratio=np.loadtxt(
        [line.split(",")[7] for line in path.read_text().splitlines()[:n]]) / np.loadtxt(
        [line.split(",")[4] for line in path.read_text().splitlines()[:n]]))
    np.testing.assert_allclose(e.length, exp.length, atol=3e-6)  # the ratios as printed: 6 digits
    np.testing.assert_allclose(e.swivel, exp.swivel, atol=2e-6)
    assert (e.incl is None) == (n % 2 == 1)


def test_log_without_inclinometer(synthetic, tmp_path):
    robot = synthetic[1]
    exp, home = _streams(robot, np.random.default_rng(3), incl=False)
    path = tmp_path / "b.log"
    path.write_text(format_irma_log_2025(exp, home, robot))
    e, h, report = read_irma_log_2025(path, robot)
    assert e.incl is None and h.incl is None and not report.has_inclinometer and report.home_yaw_deg is None
    assert report.warnings == ("no inclinometer lines (type 5): incl is None",)
    assert "NONE in this log" in "\n".join(report.lines())
    _close(e, exp, "counts")


def _edit(path, tmp_path, edit):
    lines = path.read_text().splitlines()
    lines = edit(lines) or lines
    out = tmp_path / "edited.log"
    out.write_text("\n".join(lines) + "\n")
    return out


def _set(lines, index, field, value):
    parts = lines[index].split(",")
    parts[field] = value
    lines[index] = ",".join(parts)


def test_spread_within_a_sample_is_tolerated_up_to_the_limit(written, tmp_path):
    robot, exp, home, path = written

    def shift(ms):
        def edit(lines):
            for index in (103, 104, 105):  # its last type-3 line, its type-5 line (and the type-6 line after)
                _set(lines, index, 1, f"{float(lines[index].split(',')[1]) + ms * 1e-3:.4f}")
        return edit

    e, _, report = read_irma_log_2025(_edit(path, tmp_path, shift(3)), robot)
    assert report.max_spread == pytest.approx(3e-3) and e.t[0] == pytest.approx(exp.t[0] + 3e-3)
    assert MAX_SPREAD == 0.005
    with pytest.raises(IrmaFormatError, match="spread over 6 ms") as exc:
        read_irma_log_2025(_edit(path, tmp_path, shift(6)), robot)
    assert exc.value.line == 101 and exc.value.field == "t"
    read_irma_log_2025(_edit(path, tmp_path, shift(6)), robot, max_spread=0.01)


def _bad(lines, index, field, value):
    def edit(lines_):
        _set(lines_, index, field, value)
    return edit


@pytest.mark.parametrize("edit, line, field, message", [
    (_bad(None, 2, 9, "abc"), 3, "cable_tension", "not a number"),
    (_bad(None, 2, 9, "nan"), 3, "cable_tension", "not finite"),
    (_bad(None, 2, 4, "12.5"), 3, "motor_position", "must be an integer"),
    (_bad(None, 4, 3, "inf"), 5, "pitch", "not finite"),
    (_bad(None, 0, 0, "1"), 1, "type", r"message type 1 \(motor status\) is not read"),
    (_bad(None, 0, 0, "4"), 1, "type", "platform status"),
    (_bad(None, 0, 0, "7"), 1, "type", "unknown message type 7"),
    (_bad(None, 0, 0, "x"), 1, "type", "not a message type"),
    (_bad(None, 1, 2, "2"), 2, "id", "expected the line of id 1"),
    (_bad(None, 6, 1, "1.0"), 7, "t", "the time goes back"),
    (lambda lines: lines.__setitem__(3, lines[3] + ",0"), 4, None, "has 14 fields, this one 15"),
    (lambda lines: lines.__setitem__(4, "5,51.9"), 5, None, "has 5 fields, this one 2"),
    (lambda lines: lines.__delitem__(4), 5, None, "sample 0 of the homing part has no type-5 line"),
    (lambda lines: lines.__delitem__(98), 98, None, "the homing part ends within a sample"),
    (lambda lines: lines.insert(3, lines[4]), 4, None, "a type-5 line .inclinometer. within sample 0"),
])
def test_malformed_lines_name_the_line_and_field(written, tmp_path, edit, line, field, message):
    robot, _, _, path = written
    with pytest.raises(IrmaFormatError, match=message) as exc:
        read_irma_log_2025(_edit(path, tmp_path, edit), robot)
    assert exc.value.line == line and exc.value.field == field


def test_bad_files(written, tmp_path):
    robot = written[0]
    (tmp_path / "empty.log").write_text("\n\n")
    (tmp_path / "bin.log").write_bytes(b"3,1\x00")
    for name, message in (("empty.log", "no data line"), ("bin.log", "NUL"), ("none.log", "does not exist")):
        with pytest.raises(IrmaFormatError, match=message):
            read_irma_log_2025(tmp_path / name, robot)
    with pytest.raises(IrmaFormatError, match="the experiment has no type-3 line"):
        read_irma_log_2025(_edit(written[3], tmp_path, lambda lines: lines[:100] + ["5,200,0,0,0"]), robot)
    with pytest.raises(IrmaFormatError, match="expected the line of id 0"):  # a 3-cable robot reads id 3
        read_irma_log_2025(written[3], make_random_robot(np.random.default_rng(0), 3))


def test_writer_refuses_what_the_format_cannot_hold(written):
    robot, exp, home, _ = written
    no_incl = SampleStream(t=home.t, setpoint=home.setpoint, length=home.length, swivel=home.swivel)
    for e, h, opts, message in ((exp, no_incl, {}, "both streams"), (exp, home, {"swivel_sign": 2}, "swivel_sign"),
                                (exp, home, {"gap": -5.0}, "not after"),
                                (exp.window(0, 3), SampleStream(t=home.t, setpoint=home.setpoint[:, :2],
                                                                length=home.length[:, :2], swivel=None), {},
                                 "cables")):
        with pytest.raises(ValueError, match=message):
            format_irma_log_2025(e, h, robot, **opts)


# ------------------------------------------------------------------------------------------- real files
DATA = os.environ.get("IRMA4U_DATA")
#: The runs whose author-parsed experiment stream exists, with (homing, experiment) sample counts.
RUNS = {"sc_27_final": (72, 3067), "sc_8_final": (65, 1280), "sc_27_medium_a": (122, 4842),
        "sc_8_medium_a": (58, 2076)}
real = pytest.mark.skipif(not DATA, reason="IRMA4U_DATA does not name the folder of the lab's 2025 files")


@pytest.fixture(scope="module")
def real_robot():
    path = pathlib.Path(DATA) / "IRMA4U_Mar25.mat"  # next to the logs, or where the repository keeps it
    return read_irma_mat_robot(path if path.is_file() else pathlib.Path(DATA) / "libs" / "config" / path.name)


@real
@pytest.mark.parametrize("run", sorted(RUNS))
def test_real_logs_reproduce_the_parsed_streams(real_robot, run):
    robot, rreport = real_robot
    folder = pathlib.Path(DATA)
    e, h, report = read_irma_log_2025(folder / f"{run}.log", robot, logged_ratios=LOGGED_WINCH_RATIOS,
                                      split=rreport.controlled)
    assert (h.N, e.N) == RUNS[run] == (report.n_homing, report.n_experiment)
    st = scipy.io.loadmat(folder / f"{run}_parsed.mat", simplify_cells=True)["st"]
    np.testing.assert_array_equal(e.t, st["t"])
    for field, attr, tol in (("cable_length", "length", 1e-12), ("swivel", "swivel", 1e-12),
                             ("epsilon", "incl", 1e-15), ("tensions", "tau", 0), ("target_tensions", "setpoint", 0)):
        np.testing.assert_allclose(getattr(e, attr), st[field].T, rtol=0, atol=tol, err_msg=field)
    np.testing.assert_allclose(report.scale_factors, [0.9742, 0.9795, 0.9865, 0.9799], atol=1e-4)
    # the default (the integer counts): within the 6 digits of cable_length of the lab's way
    e2, _, _ = read_irma_log_2025(folder / f"{run}.log", robot)
    assert np.abs(e2.length - st["cable_length"].T).max() < 1e-5


@real
def test_real_log_without_inclinometer(real_robot):
    e, h, report = read_irma_log_2025(pathlib.Path(DATA) / "sc_8_medium_b.log", real_robot[0])
    assert e.incl is None and not report.has_inclinometer and (h.N, e.N) == (64, 1484)


@real
def test_real_model_home_and_static_tensions(real_robot):
    robot, report = real_robot
    assert report.gravity_assumed and report.controlled == SPLIT and not report.warnings
    l_home, s_home = home_references(robot)
    # the lab's homing references as its parsed stream implies them: st = x - mean_home(x) + its reference
    folder = pathlib.Path(DATA)
    e, _, _ = read_irma_log_2025(folder / "sc_27_final.log", robot, logged_ratios=LOGGED_WINCH_RATIOS)
    st = scipy.io.loadmat(folder / "sc_27_final_parsed.mat", simplify_cells=True)["st"]
    np.testing.assert_allclose(st["cable_length"].T - e.length + l_home, np.broadcast_to(l_home, e.length.shape),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(st["swivel"].T - e.swivel + s_home, np.broadcast_to(s_home, e.swivel.shape),
                               rtol=0, atol=1e-12)
    out = scipy.io.loadmat(folder / "sc_control_target_27_final.mat", simplify_cells=True)["out"]
    poses = np.asarray(out["opt_meas_config"], dtype=float).T
    kin = inverse_kinematics(robot, poses)
    # The lab balances the controlled pose coordinates c = (x, y, z, psi): A_c^T T = (D^T W)_c with
    # A = dl/dp and D = blockdiag(I, H); cdprlib.statics.tensions balances wrench coordinates (f, m_z), which
    # is the same only at a full equilibrium: these nominal poses are not quite one (1.1e-3 N apart where psi != 0).
    D = np.zeros(kin.H.shape[:-2] + (6, 6))
    D[:, :3, :3] = np.eye(3)
    D[:, 3:, 3:] = kin.H
    Q = np.einsum("bji,bj->bi", D, external_wrench(robot, kin))
    c = list(report.controlled)
    T = np.linalg.solve(np.swapaxes(dl_dp(kin)[:, :, c], -1, -2), Q[:, c, None])[..., 0]
    np.testing.assert_allclose(T, np.asarray(out["static_tensions"]).T, rtol=0, atol=1e-9)
    gap = np.abs(tensions(robot, kin, split=report.controlled) - T).max()
    assert 1e-4 < gap < 1e-2

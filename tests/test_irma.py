"""The IRMA lab's formats (cdprlib.io.irma): the real files of data/real/grab33_2019/, bad input, round trips."""

import json
import math
import pathlib
import re

import numpy as np
import pytest

from cdprlib.cli import main
from cdprlib.io.irma import FIRST_EQUILIBRIUM, G0, TENSION_UNIT, IrmaFormatError, read_irma_log, read_irma_robot
from cdprlib.io.logs import read_log, with_start_as_set, write_log
from cdprlib.robot import FRAME_TOLERANCE, load_robot, save_robot

ROOT = pathlib.Path(__file__).resolve().parents[1]
REAL = ROOT / "data" / "real" / "grab33_2019"
CONFIG = REAL / "Grab_prototype_33.json"
LOG = REAL / "data.log"
ROBOT_TOML = REAL / "grab33.toml"
LOG_CSV = REAL / "grab33_log.csv"
LAB = REAL / "results.json"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def imported():
    return read_irma_robot(CONFIG)


@pytest.fixture(scope="module")
def imported_log(imported):
    robot, report = imported
    return read_irma_log(LOG, robot, config=CONFIG)


@pytest.fixture(scope="module")
def imported_start_log(imported):
    robot, report = imported
    return read_irma_log(LOG, robot, config=CONFIG, first_equilibrium="start")


# ------------------------------------------------------------------ the real robot
def test_real_robot_active_actuators_in_order(imported):
    robot, report = imported
    assert robot.n == 3 and report.drive_ids == (0, 4, 6)
    cfg = json.loads(CONFIG.read_text())
    for i, idx in enumerate(report.drive_ids):
        act = cfg["actuator"][idx]
        assert act["active"] is True
        np.testing.assert_array_equal(robot.d[i], np.ravel(act["pulley"]["pos_OD_glob"]))
        np.testing.assert_array_equal(robot.attachment[i], np.ravel(act["winch"]["pos_PA_loc"]))
        assert robot.radius[i] == act["pulley"]["radius"]
        np.testing.assert_array_equal(robot.frames[i, 2] * np.linalg.norm(np.ravel(act["pulley"]["vers_k"])),
                                      np.ravel(act["pulley"]["vers_k"]))
        assert report.winch_ratio[i] == act["winch"]["transmission_ratio"]
        assert report.pulley_ratio[i] == act["pulley"]["transmission_ratio"]
    assert robot.mass == cfg["platform"]["mass"]
    np.testing.assert_array_equal(robot.center_of_mass, np.ravel(cfg["platform"]["pos_PG_loc"]))
    assert "Grab_prototype_33.json" in robot.name


def test_real_robot_frames_orthonormal_and_the_correction(imported):
    robot, report = imported
    for fr in robot.frames:
        np.testing.assert_allclose(fr @ fr.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(fr) == pytest.approx(1.0, abs=1e-12)
    # the correction is the change from the stored frames, computed here again
    change = np.abs(robot.frames - report.raw_frames)
    assert report.max_correction == pytest.approx(change.max(), rel=1e-12)
    assert 1e-4 < report.max_correction < 1e-2  # about 1e-3: the stored vectors are that far off
    assert report.max_correction == pytest.approx(max(report.frame_errors), rel=1e-3)
    i, a = np.unravel_index(np.argmax(change.max(axis=2)), change.shape[:2])
    assert report.correction_at == (report.drive_ids[i], ("vers_i", "vers_j", "vers_k")[a])
    assert "largest change" in "\n".join(report.lines())


def test_real_robot_strict_frames_are_refused():
    with pytest.raises(IrmaFormatError, match=r"line 24: field 'actuator\[0\]\.pulley\.vers_k'.*orthonormal only"):
        read_irma_robot(CONFIG, orthonormalise=False)


def test_real_robot_gravity(imported):
    robot, report = imported
    assert robot.gravity == pytest.approx(G0, rel=1e-15) and G0 == 9.80665
    grav_ax = np.ravel(json.loads(CONFIG.read_text())["platform"]["grav_ax"])
    np.testing.assert_allclose(robot.gravity_vector, -G0 * grav_ax / np.linalg.norm(grav_ax), rtol=1e-15)
    assert 0.5 < robot.gravity_tilt_deg < 1.5
    assert report.gravity_tilt_deg == robot.gravity_tilt_deg


def test_real_robot_reports_unmapped_keys(imported):
    _, report = imported
    keys = dict(report.unmapped)
    for key in ("platform.inertia_mat_G_loc", "platform.ext_force_loc", "platform.ext_torque_loc",
                "actuator[0].winch.l0", "actuator[4].winch.transmission_ratio",
                "actuator[6].pulley.transmission_ratio", "actuator[1]", "actuator[7]"):
        assert key in keys, key
    assert "inactive" in keys["actuator[3]"]
    assert report.warnings == ()  # the external load is zero in this file
    d = report.to_dict()
    json.dumps(d, allow_nan=False)
    assert {"key": "platform.inertia_mat_G_loc", "why": keys["platform.inertia_mat_G_loc"]} in d["unmapped"]


# -------------------------------------------------------------------- the real log
def test_real_log_shape_and_unit(imported_log):
    """By default every one of the 27 logged equilibria is a measured set: rows 1..27, row 0 = row 1."""
    log, report = imported_log
    assert (log.lam, log.n) == (27, 3) and report.lam == 27 and len(report.timestamps) == 27
    assert report.first_equilibrium == "set" == FIRST_EQUILIBRIUM[0]
    assert log.tension_unit == TENSION_UNIT == "permille_rated_torque"
    for k in (0, 1):
        assert np.all(log.dl[k] == 0) and np.all(log.dsigma[k] == 0)
    np.testing.assert_array_equal(log.T[0], log.T[1])
    assert np.all(log.T < 0)  # as logged: negative pulls
    assert report.drive_ids == (0, 4, 6) and report.n_lines == 81
    assert list(report.timestamps) == sorted(report.timestamps)
    # row 5 (logged equilibrium 4): drive 0 at its largest torque, its cable pulled in by about 0.26 m
    assert log.T[5, 0] == -442 and log.dl[5, 0] == pytest.approx(-0.261521 + 5.9936e-08)
    text = "\n".join(report.lines())
    assert "every logged equilibrium is a measured set (rows 1..27; row 0 the start, = row 1)" in text
    d = report.to_dict()
    assert d["first_equilibrium"] == "set" and d["lam"] == 27


def test_real_log_start_reading(imported_log, imported_start_log):
    """--first-equilibrium start: the paper's reading, lam 26; with the start as a set it is the default log."""
    log, report = imported_start_log
    assert (log.lam, report.lam, report.first_equilibrium) == (26, 26, "start")
    assert np.all(log.dl[0] == 0) and np.all(log.dsigma[0] == 0)
    assert log.T[4, 0] == -442 and log.dl[4, 0] == pytest.approx(-0.261521 + 5.9936e-08)
    assert "the first logged equilibrium is the start only (rows 1..26 are the sets" in "\n".join(report.lines())
    assert report.to_dict()["first_equilibrium"] == "start"
    default, _ = imported_log
    again = with_start_as_set(log)
    for attr in ("T", "dl", "dsigma"):
        np.testing.assert_array_equal(getattr(again, attr), getattr(default, attr))
    assert again.tension_unit == default.tension_unit and default.acc is None and again.acc is None


def test_bad_first_equilibrium(imported):
    robot, _ = imported
    for bad in ("first", "", None, "SET"):
        with pytest.raises(ValueError, match="first_equilibrium.*'set', 'start'"):
            read_irma_log(LOG, robot, first_equilibrium=bad)


@pytest.mark.parametrize("reading", FIRST_EQUILIBRIUM)
def test_real_log_checks(reading, imported_log, imported_start_log):
    """The checks name rows of the log returned; the near-duplicates also their logged equilibrium."""
    log, report = imported_log if reading == "set" else imported_start_log
    shift = 1 if reading == "set" else 0
    assert report.modes == (10,) and report.states == (1,)
    assert 0 < report.max_speed == 1143 < report.speed_limit
    assert report.max_speed_at == (1 + shift, 0, 4)  # line 4: the second logged equilibrium, drive 0
    es = [nd.equilibrium for nd in report.near_duplicates]
    assert [nd.k for nd in report.near_duplicates] == [e + shift for e in es]
    # the friction "return" equilibria (a torque stepped back down) are among them
    assert {5, 6, 7, 14, 15, 23, 24} <= set(es)
    assert all(nd.step.endswith("down") for nd in report.near_duplicates if nd.equilibrium in (5, 14, 23))
    tl, ta = report.duplicate_tolerance
    assert all(nd.max_dl <= tl and nd.max_dsigma <= ta for nd in report.near_duplicates)
    assert 4 not in es and 13 not in es and 22 not in es  # the big steps up are not
    assert 0 not in es and all(nd.k >= 1 + shift for nd in report.near_duplicates)  # row 1 = row 0 is no finding
    for nd in report.near_duplicates:  # k is the row of the log: it nearly repeats row k - 1
        assert np.abs(log.dl[nd.k] - log.dl[nd.k - 1]).max() == pytest.approx(nd.max_dl, abs=1e-12)
        assert np.abs(log.dsigma[nd.k] - log.dsigma[nd.k - 1]).max() == pytest.approx(nd.max_dsigma, abs=1e-12)
        assert f"k = {nd.k} (logged equilibrium e = {nd.equilibrium};" in "\n".join(report.lines())
    for rc in report.ratio_checks:  # the row of the largest mismatch, in the log returned
        assert 1 + shift <= rc.at_k <= log.lam


def test_real_log_transmission_ratios(imported_log):
    _, report = imported_log
    checks = {(rc.drive_id, rc.quantity): rc for rc in report.ratio_checks}
    assert len(checks) == 6
    for d in (0, 4, 6):
        w, p = checks[(d, "cable length")], checks[(d, "pulley angle")]
        # the controller used a winch ratio 0.9 .. 1.6 % larger than the configuration's
        assert 0.008 < w.relative_difference < 0.017
        assert w.log_ratio == pytest.approx(5.9936e-08, rel=1e-5)
        assert 2e-3 < w.max_mismatch < 5e-3 and w.fit_residual < 1e-6
        # the pulley: 2 pi times the stored ratio (turns per count), to the log's rounding
        assert p.stored_factor == pytest.approx(2 * math.pi, rel=1e-5)
        assert abs(p.relative_difference) < 1e-5 and p.max_mismatch < 1e-6
    text = "\n".join(report.lines())
    assert "largest cable length mismatch" in text and "largest pulley angle mismatch" in text
    json.dumps(report.to_dict(), allow_nan=False)


def test_real_log_drive_ids_without_config(imported):
    robot, _ = imported
    a, ra = read_irma_log(LOG, robot)
    b, rb = read_irma_log(LOG, robot, drives=[0, 4, 6])
    assert ra.ratio_checks is None and "ascending" in ra.drive_ids_from
    np.testing.assert_array_equal(a.dl, b.dl)
    # renumbered: the cables in another order
    c, rc = read_irma_log(LOG, robot, drives=[6, 0, 4])
    np.testing.assert_array_equal(c.dl[:, 0], a.dl[:, 2])
    assert rc.drive_ids == (6, 0, 4)


# -------------------------------------------------------------------- round trips
def test_round_trips(imported, imported_log, tmp_path):
    robot, _ = imported
    save_robot(robot, tmp_path / "r.toml")
    back = load_robot(tmp_path / "r.toml")
    for attr in ("d", "radius", "attachment", "frames", "center_of_mass", "gravity_vector"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(robot, attr))
    assert (back.name, back.mass) == (robot.name, robot.mass)
    log, _ = imported_log
    write_log(log, tmp_path / "l.csv")
    again = read_log(tmp_path / "l.csv", robot=back)
    for attr in ("T", "dl", "dsigma"):
        np.testing.assert_array_equal(getattr(again, attr), getattr(log, attr))
    assert again.tension_unit == TENSION_UNIT


def test_committed_conversions_are_reproduced(tmp_path, capsys):
    """The make rule's two commands give the committed files byte for byte."""
    out_robot, out_log = tmp_path / "grab33.toml", tmp_path / "grab33_log.csv"
    code, out, err = run(capsys, "import-robot", "--format", "irma-json", CONFIG, "--out", out_robot)
    assert code == 0 and "largest change" in out and "deg from -z" in out and "inertia_mat_G_loc" in out
    code, out, err = run(capsys, "import-log", "--format", "irma-log", LOG, "--robot", ROBOT_TOML,
                         "--config", CONFIG, "--out", out_log)
    assert code == 0 and "near-duplicate" in out and "largest cable length mismatch" in out
    assert out_robot.read_bytes() == ROBOT_TOML.read_bytes()
    assert out_log.read_bytes() == LOG_CSV.read_bytes()
    assert LOG_CSV.read_text().startswith(f"# tension_unit: {TENSION_UNIT}\n")


def test_cli_json_and_drives(tmp_path, capsys):
    code, out, _ = run(capsys, "import-robot", "--format", "irma-json", CONFIG, "--out", tmp_path / "r.toml", "--json")
    assert code == 0 and json.loads(out)["drive_ids"] == [0, 4, 6]
    code, out, _ = run(capsys, "import-log", "--format", "irma-log", LOG, "--robot", tmp_path / "r.toml",
                       "--out", tmp_path / "l.csv", "--drives", "0", "4", "6", "--json")
    d = json.loads(out)
    assert code == 0 and d["lam"] == 27 and d["drive_ids_from"] == "the drives given" and d["ratio_checks"] is None
    assert d["first_equilibrium"] == "set"


def test_cli_first_equilibrium(tmp_path, capsys):
    for reading, lam in (("start", 26), ("set", 27)):
        out_log = tmp_path / f"{reading}.csv"
        code, out, err = run(capsys, "import-log", "--format", "irma-log", LOG, "--robot", ROBOT_TOML, "--config",
                             CONFIG, "--out", out_log, "--first-equilibrium", reading, "--json")
        d = json.loads(out)
        assert code == 0 and d["lam"] == lam and d["first_equilibrium"] == reading
        assert f"lambda = {lam} (first equilibrium: {reading})" in err
        assert read_log(out_log, robot=load_robot(ROBOT_TOML)).lam == lam
    assert (tmp_path / "set.csv").read_bytes() == LOG_CSV.read_bytes()
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in ("import-log", "--format", "irma-log", LOG, "--robot", ROBOT_TOML, "--out",
                               tmp_path / "x.csv", "--first-equilibrium", "first")])
    assert exc.value.code == 2 and "--first-equilibrium" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_committed_log_calibrates_to_the_lab_answer():
    """The default import of the real run, calibrated as ``cdpr calibrate --guess search`` does: the start pose
    agrees with the lab's (results.json) to the real-robot chapter's stated 3 mm and 0.3 deg per component."""
    from cdprlib.calibration import calibrate

    robot = load_robot(ROBOT_TOML)
    log = read_log(LOG_CSV, robot=robot)
    assert log.lam == 27
    lab = np.array([float(np.ravel(v)[0]) for v in json.loads(LAB.read_text())["init_pose"]])
    res = calibrate(robot, log, guess="search", seed=0)
    d = res.p0 - lab
    assert np.all(np.abs(d[:3]) <= 3e-3), 1e3 * d[:3]
    assert np.all(np.abs(np.degrees(d[3:])) <= 0.3), np.degrees(d[3:])


def test_cli_format_is_required_and_checked(tmp_path, capsys):
    for argv in (["import-robot", CONFIG, "--out", tmp_path / "r.toml"],
                 ["import-robot", "--format", "irma-log", CONFIG, "--out", tmp_path / "r.toml"],
                 ["import-log", "--format", "csv", LOG, "--robot", ROBOT_TOML, "--out", tmp_path / "l.csv"]):
        with pytest.raises(SystemExit) as exc:
            main([str(a) for a in argv])
        assert exc.value.code == 2
    assert "--format" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


# -------------------------------------------------------------------- bad input
def _log_lines():
    return LOG.read_text().splitlines()


def _write(tmp_path, lines, name="bad.log"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _mutate(lines, line, field, value):
    out = list(lines)
    f = out[line - 1].split(",")
    f[field - 1] = value
    out[line - 1] = ",".join(f)
    return out


BAD_LOGS = {
    # name: (make the lines, line, field number or None, message)
    "non-numeric torque": (lambda L: _mutate(L, 8, 7, "abc"), 8, 7, "not a number"),
    "non-finite length": (lambda L: _mutate(L, 9, 8, "nan"), 9, 8, "not finite"),
    "non-integer counts": (lambda L: _mutate(L, 5, 5, "5.5"), 5, 5, "expected an integer"),
    "wrong field count": (lambda L: L[:10] + [L[10] + ",7"] + L[11:], 11, None, "expected 11 comma-separated fields"),
    "wrong message type": (lambda L: _mutate(L, 3, 1, "4"), 3, 1, "message type"),
    "drive missing": (lambda L: L[:5] + L[6:], 4, 3, "no line for drive"),
    "duplicate drive": (lambda L: _mutate(L, 6, 3, "4"), 6, 3, "appears twice"),
    "unknown drive": (lambda L: _mutate(L, 3, 3, "7"), 3, 3, "unknown drive id 7"),
}


@pytest.mark.parametrize("case", sorted(BAD_LOGS))
def test_bad_logs(case, tmp_path, capsys, imported):
    make, line, field, message = BAD_LOGS[case]
    path = _write(tmp_path, make(_log_lines()))
    robot, report = imported
    with pytest.raises(IrmaFormatError, match=message) as exc:
        read_irma_log(path, robot, config=report)
    e = exc.value
    assert (e.source, e.line, e.field_number) == (str(path), line, field)
    assert f"line {line}" in str(e) and (field is None or f"field {field} (" in str(e))
    code, out, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                         "--config", CONFIG, "--out", tmp_path / "out.csv")
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.startswith("cdpr: error: ") and f"line {line}" in err and err.count("\n") == 1
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("which", ["robot toml", "project csv log", "json"])
def test_other_files_given_as_log(which, tmp_path, capsys):
    path = {"robot toml": ROBOT_TOML, "project csv log": LOG_CSV, "json": CONFIG}[which]
    code, out, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                         "--out", tmp_path / "out.csv")
    assert code == 2 and out == "" and "Traceback" not in err
    assert "line 1" in err and "IRMA controller log" in err


def test_log_with_another_robot_is_a_warning(imported_log):
    assert not any("geometry" in w for w in imported_log[1].warnings)
    other = load_robot(ROOT / "data" / "robots" / "cablecon2019.toml")
    _, report = read_irma_log(LOG, other, config=CONFIG)
    assert any("not the configuration's geometry" in w for w in report.warnings)


def test_log_robot_and_drives_must_agree(tmp_path, imported):
    robot, _ = imported
    paper = load_robot(ROOT / "data" / "robots" / "example_4cables.toml")
    with pytest.raises(IrmaFormatError, match="3 drive id"):
        read_irma_log(LOG, paper)
    with pytest.raises(ValueError, match="repeated"):
        read_irma_log(LOG, robot, drives=[0, 0, 4])
    with pytest.raises(IrmaFormatError, match=r"line 3: field 3 \(drive id\): unknown drive id 6"):
        read_irma_log(LOG, robot, drives=[0, 4, 5])


def _config():
    return json.loads(CONFIG.read_text())


def _bad_config(edit):
    def make():
        cfg = _config()
        edit(cfg)
        return json.dumps(cfg, indent=2)
    return make


def _set(path_keys, value):
    def edit(cfg):
        obj = cfg
        for k in path_keys[:-1]:
            obj = obj[k]
        obj[path_keys[-1]] = value
    return edit


def _no_active(cfg):
    for act in cfg["actuator"]:
        act["active"] = False


BAD_CONFIGS = {
    # name: (text, key path named, message)
    "robot toml": (lambda: ROBOT_TOML.read_text(), None, "not JSON"),
    "not an irma config": (lambda: json.dumps({"name": "x", "cables": []}), None, "not an IRMA robot configuration"),
    "no active actuator": (_bad_config(_no_active), "actuator", "no active actuator"),
    "non-numeric radius": (_bad_config(_set(["actuator", 4, "pulley", "radius"], "big")),
                           "actuator[4].pulley.radius", "expected a number"),
    "negative radius": (_bad_config(_set(["actuator", 6, "pulley", "radius"], -0.01)),
                        "actuator[6].pulley.radius", "> 0"),
    "short vector": (_bad_config(_set(["actuator", 0, "winch", "pos_PA_loc"], [[1.0], [2.0]])),
                     "actuator[0].winch.pos_PA_loc", "3-vector"),
    "other angles": (_bad_config(_set(["rotation_parametrization"], "RPY")), "rotation_parametrization", "TAYT_BRYAN"),
    "missing mass": (_bad_config(lambda c: c["platform"].pop("mass")), "platform.mass", "missing"),
    "left-handed frame": (_bad_config(_set(["actuator", 4, "pulley", "vers_i"], [[1.0], [0.0], [0.0]])),
                          "actuator[4].pulley.vers_i", "not nearly orthonormal"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_configs(case, tmp_path, capsys):
    make, key, message = BAD_CONFIGS[case]
    path = tmp_path / "bad.json"
    path.write_text(make())
    with pytest.raises(IrmaFormatError, match=message) as exc:
        read_irma_robot(path)
    e = exc.value
    assert e.source == str(path) and e.field == key
    assert e.line is not None or case == "not an irma config"
    if key is not None:  # the line is where that key's value starts (for a missing key: its object's)
        named = key.rsplit(".", 1)[0] if message == "missing" else key
        last = re.sub(r"\[[0-9]+\]$", "", named.rsplit(".", 1)[-1])
        line = path.read_text().splitlines()[e.line - 1]
        assert f'"{last}"' in line, (line, key)
    code, out, err = run(capsys, "import-robot", "--format", "irma-json", path, "--out", tmp_path / "r.toml")
    assert code == 2 and out == "" and "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "r.toml").exists()


def test_config_external_load_is_a_warning(tmp_path):
    cfg = _config()
    cfg["platform"]["ext_force_loc"] = [[0.0], [0.0], [-5.0]]
    path = tmp_path / "load.json"
    path.write_text(json.dumps(cfg))
    _, report = read_irma_robot(path)
    assert any("ext_force_loc" in w and "no external load" in w for w in report.warnings)


def test_config_drive_count_against_the_robot(tmp_path):
    cfg = _config()
    cfg["actuator"][1]["active"] = True  # four cables in the configuration (not one twice)
    cfg["actuator"][1]["pulley"]["pos_OD_glob"] = [[0.0], [0.0], [0.8]]
    path = tmp_path / "four.json"
    path.write_text(json.dumps(cfg))
    robot4, report4 = read_irma_robot(path)
    assert report4.drive_ids == (0, 1, 4, 6) and robot4.n == 4
    robot3 = load_robot(ROBOT_TOML)
    with pytest.raises(IrmaFormatError, match="4 active actuator"):
        read_irma_log(LOG, robot3, config=path)


def test_error_pickles():
    import pickle

    e = IrmaFormatError("bad", source="f", line=3, field="motor torque", field_number=7)
    back = pickle.loads(pickle.dumps(e))
    assert str(back) == str(e) == "f: line 3: field 7 (motor torque): bad"
    assert FRAME_TOLERANCE == 1e-6


# ==================================================================== the later layout of the lab's files
# The lab's later configuration files (its cable_robot controller, 2019-2021) keep the same keys with
# three changes: rotation_parametrization under platform (one version) or at the top level, the gravity
# axis named gravity_axis, and the pulley ratio in rad per count (2 pi 2^-18), not turns per count. The
# later file of this very robot holds the 2019 grav_ax under the name gravity_axis, and the controller
# takes gravity as -9.80665 gravity_axis: the same axis, opposite to gravity. The fixtures here are
# written by hand in that layout (or made from the 2019 file by those renames); none is copied.
C = 2 * math.pi / 2 ** 18  # rad per pulley count: the later layout's pulley ratio (2.39684e-05)
W = 5.99e-08  # m per motor count, the fixture's winch ratio


def later_layout(cfg: dict, *, rotation_under_platform: bool = True) -> dict:
    """The 2019 configuration in the later layout: TAIT_BRYAN (under platform), gravity_axis, pulley ratios in rad."""
    cfg = json.loads(json.dumps(cfg))
    rp = cfg.pop("rotation_parametrization")
    cfg = {"controlled_vars_mask": [1, 1, 1, 0, 0, 0], **cfg}
    if rotation_under_platform:
        cfg["platform"]["rotation_parametrization"] = "TAIT_BRYAN"
    else:
        cfg["rotation_parametrization"] = "TAIT_BRYAN" if rp == "TAYT_BRYAN" else rp
    cfg["platform"]["gravity_axis"] = cfg["platform"].pop("grav_ax")
    for act in cfg["actuator"]:
        act["pulley"]["transmission_ratio"] = act["pulley"]["transmission_ratio"] * 2 * math.pi
    return cfg


def _col(*v):
    return [[float(x)] for x in v]


def four_cable_config() -> dict:
    """A 4-cable robot written by hand in the later layout: 6 actuator slots, 1, 2, 4 and 5 active,
    pulleys at the corners of a 2 m square 2 m up, their frames turned to the centre."""
    h = 0.7071067811865475
    corners = [((-1, -1), (h, h), (-h, h)), ((1, -1), (-h, h), (-h, -h)), ((1, 1), (-h, -h), (h, -h)),
               ((-1, 1), (h, -h), (h, h))]
    active = []
    for (x, y), (ix, iy), (jx, jy) in corners:
        active.append({"active": True,
                       "pulley": {"transmission_ratio": C, "radius": 0.025, "pos_OD_glob": _col(x, y, 2.0),
                                  "vers_i": _col(ix, iy, 0), "vers_j": _col(jx, jy, 0), "vers_k": _col(0, 0, 1)},
                       "winch": {"transmission_ratio": W, "l0": 1, "pos_PA_loc": _col(0.1 * x, 0.1 * y, 0.0)}})
    slots = [{"active": False}, active[0], active[1], {"active": False}, active[2], active[3]]
    return {"controlled_vars_mask": [1, 1, 1, 0, 0, 0], "actuator": slots,
            "platform": {"rotation_parametrization": "TAIT_BRYAN", "mass": 5.0, "pos_PG_loc": _col(0, 0, -0.05),
                         "gravity_axis": _col(0, 0, 1), "inertia_mat_G_loc": [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.2]],
                         "ext_force_loc": _col(0, 0, 0), "ext_torque_loc": _col(0, 0, 0)}}


#: The fixture log's motor count and pulley count increments (equilibrium e, drive 0..3).
_DC = [[0, 0, 0, 0], [-2e5, 1e5, 5e4, 3e4], [-2.1e5, 3e5, 6e4, -1e4], [-1e5, 2.5e5, -4e4, 2e4], [5e4, -1e5, 2e5, 1e5]]
_DA = [[0, 0, 0, 0], [120, -80, 40, 10], [150, -20, 60, -30], [90, -60, -10, 50], [-40, 30, 110, 70]]


def four_cable_log(ids=(0, 1, 2, 3)) -> str:
    """The fixture's controller log: 5 equilibria of 4 drives (ids ``ids``), lengths and angles the
    counts times W and C; drive 1 still moving at e = 3, drive 2 pushing at e = 2, drive 3 near zero at e = 4."""
    out = []
    for e in range(5):
        for d in range(4):
            speed = 142747 if (e, d) == (3, 1) else 37 * (d + 1)
            torque = 4 if (e, d) == (2, 2) else -3 if (e, d) == (4, 3) else -150 - 10 * d - 5 * e
            dc, da = _DC[e][d], _DA[e][d]
            out.append(f"3,{10.0 * (e + 1):.3f},{ids[d]},10,{int(1000000 + dc)},{speed},{torque},{dc * W:.9g},"
                       f"{int(5000 + da)},1,{da * C:.9g}")
    return "\n".join(out) + "\n"


@pytest.fixture()
def four_cables(tmp_path):
    """(config path, robot path, log path) of the hand-written 4-cable fixture."""
    cfg = tmp_path / "four.json"
    cfg.write_text(json.dumps(four_cable_config(), indent=2))
    robot, _ = read_irma_robot(cfg)
    save_robot(robot, tmp_path / "four.toml")
    log = tmp_path / "four.log"
    log.write_text(four_cable_log())
    return cfg, tmp_path / "four.toml", log


# -------------------------------------------------------------------- 2. gravity_axis
def _write_cfg(tmp_path, cfg, name="cfg.json"):
    path = tmp_path / name
    path.write_text(json.dumps(cfg, indent=2))
    return path


def test_gravity_axis_is_the_axis_grav_ax_was(tmp_path, imported):
    """gravity_axis (the later name) is read as grav_ax: the axis opposite to gravity, the same robot bit for bit."""
    robot19, _ = imported
    cfg = _config()
    cfg["platform"]["gravity_axis"] = cfg["platform"].pop("grav_ax")
    robot, report = read_irma_robot(_write_cfg(tmp_path, cfg))
    np.testing.assert_array_equal(robot.gravity_vector, robot19.gravity_vector)
    assert robot.gravity_vector[2] < 0 and report.gravity_key == "platform.gravity_axis"
    assert "-9.80665 gravity_axis/|gravity_axis| (platform.gravity_axis)" in "\n".join(report.lines())
    assert report.warnings == () and not any("gravity_axis" in key for key, _ in report.unmapped)
    assert report.to_dict()["gravity_key"] == "platform.gravity_axis"
    assert read_irma_robot(CONFIG)[1].gravity_key == "platform.grav_ax"


def test_the_later_layout_makes_the_2019_robot(tmp_path, imported):
    robot19, report19 = imported
    for under in (True, False):
        robot, report = read_irma_robot(_write_cfg(tmp_path, later_layout(_config(), rotation_under_platform=under)))
        for attr in ("d", "radius", "attachment", "frames", "center_of_mass", "gravity_vector"):
            np.testing.assert_array_equal(getattr(robot, attr), getattr(robot19, attr))
        assert report.rotation_key == ("platform.rotation_parametrization" if under else "rotation_parametrization")
        assert report.pulley_ratio_unit == ("rad per count",) * 3 and report19.pulley_ratio_unit == ("turn per count",) * 3
        keys = dict(report.unmapped)
        assert "not part of the robot model" in keys["controlled_vars_mask"]
        assert keys["actuator[0].pulley.transmission_ratio"].startswith("2.39684e-05 rad per pulley count")
        assert report.to_dict()["pulley_ratio_turn_per_count"] == pytest.approx(list(report19.pulley_ratio), rel=1e-15)


def test_gravity_in_both_keys_must_agree(tmp_path, capsys):
    cfg = _config()
    cfg["platform"]["gravity_axis"] = cfg["platform"]["grav_ax"]
    _, report = read_irma_robot(_write_cfg(tmp_path, cfg))  # the same: read
    assert report.gravity_key == "platform.grav_ax"
    cfg["platform"]["gravity_axis"] = [[0.0], [0.0], [1.0]]
    path = _write_cfg(tmp_path, cfg, "two.json")
    with pytest.raises(IrmaFormatError, match=r"disagrees with platform.grav_ax \(line [0-9]+\) by 0.984 deg") as exc:
        read_irma_robot(path)
    assert exc.value.field == "platform.gravity_axis"
    assert '"gravity_axis"' in path.read_text().splitlines()[exc.value.line - 1]
    assert main(["import-robot", "--format", "irma-json", str(path), "--out", str(tmp_path / "r.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cdpr: error: ") and "platform.gravity_axis" in err and err.count("\n") == 1


def test_gravity_axis_missing_not_unit_or_pointing_down(tmp_path):
    cfg = _config()
    del cfg["platform"]["grav_ax"]
    with pytest.raises(IrmaFormatError, match="missing: the unit vector opposite to gravity") as exc:
        read_irma_robot(_write_cfg(tmp_path, cfg))
    assert exc.value.field == "platform.gravity_axis"
    cfg["platform"]["gravity_axis"] = [[1e308], [1e308], [0.0]]
    with pytest.raises(IrmaFormatError, match="too large: its norm overflows"):
        read_irma_robot(_write_cfg(tmp_path, cfg))
    cfg["platform"]["gravity_axis"] = [[0.0], [0.0], [2.0]]
    robot, report = read_irma_robot(_write_cfg(tmp_path, cfg))
    assert robot.gravity_vector.tolist() == [0.0, 0.0, -G0]
    assert any("has norm 2, not 1" in w for w in report.warnings)
    cfg["platform"]["gravity_axis"] = [[0.0], [0.0], [-1.0]]  # gravity's own direction given: gravity would point up
    robot, report = read_irma_robot(_write_cfg(tmp_path, cfg))
    assert robot.gravity_vector[2] == G0 and any("points down the base frame's z" in w for w in report.warnings)


# -------------------------------------------------------------------- 3. drive ids that are not actuator indices
def _renumbered_log(tmp_path, mapping, name="renumbered.log"):
    lines = []
    for line in LOG.read_text().splitlines():
        f = line.split(",")
        f[2] = str(mapping[int(f[2])])
        lines.append(",".join(f))
    return _write(tmp_path, lines, name)


def test_log_drive_ids_matched_to_the_active_actuators_in_order(tmp_path, capsys):
    """Drives 0, 1, 2 of a log are the active actuators 0, 4, 6: the same log, the match reported."""
    path = _renumbered_log(tmp_path, {0: 0, 4: 1, 6: 2})
    out = tmp_path / "l.csv"
    code, stdout, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                            "--config", CONFIG, "--out", out)
    assert code == 0 and out.read_bytes() == LOG_CSV.read_bytes()
    match = "drive 0 -> actuator 0, drive 1 -> actuator 4, drive 2 -> actuator 6"
    assert match in err and match in stdout and "not the indices of the configuration's active actuators" in stdout
    log, report = read_irma_log(path, load_robot(ROBOT_TOML), config=CONFIG)
    assert report.drive_ids == (0, 1, 2) and report.actuators == (0, 4, 6) and match in report.drive_match
    assert report.to_dict()["actuators"] == [0, 4, 6] and match in report.to_dict()["drive_match"]
    assert [rc.actuator for rc in report.ratio_checks] == [0, 0, 4, 4, 6, 6]
    assert not any("matched" in w for w in report.warnings)
    # --drives with --config: the drives given, matched to the actuators in cable order
    code, stdout, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                            "--config", CONFIG, "--drives", "0", "1", "2", "--out", tmp_path / "d.csv", "--json")
    d = json.loads(stdout)
    assert code == 0 and (tmp_path / "d.csv").read_bytes() == LOG_CSV.read_bytes()
    assert d["actuators"] == [0, 4, 6] and "the drives given" in d["drive_match"] and match in err


def test_the_2019_drive_ids_are_no_match(imported_log, imported):
    _, report = imported_log
    assert report.drive_match is None and report.actuators == (0, 4, 6)
    assert "matched" not in "\n".join(report.lines())
    _, r2 = read_irma_log(LOG, imported[0], drives=[6, 0, 4], config=CONFIG)  # the ids themselves, reordered
    assert r2.drive_match is None and r2.actuators == (6, 0, 4)


def test_ids_neither_indices_nor_places_are_matched_with_a_warning(tmp_path, imported):
    path = _renumbered_log(tmp_path, {0: 4, 4: 5, 6: 6})  # drive 4 is actuator 0's now
    _, report = read_irma_log(path, imported[0], config=CONFIG)
    assert report.actuators == (0, 4, 6) and report.drive_ids == (4, 5, 6)
    assert any("the drive ids 4, 5, 6 are neither the indices of the configuration's active actuators (0, 4, 6) nor "
               "their places 0..2 among them" in w for w in report.warnings)
    _, by_place = read_irma_log(_renumbered_log(tmp_path, {0: 0, 4: 1, 6: 2}), imported[0], config=CONFIG)
    assert not any("neither" in w for w in by_place.warnings)


def test_drives_neither_the_actuators_nor_as_many_are_refused(tmp_path, imported, capsys):
    cfg = _config()
    cfg["actuator"][1]["active"] = True
    cfg["actuator"][1]["pulley"]["pos_OD_glob"] = [[0.0], [0.0], [0.8]]
    four = _write_cfg(tmp_path, cfg, "four.json")
    path = _renumbered_log(tmp_path, {0: 0, 4: 1, 6: 2})
    with pytest.raises(IrmaFormatError, match=r"the drives 0, 1, 2 \(the drives given\) are not the configuration's "
                       r"active actuators \(0, 1, 4, 6\) and not as many"):
        read_irma_log(path, imported[0], config=four, drives=[0, 1, 2])
    code, out, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML, "--config", four,
                         "--drives", "0", "1", "2", "--out", tmp_path / "x.csv")
    assert code == 2 and "Traceback" not in err and str(four) in err and err.count("\n") == 1


def test_four_cables_drive_3_is_the_fourth_active_actuator(four_cables):
    cfg, robot_toml, log = four_cables
    robot = load_robot(robot_toml)
    _, rr = read_irma_robot(cfg)
    assert rr.drive_ids == (1, 2, 4, 5) and robot.n == 4
    out, report = read_irma_log(log, robot, config=cfg)
    assert report.drive_ids == (0, 1, 2, 3) and report.actuators == (1, 2, 4, 5)
    assert "drive 3 -> actuator 5" in report.drive_match
    assert not any("neither" in w for w in report.warnings)  # 0..3: the places of the active actuators
    np.testing.assert_allclose(out.dl[2:, 3], [_DC[e][3] * W for e in range(1, 5)], rtol=1e-8)


# -------------------------------------------------------------------- 4. the units of the transmission ratios
def test_a_pulley_ratio_in_rad_per_count_is_no_mismatch(four_cables):
    """The later layout stores rad per count: the log's own slope says so, no false 'pulley angle -84 %' warning."""
    cfg, robot_toml, log = four_cables
    _, report = read_irma_log(log, load_robot(robot_toml), config=cfg)
    pulley = [rc for rc in report.ratio_checks if rc.quantity == "pulley angle"]
    assert len(pulley) == 4 and all(rc.stored_unit == "rad per count" and rc.unit_from == "the log" for rc in pulley)
    assert all(rc.config_ratio == C and abs(rc.relative_difference) < 1e-6 for rc in pulley)
    assert not any("pulley angle" in w for w in report.warnings)
    assert not any("cable length" in w for w in report.warnings)
    assert "pulley rad/count, as the log's slopes show" in "\n".join(report.lines())


def test_the_2019_pulley_ratio_is_turns_per_count(imported_log):
    _, report = imported_log
    pulley = [rc for rc in report.ratio_checks if rc.quantity == "pulley angle"]
    assert all(rc.stored_unit == "turn per count" and rc.unit_from == "the log" for rc in pulley)
    assert all(rc.stored_unit == "m per count" for rc in report.ratio_checks if rc.quantity == "cable length")
    assert "pulley 2 pi x turn/count, as the log's slopes show" in "\n".join(report.lines())


def test_a_pulley_ratio_in_rad_in_the_2019_layout_gives_no_false_warning(tmp_path, imported):
    """Only the pulley ratio changed to rad per count: it used to give a 'pulley angle -84 %' warning per drive."""
    cfg = _config()
    for act in cfg["actuator"]:
        act["pulley"]["transmission_ratio"] *= 2 * math.pi
    _, report = read_irma_log(LOG, imported[0], config=_write_cfg(tmp_path, cfg))
    assert not any("pulley angle" in w or "-84" in w for w in report.warnings)
    pulley = [rc for rc in report.ratio_checks if rc.quantity == "pulley angle"]
    assert all(abs(rc.relative_difference) < 1e-5 and rc.max_mismatch < 1e-6 for rc in pulley)


def test_the_2019_log_against_the_later_configuration(tmp_path, imported_log, capsys):
    """The same run checked against the robot's configuration in the later layout: the same findings."""
    later = _write_cfg(tmp_path, later_layout(_config()), "later.json")
    _, r19 = imported_log
    _, report = read_irma_log(LOG, load_robot(ROBOT_TOML), config=later)
    for a, b in zip(report.ratio_checks, r19.ratio_checks):
        assert a.config_ratio == pytest.approx(b.config_ratio, rel=1e-15)
        assert a.max_mismatch == pytest.approx(b.max_mismatch, rel=1e-6, abs=1e-12)
    assert [w for w in report.warnings if "pulley" in w] == []
    assert sum("cable length" in w for w in report.warnings) == 3  # the real 0.9 .. 1.6 % winch differences
    code, out, err = run(capsys, "import-log", "--format", "irma-log", LOG, "--robot", ROBOT_TOML, "--config", later,
                         "--out", tmp_path / "l.csv")
    assert code == 0 and (tmp_path / "l.csv").read_bytes() == LOG_CSV.read_bytes()


def test_a_winch_ratio_in_mm_per_count_is_read_so(tmp_path, imported):
    cfg = _config()
    for act in cfg["actuator"]:
        act["winch"]["transmission_ratio"] *= 1e3
    _, report = read_irma_log(LOG, imported[0], config=_write_cfg(tmp_path, cfg))
    winch = [rc for rc in report.ratio_checks if rc.quantity == "cable length"]
    assert all(rc.stored_unit == "mm per count" for rc in winch)
    assert [round(100 * rc.relative_difference, 2) for rc in winch] == [1.58, 1.52, 0.9]  # the real differences only


def test_without_a_slope_the_pulley_unit_comes_from_the_value(tmp_path, four_cables):
    from cdprlib.io.irma.checks import stored_pulley_unit

    assert stored_pulley_unit(2 ** -18) == "turn per count" and stored_pulley_unit(C) == "rad per count"
    assert stored_pulley_unit(2.396844981071314e-05) == "rad per count" and stored_pulley_unit(1e-5) == "turn per count"
    assert stored_pulley_unit(1.234e-5) is None and stored_pulley_unit(0.75) is None  # no whole count a turn
    cfg, robot_toml, _ = four_cables
    lines = [",".join(f[:8] + ["5000"] + f[9:10] + ["0"]) for f in (ln.split(",") for ln in four_cable_log().splitlines())]
    path = _write(tmp_path, lines, "still.log")  # the pulleys never turn
    _, report = read_irma_log(path, load_robot(robot_toml), config=cfg)
    pulley = [rc for rc in report.ratio_checks if rc.quantity == "pulley angle"]
    assert all(rc.log_ratio is None and rc.stored_unit == "rad per count" and rc.unit_from == "the value"
               for rc in pulley)
    assert "(stored in rad per count: by the value)" in "\n".join(report.lines())


# -------------------------------------------------------------------- 6. unsettled sets and slack cables
def test_unsettled_and_slack_readings_in_physical_units(four_cables):
    cfg, robot_toml, log_path = four_cables
    log, report = read_irma_log(log_path, load_robot(robot_toml), config=cfg)
    (u,) = report.unsettled
    assert (u.k, u.equilibrium, u.cable, u.drive_id, u.speed) == (4, 3, 2, 1, 142747)
    assert u.cable_speed == pytest.approx(142747 * W * 1e3, rel=1e-6)  # 8.55 mm/s
    pushing, loose = report.slack
    assert (pushing.k, pushing.cable, pushing.drive_id, pushing.torque, pushing.pushing) == (3, 3, 2, 4.0, True)
    assert (loose.k, loose.cable, loose.drive_id, loose.torque, loose.pushing) == (5, 4, 3, -3.0, False)
    text = "\n".join(report.lines())
    assert "k = 4 (logged equilibrium e = 3): cable 2 (drive 1, line 14): cable speed 8.55 mm/s, 142747 counts/s" in text
    assert "k = 3 (logged equilibrium e = 2): cable 3 (drive 2, line 11): torque 4, pushes" in text
    assert "k = 5 (logged equilibrium e = 4): cable 4 (drive 3, line 20): torque -3, near zero" in text
    assert any("1 unsettled reading(s)" in w and "k = 4 cable 2 (drive 1) 8.55 mm/s" in w for w in report.warnings)
    assert any("2 slack cable reading(s)" in w for w in report.warnings)
    assert not any(re.search(r"moved at [0-9.]+ counts/s", w) for w in report.warnings)
    d = report.to_dict()
    assert d["unsettled"][0]["cable_speed"] == u.cable_speed and len(d["slack"]) == 2
    json.dumps(d, allow_nan=False)
    assert log.flags == ((3, "slack", "cable=3 drive=2 torque=4 permille_rated_torque: pushes"),
                         (4, "unsettled", "cable=2 drive=1 speed=8.55 mm/s (142747 counts/s)"),
                         (5, "slack", "cable=4 drive=3 torque=-3 permille_rated_torque: near zero (pulls less "
                          "than 10)"))


def test_import_log_writes_the_flags_into_the_log(four_cables, tmp_path, capsys):
    cfg, robot_toml, log_path = four_cables
    out = tmp_path / "four.csv"
    code, stdout, err = run(capsys, "import-log", "--format", "irma-log", log_path, "--robot", robot_toml,
                            "--config", cfg, "--out", out)
    assert code == 0
    lines = out.read_text().splitlines()
    assert lines[:4] == ["# tension_unit: permille_rated_torque",
                         "# slack: k=3 cable=3 drive=2 torque=4 permille_rated_torque: pushes",
                         "# unsettled: k=4 cable=2 drive=1 speed=8.55 mm/s (142747 counts/s)",
                         "# slack: k=5 cable=4 drive=3 torque=-3 permille_rated_torque: near zero (pulls less than 10)"]
    back = read_log(out, robot=load_robot(robot_toml))
    assert [f[:2] for f in back.flags] == [(3, "slack"), (4, "unsettled"), (5, "slack")]
    assert "cdpr import-log: unsettled: k=4 cable=2 drive=1 speed=8.55 mm/s (142747 counts/s)" in err
    assert "cdpr import-log: slack: k=3 cable=3 drive=2" in err and "drive 3 -> actuator 5" in err
    start = tmp_path / "start.csv"  # the start reading: rows k = e
    assert run(capsys, "import-log", "--format", "irma-log", log_path, "--robot", robot_toml, "--config", cfg,
               "--out", start, "--first-equilibrium", "start")[0] == 0
    assert [f[:2] for f in read_log(start, n=4).flags] == [(2, "slack"), (3, "unsettled"), (4, "slack")]


def test_a_slack_first_equilibrium_marks_both_start_rows(tmp_path, four_cables):
    cfg, robot_toml, _ = four_cables
    path = _write(tmp_path, _mutate(four_cable_log().splitlines(), 1, 7, "2"), "slack0.log")
    log, report = read_irma_log(path, load_robot(robot_toml), config=cfg)
    assert report.slack[0].k == 1 and report.slack[0].equilibrium == 0  # named as the set, like every check
    assert [f[:2] for f in log.flags if f[1] == "slack"][:2] == [(0, "slack"), (1, "slack")]


def test_every_torque_positive_is_a_warning(tmp_path, four_cables):
    cfg, robot_toml, _ = four_cables
    lines = [",".join(f[:6] + [str(abs(int(f[6])) + 20)] + f[7:])
             for f in (ln.split(",") for ln in four_cable_log().splitlines())]
    _, report = read_irma_log(_write(tmp_path, lines, "pos.log"), load_robot(robot_toml), config=cfg)
    assert len(report.slack) == 20 and any("every motor torque is positive" in w for w in report.warnings)


def test_a_2019_log_with_a_moving_drive_and_a_pushing_cable(tmp_path, capsys):
    """The real run with line 10 (drive 0, logged equilibrium 3) moving at 142747 counts/s and line 14
    (drive 4, logged equilibrium 4) pushing: both reported by k and cable, in mm/s, and flagged in the log."""
    lines = _mutate(_mutate(_log_lines(), 10, 6, "142747"), 14, 7, "4")
    path = _write(tmp_path, lines, "moving.log")
    out = tmp_path / "moving.csv"
    code, stdout, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                            "--config", CONFIG, "--out", out)
    assert code == 0
    assert "cdpr import-log: unsettled: k=4 cable=1 drive=0 speed=8.56 mm/s (142747 counts/s)" in err
    assert "cdpr import-log: slack: k=5 cable=2 drive=4 torque=4 permille_rated_torque: pushes" in err
    assert "k = 4 (logged equilibrium e = 3): cable 1 (drive 0, line 10): cable speed 8.56 mm/s" in stdout
    assert "k = 5 (logged equilibrium e = 4): cable 2 (drive 4, line 14): torque 4, pushes" in stdout
    assert "moved at 142747 counts/s" not in stdout
    text = out.read_text()
    assert text.splitlines()[1:3] == ["# unsettled: k=4 cable=1 drive=0 speed=8.56 mm/s (142747 counts/s)",
                                      "# slack: k=5 cable=2 drive=4 torque=4 permille_rated_torque: pushes"]
    back = read_log(out, robot=load_robot(ROBOT_TOML))
    assert [f[:2] for f in back.flags] == [(4, "unsettled"), (5, "slack")]
    committed = read_log(LOG_CSV)
    np.testing.assert_array_equal(back.dl, committed.dl)  # only T_2 at k = 5 differs
    assert np.sum(back.T != committed.T) == 1 and back.T[5, 1] == 4


def test_the_2019_run_has_no_flag(imported_log):
    log, report = imported_log
    assert report.unsettled == () and report.slack == () and log.flags == ()
    assert report.max_cable_speed == pytest.approx(1143 * 5.9936e-05, rel=1e-4)  # 0.0685 mm/s
    assert "cable speed 0.0685 mm/s" in "\n".join(report.lines())


# -------------------------------------------------------------------- 7. too few equilibria, counted right
@pytest.mark.parametrize("m, reading, lam, need", [
    (2, "set", 2, "at least 3 logged equilibria (4 with first equilibrium: start)"),
    (2, "start", 1, "at least 4 logged equilibria (3 with first equilibrium: set)"),
    (3, "start", 2, "at least 4 logged equilibria"), (1, "set", 1, "at least 3"), (1, "start", 0, "at least 4")])
def test_too_few_equilibria_says_how_many_sets_they_make(m, reading, lam, need, tmp_path, capsys, imported):
    from cdprlib.io.logs import LogError

    path = _write(tmp_path, _log_lines()[:3 * m], "short.log")
    with pytest.raises(LogError) as exc:
        read_irma_log(path, imported[0], config=CONFIG, first_equilibrium=reading)
    msg = str(exc.value)
    sets = "no measurement set" if lam == 0 else f"lam = {lam} measurement set{'s' if lam > 1 else ''} after the start"
    assert msg.startswith(f"{path}: {m} logged equilibri{'a' if m > 1 else 'um'}, ") and sets in msg
    assert "under the minimum of 3" in msg and need in msg
    code, out, err = run(capsys, "import-log", "--format", "irma-log", path, "--robot", ROBOT_TOML,
                         "--first-equilibrium", reading, "--out", tmp_path / "x.csv")
    assert code == 2 and out == "" and err.count("\n") == 1 and sets in err and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()

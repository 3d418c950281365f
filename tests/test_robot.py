"""Tests of cdprlib.robot: the robot model, the robot file format and its validation.

Bad files are written to ``tmp_path`` from a valid 2-cable description that each
test breaks in one place; every rejection must name the file, the cable (1-based)
and the field.
"""

from __future__ import annotations

import copy
import functools
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdprlib.robot import FRAME_TOLERANCE, Robot, RobotFileError, load_robot, save_robot

from tomlwriter import to_toml

DATA = Path(__file__).resolve().parents[1] / "data" / "robots"
PAPER = DATA / "cablecon2019.toml"
AS_PRINTED = DATA / "cablecon2019_as_printed.toml"


# --------------------------------------------------------------------------- helpers
def valid_dict() -> dict:
    """A valid 2-cable robot file, as the dict tomllib would return."""
    return {
        "name": "test robot",
        "gravity": 9.81,
        "platform": {"mass": 8.0, "center_of_mass": [0.0, 0.0, 0.182]},
        "cables": [
            {
                "d": [-2.030, -0.170, 0.806],
                "radius": 0.025,
                "attachment": [0.020, -0.287, 0.250],
                "x": [0, 1, 0],
                "y": [0, 0, -1],
                "z": [-1, 0, 0],
            },
            {
                "d": [0.066, 0.920, 0.757],
                "radius": 0.025,
                "attachment": [0.251, 0.153, 0.250],
                "x": [-1, 0, 0],
                "y": [0, 0, -1],
                "z": [0, -1, 0],
            },
        ],
    }


def write(tmp_path: Path, data: dict | str, name: str = "robot.toml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else to_toml(data), encoding="utf-8")
    return path


def assert_rejected(path: Path, *, field: str | None, cable: int | None = None, match: str | None = None) -> str:
    """Loading ``path`` fails; the message names the file, the cable and the field."""
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    err = info.value
    msg = str(err)
    assert str(path) in msg
    assert err.source == str(path)
    if cable is not None:
        assert f"cable {cable}" in msg
        assert err.cable == cable
    else:
        assert re.search(r"cable \d", msg) is None
        assert err.cable is None
    if field is not None:
        assert f"'{field}'" in msg
        assert err.field == field
    if match is not None:
        assert match in msg
    return msg


def broken(edit) -> dict:
    data = valid_dict()
    edit(data)
    return data


# --------------------------------------------------------------------------- the valid base file
def test_valid_base_file_loads(tmp_path):
    robot = load_robot(write(tmp_path, valid_dict()))
    assert robot.n == 2
    assert robot.source == str(tmp_path / "robot.toml")
    np.testing.assert_array_equal(robot.frames[1], [[-1, 0, 0], [0, 0, -1], [0, -1, 0]])


def test_integers_are_accepted_as_numbers(tmp_path):
    data = valid_dict()
    data["gravity"] = 10
    data["platform"]["mass"] = 8
    data["cables"][0]["d"] = [-2, 0, 1]
    robot = load_robot(write(tmp_path, data))
    assert robot.gravity == 10.0 and isinstance(robot.gravity, float)
    assert robot.mass == 8.0 and isinstance(robot.mass, float)
    assert robot.d.dtype == np.float64
    np.testing.assert_array_equal(robot.d[0], [-2.0, 0.0, 1.0])


# --------------------------------------------------------------------------- missing keys
@pytest.mark.parametrize("key", ["name", "gravity", "platform", "cables"])
def test_missing_top_level_key(tmp_path, key):
    path = write(tmp_path, broken(lambda d: d.pop(key)))
    assert_rejected(path, field=key, match="missing")


@pytest.mark.parametrize("key", ["mass", "center_of_mass"])
def test_missing_platform_key(tmp_path, key):
    path = write(tmp_path, broken(lambda d: d["platform"].pop(key)))
    assert_rejected(path, field=f"platform.{key}", match="missing")


@pytest.mark.parametrize("key", ["d", "radius", "attachment", "x", "y", "z"])
@pytest.mark.parametrize("cable", [1, 2])
def test_missing_cable_key(tmp_path, key, cable):
    path = write(tmp_path, broken(lambda d: d["cables"][cable - 1].pop(key)))
    assert_rejected(path, cable=cable, field=key, match="missing")


# --------------------------------------------------------------------------- unknown keys
def test_unknown_top_level_key(tmp_path):
    path = write(tmp_path, broken(lambda d: d.update(units="SI")))
    assert_rejected(path, field="units", match="unknown")


def test_unknown_platform_key(tmp_path):
    path = write(tmp_path, broken(lambda d: d["platform"].update(inertia=[1, 1, 1])))
    assert_rejected(path, field="platform.inertia", match="unknown")


def test_unknown_cable_key(tmp_path):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(length=1.5)))
    assert_rejected(path, cable=2, field="length", match="unknown")


def test_unknown_table_is_rejected(tmp_path):
    text = to_toml(valid_dict()) + "[extra]\nfoo = 1\n"
    assert_rejected(write(tmp_path, text), field="extra", match="unknown")


# --------------------------------------------------------------------------- vector lengths
@pytest.mark.parametrize("length", [0, 2, 4])
@pytest.mark.parametrize("key", ["d", "attachment", "x", "y", "z"])
def test_wrong_vector_length_in_cable(tmp_path, key, length):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update({key: [0.0] * length})))
    assert_rejected(path, cable=2, field=key, match=f"got {length} element")


@pytest.mark.parametrize("length", [2, 4])
def test_wrong_vector_length_center_of_mass(tmp_path, length):
    path = write(tmp_path, broken(lambda d: d["platform"].update(center_of_mass=[0.0] * length)))
    assert_rejected(path, field="platform.center_of_mass", match=f"got {length} elements")


def test_vector_given_as_scalar(tmp_path):
    path = write(tmp_path, broken(lambda d: d["cables"][0].update(d=1.0)))
    assert_rejected(path, cable=1, field="d", match="expected an array of 3 numbers")


# --------------------------------------------------------------------------- non-numbers
@pytest.mark.parametrize(
    "bad", ["0.025", True, False, [0.025], {"r": 0.025}], ids=["string", "true", "false", "array", "table"]
)
def test_radius_not_a_number(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(radius=bad)))
    assert_rejected(path, cable=2, field="radius", match="expected a number")


@pytest.mark.parametrize("bad", [True, "1", [1, 2]], ids=["bool", "string", "nested"])
@pytest.mark.parametrize("key", ["d", "attachment", "x"])
def test_vector_element_not_a_number(tmp_path, key, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][0].update({key: [0, bad, 0]})))
    assert_rejected(path, cable=1, field=key, match="element 2 must be a number")


@pytest.mark.parametrize("bad", [True, "8"])
def test_mass_not_a_number(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["platform"].update(mass=bad)))
    assert_rejected(path, field="platform.mass", match="expected a number")


@pytest.mark.parametrize("bad", [True, "9.81"])
def test_gravity_not_a_number(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d.update(gravity=bad)))
    assert_rejected(path, field="gravity", match="expected a number")


def test_center_of_mass_bool_element(tmp_path):
    path = write(tmp_path, broken(lambda d: d["platform"].update(center_of_mass=[0, 0, False])))
    assert_rejected(path, field="platform.center_of_mass", match="element 3 must be a number")


def test_integer_too_large_for_float(tmp_path):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(d=[0, 10**400, 0])))
    assert_rejected(path, cable=2, field="d", match="too large")


# --------------------------------------------------------------------------- non-finite
NONFINITE = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
@pytest.mark.parametrize("key", ["d", "attachment", "x", "y", "z"])
def test_nonfinite_vector_element_in_cable(tmp_path, key, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update({key: [0.0, 0.0, bad]})))
    assert_rejected(path, cable=2, field=key, match="finite")


@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
def test_nonfinite_radius(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][0].update(radius=bad)))
    assert_rejected(path, cable=1, field="radius", match="finite")


@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
def test_nonfinite_center_of_mass(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["platform"].update(center_of_mass=[bad, 0, 0])))
    assert_rejected(path, field="platform.center_of_mass", match="finite")


@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
def test_nonfinite_mass(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["platform"].update(mass=bad)))
    assert_rejected(path, field="platform.mass", match="finite")


@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
def test_nonfinite_gravity(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d.update(gravity=bad)))
    assert_rejected(path, field="gravity", match="finite")


# --------------------------------------------------------------------------- positivity
@pytest.mark.parametrize("bad", [0, 0.0, -8.0])
def test_mass_not_positive(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["platform"].update(mass=bad)))
    assert_rejected(path, field="platform.mass", match="> 0")


@pytest.mark.parametrize("bad", [0, -0.0, -0.025])
def test_radius_not_positive(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(radius=bad)))
    assert_rejected(path, cable=2, field="radius", match="> 0")


@pytest.mark.parametrize("bad", [0, -9.81])
def test_gravity_not_positive(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d.update(gravity=bad)))
    assert_rejected(path, field="gravity", match="> 0")


# --------------------------------------------------------------------------- cables / tables
def test_zero_cables(tmp_path):
    path = write(tmp_path, broken(lambda d: d.update(cables=[])))
    assert_rejected(path, field="cables", match="at least one cable")


@pytest.mark.parametrize(
    "bad, cable, field",
    [(3, None, "cables"), ("none", None, "cables"), ([1, 2], 1, None)],
    ids=["int", "string", "array-of-ints"],
)
def test_cables_not_an_array_of_tables(tmp_path, bad, cable, field):
    path = write(tmp_path, broken(lambda d: d.update(cables=bad)))
    assert_rejected(path, cable=cable, field=field, match="table")


def test_platform_not_a_table(tmp_path):
    path = write(tmp_path, broken(lambda d: d.update(platform=8.0)))
    assert_rejected(path, field="platform", match="must be a table")


# --------------------------------------------------------------------------- name
@pytest.mark.parametrize("bad", ["", "   "], ids=["empty", "blank"])
def test_name_blank(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d.update(name=bad)))
    assert_rejected(path, field="name", match="non-blank")


@pytest.mark.parametrize("bad", [3, True, ["a"]])
def test_name_not_a_string(tmp_path, bad):
    path = write(tmp_path, broken(lambda d: d.update(name=bad)))
    assert_rejected(path, field="name", match="must be a string")


# --------------------------------------------------------------------------- pulley frames
def test_frame_axis_not_unit(tmp_path):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(x=[-1.001, 0, 0])))
    assert_rejected(path, cable=2, field="x", match="unit vector")


@pytest.mark.parametrize("key", ["y", "z"])
def test_frame_axis_zero_vector(tmp_path, key):
    path = write(tmp_path, broken(lambda d: d["cables"][0].update({key: [0, 0, 0]})))
    assert_rejected(path, cable=1, field=key, match="unit vector")


def test_frame_axes_not_orthogonal(tmp_path):
    s = math.sqrt(0.5)
    # y is a unit vector, but at 45 degrees from x = e_y
    path = write(tmp_path, broken(lambda d: d["cables"][0].update(y=[0, s, -s])))
    assert_rejected(path, cable=1, field="y", match="orthogonal")


def test_frame_z_not_orthogonal_to_y(tmp_path):
    s = math.sqrt(0.5)
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(z=[0, -s, -s])))
    assert_rejected(path, cable=2, field="z", match="orthogonal")


def test_frame_left_handed(tmp_path):
    # cable 2: x = -e_x, y = -e_z, so x × y = -e_y; z = +e_y makes it left-handed
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(z=[0, 1, 0])))
    assert_rejected(path, cable=2, field="z", match="left-handed")


def test_frame_tolerance_boundary(tmp_path):
    """A perturbation well below FRAME_TOLERANCE passes; one well above fails."""
    small = FRAME_TOLERANCE / 100
    ok = broken(lambda d: d["cables"][0].update(x=[0, 1 + small, 0]))
    robot = load_robot(write(tmp_path, ok, "ok.toml"))
    assert robot.frames[0, 0, 1] == 1 + small  # stored as given, not re-normalised
    big = FRAME_TOLERANCE * 100
    bad = broken(lambda d: d["cables"][0].update(x=[0, 1 + big, 0]))
    assert_rejected(write(tmp_path, bad, "bad.toml"), cable=1, field="x", match="unit vector")


def test_frame_error_names_the_right_cable(tmp_path):
    """An error in the second [[cables]] table is reported as cable 2, not cable 1 or 0."""
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(y=[0, 0, 1])))
    msg = assert_rejected(path, cable=2, field="z")
    assert "cable 1" not in msg and "cable 0" not in msg


# --------------------------------------------------------------------------- file level
def test_toml_syntax_error(tmp_path):
    text = to_toml(valid_dict()).replace("radius = 0.025", "radius = = 0.025", 1)
    path = write(tmp_path, text)
    msg = assert_rejected(path, field=None, match="TOML syntax error")
    assert "line" in msg
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    assert info.value.__cause__ is not None  # the tomllib error is chained


def test_toml_duplicate_key(tmp_path):
    text = to_toml(valid_dict()).replace("gravity = 9.81", "gravity = 9.81\ngravity = 9.80", 1)
    msg = assert_rejected(write(tmp_path, text), field=None, match="TOML syntax error")
    assert "line" in msg


def test_file_does_not_exist(tmp_path):
    path = tmp_path / "nowhere.toml"
    assert_rejected(path, field=None, match="does not exist")


def test_path_is_a_directory(tmp_path):
    assert_rejected(tmp_path, field=None, match="directory")


def test_file_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(to_toml(valid_dict()).replace("test robot", "r\u00e9sum\u00e9").encode("latin-1"))
    assert_rejected(path, field=None, match="not UTF-8")


def test_error_is_a_value_error_and_pickles(tmp_path):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update(radius=-1.0)))
    with pytest.raises(ValueError) as info:
        load_robot(path)
    err = info.value
    assert isinstance(err, RobotFileError)
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err)
    assert (back.source, back.cable, back.field, back.reason) == (err.source, err.cable, err.field, err.reason)


# --------------------------------------------------------------------------- programmatic construction
def robot_kwargs(**changes) -> dict:
    kwargs = dict(
        name="prog",
        gravity=9.81,
        mass=8.0,
        center_of_mass=np.array([0.0, 0.0, 0.182]),
        d=np.array([[-2.030, -0.170, 0.806], [0.066, 0.920, 0.757]]),
        radius=np.array([0.025, 0.025]),
        attachment=np.array([[0.020, -0.287, 0.250], [0.251, 0.153, 0.250]]),
        frames=np.array([[[0, 1, 0], [0, 0, -1], [-1, 0, 0]], [[-1, 0, 0], [0, 0, -1], [0, -1, 0]]], dtype=float),
    )
    kwargs.update(changes)
    return kwargs


def test_direct_construction_is_validated():
    with pytest.raises(RobotFileError) as info:
        Robot(**robot_kwargs(radius=np.array([0.025, -0.01])))
    msg = str(info.value)
    assert "<in-memory robot>" in msg and "cable 2" in msg and "'radius'" in msg


def test_direct_construction_uses_source_in_messages():
    with pytest.raises(RobotFileError, match=r"^made/up\.toml: field 'platform\.mass'"):
        Robot(**robot_kwargs(mass=0.0, source="made/up.toml"))


@pytest.mark.parametrize(
    "field, value, expected",
    [
        ("d", np.zeros((2, 2)), "'d'"),
        ("d", np.zeros((0, 3)), "'cables'"),
        ("radius", np.ones(3), "'radius'"),
        ("attachment", np.zeros((3, 3)), "'attachment'"),
        ("frames", np.zeros((2, 3)), "'frames'"),
        ("center_of_mass", np.zeros(2), "'platform.center_of_mass'"),
        ("d", [[0, 0], [0, 0, 0]], "'d'"),  # ragged
        ("d", "abc", "'d'"),
        ("radius", np.array([True, True]), "'radius'"),
    ],
)
def test_direct_construction_checks_shapes(field, value, expected):
    with pytest.raises(RobotFileError) as info:
        Robot(**robot_kwargs(**{field: value}))
    assert expected in str(info.value)


@pytest.mark.parametrize("field", ["mass", "gravity"])
def test_direct_construction_rejects_bool_scalars(field):
    with pytest.raises(RobotFileError, match="expected a number"):
        Robot(**robot_kwargs(**{field: True}))


def test_direct_construction_rejects_left_handed_frame():
    frames = robot_kwargs()["frames"].copy()
    frames[0, 2] *= -1
    with pytest.raises(RobotFileError) as info:
        Robot(**robot_kwargs(frames=frames))
    assert "cable 1" in str(info.value) and "'z'" in str(info.value)


def test_arrays_are_read_only_float_copies():
    kwargs = robot_kwargs(d=[[-2, 0, 1], [0, 1, 1]])  # a list of ints
    caller_frames = kwargs["frames"]
    robot = Robot(**kwargs)
    for name in ("center_of_mass", "d", "radius", "attachment", "frames"):
        arr = getattr(robot, name)
        assert arr.dtype == np.float64
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[...] = 0.0
    # the robot owns its data: changing the caller's array does not change the robot
    caller_frames[0, 0, 0] = 5.0
    assert robot.frames[0, 0, 0] == 0.0
    assert not np.shares_memory(robot.frames, caller_frames)


def test_loaded_arrays_are_read_only():
    robot = load_robot(PAPER)
    for name in ("center_of_mass", "d", "radius", "attachment", "frames"):
        with pytest.raises(ValueError):
            getattr(robot, name)[0] = 1.0


def test_robot_is_frozen():
    robot = Robot(**robot_kwargs())
    with pytest.raises(AttributeError):
        robot.mass = 1.0  # type: ignore[misc]


def test_hashable_by_identity_and_usable_as_cache_key():
    a = Robot(**robot_kwargs())
    b = Robot(**robot_kwargs())
    assert a == a and a != b  # identity, not value, equality
    assert hash(a) == object.__hash__(a)  # identity hash
    assert len({a, b, a}) == 2

    calls = []

    @functools.lru_cache(maxsize=None)
    def total_radius(robot: Robot) -> float:
        calls.append(robot)
        return float(robot.radius.sum())

    assert total_radius(a) == pytest.approx(0.05)
    assert total_radius(a) == pytest.approx(0.05)
    assert total_radius(b) == pytest.approx(0.05)
    assert calls == [a, b]


def test_source_path_like_is_stored_as_str(tmp_path):
    robot = Robot(**robot_kwargs(source=tmp_path / "x.toml"))
    assert robot.source == str(tmp_path / "x.toml")


# --------------------------------------------------------------------------- dict and file round trips
def assert_same_robot(a: Robot, b: Robot) -> None:
    assert a.name == b.name
    assert a.gravity == b.gravity and a.mass == b.mass
    for name in ("center_of_mass", "d", "radius", "attachment", "frames"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape
        # bit-identical, including the sign of zero
        assert x.tobytes() == y.tobytes(), name


def test_to_dict_has_exactly_the_file_keys():
    data = load_robot(PAPER).to_dict()
    assert set(data) == {"name", "gravity", "platform", "cables"}
    assert set(data["platform"]) == {"mass", "center_of_mass"}
    assert len(data["cables"]) == 3
    for cable in data["cables"]:
        assert set(cable) == {"d", "radius", "attachment", "x", "y", "z"}
        assert all(type(v) is float for v in cable["d"])
    assert Robot.from_dict(data).source is None


def test_from_dict_roundtrip():
    robot = load_robot(PAPER)
    assert_same_robot(Robot.from_dict(robot.to_dict()), robot)


def test_save_load_roundtrip_paper(tmp_path):
    robot = load_robot(PAPER)
    path = tmp_path / "copy.toml"
    save_robot(robot, path)
    back = load_robot(path)
    assert_same_robot(back, robot)
    assert back.source == str(path)
    # the written file is itself a valid file with exactly the format's keys
    assert "[[cables]]" in path.read_text(encoding="utf-8")


def test_save_escapes_awkward_names(tmp_path):
    robot = Robot(**robot_kwargs(name='quote " backslash \\ tab\t newline\n del\x7f bell\x07 é ü 漢'))
    path = tmp_path / "awkward.toml"
    save_robot(robot, path)
    assert load_robot(path).name == robot.name


def test_save_keeps_extreme_floats(tmp_path):
    kwargs = robot_kwargs()
    kwargs["d"] = np.array([[5e-324, -0.0, 1e3], [0.1 + 0.2, -1e-5, 123.456789123456789]])
    kwargs["radius"] = np.array([2.2250738585072014e-308, 999.9999999999999])
    robot = Robot(**kwargs)
    path = tmp_path / "extreme.toml"
    save_robot(robot, path)
    assert_same_robot(load_robot(path), robot)
    assert math.copysign(1.0, load_robot(path).d[0, 1]) == -1.0


@st.composite
def rotations(draw):
    """A uniformly-ish random proper rotation matrix (rows = a right-handed frame)."""
    q = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
    norm = np.linalg.norm(q)
    if norm < 1e-3:
        q, norm = np.array([1.0, 0.0, 0.0, 0.0]), 1.0
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


coords = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=0.0, max_value=1e3, exclude_min=True, allow_nan=False, allow_infinity=False)
masses = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)
gravities = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)
vec3 = st.lists(coords, min_size=3, max_size=3)


@st.composite
def robots(draw):
    n = draw(st.integers(min_value=1, max_value=5))
    return Robot(
        name=draw(st.text(st.characters(codec="utf-8"), min_size=1, max_size=20).filter(str.strip)),
        gravity=draw(gravities),
        mass=draw(masses),
        center_of_mass=np.array(draw(vec3)),
        d=np.array(draw(st.lists(vec3, min_size=n, max_size=n, unique_by=tuple))),  # no two cables coincide
        radius=np.array(draw(st.lists(positive, min_size=n, max_size=n))),
        attachment=np.array(draw(st.lists(vec3, min_size=n, max_size=n))),
        frames=np.array(draw(st.lists(rotations(), min_size=n, max_size=n))),
    )


@settings(max_examples=150, deadline=None)
@given(robot=robots())
def test_roundtrip_property(tmp_path_factory, robot):
    assert robot.n in range(1, 6)
    assert_same_robot(Robot.from_dict(robot.to_dict()), robot)
    path = tmp_path_factory.mktemp("rt") / "robot.toml"
    save_robot(robot, path)
    back = load_robot(path)
    assert_same_robot(back, robot)
    # and a second save writes the very same text
    path2 = path.with_name("again.toml")
    save_robot(back, path2)
    assert path2.read_text(encoding="utf-8") == path.read_text(encoding="utf-8")


# --------------------------------------------------------------------------- the paper's robot
def test_paper_robot_values():
    robot = load_robot(PAPER)
    assert robot.n == 3
    assert robot.name == "cablecon2019"
    assert robot.gravity == 9.81
    assert robot.mass == 8.0
    np.testing.assert_array_equal(robot.center_of_mass, [0.0, 0.0, 0.182])
    np.testing.assert_array_equal(
        robot.d, [[-2.030, -0.170, 0.806], [0.066, 0.920, 0.757], [-2.043, 2.241, 0.738]]
    )
    np.testing.assert_array_equal(robot.radius, [0.025, 0.025, 0.025])
    np.testing.assert_array_equal(
        robot.attachment, [[0.020, -0.287, 0.250], [0.251, 0.153, 0.250], [-0.211, 0.153, 0.250]]
    )
    ex, ey, ez = np.eye(3)
    expected_frames = np.array([[ey, -ez, -ex], [-ex, -ez, -ey], [-ey, ez, -ex]])
    np.testing.assert_array_equal(robot.frames, expected_frames)


def test_paper_frames_are_right_handed_rotations():
    robot = load_robot(PAPER)
    for i in range(robot.n):
        f = robot.frames[i]
        np.testing.assert_array_equal(np.cross(f[0], f[1]), f[2])
        np.testing.assert_array_equal(f @ f.T, np.eye(3))
        assert np.linalg.det(f) == pytest.approx(1.0)


def test_paper_attachments_form_near_equilateral_triangle():
    """The erratum: with x_3 = -0.211 the sides are 0.497, 0.497, 0.462 m; as printed A_2A_3 is 4 cm."""
    a = load_robot(PAPER).attachment
    sides = [np.linalg.norm(a[i] - a[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    np.testing.assert_allclose(sides, [0.497, 0.497, 0.462], atol=1e-3)
    assert max(sides) / min(sides) < 1.1
    p = load_robot(AS_PRINTED).attachment
    assert np.linalg.norm(p[1] - p[2]) == pytest.approx(0.040)


def test_as_printed_differs_only_in_attachment_3_x():
    fixed, printed = load_robot(PAPER), load_robot(AS_PRINTED)
    assert printed.attachment[2, 0] == 0.211
    assert fixed.attachment[2, 0] == -0.211
    assert (fixed.gravity, fixed.mass) == (printed.gravity, printed.mass)
    for name in ("center_of_mass", "d", "radius", "frames"):
        np.testing.assert_array_equal(getattr(fixed, name), getattr(printed, name))
    diff = fixed.attachment != printed.attachment
    assert diff.sum() == 1 and diff[2, 0]
    assert fixed.name != printed.name  # the names tell the two apart in messages


def test_paper_files_document_the_erratum():
    for path in (PAPER, AS_PRINTED):
        text = path.read_text(encoding="utf-8")
        assert "0.211" in text and "printed" in text.lower()
    assert "ERRATUM" in PAPER.read_text(encoding="utf-8")


def test_describe_mentions_name_cables_and_source():
    robot = load_robot(PAPER)
    text = robot.describe()
    lines = text.splitlines()
    assert "cablecon2019" in lines[0] and "3 cables" in lines[0] and str(PAPER) in lines[0]
    assert "8 kg" in text and "9.81" in text
    assert [ln.strip().split(":")[0] for ln in lines[2:]] == ["cable 1", "cable 2", "cable 3"]
    assert "-0.211" in lines[4]


# --------------------------------------------------------------------------- limits of the model
def _cable(k: int) -> dict:
    """A valid cable table, pulleys spread around the platform."""
    a = 2 * math.pi * k / 7
    return {"d": [2 * math.cos(a), 2 * math.sin(a), 1.0], "radius": 0.02,
            "attachment": [0.2 * math.cos(a), 0.2 * math.sin(a), 0.1], "x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}


@pytest.mark.parametrize("n", [6, 7, 12])
def test_more_than_five_cables_is_rejected_at_load(tmp_path, n):
    path = write(tmp_path, broken(lambda d: d.update(cables=[_cable(k) for k in range(n)])))
    assert_rejected(path, field="cables", match=f"n = {n} cables")
    assert "1..5" in str(pytest.raises(RobotFileError, load_robot, path).value)


def test_five_cables_load(tmp_path):
    assert load_robot(write(tmp_path, broken(lambda d: d.update(cables=[_cable(k) for k in range(5)])))).n == 5


@pytest.mark.parametrize("bad", [-1e300, 1000.5, -2e3])
@pytest.mark.parametrize("key", ["d", "attachment"])
def test_coordinates_beyond_1e3_m_are_rejected(tmp_path, key, bad):
    path = write(tmp_path, broken(lambda d: d["cables"][1].update({key: [0.0, bad, 0.0]})))
    msg = assert_rejected(path, cable=2, field=key, match="<= 1000 m")
    assert repr(bad) in msg


def test_center_of_mass_and_radius_beyond_1e3_m_are_rejected(tmp_path):
    path = write(tmp_path, broken(lambda d: d["platform"].update(center_of_mass=[0.0, 0.0, 1e4])))
    assert_rejected(path, field="platform.center_of_mass", match="<= 1000 m")
    path = write(tmp_path, broken(lambda d: d["cables"][0].update(radius=1e300)))
    assert_rejected(path, cable=1, field="radius", match="<= 1000 m")


def test_coordinates_at_the_bound_load(tmp_path):
    data = valid_dict()
    data["cables"][0]["d"] = [-1e3, 1e3, 5e-324]
    data["platform"]["center_of_mass"] = [0.0, 0.0, -1e3]
    assert load_robot(write(tmp_path, data)).d[0, 0] == -1e3


@pytest.mark.parametrize("field,value,match", [
    ("platform.mass", 1e-7, "1e-06 .. 1e+06 kg"), ("platform.mass", 1e300, "1e-06 .. 1e+06 kg"),
    ("gravity", 1e-4, "0.001 .. 1000 m/s^2"), ("gravity", 1e4, "0.001 .. 1000 m/s^2"),
])
def test_mass_and_gravity_outside_their_range_are_rejected(tmp_path, field, value, match):
    def edit(d):
        if field == "gravity":
            d["gravity"] = value
        else:
            d["platform"]["mass"] = value
    assert_rejected(write(tmp_path, broken(edit)), field=field, match=match)


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    """A BOM (as some editors write it) is accepted, as the log reader does."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + to_toml(valid_dict()).encode("utf-8"))
    assert load_robot(path).n == 2


def test_coinciding_cables_are_rejected_at_load(tmp_path):
    """Two cables with the same pulley point and attachment are one cable twice: Eq. (12) is singular everywhere."""
    path = write(tmp_path, broken(lambda d: d["cables"].append(copy.deepcopy(d["cables"][0]))))
    assert_rejected(path, cable=3, field="d", match="coincides with cable 1")
    # the same pulley point with another attachment is a robot
    data = broken(lambda d: d["cables"].append(dict(copy.deepcopy(d["cables"][0]), attachment=[0.1, 0.1, 0.1])))
    assert load_robot(write(tmp_path, data)).n == 3


# --------------------------------------------------------------------------- gravity vector
def test_gravity_as_a_vector_round_trips(tmp_path):
    g = [-0.0692, 0.1535, -9.8052]  # about 1 deg from -z, as a base frame that is not levelled
    path = write(tmp_path, broken(lambda d: d.update(gravity=g)))
    robot = load_robot(path)
    np.testing.assert_array_equal(robot.gravity_vector, g)
    assert robot.gravity == pytest.approx(float(np.linalg.norm(g)), rel=1e-15)
    assert not robot.gravity_along_minus_z and 0.9 < robot.gravity_tilt_deg < 1.1
    assert "deg from -z" in robot.describe()
    save_robot(robot, tmp_path / "again.toml")
    again = load_robot(tmp_path / "again.toml")
    np.testing.assert_array_equal(again.gravity_vector, g)
    assert "gravity = [" in (tmp_path / "again.toml").read_text()


def test_gravity_number_means_minus_z_and_is_written_as_a_number(tmp_path):
    robot = load_robot(PAPER)
    np.testing.assert_array_equal(robot.gravity_vector, [0.0, 0.0, -9.81])
    assert robot.gravity_along_minus_z and robot.gravity_tilt_deg == 0.0
    assert robot.to_dict()["gravity"] == 9.81


def test_dataclasses_replace_keeps_the_gravity_vector():
    import dataclasses
    tilted = dataclasses.replace(load_robot(PAPER), gravity=[0.1, 0.2, -9.8], gravity_vector=None)
    again = dataclasses.replace(tilted, name="renamed")
    np.testing.assert_array_equal(again.gravity_vector, [0.1, 0.2, -9.8])
    with pytest.raises(RobotFileError, match="disagree"):
        dataclasses.replace(tilted, gravity=5.0)


@pytest.mark.parametrize("bad, match", [
    ([0.0, 0.0], "3 numbers"), ([0.0, 0.0, float("nan")], "finite"), ([0.0, 0.0, 0.0], "> 0"),
    ([0.0, True, -9.81], "must be a number"), ([0.0, 0.0, -1e5], "0.001 .. 1000"),
])
def test_bad_gravity_vectors_are_rejected(tmp_path, bad, match):
    path = write(tmp_path, broken(lambda d: d.update(gravity=bad)))
    assert_rejected(path, field="gravity", match=match)

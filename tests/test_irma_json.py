"""The IRMA configuration's JSON text (cdprlib.io.irma.jsontext): where a key's value is, for messages.

A configuration whose ``rotation_parametrization`` is not a top-level key (a later layout
of the lab's files keeps it under ``platform``) once made ``cdpr import-robot`` and
``import-log --config`` loop for ever while looking for the line of the missing key; then
it was refused; now it is read. The commands are run here in a subprocess with a timeout,
so that such a loop fails the test instead of hanging it. The property tests feed random
JSON texts (random nesting, keys with dots and brackets, missing keys, keys of either
layout in odd places, numbers too long for Python) to the position finder, to
``load_json`` and to ``read_irma_robot``: each ends, quickly, with a robot or an
:class:`~cdprlib.io.irma.IrmaFormatError` that names the file.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import pathlib
import re
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdprlib.io.irma import IrmaFormatError, read_irma_robot
from cdprlib.io.irma.jsontext import JsonText, key_path, load_json, value_lines
from cdprlib.robot import load_robot

ROOT = pathlib.Path(__file__).resolve().parents[1]
REAL = ROOT / "data" / "real" / "grab33_2019"
CONFIG = REAL / "Grab_prototype_33.json"
LOG = REAL / "data.log"
ROBOT_TOML = REAL / "grab33.toml"

#: Seconds after which a run counts as a loop. Not a measure of speed: these take a second
#: or two; the bound only turns a loop into a failure instead of a hung test suite.
HANG_GUARD = 120


@contextlib.contextmanager
def no_hang(seconds: float = HANG_GUARD):
    """Fail the test (instead of hanging) when the block runs for more than ``seconds``."""
    if threading.current_thread() is not threading.main_thread():  # pragma: no cover - pytest runs in main
        yield
        return

    def loop(signum, frame):
        raise AssertionError(f"did not finish in {seconds} s: it loops")

    previous = signal.signal(signal.SIGALRM, loop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _later_layout(tmp_path) -> pathlib.Path:
    """The real configuration with ``rotation_parametrization`` moved under ``platform``."""
    cfg = json.loads(CONFIG.read_text())
    cfg["platform"]["rotation_parametrization"] = cfg.pop("rotation_parametrization")
    path = tmp_path / "later.json"
    path.write_text(json.dumps(cfg, indent=2))
    return path


def _cdpr(*argv):
    try:
        return subprocess.run([sys.executable, "-m", "cdprlib", *map(str, argv)], capture_output=True, text=True,
                              timeout=HANG_GUARD, cwd=ROOT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"cdpr {argv[0]} did not finish in {HANG_GUARD} s: it loops")


# ------------------------------------------------------------------ the loop, fixed; the later layout read
@pytest.mark.parametrize("command", ["import-robot", "import-log"])
def test_rotation_parametrization_not_at_the_top_level(command, tmp_path):
    """The later layout (under ``platform``) is read, by the commands as in the library: the same robot and log."""
    path = _later_layout(tmp_path)
    out = tmp_path / "out"
    if command == "import-robot":
        done = _cdpr("import-robot", "--format", "irma-json", path, "--out", out)
    else:
        done = _cdpr("import-log", "--format", "irma-log", LOG, "--robot", ROBOT_TOML, "--config", path, "--out", out)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    if command == "import-robot":
        assert "(platform.rotation_parametrization)" in done.stdout
        robot, committed = load_robot(out), load_robot(ROBOT_TOML)
        for attr in ("d", "radius", "attachment", "frames", "center_of_mass", "gravity_vector"):
            np.testing.assert_array_equal(getattr(robot, attr), getattr(committed, attr))
    else:
        assert out.read_bytes() == (REAL / "grab33_log.csv").read_bytes()


def test_rotation_parametrization_missing_in_process(tmp_path):
    cfg = json.loads(CONFIG.read_text())
    del cfg["rotation_parametrization"]
    path = tmp_path / "none.json"
    path.write_text(json.dumps(cfg, indent=2))
    with no_hang(), pytest.raises(IrmaFormatError, match="missing, at the top level and under 'platform'") as exc:
        read_irma_robot(path)
    e = exc.value
    assert (e.source, e.field, e.line) == (str(path), "rotation_parametrization", None)


@pytest.mark.parametrize("top, under", [("TAYT_BRYAN", "RPY"), ("EULER_ZYZ", "TAIT_BRYAN"), ("RPY", ["RPY"])])
def test_rotation_parametrization_in_both_places_must_agree(top, under, tmp_path, capsys):
    cfg = json.loads(CONFIG.read_text())
    cfg["rotation_parametrization"], cfg["platform"]["rotation_parametrization"] = top, under
    path = tmp_path / "both.json"
    path.write_text(json.dumps(cfg, indent=2))
    with pytest.raises(IrmaFormatError, match=r"disagrees with the top-level rotation_parametrization, string "
                       rf"'{top}' \(line 2\): the file must give one angle convention") as exc:
        read_irma_robot(path)
    e = exc.value
    assert e.field == "platform.rotation_parametrization"
    assert '"rotation_parametrization"' in path.read_text().splitlines()[e.line - 1] and e.line > 2
    from cdprlib.cli import main
    assert main(["import-robot", "--format", "irma-json", str(path), "--out", str(tmp_path / "r.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cdpr: error: {path}: line {e.line}: field 'platform.rotation_parametrization'")
    assert "Traceback" not in err and not (tmp_path / "r.toml").exists()


@pytest.mark.parametrize("top, under", [("TAYT_BRYAN", "TAIT_BRYAN"), ("TAIT_BRYAN", "TAIT_BRYAN")])
def test_rotation_parametrization_in_both_places_agreeing_is_read(top, under, tmp_path):
    cfg = json.loads(CONFIG.read_text())
    cfg["rotation_parametrization"], cfg["platform"]["rotation_parametrization"] = top, under
    path = tmp_path / "both.json"
    path.write_text(json.dumps(cfg))
    robot, report = read_irma_robot(path)
    assert robot.n == 3 and report.rotation_key == "rotation_parametrization and platform.rotation_parametrization"
    assert not any("rotation_parametrization" in key for key, _ in report.unmapped)


def test_rotation_parametrization_under_platform_must_be_tait_bryan(tmp_path):
    path = _later_layout(tmp_path)
    cfg = json.loads(path.read_text())
    cfg["platform"]["rotation_parametrization"] = "QUATERNION"
    path.write_text(json.dumps(cfg, indent=2))
    with pytest.raises(IrmaFormatError, match="must be TAYT_BRYAN.*got string 'QUATERNION'") as exc:
        read_irma_robot(path)
    assert exc.value.field == "platform.rotation_parametrization" and exc.value.line is not None


# ------------------------------------------------------------------ key paths and lines, examples
def test_key_path_is_how_messages_print_it():
    assert key_path(("actuator", 4, "pulley", "radius")) == "actuator[4].pulley.radius"
    assert key_path(("rotation_parametrization",)) == "rotation_parametrization"
    assert key_path((0, "a")) == "[0].a" and key_path(()) == ""


def test_keys_with_dots_and_brackets_are_told_apart():
    text = '{\n "a.b": 1,\n "a": {\n  "b": 2\n },\n "c[0]": [\n  3\n ],\n "c": [4]\n}'
    lines = value_lines(text)
    assert lines[("a.b",)] == 2 and lines[("a", "b")] == 4
    assert lines[("c[0]",)] == 6 and lines[("c[0]", 0)] == 7 and lines[("c", 0)] == 9


def test_a_repeated_key_names_its_last_value():
    text = '{"a": {"x": 1},\n"a": 2}'
    assert json.loads(text) == {"a": 2}
    lines = value_lines(text)
    assert lines[("a",)] == 2 and ("a", "x") not in lines
    assert JsonText(text, "f", json.loads(text)).line(("a", "x")) == 2  # the enclosing value that is there


def test_missing_keys_name_the_enclosing_value():
    text = '{\n "p": {\n  "q": [\n   1\n  ]\n }\n}'
    js = JsonText(text, "f", json.loads(text))
    assert js.line(("p", "q", 0)) == 4
    assert js.line(("p", "q", 5, "z")) == 3 and js.line(("p", "missing")) == 2
    assert js.line(("missing",)) is None and js.line(("missing", "deeper", 0)) is None and js.line(()) is None


@pytest.mark.parametrize("text", ["", "{", '{"a" 1}', '{"a": 1,}', "[1 2]", '{1: 2}', "[1,", '{"a": [}'])
def test_not_json_gives_no_lines(text):
    assert value_lines(text) == {}


# ------------------------------------------------------------------ property tests
#: Characters of the random keys: those of the path syntax, JSON's own, whitespace, others.
KEY_ALPHABET = st.sampled_from(list("ab.[]0 1\"\\:,{}\n\t") + ["é", "\u2028", "\U0001f600"])
KEYS = st.text(KEY_ALPHABET, max_size=5)
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=False, allow_infinity=False), st.text(KEY_ALPHABET, max_size=4))
JSON_VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                             st.dictionaries(KEYS, inner, max_size=4)),
                           max_leaves=25)
#: The whitespace written between tokens (JSON's four characters, newlines among them).
SPACES = st.lists(st.sampled_from(["", "", " ", "\n", "\t", "\r\n", "  \n ", "\n\n"]), min_size=1, max_size=40)


def write_json(value, spaces, ascii_only=True) -> tuple[str, dict]:
    """The JSON text of ``value`` with ``spaces`` (cycled) between its tokens, and the line
    where each value starts, by key path: the writer's own count, the oracle of the tests."""
    parts: list[str] = []
    line = [1]
    at = [0]
    lines: dict[tuple, int] = {}

    def ws() -> str:
        at[0] += 1
        return spaces[at[0] % len(spaces)]

    def emit(s: str) -> None:
        parts.append(s)
        line[0] += s.count("\n")

    def write(v, path) -> None:
        emit(ws())
        lines[path] = line[0]
        if isinstance(v, dict):
            emit("{")
            for j, (key, item) in enumerate(v.items()):
                emit(ws() + ("," if j else "") + ws() + json.dumps(key, ensure_ascii=ascii_only) + ws() + ":")
                write(item, path + (key,))
            emit(ws() + "}")
        elif isinstance(v, list):
            emit("[")
            for j, item in enumerate(v):
                if j:
                    emit(ws() + ",")
                write(item, path + (j,))
            emit(ws() + "]")
        else:
            emit(json.dumps(v, ensure_ascii=ascii_only))

    write(value, ())
    emit(ws())
    return "".join(parts), lines


def _expected_line(lines: dict, path: tuple):
    """The line :meth:`JsonText.line` must give: that of the longest present prefix, not the top level."""
    while path:
        if path in lines:
            return lines[path]
        path = path[:-1]
    return None


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=JSON_VALUES, spaces=SPACES, ascii_only=st.booleans(),
       probes=st.lists(st.lists(st.one_of(KEYS, st.integers(0, 5)), max_size=4), max_size=6))
def test_every_value_is_found_on_its_line(value, spaces, ascii_only, probes):
    text, lines = write_json(value, spaces, ascii_only)
    assert json.loads(text) == value
    with no_hang():
        found = value_lines(text)
        assert found == lines  # every value, on its line, and nothing else
        js = JsonText(text, "f.json", value)
        for path in list(lines) + [tuple(p) for p in probes] + [p + ("missing",) for p in lines]:
            assert js.line(path) == _expected_line(lines, path)


#: Keys the random edits add: unknown to the reader, with the path syntax's characters.
EXTRA_KEYS = st.sampled_from(["zz", "a.b", "c[1]", "[0]", "pulley.radius", "x]", "."])
REPLACEMENTS = st.one_of(JSON_VALUES, st.sampled_from([[[1.0], [0.0], [0.0]], [[0.0], [0.0], [0.0]], [1, 2, 3],
                                                        -0.01, 0, "TAYT_BRYAN", "RPY", True, False]))


def _paths(v, path=()):
    yield path
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _paths(x, path + (k,))
    elif isinstance(v, list):
        for j, x in enumerate(v):
            yield from _paths(x, path + (j,))


def _at(v, path):
    for k in path:
        v = v[k]
    return v


@st.composite
def edited_configs(draw):
    """The real configuration after random edits: keys removed, values replaced, keys added,
    ``rotation_parametrization`` moved under ``platform``."""
    cfg = json.loads(CONFIG.read_text())
    if draw(st.booleans()):
        cfg["platform"]["rotation_parametrization"] = cfg.pop("rotation_parametrization")
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.sampled_from(sorted((p for p in _paths(cfg) if p), key=repr)))
        parent = _at(cfg, path[:-1])
        edit = draw(st.sampled_from(["remove", "replace", "add"]))
        if edit == "remove":
            del parent[path[-1]]
        elif edit == "replace":
            parent[path[-1]] = copy.deepcopy(draw(REPLACEMENTS))
        elif isinstance(parent, dict):
            parent[draw(EXTRA_KEYS)] = draw(SCALARS)
    return cfg


_FIELD_PART = re.compile(r"\[([0-9]+)\]|\.?([^.\[\]]+)")


def _parse_field(field: str) -> tuple:
    """The key path of a message's field (the reader names only keys without dots or brackets)."""
    return tuple(int(m.group(1)) if m.group(1) is not None else m.group(2) for m in _FIELD_PART.finditer(field))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=st.one_of(edited_configs(), JSON_VALUES), spaces=SPACES)
def test_read_irma_robot_ends_and_names_the_right_line(cfg, spaces, tmp_path_factory):
    text, lines = write_json(cfg, spaces)
    path = tmp_path_factory.mktemp("cfg") / "c.json"
    path.write_text(text, encoding="utf-8")
    try:
        with no_hang():
            robot, report = read_irma_robot(path)
    except IrmaFormatError as exc:
        e = exc
    else:
        assert robot.n == len(report.drive_ids) >= 1
        return
    assert e.source == str(path)
    if e.field is None:
        assert e.line is None  # the text is JSON: only "not an IRMA robot configuration" names no key
    else:
        key = _parse_field(e.field)
        assert key_path(key) == e.field
        assert e.line == _expected_line(lines, key), (e, key)


# ------------------------------------------------------------------ random documents: a robot or a message, quickly
#: Seconds one document may take: reading one takes milliseconds; the guard turns a loop
#: (or a scan that grows with the nesting) into a failure.
QUICK = 10
#: The keys of both layouts, to put anywhere.
LAYOUT_KEYS = st.sampled_from(["rotation_parametrization", "actuator", "platform", "active", "pulley", "winch",
                               "pos_OD_glob", "radius", "vers_i", "vers_j", "vers_k", "transmission_ratio",
                               "pos_PA_loc", "l0", "mass", "pos_PG_loc", "grav_ax", "gravity_axis",
                               "inertia_mat_G_loc", "ext_force_loc", "ext_torque_loc", "controlled_vars_mask"])
#: A string the text writer puts in place of a number json.loads cannot convert (more
#: digits than Python's int limit): the sentinel's JSON text is replaced by it.
TOO_LONG = "__too_long_integer__"
TOO_LONG_TEXT = "-" + "9" * 5000
DOC_SCALARS = st.one_of(SCALARS, st.sampled_from(["TAYT_BRYAN", "TAIT_BRYAN", "RPY", TOO_LONG, 1e308, -0.0, 5e-324]))
DOC_VALUES = st.recursive(DOC_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.one_of(LAYOUT_KEYS, KEYS), inner, max_size=5)), max_leaves=30)


def _later(cfg: dict) -> dict:
    """A configuration of the 2019 layout in the later one: the angles and gravity under
    platform by their later names, the pulley ratio in rad per count."""
    cfg = copy.deepcopy(cfg)
    cfg["platform"]["rotation_parametrization"] = "TAIT_BRYAN"
    del cfg["rotation_parametrization"]
    cfg["platform"]["gravity_axis"] = cfg["platform"].pop("grav_ax")
    for act in cfg["actuator"]:
        act["pulley"]["transmission_ratio"] *= 2 * math.pi
    return cfg


@st.composite
def random_documents(draw):
    """Random nesting of both layouts' keys, or the real configuration in either layout after
    random edits: keys removed, values replaced (by any value, a number too long for
    Python among them), keys added, a value moved into another object."""
    if draw(st.integers(0, 3)) == 0:
        return draw(DOC_VALUES)
    cfg = json.loads(CONFIG.read_text())
    if draw(st.booleans()):
        cfg = _later(cfg)
    for _ in range(draw(st.integers(0, 4))):
        path = draw(st.sampled_from(sorted((p for p in _paths(cfg) if p), key=repr)))
        parent = _at(cfg, path[:-1])
        edit = draw(st.sampled_from(["remove", "replace", "add", "move"]))
        if edit == "remove":
            del parent[path[-1]]
        elif edit == "replace":
            parent[path[-1]] = draw(DOC_VALUES)
        elif edit == "add" and isinstance(parent, dict):
            parent[draw(LAYOUT_KEYS)] = draw(DOC_VALUES)
        elif edit == "move" and isinstance(parent, dict):
            value = parent.pop(path[-1])
            objects = sorted((p for p in _paths(cfg) if isinstance(_at(cfg, p), dict)), key=repr)
            _at(cfg, draw(st.sampled_from(objects)))[path[-1]] = value
    return cfg


def test_an_integer_too_long_for_python_is_a_value_too_large(tmp_path):
    """json.loads refuses it with a bare ValueError (no file, no key): it is read as inf and refused at its key."""
    cfg = json.loads(CONFIG.read_text())
    cfg["platform"]["mass"] = TOO_LONG
    path = tmp_path / "long.json"
    path.write_text(json.dumps(cfg, indent=2).replace(json.dumps(TOO_LONG), TOO_LONG_TEXT))
    with pytest.raises(ValueError):
        json.loads(path.read_text())
    assert load_json(path).data["platform"]["mass"] == -math.inf
    with pytest.raises(IrmaFormatError, match="must be finite, got -inf") as exc:
        read_irma_robot(path)
    assert exc.value.field == "platform.mass" and '"mass"' in path.read_text().splitlines()[exc.value.line - 1]


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=random_documents(), spaces=SPACES)
def test_random_documents_end_with_a_robot_or_a_message(doc, spaces, tmp_path_factory):
    """load_json and read_irma_robot on a random document end within QUICK seconds with a
    robot or an IrmaFormatError naming the file, with a reason: no other exception, no hang."""
    text, _ = write_json(doc, spaces)
    path = tmp_path_factory.mktemp("doc") / "c.json"
    path.write_text(text.replace(json.dumps(TOO_LONG), TOO_LONG_TEXT), encoding="utf-8")
    for read in (load_json, read_irma_robot):
        try:
            with no_hang(QUICK):
                result = read(path)
        except IrmaFormatError as e:
            assert e.source == str(path) and e.reason and str(e).startswith(f"{path}: ")
            continue
        if read is read_irma_robot:
            robot, report = result
            assert robot.n == len(report.drive_ids) >= 1

"""The robot file: TOML text to the fields of a robot and back, and its error messages.

A robot file (TOML, UTF-8; ``data/robots/README.md`` documents it) describes a
:class:`cdprlib.robot.Robot`. Its keys are exactly::

    name = "..."                 # non-empty string
    gravity = 9.81               # m/s^2, > 0, along -z of the base frame; or
    gravity = [gx, gy, gz]       # the gravity vector, base frame, m/s^2
    [platform]
    mass = 8.0                   # kg, > 0
    center_of_mass = [x, y, z]   # P p'_G, platform frame, m
    [[cables]]                   # one table per cable, at least one
    d = [x, y, z]                # D_i, base frame, m
    radius = 0.025               # r_i, m, > 0
    attachment = [x, y, z]       # P a'_i, platform frame, m
    x = [..]                     # i_i, base frame, unit vector
    y = [..]                     # j_i
    z = [..]                     # k_i, the swivel axis

Any other key, a missing key, a non-number (booleans are not numbers), a
non-finite number or a badly shaped vector is rejected with a
:class:`RobotFileError` that names the file, the cable and the field.

This module holds the file's side: reading a file into the dict ``tomllib`` returns
(:func:`read_robot_file`), checking that dict's structure and taking the robot's fields
from it (:func:`parse_robot_dict`), and writing the dict of a robot as TOML that reads
back to the same floats (:func:`robot_toml`, :func:`write_robot_file`). The checks of the
values (ranges, shapes, the pulley frames) are the robot's own (:class:`cdprlib.robot.Robot`),
and :func:`cdprlib.robot.load_robot` / :func:`cdprlib.robot.save_robot` join the two.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from .io.files import atomic_write_text

__all__ = ["RobotFileError", "parse_robot_dict", "read_robot_file", "robot_toml", "write_robot_file"]

#: What messages call a robot that was not loaded from a file.
NO_FILE = "<in-memory robot>"

TOP_KEYS = ("name", "gravity", "platform", "cables")
PLATFORM_KEYS = ("mass", "center_of_mass")
CABLE_KEYS = ("d", "radius", "attachment", "x", "y", "z")
FRAME_KEYS = ("x", "y", "z")


class RobotFileError(ValueError):
    """An invalid robot description, from a file or built in code.

    The message reads ``"<file>: cable <k>: field '<field>': <reason>"``, with the
    parts that do not apply left out; ``k`` is 1-based.  The parts are also
    available as attributes.

    Attributes
    ----------
    reason : str
        What is wrong, without the location.
    source : str or None
        The file (or ``"<in-memory robot>"``).
    cable : int or None
        1-based cable number, when the problem is in one cable.
    field : str or None
        The key as spelled in the robot file (``"radius"``, ``"x"``,
        ``"platform.mass"``, ...).
    """

    def __init__(
        self,
        reason: str,
        *,
        source: str | None = None,
        cable: int | None = None,
        field: str | None = None,
    ) -> None:
        self.reason = reason
        self.source = source
        self.cable = cable
        self.field = field
        parts = []
        if source is not None:
            parts.append(str(source))
        if cable is not None:
            parts.append(f"cable {cable}")
        if field is not None:
            parts.append(f"field '{field}'")
        parts.append(reason)
        super().__init__(": ".join(parts))

    def __reduce__(self):  # keep the attributes through pickling
        return (
            _rebuild_robot_file_error,
            (type(self), self.reason, self.source, self.cable, self.field),
        )


def _rebuild_robot_file_error(cls, reason, source, cable, field):
    return cls(reason, source=source, cable=cable, field=field)


# ----------------------------------------------------------------- reading
def read_robot_file(source: str) -> dict:
    """The table of the robot file ``source``, as ``tomllib`` parses it (UTF-8 TOML).

    A UTF-8 byte order mark is skipped. The table's structure is not checked here
    (:func:`parse_robot_dict` does that).

    Raises
    ------
    RobotFileError
        If the file cannot be read, is not UTF-8 text or is not valid TOML (the
        message carries the parser's line and column).
    """
    try:
        raw = Path(source).read_bytes()
    except FileNotFoundError:
        raise RobotFileError("file does not exist", source=source) from None
    except IsADirectoryError:
        raise RobotFileError("is a directory, not a robot file", source=source) from None
    except OSError as exc:
        raise RobotFileError(f"cannot read file: {exc.strerror or exc}", source=source) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotFileError(
            f"not UTF-8 text (invalid byte at offset {exc.start})", source=source
        ) from None
    if text.startswith("\ufeff"):  # a UTF-8 byte order mark, as the log reader accepts
        text = text[1:]
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"TOML syntax error: {exc}", source=source) from exc


def parse_robot_dict(data: Any, where: str) -> dict[str, Any]:
    """The fields of a robot from the table of a robot file, its structure checked.

    Exactly the allowed keys, numbers that are not booleans (integers are accepted
    wherever a number is expected), vectors of 3 numbers; the values themselves are
    checked by the robot.

    Parameters
    ----------
    data : dict
        ``{"name", "gravity", "platform": {"mass", "center_of_mass"},
        "cables": [{"d", "radius", "attachment", "x", "y", "z"}, ...]}``.
    where : str
        The file (or ``"<in-memory robot>"``), for messages.

    Returns
    -------
    dict
        ``name``, ``gravity`` (a float or a list of 3), ``mass``, ``center_of_mass``
        (list of 3), ``d``, ``radius``, ``attachment`` (lists, one entry per cable) and
        ``frames`` (per cable the lists ``x``, ``y``, ``z``): the keyword arguments of
        :class:`cdprlib.robot.Robot` but ``source``.

    Raises
    ------
    RobotFileError
        Naming ``where``, the cable (1-based) and the field.
    """

    def fail(reason: str, *, field: str | None = None):
        raise RobotFileError(reason, source=where, field=field)

    if not isinstance(data, dict):
        fail(f"expected a table of robot data, got {type(data).__name__}")
    _check_keys(data, TOP_KEYS, where, cable=None, prefix="")

    name = data["name"]
    if not isinstance(name, str):
        fail(f"must be a string, got {describe_value(name)}", field="name")
    g = data["gravity"]
    gravity = _vector(g, where, None, "gravity") if isinstance(g, list) else _number(g, where, None, "gravity")

    platform = data["platform"]
    if not isinstance(platform, dict):
        fail(f"must be a table [platform], got {describe_value(platform)}", field="platform")
    _check_keys(platform, PLATFORM_KEYS, where, cable=None, prefix="platform.")
    mass = _number(platform["mass"], where, None, "platform.mass")
    com = _vector(platform["center_of_mass"], where, None, "platform.center_of_mass")

    return dict(name=name, gravity=gravity, mass=mass, center_of_mass=com, **_parse_cables(data["cables"], where))


def _parse_cables(cables: Any, where: str) -> dict[str, list]:
    """``d``, ``radius``, ``attachment`` and ``frames`` of the ``[[cables]]`` tables, one entry per cable."""
    if not isinstance(cables, list):
        raise RobotFileError(f"must be an array of tables [[cables]], got {describe_value(cables)}",
                             source=where, field="cables")
    if len(cables) == 0:
        raise RobotFileError("at least one cable is required, got 0", source=where, field="cables")
    d, radius, attachment, frames = [], [], [], []
    for i, cable in enumerate(cables):
        c = i + 1
        if not isinstance(cable, dict):
            raise RobotFileError(f"must be a table [[cables]], got {describe_value(cable)}", source=where, cable=c)
        _check_keys(cable, CABLE_KEYS, where, cable=c, prefix="")
        d.append(_vector(cable["d"], where, c, "d"))
        radius.append(_number(cable["radius"], where, c, "radius"))
        attachment.append(_vector(cable["attachment"], where, c, "attachment"))
        frames.append([_vector(cable[k], where, c, k) for k in FRAME_KEYS])
    return dict(d=d, radius=radius, attachment=attachment, frames=frames)


# ----------------------------------------------------------------- writing
def write_robot_file(path: str | os.PathLike, data: dict) -> None:
    """Write the robot-file dict ``data`` (:meth:`cdprlib.robot.Robot.to_dict`) at ``path`` (UTF-8 TOML).

    Atomically (:func:`cdprlib.io.files.atomic_write_text`): killed at any moment, ``path`` is
    the old file or the complete new one. The folder must exist (``FileNotFoundError``).
    """
    atomic_write_text(path, robot_toml(data), make_parents=False)


def robot_toml(data: dict) -> str:
    """The text of the robot file for the robot-file dict ``data`` (hand-written TOML).

    Numbers are written with ``repr(float)``, so reading the text back gives the very
    same floats; each line carries a comment with the symbol, the frame and the unit.
    """
    out = [
        f"name = {_toml_string(data['name'])}",
        (f"gravity = {_toml_float(data['gravity'])}  # m/s^2, along -z of the base frame"
         if not isinstance(data["gravity"], list) else
         f"gravity = {_toml_vector(data['gravity'])}  # gravity vector, base frame, m/s^2"),
        "",
        "[platform]",
        f"mass = {_toml_float(data['platform']['mass'])}  # kg",
        f"center_of_mass = {_toml_vector(data['platform']['center_of_mass'])}  # P->G, platform frame, m",
    ]
    for cable in data["cables"]:
        out += [
            "",
            "[[cables]]",
            f"d = {_toml_vector(cable['d'])}  # D_i, base frame, m",
            f"radius = {_toml_float(cable['radius'])}  # r_i, m",
            f"attachment = {_toml_vector(cable['attachment'])}  # P->A_i, platform frame, m",
            f"x = {_toml_vector(cable['x'])}  # i_i, base frame",
            f"y = {_toml_vector(cable['y'])}  # j_i, base frame",
            f"z = {_toml_vector(cable['z'])}  # k_i, swivel axis, base frame",
        ]
    return "\n".join(out) + "\n"


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_string(s: str) -> str:
    """``s`` as a TOML basic string (control characters escaped)."""
    chars = []
    for ch in s:
        if ch in _TOML_ESCAPES:
            chars.append(_TOML_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            chars.append(f"\\u{ord(ch):04X}")
        else:
            chars.append(ch)
    return '"' + "".join(chars) + '"'


def _toml_float(x: float) -> str:
    # repr of a Python float is the shortest text that reads back to the same
    # double, and every finite repr ("0.1", "1e-05", "5e-324", "-0.0") is a TOML float.
    return repr(float(x))


def _toml_vector(v) -> str:
    return "[" + ", ".join(_toml_float(x) for x in v) + "]"


# ----------------------------------------------------------------- helpers
def _check_keys(table: dict, allowed: tuple[str, ...], where: str, *, cable: int | None, prefix: str) -> None:
    """Missing keys first (in format order), then unknown keys."""
    for key in allowed:
        if key not in table:
            raise RobotFileError("missing", source=where, cable=cable, field=prefix + key)
    for key in table:
        if key not in allowed:
            raise RobotFileError(
                f"unknown field (allowed: {', '.join(allowed)})",
                source=where,
                cable=cable,
                field=prefix + str(key),
            )


def describe_value(value: Any) -> str:
    """``value`` as messages name it: ``"boolean true"``, ``"string 'x'"``, ``"a table"``, ..."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"an array of {len(value)} elements"
    return f"{type(value).__name__} {value!r}"


def _number(value: Any, where: str, cable: int | None, field: str) -> float:
    """A TOML number (int or float, not bool) as a float; finiteness is checked later."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RobotFileError(f"expected a number, got {describe_value(value)}", source=where, cable=cable, field=field)
    try:
        return float(value)
    except OverflowError:
        raise RobotFileError(f"integer {value} is too large for a float", source=where, cable=cable, field=field) from None


def _vector(value: Any, where: str, cable: int | None, field: str) -> list[float]:
    """A TOML array of exactly 3 numbers."""
    if not isinstance(value, list):
        raise RobotFileError(
            f"expected an array of 3 numbers, got {describe_value(value)}", source=where, cable=cable, field=field
        )
    if len(value) != 3:
        raise RobotFileError(
            f"expected an array of 3 numbers, got {len(value)} element{'s' if len(value) != 1 else ''}",
            source=where,
            cable=cable,
            field=field,
        )
    out = []
    for k, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise RobotFileError(
                f"element {k + 1} must be a number, got {describe_value(item)}", source=where, cable=cable, field=field
            )
        out.append(_number(item, where, cable, field))
    return out

"""Robot model: geometry and mass of a suspended cable-driven parallel robot.

This module holds the *fixed* description of a robot, i.e. what does not change
from pose to pose (cf. the pinocchio ``Model`` / ``Data`` split): the platform
mass and centre of mass, and for each cable the pulley entry point, the pulley
radius, the platform attachment point and the pulley frame.  Everything that is
computed at a pose lives in other modules, as free functions ``f(robot, ...)``.

Frames and symbols (Section 2.1 of [IMC19]_):

* ``Oxyz`` is the fixed base frame. Gravity is the vector ``gravity_vector`` (m/s^2,
  base frame); the robot file gives it either as a number g (gravity along ``-z``,
  ``gravity_vector = [0, 0, -g]``, the paper's case) or as a 3-vector (for a base frame
  that is not levelled). ``gravity`` is its magnitude.
* ``Px'y'z'`` is the platform frame.  ``center_of_mass`` is ``P p'_G`` and
  ``attachment[i]`` is ``P a'_i``, both in the platform frame, in metres, so that
  at a pose (Eq. (1))::

      p_G = p_P + R P p'_G,        a_i = p_P + R P a'_i.

* ``d[i]`` is the point ``D_i`` where cable ``i`` enters the groove of its swivel
  pulley, in the base frame, in metres; ``radius[i]`` is the pulley radius
  ``r_i`` in metres.
* ``frames[i]`` holds the unit vectors of the pulley frame ``D_i x_i y_i z_i``,
  expressed in the base frame: ``frames[i, 0] = i_i``, ``frames[i, 1] = j_i``,
  ``frames[i, 2] = k_i``; ``k_i`` is the swivel axis.  The frame must be
  orthonormal and right-handed (``i_i x j_i = k_i``).  The swivel angle
  ``sigma_i`` is measured from the ``x_i z_i`` plane about ``k_i`` (Eqs. (2)-(3)).

Cables are numbered from 0 in the arrays and from 1 in every message and in
the robot file ("cable 1" is ``d[0]``), as in the paper.

The robot file is TOML; ``data/robots/README.md`` documents it.  Its keys are
exactly::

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

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field as _dc_field
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "FRAME_TOLERANCE",
    "GRAVITY_RANGE",
    "MASS_RANGE",
    "MAX_CABLES",
    "MAX_COORDINATE",
    "Robot",
    "RobotFileError",
    "gravity_vector",
    "load_robot",
    "save_robot",
]

#: Tolerance of the pulley-frame check: ``| |v| - 1 |``, ``|x . y|`` (and the
#: other pairs) and ``|x x y - z|`` must all be at most this.
FRAME_TOLERANCE = 1e-6

#: The model holds for n = 1..MAX_CABLES cables: under-actuated, the split of Eq. (13)
#: needs n < 6 (statics.default_split).
MAX_CABLES = 5
#: Largest absolute component of d, attachment and center_of_mass, and largest radius, m.
MAX_COORDINATE = 1e3
#: Platform mass (kg) and gravity (m/s^2) allowed, inclusive.
MASS_RANGE = (1e-6, 1e6)
GRAVITY_RANGE = (1e-3, 1e3)

#: What messages call a robot that was not loaded from a file.
_NO_FILE = "<in-memory robot>"

_TOP_KEYS = ("name", "gravity", "platform", "cables")
_PLATFORM_KEYS = ("mass", "center_of_mass")
_CABLE_KEYS = ("d", "radius", "attachment", "x", "y", "z")
_FRAME_KEYS = ("x", "y", "z")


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


@dataclass(frozen=True, eq=False)
class Robot:
    """Immutable geometry and mass of an ``n``-cable suspended CDPR.

    Construction (directly, through :meth:`from_dict` or :func:`load_robot`)
    copies every array to ``float64``, makes it read-only and validates the
    whole model, raising :class:`RobotFileError` on any problem.  Equality is
    identity (``eq=False``), so a robot can be used as an ``lru_cache`` key.

    Attributes
    ----------
    name : str
        Non-blank name.
    gravity : float
        The magnitude of the gravitational acceleration, m/s^2 (> 0). Built from
        a number g (gravity along ``-z`` of the base frame) or from a 3-vector (the
        gravity vector in the base frame); either way ``gravity`` is then the
        magnitude and ``gravity_vector`` the vector.
    gravity_vector : ndarray, shape (3,)
        The gravitational acceleration in the base frame, m/s^2: ``[0, 0, -g]``
        for gravity along ``-z``. Everything that uses gravity (the wrench of
        Eq. (9), its derivative in Eq. (25), the potential energy) uses this.
    mass : float
        Platform mass in kg (> 0).
    center_of_mass : ndarray, shape (3,)
        ``P p'_G``: from ``P`` to the centre of mass ``G``, platform frame, m.
    d : ndarray, shape (n, 3)
        Pulley entry points ``D_i``, base frame, m.
    radius : ndarray, shape (n,)
        Pulley radii ``r_i``, m (> 0).
    attachment : ndarray, shape (n, 3)
        ``P a'_i``: from ``P`` to the attachment point ``A_i``, platform frame, m.
    frames : ndarray, shape (n, 3, 3)
        Pulley frames in the base frame: ``frames[i, 0] = i_i``,
        ``frames[i, 1] = j_i``, ``frames[i, 2] = k_i`` (swivel axis).  Each
        ``frames[i]`` is a proper rotation matrix whose *rows* are the axes.
    source : str or None
        The file the robot was loaded from, used in messages.
    """

    name: str
    gravity: float
    mass: float
    center_of_mass: np.ndarray
    d: np.ndarray
    radius: np.ndarray
    attachment: np.ndarray
    frames: np.ndarray
    source: str | None = None
    gravity_vector: np.ndarray | None = _dc_field(default=None, repr=False)

    # ------------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        source = self.source
        if source is not None and not isinstance(source, str):
            if not isinstance(source, os.PathLike):
                raise RobotFileError(
                    f"source must be a path or None, got {type(source).__name__}",
                    source=_NO_FILE,
                )
            source = os.fspath(source)
            object.__setattr__(self, "source", source)
        where = source if source is not None else _NO_FILE

        def fail(reason: str, *, cable: int | None = None, field: str | None = None):
            raise RobotFileError(reason, source=where, cable=cable, field=field)

        # name
        if not isinstance(self.name, str):
            fail(f"must be a string, got {type(self.name).__name__}", field="name")
        if not self.name.strip():
            fail("must be a non-blank string", field="name")
        try:
            self.name.encode("utf-8")
        except UnicodeEncodeError:
            fail("must be valid Unicode text (no lone surrogates)", field="name")

        # scalars
        gvec = _gravity(self.gravity, where)
        if self.gravity_vector is not None:  # e.g. dataclasses.replace: gravity (the norm) and the vector
            given = _gravity(self.gravity_vector, where)
            if given.shape != (3,) or np.ndim(self.gravity_vector) != 1:
                fail("gravity_vector must be a vector of 3 numbers", field="gravity")
            if not math.isclose(float(np.linalg.norm(given)), float(np.linalg.norm(gvec)), rel_tol=1e-12) or (
                    np.ndim(self.gravity) == 1 and not np.array_equal(given, gvec)):
                fail(f"gravity = {np.asarray(self.gravity).tolist()} and gravity_vector = {given.tolist()} "
                     "disagree (give one of them)", field="gravity")
            gvec = given
        for attr, key, unit in (("gravity", "gravity", "m/s^2"), ("mass", "platform.mass", "kg")):
            value = getattr(self, attr)
            if attr == "gravity":
                value = float(np.linalg.norm(gvec))
            else:
                value = _scalar(value, where, key)
            if value <= 0.0:
                fail(f"must be > 0 {unit}" + (" in magnitude" if attr == "gravity" else "")
                     + f", got {value!r}", field=key)
            lo, hi = MASS_RANGE if attr == "mass" else GRAVITY_RANGE
            if not lo <= value <= hi:
                fail(f"must be in {lo:g} .. {hi:g} {unit}" + (" in magnitude" if attr == "gravity" else "")
                     + f", got {value!r}", field=key)
            object.__setattr__(self, attr, value)
        gvec.setflags(write=False)
        object.__setattr__(self, "gravity_vector", gvec)

        # arrays: convert, check shapes
        d = _array(self.d, where, "d")
        if d.ndim != 2 or d.shape[1] != 3:
            fail(f"expected shape (n, 3), got {d.shape}", field="d")
        n = d.shape[0]
        if n == 0:
            fail("at least one cable is required, got 0", field="cables")
        if n > MAX_CABLES:
            fail(f"n = {n} cables: the model holds for n = 1..{MAX_CABLES} (under-actuated: the split of "
                 "Eq. (13) needs n < 6)", field="cables")
        com = _array(self.center_of_mass, where, "platform.center_of_mass")
        radius = _array(self.radius, where, "radius")
        attachment = _array(self.attachment, where, "attachment")
        frames = _array(self.frames, where, "frames")
        for arr, field, shape in (
            (com, "platform.center_of_mass", (3,)),
            (radius, "radius", (n,)),
            (attachment, "attachment", (n, 3)),
            (frames, "frames", (n, 3, 3)),
        ):
            if arr.shape != shape:
                fail(f"expected shape {shape} (n = {n} cables), got {arr.shape}", field=field)

        # values
        big = f"|coordinates| <= {MAX_COORDINATE:g} m"
        if not np.all(np.isfinite(com)):
            fail(f"must be finite, got {com.tolist()}", field="platform.center_of_mass")
        if np.abs(com).max() > MAX_COORDINATE:
            fail(f"must be within {big}, got {com.tolist()}", field="platform.center_of_mass")
        for i in range(n):
            c = i + 1
            for arr, field in ((d, "d"), (attachment, "attachment")):
                if not np.all(np.isfinite(arr[i])):
                    fail(f"must be finite, got {arr[i].tolist()}", cable=c, field=field)
                if np.abs(arr[i]).max() > MAX_COORDINATE:
                    fail(f"must be within {big}, got {arr[i].tolist()}", cable=c, field=field)
            if not math.isfinite(radius[i]) or radius[i] <= 0.0:
                fail(f"must be finite and > 0 m, got {float(radius[i])!r}", cable=c, field="radius")
            if radius[i] > MAX_COORDINATE:
                fail(f"must be <= {MAX_COORDINATE:g} m, got {float(radius[i])!r}", cable=c, field="radius")
            for k, field in enumerate(_FRAME_KEYS):
                if not np.all(np.isfinite(frames[i, k])):
                    fail(f"must be finite, got {frames[i, k].tolist()}", cable=c, field=field)
            _check_frame(frames[i], where, c)
            for j in range(i):  # one cable twice: J_a of Eq. (12) is singular at every pose
                if np.array_equal(d[i], d[j]) and np.array_equal(attachment[i], attachment[j]):
                    fail(f"coincides with cable {j + 1} (the same d and attachment): the statics of "
                         "Eq. (12) is singular at every pose", cable=c, field="d")

        for attr, arr in (
            ("center_of_mass", com),
            ("d", d),
            ("radius", radius),
            ("attachment", attachment),
            ("frames", frames),
        ):
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)

    # -------------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Number of cables."""
        return int(self.d.shape[0])

    @property
    def level_rotation(self) -> np.ndarray:
        """Q (3, 3): base-frame vectors to a *level* frame, in which gravity is along -z.

        The smallest such rotation (:func:`cdprlib.rotation.alignment_rotation`); exactly
        the identity when gravity is along -z of the base frame. "Below the pulleys" and
        "hanging level" (starting poses, the sampling box) are meant in the level frame.
        """
        from .rotation import alignment_rotation
        return alignment_rotation(self.gravity_vector, np.array([0.0, 0.0, -1.0]))

    @property
    def gravity_tilt_deg(self) -> float:
        """The angle between gravity and the base frame's ``-z`` axis, degrees."""
        c = float(-self.gravity_vector[2] / self.gravity)
        return math.degrees(math.acos(min(1.0, max(-1.0, c))))

    @property
    def gravity_along_minus_z(self) -> bool:
        """Whether gravity is exactly along ``-z`` of the base frame (the paper's case)."""
        gv = self.gravity_vector
        return bool(gv[0] == 0.0 and gv[1] == 0.0 and gv[2] < 0.0)

    def gravity_file_value(self) -> float | list[float]:
        """``gravity`` as the robot file writes it: the number g when gravity is along ``-z``, else the vector."""
        if self.gravity_along_minus_z:
            return float(-self.gravity_vector[2])
        return self.gravity_vector.tolist()

    # ------------------------------------------------------------- conversion
    @classmethod
    def from_dict(cls, data: dict, source: str | None = None) -> Robot:
        """Build a robot from the parsed robot file (the dict ``tomllib`` returns).

        Checks the structure (exactly the allowed keys, numbers that are not
        booleans, vectors of 3 numbers), then the values (see the class).

        Parameters
        ----------
        data : dict
            ``{"name", "gravity", "platform": {"mass", "center_of_mass"},
            "cables": [{"d", "radius", "attachment", "x", "y", "z"}, ...]}``.
            Integers are accepted wherever a number is expected.
        source : str, optional
            Where ``data`` came from, for messages and the robot's ``source``.

        Raises
        ------
        RobotFileError
            Naming ``source``, the cable (1-based) and the field.
        """
        where = os.fspath(source) if source is not None else _NO_FILE

        def fail(reason: str, *, cable: int | None = None, field: str | None = None):
            raise RobotFileError(reason, source=where, cable=cable, field=field)

        if not isinstance(data, dict):
            fail(f"expected a table of robot data, got {type(data).__name__}")
        _check_keys(data, _TOP_KEYS, where, cable=None, prefix="")

        name = data["name"]
        if not isinstance(name, str):
            fail(f"must be a string, got {_describe_value(name)}", field="name")
        g = data["gravity"]
        gravity = _vector(g, where, None, "gravity") if isinstance(g, list) else _number(g, where, None, "gravity")

        platform = data["platform"]
        if not isinstance(platform, dict):
            fail(f"must be a table [platform], got {_describe_value(platform)}", field="platform")
        _check_keys(platform, _PLATFORM_KEYS, where, cable=None, prefix="platform.")
        mass = _number(platform["mass"], where, None, "platform.mass")
        com = _vector(platform["center_of_mass"], where, None, "platform.center_of_mass")

        cables = data["cables"]
        if not isinstance(cables, list):
            fail(f"must be an array of tables [[cables]], got {_describe_value(cables)}", field="cables")
        if len(cables) == 0:
            fail("at least one cable is required, got 0", field="cables")
        d, radius, attachment, frames = [], [], [], []
        for i, cable in enumerate(cables):
            c = i + 1
            if not isinstance(cable, dict):
                fail(f"must be a table [[cables]], got {_describe_value(cable)}", cable=c)
            _check_keys(cable, _CABLE_KEYS, where, cable=c, prefix="")
            d.append(_vector(cable["d"], where, c, "d"))
            radius.append(_number(cable["radius"], where, c, "radius"))
            attachment.append(_vector(cable["attachment"], where, c, "attachment"))
            frames.append([_vector(cable[k], where, c, k) for k in _FRAME_KEYS])

        return cls(
            name=name,
            gravity=gravity,
            mass=mass,
            center_of_mass=com,
            d=d,
            radius=radius,
            attachment=attachment,
            frames=frames,
            source=where if source is not None else None,
        )

    def to_dict(self) -> dict[str, Any]:
        """The robot as a robot-file dict (plain Python floats and lists).

        ``Robot.from_dict(robot.to_dict())`` reproduces every array exactly.
        ``source`` is not part of the file format and is left out.
        """
        return {
            "name": self.name,
            "gravity": self.gravity_file_value(),
            "platform": {
                "mass": float(self.mass),
                "center_of_mass": self.center_of_mass.tolist(),
            },
            "cables": [
                {
                    "d": self.d[i].tolist(),
                    "radius": float(self.radius[i]),
                    "attachment": self.attachment[i].tolist(),
                    "x": self.frames[i, 0].tolist(),
                    "y": self.frames[i, 1].tolist(),
                    "z": self.frames[i, 2].tolist(),
                }
                for i in range(self.n)
            ],
        }

    def describe(self) -> str:
        """A short multi-line, human-readable summary (one line per cable)."""
        lines = [
            f"Robot {self.name!r}: {self.n} cable{'s' if self.n != 1 else ''}"
            + (f", from {self.source}" if self.source is not None else ""),
            f"  platform: mass {_g(self.mass)} kg, P->G = {_v(self.center_of_mass)} m (platform frame),"
            f" gravity {_g(self.gravity)} m/s^2 "
            + ("along -z" if self.gravity_along_minus_z else
               f"along {_v(self.gravity_vector / self.gravity)} ({_g(self.gravity_tilt_deg)} deg from -z)"),
        ]
        for i in range(self.n):
            lines.append(
                f"  cable {i + 1}: D = {_v(self.d[i])} m, r = {_g(self.radius[i])} m,"
                f" P->A = {_v(self.attachment[i])} m, swivel axis k = {_v(self.frames[i, 2])}"
            )
        return "\n".join(lines)


# ---------------------------------------------------------------- file I/O
def load_robot(path: str | os.PathLike) -> Robot:
    """Read and validate a robot file (TOML, UTF-8).

    Parameters
    ----------
    path : str or path-like
        The robot file; it becomes the robot's ``source``.

    Raises
    ------
    RobotFileError
        If the file cannot be read, is not UTF-8 text, is not valid TOML (the
        message carries the parser's line and column) or does not describe a
        valid robot (the message names the cable and the field).
    """
    source = os.fspath(path)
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
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"TOML syntax error: {exc}", source=source) from exc
    return Robot.from_dict(data, source=source)


def save_robot(robot: Robot, path: str | os.PathLike) -> None:
    """Write ``robot`` as a robot file (UTF-8 TOML) at ``path``.

    Numbers are written with ``repr(float)``, so ``load_robot(path)`` gives
    back bit-identical arrays.  ``robot.source`` is not written.
    """
    Path(os.fspath(path)).write_text(_to_toml(robot), encoding="utf-8", newline="\n")


def _to_toml(robot: Robot) -> str:
    """The text of the robot file for ``robot`` (hand-written TOML)."""
    data = robot.to_dict()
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


def _describe_value(value: Any) -> str:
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
        raise RobotFileError(f"expected a number, got {_describe_value(value)}", source=where, cable=cable, field=field)
    try:
        return float(value)
    except OverflowError:
        raise RobotFileError(f"integer {value} is too large for a float", source=where, cable=cable, field=field) from None


def _vector(value: Any, where: str, cable: int | None, field: str) -> list[float]:
    """A TOML array of exactly 3 numbers."""
    if not isinstance(value, list):
        raise RobotFileError(
            f"expected an array of 3 numbers, got {_describe_value(value)}", source=where, cable=cable, field=field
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
                f"element {k + 1} must be a number, got {_describe_value(item)}", source=where, cable=cable, field=field
            )
        out.append(_number(item, where, cable, field))
    return out


def _scalar(value: Any, where: str, field: str) -> float:
    """A real, finite scalar (not bool) as a Python float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
        raise RobotFileError(f"expected a number, got {_describe_value(value)}", source=where, field=field)
    try:
        x = float(value)
    except OverflowError:
        raise RobotFileError(f"{value} is too large for a float", source=where, field=field) from None
    if not math.isfinite(x):
        raise RobotFileError(f"must be finite, got {x!r}", source=where, field=field)
    return x


def gravity_vector(gravity) -> np.ndarray:
    """The gravity vector (3,), base frame, m/s^2, of a robot-file ``gravity`` value.

    A number g means gravity along ``-z``: ``[0, 0, -g]``; a 3-vector is the vector itself.
    No range check (the :class:`Robot` does that).
    """
    return _gravity(gravity, _NO_FILE)


def _gravity(value: Any, where: str) -> np.ndarray:
    """``value`` (a number g, or a 3-vector) as a fresh finite gravity vector (3,)."""
    if isinstance(value, (bool, np.bool_)):
        raise RobotFileError(f"expected a number or 3 numbers, got {_describe_value(value)}", source=where, field="gravity")
    scalar = isinstance(value, Real) and not isinstance(value, np.ndarray)
    arr = None if scalar else _array(value, where, "gravity")
    if scalar or arr.shape == ():
        g = _scalar(value if scalar else float(arr), where, "gravity")
        if not g > 0.0:
            raise RobotFileError(f"must be > 0 m/s^2 (a number is the magnitude of gravity along -z), got {g!r}",
                                 source=where, field="gravity")
        return np.array([0.0, 0.0, -g])
    if arr.shape != (3,):
        raise RobotFileError(f"expected a number or a vector of 3 numbers, got shape {arr.shape}",
                             source=where, field="gravity")
    if not np.all(np.isfinite(arr)):
        raise RobotFileError(f"must be finite, got {arr.tolist()}", source=where, field="gravity")
    return arr


def _array(value: Any, where: str, field: str) -> np.ndarray:
    """A fresh float64 copy of ``value`` (never a view of the caller's array)."""
    if isinstance(value, np.ndarray) and value.dtype == bool:
        raise RobotFileError("expected numbers, got a boolean array", source=where, field=field)
    try:
        return np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise RobotFileError(f"expected an array of numbers ({exc})", source=where, field=field) from None


def _check_frame(frame: np.ndarray, where: str, cable: int) -> None:
    """``frame`` (3, 3), rows ``i, j, k``: orthonormal and ``i x j = k`` within FRAME_TOLERANCE."""
    tol = FRAME_TOLERANCE
    for k, field in enumerate(_FRAME_KEYS):
        norm = float(np.linalg.norm(frame[k]))
        if abs(norm - 1.0) > tol:
            raise RobotFileError(
                f"pulley frame axis must be a unit vector, got norm {norm!r} for {frame[k].tolist()}",
                source=where,
                cable=cable,
                field=field,
            )
    # x is the reference axis: blame y for x . y, and z for x . z and y . z.
    for a, b in ((0, 1), (0, 2), (1, 2)):
        dot = float(frame[a] @ frame[b])
        if abs(dot) > tol:
            fa, fb = _FRAME_KEYS[a], _FRAME_KEYS[b]
            raise RobotFileError(
                f"pulley frame axes must be orthogonal, got {fa} . {fb} = {dot!r}",
                source=where,
                cable=cable,
                field=fb,
            )
    cross = np.cross(frame[0], frame[1])
    err = float(np.linalg.norm(cross - frame[2]))
    if err > tol:
        handed = "left-handed" if float(cross @ frame[2]) < 0 else "not right-handed"
        raise RobotFileError(
            f"pulley frame is {handed}: cross(x, y) = {cross.tolist()} but z = {frame[2].tolist()}",
            source=where,
            cable=cable,
            field="z",
        )


def _g(x: float) -> str:
    return f"{float(x):.6g}"


def _v(v) -> str:
    return "[" + ", ".join(_g(x) for x in v) + "]"

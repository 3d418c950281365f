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

The robot file (TOML; ``data/robots/README.md`` documents it) is read and written by
:func:`load_robot` and :func:`save_robot`; its format, its parsing and the
:class:`RobotFileError` of every check are :mod:`cdprlib.robotfile`. A robot built in
code passes the same checks of its values as one loaded from a file.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from numbers import Real
from typing import Any

import numpy as np

from .robotfile import (
    FRAME_KEYS,
    NO_FILE,
    RobotFileError,
    describe_value,
    parse_robot_dict,
    read_robot_file,
    write_robot_file,
)
from .rotation import alignment_rotation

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
    gravity_vector: np.ndarray | None = dataclass_field(default=None, repr=False)

    # ------------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        where = _normalise_source(self)
        _check_name(self.name, where)
        gvec = _checked_gravity(self.gravity, self.gravity_vector, where)
        object.__setattr__(self, "gravity", _bounded(float(np.linalg.norm(gvec)), where, "gravity", "m/s^2",
                                                     GRAVITY_RANGE, " in magnitude"))
        object.__setattr__(self, "mass", _bounded(_scalar(self.mass, where, "platform.mass"), where,
                                                  "platform.mass", "kg", MASS_RANGE, ""))
        gvec.setflags(write=False)
        object.__setattr__(self, "gravity_vector", gvec)
        arrays = _shaped_arrays(self, where)
        _check_values(where, **arrays)
        for attr, arr in arrays.items():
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
        where = os.fspath(source) if source is not None else NO_FILE
        return cls(**parse_robot_dict(data, where), source=where if source is not None else None)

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
    return Robot.from_dict(read_robot_file(source), source=source)


def save_robot(robot: Robot, path: str | os.PathLike) -> None:
    """Write ``robot`` as a robot file (UTF-8 TOML) at ``path``.

    Numbers are written with ``repr(float)``, so ``load_robot(path)`` gives
    back bit-identical arrays.  ``robot.source`` is not written.
    """
    write_robot_file(path, robot.to_dict())


# ------------------------------------------------------------- the checks
def _normalise_source(robot: Robot) -> str:
    """Make ``robot.source`` a str (from a path) or None; the name messages give the robot."""
    source = robot.source
    if source is not None and not isinstance(source, str):
        if not isinstance(source, os.PathLike):
            raise RobotFileError(
                f"source must be a path or None, got {type(source).__name__}",
                source=NO_FILE,
            )
        source = os.fspath(source)
        object.__setattr__(robot, "source", source)
    return source if source is not None else NO_FILE


def _check_name(name: Any, where: str) -> None:
    """A str, not blank, and encodable (no lone surrogates)."""
    if not isinstance(name, str):
        raise RobotFileError(f"must be a string, got {type(name).__name__}", source=where, field="name")
    if not name.strip():
        raise RobotFileError("must be a non-blank string", source=where, field="name")
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        raise RobotFileError("must be valid Unicode text (no lone surrogates)", source=where, field="name")


def _checked_gravity(gravity: Any, given_vector: Any, where: str) -> np.ndarray:
    """The gravity vector (3,) of ``gravity`` (a number or a vector), checked against ``given_vector`` if given."""
    gvec = _gravity(gravity, where)
    if given_vector is not None:  # e.g. dataclasses.replace: gravity (the norm) and the vector
        given = _gravity(given_vector, where)
        if given.shape != (3,) or np.ndim(given_vector) != 1:
            raise RobotFileError("gravity_vector must be a vector of 3 numbers", source=where, field="gravity")
        if not math.isclose(float(np.linalg.norm(given)), float(np.linalg.norm(gvec)), rel_tol=1e-12) or (
                np.ndim(gravity) == 1 and not np.array_equal(given, gvec)):
            raise RobotFileError(f"gravity = {np.asarray(gravity).tolist()} and gravity_vector = {given.tolist()} "
                                 "disagree (give one of them)", source=where, field="gravity")
        gvec = given
    return gvec


def _bounded(value: float, where: str, key: str, unit: str, bounds: tuple[float, float], what: str) -> float:
    """``value`` if it is > 0 and within ``bounds`` (inclusive); ``what`` qualifies the messages."""
    if value <= 0.0:
        raise RobotFileError(f"must be > 0 {unit}" + what + f", got {value!r}", source=where, field=key)
    lo, hi = bounds
    if not lo <= value <= hi:
        raise RobotFileError(f"must be in {lo:g} .. {hi:g} {unit}" + what + f", got {value!r}",
                             source=where, field=key)
    return value


def _shaped_arrays(robot: Robot, where: str) -> dict[str, np.ndarray]:
    """Fresh float64 copies of the robot's arrays, with the shapes of n = 1..MAX_CABLES cables."""
    d = _array(robot.d, where, "d")
    if d.ndim != 2 or d.shape[1] != 3:
        raise RobotFileError(f"expected shape (n, 3), got {d.shape}", source=where, field="d")
    n = d.shape[0]
    if n == 0:
        raise RobotFileError("at least one cable is required, got 0", source=where, field="cables")
    if n > MAX_CABLES:
        raise RobotFileError(f"n = {n} cables: the model holds for n = 1..{MAX_CABLES} (under-actuated: the split "
                             "of Eq. (13) needs n < 6)", source=where, field="cables")
    com = _array(robot.center_of_mass, where, "platform.center_of_mass")
    radius = _array(robot.radius, where, "radius")
    attachment = _array(robot.attachment, where, "attachment")
    frames = _array(robot.frames, where, "frames")
    for arr, field, shape in (
        (com, "platform.center_of_mass", (3,)),
        (radius, "radius", (n,)),
        (attachment, "attachment", (n, 3)),
        (frames, "frames", (n, 3, 3)),
    ):
        if arr.shape != shape:
            raise RobotFileError(f"expected shape {shape} (n = {n} cables), got {arr.shape}", source=where, field=field)
    return {"center_of_mass": com, "d": d, "radius": radius, "attachment": attachment, "frames": frames}


def _check_values(where: str, *, center_of_mass: np.ndarray, d: np.ndarray, radius: np.ndarray,
                  attachment: np.ndarray, frames: np.ndarray) -> None:
    """Finite values within MAX_COORDINATE, radii > 0, proper pulley frames, no cable twice."""
    com = center_of_mass
    big = f"|coordinates| <= {MAX_COORDINATE:g} m"
    if not np.all(np.isfinite(com)):
        raise RobotFileError(f"must be finite, got {com.tolist()}", source=where, field="platform.center_of_mass")
    if np.abs(com).max() > MAX_COORDINATE:
        raise RobotFileError(f"must be within {big}, got {com.tolist()}", source=where,
                             field="platform.center_of_mass")
    for i in range(d.shape[0]):
        _check_cable(i, where, d, radius, attachment, frames)


def _check_cable(i: int, where: str, d: np.ndarray, radius: np.ndarray, attachment: np.ndarray,
                 frames: np.ndarray) -> None:
    """The values of cable ``i`` (0-based; messages say ``i + 1``), and that no earlier cable is the same."""
    c = i + 1

    def fail(reason: str, field: str):
        raise RobotFileError(reason, source=where, cable=c, field=field)

    big = f"|coordinates| <= {MAX_COORDINATE:g} m"
    for arr, field in ((d, "d"), (attachment, "attachment")):
        if not np.all(np.isfinite(arr[i])):
            fail(f"must be finite, got {arr[i].tolist()}", field)
        if np.abs(arr[i]).max() > MAX_COORDINATE:
            fail(f"must be within {big}, got {arr[i].tolist()}", field)
    if not math.isfinite(radius[i]) or radius[i] <= 0.0:
        fail(f"must be finite and > 0 m, got {float(radius[i])!r}", "radius")
    if radius[i] > MAX_COORDINATE:
        fail(f"must be <= {MAX_COORDINATE:g} m, got {float(radius[i])!r}", "radius")
    for k, field in enumerate(FRAME_KEYS):
        if not np.all(np.isfinite(frames[i, k])):
            fail(f"must be finite, got {frames[i, k].tolist()}", field)
    _check_frame(frames[i], where, c)
    for j in range(i):  # one cable twice: J_a of Eq. (12) is singular at every pose
        if np.array_equal(d[i], d[j]) and np.array_equal(attachment[i], attachment[j]):
            fail(f"coincides with cable {j + 1} (the same d and attachment): the statics of "
                 "Eq. (12) is singular at every pose", "d")


# ------------------------------------------------------------- values
def _scalar(value: Any, where: str, field: str) -> float:
    """A real, finite scalar (not bool) as a Python float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
        raise RobotFileError(f"expected a number, got {describe_value(value)}", source=where, field=field)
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
    return _gravity(gravity, NO_FILE)


def _gravity(value: Any, where: str) -> np.ndarray:
    """``value`` (a number g, or a 3-vector) as a fresh finite gravity vector (3,)."""
    if isinstance(value, (bool, np.bool_)):
        raise RobotFileError(f"expected a number or 3 numbers, got {describe_value(value)}", source=where, field="gravity")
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
    for k, field in enumerate(FRAME_KEYS):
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
            fa, fb = FRAME_KEYS[a], FRAME_KEYS[b]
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

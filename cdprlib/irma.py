r"""The IRMA lab's file formats: a robot configuration (JSON) and a controller log.

The IRMA lab (University of Bologna) describes its cable robots in a JSON configuration
file and its controller writes a comma-separated log of the drives' status. This module
reads both into the project's own objects: the configuration into a :class:`~cdprlib.robot.Robot`
(:func:`read_irma_robot`), the log of a self-calibration ("homing") run into a
:class:`~cdprlib.io.logs.MeasurementLog` (:func:`read_irma_log`). Each reader also returns
a report that says what it found and what it did not use; nothing is dropped silently.
``data/real/grab33_2019/README.md`` describes a real pair of such files.

The configuration (JSON)
------------------------
``{"rotation_parametrization": "TAYT_BRYAN", "actuator": [...], "platform": {...}}``.
Vectors are MATLAB column vectors ``[[x], [y], [z]]`` (a flat ``[x, y, z]`` is accepted
too). Only actuators with ``"active": true`` are cables of the robot; cable ``i`` is the
``i``-th active actuator in the order of the ``actuator`` list, and its *drive id* (the
id the controller log uses) is its index in that list. Per actuator:

=============================  ==========================================================
``pulley.pos_OD_glob``         ``D_i``, base frame, m (the robot's ``d[i]``)
``pulley.radius``              ``r_i``, m
``pulley.vers_i/j/k``          the pulley frame ``i_i, j_i, k_i`` (base frame; ``k_i`` is
                               the swivel axis), made orthonormal (see below)
``winch.pos_PA_loc``           ``P a'_i``, platform frame, m (the robot's ``attachment[i]``)
``winch.transmission_ratio``   m of cable per motor-encoder count: not part of the robot,
                               kept in the report for the log check
``pulley.transmission_ratio``  the pulley encoder's resolution: not part of the robot,
                               kept in the report. The lab's controller converts counts to
                               an angle as ``2 pi * ratio`` rad per count (the stored value
                               is turns per count, 2^-18 for an 18-bit encoder); see
                               :func:`read_irma_log`
``winch.l0``                   not used (the calibration estimates the start lengths)
=============================  ==========================================================

The platform: ``mass`` (kg), ``pos_PG_loc`` (``P p'_G``, platform frame, m) and
``grav_ax``, the unit vector *opposite* to gravity in the base frame, so that the gravity
vector is ``-G0 grav_ax / |grav_ax|`` with the standard gravity :data:`G0`. Not used, and
listed in the report: ``inertia_mat_G_loc`` (the model is static), ``ext_force_loc`` and
``ext_torque_loc`` (the model has no external load; nonzero values are a warning).
``rotation_parametrization`` must be ``TAYT_BRYAN`` (the lab's spelling; ``TAIT_BRYAN``
is accepted), i.e. ``R = Rx(phi) Ry(theta) Rz(chi)``, the convention of
:mod:`cdprlib.rotation`; any other is refused, because the lab's poses (e.g. a start pose
it identified) would then mean other angles.

**Pulley frames.** The stored vectors are orthonormal only to about 1e-3, and the
:class:`~cdprlib.robot.Robot` requires 1e-6 (:data:`cdprlib.robot.FRAME_TOLERANCE`). So
by default they are made orthonormal, keeping the swivel axis: ``k`` normalised, then
``i = (j x k) / |j x k|``, then ``j = k x i``; the report gives the largest change of any
component and where. There is no way to build the robot with the stored frames as they
are: ``orthonormalise=False`` is the strict choice, which accepts the stored frames only
when they already pass the robot's check and otherwise raises an
:class:`IrmaFormatError` naming the actuator and the vector. Either way the report keeps
the stored frames (``raw_frames``).

The controller log
------------------
No header; one line per drive per recorded equilibrium, 11 comma-separated fields
(:data:`LOG_FIELDS`): message type (3), timestamp (s; the drives of one equilibrium
share it), drive id, operating mode (10 = torque control), motor position (counts),
motor speed (counts/s), motor torque (per mille of the rated torque, signed: negative
pulls), cable length (m, relative to the controller's start), aux position (pulley
encoder counts), state word, pulley angle (rad, relative to the controller's start).

:func:`read_irma_log` groups the lines by timestamp into equilibria, in time order, and
maps the drive ids to the robot's cables. ``dl`` is the cable length minus that of the
first logged equilibrium, ``dsigma`` the pulley angle minus that of the first, and ``T``
the motor torques as logged, in ``tension_unit = "permille_rated_torque"`` (not newtons,
negative pulls: they only led the platform to its poses; a calibration cannot use them
as tensions).

**Which rows are the measured sets** (``first_equilibrium``). The controller writes a
line for every drive each time the platform has settled, the first time included, and
its lengths and angles are relative to its own zero, which is not exactly the first
logged line (up to 3e-7 m on the 2019 run). Every logged equilibrium is therefore a
recorded measurement, and the lab's own homing code fits them all. So by default
(``first_equilibrium="set"``) every logged equilibrium is a measured set of the fit: of
m logged equilibria, row ``k = 0`` is the start (the first one), row ``k = 1`` the first
one again (zero increments; the log is
:func:`cdprlib.io.logs.with_start_as_set` of the other reading) and row ``k = e + 1`` the
logged equilibrium ``e`` (``e = 0..m-1`` in time order): lam = m. With
``first_equilibrium="start"`` (the paper's reading of Eq. 21 and Eq. 15) the first
logged equilibrium is the start only: row ``k = e``, lam = m - 1, and the calibration gets
the start pose from Eq. (15) after fitting the others.

The report states its checks: each equilibrium has each drive exactly once (else an
error), the drives are static (largest ``|speed|``), the operating modes and states, the
near-duplicate equilibria (consecutive equilibria that friction kept in place), the
conversion counts -> length and counts -> angle that the controller used, and, given the
configuration, that conversion against the configuration's transmission ratios. Where it
names an equilibrium by ``k`` that is the row of the log it returns (for the first
logged equilibrium under ``"set"``: row 1, the set); a near-duplicate also carries the
logged equilibrium's own number ``e``.

Errors
------
Bad input raises :class:`IrmaFormatError` (a ``ValueError``) naming the file, the line
and the field: a file that is not such a configuration or log (a robot TOML, the
project's CSV log), a non-numeric or non-finite value, a wrong field count, a
configuration without an active actuator, a drive missing or repeated at a timestamp, an
unknown drive id. The ``cdpr`` command prints it in one line and exits with status 2.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import re
from dataclasses import asdict, dataclass
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from .io.logs import MeasurementLog, with_start_as_set
from .robot import FRAME_TOLERANCE, Robot, RobotFileError

__all__ = [
    "G0",
    "LOG_FIELDS",
    "MAX_STATIC_SPEED",
    "TENSION_UNIT",
    "FIRST_EQUILIBRIUM",
    "IrmaFormatError",
    "IrmaRobotReport",
    "IrmaLogReport",
    "NearDuplicate",
    "RatioCheck",
    "read_irma_robot",
    "read_irma_log",
]

#: Standard gravity, m/s^2: the magnitude of the gravity vector built from ``grav_ax``.
G0 = 9.80665

#: The fields of a controller log line, in order (field 1 is ``LOG_FIELDS[0]``).
LOG_FIELDS = (
    "message type", "timestamp", "drive id", "operating mode", "motor position", "motor speed",
    "motor torque", "cable length", "aux position", "state", "pulley angle",
)

#: The ``tension_unit`` of an imported log: the motor torque in per mille of its rated torque.
TENSION_UNIT = "permille_rated_torque"

#: The readings of a controller log's first equilibrium (:func:`read_irma_log`): ``"set"``
#: (the default: every logged equilibrium is a measured set, as the lab's homing code fits
#: it) or ``"start"`` (the first logged equilibrium is the start only, the others the sets).
FIRST_EQUILIBRIUM = ("set", "start")

#: The message type of an actuator-status line, and the operating mode "torque control".
_ACTUATOR_STATUS = 3
_TORQUE_CONTROL = 10
#: Largest stored-frame correction accepted, per component: beyond it the stored vectors are
#: not a slightly-off rotation (e.g. a left-handed frame) and the file is refused.
_MAX_FRAME_CORRECTION = 1e-2
#: The largest ``|motor speed|`` of a static drive, counts/s (at about 6e-8 m per count, 0.3 mm/s
#: of cable): above it, :func:`read_irma_log` reports the drive as not static.
MAX_STATIC_SPEED = 5000.0
#: A torque change smaller than this (per mille) between two equilibria is no step.
_TORQUE_STEP = 10.0
#: A log/config conversion that differs by more than this (relative) is a warning.
_RATIO_WARN = 1e-3

_INT = re.compile(r"^[+-]?[0-9]+$")
_TAIT_BRYAN = ("TAYT_BRYAN", "TAIT_BRYAN")


class IrmaFormatError(ValueError):
    """An IRMA configuration or controller log that cannot be read.

    The message reads ``"<file>: line <L>: field <f>: <reason>"`` with the parts that do
    not apply left out; for a log, the field is its number and name (``field 7 (motor
    torque)``), for a configuration its key path (``field 'actuator[4].pulley.radius'``).

    Attributes
    ----------
    reason : str
        What is wrong, without the location.
    source : str or None
        The file.
    line : int or None
        1-based line of the file.
    field : str or None
        The log field's name, or the configuration's key path.
    field_number : int or None
        The 1-based field number of a log line.
    """

    def __init__(self, reason: str, *, source=None, line=None, field=None, field_number=None) -> None:
        self.reason, self.source, self.line = reason, source, line
        self.field, self.field_number = field, field_number
        parts = []
        if source is not None:
            parts.append(str(source))
        if line is not None:
            parts.append(f"line {line}")
        if field is not None:
            parts.append(f"field {field_number} ({field})" if field_number is not None else f"field '{field}'")
        parts.append(reason)
        super().__init__(": ".join(parts))

    def __reduce__(self):
        return (_rebuild, (type(self), self.reason, self.source, self.line, self.field, self.field_number))


def _rebuild(cls, reason, source, line, field, field_number):
    return cls(reason, source=source, line=line, field=field, field_number=field_number)


def _g(x: float) -> str:
    return f"{x:.6g}"


# ============================================================== the configuration
@dataclass(frozen=True, eq=False)
class IrmaRobotReport:
    """What :func:`read_irma_robot` found in a configuration, and what it did not use.

    Attributes
    ----------
    source : str
        The configuration file.
    drive_ids : tuple of int
        The drive id (index in the ``actuator`` list) of each cable, in cable order.
    winch_ratio : tuple of float
        ``winch.transmission_ratio`` of each cable as stored: m of cable per motor count.
    pulley_ratio : tuple of float
        ``pulley.transmission_ratio`` of each cable as stored (turns per pulley count, as
        the controller uses it).
    raw_frames : ndarray, shape (n, 3, 3)
        The stored pulley frames, rows ``vers_i, vers_j, vers_k``, base frame.
    orthonormalised : bool
        Whether the robot's frames are the orthonormalised ones (else the stored ones).
    frame_errors : tuple of float
        Per cable, how far its stored frame is from orthonormal: the largest of
        ``| |v| - 1 |``, the dot products of pairs and the components of ``i x j - k``.
    corrections : tuple of float
        Per cable, the largest absolute change of a frame component made by the
        orthonormalisation (zeros when ``orthonormalised`` is false).
    max_correction : float
        The largest of ``corrections``.
    correction_at : tuple (int, str)
        The drive id and the vector (``vers_i``, ``vers_j``, ``vers_k``) of that change.
    gravity_tilt_deg : float
        The angle between gravity (``-grav_ax``) and ``-z`` of the base frame, degrees.
    unmapped : tuple of (str, str)
        (key path, why it is not used), for every key of the file that is not in the robot.
    warnings : tuple of str
        What the robot leaves out that may matter (e.g. a nonzero external force).
    """

    source: str
    drive_ids: tuple
    winch_ratio: tuple
    pulley_ratio: tuple
    raw_frames: np.ndarray
    orthonormalised: bool
    frame_errors: tuple
    corrections: tuple
    max_correction: float
    correction_at: tuple
    gravity_tilt_deg: float
    unmapped: tuple
    warnings: tuple

    def lines(self) -> list[str]:
        """The report as human-readable lines."""
        out = [f"IRMA configuration {self.source}: {len(self.drive_ids)} active actuator(s), drive ids "
               + ", ".join(map(str, self.drive_ids)) + " (cables 1.." + str(len(self.drive_ids)) + ")"]
        drive, axis = self.correction_at
        errors = ", ".join(f"{e:.2e} (actuator {d})" for d, e in zip(self.drive_ids, self.frame_errors))
        if self.orthonormalised:
            out.append(f"  pulley frames: stored vectors orthonormal to {errors}; orthonormalised "
                       f"(k normalised, i = j x k normalised, j = k x i): largest change {self.max_correction:.3e} "
                       f"(actuator {drive}, {axis})")
        else:
            out.append(f"  pulley frames: the stored ones (orthonormal to {errors})")
        out.append(f"  gravity: -{G0:g} grav_ax/|grav_ax|, {self.gravity_tilt_deg:.4f} deg from -z of the base frame")
        out.append("  transmission ratios (kept for the log check): winch "
                   + ", ".join(f"{_g(r)}" for r in self.winch_ratio) + " m/count; pulley "
                   + ", ".join(f"{_g(r)}" for r in self.pulley_ratio) + " turn/count")
        out.append(f"  not used ({len(self.unmapped)} key(s)):")
        out += [f"    {key}: {why}" for key, why in self.unmapped]
        out += [f"  warning: {w}" for w in self.warnings]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict."""
        return {
            "source": self.source,
            "drive_ids": list(self.drive_ids),
            "winch_ratio_m_per_count": list(self.winch_ratio),
            "pulley_ratio_turn_per_count": list(self.pulley_ratio),
            "raw_frames": self.raw_frames.tolist(),
            "orthonormalised": self.orthonormalised,
            "frame_errors": list(self.frame_errors),
            "corrections": list(self.corrections),
            "max_correction": self.max_correction,
            "correction_at": {"drive_id": self.correction_at[0], "vector": self.correction_at[1]},
            "gravity_tilt_deg": self.gravity_tilt_deg,
            "unmapped": [{"key": k, "why": w} for k, w in self.unmapped],
            "warnings": list(self.warnings),
        }


def _value_lines(text: str) -> dict[str, int]:
    """The 1-based line where each value of a JSON text starts, by key path (``a[1].b``).

    Only for messages: ``{}`` when the text is not JSON after all.
    """
    dec = json.JSONDecoder()
    ws = re.compile(r"[ \t\n\r]*")
    starts: dict[str, int] = {}

    def skip(i: int) -> int:
        return ws.match(text, i).end()

    def value(i: int, path: str) -> int:
        i = skip(i)
        starts.setdefault(path, i)
        c = text[i:i + 1]
        if c in "{[" and c:
            close, j = ("}" if c == "{" else "]"), 0
            i = skip(i + 1)
            if text[i:i + 1] == close:
                return i + 1
            while True:
                if c == "{":
                    key, i = dec.raw_decode(text, skip(i))
                    i = skip(i)
                    if text[i:i + 1] != ":":
                        raise ValueError("expected ':'")
                    i = value(i + 1, f"{path}.{key}" if path else str(key))
                else:
                    i = value(i, f"{path}[{j}]")
                    j += 1
                i = skip(i)
                if text[i:i + 1] == ",":
                    i += 1
                    continue
                if text[i:i + 1] != close:
                    raise ValueError(f"expected {close!r}")
                return i + 1
        _, i = dec.raw_decode(text, i)
        return i

    try:
        value(0, "")
    except (ValueError, IndexError, RecursionError):
        return {}
    newlines = [m.start() for m in re.finditer("\n", text)]
    return {p: bisect.bisect_left(newlines, pos) + 1 for p, pos in starts.items()}


class _Json:
    """The parsed configuration and the ``fail`` that names its file, line and key."""

    def __init__(self, text: str, source: str) -> None:
        self.text, self.source, self._lines = text, source, None
        self.data: Any = None

    def line(self, path: str) -> int | None:
        if self._lines is None:
            self._lines = _value_lines(self.text)
        while path:
            if path in self._lines:
                return self._lines[path]
            path = re.sub(r"(\.[^.\[]*|\[[0-9]+\])$", "", path)  # the enclosing value
        return None

    def fail(self, reason: str, path: str | None = None):
        raise IrmaFormatError(reason, source=self.source, line=None if path is None else self.line(path), field=path)


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"an array of {len(value)} element(s)"
    if value is None:
        return "null"
    return f"{type(value).__name__} {value!r}"


def _json_number(js: _Json, value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        js.fail(f"expected a number, got {_describe(value)}", path)
    try:
        x = float(value)
    except OverflowError:
        js.fail(f"{value} is too large for a float", path)
    if not math.isfinite(x):
        js.fail(f"must be finite, got {x!r}", path)
    return x


def _json_vector(js: _Json, value: Any, path: str) -> np.ndarray:
    """A 3-vector stored as a column ``[[x], [y], [z]]`` or flat ``[x, y, z]``."""
    if not isinstance(value, list) or len(value) != 3:
        js.fail(f"expected a 3-vector [[x], [y], [z]], got {_describe(value)}", path)
    out = []
    for k, item in enumerate(value):
        if isinstance(item, list):
            if len(item) != 1:
                js.fail(f"expected a 3-vector [[x], [y], [z]]: element {k + 1} has {len(item)} values", path)
            item = item[0]
        out.append(_json_number(js, item, f"{path}[{k}]"))
    return np.array(out)


def _json_object(js: _Json, value: Any, path: str, keys: tuple[str, ...]) -> dict:
    if not isinstance(value, dict):
        js.fail(f"expected an object, got {_describe(value)}", path)
    for key in keys:
        if key not in value:
            js.fail("missing", f"{path}.{key}" if path else key)
    return value


def _load_json(path) -> _Json:
    source, text = _read_text(path, "an IRMA configuration", "not JSON text")
    if text.startswith("\ufeff"):
        text = text[1:]
    js = _Json(text, source)
    try:
        js.data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise IrmaFormatError(f"not JSON (column {exc.colno}: {exc.msg}): is this an IRMA configuration?",
                              source=source, line=exc.lineno) from None
    except RecursionError:
        raise IrmaFormatError("not an IRMA configuration (nested too deeply)", source=source) from None
    return js


#: Where each robot-file field comes from (cable fields: under ``actuator[i].``).
_FIELD_ORIGIN = {
    "d": "pulley.pos_OD_glob", "radius": "pulley.radius", "attachment": "winch.pos_PA_loc",
    "x": "pulley.vers_i", "y": "pulley.vers_j", "z": "pulley.vers_k",
    "platform.mass": "platform.mass", "platform.center_of_mass": "platform.pos_PG_loc",
    "gravity": "platform.grav_ax", "cables": "actuator", "frames": "pulley.vers_i", "name": None,
}
_VERS = ("vers_i", "vers_j", "vers_k")
_PULLEY_KEYS = ("pos_OD_glob", "radius", "vers_i", "vers_j", "vers_k", "transmission_ratio")
_WINCH_KEYS = ("pos_PA_loc", "transmission_ratio")
_PLATFORM_KEYS = ("mass", "pos_PG_loc", "grav_ax")


def _frame_error(frame: np.ndarray) -> float:
    """The largest departure of ``frame`` (rows i, j, k) from a right-handed orthonormal frame."""
    err = [abs(float(np.linalg.norm(v)) - 1.0) for v in frame]
    err += [abs(float(frame[a] @ frame[b])) for a, b in ((0, 1), (0, 2), (1, 2))]
    err.append(float(np.abs(np.cross(frame[0], frame[1]) - frame[2]).max()))
    return max(err)


def read_irma_robot(path, *, orthonormalise: bool = True) -> tuple[Robot, IrmaRobotReport]:
    """Read an IRMA robot configuration (JSON) into a :class:`~cdprlib.robot.Robot`.

    See the module docstring for the mapping of the keys.

    Parameters
    ----------
    path : str or path-like
        The configuration file (e.g. ``Grab_prototype_33.json``); it becomes the robot's
        ``source`` and its file name is part of the robot's ``name``.
    orthonormalise : bool, default True
        Make the stored pulley frames orthonormal (keeping the swivel axis ``vers_k``).
        With False the stored frames are used as they are, which succeeds only when they
        already pass the robot's check (to :data:`cdprlib.robot.FRAME_TOLERANCE`).

    Returns
    -------
    robot : Robot
        The active actuators as cables 1..n (in the order of the ``actuator`` list),
        gravity ``-G0 grav_ax / |grav_ax|`` (base frame, m/s^2).
    report : IrmaRobotReport
        The drive ids, the transmission ratios, the stored frames and the correction, the
        gravity tilt, and every key not used (with why).

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the key path: not JSON, not an IRMA configuration,
        a missing key, a non-number, no active actuator, a rotation parametrization other
        than Tait-Bryan, a frame that is not nearly orthonormal (or, with
        ``orthonormalise=False``, not orthonormal), or values the robot refuses.
    """
    js = _load_json(path)
    source = js.source
    data = js.data
    if not isinstance(data, dict) or not {"actuator", "platform"} <= set(data):
        js.fail("not an IRMA robot configuration: expected an object with the keys 'rotation_parametrization', "
                "'actuator' and 'platform'")
    unmapped: list[tuple[str, str]] = []
    warns: list[str] = []
    for key in data:
        if key not in ("rotation_parametrization", "actuator", "platform"):
            unmapped.append((str(key), "unknown key: not read"))

    rp = data.get("rotation_parametrization")
    if rp is None:
        js.fail("missing (the platform's angle convention; the project's is TAYT_BRYAN, R = Rx Ry Rz)",
                "rotation_parametrization")
    if rp not in _TAIT_BRYAN:
        js.fail(f"must be TAYT_BRYAN (R = Rx(phi) Ry(theta) Rz(chi), the project's convention), got {_describe(rp)}",
                "rotation_parametrization")

    actuators = data["actuator"]
    if not isinstance(actuators, list):
        js.fail(f"expected an array of actuators, got {_describe(actuators)}", "actuator")
    drive_ids, d, radius, attachment, raw, winch_ratio, pulley_ratio = [], [], [], [], [], [], []
    for idx, act in enumerate(actuators):
        where = f"actuator[{idx}]"
        _json_object(js, act, where, ("active",))
        active = act["active"]
        if not isinstance(active, bool):
            js.fail(f"expected true or false, got {_describe(active)}", f"{where}.active")
        if not active:
            unmapped.append((where, "inactive (\"active\": false): not a cable of this robot"))
            continue
        _json_object(js, act, where, ("pulley", "winch"))
        pulley = _json_object(js, act["pulley"], f"{where}.pulley", _PULLEY_KEYS)
        winch = _json_object(js, act["winch"], f"{where}.winch", _WINCH_KEYS)
        drive_ids.append(idx)
        d.append(_json_vector(js, pulley["pos_OD_glob"], f"{where}.pulley.pos_OD_glob"))
        radius.append(_json_number(js, pulley["radius"], f"{where}.pulley.radius"))
        raw.append([_json_vector(js, pulley[v], f"{where}.pulley.{v}") for v in _VERS])
        attachment.append(_json_vector(js, winch["pos_PA_loc"], f"{where}.winch.pos_PA_loc"))
        for store, table, part, unit in ((winch_ratio, winch, "winch", "m per motor count"),
                                         (pulley_ratio, pulley, "pulley", "turn per pulley count")):
            r = _json_number(js, table["transmission_ratio"], f"{where}.{part}.transmission_ratio")
            if not r > 0:
                js.fail(f"must be > 0 ({unit}), got {r!r}", f"{where}.{part}.transmission_ratio")
            store.append(r)
            unmapped.append((f"{where}.{part}.transmission_ratio",
                             f"{_g(r)} {unit}: not part of the robot model (kept in the report for the log check)"))
        for part, table, known in (("pulley", pulley, _PULLEY_KEYS), ("winch", winch, _WINCH_KEYS)):
            for key in table:
                if key in known:
                    continue
                if part == "winch" and key == "l0":
                    unmapped.append((f"{where}.winch.l0", f"value {table[key]!r}: the lab's nominal start length; "
                                     "the calibration estimates the start lengths itself"))
                else:
                    unmapped.append((f"{where}.{part}.{key}", "unknown key: not read"))
        for key in act:
            if key not in ("active", "pulley", "winch"):
                unmapped.append((f"{where}.{key}", "unknown key: not read"))
    if not drive_ids:
        js.fail(f"no active actuator (\"active\": true) among {len(actuators)}: the robot has no cable", "actuator")

    platform = _json_object(js, data["platform"], "platform", _PLATFORM_KEYS)
    mass = _json_number(js, platform["mass"], "platform.mass")
    com = _json_vector(js, platform["pos_PG_loc"], "platform.pos_PG_loc")
    grav_ax = _json_vector(js, platform["grav_ax"], "platform.grav_ax")
    norm = float(np.linalg.norm(grav_ax))
    if not norm > 0:
        js.fail("must be a nonzero vector (the direction opposite to gravity)", "platform.grav_ax")
    gravity = -G0 * grav_ax / norm
    for key in platform:
        if key in _PLATFORM_KEYS:
            continue
        kp = f"platform.{key}"
        if key == "inertia_mat_G_loc":
            unmapped.append((kp, "the inertia about G: the model is static and does not use it"))
        elif key in ("ext_force_loc", "ext_torque_loc"):
            what = "force" if key == "ext_force_loc" else "torque"
            v = _json_vector(js, platform[key], kp)
            unmapped.append((kp, f"an external {what} {v.tolist()}: the model has no external load"))
            if np.any(v != 0):
                warns.append(f"{kp} = {v.tolist()} is nonzero, and the robot model has no external load: "
                             "the imported robot leaves it out")
        else:
            unmapped.append((kp, "unknown key: not read"))

    raw_frames = np.array(raw, dtype=float)
    frames = raw_frames.copy()
    max_corr, corr_at, corrections = 0.0, (drive_ids[0], _VERS[0]), []
    for c, fr in enumerate(raw_frames):
        norms = np.linalg.norm(fr, axis=1)
        if not np.all(norms > 0):
            v = _VERS[int(np.argmin(norms))]
            js.fail("must be a nonzero vector", f"actuator[{drive_ids[c]}].pulley.{v}")
        k = fr[2] / norms[2]
        i = np.cross(fr[1], k)
        if not np.linalg.norm(i) > 0:
            js.fail("is parallel to vers_k: no pulley frame", f"actuator[{drive_ids[c]}].pulley.vers_j")
        i = i / np.linalg.norm(i)
        new = np.array([i, np.cross(k, i), k])
        change = np.abs(new - fr)
        worst = float(change.max())
        if worst > _MAX_FRAME_CORRECTION:
            v = _VERS[int(np.unravel_index(np.argmax(change), change.shape)[0])]
            js.fail(f"the stored pulley frame is not nearly orthonormal and right-handed: orthonormalising would "
                    f"change a component by {worst:.3g} (more than {_MAX_FRAME_CORRECTION:g})",
                    f"actuator[{drive_ids[c]}].pulley.{v}")
        corrections.append(worst)
        if worst > max_corr:
            max_corr = worst
            corr_at = (drive_ids[c], _VERS[int(np.unravel_index(np.argmax(change), change.shape)[0])])
        if orthonormalise:
            frames[c] = new
    frame_errors = tuple(_frame_error(fr) for fr in raw_frames)
    if not orthonormalise:
        for c, fr in enumerate(raw_frames):
            err = _frame_error(fr)
            if err > FRAME_TOLERANCE:
                js.fail(f"the stored pulley frame is orthonormal only to {err:.3g}, the robot needs "
                        f"{FRAME_TOLERANCE:g}: use orthonormalise=True", f"actuator[{drive_ids[c]}].pulley.vers_k")
        max_corr, corrections = 0.0, [0.0] * len(drive_ids)

    name = f"{Path(source).stem} (IRMA configuration {Path(source).name}, actuators {', '.join(map(str, drive_ids))})"
    try:
        robot = Robot(name=name, gravity=gravity, mass=mass, center_of_mass=com, d=d, radius=radius,
                      attachment=attachment, frames=frames, source=source)
    except RobotFileError as exc:  # name the key of the configuration, not the robot file's
        origin = _FIELD_ORIGIN.get(exc.field, exc.field)
        key = (f"actuator[{drive_ids[exc.cable - 1]}].{origin}" if exc.cable is not None and origin
               else origin)
        js.fail(exc.reason, key)
    report = IrmaRobotReport(
        source=source, drive_ids=tuple(drive_ids), winch_ratio=tuple(winch_ratio),
        pulley_ratio=tuple(pulley_ratio), raw_frames=_frozen(raw_frames), orthonormalised=bool(orthonormalise),
        frame_errors=frame_errors, corrections=tuple(corrections), max_correction=max_corr, correction_at=corr_at,
        gravity_tilt_deg=robot.gravity_tilt_deg, unmapped=tuple(unmapped), warnings=tuple(warns),
    )
    return robot, report


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


# ======================================================================== the log
@dataclass(frozen=True)
class NearDuplicate:
    """An equilibrium that repeats the one before it, within the tolerances.

    Attributes
    ----------
    k : int
        The row of the log :func:`read_irma_log` returns; it nearly repeats row ``k - 1``.
    equilibrium : int
        The logged equilibrium's own number ``e`` (0 = the first logged, in time order);
        ``k = e`` under ``first_equilibrium="start"``, ``k = e + 1`` under ``"set"``.
    max_dl : float
        The largest ``|l_k - l_(k-1)|`` over the cables, m.
    max_dsigma : float
        The largest ``|sigma_k - sigma_(k-1)|`` over the cables, rad.
    step : str
        The torque step that led to it: ``"drive 0 up"`` (pulling harder), ``"drive 0
        down"`` or ``"none"``.
    """

    k: int
    equilibrium: int
    max_dl: float
    max_dsigma: float
    step: str


@dataclass(frozen=True)
class RatioCheck:
    """One drive's encoder conversion in the log against the configuration's transmission ratio.

    Attributes
    ----------
    drive_id : int
        The drive.
    quantity : str
        ``"cable length"`` (field 8 against field 5) or ``"pulley angle"`` (field 11
        against field 9).
    config_ratio : float
        The configuration's conversion, m or rad per count (for the pulley ``2 pi`` times
        the stored ratio, which is turns per count).
    log_ratio : float or None
        The controller's conversion as the log shows it: the least-squares slope of the
        increments against the count increments (None when the counts never moved).
    relative_difference : float or None
        ``log_ratio / config_ratio - 1``.
    max_mismatch : float
        The largest ``|Delta q - Delta counts * config_ratio|`` over the equilibria (m or rad).
    relative_mismatch : float
        That mismatch over ``|Delta q|`` at the same equilibrium (0 when both are 0).
    at_k : int
        The row of the largest mismatch (a row of the log :func:`read_irma_log` returns).
    fit_residual : float or None
        The largest ``|Delta q - Delta counts * log_ratio|``: the logged values' own rounding.
    stored_factor : float or None
        ``log_ratio`` over the ratio as stored in the file (for the pulley: about 2 pi when
        the stored ratio is turns per count).
    """

    drive_id: int
    quantity: str
    config_ratio: float
    log_ratio: float | None
    relative_difference: float | None
    max_mismatch: float
    relative_mismatch: float
    at_k: int
    fit_residual: float | None
    stored_factor: float | None


@dataclass(frozen=True, eq=False)
class IrmaLogReport:
    """What :func:`read_irma_log` checked and found.

    Attributes
    ----------
    source : str
        The log file.
    n_lines : int
        Data lines read.
    drive_ids : tuple of int
        The drive of each cable, in cable order.
    drive_ids_from : str
        Where the mapping came from (the ``drives`` argument, a configuration, or the
        log's own ids in ascending order).
    timestamps : tuple of float
        The timestamp of each logged equilibrium, in time order, s (logged equilibrium
        ``e`` is row ``k = e`` of the log under ``first_equilibrium="start"``, row
        ``k = e + 1`` under ``"set"``, where row 0 is the first one again).
    in_time_order : bool
        Whether the file's lines came in time order (the rows are sorted either way).
    max_speed : float
        The largest ``|motor speed|``, counts/s.
    max_speed_at : tuple (int, int, int)
        Its row k (of the log returned), drive id and line.
    speed_limit : float
        The ``|speed|`` above which a drive is reported as not static, counts/s.
    modes : tuple of int
        The operating modes found (10 = torque control).
    states : tuple of int
        The state words found (1 = enabled).
    near_duplicates : tuple of NearDuplicate
        The equilibria that nearly repeat the one before.
    duplicate_tolerance : tuple (float, float)
        The tolerances of that test: cable length (m) and pulley angle (rad).
    controller_ratio : tuple of (float or None, float or None)
        Per cable, the controller's conversion as the log shows it: m per motor count and
        rad per pulley count (least-squares slopes).
    ratio_checks : tuple of RatioCheck or None
        Against the configuration's transmission ratios, when a configuration was given.
    warnings : tuple of str
        Findings that may matter for using the log.
    first_equilibrium : str
        The reading used (:data:`FIRST_EQUILIBRIUM`): ``"set"``, every logged equilibrium is
        a measured set (rows 1..m; row 0 the start, = row 1), or ``"start"``, the first
        logged equilibrium is the start only (rows 1..m-1 are the sets).
    """

    source: str
    n_lines: int
    drive_ids: tuple
    drive_ids_from: str
    timestamps: tuple
    in_time_order: bool
    max_speed: float
    max_speed_at: tuple
    speed_limit: float
    modes: tuple
    states: tuple
    near_duplicates: tuple
    duplicate_tolerance: tuple
    controller_ratio: tuple
    ratio_checks: tuple | None
    warnings: tuple
    first_equilibrium: str = "set"

    @property
    def lam(self) -> int:
        """The number of measurement sets of the log returned: every logged equilibrium
        (``"set"``), or those after the first (``"start"``)."""
        return len(self.timestamps) - (1 if self.first_equilibrium == "start" else 0)

    def row(self, e: int) -> int:
        """The row k of the log returned that holds logged equilibrium ``e`` (0-based)."""
        return _log_row(e, self.first_equilibrium)

    def reading(self) -> str:
        """What row k means, in words."""
        m = len(self.timestamps)
        if self.first_equilibrium == "start":
            return (f"the first logged equilibrium is the start only (rows 1..{m - 1} are the sets; "
                    f"row k = logged equilibrium k)")
        return (f"every logged equilibrium is a measured set (rows 1..{m}; row 0 the start, = row 1), "
                "as the lab's homing code fits it (row k = logged equilibrium k - 1)")

    def lines(self) -> list[str]:
        """The report as human-readable lines."""
        n = len(self.drive_ids)
        k, drive, line = self.max_speed_at
        out = [
            f"IRMA controller log {self.source}: {self.n_lines} lines, {len(self.timestamps)} logged equilibria "
            f"(t = {_g(self.timestamps[0])} .. {_g(self.timestamps[-1])} s) -> k = 0..{self.lam}, n = {n}",
            f"  first equilibrium = {self.first_equilibrium}: {self.reading()}; every k below is a row of "
            "the log written",
            "  cables 1.." + str(n) + " = drives " + ", ".join(map(str, self.drive_ids))
            + f" (from {self.drive_ids_from}); every equilibrium has every drive exactly once"
            + ("" if self.in_time_order else "; the lines were not in time order (sorted)"),
            f"  T = motor torque as logged, {TENSION_UNIT} (negative pulls; not newtons); "
            "dl, dsigma relative to the first logged equilibrium (k = 0)",
            f"  speeds: largest |speed| {_g(self.max_speed)} counts/s (k = {k}, drive {drive}, line {line}); "
            + ("all below" if self.max_speed <= self.speed_limit else "ABOVE") + f" {_g(self.speed_limit)} counts/s",
            "  operating modes: " + ", ".join(map(str, self.modes))
            + (" (torque control)" if self.modes == (_TORQUE_CONTROL,) else "")
            + "; states: " + ", ".join(map(str, self.states)),
        ]
        tl, ta = self.duplicate_tolerance
        out.append(f"  near-duplicate equilibria (|dl| <= {_g(tl)} m and |dsigma| <= {_g(ta)} rad from the logged "
                   f"one before): {len(self.near_duplicates)} of {len(self.timestamps) - 1}"
                   + ("" if self.first_equilibrium == "start" else " (row 1 repeats row 0 by construction: "
                      "not counted)"))
        for nd in self.near_duplicates:
            out.append(f"    k = {nd.k} (logged equilibrium e = {nd.equilibrium}; step: {nd.step}): max |dl| "
                       f"{nd.max_dl:.2e} m, max |dsigma| {nd.max_dsigma:.2e} rad")
        out.append("  controller's conversion (slope in the log): "
                   + "; ".join(f"drive {d}: {_opt(w)} m/count, {_opt(p)} rad/count"
                               for d, (w, p) in zip(self.drive_ids, self.controller_ratio)))
        if self.ratio_checks is None:
            out.append("  transmission ratios: no configuration given, not checked")
        else:
            out.append("  against the configuration's transmission ratios (winch m/count; pulley 2 pi x turn/count):")
            for quantity, unit in (("cable length", "m"), ("pulley angle", "rad")):
                worst = max((rc for rc in self.ratio_checks if rc.quantity == quantity), key=lambda rc: rc.max_mismatch)
                out.append(f"    largest {quantity} mismatch: {worst.max_mismatch:.3e} {unit} "
                           f"({100 * worst.relative_mismatch:.3g} % of the increment; drive {worst.drive_id}, "
                           f"k = {worst.at_k})")
            for rc in self.ratio_checks:
                rel = "" if rc.relative_difference is None else f" ({100 * rc.relative_difference:+.3g} %)"
                fac = "" if rc.stored_factor is None or rc.quantity != "pulley angle" else \
                    f", log/stored = {rc.stored_factor:.6g}"
                out.append(f"    drive {rc.drive_id} {rc.quantity}: config {_g(rc.config_ratio)}, log "
                           f"{_opt(rc.log_ratio)}{rel}{fac}; largest mismatch {rc.max_mismatch:.3e} "
                           f"({100 * rc.relative_mismatch:.3g} % of the increment, k = {rc.at_k}); "
                           f"log's own rounding {_opt(rc.fit_residual, '.1e')}")
        out += [f"  warning: {w}" for w in self.warnings]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict."""
        k, drive, line = self.max_speed_at
        return {
            "source": self.source,
            "n_lines": self.n_lines,
            "lam": self.lam,
            "first_equilibrium": self.first_equilibrium,
            "reading": self.reading(),
            "drive_ids": list(self.drive_ids),
            "drive_ids_from": self.drive_ids_from,
            "tension_unit": TENSION_UNIT,
            "timestamps": list(self.timestamps),
            "in_time_order": self.in_time_order,
            "max_speed": self.max_speed,
            "max_speed_at": {"k": k, "drive_id": drive, "line": line},
            "speed_limit": self.speed_limit,
            "modes": list(self.modes),
            "states": list(self.states),
            "near_duplicates": [asdict(nd) for nd in self.near_duplicates],
            "duplicate_tolerance": {"length_m": self.duplicate_tolerance[0], "angle_rad": self.duplicate_tolerance[1]},
            "controller_ratio": [{"drive_id": d, "winch_m_per_count": w, "pulley_rad_per_count": p}
                                 for d, (w, p) in zip(self.drive_ids, self.controller_ratio)],
            "ratio_checks": None if self.ratio_checks is None else [asdict(rc) for rc in self.ratio_checks],
            "warnings": list(self.warnings),
        }


def _log_row(e: int, first_equilibrium: str) -> int:
    """The row k of the imported log that holds logged equilibrium ``e`` (0-based, time order):
    ``e`` in the ``"start"`` reading, ``e + 1`` in the ``"set"`` one (row 0 the start again)."""
    return e + (0 if first_equilibrium == "start" else 1)


def _opt(x, fmt: str = ".6g") -> str:
    return "n/a" if x is None else format(x, fmt)


def _read_text(path, what: str, not_text: str) -> tuple[str, str]:
    """(source, UTF-8 text) of the file ``path``; IrmaFormatError when it cannot be read, is a
    directory (not ``what``), holds NUL bytes (``not_text``) or is not UTF-8."""
    source = os.fspath(path)
    try:
        raw = Path(source).read_bytes()
    except FileNotFoundError:
        raise IrmaFormatError("file does not exist", source=source) from None
    except IsADirectoryError:
        raise IrmaFormatError(f"is a directory, not {what}", source=source) from None
    except OSError as exc:
        raise IrmaFormatError(f"cannot read file: {exc.strerror or exc}", source=source) from exc
    if b"\x00" in raw:
        raise IrmaFormatError(f"{not_text} (it contains NUL bytes: a binary file?)", source=source)
    try:
        return source, raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise IrmaFormatError(f"not UTF-8 text (invalid byte at offset {exc.start})", source=source) from None


def _parse_lines(text: str, source: str) -> list[tuple[int, list]]:
    """(line number, 11 values) of every non-blank line; ints where the field is a count or an id."""
    int_fields = {0, 2, 3, 4, 8, 9}
    out = []
    for ln, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(LOG_FIELDS):
            hint = "" if out else (": is this an IRMA controller log? (no header; per line: "
                                   + ", ".join(LOG_FIELDS) + ")")
            raise IrmaFormatError(f"expected {len(LOG_FIELDS)} comma-separated fields, got {len(fields)}{hint}",
                                  source=source, line=ln)
        vals: list = []
        for j, s in enumerate(fields):
            s = s.strip()
            name = LOG_FIELDS[j]

            def fail(reason, j=j, name=name):
                raise IrmaFormatError(reason, source=source, line=ln, field=name, field_number=j + 1)

            if not s:
                fail("empty value")
            if j in int_fields:
                if not _INT.match(s):
                    fail(f"expected an integer, got {s!r}"
                         + (": is this an IRMA controller log?" if not out and j == 0 else ""))
                vals.append(int(s))
                continue
            try:
                v = float(s)
            except ValueError:
                fail(f"not a number: {s!r}" + (": is this an IRMA controller log?" if not out else ""))
            if not math.isfinite(v):
                fail(f"value is not finite: {s!r}")
            vals.append(v)
        if vals[0] != _ACTUATOR_STATUS:
            raise IrmaFormatError(f"expected message type {_ACTUATOR_STATUS} (actuator status), got {vals[0]}",
                                  source=source, line=ln, field=LOG_FIELDS[0], field_number=1)
        if vals[2] < 0:
            raise IrmaFormatError(f"a drive id is a non-negative integer, got {vals[2]}",
                                  source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        out.append((ln, vals))
    if not out:
        raise IrmaFormatError("empty log: no line", source=source)
    return out


def _slope(dc: np.ndarray, dq: np.ndarray) -> float | None:
    """Least-squares slope through the origin of dq against dc, or None when dc is all 0."""
    den = float(dc @ dc)
    return None if den == 0 else float(dc @ dq) / den


def read_irma_log(path, robot: Robot, *, drives=None, config=None, first_equilibrium: str = "set",
                  duplicate_tolerance: tuple[float, float] = (1e-4, 1e-4),
                  speed_limit: float = MAX_STATIC_SPEED) -> tuple[MeasurementLog, IrmaLogReport]:
    """Read an IRMA controller log into a :class:`~cdprlib.io.logs.MeasurementLog`.

    See the module docstring for the fields and the result.

    Parameters
    ----------
    path : str or path-like
        The controller log.
    robot : Robot
        The robot; its number of cables n must be the number of drives.
    drives : sequence of int, optional
        The drive id of each cable, in cable order (for a log whose ids were renumbered).
    config : str, path-like or IrmaRobotReport, optional
        The robot's IRMA configuration (or the report of :func:`read_irma_robot` on it):
        the drive ids, unless ``drives`` is given, and the transmission ratios checked
        against the log; given as a file (and without ``drives``), its geometry is also
        compared with ``robot``'s (a warning when they differ).
    first_equilibrium : {"set", "start"}, default "set"
        Which rows are the measured sets. ``"set"``: every logged equilibrium is a
        measured set, as the lab's homing code fits it (the controller recorded each one
        after the platform settled, the first included, relative to its own zero): row 0
        is the first logged equilibrium (the start), row 1 the same again with zero
        increments, row ``e + 1`` the logged equilibrium ``e``; lam = m for m logged
        equilibria. This log is :func:`cdprlib.io.logs.with_start_as_set` of the
        ``"start"`` one. ``"start"``: the paper's reading, the first logged equilibrium
        is the start only (row ``e`` = logged equilibrium ``e``, lam = m - 1), and the
        calibration gets its pose from Eq. (15) after the fit.
    duplicate_tolerance : (float, float), default (1e-4, 1e-4)
        Two consecutive equilibria whose cable lengths agree within the first (m) and
        pulley angles within the second (rad) are reported as near-duplicates.
    speed_limit : float, default :data:`MAX_STATIC_SPEED`
        A ``|speed|`` above it (counts/s) is a warning: the drive was not static.

    Without ``drives`` and ``config`` the cables are the log's drive ids in ascending
    order: the actuators' order in their configuration, when the ids are the indices of
    the ``actuator`` list.

    Returns
    -------
    log : MeasurementLog
        ``T`` (lam + 1, n): the motor torques as logged, ``tension_unit =
        "permille_rated_torque"``; ``dl``, ``dsigma`` (lam + 1, n): the cable lengths (m)
        and pulley angles (rad) relative to the first logged equilibrium (row 0). lam + 1
        is m + 1 rows under ``"set"`` (rows 0 and 1 both the first logged equilibrium),
        m rows under ``"start"``.
    report : IrmaLogReport
        The checks and what they found, with the reading used (``first_equilibrium``);
        every row ``k`` it names is a row of ``log``.

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the field: a file that is not a controller log, a
        wrong field count, a non-numeric or non-finite value, a drive missing or repeated
        at a timestamp, a drive id that is not one of the robot's, a drive count that is
        not the robot's n.
    ValueError
        When ``first_equilibrium`` is not one of :data:`FIRST_EQUILIBRIUM`.
    LogError
        When the result is no valid measurement log (e.g. fewer than 3 sets).
    """
    if first_equilibrium not in FIRST_EQUILIBRIUM:
        raise ValueError(f"first_equilibrium {first_equilibrium!r}: expected one of "
                         + ", ".join(repr(c) for c in FIRST_EQUILIBRIUM))

    def row_of(e: int) -> int:
        return _log_row(e, first_equilibrium)

    source, text = _read_text(path, "an IRMA controller log", "not a controller log")
    rows = _parse_lines(text, source)
    n = robot.n
    cfg_report, cfg_robot = None, None
    if config is not None:
        if isinstance(config, IrmaRobotReport):
            cfg_report = config
        else:
            cfg_robot, cfg_report = read_irma_robot(config)
    if drives is not None:
        ids = [int(x) for x in drives]
        if len(set(ids)) != len(ids):
            raise ValueError(f"drives {ids}: a drive id is repeated")
        if len(ids) != n:
            raise ValueError(f"drives {ids}: {len(ids)} drive id(s) for a robot of {n} cables")
        ids_from = "the drives given"
    elif cfg_report is not None:
        ids = list(cfg_report.drive_ids)
        if len(ids) != n:
            raise IrmaFormatError(f"the configuration has {len(ids)} active actuator(s) (drives "
                                  f"{', '.join(map(str, ids))}), the robot {robot.source or robot.name} has {n} cables",
                                  source=cfg_report.source)
        ids_from = f"the configuration {cfg_report.source}"
    else:
        ids = sorted({v[2] for _, v in rows})
        if len(ids) != n:
            raise IrmaFormatError(f"the log has {len(ids)} drive id(s) ({', '.join(map(str, ids))}), the robot has "
                                  f"{n} cables: give the drives of the cables", source=source)
        ids_from = "the log's drive ids in ascending order"
    cable_of = {d: i for i, d in enumerate(ids)}

    groups: dict[float, dict[int, tuple[int, list]]] = {}
    first_line: dict[float, int] = {}
    last_t, in_order = -math.inf, True
    for ln, v in rows:
        t, drive = v[1], v[2]
        if drive not in cable_of:
            raise IrmaFormatError(f"unknown drive id {drive}: the cables are drives {', '.join(map(str, ids))} "
                                  f"(from {ids_from})", source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        if t < last_t:
            in_order = False
        last_t = max(last_t, t)
        g = groups.setdefault(t, {})
        first_line.setdefault(t, ln)
        if drive in g:
            raise IrmaFormatError(f"drive {drive} appears twice at timestamp {v[1]!r} s (first on line {g[drive][0]})",
                                  source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        g[drive] = (ln, v)
    times = sorted(groups)
    for t in times:
        missing = [d for d in ids if d not in groups[t]]
        if missing:
            lines = sorted(ln for ln, _ in groups[t].values())
            raise IrmaFormatError(
                f"the equilibrium at timestamp {t!r} s (line(s) {', '.join(map(str, lines))}) has no line for drive(s) "
                f"{', '.join(map(str, missing))}: every equilibrium needs every drive once",
                source=source, line=first_line[t], field=LOG_FIELDS[2], field_number=3)

    m = len(times)
    table = np.array([[groups[t][d][1] for d in ids] for t in times], dtype=float)  # (m, n, 11)
    line_of = np.array([[groups[t][d][0] for d in ids] for t in times])
    counts, speed, torque = table[:, :, 4], table[:, :, 5], table[:, :, 6]
    length, aux, angle = table[:, :, 7], table[:, :, 8], table[:, :, 10]
    dl = length - length[0]
    dsigma = angle - angle[0]
    dc, da = counts - counts[0], aux - aux[0]

    warns: list[str] = []
    if cfg_robot is not None and cfg_robot.n == n and drives is None:
        diff = max(float(np.abs(getattr(cfg_robot, a) - getattr(robot, a)).max())
                   for a in ("d", "attachment", "radius", "frames"))
        if diff > 1e-9:
            warns.append(f"the robot {robot.source or robot.name} is not the configuration's geometry (a value "
                         f"differs by {diff:.3g}): is it the robot of this log?")
    k_s, i_s = np.unravel_index(int(np.argmax(np.abs(speed))), speed.shape)
    max_speed = float(abs(speed[k_s, i_s]))
    if max_speed > speed_limit:
        warns.append(f"a drive moved at {_g(max_speed)} counts/s (k = {row_of(int(k_s))}, drive {ids[i_s]}): "
                     f"above {_g(speed_limit)} counts/s, not static")
    modes = tuple(sorted({int(x) for x in table[:, :, 3].ravel()}))
    states = tuple(sorted({int(x) for x in table[:, :, 9].ravel()}))
    if modes != (_TORQUE_CONTROL,):
        warns.append(f"operating modes {list(modes)}: not all torque control ({_TORQUE_CONTROL})")

    tol_l, tol_a = (float(x) for x in duplicate_tolerance)
    near = []
    for k in range(1, m):
        step_l = float(np.abs(length[k] - length[k - 1]).max())
        step_a = float(np.abs(angle[k] - angle[k - 1]).max())
        if step_l <= tol_l and step_a <= tol_a:
            dT = np.abs(torque[k]) - np.abs(torque[k - 1])
            i = int(np.argmax(np.abs(dT)))
            step = "none" if abs(dT[i]) < _TORQUE_STEP else f"drive {ids[i]} {'up' if dT[i] > 0 else 'down'}"
            near.append(NearDuplicate(k=row_of(k), equilibrium=k, max_dl=step_l, max_dsigma=step_a, step=step))
    if near:
        warns.append(f"{len(near)} of {m - 1} logged equilibria nearly repeat the one before (friction kept the "
                     "platform in place): they add little information")

    controller = tuple((_slope(dc[:, i], dl[:, i]), _slope(da[:, i], dsigma[:, i])) for i in range(n))
    checks = None
    if cfg_report is not None:
        checks = []
        cfg_ids = list(cfg_report.drive_ids)
        for i, d in enumerate(ids):
            if d not in cfg_ids:
                raise IrmaFormatError(f"drive {d} is not an active actuator of the configuration (its drives are "
                                      f"{', '.join(map(str, cfg_ids))})", source=cfg_report.source)
            j = cfg_ids.index(d)
            for quantity, dcount, dq, stored, scale in (
                    ("cable length", dc[:, i], dl[:, i], cfg_report.winch_ratio[j], 1.0),
                    ("pulley angle", da[:, i], dsigma[:, i], cfg_report.pulley_ratio[j], 2 * math.pi)):
                r_cfg = stored * scale
                mis = np.abs(dq - dcount * r_cfg)
                kk = int(np.argmax(mis))
                rel_mis = 0.0 if mis[kk] == 0 else float(mis[kk] / abs(dq[kk])) if dq[kk] != 0 else math.inf
                r_log = _slope(dcount, dq)
                checks.append(RatioCheck(
                    drive_id=d, quantity=quantity, config_ratio=r_cfg, log_ratio=r_log,
                    relative_difference=None if r_log is None else r_log / r_cfg - 1.0,
                    max_mismatch=float(mis[kk]), relative_mismatch=rel_mis, at_k=row_of(kk),
                    fit_residual=None if r_log is None else float(np.abs(dq - dcount * r_log).max()),
                    stored_factor=None if r_log is None else r_log / stored))
                if r_log is not None and abs(r_log / r_cfg - 1.0) > _RATIO_WARN:
                    warns.append(f"drive {d} {quantity}: the controller converted counts with {_g(r_log)} per count, "
                                 f"the configuration says {_g(r_cfg)} ({100 * (r_log / r_cfg - 1):+.2f} %); the log's "
                                 "values are the controller's")
        checks = tuple(checks)

    log = MeasurementLog(T=torque, dl=dl, dsigma=dsigma, source=source, tension_unit=TENSION_UNIT)
    if first_equilibrium == "set":
        log = with_start_as_set(log)
    report = IrmaLogReport(
        source=source, n_lines=len(rows), drive_ids=tuple(ids), drive_ids_from=ids_from,
        timestamps=tuple(float(t) for t in times), in_time_order=in_order, max_speed=max_speed,
        max_speed_at=(row_of(int(k_s)), ids[int(i_s)], int(line_of[k_s, i_s])), speed_limit=float(speed_limit),
        modes=modes, states=states, near_duplicates=tuple(near), duplicate_tolerance=(tol_l, tol_a),
        controller_ratio=controller, ratio_checks=checks, warnings=tuple(warns),
        first_equilibrium=first_equilibrium,
    )
    return log, report

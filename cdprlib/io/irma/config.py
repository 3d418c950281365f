"""The IRMA robot configuration (JSON) read into a :class:`~cdprlib.robot.Robot` and its report.

The mapping of the keys is described in :mod:`cdprlib.io.irma`. The reading goes in named
steps: the top level (the keys, the angle convention, at the top level or under
``platform``), the actuators (the active ones are the cables), the platform (mass, centre
of mass, gravity from ``grav_ax`` or ``gravity_axis``), the pulley frames (made
orthonormal, :func:`~cdprlib.io.irma.frames.orthonormal_frame`) and the robot itself;
each step records the keys it does not use, with why, for the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...robot import FRAME_TOLERANCE, Robot, RobotFileError
from .checks import stored_pulley_unit
from .constants import G0
from .frames import frame_error, orthonormal_frame
from .jsontext import JsonText, describe, key_path, load_json
from .reports import IrmaRobotReport

__all__ = ["read_irma_robot"]

_TAIT_BRYAN = ("TAYT_BRYAN", "TAIT_BRYAN")
_TOP_KEYS = ("rotation_parametrization", "actuator", "platform")
#: Top-level keys of the later layout that the robot does not need, with why.
_TOP_NOT_USED = {
    "controlled_vars_mask": "the pose variables the lab's controller controls: not part of the robot model",
    "motion_pattern": "the lab's name of the platform's motion: not part of the robot model",
}
#: The keys of the axis opposite to gravity: the 2019 layout's and the later one's.
_GRAVITY_KEYS = ("grav_ax", "gravity_axis")
#: Largest stored-frame correction accepted, per component: beyond it the stored vectors are
#: not a slightly-off rotation (e.g. a left-handed frame) and the file is refused.
_MAX_FRAME_CORRECTION = 1e-2
#: Where each robot-file field comes from (cable fields: under ``actuator[i]``), as a key path.
_FIELD_ORIGIN = {
    "d": ("pulley", "pos_OD_glob"), "radius": ("pulley", "radius"), "attachment": ("winch", "pos_PA_loc"),
    "x": ("pulley", "vers_i"), "y": ("pulley", "vers_j"), "z": ("pulley", "vers_k"),
    "platform.mass": ("platform", "mass"), "platform.center_of_mass": ("platform", "pos_PG_loc"),
    "cables": ("actuator",), "frames": ("pulley", "vers_i"), "name": None,
}
_VERS = ("vers_i", "vers_j", "vers_k")
_PULLEY_KEYS = ("pos_OD_glob", "radius", "vers_i", "vers_j", "vers_k", "transmission_ratio")
_WINCH_KEYS = ("pos_PA_loc", "transmission_ratio")
_PLATFORM_KEYS = ("mass", "pos_PG_loc")


@dataclass
class _Cables:
    """The active actuators as read, in cable order."""

    drive_ids: list = field(default_factory=list)
    d: list = field(default_factory=list)
    radius: list = field(default_factory=list)
    attachment: list = field(default_factory=list)
    raw: list = field(default_factory=list)
    winch_ratio: list = field(default_factory=list)
    pulley_ratio: list = field(default_factory=list)


@dataclass
class _Frames:
    """The pulley frames the robot gets, and how far the stored ones were from them."""

    frames: np.ndarray
    frame_errors: tuple
    corrections: list
    max_correction: float
    correction_at: tuple


def read_irma_robot(path, *, orthonormalise: bool = True) -> tuple[Robot, IrmaRobotReport]:
    """Read an IRMA robot configuration (JSON) into a :class:`~cdprlib.robot.Robot`.

    See :mod:`cdprlib.io.irma` for the mapping of the keys.

    Parameters
    ----------
    path : str or path-like
        The configuration file (e.g. ``Grab_prototype_33.json``); it becomes the robot's
        ``source`` and its file name is part of the robot's ``name``.
    orthonormalise : bool, default True
        Make the stored pulley frames orthonormal (keeping the swivel axis ``vers_k``).
        With False the stored frames are used as they are, which succeeds only when they
        already pass the robot's check (to :data:`cdprlib.robot.FRAME_TOLERANCE`).

    Both layouts of the lab's files are read: the 2019 one (``rotation_parametrization``
    at the top level, ``platform.grav_ax``, the pulley ratio in turns per count) and the
    later one (``rotation_parametrization`` under ``platform``, ``platform.gravity_axis``,
    the pulley ratio in rad per count). A file may hold both keys of a pair when they
    agree. ``grav_ax`` and ``gravity_axis`` are the same axis, the one *opposite* to
    gravity (the lab's controller takes gravity as ``-9.80665 gravity_axis``, and the
    later file of the 2019 robot gives the 2019 ``grav_ax`` under that name); a file
    whose axis points down (gravity up the base frame's z) gets a warning.

    Returns
    -------
    robot : Robot
        The active actuators as cables 1..n (in the order of the ``actuator`` list),
        gravity ``-G0 axis / |axis|`` (base frame, m/s^2) for the axis ``grav_ax`` or
        ``gravity_axis``.
    report : IrmaRobotReport
        The drive ids, the transmission ratios, the stored frames and the correction, the
        gravity tilt and the keys it was read from, and every key not used (with why).

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the key path: not JSON, not an IRMA configuration,
        a missing key (``rotation_parametrization``: at the top level or under
        ``platform``; the gravity axis: ``grav_ax`` or ``gravity_axis``), the two keys of
        a pair that disagree, a non-number, no active actuator, a rotation
        parametrization other than Tait-Bryan, a frame that is not nearly orthonormal
        (or, with ``orthonormalise=False``, not orthonormal), or values the robot refuses.
    """
    js = load_json(path)
    unmapped: list[tuple[str, str]] = []
    warns: list[str] = []
    rotation_key = _read_top_level(js, unmapped)
    cables = _read_actuators(js, js.data["actuator"], unmapped)
    mass, com, gravity, gravity_key = _read_platform(js, js.data["platform"], unmapped, warns)
    raw_frames = np.array(cables.raw, dtype=float)
    fr = _pulley_frames(js, raw_frames, cables.drive_ids, orthonormalise)
    robot = _robot(js, cables, fr.frames, mass=mass, com=com, gravity=gravity, gravity_key=gravity_key)
    report = IrmaRobotReport(
        source=js.source, drive_ids=tuple(cables.drive_ids), winch_ratio=tuple(cables.winch_ratio),
        pulley_ratio=tuple(cables.pulley_ratio), raw_frames=_frozen(raw_frames),
        orthonormalised=bool(orthonormalise), frame_errors=fr.frame_errors, corrections=tuple(fr.corrections),
        max_correction=fr.max_correction, correction_at=fr.correction_at, gravity_tilt_deg=robot.gravity_tilt_deg,
        unmapped=tuple(unmapped), warnings=tuple(warns), gravity_key=gravity_key, rotation_key=rotation_key,
        pulley_ratio_unit=tuple(stored_pulley_unit(r) or "unknown" for r in cables.pulley_ratio),
    )
    return robot, report


def _read_top_level(js: JsonText, unmapped: list) -> str:
    """The top level: an object with ``actuator`` and ``platform``, and a Tait-Bryan
    ``rotation_parametrization``; other keys go to ``unmapped``. Returns where the
    rotation parametrization is (:func:`_rotation_parametrization`)."""
    data = js.data
    if not isinstance(data, dict) or not {"actuator", "platform"} <= set(data):
        js.fail("not an IRMA robot configuration: expected an object with the keys 'actuator' and 'platform' (and "
                "'rotation_parametrization', at the top level or under 'platform')")
    for key in data:
        if key not in _TOP_KEYS:
            unmapped.append((key_path((key,)), _TOP_NOT_USED.get(key, "unknown key: not read")))
    return _rotation_parametrization(js)


def _rotation_parametrization(js: JsonText) -> str:
    """Where the angle convention is: ``rotation_parametrization`` at the top level (the 2019
    layout), under ``platform`` (the later one), or both when they agree; it must be Tait-Bryan."""
    platform = js.data["platform"]
    found = [(path, table[path[-1]]) for path, table in ((("rotation_parametrization",), js.data),
                                                          (("platform", "rotation_parametrization"), platform))
             if isinstance(table, dict) and path[-1] in table]
    if not found:
        js.fail("missing, at the top level and under 'platform' (the platform's angle convention; the project's is "
                "TAYT_BRYAN, R = Rx Ry Rz)", ("rotation_parametrization",))
    if len(found) == 2:
        (top, a), (under, b) = found
        if not (a == b or (a in _TAIT_BRYAN and b in _TAIT_BRYAN)):
            line = js.line(top)
            js.fail(f"{describe(b)} disagrees with the top-level rotation_parametrization, {describe(a)}"
                    + ("" if line is None else f" (line {line})") + ": the file must give one angle convention",
                    under)
    for path, rp in found:
        if rp not in _TAIT_BRYAN:
            js.fail(f"must be TAYT_BRYAN (R = Rx(phi) Ry(theta) Rz(chi), the project's convention), got "
                    f"{describe(rp)}", path)
    return " and ".join(key_path(path) for path, _ in found)


def _read_actuators(js: JsonText, actuators, unmapped: list) -> _Cables:
    """The active actuators of the ``actuator`` list, in its order; the others go to ``unmapped``."""
    if not isinstance(actuators, list):
        js.fail(f"expected an array of actuators, got {describe(actuators)}", ("actuator",))
    cables = _Cables()
    for idx, act in enumerate(actuators):
        _read_actuator(js, idx, act, cables, unmapped)
    if not cables.drive_ids:
        js.fail(f"no active actuator (\"active\": true) among {len(actuators)}: the robot has no cable", ("actuator",))
    return cables


def _read_actuator(js: JsonText, idx: int, act, cables: _Cables, unmapped: list) -> None:
    """Actuator ``idx``: appended to ``cables`` when it is active, else to ``unmapped``."""
    where = ("actuator", idx)
    js.mapping(act, where, ("active",))
    active = act["active"]
    if not isinstance(active, bool):
        js.fail(f"expected true or false, got {describe(active)}", where + ("active",))
    if not active:
        unmapped.append((key_path(where), "inactive (\"active\": false): not a cable of this robot"))
        return
    js.mapping(act, where, ("pulley", "winch"))
    pulley = js.mapping(act["pulley"], where + ("pulley",), _PULLEY_KEYS)
    winch = js.mapping(act["winch"], where + ("winch",), _WINCH_KEYS)
    cables.drive_ids.append(idx)
    cables.d.append(js.vector(pulley["pos_OD_glob"], where + ("pulley", "pos_OD_glob")))
    cables.radius.append(js.number(pulley["radius"], where + ("pulley", "radius")))
    cables.raw.append([js.vector(pulley[v], where + ("pulley", v)) for v in _VERS])
    cables.attachment.append(js.vector(winch["pos_PA_loc"], where + ("winch", "pos_PA_loc")))
    for store, table, part, unit in ((cables.winch_ratio, winch, "winch", "m per motor count"),
                                     (cables.pulley_ratio, pulley, "pulley", "turn or rad per pulley count")):
        key = where + (part, "transmission_ratio")
        r = js.number(table["transmission_ratio"], key)
        if not r > 0:
            js.fail(f"must be > 0 ({unit}), got {r!r}", key)
        store.append(r)
        if part == "pulley":
            unit = (stored_pulley_unit(r) or "turn or rad per count: not known from the value").replace(
                "per count", "per pulley count")
        unmapped.append((key_path(key), f"{r:.6g} {unit}: not part of the robot model (kept in the report for "
                         "the log check)"))
    _unused_actuator_keys(where, act, pulley, winch, unmapped)


def _unused_actuator_keys(where: tuple, act: dict, pulley: dict, winch: dict, unmapped: list) -> None:
    """The keys of an active actuator that the robot does not use, to ``unmapped``."""
    for part, table, known in (("pulley", pulley, _PULLEY_KEYS), ("winch", winch, _WINCH_KEYS)):
        for key in table:
            if key in known:
                continue
            if part == "winch" and key == "l0":
                unmapped.append((key_path(where + ("winch", "l0")), f"value {table[key]!r}: the lab's nominal "
                                 "start length; the calibration estimates the start lengths itself"))
            else:
                unmapped.append((key_path(where + (part, key)), "unknown key: not read"))
    for key in act:
        if key not in ("active", "pulley", "winch"):
            unmapped.append((key_path(where + (key,)), "unknown key: not read"))


def _read_platform(js: JsonText, platform, unmapped: list, warns: list) -> tuple[float, np.ndarray, np.ndarray, str]:
    """(mass kg, centre of mass (3,) platform frame m, gravity (3,) base frame m/s^2, the key
    of the gravity axis) of the ``platform`` object; its other keys go to ``unmapped`` (a
    nonzero external load to ``warns``)."""
    platform = js.mapping(platform, ("platform",), _PLATFORM_KEYS)
    mass = js.number(platform["mass"], ("platform", "mass"))
    com = js.vector(platform["pos_PG_loc"], ("platform", "pos_PG_loc"))
    gravity, gravity_key = _gravity(js, platform, warns)
    for key in platform:
        if key in _PLATFORM_KEYS or key in _GRAVITY_KEYS or key == "rotation_parametrization":
            continue
        kp = key_path(("platform", key))
        if key == "inertia_mat_G_loc":
            unmapped.append((kp, "the inertia about G: the model is static and does not use it"))
        elif key in ("ext_force_loc", "ext_torque_loc"):
            what = "force" if key == "ext_force_loc" else "torque"
            v = js.vector(platform[key], ("platform", key))
            unmapped.append((kp, f"an external {what} {v.tolist()}: the model has no external load"))
            if np.any(v != 0):
                warns.append(f"{kp} = {v.tolist()} is nonzero, and the robot model has no external load: "
                             "the imported robot leaves it out")
        else:
            unmapped.append((kp, "unknown key: not read"))
    return mass, com, gravity, gravity_key


def _gravity(js: JsonText, platform: dict, warns: list) -> tuple[np.ndarray, str]:
    """Gravity, ``-G0 axis / |axis|`` (base frame, m/s^2), and the key path of the axis:
    ``platform.grav_ax`` (2019) or ``platform.gravity_axis`` (later), both the unit vector
    opposite to gravity; both keys may be there when they give the same direction."""
    keys = [k for k in _GRAVITY_KEYS if k in platform]
    if not keys:
        js.fail("missing: the unit vector opposite to gravity (the base frame's 'up'), 'gravity_axis' (or "
                "'grav_ax' in the 2019 layout)", ("platform", "gravity_axis"))
    ups = {}
    for key in keys:
        v = js.vector(platform[key], ("platform", key))
        with np.errstate(over="ignore"):  # an overflow is refused below
            norm = float(np.linalg.norm(v))
        if not norm > 0:
            js.fail("must be a nonzero vector (the direction opposite to gravity)", ("platform", key))
        if not math.isfinite(norm):
            js.fail("is too large: its norm overflows (expected a unit vector)", ("platform", key))
        if abs(norm - 1.0) > 1e-6:
            warns.append(f"platform.{key} = {v.tolist()} has norm {norm:.6g}, not 1 (the lab's parser wants a unit "
                         "vector): its direction is used")
        ups[key] = (v, norm)
    unit = {key: v / norm for key, (v, norm) in ups.items()}
    if len(keys) == 2 and float(np.abs(unit["grav_ax"] - unit["gravity_axis"]).max()) > 1e-12:
        cos = float(np.clip(unit["grav_ax"] @ unit["gravity_axis"], -1.0, 1.0))
        line = js.line(("platform", "grav_ax"))
        js.fail("disagrees with platform.grav_ax" + ("" if line is None else f" (line {line})")
                + f" by {math.degrees(math.acos(cos)):.3g} deg: the file must give one gravity",
                ("platform", "gravity_axis"))
    key = keys[0]
    v, norm = ups[key]
    gravity = -G0 * v / norm  # as the 2019 reading computed it, bit for bit
    if gravity[2] > 0:
        warns.append(f"platform.{key} points down the base frame's z ({v.tolist()}), so gravity, -{G0:g} "
                     f"{key}/|{key}|, points up it: in the lab's files the axis is opposite to gravity (about +z)")
    return gravity, key_path(("platform", key))


def _pulley_frames(js: JsonText, raw_frames: np.ndarray, drive_ids: list, orthonormalise: bool) -> _Frames:
    """The robot's pulley frames from the stored ones (n, 3, 3), and the corrections.

    Each stored frame is made orthonormal (:func:`~cdprlib.io.irma.frames.orthonormal_frame`);
    a change of a component beyond ``_MAX_FRAME_CORRECTION`` is an error. With
    ``orthonormalise`` false the stored frames are kept, and must pass the robot's check.
    """
    frames = raw_frames.copy()
    max_corr, corr_at, corrections = 0.0, (drive_ids[0], _VERS[0]), []
    for c, fr in enumerate(raw_frames):
        where = ("actuator", drive_ids[c], "pulley")
        norms = np.linalg.norm(fr, axis=1)
        if not np.all(norms > 0):
            js.fail("must be a nonzero vector", where + (_VERS[int(np.argmin(norms))],))
        try:
            new = orthonormal_frame(fr)
        except ValueError:  # the norms are nonzero: vers_j is parallel to vers_k
            new = None
        if new is None:
            js.fail("is parallel to vers_k: no pulley frame", where + ("vers_j",))
        change = np.abs(new - fr)
        worst = float(change.max())
        vers = _VERS[int(np.unravel_index(np.argmax(change), change.shape)[0])]
        if worst > _MAX_FRAME_CORRECTION:
            js.fail(f"the stored pulley frame is not nearly orthonormal and right-handed: orthonormalising would "
                    f"change a component by {worst:.3g} (more than {_MAX_FRAME_CORRECTION:g})", where + (vers,))
        corrections.append(worst)
        if worst > max_corr:
            max_corr, corr_at = worst, (drive_ids[c], vers)
        if orthonormalise:
            frames[c] = new
    frame_errors = tuple(frame_error(fr) for fr in raw_frames)
    if not orthonormalise:
        for c, err in enumerate(frame_errors):
            if err > FRAME_TOLERANCE:
                js.fail(f"the stored pulley frame is orthonormal only to {err:.3g}, the robot needs "
                        f"{FRAME_TOLERANCE:g}: use orthonormalise=True", ("actuator", drive_ids[c], "pulley", "vers_k"))
        max_corr, corrections = 0.0, [0.0] * len(drive_ids)
    return _Frames(frames, frame_errors, corrections, max_corr, corr_at)


def _robot(js: JsonText, cables: _Cables, frames: np.ndarray, *, mass, com, gravity, gravity_key: str) -> Robot:
    """The :class:`~cdprlib.robot.Robot`; a value it refuses is named by its key of the configuration."""
    source = js.source
    name = (f"{Path(source).stem} (IRMA configuration {Path(source).name}, actuators "
            f"{', '.join(map(str, cables.drive_ids))})")
    try:
        return Robot(name=name, gravity=gravity, mass=mass, center_of_mass=com, d=cables.d, radius=cables.radius,
                     attachment=cables.attachment, frames=frames, source=source)
    except RobotFileError as exc:  # name the key of the configuration, not the robot file's
        origin = (tuple(gravity_key.split(".")) if exc.field == "gravity" else
                  _FIELD_ORIGIN.get(exc.field, None if exc.field is None else tuple(exc.field.split("."))))
        key = (("actuator", cables.drive_ids[exc.cable - 1]) + origin if exc.cable is not None and origin
               else origin)
        js.fail(exc.reason, key)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a

"""The robot model of a MAT file (MATLAB v5 struct ``s``) read into a :class:`~cdprlib.robot.Robot`.

:func:`read_irma_mat_robot` reads the struct's platform (mass, centre of mass, attachment
points) and pulleys (entry points, radii, frames), assumes the gravity the file does not
hold, and returns with the robot an :class:`IrmaMatRobotReport` of what it read, what it
did not use and what it assumed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from ...robot import FRAME_TOLERANCE, Robot, RobotFileError
from ..irma.errors import IrmaFormatError
from .constants import DEFAULT_GRAVITY

__all__ = ["IrmaMatRobotReport", "read_irma_mat_robot"]

_POSE_NAMES = ("x", "y", "z", "phi", "theta", "psi")


@dataclass(frozen=True, eq=False)
class IrmaMatRobotReport:
    """What :func:`read_irma_mat_robot` read, assumed and left out.

    Attributes
    ----------
    source : str
        The MAT file.
    n : int
        The number of cables (pulleys).
    read : tuple of (str, str)
        (field path, what it became in the robot).
    unused : tuple of (str, str)
        (field path, why it is not part of the robot).
    gravity_vector : tuple of float
        The gravity used, base frame, m/s^2.
    gravity_assumed : bool
        True when ``gravity`` was not given: the file holds none, and g = (0, 0, -9.81)
        m/s^2 was assumed.
    frame_errors : tuple of float
        Per pulley, how far its stored frame is from orthonormal and right-handed: the
        largest of abs(norm(v) - 1), abs(u . v) of each pair and the components of i x j - k.
    controlled : tuple of int or None
        The pose coordinates the ``DependencyVect`` marks as controlled (0..5 for
        x, y, z, phi, theta, psi), a split for :func:`cdprlib.statics.tensions`; None
        when the file has no ``DependencyVect``.
    warnings : tuple of str
        What the robot leaves out that may matter (a nonzero external force).
    """

    source: str
    n: int
    read: tuple
    unused: tuple
    gravity_vector: tuple
    gravity_assumed: bool
    frame_errors: tuple
    controlled: tuple | None
    warnings: tuple

    def lines(self) -> list[str]:
        """The report as human-readable lines."""
        g = ", ".join(f"{x:g}" for x in self.gravity_vector)
        out = [f"IRMA MAT robot {self.source}: {self.n} cables"]
        out.append(f"  gravity: ({g}) m/s^2, " + ("ASSUMED (the file holds no gravity; --gravity to change it)"
                                                  if self.gravity_assumed else "as given"))
        out.append("  pulley frames (rows i, j, k; k the swivel axis): orthonormal to "
                   + ", ".join(f"{e:.1e}" for e in self.frame_errors))
        out.append("  transmission ratios: none in the model file (the log reader takes them as options)")
        if self.controlled is not None:
            out.append("  controlled coordinates (DependencyVect): "
                       + ", ".join(_POSE_NAMES[c] for c in self.controlled)
                       + f" (split {tuple(self.controlled)} of cdprlib.statics)")
        out.append(f"  read ({len(self.read)} field(s)):")
        out += [f"    {key}: {what}" for key, what in self.read]
        out.append(f"  not used ({len(self.unused)} field(s)):")
        out += [f"    {key}: {why}" for key, why in self.unused]
        out += [f"  warning: {w}" for w in self.warnings]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict."""
        return {
            "source": self.source,
            "n": self.n,
            "read": [{"field": k, "as": w} for k, w in self.read],
            "unused": [{"field": k, "why": w} for k, w in self.unused],
            "gravity_vector": list(self.gravity_vector),
            "gravity_assumed": self.gravity_assumed,
            "frame_errors": list(self.frame_errors),
            "controlled": None if self.controlled is None else list(self.controlled),
            "transmission_ratios": None,
            "warnings": list(self.warnings),
        }


def read_irma_mat_robot(path, *, gravity=None) -> tuple[Robot, IrmaMatRobotReport]:
    """Read the robot model of a MAT file (the struct ``s``) into a robot.

    Parameters
    ----------
    path : str or path-like
        A MATLAB v5 MAT file holding the struct ``s`` (:mod:`cdprlib.io.irma2025`).
    gravity : float or array_like, shape (3,), optional
        The gravity, which the file does not hold: a number g (m/s^2, along -z of the
        base frame) or the vector (base frame, m/s^2). Default: g = 9.81 along -z,
        which the report states as an assumption.

    Returns
    -------
    robot : cdprlib.robot.Robot
        Named after the file's stem; cable i is ``Trasmission.Pulley{i}``.
    report : IrmaMatRobotReport

    Raises
    ------
    IrmaFormatError
        Naming the file and the field: not a MAT v5 file, no struct ``s``, a missing
        field, a value of the wrong shape, not finite, or that the robot refuses (a
        pulley frame that is not orthonormal, a mass out of range).
    """
    source, s = _load_struct(path)
    platform = _field(s, "EndEffector.Platform", source)
    mass = _number(_field(platform, "m", source, "EndEffector.Platform"), "EndEffector.Platform.m", source)
    com = _vector(_field(platform, "PtoG", source, "EndEffector.Platform"), "EndEffector.Platform.PtoG", source)
    points = _items(_field(platform, "points", source, "EndEffector.Platform"), "EndEffector.Platform.points", source)
    pulleys = _items(_field(s, "Trasmission.Pulley", source), "Trasmission.Pulley", source)
    if len(points) != len(pulleys):
        raise IrmaFormatError(f"{len(points)} attachment points for {len(pulleys)} pulleys",
                              source=source, field="EndEffector.Platform.points")
    attachment = np.array([_vector(p, f"EndEffector.Platform.points{{{i + 1}}}", source)
                           for i, p in enumerate(points)])
    d, radius, frames = _pulleys(pulleys, source)
    gvec, assumed = _gravity(gravity, source)
    errors = tuple(_frame_error(f) for f in frames)
    for i, e in enumerate(errors):
        if e > FRAME_TOLERANCE:
            raise IrmaFormatError(f"not orthonormal and right-handed (departure {e:.3g} > {FRAME_TOLERANCE:g})",
                                  source=source, field=f"Trasmission.Pulley{{{i + 1}}}.FixedFrame")
    try:
        robot = Robot(name=Path(source).stem or "irma-mat", gravity=float(np.linalg.norm(gvec)), mass=mass,
                      center_of_mass=com, d=d, radius=radius, attachment=attachment, frames=frames,
                      source=source, gravity_vector=gvec)
    except RobotFileError as exc:
        raise IrmaFormatError(f"the robot refuses it: {exc}", source=source) from None
    unused, warnings, controlled = _unused(s, platform, source)
    read = (("EndEffector.Platform.m", "platform.mass (kg)"),
            ("EndEffector.Platform.PtoG", "platform.center_of_mass (platform frame, m)"),
            ("EndEffector.Platform.points{i}", "cable i: attachment (platform frame, m)"),
            ("Trasmission.Pulley{i}.CableEnterPosition", "cable i: d (base frame, m)"),
            ("Trasmission.Pulley{i}.r", "cable i: radius (m)"),
            ("Trasmission.Pulley{i}.FixedFrame{1,2,3}", "cable i: pulley frame rows i, j, k (k the swivel axis)"))
    report = IrmaMatRobotReport(source=source, n=robot.n, read=read, unused=unused,
                                gravity_vector=tuple(float(x) for x in gvec), gravity_assumed=assumed,
                                frame_errors=errors, controlled=controlled, warnings=warnings)
    return robot, report


def _load_struct(path):
    """(source, the struct ``s``) of the MAT file, or IrmaFormatError."""
    # scipy is imported here, not at the top: the rest of cdprlib.io needs only numpy.
    import scipy.io

    source = os.fspath(path)
    if not Path(source).exists():
        raise IrmaFormatError("file does not exist", source=source)
    if Path(source).is_dir():
        raise IrmaFormatError("is a directory, not a MAT file", source=source)
    try:
        data = scipy.io.loadmat(source, simplify_cells=True)  # structs as dicts, struct arrays as lists
    except NotImplementedError:
        raise IrmaFormatError("a MAT v7.3 (HDF5) file: only MAT v5 is read", source=source) from None
    except Exception as exc:  # scipy raises ValueError, TypeError, MatReadError... for what is not a MAT file
        raise IrmaFormatError(f"not a MAT v5 file ({type(exc).__name__}: {exc})", source=source) from None
    if not isinstance(data.get("s"), dict):
        names = sorted(k for k in data if not k.startswith("__"))
        raise IrmaFormatError(f"no struct 's' (variables: {', '.join(names) or 'none'})", source=source, field="s")
    return source, data["s"]


def _field(obj, dotted: str, source: str, parent: str | None = None):
    """The field ``dotted`` (``"a.b"``) of a MATLAB struct; IrmaFormatError naming its full path if missing."""
    path = parent or "s"
    for name in dotted.split("."):
        full = f"{path}.{name}" if path != "s" or parent else name
        if not isinstance(obj, dict) or name not in obj:
            raise IrmaFormatError("missing", source=source, field=full)
        obj, path = obj[name], full
    return obj


def _number(value, field: str, source: str) -> float:
    a = np.asarray(value)
    if a.size != 1 or a.dtype.kind not in "biuf":
        raise IrmaFormatError(f"must be a number, got {_describe(a)}", source=source, field=field)
    x = float(a.reshape(-1)[0])
    if not np.isfinite(x):
        raise IrmaFormatError(f"must be finite, got {x!r}", source=source, field=field)
    return x


def _vector(value, field: str, source: str) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype.kind not in "biuf" or a.size != 3 or sum(k > 1 for k in a.shape) > 1:
        raise IrmaFormatError(f"must be a vector of 3 numbers, got {_describe(a)}", source=source, field=field)
    v = a.astype(np.float64).reshape(3)
    if not np.isfinite(v).all():
        raise IrmaFormatError(f"must be finite, got {v.tolist()}", source=source, field=field)
    return v


def _describe(a: np.ndarray) -> str:
    return f"shape {a.shape} of {a.dtype}" if a.dtype.kind != "O" else f"a cell/struct of shape {a.shape}"


def _items(value, field: str, source: str) -> list:
    """The elements of a cell or struct array (one element squeezed to itself), or of an n x 3 matrix's rows."""
    if isinstance(value, (list, tuple)):
        items = list(value)
    elif isinstance(value, np.ndarray) and value.dtype.kind == "O":
        items = list(value.reshape(-1))
    elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf" and value.ndim == 2 and value.shape[1] == 3:
        items = list(value)
    elif isinstance(value, dict) or (isinstance(value, np.ndarray) and value.shape == (3,)):
        items = [value]
    else:
        raise IrmaFormatError(f"must be a cell or struct array, got {_describe(np.asarray(value))}",
                              source=source, field=field)
    if not items:
        raise IrmaFormatError("is empty", source=source, field=field)
    return items


def _pulleys(pulleys: list, source: str):
    """d (n, 3), radius (n,), frames (n, 3, 3) of the pulley structs."""
    d, radius, frames = [], [], []
    for i, p in enumerate(pulleys):
        where = f"Trasmission.Pulley{{{i + 1}}}"
        d.append(_vector(_field(p, "CableEnterPosition", source, where), where + ".CableEnterPosition", source))
        radius.append(_number(_field(p, "r", source, where), where + ".r", source))
        rows = _items(_field(p, "FixedFrame", source, where), where + ".FixedFrame", source)
        if len(rows) != 3:
            raise IrmaFormatError(f"must hold 3 vectors (i, j, k), got {len(rows)}", source=source,
                                  field=where + ".FixedFrame")
        frames.append([_vector(r, f"{where}.FixedFrame{{{k + 1}}}", source) for k, r in enumerate(rows)])
    return np.array(d), np.array(radius), np.array(frames)


def _frame_error(f: np.ndarray) -> float:
    """The departure of rows i, j, k from an orthonormal right-handed frame (see the report)."""
    norms = np.abs(np.linalg.norm(f, axis=1) - 1.0)
    dots = np.abs([f[0] @ f[1], f[0] @ f[2], f[1] @ f[2]])
    hand = np.abs(np.cross(f[0], f[1]) - f[2])
    return float(max(norms.max(), dots.max(), hand.max()))


def _gravity(gravity, source: str) -> tuple[np.ndarray, bool]:
    """(gravity vector, whether it was assumed)."""
    if gravity is None:
        return np.array([0.0, 0.0, -DEFAULT_GRAVITY]), True
    if isinstance(gravity, Real) and not isinstance(gravity, bool):
        g = float(gravity)
        if not np.isfinite(g) or g <= 0:
            raise IrmaFormatError(f"gravity must be a finite number > 0 (m/s^2 along -z), got {g!r}", source=source)
        return np.array([0.0, 0.0, -g]), False
    v = np.asarray(gravity, dtype=np.float64)
    if v.shape != (3,) or not np.isfinite(v).all() or not np.linalg.norm(v) > 0:
        raise IrmaFormatError(f"gravity must be a number or a nonzero finite 3-vector, got {v.tolist()}",
                              source=source)
    return v.copy(), False


def _unused(s, platform, source: str):
    """(unused fields with why, warnings, controlled coordinates) of the struct."""
    unused, warnings, controlled = [], [], None
    if "InertialMatrix" in platform:
        unused.append(("EndEffector.Platform.InertialMatrix", "the model is static (no inertia needed)"))
    if "DependencyVect" in s:
        dep = np.asarray(s["DependencyVect"]).reshape(-1)
        if dep.size == 6 and dep.dtype.kind in "biuf" and set(np.unique(dep)) <= {0, 1}:
            controlled = tuple(int(c) for c in np.flatnonzero(dep))
        unused.append(("DependencyVect", f"{dep.tolist()}: the controlled pose coordinates, not part of the robot "
                       "(kept in the report as 'controlled')"))
    for name in ("GlobalForces", "LocalForces", "GlobalMoments"):
        if name not in s:
            continue
        values = _numbers_in(s[name])
        nonzero = values.size and np.any(values != 0)
        unused.append((name, "external loads are not in the model" + (" (NONZERO)" if nonzero else " (all zero)")))
        if nonzero:
            warnings.append(f"{name} holds nonzero values, which the robot leaves out")
    for name in ("Trasmission.Winch", "Trasmission.Cable"):
        parent, _, leaf = name.partition(".")
        if isinstance(s.get(parent), dict) and leaf in s[parent]:
            unused.append((name, "ids only (the cables are in the pulleys' order)"))
    return tuple(unused), tuple(warnings), controlled


def _numbers_in(obj) -> np.ndarray:
    """Every number in a nested struct/cell/array, flattened."""
    if isinstance(obj, dict):
        obj = list(obj.values())
    if isinstance(obj, (list, tuple)):
        parts = [_numbers_in(x) for x in obj]
        return np.concatenate(parts) if parts else np.zeros(0)
    a = np.asarray(obj)
    if a.dtype.kind == "O":
        parts = [_numbers_in(x) for x in a.reshape(-1)]
        return np.concatenate(parts) if parts else np.zeros(0)
    return a.astype(np.float64).reshape(-1) if a.dtype.kind in "biuf" else np.zeros(0)

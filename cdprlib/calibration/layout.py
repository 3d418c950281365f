r"""The layout of Eq. (21): which rows a set has, which shared unknowns there are, and X of Eq. (20).

Each measurement set k = 1..lam contributes m rows, the measurement blocks of the chosen
sensors in the order of :data:`cdprlib.calibration.blocks.MEASUREMENTS` (swivel, length,
equilibrium, accelerometer, tension), and 6 unknowns, its pose p_k. The *shared* unknowns
s come first: sigma^0 (n, with the swivel encoders), l^0 (n, with the winch encoders), then
each estimated parameter group. So

.. math:: X = [s; p_1; \dots; p_\lambda], \qquad
          s = [\sigma^0; l^0] \text{ for the paper's sensors (Eq. 20)},

ns + 6 lam unknowns for lam m equations (:class:`Layout`: the slices of each row kind and
each shared group, pack and split). For the paper's sensors m = 6 + n, ns = 2n.

References: [IMC19]_, Eqs. (20)-(21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .blocks import GROUPS, MEASUREMENTS, PARAMETER_GROUPS, REFUSED_GROUPS, SENSORS, offset_pattern

__all__ = ["Layout", "make_layout", "check_sensors", "check_estimate", "pack_unknowns", "truth_x",
           "equation_count", "count_sentence"]


def pack_unknowns(sigma0, l0, poses) -> np.ndarray:
    """X = [sigma^0; l^0; p_1; ...; p_lam] of Eq. (20), shape (2n + 6 lam,), the paper's layout.

    sigma0, l0 : (n,) rad, m; poses : (lam, 6) p_1..p_lam (not p0). :meth:`Layout.split` undoes it.
    """
    return np.concatenate([np.asarray(sigma0, float).ravel(), np.asarray(l0, float).ravel(),
                           np.asarray(poses, float).ravel()])


def truth_x(acq) -> np.ndarray:
    """The true unknowns X = [sigma^0; l^0; p_1; ...; p_lam] of an acquisition (Eq. 20), (2n + 6 lam,).

    acq : :class:`cdprlib.acquisition.Acquisition` (its true sigma0, l0 and poses).
    """
    return pack_unknowns(acq.sigma0, acq.l0, acq.poses[1:])


@dataclass(frozen=True)
class Layout:
    """The rows of a set and the unknowns of Eq. (21) for a choice of sensors and groups.

    Attributes
    ----------
    n, lam : cables and measurement sets.
    sensors, estimate : the sensors (canonical order) and the estimated groups.
    row_slices : dict kind -> slice of the m rows of a set (the equilibrium always).
    shared_slices : dict name -> slice of the ns shared unknowns (``"sigma0"``, ``"l0"``, groups).
    m, ns : rows per set and shared unknowns.
    """

    n: int
    lam: int
    sensors: tuple
    estimate: tuple
    row_slices: dict
    shared_slices: dict
    m: int
    ns: int

    @property
    def size(self) -> int:
        """The number of unknowns, ns + 6 lam."""
        return self.ns + 6 * self.lam

    @property
    def rows(self) -> int:
        """The number of residual rows, lam m."""
        return self.lam * self.m

    @property
    def kinematic(self) -> bool:
        """Whether an estimated group changes the robot's geometry (then A depends on the point)."""
        return any(GROUPS[g].KINEMATIC for g in self.estimate)

    @property
    def constant_shared(self) -> bool:
        """Whether the shared block A of Eq. (22) is the same at every point: no estimated group
        changes the geometry or has columns that depend on the point."""
        return not any(GROUPS[g].KINEMATIC or GROUPS[g].POINT_COLUMNS for g in self.estimate)

    @property
    def pointwise(self) -> tuple:
        """The estimated groups whose values the pose blocks depend on (``POINT_COLUMNS``)."""
        return tuple(g for g in self.estimate if GROUPS[g].POINT_COLUMNS)

    @property
    def paper(self) -> bool:
        """The paper's block set: swivel + length (+ equilibrium), nothing estimated."""
        return self.sensors == ("swivel", "length") and not self.estimate

    def split(self, x):
        """x (..., ns + 6 lam) -> (s (..., ns), P (..., lam, 6)), views."""
        x = np.asarray(x, dtype=float)
        return x[..., : self.ns], x[..., self.ns:].reshape(x.shape[:-1] + (self.lam, 6))

    def join(self, s, P) -> np.ndarray:
        """(s (ns,), P (lam, 6)) -> x (ns + 6 lam,), the inverse of :meth:`split`."""
        return np.concatenate([np.asarray(s, float).ravel(), np.asarray(P, float).ravel()])

    def shared(self, s) -> dict:
        """The shared unknowns s (..., ns) by name (views)."""
        s = np.asarray(s, float)
        return {name: s[..., sl] for name, sl in self.shared_slices.items()}

    def pack_shared(self, sigma0=None, l0=None, offsets=None, **groups) -> np.ndarray:
        """s (ns,) from sigma0, l0 (n,), the other blocks' offsets (``offsets``: name -> value,
        e.g. ``{"yaw0": [0.1]}``; zero where not given) and the groups (by name with ``_`` for
        ``-``, e.g. ``winch_scale=``; their nominal values where not given)."""
        offsets = {MEASUREMENTS[k].OFFSET: np.zeros(offset_pattern(k, self.n).shape[1])
                   for k in self.sensors if MEASUREMENTS[k].OFFSET not in (None, "sigma0", "l0")} | dict(offsets or {})
        s = np.empty(self.ns)
        for name, sl in self.shared_slices.items():
            if name == "sigma0":
                v = sigma0
            elif name == "l0":
                v = l0
            elif name in offsets:
                v = offsets[name]
            else:
                v = groups.get(name.replace("-", "_"))
                v = GROUPS[name].nominal(self.n) if v is None else v
            s[sl] = np.asarray(v, float).ravel()
        return s

    def row_names(self) -> list[str]:
        """The names of the m rows of a set (``dsigma_1``, ``dl_1``, ``F3_1``, ``acc_x``, ``T_1``, ...)."""
        return [name for kind in self.row_slices for name in MEASUREMENTS[kind].row_names(self.n)]


def make_layout(n: int, lam: int, sensors, estimate=()) -> Layout:
    """The :class:`Layout` of checked ``sensors`` and ``estimate`` (:func:`check_sensors`, :func:`check_estimate`)."""
    sensors = check_sensors(sensors)
    estimate = check_estimate(estimate, sensors)
    row_slices, j = {}, 0
    for kind, block in MEASUREMENTS.items():
        if kind == "equilibrium" or kind in sensors:
            row_slices[kind] = slice(j, j + block.rows(n))
            j += block.rows(n)
    shared = [(MEASUREMENTS[kind].OFFSET, offset_pattern(kind, n).shape[1]) for kind in sensors
              if MEASUREMENTS[kind].OFFSET]
    shared += [(g, GROUPS[g].size(n)) for g in estimate]
    shared_slices, ns = {}, 0
    for name, size in shared:
        shared_slices[name] = slice(ns, ns + size)
        ns += size
    return Layout(n=n, lam=lam, sensors=sensors, estimate=estimate, row_slices=row_slices,
                  shared_slices=shared_slices, m=j, ns=ns)


def _names(value, what: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        value = [x for x in value.replace(",", " ").split() if x]
    try:
        names = tuple(value)
    except TypeError:
        raise ValueError(f"{what} must be a sequence of names, got {value!r}") from None
    for x in names:
        if not isinstance(x, str):
            raise ValueError(f"{what} must be names (strings), got {x!r}")
    return names


def check_sensors(sensors) -> tuple[str, ...]:
    """The sensor names in canonical order (:data:`cdprlib.calibration.blocks.SENSORS`);
    ValueError for an unknown or repeated one.

    ``sensors`` : a sequence of names or a comma/space separated string. The equilibrium
    condition is not a sensor (always used); ``"equilibrium"`` is accepted and dropped.
    """
    names = [x for x in _names(sensors, "sensors") if x != "equilibrium"]
    for x in names:
        if x not in SENSORS:
            raise ValueError(f"unknown sensor {x!r}: the sensors are {', '.join(SENSORS)}")
        if names.count(x) > 1:
            raise ValueError(f"sensor {x!r} is given twice")
    if not ("swivel" in names or "length" in names):
        raise ValueError("the sensors must include the swivel encoders ('swivel') or the winch encoders "
                         "('length'): the calibration is made of their increments (Eqs. 18-19)")
    return tuple(x for x in SENSORS if x in names)


def check_estimate(estimate, sensors) -> tuple[str, ...]:
    """The parameter groups in canonical order (:data:`cdprlib.calibration.blocks.GROUPS`);
    ValueError with the reason for an unknown, repeated or refused group, or one whose sensor is missing."""
    names = list(_names(estimate, "estimate"))
    for x in names:
        if x in REFUSED_GROUPS:
            raise ValueError(f"cannot estimate {x!r}: {REFUSED_GROUPS[x]}")
        if x not in PARAMETER_GROUPS:
            raise ValueError(f"unknown parameter group {x!r}: the groups are {', '.join(PARAMETER_GROUPS)}")
        if names.count(x) > 1:
            raise ValueError(f"parameter group {x!r} is given twice")
    for x in names:
        GROUPS[x].check(sensors)
    return tuple(x for x in GROUPS if x in names)


def equation_count(n: int, lam: int, sensors, estimate=()) -> dict:
    """The count of equations and unknowns of Eq. (21) for a choice of sensors and groups.

    Per set: each block's independent equations (``equations(n)`` of its module: n for the
    swivel, length and tension rows, 6 - n for the equilibrium, 2 for the accelerometer's 3
    rows, since ||f|| = ||g||). Unknowns: 6 per set and the shared ones. Returns
    ``{"per_set", "equations", "unknowns", "shared", "min_lambda", "enough"}``
    (``min_lambda`` None when no lam is enough).
    """
    sensors = tuple(sensors)
    per = MEASUREMENTS["equilibrium"].equations(n) + sum(MEASUREMENTS[x].equations(n) for x in sensors)
    shared = (sum(offset_pattern(x, n).shape[1] for x in sensors if MEASUREMENTS[x].OFFSET)
              + sum(GROUPS[g].size(n) for g in estimate))
    eqs, unk = lam * per, 6 * lam + shared
    min_lam = None if per <= 6 else max(1, math.ceil(shared / (per - 6)))
    return {"per_set": per, "equations": eqs, "unknowns": unk, "shared": shared, "min_lambda": min_lam,
            "enough": eqs >= unk}


def count_sentence(n: int, lam: int, sensors, estimate=()) -> str:
    """Why a choice fails the count (:func:`equation_count`), one sentence."""
    c = equation_count(n, lam, sensors, estimate)
    what = " + ".join(["equilibrium"] + list(sensors)) + (f", estimating {', '.join(estimate)}" if estimate else "")
    text = (f"not identifiable: with {what}, Eq. (21) has {c['equations']} equations ({c['per_set']} per set: "
            f"6 - n = {6 - n} equilibrium rows" + "".join(
                f", {MEASUREMENTS[x].equations(n)} {x}" for x in sensors)
            + f") for {c['unknowns']} unknowns (6 per set and {c['shared']} shared) at lam = {lam}")
    if c["min_lambda"] is None:
        text += "; no number of sets is enough: each set brings at most as many equations as pose unknowns"
    else:
        text += f"; it needs lam >= {c['min_lambda']}"
    return text

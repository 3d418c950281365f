"""The checks of a controller log: static drives, slack cables, operating modes, near-duplicate
equilibria, and the encoders' conversion against the configuration.

Each check takes the log's values as (m, n) arrays, one row per logged equilibrium ``e``
(time order) and one column per cable, and names what it finds by the row ``k`` of the
imported log that holds it (``row_of(e)``, :func:`~cdprlib.io.irma.constants.log_row`).

**The units of the transmission ratios.** The lab's files store the pulley encoder's
ratio in turns per count (the 2019 layout: 2^-18 for an 18-bit encoder) or in rad per
count (the later layout: 2 pi 2^-18 = 2.39684e-05), under the same key. The log tells
them apart: it holds both the pulley counts and the controller's angle in rad, and the
slope of one against the other is the ratio in rad per count. Each stored ratio is read
in the unit of :data:`PULLEY_UNITS` (of :data:`WINCH_UNITS` for the winch, whose ratio is
m per count in both layouts) closest to that slope (by their ratio); without a slope (the
counts never moved) a pulley ratio is read by its value (:func:`stored_pulley_unit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .constants import TENSION_UNIT, TORQUE_CONTROL

__all__ = [
    "NearDuplicate",
    "RatioCheck",
    "UnsettledSet",
    "SlackCable",
    "PULLEY_UNITS",
    "WINCH_UNITS",
    "stored_pulley_unit",
    "slope",
    "geometry_warnings",
    "speed_check",
    "unsettled_sets",
    "slack_cables",
    "mode_check",
    "near_duplicates",
    "controller_ratios",
    "ratio_checks",
]

#: A torque change smaller than this (per mille) between two equilibria is no step.
_TORQUE_STEP = 10.0
#: A log/config conversion that differs by more than this (relative) is a warning.
_RATIO_WARN = 1e-3
#: The units a stored pulley ratio may be in, and the factor that makes it rad per count.
PULLEY_UNITS = (("turn per count", 2 * math.pi), ("rad per count", 1.0))
#: The units a stored winch ratio may be in, and the factor that makes it m per count.
WINCH_UNITS = (("m per count", 1.0), ("mm per count", 1e-3))
#: The most flags a warning lists (the report's lines list them all).
_LISTED = 8


@dataclass(frozen=True)
class NearDuplicate:
    """An equilibrium that repeats the one before it, within the tolerances.

    Attributes
    ----------
    k : int
        The row of the log :func:`~cdprlib.io.irma.read_irma_log` returns; it nearly repeats row ``k - 1``.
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
        The row of the largest mismatch (a row of the log :func:`~cdprlib.io.irma.read_irma_log` returns).
    fit_residual : float or None
        The largest ``|Delta q - Delta counts * log_ratio|``: the logged values' own rounding.
    stored_factor : float or None
        ``log_ratio`` over the ratio as stored in the file (for the pulley: about 2 pi when
        the stored ratio is turns per count, about 1 when it is rad per count).
    stored_unit : str
        The unit the stored ratio was read in (one of :data:`PULLEY_UNITS` or
        :data:`WINCH_UNITS`): ``config_ratio`` is the stored ratio times its factor.
    unit_from : str
        How that unit was chosen: ``"the log"`` (the closest to ``log_ratio``), ``"the
        value"`` (no slope; a pulley ratio whose counts per turn is a whole number in that
        unit) or ``"assumed"`` (no slope, and the first unit of the list).
    actuator : int or None
        The configuration's actuator (index in its ``actuator`` list) that the drive was
        matched to (the drive id itself unless the ids were matched in order).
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
    stored_unit: str = ""
    unit_from: str = ""
    actuator: int | None = None


@dataclass(frozen=True)
class UnsettledSet:
    """A set recorded while a drive was still moving (``|motor speed|`` above the limit).

    Attributes
    ----------
    k : int
        The row of the log :func:`~cdprlib.io.irma.read_irma_log` returns.
    equilibrium : int
        The logged equilibrium ``e`` (0 = the first logged).
    cable : int
        The cable, 1..n (the log's column ``T_<cable>``).
    drive_id : int
        Its drive.
    line : int
        The line of the controller log.
    speed : float
        ``|motor speed|``, counts/s, as logged.
    cable_speed : float or None
        The cable's speed, mm/s: ``speed`` times the winch ratio (the controller's, from
        the log's slope; else the configuration's); None when neither is known. The log
        holds no pulley speed, so no swivel speed is given.
    """

    k: int
    equilibrium: int
    cable: int
    drive_id: int
    line: int
    speed: float
    cable_speed: float | None

    def text(self) -> str:
        """The flag's text: ``cable=2 drive=4 speed=8.41 mm/s (142747 counts/s)``."""
        mm = "" if self.cable_speed is None else f"speed={self.cable_speed:.3g} mm/s "
        return f"cable={self.cable} drive={self.drive_id} {mm}({self.speed:.6g} counts/s)"


@dataclass(frozen=True)
class SlackCable:
    """A cable whose logged motor torque pushes or is near zero at a set.

    In the lab's log a negative torque pulls the cable (the 2019 run holds -76 to -442
    per mille); a torque ``>= 0`` pushes, one in ``(-threshold, 0)`` barely pulls: either
    way the cable may be slack, which the model (cables that pull) does not describe.

    Attributes
    ----------
    k, equilibrium, cable, drive_id, line : int
        As for :class:`UnsettledSet`.
    torque : float
        The logged motor torque, per mille of the rated torque.
    pushing : bool
        Whether ``torque >= 0``.
    threshold : float
        The smallest pull that is not near zero, per mille.
    """

    k: int
    equilibrium: int
    cable: int
    drive_id: int
    line: int
    torque: float
    pushing: bool
    threshold: float

    def text(self) -> str:
        """The flag's text: ``cable=3 drive=6 torque=4 permille_rated_torque: pushes``."""
        why = "pushes" if self.pushing else f"near zero (pulls less than {self.threshold:g})"
        return f"cable={self.cable} drive={self.drive_id} torque={self.torque:g} {TENSION_UNIT}: {why}"


def stored_pulley_unit(ratio: float) -> str | None:
    """The unit of a stored pulley ratio by its value: ``"turn per count"`` when ``1 / ratio``
    is a whole number of counts (>= 2), ``"rad per count"`` when ``2 pi / ratio`` is (to
    1e-9 relative), else None (the log must tell)."""
    for unit, factor in PULLEY_UNITS:
        per_turn = 2 * math.pi / (ratio * factor)
        if per_turn >= 2 and abs(per_turn - round(per_turn)) <= 1e-9 * per_turn:
            return unit
    return None


def slope(dc: np.ndarray, dq: np.ndarray) -> float | None:
    """Least-squares slope through the origin of ``dq`` against ``dc`` (both (m,)), or None when ``dc`` is all 0."""
    den = float(dc @ dc)
    return None if den == 0 else float(dc @ dq) / den


def geometry_warnings(cfg_robot, robot) -> list[str]:
    """A warning when ``robot`` is not the geometry of the configuration's robot ``cfg_robot`` (same n)."""
    diff = max(float(np.abs(getattr(cfg_robot, a) - getattr(robot, a)).max())
               for a in ("d", "attachment", "radius", "frames"))
    if diff > 1e-9:
        return [f"the robot {robot.source or robot.name} is not the configuration's geometry (a value "
                f"differs by {diff:.3g}): is it the robot of this log?"]
    return []


def speed_check(speed: np.ndarray, ids: list, line_of: np.ndarray, row_of: Callable[[int], int]) -> tuple[float, tuple]:
    """The largest ``|motor speed|`` (counts/s) of ``speed`` (m, n), and where it is.

    Returns
    -------
    max_speed : float
        counts/s.
    at : tuple (int, int, int)
        Its row k, drive id and line (``line_of`` (m, n): the file line of each value).
    """
    e, i = np.unravel_index(int(np.argmax(np.abs(speed))), speed.shape)
    return float(abs(speed[e, i])), (row_of(int(e)), ids[int(i)], int(line_of[e, i]))


def unsettled_sets(speed: np.ndarray, ids: list, line_of: np.ndarray, row_of: Callable[[int], int],
                   speed_limit: float, m_per_count) -> tuple[tuple, list[str]]:
    """Every set and cable whose ``|motor speed|`` is above ``speed_limit`` (counts/s).

    Parameters
    ----------
    speed : ndarray, shape (m, n)
        The motor speeds as logged, counts/s.
    ids : list of int
        The drive of each cable.
    line_of : ndarray, shape (m, n)
        The file line of each value.
    row_of : callable
        Logged equilibrium e -> row k of the imported log.
    speed_limit : float
        counts/s.
    m_per_count : sequence of float or None
        Per cable, the winch ratio that makes the speed a cable speed (None: not known).

    Returns
    -------
    unsettled : tuple of UnsettledSet
        In time order, then cable order.
    warnings : list of str
    """
    found = []
    for e, i in zip(*np.nonzero(np.abs(speed) > speed_limit)):
        e, i = int(e), int(i)
        v, r = float(abs(speed[e, i])), m_per_count[i]
        found.append(UnsettledSet(k=row_of(e), equilibrium=e, cable=i + 1, drive_id=ids[i], line=int(line_of[e, i]),
                                  speed=v, cable_speed=None if r is None else 1e3 * v * abs(r)))
    warns = []
    if found:
        listed = "; ".join(f"k = {u.k} cable {u.cable} (drive {u.drive_id}) "
                           + (f"{u.speed:.6g} counts/s" if u.cable_speed is None else f"{u.cable_speed:.3g} mm/s")
                           for u in found[:_LISTED])
        warns.append(f"{len(found)} unsettled reading(s): a drive moved faster than {speed_limit:.6g} counts/s when "
                     f"the set was recorded (the model is static): {listed}" + ("; ..." if len(found) > _LISTED else ""))
    return tuple(found), warns


def slack_cables(torque: np.ndarray, ids: list, line_of: np.ndarray, row_of: Callable[[int], int],
                 threshold: float) -> tuple[tuple, list[str]]:
    """Every set and cable whose motor torque pushes (``>= 0``) or pulls less than ``threshold`` (per mille).

    ``torque`` (m, n) as logged, negative pulling; the other arguments as for
    :func:`unsettled_sets`. Returns the :class:`SlackCable` findings (time order, then
    cable order) and the warnings (one more when every torque is positive: the other sign
    convention?).
    """
    found = [SlackCable(k=row_of(int(e)), equilibrium=int(e), cable=int(i) + 1, drive_id=ids[int(i)],
                        line=int(line_of[e, i]), torque=float(torque[e, i]), pushing=bool(torque[e, i] >= 0),
                        threshold=float(threshold))
             for e, i in zip(*np.nonzero(torque > -threshold))]
    warns = []
    if found:
        listed = "; ".join(f"k = {c.k} cable {c.cable} (drive {c.drive_id}) {c.torque:g}"
                           f" ({'pushes' if c.pushing else 'near zero'})" for c in found[:_LISTED])
        warns.append(f"{len(found)} slack cable reading(s): a motor torque that pushes (>= 0; negative pulls) or "
                     f"pulls less than {threshold:g} per mille (the model's cables pull): {listed}"
                     + ("; ..." if len(found) > _LISTED else ""))
    if torque.size and np.all(torque > 0):
        warns.append("every motor torque is positive: with negative pulling (the lab's 2019 log) every cable pushes; "
                     "does this controller sign its torques the other way?")
    return tuple(found), warns


def mode_check(modes: np.ndarray, states: np.ndarray) -> tuple[tuple, tuple, list[str]]:
    """The operating modes and state words found (sorted), and a warning unless all are torque control."""
    found_modes = tuple(sorted({int(x) for x in modes.ravel()}))
    found_states = tuple(sorted({int(x) for x in states.ravel()}))
    warns = []
    if found_modes != (TORQUE_CONTROL,):
        warns.append(f"operating modes {list(found_modes)}: not all torque control ({TORQUE_CONTROL})")
    return found_modes, found_states, warns


def near_duplicates(length: np.ndarray, angle: np.ndarray, torque: np.ndarray, ids: list,
                    row_of: Callable[[int], int], tolerance: tuple[float, float]) -> tuple[list, list[str]]:
    """The logged equilibria that repeat the one before within ``tolerance`` (m, rad).

    Parameters
    ----------
    length, angle, torque : ndarray, shape (m, n)
        Cable lengths (m), pulley angles (rad) and motor torques (per mille) of the logged
        equilibria, time order.
    ids : list of int
        The drive of each cable.
    row_of : callable
        Logged equilibrium e -> row k of the imported log.
    tolerance : (float, float)
        Cable length (m) and pulley angle (rad).

    Returns
    -------
    near : list of NearDuplicate
    warnings : list of str
    """
    tol_l, tol_a = tolerance
    near = []
    for e in range(1, len(length)):
        step_l = float(np.abs(length[e] - length[e - 1]).max())
        step_a = float(np.abs(angle[e] - angle[e - 1]).max())
        if step_l <= tol_l and step_a <= tol_a:
            dT = np.abs(torque[e]) - np.abs(torque[e - 1])
            i = int(np.argmax(np.abs(dT)))
            step = "none" if abs(dT[i]) < _TORQUE_STEP else f"drive {ids[i]} {'up' if dT[i] > 0 else 'down'}"
            near.append(NearDuplicate(k=row_of(e), equilibrium=e, max_dl=step_l, max_dsigma=step_a, step=step))
    warns = []
    if near:
        warns.append(f"{len(near)} of {len(length) - 1} logged equilibria nearly repeat the one before (friction "
                     "kept the platform in place): they add little information")
    return near, warns


def controller_ratios(dc: np.ndarray, dl: np.ndarray, da: np.ndarray, dsigma: np.ndarray) -> tuple:
    """Per cable, the controller's conversion as the log shows it: (m per motor count, rad per pulley count).

    ``dc``, ``da`` (m, n): the motor and pulley count increments; ``dl`` (m), ``dsigma``
    (rad), (m, n): the increments the controller logged. Least-squares slopes; None for a
    cable whose counts never moved.
    """
    return tuple((slope(dc[:, i], dl[:, i]), slope(da[:, i], dsigma[:, i])) for i in range(dc.shape[1]))


def _stored_unit(stored: float, r_log: float | None, units: tuple, fallback: str | None) -> tuple[str, float, str]:
    """(unit, factor, how chosen) of a stored ratio: the unit of ``units`` whose factor times
    ``stored`` is closest to the log's slope ``r_log`` (by their ratio), else ``fallback``, else the first."""
    if r_log is not None and r_log != 0:
        unit, factor = min(units, key=lambda u: abs(math.log(abs(r_log) / (stored * u[1]))))
        return unit, factor, "the log"
    factors = dict(units)
    if fallback is not None:
        return fallback, factors[fallback], "the value"
    return units[0][0], units[0][1], "assumed"


def _ratio_check(drive: int, actuator: int, quantity: str, dcount: np.ndarray, dq: np.ndarray, stored: float,
                 units: tuple, row_of: Callable[[int], int]) -> RatioCheck:
    """One drive's conversion of one quantity: ``dq`` (m,) against ``dcount`` (m,) times the stored ratio in its unit."""
    r_log = slope(dcount, dq)
    fallback = stored_pulley_unit(stored) if units is PULLEY_UNITS else None
    unit, factor, unit_from = _stored_unit(stored, r_log, units, fallback)
    r_cfg = stored * factor
    mis = np.abs(dq - dcount * r_cfg)
    e = int(np.argmax(mis))
    rel_mis = 0.0 if mis[e] == 0 else float(mis[e] / abs(dq[e])) if dq[e] != 0 else math.inf
    return RatioCheck(
        drive_id=drive, quantity=quantity, config_ratio=r_cfg, log_ratio=r_log,
        relative_difference=None if r_log is None else r_log / r_cfg - 1.0,
        max_mismatch=float(mis[e]), relative_mismatch=rel_mis, at_k=row_of(e),
        fit_residual=None if r_log is None else float(np.abs(dq - dcount * r_log).max()),
        stored_factor=None if r_log is None else r_log / stored, stored_unit=unit, unit_from=unit_from,
        actuator=actuator)


def ratio_checks(cfg_report, ids: list, actuators: list, dc: np.ndarray, dl: np.ndarray, da: np.ndarray,
                 dsigma: np.ndarray, row_of: Callable[[int], int]) -> tuple[tuple, list[str]]:
    """The log's conversions against the configuration's transmission ratios.

    Parameters
    ----------
    cfg_report : IrmaRobotReport
        The configuration's report (its active actuators and their ratios).
    ids : list of int
        The drive of each cable (the log's ids).
    actuators : list of int
        The configuration's active actuator (index in its ``actuator`` list) of each
        cable: the drive id itself, or the actuator it was matched to.
    dc, dl, da, dsigma : ndarray, shape (m, n)
        Motor counts, cable lengths (m), pulley counts, pulley angles (rad), relative to
        the first logged equilibrium.
    row_of : callable
        Logged equilibrium e -> row k of the imported log.

    Returns
    -------
    checks : tuple of RatioCheck
        Per cable, the cable length (winch ratio, read in one of :data:`WINCH_UNITS`) and
        the pulley angle (pulley ratio, in one of :data:`PULLEY_UNITS`: the one the log
        shows, see the module docstring).
    warnings : list of str
        A conversion that differs from the configuration's by more than 0.1 %.
    """
    checks, warns = [], []
    cfg_ids = list(cfg_report.drive_ids)
    for i, (d, a) in enumerate(zip(ids, actuators)):
        j = cfg_ids.index(a)
        for quantity, dcount, dq, stored, units in (
                ("cable length", dc[:, i], dl[:, i], cfg_report.winch_ratio[j], WINCH_UNITS),
                ("pulley angle", da[:, i], dsigma[:, i], cfg_report.pulley_ratio[j], PULLEY_UNITS)):
            rc = _ratio_check(d, a, quantity, dcount, dq, stored, units, row_of)
            checks.append(rc)
            r_log, r_cfg = rc.log_ratio, rc.config_ratio
            if r_log is not None and abs(r_log / r_cfg - 1.0) > _RATIO_WARN:
                warns.append(f"drive {d} {quantity}: the controller converted counts with {r_log:.6g} per count, "
                             f"the configuration says {r_cfg:.6g} ({100 * (r_log / r_cfg - 1):+.2f} %); the log's "
                             "values are the controller's")
    return tuple(checks), warns

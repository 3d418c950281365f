"""The checks of a controller log: static drives, operating modes, near-duplicate equilibria,
and the encoders' conversion against the configuration.

Each check takes the log's values as (m, n) arrays, one row per logged equilibrium ``e``
(time order) and one column per cable, and names what it finds by the row ``k`` of the
imported log that holds it (``row_of(e)``, :func:`~cdprlib.io.irma.constants.log_row`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .constants import TORQUE_CONTROL
from .errors import IrmaFormatError

__all__ = [
    "NearDuplicate",
    "RatioCheck",
    "PULLEY_UNITS",
    "stored_pulley_unit",
    "slope",
    "geometry_warnings",
    "speed_check",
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


def speed_check(speed: np.ndarray, ids: list, line_of: np.ndarray, row_of: Callable[[int], int],
                speed_limit: float) -> tuple[float, tuple, list[str]]:
    """The largest ``|motor speed|`` (counts/s) of ``speed`` (m, n), where it is, and a warning above the limit.

    Returns
    -------
    max_speed : float
        counts/s.
    at : tuple (int, int, int)
        Its row k, drive id and line (``line_of`` (m, n): the file line of each value).
    warnings : list of str
    """
    e, i = np.unravel_index(int(np.argmax(np.abs(speed))), speed.shape)
    max_speed = float(abs(speed[e, i]))
    warns = []
    if max_speed > speed_limit:
        warns.append(f"a drive moved at {max_speed:.6g} counts/s (k = {row_of(int(e))}, drive {ids[i]}): "
                     f"above {speed_limit:.6g} counts/s, not static")
    return max_speed, (row_of(int(e)), ids[int(i)], int(line_of[e, i])), warns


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


def _ratio_check(drive: int, quantity: str, dcount: np.ndarray, dq: np.ndarray, stored: float, scale: float,
                 row_of: Callable[[int], int]) -> RatioCheck:
    """One drive's conversion of one quantity, ``dq`` (m,) against ``dcount`` (m,) times ``stored * scale``."""
    r_cfg = stored * scale
    mis = np.abs(dq - dcount * r_cfg)
    e = int(np.argmax(mis))
    rel_mis = 0.0 if mis[e] == 0 else float(mis[e] / abs(dq[e])) if dq[e] != 0 else math.inf
    r_log = slope(dcount, dq)
    return RatioCheck(
        drive_id=drive, quantity=quantity, config_ratio=r_cfg, log_ratio=r_log,
        relative_difference=None if r_log is None else r_log / r_cfg - 1.0,
        max_mismatch=float(mis[e]), relative_mismatch=rel_mis, at_k=row_of(e),
        fit_residual=None if r_log is None else float(np.abs(dq - dcount * r_log).max()),
        stored_factor=None if r_log is None else r_log / stored)


def ratio_checks(cfg_report, ids: list, dc: np.ndarray, dl: np.ndarray, da: np.ndarray, dsigma: np.ndarray,
                 row_of: Callable[[int], int]) -> tuple[tuple, list[str]]:
    """The log's conversions against the configuration's transmission ratios.

    Parameters
    ----------
    cfg_report : IrmaRobotReport
        The configuration's report (its drive ids and ratios).
    ids : list of int
        The drive of each cable; each must be an active actuator of the configuration.
    dc, dl, da, dsigma : ndarray, shape (m, n)
        Motor counts, cable lengths (m), pulley counts, pulley angles (rad), relative to
        the first logged equilibrium.
    row_of : callable
        Logged equilibrium e -> row k of the imported log.

    Returns
    -------
    checks : tuple of RatioCheck
        Per cable, the cable length (winch ratio, m per count) and the pulley angle
        (``2 pi`` times the pulley ratio, turns per count).
    warnings : list of str
        A conversion that differs from the configuration's by more than 0.1 %.

    Raises
    ------
    IrmaFormatError
        Naming the configuration, when a drive is not one of its active actuators.
    """
    checks, warns = [], []
    cfg_ids = list(cfg_report.drive_ids)
    for i, d in enumerate(ids):
        if d not in cfg_ids:
            raise IrmaFormatError(f"drive {d} is not an active actuator of the configuration (its drives are "
                                  f"{', '.join(map(str, cfg_ids))})", source=cfg_report.source)
        j = cfg_ids.index(d)
        for quantity, dcount, dq, stored, scale in (
                ("cable length", dc[:, i], dl[:, i], cfg_report.winch_ratio[j], 1.0),
                ("pulley angle", da[:, i], dsigma[:, i], cfg_report.pulley_ratio[j], 2 * math.pi)):
            rc = _ratio_check(d, quantity, dcount, dq, stored, scale, row_of)
            checks.append(rc)
            r_log, r_cfg = rc.log_ratio, rc.config_ratio
            if r_log is not None and abs(r_log / r_cfg - 1.0) > _RATIO_WARN:
                warns.append(f"drive {d} {quantity}: the controller converted counts with {r_log:.6g} per count, "
                             f"the configuration says {r_cfg:.6g} ({100 * (r_log / r_cfg - 1):+.2f} %); the log's "
                             "values are the controller's")
    return tuple(checks), warns

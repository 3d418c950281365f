"""The reports of the IRMA readers: what they found and did not use, as text and as a dict.

:class:`IrmaRobotReport` is returned by :func:`~cdprlib.io.irma.read_irma_robot`,
:class:`IrmaLogReport` by :func:`~cdprlib.io.irma.read_irma_log`; ``cdpr import-robot``
and ``cdpr import-log`` print their :meth:`~IrmaLogReport.lines`, or with ``--json``
their :meth:`~IrmaLogReport.to_dict`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .checks import PULLEY_UNITS
from .constants import G0, SLACK_TORQUE, TENSION_UNIT, TORQUE_CONTROL, log_row
from .textformat import g6, or_na

__all__ = ["IrmaRobotReport", "IrmaLogReport"]


@dataclass(frozen=True, eq=False)
class IrmaRobotReport:
    """What :func:`~cdprlib.io.irma.read_irma_robot` found in a configuration, and what it did not use.

    Attributes
    ----------
    source : str
        The configuration file.
    drive_ids : tuple of int
        The drive id (index in the ``actuator`` list) of each cable, in cable order.
    winch_ratio : tuple of float
        ``winch.transmission_ratio`` of each cable as stored: m of cable per motor count.
    pulley_ratio : tuple of float
        ``pulley.transmission_ratio`` of each cable as stored: turns per pulley count in
        the 2019 layout, rad per count in the later one (see ``pulley_ratio_unit``).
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
    gravity_key : str
        The key gravity was read from: ``platform.grav_ax`` (the 2019 layout) or
        ``platform.gravity_axis`` (the later one); both are the axis opposite to gravity.
    rotation_key : str
        Where ``rotation_parametrization`` was found: at the top level (the 2019 layout),
        under ``platform`` (the later one), or both (they agree).
    pulley_ratio_unit : tuple of str
        Per cable, the unit of the stored pulley ratio by its value
        (:func:`~cdprlib.io.irma.checks.stored_pulley_unit`): ``"turn per count"``, ``"rad
        per count"`` or ``"unknown"``; the log's slope decides in
        :func:`~cdprlib.io.irma.read_irma_log`.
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
    gravity_key: str = "platform.grav_ax"
    rotation_key: str = "rotation_parametrization"
    pulley_ratio_unit: tuple = ()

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
        g = self.gravity_key.rsplit(".", 1)[-1]
        out.append(f"  gravity: -{G0:g} {g}/|{g}| ({self.gravity_key}), {self.gravity_tilt_deg:.4f} deg from -z of "
                   "the base frame")
        out.append(f"  angles: Tait-Bryan, R = Rx(phi) Ry(theta) Rz(chi) ({self.rotation_key})")
        units = sorted(set(self.pulley_ratio_unit))
        unit = (units[0].replace(" per count", "/count") + " by the value" if len(units) == 1 and units != ["unknown"]
                else "per count, turns or rad")
        out.append("  transmission ratios (kept for the log check): winch "
                   + ", ".join(f"{g6(r)}" for r in self.winch_ratio) + " m/count; pulley "
                   + ", ".join(f"{g6(r)}" for r in self.pulley_ratio) + f" {unit} (import-log --config tells the "
                   "unit from the log)")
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
            "pulley_ratio_per_count": list(self.pulley_ratio),
            "pulley_ratio_unit": list(self.pulley_ratio_unit),
            "pulley_ratio_turn_per_count": [r if u == "turn per count" else r / (2 * math.pi) if u == "rad per count"
                                            else None for r, u in zip(self.pulley_ratio, self.pulley_ratio_unit)],
            "gravity_key": self.gravity_key,
            "rotation_key": self.rotation_key,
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


@dataclass(frozen=True, eq=False)
class IrmaLogReport:
    """What :func:`~cdprlib.io.irma.read_irma_log` checked and found.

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
        The reading used (:data:`~cdprlib.io.irma.FIRST_EQUILIBRIUM`): ``"set"``, every logged equilibrium is
        a measured set (rows 1..m; row 0 the start, = row 1), or ``"start"``, the first
        logged equilibrium is the start only (rows 1..m-1 are the sets).
    actuators : tuple of int or None
        Given a configuration, the active actuator (index in its ``actuator`` list) of
        each cable; None without one.
    drive_match : str or None
        How the drive ids were matched to the configuration's active actuators when they
        are not their indices (in order; :func:`~cdprlib.io.irma.read_irma_log`), else None.
    unsettled : tuple of UnsettledSet
        Every reading of a drive faster than ``speed_limit``.
    slack : tuple of SlackCable
        Every torque that pushes or pulls less than ``slack_torque``.
    slack_torque : float
        That threshold, per mille of the rated torque.
    max_cable_speed : float or None
        ``max_speed`` as a cable speed, mm/s (times the winch ratio, as for
        the ``cable_speed`` of :class:`~cdprlib.io.irma.checks.UnsettledSet`).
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
    actuators: tuple | None = None
    drive_match: str | None = None
    unsettled: tuple = ()
    slack: tuple = ()
    slack_torque: float = SLACK_TORQUE
    max_cable_speed: float | None = None

    @property
    def lam(self) -> int:
        """The number of measurement sets of the log returned: every logged equilibrium
        (``"set"``), or those after the first (``"start"``)."""
        return len(self.timestamps) - (1 if self.first_equilibrium == "start" else 0)

    def row(self, e: int) -> int:
        """The row k of the log returned that holds logged equilibrium ``e`` (0-based)."""
        return log_row(e, self.first_equilibrium)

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
            f"(t = {g6(self.timestamps[0])} .. {g6(self.timestamps[-1])} s) -> k = 0..{self.lam}, n = {n}",
            f"  first equilibrium = {self.first_equilibrium}: {self.reading()}; every k below is a row of "
            "the log written",
            "  cables 1.." + str(n) + " = drives " + ", ".join(map(str, self.drive_ids))
            + f" (from {self.drive_ids_from}); every equilibrium has every drive exactly once"
            + ("" if self.in_time_order else "; the lines were not in time order (sorted)"),
        ]
        if self.drive_match is not None:
            out.append(f"  {self.drive_match}")
        out += [
            f"  T = motor torque as logged, {TENSION_UNIT} (negative pulls; not newtons); "
            "dl, dsigma relative to the first logged equilibrium (k = 0)",
            f"  speeds: largest |speed| {g6(self.max_speed)} counts/s ("
            + ("" if self.max_cable_speed is None else f"cable speed {self.max_cable_speed:.3g} mm/s; ")
            + f"k = {k}, drive {drive}, line {line}); "
            + ("all below" if self.max_speed <= self.speed_limit else "ABOVE") + f" {g6(self.speed_limit)} counts/s",
        ]
        out += self._flag_lines()
        out.append("  operating modes: " + ", ".join(map(str, self.modes))
                   + (" (torque control)" if self.modes == (TORQUE_CONTROL,) else "")
                   + "; states: " + ", ".join(map(str, self.states)))
        tl, ta = self.duplicate_tolerance
        out.append(f"  near-duplicate equilibria (|dl| <= {g6(tl)} m and |dsigma| <= {g6(ta)} rad from the logged "
                   f"one before): {len(self.near_duplicates)} of {len(self.timestamps) - 1}"
                   + ("" if self.first_equilibrium == "start" else " (row 1 repeats row 0 by construction: "
                      "not counted)"))
        for nd in self.near_duplicates:
            out.append(f"    k = {nd.k} (logged equilibrium e = {nd.equilibrium}; step: {nd.step}): max |dl| "
                       f"{nd.max_dl:.2e} m, max |dsigma| {nd.max_dsigma:.2e} rad")
        out.append("  controller's conversion (slope in the log): "
                   + "; ".join(f"drive {d}: {or_na(w)} m/count, {or_na(p)} rad/count"
                               for d, (w, p) in zip(self.drive_ids, self.controller_ratio)))
        if self.ratio_checks is None:
            out.append("  transmission ratios: no configuration given, not checked")
        else:
            out.append(f"  against the configuration's transmission ratios ({self._units()}):")
            for quantity, unit in (("cable length", "m"), ("pulley angle", "rad")):
                worst = max((rc for rc in self.ratio_checks if rc.quantity == quantity), key=lambda rc: rc.max_mismatch)
                out.append(f"    largest {quantity} mismatch: {worst.max_mismatch:.3e} {unit} "
                           f"({100 * worst.relative_mismatch:.3g} % of the increment; drive {worst.drive_id}, "
                           f"k = {worst.at_k})")
            for rc in self.ratio_checks:
                rel = "" if rc.relative_difference is None else f" ({100 * rc.relative_difference:+.3g} %)"
                fac = "" if rc.stored_factor is None or rc.quantity != "pulley angle" else \
                    f", log/stored = {rc.stored_factor:.6g}"
                act = "" if rc.actuator in (None, rc.drive_id) else f" (actuator {rc.actuator})"
                unit = "" if rc.unit_from in ("", "the log") else f" (stored in {rc.stored_unit}: by {rc.unit_from})"
                out.append(f"    drive {rc.drive_id}{act} {rc.quantity}: config {g6(rc.config_ratio)}{unit}, log "
                           f"{or_na(rc.log_ratio)}{rel}{fac}; largest mismatch {rc.max_mismatch:.3e} "
                           f"({100 * rc.relative_mismatch:.3g} % of the increment, k = {rc.at_k}); "
                           f"log's own rounding {or_na(rc.fit_residual, '.1e')}")
        out += [f"  warning: {w}" for w in self.warnings]
        return out

    def _units(self) -> str:
        """The units the configuration's ratios were read in, for the heading of the ratio checks."""
        def unit(quantity):
            found = sorted({rc.stored_unit for rc in self.ratio_checks if rc.quantity == quantity})
            return found[0] if len(found) == 1 else " or ".join(found) + " (per drive)"
        pulley = unit("pulley angle")
        scaled = {u: f"2 pi x {u.replace(' per count', '/count')}" if f != 1.0 else u.replace(" per count", "/count")
                  for u, f in PULLEY_UNITS}
        how = ("as the log's slopes show" if all(rc.unit_from == "the log" for rc in self.ratio_checks)
               else "by the log's slopes, or the stored value where the counts never moved")
        return f"winch {unit('cable length').replace(' per count', '/count')}; pulley {scaled.get(pulley, pulley)}, {how}"

    def _flag_lines(self) -> list[str]:
        """The unsettled and slack readings, one line each."""
        out = [f"  unsettled readings (|motor speed| above {g6(self.speed_limit)} counts/s): "
               + (str(len(self.unsettled)) if self.unsettled else "none")]
        for u in self.unsettled:
            speed = "" if u.cable_speed is None else f"cable speed {u.cable_speed:.3g} mm/s, "
            out.append(f"    k = {u.k} (logged equilibrium e = {u.equilibrium}): cable {u.cable} (drive {u.drive_id}, "
                       f"line {u.line}): {speed}{g6(u.speed)} counts/s")
        out.append(f"  slack cable readings (a torque that pushes, >= 0, or pulls less than {g6(self.slack_torque)} "
                   "per mille): "
                   + (str(len(self.slack)) if self.slack else "none"))
        for c in self.slack:
            out.append(f"    k = {c.k} (logged equilibrium e = {c.equilibrium}): cable {c.cable} (drive {c.drive_id}, "
                       f"line {c.line}): torque {c.torque:g}, " + ("pushes" if c.pushing else "near zero"))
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
            "max_cable_speed_mm_s": self.max_cable_speed,
            "speed_limit": self.speed_limit,
            "modes": list(self.modes),
            "states": list(self.states),
            "near_duplicates": [asdict(nd) for nd in self.near_duplicates],
            "duplicate_tolerance": {"length_m": self.duplicate_tolerance[0], "angle_rad": self.duplicate_tolerance[1]},
            "controller_ratio": [{"drive_id": d, "winch_m_per_count": w, "pulley_rad_per_count": p}
                                 for d, (w, p) in zip(self.drive_ids, self.controller_ratio)],
            "ratio_checks": None if self.ratio_checks is None else [asdict(rc) for rc in self.ratio_checks],
            "actuators": None if self.actuators is None else list(self.actuators),
            "drive_match": self.drive_match,
            "unsettled": [asdict(u) for u in self.unsettled],
            "slack": [asdict(c) for c in self.slack],
            "slack_torque": self.slack_torque,
            "warnings": list(self.warnings),
        }

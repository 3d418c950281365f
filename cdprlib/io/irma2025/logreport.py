"""The report of the 2025 log reader: what it found in the log and which conversions it used."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..irma.textformat import or_na

__all__ = ["IrmaLog2025Report"]


def _v(values, fmt: str = ".6g") -> str:
    return "n/a" if values is None else "(" + ", ".join(or_na(x, fmt) for x in values) + ")"


def _counts(d: dict) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(d.items())) or "none"


@dataclass(frozen=True, eq=False)
class IrmaLog2025Report:
    """What :func:`~cdprlib.io.irma2025.read_irma_log_2025` found and did.

    Attributes
    ----------
    source : str
        The log file.
    n_lines : int
        Data lines read.
    lines_by_type : dict of int to int
        Lines of each message type (3, 5, 6).
    n_homing, n_experiment : int
        Samples of the homing part and of the experiment.
    gap : float
        The time gap between the two parts, s (the first gap longer than ``split_gap``).
    split_gap : float
        The rule's threshold, s.
    first_experiment_line : int
        The line where the experiment starts.
    t_homing, t_experiment : tuple (float, float)
        The first and last sample time of each part, s (the log's clock).
    dt_median : tuple (float or None, float or None)
        The median time between samples of each part, s (None for a single sample).
    max_spread : float
        The largest spread of the time stamps within one sample, s (both parts).
    op_modes, states : dict of str to dict of int to int
        For ``"homing"`` and ``"experiment"``, each value of the type-3 field and its line count.
    extras_lines : int
        Type-6 lines (logging extras).
    extras_all_zero : bool
        Whether every type-6 value is zero.
    extras_t : tuple (float, float) or None
        The first and last type-6 time, s.
    has_inclinometer : bool
        Whether the log has type-5 lines (else the streams' ``incl`` is None).
    home_yaw_deg : float or None
        The mean yaw of the homing part, degrees (subtracted from the yaw).
    home_pose : tuple of float
        The pose the homing part is taken to be at, [x y z] m, [phi theta psi] rad.
    l_home, sigma_home : tuple of float
        The model's lengths (m) and swivels (rad) at ``home_pose``: the mean of the homing
        part's readings.
    winch_ratio : tuple of float
        The winch ratio used, m/count, per cable.
    correct_winch_ratio : bool
        Whether the lengths are made with ``winch_ratio`` (else the logged ``cable_length``).
    logged_ratios : tuple of float or None
        The controller's ratios as given (``cable_length / logged_ratios`` are the counts).
    length_from : str
        How the lengths were made.
    inferred_ratios : tuple of (float or None)
        The controller's ratios as the file shows them, m/count: the least-squares slope
        of ``cable_length`` over ``motor_position``, per cable.
    scale_factors : tuple of (float or None)
        ``winch_ratio / inferred_ratios``: the factor by which the correction scales the
        logged length changes.
    inferred_swivel_ratio : tuple of (float or None)
        The slope of ``pulley_angle`` over ``aux_position``, rad/count, per cable.
    swivel_sign : int
        The sign applied to ``pulley_angle`` (-1: the model's swivel is opposite).
    home_load_cells : tuple of float
        The load cells' mean over the homing part, N.
    home_setpoint : tuple of float
        The set-points' mean over the homing part, N.
    home_model_tensions : tuple of float or None
        The model's tensions at ``home_pose`` (Eq. 12, ``split``), N; None if singular.
    split : tuple of int
        The wrench coordinates of those tensions.
    warnings : tuple of str
        Findings that may matter.
    """

    source: str
    n_lines: int
    lines_by_type: dict
    n_homing: int
    n_experiment: int
    gap: float
    split_gap: float
    first_experiment_line: int
    t_homing: tuple
    t_experiment: tuple
    dt_median: tuple
    max_spread: float
    op_modes: dict
    states: dict
    extras_lines: int
    extras_all_zero: bool
    extras_t: tuple | None
    has_inclinometer: bool
    home_yaw_deg: float | None
    home_pose: tuple
    l_home: tuple
    sigma_home: tuple
    winch_ratio: tuple
    correct_winch_ratio: bool
    logged_ratios: tuple | None
    length_from: str
    inferred_ratios: tuple
    scale_factors: tuple
    inferred_swivel_ratio: tuple
    swivel_sign: int
    home_load_cells: tuple
    home_setpoint: tuple
    home_model_tensions: tuple | None
    split: tuple
    warnings: tuple

    def lines(self) -> list[str]:
        """The report as human-readable lines."""
        dt = ", ".join("n/a" if d is None else f"{d:.4g} s" for d in self.dt_median)
        out = [f"IRMA 2025 controller log {self.source}: {self.n_lines} lines (by type: "
               f"{_counts(self.lines_by_type)})",
               f"  homing part: {self.n_homing} samples, t = {self.t_homing[0]:.4f}..{self.t_homing[1]:.4f} s; gap "
               f"{self.gap:.4g} s (first gap > {self.split_gap:g} s; experiment from line "
               f"{self.first_experiment_line})",
               f"  experiment: {self.n_experiment} samples, t = {self.t_experiment[0]:.4f}..{self.t_experiment[1]:.4f}"
               f" s; median dt (homing, experiment) {dt}; largest time-stamp spread in a sample "
               f"{self.max_spread * 1e3:.4g} ms",
               f"  op_mode: homing {_counts(self.op_modes['homing'])}; experiment "
               f"{_counts(self.op_modes['experiment'])}",
               f"  state: homing {_counts(self.states['homing'])}; experiment {_counts(self.states['experiment'])}",
               f"  logging extras (type 6): {self.extras_lines} lines"
               + ("" if not self.extras_lines else (", all zero" if self.extras_all_zero else ", NOT all zero")
                  + f", t = {self.extras_t[0]:.4f}..{self.extras_t[1]:.4f} s")]
        out.append("  inclinometer (type 5): " + (f"roll, pitch as logged, yaw - {self.home_yaw_deg:.6g} deg (the "
                                                  "homing mean), in rad" if self.has_inclinometer else
                                                  "NONE in this log (incl is None)"))
        out.append(f"  home pose {_v(self.home_pose)} (m, rad), ASSUMED to be where the platform rests during the "
                   f"homing part: l_home {_v(self.l_home, '.9g')} m, sigma_home {_v(self.sigma_home, '.9g')} rad")
        out.append(f"  lengths: {self.length_from}; winch ratio {_v(self.winch_ratio)} m/count")
        out.append(f"  logged ratios (cable_length / motor_position) {_v(self.inferred_ratios)} m/count; scale "
                   f"factors winch_ratio / logged {_v(self.scale_factors, '.5g')}"
                   + ("" if self.logged_ratios is None else f"; given: {_v(self.logged_ratios)}"))
        out.append(f"  swivels: {self.swivel_sign:+d} x pulley_angle, referenced to sigma_home; pulley_angle / "
                   f"aux_position {_v(self.inferred_swivel_ratio)} rad/count")
        out.append(f"  homing: load cells {_v(self.home_load_cells, '.4g')} N, set-points {_v(self.home_setpoint, '.4g')}"
                   f" N, the model at the home pose {_v(self.home_model_tensions, '.4g')} N (split {self.split})")
        out += [f"  warning: {w}" for w in self.warnings]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict."""
        def lst(x):
            return None if x is None else list(x)

        return {
            "source": self.source, "n_lines": self.n_lines,
            "lines_by_type": {str(k): v for k, v in self.lines_by_type.items()},
            "n_homing": self.n_homing, "n_experiment": self.n_experiment, "gap": self.gap,
            "split_gap": self.split_gap, "first_experiment_line": self.first_experiment_line,
            "t_homing": list(self.t_homing), "t_experiment": list(self.t_experiment),
            "dt_median": list(self.dt_median), "max_spread": self.max_spread,
            "op_modes": {p: {str(k): v for k, v in d.items()} for p, d in self.op_modes.items()},
            "states": {p: {str(k): v for k, v in d.items()} for p, d in self.states.items()},
            "extras_lines": self.extras_lines, "extras_all_zero": self.extras_all_zero,
            "extras_t": lst(self.extras_t), "has_inclinometer": self.has_inclinometer,
            "home_yaw_deg": self.home_yaw_deg, "home_pose": list(self.home_pose), "l_home": list(self.l_home),
            "sigma_home": list(self.sigma_home), "winch_ratio": list(self.winch_ratio),
            "correct_winch_ratio": self.correct_winch_ratio, "logged_ratios": lst(self.logged_ratios),
            "length_from": self.length_from, "inferred_ratios": list(self.inferred_ratios),
            "scale_factors": list(self.scale_factors), "inferred_swivel_ratio": list(self.inferred_swivel_ratio),
            "swivel_sign": self.swivel_sign, "home_load_cells": list(self.home_load_cells),
            "home_setpoint": list(self.home_setpoint), "home_model_tensions": lst(self.home_model_tensions),
            "split": list(self.split), "warnings": list(self.warnings),
        }

"""The columns of the measurement log (:mod:`cdprlib.io.logs`): their names, groups and order.

A log has ``k`` and the set-points ``T_1..T_n``, the increments of one or both encoder
sensors (``dl_i``, ``dsigma_i``), and optionally *absolute* readings, each group all or
none (:data:`ABSOLUTE`):

* ``acc_x, acc_y, acc_z``: an accelerometer at rest, m/s^2, platform frame;
* ``roll, pitch, yaw_rel``: an inclinometer / AHRS, rad: roll and pitch absolute (the angles
  phi, theta of R = Rx(phi) Ry(theta) Rz(psi), as the sensor sees gravity), yaw relative
  to an arbitrary zero (it drifts: only its differences between sets are used);
* ``tau_1..tau_n``: a load cell on each cable, N.

The header is written in this order; a file's columns may come in any order.
"""

from __future__ import annotations

import re

__all__ = ["NEWTON", "UNSTATED", "ACC_COLUMNS", "INCL_COLUMNS", "LOG_SENSORS", "ABSOLUTE", "absolute_columns",
           "log_columns", "UNIT_NAME", "UNIT_LINE", "CABLE_COLUMN"]

#: The tension unit of a log whose T columns are cable tensions in newtons.
NEWTON = "N"
#: The tension unit of a log file without a ``# tension_unit:`` line: not known.
UNSTATED = "unstated"

#: A unit name: a letter, then letters, digits or ``_./-``.
UNIT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_./-]{0,63}$")
#: The comment line that states the unit of the T columns.
UNIT_LINE = re.compile(r"^#\s*tension_unit\s*:\s*(.*?)\s*$")
#: A per-cable column: its quantity and its cable number (1-based).
CABLE_COLUMN = re.compile(r"^(T|dl|dsigma|tau)_([1-9][0-9]*)$")

#: The accelerometer columns of a log (m/s^2, platform frame).
ACC_COLUMNS = ("acc_x", "acc_y", "acc_z")
#: The inclinometer columns of a log (rad): roll, pitch (absolute) and the relative yaw.
INCL_COLUMNS = ("roll", "pitch", "yaw_rel")

#: The sensors a log can hold, by the names of ``calibrate(sensors=...)``: ``"swivel"``
#: (dsigma_i), ``"length"`` (dl_i), ``"accelerometer"`` (acc_x, acc_y, acc_z),
#: ``"inclinometer"`` (roll, pitch, yaw_rel), ``"load-cell"`` (tau_i).
LOG_SENSORS = ("swivel", "length", "accelerometer", "inclinometer", "load-cell")

#: The absolute readings: the :class:`~cdprlib.io.logs.MeasurementLog` field of each, with its sensor.
ABSOLUTE = {"acc": "accelerometer", "incl": "inclinometer", "tau": "load-cell"}


def absolute_columns(field: str, n: int) -> tuple[str, ...]:
    """The columns of the absolute reading ``field`` (a key of :data:`ABSOLUTE`) for n cables."""
    if field == "acc":
        return ACC_COLUMNS
    if field == "incl":
        return INCL_COLUMNS
    if field == "tau":
        return tuple(f"tau_{i}" for i in range(1, n + 1))
    raise KeyError(field)


def log_columns(n: int, length: bool = True, swivel: bool = True, accelerometer: bool = False,
                inclinometer: bool = False, load_cell: bool = False) -> list[str]:
    """The header of an n-cable log: ``k, T_1..T_n, dl_1..dl_n, dsigma_1..dsigma_n`` (the dl
    or dsigma part left out without that sensor), then ``acc_x, acc_y, acc_z`` with an
    accelerometer, ``roll, pitch, yaw_rel`` with an inclinometer and ``tau_1..tau_n`` with load cells."""
    kinds = ("T",) + (("dl",) if length else ()) + (("dsigma",) if swivel else ())
    cols = ["k"] + [f"{q}_{i}" for q in kinds for i in range(1, n + 1)]
    for field, on in (("acc", accelerometer), ("incl", inclinometer), ("tau", load_cell)):
        if on:
            cols += list(absolute_columns(field, n))
    return cols

r"""The measurement log: the CSV file that an acquisition (Sec. 4) writes and the calibration reads.

Format
------
UTF-8 text, comma-separated, the unit line, one header line, then one line per set::

    # tension_unit: N
    k,T_1,T_2,T_3,dl_1,dl_2,dl_3,dsigma_1,dsigma_2,dsigma_3
    0,40.0,40.0,40.0,0.0,0.0,0.0,0.0,0.0,0.0
    1,60.0,40.0,40.0,-0.0123,0.0045,0.0031,0.0210,-0.0102,0.0077
    ...

* ``k``: the index of the set, an integer. Row k = 0 is the start (the platform at rest
  under the start tensions T0): its increments are zero by definition. Rows k = 1..lam
  are the measurement sets of Eq. (19). Every k in 0..lam appears exactly once; the rows
  may come in any order (they are sorted by k).
* ``T_i`` (i = 1..n): the tension set-point of cable i after step k, N (> 0). The
  calibration uses them only to build its initial guess (Eq. 29).
* ``dl_i``: the measured cable-length increment Delta l*_{i,k} = l_{i,k} - l^0_i (Eq. 17), m.
* ``dsigma_i``: the measured swivel-angle increment Delta sigma*_{i,k} (Eq. 16), rad,
  *unwrapped* (an encoder count, so it may leave (-pi, pi]).
* ``acc_x, acc_y, acc_z`` (optional): a platform accelerometer / inclinometer at rest,
  m/s^2: the specific force f_k = R_k^T (-g) in the platform frame (axes along the
  platform frame; g = ``robot.gravity_vector``). An absolute reading, not an increment:
  row k = 0 holds the start's reading.

Sensors a robot does not have may be left out: a log without the ``dsigma_i`` columns is a
robot without swivel encoders, one without the ``dl_i`` columns a robot without winch
encoders (:attr:`MeasurementLog.sensors` says which the log holds). A sensor's columns
come all or none (``dl_1`` without ``dl_2`` is a missing column), and at least one of
the increment sensors must be there.

Lines that start with ``#`` are comments. Before the header, a comment of the form
``# tension_unit: <unit>`` records the unit of the T columns: ``N`` (newtons) or another
unit written by an importer of a real controller's log (e.g. ``permille_rated_torque``, a
motor torque in per mille of its rated torque, signed as the controller logs it). A log
without the line does not say (:data:`UNSTATED`). Only a log that states ``N`` builds the
guess of Eq. (29) (torques read as newtons gave it a minimum 347 mm off); the others are
calibrated from a search or a start pose. The writer always writes the line. The other
columns are always SI units.

A comment ``# unsettled: k=<k> <text>`` or ``# slack: k=<k> <text>`` is a *flag* of the set
k (:mod:`cdprlib.io.logflags`): an importer's finding that a drive was still moving when
set k was recorded, or that a cable's tension or torque pushed or was near zero, e.g.
``# unsettled: k=7 cable=2 drive=4 speed=8.41 mm/s (142747 counts/s)``. The flags are
read into ``MeasurementLog.flags`` as ``(k, kind, text)``, in the order of the file
(anywhere in it), and the writer writes them after the unit line; a flag's k must be a row
of the log (0..lam). They only inform: every set is used all the same. Every other
comment line is ignored.

Columns may come in any order. Any other column is ignored with a notice (a
:class:`LogWarning`; the ``cdpr`` command prints it on stderr). Blank lines are skipped.
Numbers are anything Python's ``float`` reads (``1e-3``, ``-0.5``); the writer uses the
shortest representation that reads back bit-identical.

Reading rejects, with a :class:`LogError` (a ``ValueError``) that names the line and the
column, and in the ``cdpr`` command with exit status 2:

* a file that is not CSV text (binary data, not UTF-8, empty, no header);
* a missing or repeated column (``k`` and T for every cable 1..n; dl, dsigma for every
  cable when any of them is there, and one of the two; acc_x, acc_y, acc_z all or none);
* a line with too few or too many fields;
* a value that is empty, not a number, NaN or infinite; a k that is not a non-negative
  integer; a tension (in N) that is not > 0; a nonzero increment in the start row k = 0;
* a missing or repeated k;
* a log whose number of cables n differs from the robot's;
* lam < 3 measurement sets: Eq. (20) has lam (6 + n) equations in 6 lam + 2 n unknowns,
  overdetermined only for lam > 2 (Sec. 3). References: [IMC19]_, Secs. 3 and 4.
"""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .files import atomic_write_text
from .logcolumns import (ABSOLUTE, ACC_COLUMNS, INCL_COLUMNS, LOG_SENSORS, NEWTON, UNIT_NAME, UNSTATED,
                         absolute_columns, log_columns)
from .logerrors import LogError, LogWarning
from .logflags import flag_problem, format_flag, renumber_flags
from .logparse import comments, csv_rows, csv_text, data_rows, read_header

__all__ = [
    "LogError", "LogWarning", "MeasurementLog", "MIN_LAMBDA", "NEWTON", "UNSTATED", "log_columns", "ACC_COLUMNS",
    "INCL_COLUMNS", "LOG_SENSORS", "ROW_FIELDS", "parse_log", "read_log", "format_log", "write_log",
    "with_start_as_set", "without_start_set", "map_rows",
]

#: The smallest number of measurement sets for which Eq. (21) is overdetermined (lam > 2).
MIN_LAMBDA = 3

#: The per-set arrays of a :class:`MeasurementLog` (rows k = 0..lam), in the order of the columns.
ROW_FIELDS = ("T", "dl", "dsigma") + tuple(ABSOLUTE)


@dataclass(frozen=True, eq=False)
class MeasurementLog:
    """A validated measurement log (see the module docstring). SI units, rad.

    Construction copies the arrays to read-only float64 and applies the same checks as
    reading (except the check against a robot's n, done by :func:`read_log` and by
    :func:`cdprlib.calibration.calibrate`).

    Attributes
    ----------
    T : ndarray, shape (lam + 1, n)
        Tension set-points in ``tension_unit`` (N unless the log says otherwise); row 0 = T0.
    dl : ndarray, shape (lam + 1, n), or None
        Cable-length increments Delta l*_k, m; row 0 is zero. None: no winch encoders.
    dsigma : ndarray, shape (lam + 1, n), or None
        Unwrapped swivel-angle increments Delta sigma*_k, rad; row 0 is zero. None: no
        swivel encoders. (At least one of dl, dsigma is given.)
    source : str or None
        Where it came from, for messages.
    tension_unit : str
        The unit of ``T``: ``"N"`` (:data:`NEWTON`) for cable tensions, or another unit
        name (a letter, then letters, digits or ``_./-``) for logs whose T columns hold
        something else (e.g. a controller's motor torques), or :data:`UNSTATED`. Only a log
        in newtons builds the guess of Eq. (29); T > 0 unless another unit is stated.
    acc : ndarray, shape (lam + 1, 3), or None
        Accelerometer readings at rest, m/s^2, platform frame (absolute, row 0 included);
        None without an accelerometer.
    incl : ndarray, shape (lam + 1, 3), or None
        Inclinometer readings ``roll, pitch, yaw_rel``, rad (roll and pitch absolute, yaw
        from an arbitrary zero; row 0 included); None without an inclinometer.
    tau : ndarray, shape (lam + 1, n), or None
        Load-cell readings of the cable tensions, N (row 0 included); None without load cells.
    flags : tuple of (int, str, str)
        The flags of the sets, ``(k, kind, text)`` (:mod:`cdprlib.io.logflags`): an
        importer's ``"unsettled"`` or ``"slack"`` findings, k in 0..lam; empty by default.
    """

    T: np.ndarray
    dl: np.ndarray | None
    dsigma: np.ndarray | None
    source: str | None = None
    tension_unit: str = NEWTON
    acc: np.ndarray | None = None
    flags: tuple = ()
    incl: np.ndarray | None = None
    tau: np.ndarray | None = None

    def __post_init__(self) -> None:
        src = None if self.source is None else os.fspath(self.source)
        object.__setattr__(self, "source", src)
        if not isinstance(self.tension_unit, str) or not UNIT_NAME.match(self.tension_unit):
            raise LogError(f"tension_unit must be a unit name like 'N' or 'permille_rated_torque', "
                           f"got {self.tension_unit!r}", source=src)
        arrs = {}
        if self.dl is None and self.dsigma is None:
            raise LogError("a log needs the cable-length increments dl or the swivel increments dsigma (or both)",
                           source=src)
        for name in ROW_FIELDS:
            if getattr(self, name) is None:
                arrs[name] = None
                continue
            try:
                a = np.array(getattr(self, name), dtype=np.float64, copy=True)
            except (TypeError, ValueError) as exc:
                raise LogError(f"{name} must be an array of numbers ({exc})", source=src) from None
            arrs[name] = a
        T = arrs["T"]
        if T.ndim != 2 or T.shape[1] == 0:
            raise LogError(f"T must have shape (lam + 1, n), got {T.shape}", source=src)
        for name in ("dl", "dsigma"):
            if arrs[name] is not None and arrs[name].shape != T.shape:
                raise LogError(f"{name} must have the shape of T {T.shape}, got {arrs[name].shape}", source=src)
        for name in ABSOLUTE:
            shape = (T.shape[0], len(absolute_columns(name, T.shape[1])))
            if arrs[name] is not None and arrs[name].shape != shape:
                raise LogError(f"{name} must have shape (lam + 1, {shape[1]}) = {shape}, got {arrs[name].shape}",
                               source=src)
        _check_values(arrs, src, lines=None, unit=self.tension_unit)
        for name, a in arrs.items():
            if a is not None:
                a.setflags(write=False)
            object.__setattr__(self, name, a)
        flags = tuple(tuple(f) if isinstance(f, (tuple, list)) else f for f in self.flags)
        for f in flags:
            if (problem := flag_problem(f, T.shape[0] - 1)) is not None:
                raise LogError(problem, source=src)
        object.__setattr__(self, "flags", flags)

    @property
    def n(self) -> int:
        """Number of cables."""
        return int(self.T.shape[1])

    @property
    def lam(self) -> int:
        """Number of measurement sets (rows k = 1..lam)."""
        return int(self.T.shape[0] - 1)

    @property
    def in_newtons(self) -> bool:
        """Whether the T columns are tensions in newtons (``tension_unit == "N"``)."""
        return self.tension_unit == NEWTON

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors the log holds, in the order of :data:`LOG_SENSORS`."""
        have = {"swivel": self.dsigma is not None, "length": self.dl is not None}
        have.update({sensor: getattr(self, field) is not None for field, sensor in ABSOLUTE.items()})
        return tuple(x for x in LOG_SENSORS if have[x])

    @property
    def T0(self) -> np.ndarray:
        """(n,) the start tensions (row k = 0), in ``tension_unit``."""
        return self.T[0]

    @property
    def Tm(self) -> np.ndarray:
        """(n,) the largest set-point of each actuator, in ``tension_unit`` (the Tm of Sec. 4 for a log made by its schedule)."""
        return self.T.max(axis=0)


def _check_values(arrs: dict, source, lines, unit=NEWTON) -> None:
    """Finite values, T > 0 (in N), zero increments in row 0, lam >= MIN_LAMBDA. ``arrs``: the
    :data:`ROW_FIELDS` by name, None for an absent sensor. ``lines[k]`` = file line of row k."""
    T, dl, dsigma = arrs["T"], arrs["dl"], arrs["dsigma"]
    n = T.shape[1]

    def line(k):
        return None if lines is None else int(lines[k])

    for name in ROW_FIELDS:
        a = arrs.get(name)
        if a is None:
            continue
        bad = ~np.isfinite(a)
        if bad.any():
            k, i = (int(x) for x in np.argwhere(bad)[0])
            col = absolute_columns(name, n)[i] if name in ABSOLUTE else f"{name}_{i + 1}"
            raise LogError(f"value is not finite: {float(a[k, i])!r}", source=source, line=line(k), k=k, column=col)
    bad = ~(T > 0) if unit in (NEWTON, UNSTATED) else np.zeros(T.shape, bool)
    if bad.any():
        k, i = (int(x) for x in np.argwhere(bad)[0])
        raise LogError(f"tension must be > 0 N, got {float(T[k, i])!r}", source=source, line=line(k), k=k, column=f"T_{i + 1}")
    for name, a in (("dl", dl), ("dsigma", dsigma)):
        if a is None:
            continue
        nz = np.flatnonzero(a[0] != 0)
        if nz.size:
            i = int(nz[0])
            raise LogError(
                f"the start row k = 0 must have zero increments (they are measured from it), got {float(a[0, i])!r}",
                source=source, line=line(0), k=0, column=f"{name}_{i + 1}")
    lam = T.shape[0] - 1
    if lam < MIN_LAMBDA:
        raise LogError(
            f"only lam = {lam} measurement set(s) (k = 1..{lam}); the calibration needs lam >= {MIN_LAMBDA}: "
            f"Eq. (20) has lam (6 + n) = {lam * (6 + n)} equations in 6 lam + 2n = {6 * lam + 2 * n} unknowns "
            "and is not overdetermined for lam <= 2 (square at lam = 2, underdetermined below)",
            source=source)


def parse_log(text: str, source: str | None = None, n: int | None = None) -> MeasurementLog:
    """Parse the text of a measurement log (see the module docstring).

    Parameters
    ----------
    text : str
        The file's contents.
    source : str, optional
        A name for messages.
    n : int, optional
        The robot's number of cables, if known; a log with another n is rejected.

    Returns
    -------
    MeasurementLog
        The rows sorted by k.

    Raises
    ------
    LogError
        Naming the line and the column.

    Warns
    -----
    LogWarning
        For each ignored column.
    """
    unit, flags, first, n_rows = comments(csv_rows(text, source), source)  # pass 1: all but the data
    if first is None:
        raise LogError("empty log: no header line (expected k,T_1..T_n,dl_1..dl_n,dsigma_1..dsigma_n)", source=source)
    hline, header = first
    head = read_header(header, hline, source, n)
    if head.ignored:
        warnings.warn(
            f"{source or 'log'}: ignoring column(s) {', '.join(repr(x) for x in head.ignored)} "
            "(only k, T_i, dl_i, dsigma_i, acc_x, acc_y, acc_z, roll, pitch, yaw_rel, tau_i are read)",
            LogWarning, stacklevel=2)
    if n_rows == 0:
        raise LogError("no data rows after the header", source=source, line=hline)
    lines, data = data_rows(csv_rows(text, source), hline, n_rows, head, source)  # pass 2: the data
    n_log = head.n_log
    arrs = dict.fromkeys(ROW_FIELDS)
    arrs["T"], j = data[:, :n_log], n_log
    for name, on in (("dl", head.length), ("dsigma", head.swivel)):
        if on:
            arrs[name], j = data[:, j:j + n_log], j + n_log
    for name in ABSOLUTE:  # in the order of the columns (log_columns)
        if name in head.absolute:
            width = len(absolute_columns(name, n_log))
            arrs[name], j = data[:, j:j + width], j + width
    _check_values(arrs, source, lines, unit=unit)
    for ln, f in flags:
        if (problem := flag_problem(f, arrs["T"].shape[0] - 1)) is not None:
            raise LogError(problem, source=source, line=ln)
    return MeasurementLog(source=source, tension_unit=unit, flags=tuple(f for _, f in flags), **arrs)


def read_log(path, robot=None, n: int | None = None) -> MeasurementLog:
    """Read and validate a measurement log file (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The log file (CSV).
    robot : Robot, optional
        Its number of cables must match the log's.
    n : int, optional
        The number of cables, when no robot is given.

    Returns
    -------
    MeasurementLog

    Raises
    ------
    LogError
        (a ``ValueError``) naming the file, the line and the column.
    OSError
        When the file cannot be read.
    """
    source = os.fspath(path)
    if robot is not None:
        n = robot.n
    text = csv_text(path)  # the bytes are not kept: they would double the memory of a large log
    return parse_log(text, source=source, n=n)


def format_log(log: MeasurementLog) -> str:
    """The CSV text of a log: its ``# tension_unit:`` line, its flags, the header, rows k = 0..lam
    (shortest round-trip numbers)."""
    out = io.StringIO()
    if log.tension_unit != UNSTATED:
        out.write(f"# tension_unit: {log.tension_unit}\n")
    out.writelines(format_flag(f) + "\n" for f in log.flags)
    out.write(",".join(log_columns(log.n, length=log.dl is not None, swivel=log.dsigma is not None,
                                   accelerometer=log.acc is not None, inclinometer=log.incl is not None,
                                   load_cell=log.tau is not None)) + "\n")
    data = np.concatenate([a for a in (getattr(log, f) for f in ROW_FIELDS) if a is not None], axis=1)
    for k, row in enumerate(data):
        out.write(str(k) + "," + ",".join(repr(float(x)) for x in row) + "\n")
    return out.getvalue()


def map_rows(log: MeasurementLog, rows: Callable, flags: tuple | None = None) -> MeasurementLog:
    """A log of the same kind: each per-set array of ``log`` (:data:`ROW_FIELDS`) replaced by
    ``rows(array)`` (an array with the rows of the new log), the same source and unit, and
    ``flags`` (the log's own by default)."""
    arrays = {f: None if getattr(log, f) is None else rows(getattr(log, f)) for f in ROW_FIELDS}
    return MeasurementLog(source=log.source, tension_unit=log.tension_unit,
                          flags=log.flags if flags is None else flags, **arrays)


def with_start_as_set(log: MeasurementLog) -> MeasurementLog:
    """The log with its start row repeated as the first measurement set, shape (lam + 2, n).

    Row k = 1 is the start again (zero increments, the start tensions); the old rows k =
    1..lam become k = 2..lam + 1. The start's own measurements and equilibrium then enter the
    fit of Eq. (21), not only Eq. (15): the fitted pose of set k = 1 is the start pose (how
    the IRMA lab's homing code treats a run's first logged equilibrium). A flag of the start
    marks both rows 0 and 1, the others move with their rows.
    """
    return map_rows(log, lambda a: np.concatenate([a[:1], a], axis=0),
                    flags=renumber_flags(log.flags, [0] + list(range(log.lam + 1))))


def without_start_set(log: MeasurementLog) -> MeasurementLog:
    """The inverse of :func:`with_start_as_set`: ``log`` without its row k = 1, shape (lam, n). Row 1 must
    repeat row 0 exactly (else ValueError naming the columns that differ); its flags go with it."""
    arrays = {name: getattr(log, name) for name in ROW_FIELDS}
    differ = [name for name, a in arrays.items() if a is not None and not np.array_equal(a[1], a[0])]
    if log.lam < 1 or differ:
        raise ValueError(f"{log.source or 'the log'}: its row 1 does not repeat the start row 0"
                         + (f" ({', '.join(differ)})" if differ else "") + ": it is not a log with its start as a set")
    return map_rows(log, lambda a: np.delete(a, 1, axis=0),
                    flags=renumber_flags(log.flags, [0] + list(range(2, log.lam + 1))))


def write_log(log: MeasurementLog, path) -> None:
    """Write ``log`` to ``path`` as CSV (see :func:`format_log`); reading it back gives identical arrays.
    Atomic (:func:`cdprlib.io.files.atomic_write_text`: the old file or the new one); the folder must exist."""
    atomic_write_text(path, format_log(log), make_parents=False)

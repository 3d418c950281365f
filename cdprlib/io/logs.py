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

import csv
import io
import math
import os
import re
import warnings
from dataclasses import dataclass

import numpy as np

from .files import atomic_write_text
from .logerrors import LogError, LogWarning
from .logflags import flag_problem, format_flag, parse_flag, renumber_flags

__all__ = [
    "LogError", "LogWarning", "MeasurementLog", "MIN_LAMBDA", "NEWTON", "UNSTATED", "log_columns", "ACC_COLUMNS",
    "LOG_SENSORS", "parse_log", "read_log", "format_log", "write_log", "with_start_as_set", "without_start_set",
]

#: The smallest number of measurement sets for which Eq. (21) is overdetermined (lam > 2).
MIN_LAMBDA = 3

#: The tension unit of a log whose T columns are cable tensions in newtons.
NEWTON = "N"
#: The tension unit of a log file without a ``# tension_unit:`` line: not known.
UNSTATED = "unstated"

_UNIT = re.compile(r"^[A-Za-z][A-Za-z0-9_./-]{0,63}$")
_META = re.compile(r"^#\s*tension_unit\s*:\s*(.*?)\s*$")

_NAME = re.compile(r"^(T|dl|dsigma)_([1-9][0-9]*)$")
_COMMENT_CHARS = 4096

#: The accelerometer columns of a log (m/s^2, platform frame).
ACC_COLUMNS = ("acc_x", "acc_y", "acc_z")

#: The sensors a log can hold, by the names of ``calibrate(sensors=...)``: ``"swivel"``
#: (dsigma_i), ``"length"`` (dl_i), ``"accelerometer"`` (acc_x, acc_y, acc_z).
LOG_SENSORS = ("swivel", "length", "accelerometer")


def log_columns(n: int, length: bool = True, swivel: bool = True, accelerometer: bool = False) -> list[str]:
    """The header of an n-cable log: ``k, T_1..T_n, dl_1..dl_n, dsigma_1..dsigma_n`` (the dl
    or dsigma part left out without that sensor), then ``acc_x, acc_y, acc_z`` with an accelerometer."""
    kinds = ("T",) + (("dl",) if length else ()) + (("dsigma",) if swivel else ())
    cols = ["k"] + [f"{q}_{i}" for q in kinds for i in range(1, n + 1)]
    return cols + (list(ACC_COLUMNS) if accelerometer else [])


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

    def __post_init__(self) -> None:
        src = None if self.source is None else os.fspath(self.source)
        object.__setattr__(self, "source", src)
        if not isinstance(self.tension_unit, str) or not _UNIT.match(self.tension_unit):
            raise LogError(f"tension_unit must be a unit name like 'N' or 'permille_rated_torque', "
                           f"got {self.tension_unit!r}", source=src)
        arrs = {}
        if self.dl is None and self.dsigma is None:
            raise LogError("a log needs the cable-length increments dl or the swivel increments dsigma (or both)",
                           source=src)
        for name in ("T", "dl", "dsigma", "acc"):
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
        if arrs["acc"] is not None and arrs["acc"].shape != (T.shape[0], 3):
            raise LogError(f"acc must have shape (lam + 1, 3) = {(T.shape[0], 3)}, got {arrs['acc'].shape}",
                           source=src)
        _check_values(arrs["T"], arrs["dl"], arrs["dsigma"], src, lines=None, unit=self.tension_unit,
                      acc=arrs["acc"])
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
        have = {"swivel": self.dsigma is not None, "length": self.dl is not None,
                "accelerometer": self.acc is not None}
        return tuple(x for x in LOG_SENSORS if have[x])

    @property
    def T0(self) -> np.ndarray:
        """(n,) the start tensions (row k = 0), in ``tension_unit``."""
        return self.T[0]

    @property
    def Tm(self) -> np.ndarray:
        """(n,) the largest set-point of each actuator, in ``tension_unit`` (the Tm of Sec. 4 for a log made by its schedule)."""
        return self.T.max(axis=0)


def _check_values(T, dl, dsigma, source, lines, unit=NEWTON, acc=None) -> None:
    """Finite values, T > 0 (in N), zero increments in row 0, lam >= MIN_LAMBDA. ``lines[k]`` = file line of row k.
    dl, dsigma, acc may be None (the sensor is absent)."""
    n = T.shape[1]

    def line(k):
        return None if lines is None else int(lines[k])

    for name, a in (("T", T), ("dl", dl), ("dsigma", dsigma), ("acc", acc)):
        if a is None:
            continue
        bad = ~np.isfinite(a)
        if bad.any():
            k, i = (int(x) for x in np.argwhere(bad)[0])
            col = ACC_COLUMNS[i] if name == "acc" else f"{name}_{i + 1}"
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
    unit, flags, first, n_rows = _comments(_csv_rows(text, source), source)  # pass 1: all but the data
    if first is None:
        raise LogError("empty log: no header line (expected k,T_1..T_n,dl_1..dl_n,dsigma_1..dsigma_n)", source=source)
    hline, header = first
    head = _header(header, hline, source, n)
    if head.ignored:
        warnings.warn(
            f"{source or 'log'}: ignoring column(s) {', '.join(repr(x) for x in head.ignored)} "
            "(only k, T_i, dl_i, dsigma_i, acc_x, acc_y, acc_z are read)",
            LogWarning, stacklevel=2)
    if n_rows == 0:
        raise LogError("no data rows after the header", source=source, line=hline)
    lines, data = _data_rows(_csv_rows(text, source), hline, n_rows, head, source)  # pass 2: the data
    n_log = head.n_log
    T, j = data[:, :n_log], n_log
    dl = dsigma = acc = None
    if head.length:
        dl, j = data[:, j:j + n_log], j + n_log
    if head.swivel:
        dsigma, j = data[:, j:j + n_log], j + n_log
    if head.accelerometer:
        acc = data[:, j:j + 3]
    _check_values(T, dl, dsigma, source, lines, unit=unit, acc=acc)
    for ln, f in flags:
        if (problem := flag_problem(f, T.shape[0] - 1)) is not None:
            raise LogError(problem, source=source, line=ln)
    return MeasurementLog(T=T, dl=dl, dsigma=dsigma, source=source, tension_unit=unit, acc=acc,
                          flags=tuple(f for _, f in flags))


#: One line of a text, with its line end (\n, \r or \r\n), or the last line without one.
_LINE = re.compile(r"[^\r\n]*(?:\r\n|\r|\n)|[^\r\n]+\Z")


def _csv_rows(text: str, source: str | None):
    """(line number, fields) of every non-blank line of the CSV text (a leading BOM dropped), one
    at a time: a log is read in two passes over its text, and never held as rows of strings
    (a list of them took 12 times the file in memory)."""
    if "\x00" in text:
        raise LogError("not CSV text (it contains NUL bytes: a binary file?)", source=source)
    if text.startswith("\ufeff"):
        text = text[1:]
    # long comment lines cut (they exceeded the csv module's field limit and refused the log)
    # lines as io.StringIO(text, newline="") gives them, without its copy of the text (4 bytes a
    # character: 4 times the file)
    lines = (ln[:_COMMENT_CHARS] + "\n" if len(ln) > _COMMENT_CHARS and ln.lstrip().startswith("#") else ln
             for ln in (m.group() for m in _LINE.finditer(text)))
    # csv.reader gives one row per physical line (a blank line is an empty row), so the
    # row index is the line number; a log never has quoted multi-line fields.
    reader = enumerate(csv.reader(lines), start=1)
    while True:
        try:
            ln, row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise LogError(f"not CSV text ({exc})", source=source) from None
        if row and any(c.strip() for c in row):
            yield ln, row


def _comments(rows, source: str | None) -> tuple[str, list, tuple | None, int]:
    """The ``# tension_unit:`` of the comment lines (:data:`UNSTATED` without one), the flags
    with their lines, ``[(line, (k, kind, text))]``, the header ``(line, fields)`` (None
    without one) and the number of data lines after it."""
    unit, unit_line = UNSTATED, None
    flags, header, n_data = [], None, 0
    for ln, row in rows:
        if not row[0].lstrip().startswith("#"):
            if header is None:
                header = (ln, row)
            else:
                n_data += 1
            continue
        comment = ",".join(row).strip()
        if (flag := parse_flag(comment)) is not None:
            flags.append((ln, flag))
        m = _META.match(comment)
        if m is not None:
            if header is not None:
                raise LogError("'# tension_unit:' must come before the header line", source=source, line=ln)
            if unit_line is not None:
                raise LogError(f"'# tension_unit:' is repeated (first on line {unit_line})", source=source, line=ln)
            unit, unit_line = m.group(1), ln
            if not _UNIT.match(unit):
                raise LogError(f"tension_unit must be a unit name like 'N' or 'permille_rated_torque', got {unit!r}",
                               source=source, line=ln)
    return unit, flags, header, n_data


@dataclass(frozen=True)
class _Header:
    """What the header line says: the columns read (``wanted``, in order), their indices in a
    line (``col``), the line's width, n, the sensors, and the columns ignored."""

    wanted: list
    col: dict
    width: int
    n_log: int
    length: bool
    swivel: bool
    accelerometer: bool
    ignored: list


def _header(header: list[str], hline: int, source: str | None, n: int | None) -> _Header:
    """The columns of the header line ``hline``: each needed one once (k, the T_i, the sensors')."""
    names = [h.strip() for h in header]
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name in seen and (name == "k" or _NAME.match(name) or name in ACC_COLUMNS):
            raise LogError(f"repeated column (also column {seen[name] + 1})", source=source, line=hline, column=name)
        seen.setdefault(name, j)
    indices = [int(m.group(2)) for m in (_NAME.match(x) for x in names) if m]
    if "k" not in seen:
        hint = "" if indices else " (is the header line missing, or is this not a measurement log?)"
        raise LogError(f"missing column{hint}", source=source, line=hline, column="k")
    n_log = max(indices) if indices else 0
    if n_log == 0:
        raise LogError("missing column", source=source, line=hline, column="T_1")
    if n is not None and n_log != n:
        raise LogError(
            f"the log has columns for n = {n_log} cables (up to index {n_log}), the robot has {n} cables",
            source=source, line=hline)
    has = {q: any(f"{q}_{i}" in seen for i in range(1, n_log + 1)) for q in ("dl", "dsigma")}
    has_acc = any(c in seen for c in ACC_COLUMNS)
    if not (has["dl"] or has["dsigma"]):  # neither increment sensor: ask for both, as a full log has them
        has["dl"] = has["dsigma"] = True
    wanted = log_columns(n_log, length=has["dl"], swivel=has["dsigma"], accelerometer=has_acc)
    for name in wanted:
        if name not in seen:
            full = log_columns(n_log)
            raise LogError(f"missing column (a log of n = {n_log} cables needs {', '.join(full)}; the dl_i or "
                           f"the dsigma_i of a sensor the robot does not have may be left out, all of them; "
                           f"acc_x, acc_y, acc_z are optional, all three)",
                           source=source, line=hline, column=name)
    return _Header(wanted=wanted, col={name: seen[name] for name in wanted}, width=len(names), n_log=n_log,
                   length=has["dl"], swivel=has["dsigma"], accelerometer=has_acc,
                   ignored=[x for x in names if x not in wanted])


def _data_rows(rows, hline: int, n_rows: int, head: _Header, source: str | None) -> tuple[np.ndarray, np.ndarray]:
    """(the file line of each row, the (lam + 1, len(head.wanted) - 1) values) of the ``n_rows``
    data lines after the header line ``hline``, in k order: each k once, k = 0..lam without
    gaps. Each line's values go straight into their row (k < n_rows, or the log cannot hold
    every k up to it)."""
    data = np.empty((n_rows, len(head.wanted) - 1))
    first_line = np.zeros(n_rows, dtype=np.int64)  # 0: no row of that k yet
    beyond: dict[int, int] = {}  # k >= n_rows: some smaller k is missing (said after every line is read)
    cols = [head.col[name] for name in head.wanted[1:]]
    for ln, row in rows:
        if ln <= hline or row[0].lstrip().startswith("#"):
            continue
        if len(row) != head.width:
            raise LogError(f"expected {head.width} fields like the header, got {len(row)}", source=source, line=ln)
        ks = row[head.col["k"]].strip()
        if not re.fullmatch(r"[0-9]+", ks):
            raise LogError(f"k must be a non-negative integer, got {ks!r}", source=source, line=ln, column="k")
        if len(ks.lstrip("0")) > len(str(n_rows)):  # k >= 10**digits > n_rows - 1: no int, no set of that size
            shown = ks if len(ks) <= 24 else f"{ks[:12]}...({len(ks)} digits)"
            raise LogError(f"k = {shown} is out of range: the log has {n_rows} data rows, so k is in "
                           f"0..{n_rows - 1}", source=source, line=ln, column="k")
        k = int(ks)
        first = beyond.get(k) if k >= n_rows else int(first_line[k])
        if first:
            raise LogError(f"k = {k} is repeated (first on line {first})", source=source, line=ln, k=k, column="k")
        values = [_value(row[j], source, ln, k, name) for j, name in zip(cols, head.wanted[1:])]
        if k >= n_rows:
            beyond[k] = ln
        else:
            first_line[k], data[k] = ln, values
    if beyond:  # the k are distinct: a gap iff some k > n_rows - 1
        kmax = max(beyond)
        n_missing = kmax + 1 - n_rows
        k = int(np.flatnonzero(first_line == 0)[0])
        what = " (the start row)" if k == 0 else ""
        raise LogError(
            f"k = {k}{what} is missing: rows must be k = 0..lam without gaps, here lam = {kmax}"
            + (f" and {n_missing} k are missing" if n_missing > 1 else ""),
            source=source, column="k")
    return first_line, data


def _value(text: str, source: str | None, line: int, k: int, column: str) -> float:
    """One field of a data line as a finite float."""
    s = text.strip()
    if not s:
        raise LogError("empty value", source=source, line=line, k=k, column=column)
    try:
        v = float(s)
    except ValueError:
        raise LogError(f"not a number: {s!r}", source=source, line=line, k=k, column=column) from None
    if not math.isfinite(v):
        raise LogError(f"value is not finite: {s!r}", source=source, line=line, k=k, column=column)
    if v == 0.0 and any(c in "123456789" for c in s.lower().partition("e")[0]):
        raise LogError(f"{s!r} is too small for a double: it would read as 0", source=source, line=line, k=k, column=column)
    return v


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
    with open(path, "rb") as fh:
        raw = fh.read()
    if b"\x00" in raw:
        raise LogError("not CSV text (it contains NUL bytes: a binary file?)", source=source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LogError(f"not CSV text (not UTF-8: byte {exc.start} is {raw[exc.start]:#04x})", source=source) from None
    del raw  # the text alone is parsed: the bytes would double the memory of a large log
    return parse_log(text, source=source, n=n)


def format_log(log: MeasurementLog) -> str:
    """The CSV text of a log: its ``# tension_unit:`` line, its flags, the header, rows k = 0..lam
    (shortest round-trip numbers)."""
    out = io.StringIO()
    if log.tension_unit != UNSTATED:
        out.write(f"# tension_unit: {log.tension_unit}\n")
    out.writelines(format_flag(f) + "\n" for f in log.flags)
    out.write(",".join(log_columns(log.n, length=log.dl is not None, swivel=log.dsigma is not None,
                                   accelerometer=log.acc is not None)) + "\n")
    data = np.concatenate([a for a in (log.T, log.dl, log.dsigma, log.acc) if a is not None], axis=1)
    for k, row in enumerate(data):
        out.write(str(k) + "," + ",".join(repr(float(x)) for x in row) + "\n")
    return out.getvalue()


def with_start_as_set(log: MeasurementLog) -> MeasurementLog:
    """The log with its start row repeated as the first measurement set, shape (lam + 2, n).

    Row k = 1 is the start again (zero increments, the start tensions); the old rows k =
    1..lam become k = 2..lam + 1. The start's own measurements and equilibrium then enter the
    fit of Eq. (21), not only Eq. (15): the fitted pose of set k = 1 is the start pose (how
    the IRMA lab's homing code treats a run's first logged equilibrium). A flag of the start
    marks both rows 0 and 1, the others move with their rows.
    """
    def rep(a):
        return None if a is None else np.concatenate([a[:1], a], axis=0)
    return MeasurementLog(T=rep(log.T), dl=rep(log.dl), dsigma=rep(log.dsigma), source=log.source,
                          tension_unit=log.tension_unit, acc=rep(log.acc),
                          flags=renumber_flags(log.flags, [0] + list(range(log.lam + 1))))


def without_start_set(log: MeasurementLog) -> MeasurementLog:
    """The inverse of :func:`with_start_as_set`: ``log`` without its row k = 1, shape (lam, n). Row 1 must
    repeat row 0 exactly (else ValueError naming the columns that differ); its flags go with it."""
    arrays = {"T": log.T, "dl": log.dl, "dsigma": log.dsigma, "acc": log.acc}
    differ = [name for name, a in arrays.items() if a is not None and not np.array_equal(a[1], a[0])]
    if log.lam < 1 or differ:
        raise ValueError(f"{log.source or 'the log'}: its row 1 does not repeat the start row 0"
                         + (f" ({', '.join(differ)})" if differ else "") + ": it is not a log with its start as a set")

    def drop(a):
        return None if a is None else np.delete(a, 1, axis=0)
    return MeasurementLog(T=drop(log.T), dl=drop(log.dl), dsigma=drop(log.dsigma), source=log.source,
                          tension_unit=log.tension_unit, acc=drop(log.acc),
                          flags=renumber_flags(log.flags, [0] + list(range(2, log.lam + 1))))


def write_log(log: MeasurementLog, path) -> None:
    """Write ``log`` to ``path`` as CSV (see :func:`format_log`); reading it back gives identical arrays.
    Atomic (:func:`cdprlib.io.files.atomic_write_text`: the old file or the new one); the folder must exist."""
    atomic_write_text(path, format_log(log), make_parents=False)

"""Reading the measurement log's text (:mod:`cdprlib.io.logs`): its lines, comments, header and data rows.

The parts of :func:`cdprlib.io.logs.parse_log`, each a pass or a check over the CSV text;
a :class:`~cdprlib.io.logerrors.LogError` names the line and the column of any problem.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from .logcolumns import ABSOLUTE, CABLE_COLUMN, UNIT_LINE, UNIT_NAME, UNSTATED, absolute_columns, log_columns
from .logerrors import LogError
from .logflags import parse_flag

__all__ = ["csv_text", "csv_rows", "comments", "Header", "read_header", "data_rows", "field_value"]

#: Comment lines longer than this are cut before the csv module reads them (its field limit).
COMMENT_CHARS = 4096

#: Every column name of the absolute readings that does not end in a cable number.
_ABSOLUTE_NAMES = frozenset(c for f in ("acc", "incl") for c in absolute_columns(f, 0))

#: One line of a text, with its line end (\n, \r or \r\n), or the last line without one.
_LINE = re.compile(r"[^\r\n]*(?:\r\n|\r|\n)|[^\r\n]+\Z")


def csv_text(path, error=LogError) -> str:
    """The text of a CSV file: its bytes read once and decoded as UTF-8.

    ``error`` (a :class:`~cdprlib.io.logerrors.LogError` class) is raised, naming the file, for
    a file that is not text (NUL bytes: a binary file) or not UTF-8 (the first bad byte).
    OSError when the file cannot be read.
    """
    source = os.fspath(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    if b"\x00" in raw:
        raise error("not CSV text (it contains NUL bytes: a binary file?)", source=source)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"not CSV text (not UTF-8: byte {exc.start} is {raw[exc.start]:#04x})", source=source) from None


def csv_rows(text: str, source: str | None):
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
    lines = (ln[:COMMENT_CHARS] + "\n" if len(ln) > COMMENT_CHARS and ln.lstrip().startswith("#") else ln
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


def comments(rows, source: str | None) -> tuple[str, list, tuple | None, int]:
    """The ``# tension_unit:`` of the comment lines (:data:`~cdprlib.io.logcolumns.UNSTATED` without one), the flags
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
        m = UNIT_LINE.match(comment)
        if m is not None:
            if header is not None:
                raise LogError("'# tension_unit:' must come before the header line", source=source, line=ln)
            if unit_line is not None:
                raise LogError(f"'# tension_unit:' is repeated (first on line {unit_line})", source=source, line=ln)
            unit, unit_line = m.group(1), ln
            if not UNIT_NAME.match(unit):
                raise LogError(f"tension_unit must be a unit name like 'N' or 'permille_rated_torque', got {unit!r}",
                               source=source, line=ln)
    return unit, flags, header, n_data


@dataclass(frozen=True)
class Header:
    """What the header line says: the columns read (``wanted``, in order), their indices in a
    line (``col``), the line's width, n, the sensors, and the columns ignored. ``absolute``:
    the fields of the absolute readings the log holds (keys of
    :data:`~cdprlib.io.logcolumns.ABSOLUTE`), in the order of the columns."""

    wanted: list
    col: dict
    width: int
    n_log: int
    length: bool
    swivel: bool
    absolute: tuple
    ignored: list


def read_header(header: list[str], hline: int, source: str | None, n: int | None) -> Header:
    """The columns of the header line ``hline``: each needed one once (k, the T_i, the sensors')."""
    names = [h.strip() for h in header]
    seen: dict[str, int] = {}
    for j, name in enumerate(names):
        if name in seen and (name == "k" or CABLE_COLUMN.match(name) or name in _ABSOLUTE_NAMES):
            raise LogError(f"repeated column (also column {seen[name] + 1})", source=source, line=hline, column=name)
        seen.setdefault(name, j)
    indices = [int(m.group(2)) for m in (CABLE_COLUMN.match(x) for x in names) if m]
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
    absolute = tuple(f for f in ABSOLUTE if any(c in seen for c in absolute_columns(f, n_log)))
    if not (has["dl"] or has["dsigma"]):  # neither increment sensor: ask for both, as a full log has them
        has["dl"] = has["dsigma"] = True
    wanted = log_columns(n_log, length=has["dl"], swivel=has["dsigma"], accelerometer="acc" in absolute,
                         inclinometer="incl" in absolute, load_cell="tau" in absolute)
    for name in wanted:
        if name not in seen:
            full = log_columns(n_log)
            raise LogError(f"missing column (a log of n = {n_log} cables needs {', '.join(full)}; the dl_i or "
                           f"the dsigma_i of a sensor the robot does not have may be left out, all of them; "
                           "acc_x, acc_y, acc_z, roll, pitch, yaw_rel and tau_1..tau_n are optional, each group "
                           "all or none)",
                           source=source, line=hline, column=name)
    return Header(wanted=wanted, col={name: seen[name] for name in wanted}, width=len(names), n_log=n_log,
                  length=has["dl"], swivel=has["dsigma"], absolute=absolute,
                  ignored=[x for x in names if x not in wanted])


def data_rows(rows, hline: int, n_rows: int, head: Header, source: str | None) -> tuple[np.ndarray, np.ndarray]:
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
        values = [field_value(row[j], source, ln, k, name) for j, name in zip(cols, head.wanted[1:])]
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


def field_value(text: str, source: str | None, line: int, k: int, column: str) -> float:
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



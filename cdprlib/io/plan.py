"""The acquisition plan: the CSV file of the tension set-points a controller visits, in order.

Format
------
UTF-8 text, comma-separated, one header line, then one line per set-point::

    # any comment
    k,T_1,T_2,T_3
    0,40.0,40.0,40.0
    1,60.0,40.0,40.0
    2,80.0,40.0,40.0
    ...

* ``k``: the index of the row, 0, 1, 2, ... in the order of the file, without gaps.
  Row k = 0 is the start tensions T0 (the platform at rest there, not measured); the
  controller moves the set-points linearly from each row to the next, and a measurement
  set is recorded at every row k >= 1 (the rows of a measurement log of :mod:`cdprlib.io.logs`).
* ``T_i`` (i = 1..n): the tension set-point of cable i at row k, N, finite and > 0. A row
  may repeat the previous one (the platform stays where it is).

The header is required and is exactly ``k,T_1,...,T_n`` (spaces around the names are
ignored); n is its number of T columns. At least two rows: the start and one set. Lines
that start with ``#`` are comments, anywhere in the file; blank lines are skipped. Numbers
are anything Python's ``float`` reads; the writer uses the shortest representation that
reads back bit-identical.

Reading rejects, with a :class:`PlanError` (a :class:`~cdprlib.io.logerrors.LogError`, so a
``ValueError``, with the same message form: the file, the line, the column), a file that
is not UTF-8 text or is empty, a missing or wrong header, a line with another number of
fields than the header, a k that is not the next integer, a value that is empty, not a
number or not finite, a tension that is not > 0, fewer than two rows, and (when the
robot's n is given) another number of cables.
"""

from __future__ import annotations

import io
import os

import numpy as np

from .files import atomic_write_text
from .logerrors import LogError
from .logparse import csv_rows, csv_text, field_value

__all__ = ["PlanError", "plan_columns", "format_plan", "write_plan", "parse_plan", "read_plan"]


class PlanError(LogError):
    """An invalid acquisition plan (module docstring); the message and attributes of
    :class:`~cdprlib.io.logerrors.LogError`: ``"<source>: line <L> (k = <k>): column '<c>': <reason>"``."""


def plan_columns(n: int) -> list[str]:
    """The columns of a plan of ``n`` cables: ``["k", "T_1", ..., "T_n"]``."""
    return ["k"] + [f"T_{i}" for i in range(1, n + 1)]


def _check_tensions(T, source=None, lines=None) -> np.ndarray:
    """``T`` as a float (K + 1, n) array of finite tensions > 0 N, K >= 1; PlanError otherwise
    (``lines[k]``: the file line of row k, for the message)."""
    try:
        T = np.array(T, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise PlanError(f"the set-points must be an array of numbers ({exc})", source=source) from None
    if T.ndim != 2 or T.shape[1] == 0:
        raise PlanError(f"the set-points must have shape (K + 1, n), got {T.shape}", source=source)
    if T.shape[0] < 2:
        raise PlanError(f"a plan needs the start row k = 0 and at least one set k = 1, got {T.shape[0]} row(s)",
                        source=source)
    bad = ~np.isfinite(T) | ~(T > 0)
    if bad.any():
        k, i = (int(x) for x in np.argwhere(bad)[0])
        what = "not finite" if not np.isfinite(T[k, i]) else "not > 0 N (a slack cable is not modelled)"
        raise PlanError(f"tension is {what}: {float(T[k, i])!r}", source=source,
                        line=None if lines is None else int(lines[k]), k=k, column=f"T_{i + 1}")
    return T


def format_plan(T, comment_lines=()) -> str:
    """The CSV text of a plan (module docstring): the comments, the header, rows k = 0..K.

    Parameters
    ----------
    T : array (K + 1, n)
        The set-points, N (row 0 = the start T0), finite and > 0, K >= 1.
    comment_lines : iterable of str
        Lines written first, each as ``# <line>`` (a leading ``#`` is kept, not doubled);
        none may hold a line break.

    Returns
    -------
    str
        Shortest round-trip numbers: :func:`parse_plan` gives ``T`` back bit for bit.

    Raises
    ------
    PlanError
        For set-points that are not a valid plan; ValueError for a comment with a line break.
    """
    T = _check_tensions(T)
    out = io.StringIO()
    for line in comment_lines:
        line = str(line)
        if "\n" in line or "\r" in line:
            raise ValueError(f"a comment line of a plan must be one line, got {line!r}")
        out.write((line if line.startswith("#") else f"# {line}") + "\n")
    out.write(",".join(plan_columns(T.shape[1])) + "\n")
    for k, row in enumerate(T):
        out.write(str(k) + "," + ",".join(repr(float(x)) for x in row) + "\n")
    return out.getvalue()


def write_plan(path, T, comment_lines=()) -> None:
    """Write the plan ``T`` (K + 1, n), N, to ``path`` (:func:`format_plan`); atomic
    (:func:`cdprlib.io.files.atomic_write_text`: the old file or the new one); the folder must exist."""
    atomic_write_text(path, format_plan(T, comment_lines), make_parents=False)


def _header(row, line: int, source, n) -> int:
    """The number of cables of the header line ``row`` (``k,T_1,...,T_n``); PlanError naming the column."""
    names = [x.strip() for x in row]
    if names[0] != "k":
        hint = " (is the header line missing?)" if _is_number(names[0]) else ""
        raise PlanError(f"the header must be k,T_1,...,T_n, got {','.join(names)!r}{hint}",
                        source=source, line=line, column="k")
    if len(names) < 2:
        raise PlanError("the header has no tension column (expected k,T_1,...,T_n)", source=source, line=line,
                        column="T_1")
    for j, name in enumerate(names[1:], start=1):
        if name != f"T_{j}":
            raise PlanError(f"expected column 'T_{j}' here (the header must be k,T_1,...,T_n), got {name!r}",
                            source=source, line=line, column=f"T_{j}")
    if n is not None and len(names) - 1 != n:
        raise PlanError(f"the plan has columns for n = {len(names) - 1} cables, the robot has {n} cables",
                        source=source, line=line)
    return len(names) - 1


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _parse(text: str, source, n) -> np.ndarray:
    """The (K + 1, n) set-points of the plan text (module docstring)."""
    rows = ((ln, row) for ln, row in csv_rows(text, source) if not row[0].lstrip().startswith("#"))
    first = next(rows, None)
    if first is None:
        raise PlanError("empty plan: no header line (expected k,T_1,...,T_n)", source=source)
    hline, header = first
    n_plan = _header(header, hline, source, n)
    columns = plan_columns(n_plan)
    values, lines = [], []
    for ln, row in rows:
        k = len(values)
        if len(row) != n_plan + 1:
            raise PlanError(f"expected {n_plan + 1} fields like the header, got {len(row)}", source=source,
                            line=ln)
        ks = row[0].strip()
        if ks != str(k):
            raise PlanError(f"k must be {k} (rows are k = 0, 1, 2, ... in order, without gaps), got {ks!r}",
                            source=source, line=ln, column="k")
        values.append([field_value(x, source, ln, k, c) for x, c in zip(row[1:], columns[1:])])
        lines.append(ln)
    if len(values) < 2:
        what = "only the start row k = 0" if values else "no rows after the header"
        raise PlanError(f"{what}: a plan needs the start row k = 0 and at least one set k = 1", source=source,
                        line=lines[0] if lines else hline)
    return _check_tensions(np.array(values).reshape(len(values), n_plan), source, lines)


def parse_plan(text: str, source: str | None = None, n: int | None = None) -> np.ndarray:
    """The set-points of a plan's text (module docstring).

    Parameters
    ----------
    text : str
        The file's contents.
    source : str, optional
        A name for messages.
    n : int, optional
        The robot's number of cables; a plan with another n is rejected.

    Returns
    -------
    ndarray, shape (K + 1, n)
        The set-points, N: row 0 the start T0, rows 1..K the sets.

    Raises
    ------
    PlanError
        Naming the line and the column.
    """
    try:
        return _parse(text, source, n)
    except PlanError:
        raise
    except LogError as exc:  # the shared readers' (csv_rows, field_value) errors, as a plan's
        raise PlanError(exc.reason, source=exc.source, line=exc.line, k=exc.k, column=exc.column) from None


def read_plan(path_or_text, n: int | None = None) -> np.ndarray:
    """Read and validate a plan: a file, or its text (module docstring).

    Parameters
    ----------
    path_or_text : str or path-like
        The plan file (CSV); a ``str`` holding a line break is the text itself.
    n : int, optional
        The robot's number of cables; a plan with another n is rejected.

    Returns
    -------
    ndarray, shape (K + 1, n)
        The set-points, N: row 0 the start T0, rows 1..K the sets (K >= 1).

    Raises
    ------
    PlanError
        (a ``ValueError``) naming the file, the line and the column.
    OSError
        When the file cannot be read.
    """
    if isinstance(path_or_text, str) and ("\n" in path_or_text or "\r" in path_or_text):
        return parse_plan(path_or_text, n=n)
    return parse_plan(csv_text(path_or_text, PlanError), source=os.fspath(path_or_text), n=n)

"""The IRMA controller log's lines: their fields, and the equilibria they make, grouped by timestamp.

No header; one line per drive per recorded equilibrium, the 11 comma-separated fields of
:data:`~cdprlib.io.irma.LOG_FIELDS`. The drives of one equilibrium share its timestamp.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from .constants import ACTUATOR_STATUS, LOG_FIELDS
from .errors import IrmaFormatError

__all__ = ["parse_lines", "LoggedEquilibria", "group_equilibria"]

_INT = re.compile(r"^[+-]?[0-9]+$")
#: The fields (0-based) that hold integers: message type, drive id, mode, the two counts, state.
_INT_FIELDS = frozenset({0, 2, 3, 4, 8, 9})


def parse_lines(text: str, source: str) -> list[tuple[int, list]]:
    """The lines of a controller log, read and checked one by one.

    Parameters
    ----------
    text : str
        The file's text.
    source : str
        The file (for messages).

    Returns
    -------
    list of (int, list)
        (1-based line number, its 11 values) of every non-blank line: int where the field
        is a count or an id, float otherwise.

    Raises
    ------
    IrmaFormatError
        Naming the line and the field: a wrong field count, an empty, non-numeric or
        non-finite value, a message type that is not an actuator status, a negative
        drive id, or no line at all.
    """
    out = []
    for ln, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(LOG_FIELDS):
            hint = "" if out else (": is this an IRMA controller log? (no header; per line: "
                                   + ", ".join(LOG_FIELDS) + ")")
            raise IrmaFormatError(f"expected {len(LOG_FIELDS)} comma-separated fields, got {len(fields)}{hint}",
                                  source=source, line=ln)
        vals = [_value(s, j, ln, source, first=not out) for j, s in enumerate(fields)]
        if vals[0] != ACTUATOR_STATUS:
            raise IrmaFormatError(f"expected message type {ACTUATOR_STATUS} (actuator status), got {vals[0]}",
                                  source=source, line=ln, field=LOG_FIELDS[0], field_number=1)
        if vals[2] < 0:
            raise IrmaFormatError(f"a drive id is a non-negative integer, got {vals[2]}",
                                  source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        out.append((ln, vals))
    if not out:
        raise IrmaFormatError("empty log: no line", source=source)
    return out


def _value(s: str, j: int, ln: int, source: str, first: bool) -> int | float:
    """Field ``j`` (0-based) of line ``ln`` (``first``: the file's first data line)."""
    s = s.strip()

    def fail(reason):
        raise IrmaFormatError(reason, source=source, line=ln, field=LOG_FIELDS[j], field_number=j + 1)

    if not s:
        fail("empty value")
    if j in _INT_FIELDS:
        if not _INT.match(s):
            fail(f"expected an integer, got {s!r}" + (": is this an IRMA controller log?" if first and j == 0 else ""))
        return int(s)
    try:
        v = float(s)
    except ValueError:
        fail(f"not a number: {s!r}" + (": is this an IRMA controller log?" if first else ""))
    if not math.isfinite(v):
        fail(f"value is not finite: {s!r}")
    return v


@dataclass(frozen=True, eq=False)
class LoggedEquilibria:
    """The logged equilibria, in time order: the lines of each, one per cable.

    Attributes
    ----------
    timestamps : tuple of float
        The timestamp of each logged equilibrium ``e``, s, ascending.
    table : ndarray, shape (m, n, 11)
        The values of the line of equilibrium ``e`` and cable ``i`` (the fields of
        :data:`~cdprlib.io.irma.LOG_FIELDS`).
    line_of : ndarray, shape (m, n)
        The file line of each.
    in_time_order : bool
        Whether the file's lines came in time order.
    """

    timestamps: tuple
    table: np.ndarray
    line_of: np.ndarray
    in_time_order: bool


def group_equilibria(rows: list[tuple[int, list]], ids: list[int], ids_from: str, source: str) -> LoggedEquilibria:
    """Group the lines of :func:`parse_lines` by timestamp into equilibria, one line per cable.

    Parameters
    ----------
    rows : list of (int, list)
        The lines, as :func:`parse_lines` returns them.
    ids : list of int
        The drive id of each cable, in cable order.
    ids_from : str
        Where ``ids`` came from (for messages).
    source : str
        The file (for messages).

    Returns
    -------
    LoggedEquilibria

    Raises
    ------
    IrmaFormatError
        Naming the line: a drive id that is not one of ``ids``, a drive twice at a
        timestamp, or a timestamp without a line for every drive.
    """
    groups: dict[float, dict[int, tuple[int, list]]] = {}
    first_line: dict[float, int] = {}
    last_t, in_order = -math.inf, True
    for ln, v in rows:
        t, drive = v[1], v[2]
        if drive not in ids:
            raise IrmaFormatError(f"unknown drive id {drive}: the cables are drives {', '.join(map(str, ids))} "
                                  f"(from {ids_from})", source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        if t < last_t:
            in_order = False
        last_t = max(last_t, t)
        g = groups.setdefault(t, {})
        first_line.setdefault(t, ln)
        if drive in g:
            raise IrmaFormatError(f"drive {drive} appears twice at timestamp {v[1]!r} s (first on line {g[drive][0]})",
                                  source=source, line=ln, field=LOG_FIELDS[2], field_number=3)
        g[drive] = (ln, v)
    times = sorted(groups)
    for t in times:
        missing = [d for d in ids if d not in groups[t]]
        if missing:
            lines = sorted(ln for ln, _ in groups[t].values())
            raise IrmaFormatError(
                f"the equilibrium at timestamp {t!r} s (line(s) {', '.join(map(str, lines))}) has no line for drive(s) "
                f"{', '.join(map(str, missing))}: every equilibrium needs every drive once",
                source=source, line=first_line[t], field=LOG_FIELDS[2], field_number=3)
    table = np.array([[groups[t][d][1] for d in ids] for t in times], dtype=float)
    line_of = np.array([[groups[t][d][0] for d in ids] for t in times])
    return LoggedEquilibria(timestamps=tuple(float(t) for t in times), table=table, line_of=line_of,
                            in_time_order=in_order)

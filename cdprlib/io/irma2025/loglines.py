"""The 2025 controller log's lines: their fields, the split into homing and experiment, the samples.

:func:`parse_log_text` reads the text into one array per message type (types 3, 5 and 6)
with the line number of each row, and splits the log at its first long time gap;
:func:`group_samples` makes the rows of one part samples (n type-3 lines with ids 0..n-1,
then one type-5 line when the log has them) and measures the spread of their time stamps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..irma.errors import IrmaFormatError
from .constants import ACTUATOR_FIELDS, EXTRAS_FIELDS, INCLINOMETER_FIELDS, MESSAGE_TYPES

__all__ = ["LogLines", "Samples", "group_samples", "parse_log_text"]

_FIELDS = {3: ACTUATOR_FIELDS, 5: INCLINOMETER_FIELDS, 6: EXTRAS_FIELDS}
#: The type-3 fields that hold integers (the id is checked against the robot).
_INTEGER_FIELDS = ("id", "op_mode", "motor_position", "motor_speed", "aux_position", "state")


@dataclass(frozen=True, eq=False)
class LogLines:
    """The data lines of a log by message type, split into homing part and experiment.

    Attributes
    ----------
    source : str
        The file.
    n_lines : int
        Data lines read (blank lines are skipped).
    rows : dict of int to ndarray, shape (L, k)
        For each type 3, 5 and 6, its lines' fields as numbers (k = 14, 5, 12), file order.
    lines : dict of int to ndarray of int, shape (L,)
        The 1-based line number of each row of ``rows``.
    first_experiment_line : int
        The line that starts the experiment (the first after the gap).
    gap : float
        The gap between the two parts, s.
    """

    source: str
    n_lines: int
    rows: dict
    lines: dict
    first_experiment_line: int
    gap: float

    def part(self, kind: int, experiment: bool) -> tuple[np.ndarray, np.ndarray]:
        """(rows, line numbers) of message type ``kind`` in the homing part or the experiment."""
        mask = (self.lines[kind] >= self.first_experiment_line) == experiment
        return self.rows[kind][mask], self.lines[kind][mask]


@dataclass(frozen=True, eq=False)
class Samples:
    """The samples of one part of a log.

    Attributes
    ----------
    act : ndarray, shape (N, n, 14)
        The type-3 fields of each sample, cable by cable
        (:data:`~cdprlib.io.irma2025.constants.ACTUATOR_FIELDS`).
    incl : ndarray, shape (N, 5) or None
        The type-5 fields of each sample (angles in degrees); None without type-5 lines.
    t : ndarray, shape (N,)
        The time of each sample, s: that of its type-5 line, else of its id-0 line.
    spread : float
        The largest spread (max - min) of the time stamps within one sample, s.
    first_line : ndarray of int, shape (N,)
        The line of each sample's first line.
    """

    act: np.ndarray
    incl: np.ndarray | None
    t: np.ndarray
    spread: float
    first_line: np.ndarray


def _number(text: str, source: str, line: int, kind: int, k: int) -> float:
    name = _FIELDS[kind][k]
    try:
        x = float(text)
    except ValueError:
        raise IrmaFormatError(f"not a number: {text.strip()!r}", source=source, line=line, field=name,
                              field_number=k + 1) from None
    if not math.isfinite(x):
        raise IrmaFormatError(f"not finite: {text.strip()!r}", source=source, line=line, field=name,
                              field_number=k + 1)
    if kind == 3 and name in _INTEGER_FIELDS and x != int(x):
        raise IrmaFormatError(f"must be an integer, got {text.strip()!r}", source=source, line=line, field=name,
                              field_number=k + 1)
    return x


def _message_type(text: str, source: str, line: int) -> int:
    try:
        kind = int(text)
    except ValueError:
        raise IrmaFormatError(f"not a message type: {text.strip()!r}", source=source, line=line, field="type",
                              field_number=1) from None
    if kind in (1, 2, 4):
        raise IrmaFormatError(f"message type {kind} ({MESSAGE_TYPES[kind]}) is not read (only types 3, 5 and 6: "
                              "the 2025 logs hold no other)", source=source, line=line, field="type", field_number=1)
    if kind not in _FIELDS:
        raise IrmaFormatError(f"unknown message type {kind} (3, 5 and 6 are read)", source=source, line=line,
                              field="type", field_number=1)
    return kind


def parse_log_text(text: str, source: str, split_gap: float) -> LogLines:
    """Parse a 2025 controller log and split it at its first time gap longer than ``split_gap`` (s).

    Raises
    ------
    IrmaFormatError
        Naming the line and the field: a wrong field count, a value that is not a finite
        number (or not an integer where one is due), a message type other than 3, 5, 6,
        a time that goes back, no data line, or no gap.
    """
    rows = {3: [], 5: [], 6: []}
    lines = {3: [], 5: [], 6: []}
    times, where = [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        parts = raw.split(",")
        kind = _message_type(parts[0], source, number)
        if len(parts) != len(_FIELDS[kind]):
            raise IrmaFormatError(f"a type-{kind} line ({MESSAGE_TYPES[kind]}) has {len(_FIELDS[kind])} fields, "
                                  f"this one {len(parts)}", source=source, line=number)
        values = [_number(p, source, number, kind, k) for k, p in enumerate(parts)]
        if times and values[1] < times[-1]:
            raise IrmaFormatError(f"the time goes back ({values[1]!r} s after {times[-1]!r} s)", source=source,
                                  line=number, field="t", field_number=2)
        rows[kind].append(values)
        lines[kind].append(number)
        times.append(values[1])
        where.append(number)
    if not times:
        raise IrmaFormatError("no data line: not a controller log", source=source)
    dt = np.diff(np.array(times))
    big = np.flatnonzero(dt > split_gap)
    if big.size == 0:
        raise IrmaFormatError(f"no time gap longer than {split_gap:g} s: the homing part cannot be told from the "
                              "experiment", source=source)
    arrays = {k: np.array(v, dtype=np.float64).reshape(-1, len(_FIELDS[k])) for k, v in rows.items()}
    numbers = {k: np.array(v, dtype=np.int64) for k, v in lines.items()}
    return LogLines(source=source, n_lines=len(times), rows=arrays, lines=numbers,
                    first_experiment_line=where[int(big[0]) + 1], gap=float(dt[big[0]]))


def group_samples(act: np.ndarray, act_lines: np.ndarray, incl: np.ndarray | None, incl_lines: np.ndarray | None,
                  n: int, source: str, max_spread: float, part: str) -> Samples:
    """The samples of one part: each n type-3 lines with ids 0..n-1 in order, then one type-5 line if ``incl``.

    Parameters
    ----------
    act, act_lines : ndarray, shapes (L, 14) and (L,)
        The part's type-3 rows and their line numbers.
    incl, incl_lines : ndarray, shapes (M, 5) and (M,), or None
        The part's type-5 rows and line numbers; None when the log has no type-5 line.
    n : int
        The number of cables.
    source : str
        The file, for messages.
    max_spread : float
        The largest spread of a sample's time stamps tolerated, s.
    part : str
        ``"homing part"`` or ``"experiment"``, for messages.

    Raises
    ------
    IrmaFormatError
        Naming the line: a wrong or repeated id, a sample left incomplete, a missing or
        misplaced type-5 line, a spread over ``max_spread``.
    """
    if act.shape[0] == 0:
        raise IrmaFormatError(f"the {part} has no type-3 line", source=source)
    ids = act[:, 2]
    expect = np.arange(act.shape[0]) % n
    bad = np.flatnonzero(ids != expect)
    if bad.size:
        i = int(bad[0])
        raise IrmaFormatError(f"expected the line of id {int(expect[i])} (each sample has ids 0..{n - 1} in order)"
                              f", got id {ids[i]:g}", source=source, line=int(act_lines[i]), field="id",
                              field_number=3)
    if act.shape[0] % n:
        raise IrmaFormatError(f"the {part} ends within a sample (ids 0..{int(ids[-1]):d} of {n})", source=source,
                              line=int(act_lines[-1]))
    N = act.shape[0] // n
    A = act.reshape(N, n, act.shape[1])
    first = act_lines.reshape(N, n)
    stamps = A[:, :, 1]
    t = stamps[:, 0].copy()
    if incl is not None:
        _check_incl_places(first, incl_lines, N, source, part)
        stamps = np.concatenate([stamps, incl[:, 1:2]], axis=1)
        t = incl[:, 1].copy()
    spreads = stamps.max(axis=1) - stamps.min(axis=1)
    if spreads.size and spreads.max() > max_spread:
        k = int(np.argmax(spreads > max_spread))
        raise IrmaFormatError(f"the time stamps of one sample spread over {spreads[k] * 1e3:.4g} ms (at most "
                              f"{max_spread * 1e3:g} ms tolerated)", source=source, line=int(first[k, 0]),
                              field="t", field_number=2)
    return Samples(act=A, incl=incl, t=t, spread=float(spreads.max()), first_line=first[:, 0].copy())


def _check_incl_places(act_lines: np.ndarray, incl_lines: np.ndarray, N: int, source: str, part: str) -> None:
    """Each sample's type-5 line comes after its type-3 lines and before the next sample's."""
    M = incl_lines.size
    for k in range(min(N, M)):
        after_last = incl_lines[k] > act_lines[k, -1]
        before_next = k + 1 >= N or incl_lines[k] < act_lines[k + 1, 0]
        if not after_last:
            raise IrmaFormatError(f"a type-5 line (inclinometer) within sample {k} of the {part}, before its "
                                  "last type-3 line", source=source, line=int(incl_lines[k]))
        if not before_next:
            raise IrmaFormatError(f"sample {k} of the {part} has no type-5 line (inclinometer) after its type-3 "
                                  "lines", source=source, line=int(act_lines[k + 1, 0]))
    if M != N:
        line = int(incl_lines[N]) if M > N else int(act_lines[M, 0])
        what = "a type-5 line outside any sample" if M > N else f"sample {M} of the {part} has no type-5 line"
        raise IrmaFormatError(what + f" ({M} type-5 lines for {N} samples)", source=source, line=line)

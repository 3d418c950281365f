"""The measurement log's error and warning (:mod:`cdprlib.io.logs`).

Both are exported by :mod:`cdprlib.io.logs` too, where the format they report on is
described; they live here so that the modules the format is read with can raise them.
"""

from __future__ import annotations

__all__ = ["LogError", "LogWarning"]


class LogError(ValueError):
    """An invalid measurement log.

    The message reads ``"<source>: line <L> (k = <k>): column '<c>': <reason>"`` with the
    parts that do not apply left out. The parts are attributes too.

    Attributes
    ----------
    reason : str
        What is wrong, without the location.
    source : str or None
        The file (or the name given for messages).
    line : int or None
        1-based line of the file (the header is line 1).
    k : int or None
        The set index of the row, when known.
    column : str or None
        The column name.
    """

    def __init__(self, reason: str, *, source=None, line=None, k=None, column=None) -> None:
        self.reason, self.source, self.line, self.k, self.column = reason, source, line, k, column
        parts = []
        if source is not None:
            parts.append(str(source))
        where = []
        if line is not None:
            where.append(f"line {line}")
        if k is not None:
            where.append(f"(k = {k})" if line is not None else f"row k = {k}")
        if where:
            parts.append(" ".join(where))
        if column is not None:
            parts.append(f"column '{column}'")
        parts.append(reason)
        super().__init__(": ".join(parts))

    def __reduce__(self):
        return (_rebuild, (type(self), self.reason, self.source, self.line, self.k, self.column))


def _rebuild(cls, reason, source, line, k, column):
    return cls(reason, source=source, line=line, k=k, column=column)


class LogWarning(UserWarning):
    """A notice about a log that is still valid (e.g. an ignored column)."""

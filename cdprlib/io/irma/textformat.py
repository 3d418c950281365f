"""Numbers as text: as the lab's controllers print them, and as the readers' reports give them.

:func:`g6` writes a number to 6 significant digits (the print precision of the controllers'
logs, and the reports'); :func:`or_na` writes a number in a given format, or ``n/a`` where
there is none (None). Used by :mod:`cdprlib.io.irma.reports` and by the 2025 log's writer
and report (:mod:`cdprlib.io.irma2025`).
"""

from __future__ import annotations

__all__ = ["g6", "or_na"]


def g6(x) -> str:
    """A real number ``x`` (anything ``float`` takes) to 6 significant digits: ``format(float(x), ".6g")``."""
    return format(float(x), ".6g")


def or_na(x, fmt: str = ".6g") -> str:
    """``x`` in the format ``fmt`` (``format(x, fmt)``), or ``"n/a"`` when ``x`` is None."""
    return "n/a" if x is None else format(x, fmt)

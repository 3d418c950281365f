"""The flags of a measurement log: comment lines that mark a set whose reading is doubtful.

An importer of a real controller's log (:func:`cdprlib.io.irma.read_irma_log`) marks the
sets that the model may not describe: ``unsettled``, a drive still moving when the set
was recorded (the model is static), and ``slack``, a cable whose tension or motor torque
pushes or is near zero (the model's cables pull). A flag is kept with the log, as a
tuple ``(k, kind, text)`` of the ``flags`` of a :class:`~cdprlib.io.logs.MeasurementLog`,
and in its file as a comment line (see :mod:`cdprlib.io.logs`)::

    # unsettled: k=7 cable=2 drive=4 speed=8.41 mm/s (142747 counts/s)
    # slack: k=12 cable=3 drive=6 torque=4 permille_rated_torque: pushes

``k`` is the row of the log (0..lam) and ``kind`` one of :data:`FLAG_KINDS`; ``text`` is
free (one line, no double quote, at most :data:`MAX_FLAG_TEXT` characters). A flag only
informs: the calibration uses every set all the same. A comment of another form
(``# remark: ...``, ``# slack`` without ``k=``) is no flag, and is ignored as before.
"""

from __future__ import annotations

import re

__all__ = ["FLAG_KINDS", "MAX_FLAG_TEXT", "parse_flag", "format_flag", "flag_problem", "renumber_flags"]

#: The kinds of flag: a drive still moving (``unsettled``), a cable that pushes or barely pulls (``slack``).
FLAG_KINDS = ("unsettled", "slack")
#: The longest text of a flag, characters.
MAX_FLAG_TEXT = 400
#: The most digits of a k that can be a row (a longer one is out of range).
_K_DIGITS = 18

_FLAG = re.compile(r"^#\s*(" + "|".join(FLAG_KINDS) + r")\s*:\s*k\s*=\s*([0-9]+)(?=\s|$)\s*(.*?)\s*$")
_TEXT = re.compile(r'^[^"\x00-\x1f\x7f\u2028\u2029\x85]*$')


def parse_flag(line: str) -> tuple | None:
    """The flag ``(k, kind, text)`` of a comment line, or None when the line is no flag.

    ``k`` is an int, or the digits as a str when there are more than 18 of them (no
    row of a log; :func:`flag_problem` says so).
    """
    m = _FLAG.match(line.strip())
    if m is None:
        return None
    digits = m.group(2)
    k = int(digits) if len(digits) <= _K_DIGITS else digits
    return (k, m.group(1), m.group(3))


def format_flag(flag: tuple) -> str:
    """The comment line of a flag ``(k, kind, text)``, without the newline."""
    k, kind, text = flag
    return f"# {kind}: k={k}" + (f" {text}" if text else "")


def flag_problem(flag, lam: int) -> str | None:
    """What is wrong with ``flag`` for a log of ``lam`` measurement sets (None: nothing).

    A flag is a tuple ``(k, kind, text)``: k an int in 0..lam, kind one of
    :data:`FLAG_KINDS`, text a str of one line without a double quote (the CSV reader
    would drop it), at most :data:`MAX_FLAG_TEXT` characters, without spaces at its ends.
    """
    if not isinstance(flag, tuple) or len(flag) != 3:
        return f"a flag is a tuple (k, kind, text), got {flag!r}"
    k, kind, text = flag
    if kind not in FLAG_KINDS:
        return f"flag kind {kind!r}: expected one of " + ", ".join(FLAG_KINDS)
    if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= lam:
        shown = k if not isinstance(k, str) or len(k) <= 24 else f"{k[:12]}...({len(k)} digits)"
        return f"{kind} flag k = {shown}: not a row of the log (k = 0..{lam})"
    if not isinstance(text, str) or len(text) > MAX_FLAG_TEXT or not _TEXT.match(text) or text != text.strip():
        return (f"{kind} flag text {text!r}: expected one line of at most {MAX_FLAG_TEXT} characters, without "
                "a double quote or spaces at its ends")
    return None


def renumber_flags(flags: tuple, rows) -> tuple:
    """The flags of a log made of the rows ``rows`` of another (``rows[j]``: the old k of new row j).

    A flag follows its row: it is kept at every new row made of its old one (twice when
    the row is repeated), and dropped with a row left out.
    """
    rows = [int(r) for r in rows]
    return tuple((j, kind, text) for k, kind, text in flags for j, r in enumerate(rows) if r == k)

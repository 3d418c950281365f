"""The configuration's JSON text: where each value starts (for messages), and typed getters.

A value of a parsed configuration is named by its *key path*, a tuple of object keys
(str) and array indices (int) from the top, ``("actuator", 4, "pulley", "radius")``,
printed ``actuator[4].pulley.radius`` (:func:`key_path`). A key may hold any character,
a dot or a bracket included: the tuple is what is looked up, the string only what a
message shows.

Finding a position can never loop: the scan of :func:`value_lines` consumes at least one
character of the text at every step, and :meth:`JsonText.line` drops one key of the path
at every step.
"""

from __future__ import annotations

import bisect
import json
import math
import re
import sys
from numbers import Real
from typing import Any, NoReturn

import numpy as np

from .errors import IrmaFormatError, read_text

__all__ = ["key_path", "value_lines", "describe", "JsonText", "load_json"]

_WS = re.compile(r"[ \t\n\r]*")


def _parse_int(digits: str) -> int | float:
    """A JSON integer: an int, or a float (inf) when it has more digits than Python converts
    to an int (``sys.get_int_max_str_digits()``, 4300 by default), which json.loads would
    refuse with a bare ValueError: such a number is then a value too large, at its key."""
    limit = sys.get_int_max_str_digits() if hasattr(sys, "get_int_max_str_digits") else 0
    return int(digits) if not limit or len(digits.lstrip("-")) <= limit else float(digits)


_DECODER = json.JSONDecoder(parse_int=_parse_int)
_CLOSE = {"{": "}", "[": "]"}


def key_path(path: tuple) -> str:
    """A key path as messages print it: ``("actuator", 4, "pulley")`` -> ``"actuator[4].pulley"``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def value_lines(text: str) -> dict[tuple, int]:
    """The 1-based line where each value of a JSON text starts, by key path.

    Parameters
    ----------
    text : str
        A JSON text (one value; what follows it is not read).

    Returns
    -------
    dict
        ``{key path: line}`` for every value, the top-level one at ``()``; a key that an
        object repeats names its last value, the one ``json.loads`` keeps. Lines are
        counted by ``"\\n"``, as ``json.JSONDecodeError`` counts them. Only for
        messages: ``{}`` when the text is not JSON after all.
    """
    try:
        starts = _value_starts(text)
    except ValueError:  # json.JSONDecodeError included
        return {}
    newlines = [m.start() for m in re.finditer("\n", text)]
    return {p: bisect.bisect_left(newlines, pos) + 1 for p, pos in starts.items()}


def _skip(text: str, i: int) -> int:
    return _WS.match(text, i).end()


def _value_starts(text: str) -> dict[tuple, int]:
    """The offset where each value starts, by key path; ValueError when the text is not JSON.

    One loop over the text, no recursion: each step consumes at least one character (an
    opening or closing bracket, a comma, a key and its colon, or a scalar), so there are
    at most ``len(text) + 1`` steps.
    """
    starts: dict[tuple, int] = {}
    open_: list[list] = []  # the containers around the scan: [opening bracket, key path, next index]
    path: tuple = ()
    i = _skip(text, 0)
    while True:
        if path in starts:  # a repeated key: its last value is the one parsed
            for p in [p for p in starts if p[:len(path)] == path]:
                del starts[p]
        starts[path] = i
        c = text[i:i + 1]
        if c in ("{", "["):
            i = _skip(text, i + 1)
            if text[i:i + 1] == _CLOSE[c]:
                i += 1  # an empty container
            else:
                open_.append([c, path, 0])
                path, i = _member(text, i, open_[-1])
                continue
        else:
            i = _DECODER.raw_decode(text, i)[1]  # a scalar, or ValueError
        while True:  # after a value: the next member of the innermost container, or its end
            if not open_:
                return starts
            i = _skip(text, i)
            c = text[i:i + 1]
            close = _CLOSE[open_[-1][0]]
            if c == ",":
                path, i = _member(text, _skip(text, i + 1), open_[-1])
                break
            if c != close:
                raise ValueError(f"expected ',' or {close!r} at offset {i}")
            open_.pop()
            i += 1


def _member(text: str, i: int, container: list) -> tuple[tuple, int]:
    """(key path, offset of its value) of the member of ``container`` that starts at ``i``."""
    bracket, path, index = container
    if bracket == "[":
        container[2] = index + 1
        return path + (index,), i
    if text[i:i + 1] != '"':
        raise ValueError(f"expected a key at offset {i}")
    key, i = _DECODER.raw_decode(text, i)
    i = _skip(text, i)
    if text[i:i + 1] != ":":
        raise ValueError(f"expected ':' at offset {i}")
    return path + (key,), _skip(text, i + 1)


def describe(value: Any) -> str:
    """A JSON value in words, for messages: ``string 'RPY'``, ``an array of 2 element(s)``."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"an array of {len(value)} element(s)"
    if value is None:
        return "null"
    return f"{type(value).__name__} {value!r}"


class JsonText:
    """A configuration file's parsed JSON, its text, and the errors that name its keys.

    Parameters
    ----------
    text : str
        The file's text.
    source : str
        The file (for messages).
    data : object
        The parsed value (``json.loads`` of ``text``; see :func:`load_json`).
    """

    def __init__(self, text: str, source: str, data: Any) -> None:
        self.text, self.source, self.data = text, source, data
        self._lines: dict[tuple, int] | None = None

    def line(self, path: tuple) -> int | None:
        """The line where the value at ``path`` starts; for a missing key, that of the closest
        enclosing value that is there; None when there is none below the top level."""
        if self._lines is None:
            self._lines = value_lines(self.text)
        while path:  # each step drops the last key: at most len(path) steps
            if path in self._lines:
                return self._lines[path]
            path = path[:-1]
        return None

    def fail(self, reason: str, path: tuple | None = None) -> NoReturn:
        """Raise the :class:`~cdprlib.io.irma.IrmaFormatError` naming the file, the line and the key path."""
        raise IrmaFormatError(reason, source=self.source, line=None if path is None else self.line(path),
                              field=None if path is None else key_path(path))

    def number(self, value: Any, path: tuple) -> float:
        """``value`` (found at ``path``) as a finite float; else the error naming ``path``."""
        if isinstance(value, bool) or not isinstance(value, Real):
            self.fail(f"expected a number, got {describe(value)}", path)
        try:
            x = float(value)
        except OverflowError:
            self.fail(f"{value} is too large for a float", path)
        if not math.isfinite(x):
            self.fail(f"must be finite, got {x!r}", path)
        return x

    def vector(self, value: Any, path: tuple) -> np.ndarray:
        """(3,) a 3-vector stored as a column ``[[x], [y], [z]]`` or flat ``[x, y, z]``."""
        if not isinstance(value, list) or len(value) != 3:
            self.fail(f"expected a 3-vector [[x], [y], [z]], got {describe(value)}", path)
        out = []
        for j, item in enumerate(value):
            if isinstance(item, list):
                if len(item) != 1:
                    self.fail(f"expected a 3-vector [[x], [y], [z]]: element {j + 1} has {len(item)} values", path)
                item = item[0]
            out.append(self.number(item, path + (j,)))
        return np.array(out)

    def mapping(self, value: Any, path: tuple, keys: tuple[str, ...]) -> dict:
        """``value`` (found at ``path``), which must be an object with the ``keys``."""
        if not isinstance(value, dict):
            self.fail(f"expected an object, got {describe(value)}", path)
        for key in keys:
            if key not in value:
                self.fail("missing", path + (key,))
        return value


def load_json(path) -> JsonText:
    """Read and parse a configuration file.

    Parameters
    ----------
    path : str or path-like
        The file (UTF-8, an optional byte-order mark).

    Returns
    -------
    JsonText
        Its ``data`` as ``json.loads`` parses the text, except that an integer of more
        digits than Python converts to an int (4300 by default; ``json.loads`` raises a
        bare ValueError) is read as the float it would be, inf: too large, an error at
        its own key when the reader looks at it.

    Raises
    ------
    IrmaFormatError
        When the file cannot be read or is not JSON (naming the line).
    """
    source, text = read_text(path, "an IRMA configuration", "not JSON text")
    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        data = _DECODER.decode(text)
    except json.JSONDecodeError as exc:
        raise IrmaFormatError(f"not JSON (column {exc.colno}: {exc.msg}): is this an IRMA configuration?",
                              source=source, line=exc.lineno) from None
    except RecursionError:
        raise IrmaFormatError("not an IRMA configuration (nested too deeply)", source=source) from None
    return JsonText(text, source, data)

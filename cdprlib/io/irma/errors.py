"""The IRMA readers' error, and their reading of a file into text.

Both readers (:func:`~cdprlib.io.irma.read_irma_robot`, :func:`~cdprlib.io.irma.read_irma_log`)
raise :class:`IrmaFormatError` for bad input, naming the file, the line and the field.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["IrmaFormatError", "read_text"]


class IrmaFormatError(ValueError):
    """An IRMA configuration or controller log that cannot be read.

    The message reads ``"<file>: line <L>: field <f>: <reason>"`` with the parts that do
    not apply left out; for a log, the field is its number and name (``field 7 (motor
    torque)``), for a configuration its key path (``field 'actuator[4].pulley.radius'``).

    Attributes
    ----------
    reason : str
        What is wrong, without the location.
    source : str or None
        The file.
    line : int or None
        1-based line of the file.
    field : str or None
        The log field's name, or the configuration's key path.
    field_number : int or None
        The 1-based field number of a log line.
    """

    def __init__(self, reason: str, *, source=None, line=None, field=None, field_number=None) -> None:
        self.reason, self.source, self.line = reason, source, line
        self.field, self.field_number = field, field_number
        parts = []
        if source is not None:
            parts.append(str(source))
        if line is not None:
            parts.append(f"line {line}")
        if field is not None:
            parts.append(f"field {field_number} ({field})" if field_number is not None else f"field '{field}'")
        parts.append(reason)
        super().__init__(": ".join(parts))

    def __reduce__(self):
        return (_rebuild, (type(self), self.reason, self.source, self.line, self.field, self.field_number))


def _rebuild(cls, reason, source, line, field, field_number):
    return cls(reason, source=source, line=line, field=field, field_number=field_number)


def read_text(path, what: str, not_text: str) -> tuple[str, str]:
    """The file ``path`` as UTF-8 text.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file should be, for the message when it is a directory
        (``"an IRMA controller log"``).
    not_text : str
        The message when it holds NUL bytes (``"not a controller log"``).

    Returns
    -------
    source : str
        ``path`` as a string (the name the messages use).
    text : str
        The file's contents.

    Raises
    ------
    IrmaFormatError
        When the file cannot be read, is a directory, holds NUL bytes or is not UTF-8.
    """
    source = os.fspath(path)
    try:
        raw = Path(source).read_bytes()
    except FileNotFoundError:
        raise IrmaFormatError("file does not exist", source=source) from None
    except IsADirectoryError:
        raise IrmaFormatError(f"is a directory, not {what}", source=source) from None
    except OSError as exc:
        raise IrmaFormatError(f"cannot read file: {exc.strerror or exc}", source=source) from exc
    if b"\x00" in raw:
        raise IrmaFormatError(f"{not_text} (it contains NUL bytes: a binary file?)", source=source)
    try:
        return source, raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise IrmaFormatError(f"not UTF-8 text (invalid byte at offset {exc.start})", source=source) from None

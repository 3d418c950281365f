"""The files a subcommand writes: never one of its inputs, each complete, several both or neither.

A subcommand that writes files (``simulate``, ``import-robot``, ``import-log``) checks them
with :func:`check_outputs` before it does any work: an output that is one of its inputs
(or another of its outputs), however the two paths are spelled (relative, through ``..``,
through a symbolic or hard link), is refused with exit status 2 and nothing is written; so
is an output whose folder does not exist or that is a folder. The files are then written
by :func:`write_outputs` (:func:`cdprlib.io.files.atomic_write_texts`): each to a temporary
file in its folder, then all renamed, so that a command killed at any moment leaves every
file old or complete, and an error leaves them all as they were.
"""

from __future__ import annotations

import os

from ..io.files import atomic_write_texts, target_path
from .common import CLIError

__all__ = ["check_outputs", "same_file", "write_outputs"]


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether the paths ``a`` and ``b`` name one file: the same path once links and ``..`` are
    resolved, or (both existing) the same file system object (a hard link, a case-insensitive name)."""
    if os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b)):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return False


def check_outputs(outputs, inputs) -> None:
    """Check the files a command will write, before it reads or computes anything.

    Parameters
    ----------
    outputs, inputs : iterable of (label, path or None)
        The command's outputs and inputs, each with the option that names it (``"--out"``)
        or, for a positional argument, ``"the input"``; None paths are skipped.

    Raises
    ------
    CLIError
        When an output is one of the inputs or an earlier output.
    OSError
        When an output's folder does not exist or the output is a folder.
    """
    seen = [(label, path) for label, path in inputs if path is not None]
    for label, path in outputs:
        if path is None:
            continue
        for other, other_path in seen:
            if same_file(path, other_path):
                raise CLIError(f"{label} {path} is the same file as {other} {other_path}: refusing to write "
                               "over it (nothing written)")
        target_path(path)
        seen.append((label, path))


def write_outputs(files) -> None:
    """Write ``[(path, text), ...]`` atomically, all or none (:func:`cdprlib.io.files.atomic_write_texts`)."""
    atomic_write_texts(files, make_parents=False)

"""Files of the study layer: one atomic writer and one reader of the code version.

:func:`atomic_write_text` is how every result file of cdprlib's studies and experiment
scripts is written (readers see the old file or the new one, never half of one), and
:func:`code_version` is the one place where the git revision of the running code is read
(study manifests, the provenance records of the experiment scripts, benchmarks).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import uuid
from pathlib import Path

from .. import __version__

__all__ = ["TMP_PREFIX", "atomic_write_text", "code_version", "git_revision"]

#: Prefix of the hidden temporary files of :func:`atomic_write_text` (readers skip them).
TMP_PREFIX = ".tmp-"

#: The checkout cdprlib is imported from, if it is one (the repository root).
_ROOT = Path(__file__).resolve().parents[2]


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows, where directories cannot be opened
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: readers see the old file or the new one.

    The text goes to a hidden ``.tmp-*`` file in the same directory, which is flushed,
    ``fsync``-ed and renamed over ``path`` with :func:`os.replace`; the directory is then
    ``fsync``-ed so that the rename survives a power loss. On any error (including
    ``KeyboardInterrupt``) the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def git_revision(short: bool = True, dirty: bool = True) -> str | None:
    """The git revision of the checkout cdprlib is imported from, or None outside a checkout.

    short : the abbreviated hash (else the full one). dirty : append ``+dirty`` when
    ``cdprlib/`` or ``experiments/`` has uncommitted changes.
    """
    if not (_ROOT / ".git").exists():
        return None
    try:
        run = dict(cwd=_ROOT, check=True, capture_output=True, text=True, timeout=10)
        rev = subprocess.run(["git", "rev-parse", *(["--short"] if short else []), "HEAD"], **run).stdout.strip()
        if dirty and subprocess.run(["git", "status", "--porcelain", "--", "cdprlib", "experiments"],
                                    **run).stdout.strip():
            rev += "+dirty"
        return rev or None
    except (OSError, subprocess.SubprocessError):
        return None


def code_version() -> dict:
    """``{"cdprlib": version, "git": "rev[+dirty]" or None}`` of the running library (:func:`git_revision`)."""
    return {"cdprlib": __version__, "git": git_revision()}

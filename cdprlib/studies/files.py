"""Files of the study layer: the atomic writer and the one reader of the code version.

:func:`~cdprlib.io.files.atomic_write_text` (defined in :mod:`cdprlib.io.files`, where the
numeric library's writers use it too; re-exported here) is how every result file of
cdprlib's studies and experiment scripts is written (readers see the old file or the new
one, never half of one), and :func:`code_version` is the one place where the git revision
of the running code is read (study manifests, the provenance records of the experiment
scripts, benchmarks).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from .. import __version__
from ..io.files import TMP_PREFIX, atomic_write_text

__all__ = ["TMP_PREFIX", "atomic_write_text", "code_version", "git_revision"]

#: The checkout cdprlib is imported from, if it is one (the repository root).
_ROOT = Path(__file__).resolve().parents[2]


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

"""The book's comparisons with the paper and their verdicts, under data/paper/tolerances.csv.

Every status the book states (in a chapter's text or in the introduction's summary) comes
from :func:`cdprlib.paperdata.verdict`, applied to comparisons made here under the
tolerances of ``data/paper/tolerances.csv`` (stated there once, each with its reason): a
number that moves beyond its tolerance turns its verdict "not reproduced" (or "open") by
itself, and no status is written by hand.

* :func:`tolerances`, :func:`tolerance`: the tolerances, and the one a quantity uses;
* :func:`check`, :func:`pose_checks`: one comparison (tolerance, ours, the paper's), and the
  position and angle comparisons of a pose; :func:`verdict` judges a list of them;
* :class:`SummaryRow`, :func:`summary_row`: one row of the reproduction summary, its status
  the verdict of its comparisons (the rows themselves: ``booksummary``).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Iterable

import numpy as np

from cdprlib.paperdata import STATUSES, Tolerance, read_tolerances, verdict

from bookhelpers import DATA

__all__ = ["TOLERANCES_CSV", "tolerances", "tolerance", "check", "pose_checks", "verdict", "SummaryRow",
           "summary_row"]

TOLERANCES_CSV = DATA / "paper" / "tolerances.csv"


@functools.lru_cache(maxsize=None)
def tolerances() -> dict[tuple[str, str, str], Tolerance]:
    """The tolerances of the verdicts, {(file, quantity, component): Tolerance} (read once)."""
    return read_tolerances(TOLERANCES_CSV)


def tolerance(quantity: str, component: str = "all") -> Tolerance:
    """The tolerance that a verdict on ``quantity`` / ``component`` uses (inputs excluded)."""
    hits = [t for t in tolerances().values()
            if t.quantity == quantity and t.component == component and t.kind != "input"]
    if len(hits) != 1:
        raise KeyError(f"{TOLERANCES_CSV.name}: {len(hits)} comparable rows for {quantity!r}, {component!r}")
    return hits[0]


def check(quantity: str, component: str, ours, ref=None) -> tuple:
    """One comparison for :func:`cdprlib.paperdata.verdict`: (tolerance, ours, ref).

    ours, ref: our number(s) and the paper's, in the tolerance's unit (ref None: the
    tolerance's ``reference``, for a claim the paper makes in words)."""
    return (tolerance(quantity, component), ours, ref)


def pose_checks(quantity: str, pose, paper_pose) -> list[tuple]:
    """The position (m) and angle (rad) comparisons of a pose (6,) with the paper's (6,)."""
    pose, paper_pose = np.asarray(pose, float), np.asarray(paper_pose, float)
    return [check(quantity, "position", pose[:3], paper_pose[:3]),
            check(quantity, "angle", pose[3:], paper_pose[3:])]


@dataclasses.dataclass(frozen=True)
class SummaryRow:
    """One reproduced quantity: the paper's value, ours, the difference, the tolerance, a status.

    status is one of ``STATUSES`` (made by :func:`summary_row`); chapter is the document name
    (``model``, ...).
    """

    quantity: str
    paper: str
    ours: str
    difference: str
    tolerance: str
    status: str
    chapter: str

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")


def summary_row(quantity: str, paper: str, ours: str, difference: str, chapter: str,
                checks: Iterable[tuple], printed: Iterable[tuple] | None = None) -> SummaryRow:
    """A summary row whose status is :func:`cdprlib.paperdata.verdict` of ``checks`` (and of
    ``printed``, for an erratum: the same comparisons with the value as printed)."""
    checks = list(checks)
    tol = "; ".join(dict.fromkeys(t.text() if t.component == "all" else f"{t.component} {t.text()}"
                                  for t, _, _ in checks))
    return SummaryRow(quantity, paper, ours, difference, tol, verdict(checks, printed), chapter)

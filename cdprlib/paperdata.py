"""Read the paper's published numbers, typed once into ``data/paper/*.csv``, and judge ours.

Format: comment lines start with ``#``; columns ``quantity,component,value,unit,source``;
one row per component, in order. :func:`read_paper_values` returns each quantity as a
float array, e.g. ``values["p0"]`` of shape (6,).

``data/paper/tolerances.csv`` states, once, how close our number must come to each of the
paper's for a verdict of "reproduced", and why (:func:`read_tolerances`). :func:`verdict` is
the one function that turns comparisons under those tolerances into a status.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from typing import Iterable

import numpy as np

__all__ = ["read_paper_values", "read_paper_table", "read_tolerances", "Tolerance", "verdict",
           "STATUSES", "KINDS"]

#: the statuses of a verdict, in the book's summary
STATUSES = ("reproduced", "erratum", "open", "not reproduced")
#: the kinds of comparison of a tolerance (see data/paper/tolerances.csv)
KINDS = ("abs", "factor", "above", "rule", "input")


def _rows(path: str | os.PathLike, required: set[str]) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        lines = [ln for ln in fh if not ln.lstrip().startswith("#")]
    rows = list(csv.DictReader(lines))
    if not rows or not required <= set(rows[0]):
        raise ValueError(f"{path}: expected columns {sorted(required)}")
    return rows


def read_paper_table(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a paper-values CSV as dicts (comment lines skipped)."""
    return _rows(path, {"quantity", "component", "value", "unit", "source"})


def read_paper_values(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """{quantity: float array of its components, in file order}."""
    out: dict[str, list[float]] = {}
    for row in read_paper_table(path):
        out.setdefault(row["quantity"], []).append(float(row["value"]))
    return {k: np.array(v) for k, v in out.items()}


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """How our number is compared with the paper's (one row of data/paper/tolerances.csv).

    file: ``section5.csv``, ``table2.csv`` or ``text`` (a claim made in words or a number
    derived from the paper's); kind: one of :data:`KINDS`; value: the tolerance in ``unit``
    (nan for rule and input); reference: the number compared with when the paper states it in
    words (nan otherwise); if_not_met: the status when the comparison fails.
    """

    file: str
    quantity: str
    component: str
    kind: str
    value: float
    unit: str
    reference: float
    if_not_met: str
    reason: str

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.quantity}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind != "input" and self.if_not_met not in STATUSES:
            raise ValueError(f"{self.quantity}: if_not_met must be one of {STATUSES}, got {self.if_not_met!r}")
        if self.kind in ("abs", "factor", "above") and not math.isfinite(self.value):
            raise ValueError(f"{self.quantity}: a {self.kind} tolerance needs a finite value")
        if not self.reason.strip():
            raise ValueError(f"{self.quantity}: a tolerance needs a reason")

    def holds(self, ours, ref=None) -> bool:
        """True if every element of ``ours`` (array-like, in ``unit``) meets this tolerance.

        ref: the paper's value(s), broadcast against ``ours``; None uses ``reference``.
        A rule never holds; an input cannot be compared (ValueError).
        """
        if self.kind == "input":
            raise ValueError(f"{self.quantity} is an input of the model, not compared")
        if self.kind == "rule":
            return False
        o = np.asarray(ours, float)
        if self.kind == "above":
            return bool(np.all(o > self.value))
        r = np.asarray(self.reference if ref is None else ref, float)
        if np.isnan(r).any():
            raise ValueError(f"{self.quantity}: no reference value to compare with")
        if self.kind == "abs":
            return bool(np.all(np.abs(o - r) <= self.value))
        return bool(np.all((o > 0) & (r > 0) & (o / r <= self.value) & (r / o <= self.value)))

    def text(self) -> str:
        """The tolerance in a few words, e.g. ``|d| <= 0.0017 m``."""
        unit = "" if self.unit == "-" else f" {self.unit}"
        return {"abs": f"|d| <= {self.value:g}{unit}", "factor": f"within x {self.value:g}",
                "above": f"> {self.value:g}{unit}", "rule": "rule", "input": "input"}[self.kind]


def read_tolerances(path: str | os.PathLike) -> dict[tuple[str, str, str], Tolerance]:
    """{(file, quantity, component): Tolerance} from a tolerances CSV (comment lines skipped)."""
    cols = {f.name for f in dataclasses.fields(Tolerance)} - {"value"} | {"tolerance"}
    out = {}
    for row in _rows(path, cols):
        num = lambda s: float(s) if s.strip() else math.nan  # noqa: E731
        t = Tolerance(file=row["file"], quantity=row["quantity"], component=row["component"],
                      kind=row["kind"], value=num(row["tolerance"]), unit=row["unit"],
                      reference=num(row["reference"]), if_not_met=row["if_not_met"], reason=row["reason"])
        key = (t.file, t.quantity, t.component)
        if key in out:
            raise ValueError(f"{path}: {key} appears twice")
        out[key] = t
    return out


Comparison = tuple  # (Tolerance, ours, ref or None)


def verdict(comparisons: Iterable[Comparison], printed: Iterable[Comparison] | None = None) -> str:
    """The status of one verdict: every status of the book comes from here.

    Parameters
    ----------
    comparisons : iterable of (Tolerance, ours, ref)
        Our numbers against the paper's (``ref``; None for the tolerance's ``reference``).
    printed : iterable of (Tolerance, ours, ref), optional
        For an erratum: the same comparisons made with the paper's value as printed (e.g. our
        equilibrium for the printed tension). Then the status is "reproduced" if the printed
        reading already meets its tolerances, "erratum" if it does not and the corrected reading
        (``comparisons``) does.

    Returns
    -------
    str
        "reproduced" if every comparison holds, otherwise the ``if_not_met`` of the first one
        that fails ("not reproduced" or "open"); "erratum" as above.
    """
    comparisons = list(comparisons)
    if not comparisons:
        raise ValueError("a verdict needs at least one comparison")
    failed = [t for t, ours, ref in comparisons if not t.holds(ours, ref)]
    if printed is not None:
        if all(t.holds(ours, ref) for t, ours, ref in printed):
            return "reproduced"
        if not failed:
            return "erratum"
    return failed[0].if_not_met if failed else "reproduced"

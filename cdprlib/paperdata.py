"""Read the paper's published numbers, typed once into ``data/paper/*.csv``.

Format: comment lines start with ``#``; columns ``quantity,component,value,unit,source``;
one row per component, in order. :func:`read_paper_values` returns each quantity as a
float array, e.g. ``values["p0"]`` of shape (6,).
"""

from __future__ import annotations

import csv
import os

import numpy as np

__all__ = ["read_paper_values", "read_paper_table"]


def read_paper_table(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a paper-values CSV as dicts (comment lines skipped)."""
    with open(path, newline="", encoding="utf-8") as fh:
        lines = [ln for ln in fh if not ln.lstrip().startswith("#")]
    rows = list(csv.DictReader(lines))
    required = {"quantity", "component", "value", "unit", "source"}
    if not rows or not required <= set(rows[0]):
        raise ValueError(f"{path}: expected columns {sorted(required)}")
    return rows


def read_paper_values(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """{quantity: float array of its components, in file order}."""
    out: dict[str, list[float]] = {}
    for row in read_paper_table(path):
        out.setdefault(row["quantity"], []).append(float(row["value"]))
    return {k: np.array(v) for k, v in out.items()}

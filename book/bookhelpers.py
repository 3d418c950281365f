"""Small helpers shared by the book's chapters: data paths, loading, formatting.

Chapters import this module (the build runs them with ``book/`` as the working
directory). Nothing in ``cdprlib`` imports it. It computes nothing of the model: the
chapters' numbers come from the library (the examples a chapter shows) or from the results
files that the scripts of ``experiments/`` write into ``data/results/``. Two groups:

* data: the paper's values (``data/paper/section5.csv``), the robot files, the results
  files, and the equilibria of Sec. 5.1 computed by ``experiments/start_equilibria.py``
  (:func:`equilibria`, :func:`stable_equilibrium`, rebuilt as :class:`cdprlib.Equilibrium`);
* formatting: vectors, pose differences and comparison tables; :func:`glue` for the text.

The figures are drawn by ``bookfigures``, the verdicts under ``data/paper/tolerances.csv``
made by ``bookverdicts``, and the introduction's summary table assembled by ``booksummary``.
"""

from __future__ import annotations

import functools
import json
import pathlib
from typing import Iterable

import numpy as np
import pandas as pd

import cdprlib
from cdprlib.paperdata import read_paper_table, read_paper_values
from cdprlib.rotation import rotation_distance

ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
PAPER_CSV = DATA / "paper" / "section5.csv"
TABLE2_CSV = DATA / "paper" / "table2.csv"
ROBOT_FILE = DATA / "robots" / "cablecon2019.toml"
ROBOT_PRINTED_FILE = DATA / "robots" / "cablecon2019_as_printed.toml"
EXAMPLE_ROBOT_FILE = DATA / "robots" / "example_4cables.toml"
RESULTS = DATA / "results"


# --- data -----------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def paper() -> dict[str, np.ndarray]:
    """The paper's Section 5 values, {quantity: array} (read once)."""
    return read_paper_values(PAPER_CSV)


@functools.lru_cache(maxsize=None)
def robot(printed: bool = False) -> cdprlib.Robot:
    """The paper's robot: Table 1 corrected (default) or exactly as printed."""
    return cdprlib.load_robot(ROBOT_PRINTED_FILE if printed else ROBOT_FILE)


@functools.lru_cache(maxsize=None)
def results_json(name: str) -> dict:
    """A JSON file of ``data/results/`` (read once; do not modify the dict)."""
    return json.loads((RESULTS / name).read_text(encoding="utf-8"))


def as_equilibrium(d: dict) -> cdprlib.Equilibrium:
    """An equilibrium as written by experiments/start_equilibria.py, rebuilt (lists become arrays)."""
    return cdprlib.Equilibrium(**{k: np.array(v) if isinstance(v, list) else v for k, v in d.items()})


def start_equilibria() -> dict:
    """data/results/start_equilibria.json (see experiments/start_equilibria.py)."""
    return results_json("start_equilibria.json")


def equilibrium_search(case: str = "T0") -> dict:
    """One case of start_equilibria.json: robot file, tension name, T, starts, seed, equilibria.

    case: ``T0``, ``T0_pert``, ``T0_pert_printed`` (Table 1 corrected) or ``printed_robot_T0``
    (Table 1 as printed, T0)."""
    return start_equilibria()["cases"][case]


def case_for(T, printed: bool = False) -> str:
    """The case of start_equilibria.json searched for the tensions T (N) on the robot of Table 1
    corrected (or as ``printed``); a KeyError if there is none (the results are stale)."""
    robot_file = str((ROBOT_PRINTED_FILE if printed else ROBOT_FILE).relative_to(ROOT))
    for name, c in start_equilibria()["cases"].items():
        if c["robot"] == robot_file and np.array_equal(c["T"], np.asarray(T, float)):
            return name
    raise KeyError(f"start_equilibria.json has no search for T = {list(T)} on {robot_file}: "
                   "re-run experiments/start_equilibria.py")


def equilibria(case: str = "T0") -> list[cdprlib.Equilibrium]:
    """All equilibria of one case of :func:`equilibrium_search` (its multi-start), stable first."""
    return [as_equilibrium(e) for e in equilibrium_search(case)["equilibria"]]


def stable_equilibrium(case: str = "T0") -> cdprlib.Equilibrium:
    """The stable equilibrium of one case; a RuntimeError unless there is exactly one."""
    st = [e for e in equilibria(case) if e.stable]
    if len(st) != 1:
        raise RuntimeError(f"expected exactly one stable equilibrium for {case}, found {len(st)}")
    return st[0]


def table2() -> tuple[dict, dict]:
    """Table 2 (data/paper/table2.csv) as {(experiment, quantity): array} in mm and deg:
    (with the erratum column applied, as printed)."""
    read: dict = {}
    printed: dict = {}
    for row in read_paper_table(TABLE2_CSV):
        key = (int(row["experiment"]), row["quantity"])
        v = float(row["value"])
        printed.setdefault(key, []).append(v)
        read.setdefault(key, []).append(float(row["erratum"]) if (row.get("erratum") or "").strip() else v)
    return ({k: np.array(v) for k, v in read.items()}, {k: np.array(v) for k, v in printed.items()})


# --- formatting -----------------------------------------------------------------------

def vec(v, digits: int = 3) -> str:
    """[a, b, c] with ``digits`` decimals."""
    return "[" + ", ".join(f"{float(x):.{digits}f}" for x in np.ravel(v)) + "]"


def pose_difference(a, b) -> tuple[float, float]:
    """(max |position difference| in m, max |angle difference| in rad) between two poses."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a[:3] - b[:3]).max()), float(np.abs(a[3:] - b[3:]).max())


def pose_distance(a, b) -> tuple[float, float]:
    """(|P_a - P_b| in m, geodesic angle between the rotations in rad)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a[:3] - b[:3])), float(rotation_distance(a[3:], b[3:]))


POSE_LABELS = ("x [m]", "y [m]", "z [m]", "phi [rad]", "theta [rad]", "chi [rad]")


def comparison(rows: Iterable[tuple[str, Iterable[str], np.ndarray, np.ndarray, Iterable[str]]]) -> pd.DataFrame:
    """Component-by-component table paper / ours / difference.

    rows: (quantity, component labels, paper values, our values, units).
    """
    out = []
    for name, labels, p, o, units in rows:
        for lab, pv, ov, u in zip(labels, np.ravel(p), np.ravel(o), units):
            out.append({"quantity": name, "component": lab, "unit": u, "paper": pv, "cdprlib": ov,
                        "cdprlib - paper": ov - pv})
    return pd.DataFrame(out).set_index(["quantity", "component"])


def glue(name: str, value) -> None:
    """myst_nb.glue for text: numpy scalars become Python numbers (their repr under numpy 2,
    ``np.float64(...)``, cannot be formatted by ``{glue:text}`name:.2f```)."""
    from myst_nb import glue as _glue

    if isinstance(value, np.generic):
        value = value.item()
    _glue(name, value, display=False)

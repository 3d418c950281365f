r"""The noise floor a log shows by itself: the spread of its readings at the poses it visits more than once.

A declared noise (``calibrate(noise=)``) is an assumption; a log that returns to a pose
measures it. :func:`noise_floor` finds the *near-repeated poses* of a log, groups of sets k
(the start row k = 0 included) whose swivel increments all agree within a tolerance, and
takes the spread of every reading within a group as noise: at one pose the cable lengths,
the swivel angles and an accelerometer's reading should repeat, and whatever makes them
differ (encoder noise, a winch paying out cable against friction, cable stretch under
another torque, a platform that creeps) is what the model cannot explain at that pose.

Why the swivel angles tell the pose. With n swivel angles and the 6 - n equilibrium
conditions of Eq. (13) (which hold the pose alone, not the lengths or the tensions), a pose
is locally determined without the cable lengths (Sec. 3; for n >= 6 the swivels alone
determine it). Sets whose swivel increments agree are at one pose, and their length
increments should agree too. Tensions and lengths are not used to find the groups.

The groups. Two sets are linked when every swivel increment agrees within ``swivel_tol``
(the largest abs(Delta sigma*_{i,k} - Delta sigma*_{i,j}) over the cables i, the Chebyshev
distance); the groups are the linked chains (connected components), each cut at its
widest gap until every two of its members agree within ``swivel_tol`` (a chain whose ends
differ by more, a pose that creeps a count per set, is more than one pose). The candidates
are found by sorting along one cable's increments (the cable with the fewest pairs within
the tolerance), so a log of thousands of sets takes milliseconds. A row that copies
another in every column is one reading, not two: the copies of
:func:`cdprlib.io.sets.repeated_sets` (which the calibration leaves out as well), and row
k = 1 when it repeats the start row k = 0 in every column (the start counted as a set,
:func:`cdprlib.io.logs.with_start_as_set`, as the IRMA importer reads a run by default).

The tolerance. A :class:`~cdprlib.io.logs.MeasurementLog` does not state its encoders'
resolution, so the default is :data:`REPEAT_TOL` = 1e-4 rad: one count of the paper's
16-bit swivel encoder (Sec. 5.2: 2 pi / 2^16 = 9.6e-5 rad) and four of the 2019 GRAB
prototype's (2^18 counts per turn, 2.4e-5 rad). On that run (``data/real/grab33_2019``)
the sets of a near-repeated pose differ by 0 to 3 counts (7.2e-5 rad, the log's angles
rounded to 1e-6 rad), and the nearest set that is not one of them by 7 counts (k = 26
against 23-25; then 16 counts, k = 9 against 5-8), so every tolerance above 7.2e-5 and
below 1.68e-4 rad finds the same five groups.

The statistics, per sensor kind (swivel, rad; length, m; accelerometer, m/s^2), over the
readings in groups (M sets in G groups, c columns: n cables, or the 3 axes):

* the pooled within-group standard deviation
  sqrt(sum over groups and columns of (x - group mean)^2 / (c (M - G))), on c (M - G)
  degrees of freedom (``std``), and per column on M - G (``column_std``);
* the largest within-group range (max - min) of each column (``max_range``).

A standard deviation on fewer than 2 degrees of freedom is None, not a number. What it
estimates: the noise of one reading. An increment is a reading minus the start's, and the
start row's zero stands for the start's own reading, so the differences within a group,
the start's included, are differences of two readings; the calibration's start lengths
and angles absorb the start reading's error, so that per-reading noise is the declared
noise of each row (``dl_std``, ``dsigma_std``, ``acc_std``) that :meth:`NoiseFloor.to_noise`
makes of it. Two cautions: (1) the swivel spread within a group is at most ``swivel_tol``
by construction, so the swivel floor is an estimate only well below the tolerance (compare
``max_range`` with it); (2) the floor is the spread *at one pose*: a model error that
grows with the motion (a scale error of an encoder, a wrong pulley frame) is not in it.
The noise drawn by :func:`cdprlib.acquisition.measure` (on the increments, the start row
exact) makes a group that holds k = 0 look quieter by the factor (g - 1)/g in variance
(g its size); a real log's readings do not.

References: [IMC19]_, Secs. 3, 4 and 5.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...io.logs import MeasurementLog
from ...io.sets import repeated_sets
from ...noise import KIND_NOISE, MeasurementModel, check_declared

__all__ = ["REPEAT_TOL", "FLOOR_KINDS", "MIN_DOF", "SensorFloor", "NoiseFloor", "noise_floor", "near_repeats",
           "reading_rows"]

#: The default tolerance of :func:`noise_floor` on the swivel increments, rad (module docstring).
REPEAT_TOL = 1e-4

#: The sensor kinds of a floor: kind -> (the log's attribute, unit).
FLOOR_KINDS = {"swivel": ("dsigma", "rad"), "length": ("dl", "m"), "accelerometer": ("acc", "m/s^2")}

#: The fewest degrees of freedom of a standard deviation of the floor (fewer: None).
MIN_DOF = 2


@dataclass(frozen=True)
class SensorFloor:
    """The noise floor of one sensor kind (:func:`noise_floor`). SI units, rad.

    Attributes
    ----------
    kind : ``"swivel"`` (rad), ``"length"`` (m) or ``"accelerometer"`` (m/s^2).
    unit : the unit of the numbers.
    std : float or None
        The pooled within-group standard deviation over every column, on ``dof`` degrees
        of freedom; None with fewer than :data:`MIN_DOF`.
    column_std : tuple of float, length c, or None
        The same per column (cable i, or axis x, y, z), on ``dof / c`` degrees of freedom each.
    max_range : tuple of float, length c, or None
        The largest within-group range (max - min) of each column; None without groups.
    dof : int
        c (M - G): the columns times the sets in groups less the groups.
    """

    kind: str
    unit: str
    std: float | None
    column_std: tuple | None
    max_range: tuple | None
    dof: int

    def to_dict(self) -> dict:
        """The JSON form: ``{"unit", "std", "column_std", "max_range", "dof"}`` (null where None)."""
        return {"unit": self.unit, "std": self.std,
                "column_std": None if self.column_std is None else list(self.column_std),
                "max_range": None if self.max_range is None else list(self.max_range), "dof": int(self.dof)}


@dataclass(frozen=True)
class NoiseFloor:
    """The noise floor of a log from its near-repeated poses (:func:`noise_floor`). SI units, rad.

    Attributes
    ----------
    swivel_tol : float
        The tolerance on the swivel increments that made the groups, rad.
    groups : tuple of tuples of int
        The near-repeated poses: each group's sets k (the log's rows, 0..lam), increasing;
        the groups ordered by their first k. Empty when no two sets agree.
    copies : tuple of int
        The rows left out as copies of another reading (module docstring), increasing.
    lam, n : int
        The log's number of sets and of cables.
    swivel : SensorFloor
    length, accelerometer : SensorFloor or None
        None when the log has no such columns.
    """

    swivel_tol: float
    groups: tuple
    copies: tuple
    lam: int
    n: int
    swivel: SensorFloor
    length: SensorFloor | None = None
    accelerometer: SensorFloor | None = None

    @property
    def n_groups(self) -> int:
        """G, the number of near-repeated poses."""
        return len(self.groups)

    @property
    def n_sets(self) -> int:
        """M, the number of sets in groups."""
        return sum(len(g) for g in self.groups)

    @property
    def dof(self) -> int:
        """M - G, the degrees of freedom of each column."""
        return self.n_sets - self.n_groups

    @property
    def length_std(self) -> float | None:
        """The pooled length floor, m (None: not measurable or no length columns)."""
        return None if self.length is None else self.length.std

    @property
    def swivel_std(self) -> float | None:
        """The pooled swivel floor, rad (None: not measurable)."""
        return self.swivel.std

    def sensor(self, kind: str) -> SensorFloor | None:
        """The floor of ``kind`` (``"swivel"``, ``"length"``, ``"accelerometer"``), or None without its columns."""
        if kind not in FLOOR_KINDS:
            raise ValueError(f"unknown sensor kind {kind!r}: a floor has {', '.join(FLOOR_KINDS)}")
        return getattr(self, kind)

    def problem(self, kind: str) -> str | None:
        """Why the floor of ``kind`` cannot be declared as its noise (a sentence), or None when it can."""
        s = self.sensor(kind)
        if s is None:
            return f"the log has no {kind} columns"
        if not self.groups:
            return (f"no near-repeated poses: no two of the {self.lam + 1} rows have swivel increments that agree "
                    f"within {self.swivel_tol:g} rad, so the log shows no noise by itself")
        if s.std is None:
            return (f"too few repeats: {self.n_sets} sets in {self.n_groups} near-repeated pose(s) give {s.dof} "
                    f"degree(s) of freedom for the {kind} noise, at least {MIN_DOF} are needed")
        if s.std == 0:
            return (f"the repeats agree exactly ({kind} spread zero on {s.dof} degrees of freedom: the noise is "
                    "below the encoders' resolution), and a zero noise cannot be declared")
        return None

    def to_noise(self, sensors=("swivel", "length")) -> MeasurementModel:
        """The floor as a declared noise (``calibrate(noise=)``): ``dsigma_std``, ``dl_std``,
        ``acc_std`` from the pooled floors of ``sensors`` (those of the other kinds 0, not
        declared). ValueError with the reason (:meth:`problem`) when one of them cannot be
        declared, or when a floor is outside :data:`cdprlib.noise.DECLARED_RANGE`."""
        values = {}
        for kind in sensors:
            why = self.problem(kind)
            if why is not None:
                raise ValueError(f"the {kind} noise cannot be measured from the log's repeats: {why}")
            values[KIND_NOISE[kind]] = float(self.sensor(kind).std)
        return check_declared(MeasurementModel(**values))

    def to_dict(self) -> dict:
        """The JSON form: ``swivel_tol``, ``groups``, ``copies``, ``n_groups``, ``n_sets``, ``dof``
        (per column), and ``swivel``, ``length``, ``accelerometer`` (:meth:`SensorFloor.to_dict`, or null)."""
        return {"swivel_tol": self.swivel_tol, "groups": [list(g) for g in self.groups], "copies": list(self.copies),
                "n_groups": self.n_groups, "n_sets": self.n_sets, "dof": self.dof,
                **{kind: None if self.sensor(kind) is None else self.sensor(kind).to_dict() for kind in FLOOR_KINDS}}


def reading_rows(log: MeasurementLog) -> np.ndarray:
    """(r,) the rows k of ``log`` that are readings of their own: 0..lam without the copies of
    :func:`cdprlib.io.sets.repeated_sets` and without row 1 when it repeats row 0 in every column."""
    drop = {k for g in repeated_sets(log) for k in g[1:]}
    cols = [a for a in (log.T, log.dl, log.dsigma, log.acc) if a is not None]
    if all(np.array_equal(a[1], a[0]) for a in cols):
        drop.add(1)
    return np.array([k for k in range(log.lam + 1) if k not in drop], dtype=np.int64)


def _candidate_pairs(x: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(a, b), the pairs of rows of ``x`` (N, c) within ``tol`` in every column, a != b: the
    pairs within ``tol`` along the column that has the fewest, by sorting, then checked on all."""
    N = x.shape[0]
    best = None
    for j in range(x.shape[1]):
        order = np.argsort(x[:, j], kind="stable")
        s = x[order, j]
        hi = np.searchsorted(s, s + tol, side="right")
        count = int((hi - np.arange(N) - 1).sum())
        if best is None or count < best[0]:
            best = (count, order, hi)
    count, order, hi = best
    lengths = hi - np.arange(N) - 1
    i = np.repeat(np.arange(N), lengths)
    offset = np.arange(count) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    a, b = order[i], order[i + 1 + offset]
    ok = (np.abs(x[a] - x[b]) <= tol).all(axis=1)
    return a[ok], b[ok]


def _components(N: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) the smallest row of each row's connected component of the edges (a, b): union by
    hooking each edge's larger root onto its smaller one, then pointer jumping, until stable."""
    parent = np.arange(N)
    while a.size:
        ra, rb = parent[a], parent[b]
        lo, hi = np.minimum(ra, rb), np.maximum(ra, rb)
        differ = lo != hi
        if not differ.any():
            break
        np.minimum.at(parent, hi[differ], lo[differ])
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
    return parent


def _split(x: np.ndarray, members: np.ndarray, tol: float) -> list[np.ndarray]:
    """``members`` (rows of ``x``) cut at the widest gap of the column of the largest spread,
    again and again, until every piece spreads within ``tol`` in every column."""
    todo, done = [members], []
    while todo:
        m = todo.pop()
        spread = np.ptp(x[m], axis=0)
        if m.size < 2 or (spread <= tol).all():
            done.append(m)
            continue
        j = int(np.argmax(spread))
        order = m[np.argsort(x[m, j], kind="stable")]
        cut = int(np.argmax(np.diff(x[order, j]))) + 1
        todo += [order[cut:], order[:cut]]
    return done


def near_repeats(x, tol: float) -> list[np.ndarray]:
    """The groups of rows of ``x`` (N, c) that agree within ``tol`` in every column (module
    docstring: linked chains, cut at their widest gaps until each spreads within ``tol``).

    Returns the groups of two or more rows, each an increasing index array, ordered by their first row.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0:
        return []
    a, b = _candidate_pairs(x, tol)
    root = _components(x.shape[0], a, b)  # each row's component by its first row
    order = np.argsort(root, kind="stable")  # by component, each one's rows increasing
    starts = np.flatnonzero(np.r_[True, root[order][1:] != root[order][:-1]])
    sizes = np.diff(np.r_[starts, x.shape[0]])
    xs = x[order]
    within = ((np.maximum.reduceat(xs, starts, axis=0) - np.minimum.reduceat(xs, starts, axis=0)) <= tol).all(axis=1)
    groups = []
    for st, size, ok in zip(starts.tolist(), sizes.tolist(), within.tolist()):
        if size > 1:
            m = order[st:st + size]
            groups += [m] if ok else [np.sort(g) for g in _split(x, m, tol) if g.size > 1]
    return sorted(groups, key=lambda g: int(g[0])) if not within.all() else groups


def _sensor_floor(kind: str, values: np.ndarray, groups: list[np.ndarray]) -> SensorFloor:
    """The pooled statistics of one kind's readings ``values`` (r, c) over the ``groups`` (row indices)."""
    c = values.shape[1]
    unit = FLOOR_KINDS[kind][1]
    if not groups:
        return SensorFloor(kind=kind, unit=unit, std=None, column_std=None, max_range=None, dof=0)
    sizes = np.array([g.size for g in groups])
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    x = values[np.concatenate(groups)]  # (M, c), one group after the other
    means = np.add.reduceat(x, starts, axis=0) / sizes[:, None]
    ss = ((x - np.repeat(means, sizes, axis=0)) ** 2).sum(axis=0)  # (c,)
    per_column = x.shape[0] - len(groups)
    hi, lo = np.maximum.reduceat(x, starts, axis=0), np.minimum.reduceat(x, starts, axis=0)
    column_std = tuple(float(v) for v in np.sqrt(ss / per_column)) if per_column >= MIN_DOF else None
    std = float(math.sqrt(ss.sum() / (c * per_column))) if c * per_column >= MIN_DOF else None
    return SensorFloor(kind=kind, unit=unit, std=std, column_std=column_std,
                       max_range=tuple(float(v) for v in (hi - lo).max(axis=0)), dof=int(c * per_column))


def noise_floor(log: MeasurementLog, swivel_tol: float | None = None) -> NoiseFloor | None:
    """The noise floor of ``log`` from its near-repeated poses (module docstring).

    Parameters
    ----------
    log : MeasurementLog
        Rows k = 0..lam; its swivel increments ``dsigma`` (lam + 1, n), rad, find the repeats.
    swivel_tol : float, optional
        The largest difference of a swivel increment between two sets of one group, rad, > 0
        and finite (default :data:`REPEAT_TOL`, 1e-4 rad).

    Returns
    -------
    NoiseFloor, or None when the log has no swivel columns (its repeats cannot be told
    without them). A log without repeats gives a floor with no groups, every ``std`` None.

    Raises
    ------
    ValueError for a bad ``swivel_tol``.
    """
    tol = REPEAT_TOL if swivel_tol is None else swivel_tol
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
        raise ValueError(f"swivel_tol must be a finite number > 0 rad, got {swivel_tol!r}")
    if log.dsigma is None:
        return None
    rows = reading_rows(log)
    found = near_repeats(log.dsigma[rows], float(tol))
    copies = tuple(int(k) for k in np.setdiff1d(np.arange(log.lam + 1), rows))
    floors = {kind: None if getattr(log, attr) is None else _sensor_floor(kind, getattr(log, attr)[rows], found)
              for kind, (attr, _) in FLOOR_KINDS.items()}
    return NoiseFloor(swivel_tol=float(tol), groups=tuple(tuple(rows[g].tolist()) for g in found),
                      copies=copies, lam=log.lam, n=log.n, **floors)

"""Choosing the measurement sets of a log: leaving sets out (``cdpr calibrate --exclude``), and
finding the sets that repeat another one exactly.

The other transforms of a log's sets, :func:`cdprlib.io.logs.with_start_as_set` and its
inverse, live with the log format.
"""

from __future__ import annotations

import numpy as np

from .logflags import renumber_flags
from .logs import ROW_FIELDS, MeasurementLog, map_rows

__all__ = ["without_sets", "repeated_sets"]


def without_sets(log: MeasurementLog, sets) -> tuple[MeasurementLog, list[int]]:
    """``log`` without the measurement sets ``sets`` (numbers k in 1..lam; the start k = 0
    stays), and the numbers in ``log`` of the sets that remain, in order.

    The remaining sets are numbered 1..lam' in the returned log (a log's k is its row);
    the list maps them back. The flags of the sets left out go with them, the others are
    renumbered with their sets. ValueError for a k out of 1..lam, a repeated k, or when no set
    would remain.
    """
    ks = [int(k) for k in sets]
    bad = [k for k in ks if not 1 <= k <= log.lam]
    if bad:
        raise ValueError(f"{log.source or 'the log'}: cannot leave out set(s) k = {', '.join(map(str, bad))}: the "
                         f"measured sets are k = 1..{log.lam} (k = 0 is the start)")
    drop = set(ks)
    if len(drop) != len(ks):
        raise ValueError(f"sets to leave out are repeated: {ks}")
    keep = [k for k in range(1, log.lam + 1) if k not in drop]
    if not keep:
        raise ValueError(f"{log.source or 'the log'}: leaving out every measured set leaves nothing to fit")
    rows = [0] + keep

    return map_rows(log, lambda a: np.asarray(a)[rows], flags=renumber_flags(log.flags, rows)), keep


def repeated_sets(log: MeasurementLog) -> list[tuple[int, ...]]:
    """The copied measurement sets of a log: groups ``(k, copy, copy, ...)`` of an original set
    k (1..lam) and the sets that copy it, in increasing order; empty for a log without copies.

    A set is a copy when every column of it (the set-points T_i and every reading: dl_i,
    dsigma_i and the absolute readings) equals, bit for bit, those of

    * the set just before it (no step of the acquisition between them: the same equilibrium
      logged twice), or
    * an earlier set, as part of a run of at least two consecutive sets that repeats an
      earlier run in the same order (a stretch of the log written again).

    A set that only returns to an earlier set-point is no copy, even with the same readings:
    the procedure of Sec. 4 returns to each set-point on the way down, and with quantized
    encoders and little noise its readings can be the same counts again. The start row
    k = 0 is not compared (its increments are zero by definition). A copy is no new
    measurement: counted as one, it would shrink the uncertainty by the square root of the
    number of copies.
    """
    cols = [a for a in (getattr(log, f) for f in ROW_FIELDS) if a is not None]
    rows = np.ascontiguousarray(np.hstack([np.asarray(a, float) for a in cols])[1:] + 0.0)  # -0.0 is 0.0
    keys = [row.tobytes() for row in rows]
    original: dict[int, int] = {}  # copy k -> the set it copies (1-based)
    first_pair: dict[tuple[bytes, bytes], int] = {}
    for j in range(1, len(keys)):  # sets k = j and j + 1
        if keys[j] == keys[j - 1]:
            original[j + 1] = original.get(j, j)
            continue
        pair = (keys[j - 1], keys[j])
        earlier = first_pair.setdefault(pair, j)
        if earlier != j and earlier + 1 < j:  # this run repeats the run at k = earlier, earlier + 1
            original.setdefault(j, original.get(earlier, earlier))
            original[j + 1] = original.get(earlier + 1, earlier + 1)
    groups: dict[int, list[int]] = {}
    for k in sorted(original):
        groups.setdefault(original[k], [original[k]]).append(k)
    return [tuple(groups[k]) for k in sorted(groups)]

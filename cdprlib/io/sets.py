"""Choosing the measurement sets of a log: leaving sets out (``cdpr calibrate --exclude``).

The other transforms of a log's sets, :func:`cdprlib.io.logs.with_start_as_set` and its
inverse, live with the log format.
"""

from __future__ import annotations

import numpy as np

from .logflags import renumber_flags
from .logs import MeasurementLog

__all__ = ["without_sets"]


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

    def take(a):
        return None if a is None else np.asarray(a)[rows]
    return MeasurementLog(T=take(log.T), dl=take(log.dl), dsigma=take(log.dsigma), source=log.source,
                          tension_unit=log.tension_unit, acc=take(log.acc),
                          flags=renumber_flags(log.flags, rows)), keep

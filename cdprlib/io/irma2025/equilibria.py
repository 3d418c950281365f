"""The measurement log of a 2025 run: its equilibria detected (or picked), and the targets they go to.

:func:`run_log` turns the experiment stream of :func:`~cdprlib.io.irma2025.read_irma_log_2025`
into a :class:`~cdprlib.io.logs.MeasurementLog`: one set per equilibrium, found by
:func:`cdprlib.io.detect.detect_equilibria` (with the run's targets, when given, so that the
configurations never reached are said), or at explicit picks. An equilibrium that never
settled is flagged ``unsettled`` in the log (:mod:`cdprlib.io.logflags`). :func:`read_targets`
reads the configurations' set-points.
"""

from __future__ import annotations

import os

import numpy as np

from ..detect import detect_equilibria
from ..logflags import MAX_FLAG_TEXT
from ..logs import with_start_as_set
from ..stream import SampleStream, stream_to_log

__all__ = ["read_targets", "run_log"]


def read_targets(path, n: int) -> np.ndarray:
    """The target set-points (K, n), N, of a run, in visiting order.

    Parameters
    ----------
    path : str or path-like
        A CSV file of K lines of n numbers (one configuration per line), or the lab's MAT
        file of the run's targets (struct ``out``, field ``static_tensions``, n x K).
    n : int
        The number of cables.
    """
    path = os.fspath(path)
    if path.lower().endswith(".mat"):
        import scipy.io  # lazy: only this format needs it

        try:
            out = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)["out"]
            T = np.asarray(out.static_tensions, dtype=float).T
        except (KeyError, AttributeError, ValueError, TypeError) as exc:
            raise ValueError(f"{path}: not a targets MAT file with out.static_tensions ({exc})") from None
    else:
        try:
            T = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
        except ValueError as exc:
            raise ValueError(f"{path}: not a CSV of K lines of {n} set-points ({exc})") from None
    if T.ndim != 2 or T.shape[1] != n or T.shape[0] < 1 or not np.isfinite(T).all():
        raise ValueError(f"{path}: the targets must be K lines of {n} finite set-points (N), got shape {T.shape}")
    return T


def run_log(stream: SampleStream, *, targets=None, picks=None, mode: str = "last", start_as_set: bool = True):
    """The measurement log of the equilibria of ``stream`` and the detection behind it.

    Parameters
    ----------
    stream : SampleStream
        The experiment part of a run.
    targets : (K, n) array, optional
        The configurations' set-points, visiting order (:func:`read_targets`).
    picks : sequence of int, optional
        Explicit equilibria (0-based samples of ``stream``, e.g. hand-picked ones): the log is
        made of them, in their order, and the detection reports on them.
    mode : {"last", "mean"}
        The value of a detected equilibrium: its settled window's last sample, or the mean
        over the window (:mod:`cdprlib.io.detect`). Explicit picks are read at their sample.
    start_as_set : bool
        True (default): the first equilibrium is also the first measured set
        (:func:`cdprlib.io.logs.with_start_as_set`), as the lab's processing fits it.

    Returns
    -------
    (MeasurementLog, Detection)
    """
    det = detect_equilibria(stream, targets=targets, picks=picks, mode=mode)
    if picks is not None:
        log = stream_to_log(stream, np.asarray(picks, dtype=int))
    else:
        if len(det.equilibria) < 2:
            raise ValueError(f"{stream.source or 'the stream'}: {len(det.equilibria)} equilibria detected, too few "
                             f"for a log" + (f" ({det.reason})" if det.reason else ""))
        # the readings are the detection's own (at the picks, or the windows' means)
        flags = tuple((k, "unsettled", _flag_text(e)) for k, e in enumerate(det.equilibria) if not e.settled)
        log = stream_to_log(stream, det.picks, flags=flags, values=det)
    return (with_start_as_set(log) if start_as_set else log), det


def _flag_text(e) -> str:
    m = e.motion
    parts = [f"{name} {m[name]:.3g} {unit}" for name, unit in (("length", "mm/s"), ("swivel", "deg/s"),
                                                              ("incl", "deg/s")) if m.get(name) is not None]
    return f"sample={e.pick} never settled: " + ", ".join(parts)[:MAX_FLAG_TEXT - 40]



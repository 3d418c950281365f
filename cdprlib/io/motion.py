r"""What a continuous stream says about motion: set-point plateaus and the sensors' rates.

The two building blocks of the equilibrium detector (:mod:`cdprlib.io.detect`), usable on
their own on any :class:`~cdprlib.io.stream.SampleStream`:

* :func:`find_plateaus`: the runs of samples over which the set-point holds, i.e. stays
  within a band of half-width ``tol`` (in the set-point's own unit) of its held value for
  at least ``min_samples`` samples. A smooth ramp's slow start and end lie inside the band
  when they are within ``tol`` of the held value, so a plateau may include the first and
  last samples of the neighbouring ramps; the detector's motion test decides which of its
  samples are settled.
* :func:`motion_rates`: per sample, the rate of change of the cable lengths (m/s), of the
  swivel angles (rad/s) and of the inclinometer's angles (rad/s), each the largest over the
  cables (axes), estimated as the slope of a least-squares line over a short centred window.
  A fitted slope rather than a difference of two samples: over w samples it divides the
  noise of a sensor by about w^1.5 / sqrt(12) and the effect of one quantum step by about
  w, while a swing of a period several times the window passes almost unattenuated (a
  window of a quarter period keeps 94 % of the peak rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .stream import SampleStream

__all__ = ["Rates", "find_plateaus", "motion_rates", "slope"]


@dataclass(frozen=True)
class Rates:
    """The motion of a stream, sample by sample (:func:`motion_rates`).

    Attributes
    ----------
    length : ndarray, shape (N,) or None
        The largest rate of change of the cable lengths, abs(dl/dt) maximised over the
        cables, m/s. None: no winch encoders.
    swivel : ndarray, shape (N,) or None
        The same for the swivel angles, rad/s. None: no swivel encoders.
    incl : ndarray, shape (N,) or None
        The same for the inclinometer's roll, pitch and yaw, rad/s. None: no inclinometer.
    window : int
        The number of samples of the fitting window (odd).
    """

    length: np.ndarray | None
    swivel: np.ndarray | None
    incl: np.ndarray | None
    window: int

    def channels(self) -> dict[str, np.ndarray]:
        """The rates present, by name (``"length"``, ``"swivel"``, ``"incl"``)."""
        return {k: v for k, v in (("length", self.length), ("swivel", self.swivel), ("incl", self.incl))
                if v is not None}


def slope(t, x, window: int) -> np.ndarray:
    """The least-squares slope of ``x`` against ``t`` over a centred window, sample by sample.

    Parameters
    ----------
    t : array, shape (N,)
        Sample times, s, strictly increasing.
    x : array, shape (N, m)
        The signals (one per column).
    window : int
        The window length in samples (odd, >= 3; clipped to N). Near the ends the window is
        shifted inwards so that it keeps its length.

    Returns
    -------
    ndarray, shape (N, m)
        d x / d t at every sample, in x's unit per second.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    N = t.size
    if N < 3:
        d = np.zeros_like(x) if N < 2 else np.repeat((x[1:] - x[:1]) / (t[1] - t[0]), N, axis=0)
        return d
    w = min(max(3, int(window) | 1), N if N % 2 else N - 1)
    tw = sliding_window_view(t, w)  # (N - w + 1, w)
    xw = sliding_window_view(x, w, axis=0)  # (N - w + 1, m, w)
    tc = tw - tw.mean(axis=1, keepdims=True)
    xc = xw - xw.mean(axis=2, keepdims=True)
    s = (xc * tc[:, None, :]).sum(axis=2) / (tc * tc).sum(axis=1)[:, None]
    h = w // 2
    # sample k uses the window centred on it, shifted inwards at the ends
    idx = np.clip(np.arange(N) - h, 0, s.shape[0] - 1)
    return s[idx]


def motion_rates(stream: SampleStream, window_s: float) -> Rates:
    """The stream's motion sample by sample (module docstring).

    Parameters
    ----------
    stream : SampleStream
    window_s : float
        The length of the fitting window, s; converted to an odd number of samples (at
        least 3) with the stream's median sampling interval.

    Returns
    -------
    Rates
    """
    dt = float(np.median(np.diff(stream.t))) if stream.N > 1 else 1.0
    w = max(3, int(round(window_s / dt)) | 1)

    def rate(a):
        return None if a is None else np.abs(slope(stream.t, a, w)).max(axis=1)

    return Rates(length=rate(stream.length), swivel=rate(stream.swivel), incl=rate(stream.incl), window=w)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs [start, stop) of True in a boolean (N,) array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def find_plateaus(setpoint, tol: float, min_samples: int) -> list[tuple[int, int]]:
    """The runs of samples over which the set-point holds (module docstring).

    A candidate run is a maximal run of overlapping windows of ``min_samples`` consecutive
    samples, each with a set-point spread (max - min, largest over the cables) of at most
    ``tol``. Each candidate run is then cut to the
    longest stretch of samples within ``tol`` of the run's median set-point (every cable),
    so that a slow ramp chained into a run cannot widen it beyond the band.

    Parameters
    ----------
    setpoint : array, shape (N, n)
        The set-points, any unit.
    tol : float
        The half-width of the band, in the set-point's unit (> 0).
    min_samples : int
        The shortest plateau, samples (>= 2).

    Returns
    -------
    list of (int, int)
        The plateaus as [start, stop) sample ranges, in time order, disjoint.
    """
    sp = np.asarray(setpoint, dtype=float)
    N = sp.shape[0]
    m = int(min_samples)
    if N < m or m < 2:
        return []
    win = sliding_window_view(sp, m, axis=0)  # (N - m + 1, n, m)
    ok = (win.max(axis=2) - win.min(axis=2)).max(axis=1) <= tol
    out = []
    for a, b in _runs(ok):  # windows starting at a..b-1 hold: samples a..b+m-2
        a0, b0 = a, b + m - 1
        ref = np.median(sp[a0:b0], axis=0)
        inside = (np.abs(sp[a0:b0] - ref) <= tol).all(axis=1)
        best = max(_runs(inside), key=lambda r: r[1] - r[0], default=None)
        if best is None:
            continue
        start, stop = a0 + best[0], a0 + best[1]
        if out and start < out[-1][1]:
            start = out[-1][1]
        if stop - start >= m:
            out.append((start, stop))
    return out

r"""A continuous controller log: the samples of a run at a steady rate, before any equilibrium is picked.

A self-calibration run (Sec. 4 of [IMC19]_) is recorded by some controllers as one line
per settled equilibrium (the measurement log, :mod:`cdprlib.io.logs`), by others as a
continuous stream at a fixed rate (10 Hz in the IRMA lab's 2025 logs), in which nothing
marks the equilibria. A :class:`SampleStream` holds such a stream, cable by cable, in SI
units: what a reader of a controller's format returns (:mod:`cdprlib.io.irma2025`), what the
simulator of such logs writes, and what the equilibrium detector reads
(``cdprlib.io.detect``). A measurement log is made from it by picking one sample, or a
window of samples, per equilibrium.

Every array has the samples along axis 0, in time order (strictly increasing ``t``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .logerrors import LogError
from .logs import MeasurementLog

__all__ = ["SampleStream", "stream_to_log"]


@dataclass(frozen=True, eq=False)
class SampleStream:
    """N samples of a run of an n-cable robot (module docstring). SI units, rad.

    Construction copies the arrays to read-only float64 and checks their shapes and
    values: a :class:`~cdprlib.io.logs.LogError` names the field and the first bad sample.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The time of each sample, s (any origin), strictly increasing.
    setpoint : ndarray, shape (N, n)
        The tension set-point of each cable, in ``tension_unit`` (N unless stated).
    length : ndarray, shape (N, n) or None
        The cable lengths from the winch encoders, m. Their zero is the reader's: absolute
        when the reader referenced them to a known pose (a homing pose), arbitrary
        otherwise; only their differences between samples are used by the calibration.
        None: no winch encoders.
    swivel : ndarray, shape (N, n) or None
        The swivel angles sigma_i from the pulley encoders, rad, unwrapped, in the sign of
        the model (Eq. 3); zero as for ``length``. None: no swivel encoders.
    tau : ndarray, shape (N, n) or None
        The load cells' readings of the cable tensions, N. None: no load cells.
    incl : ndarray, shape (N, 3) or None
        An inclinometer / AHRS on the platform: roll, pitch (absolute, rad: the angles
        phi, theta of R = Rx(phi) Ry(theta) Rz(psi) as the sensor gives them) and yaw (rad,
        relative: its zero drifts, only its differences count). None: no inclinometer.
    source : str or None
        Where it came from, for messages.
    tension_unit : str
        The unit of ``setpoint`` (``"N"`` for tensions in newtons).
    """

    t: np.ndarray
    setpoint: np.ndarray
    length: np.ndarray | None
    swivel: np.ndarray | None
    tau: np.ndarray | None = None
    incl: np.ndarray | None = None
    source: str | None = None
    tension_unit: str = "N"

    def __post_init__(self) -> None:
        src = None if self.source is None else os.fspath(self.source)
        object.__setattr__(self, "source", src)
        t = _array(self.t, "t", src)
        if t.ndim != 1 or t.size == 0:
            raise LogError(f"t must have shape (N,) with N >= 1, got {t.shape}", source=src)
        if t.size > 1 and not (np.diff(t) > 0).all():
            i = int(np.argmax(~(np.diff(t) > 0))) + 1
            raise LogError(f"t must increase strictly: sample {i} at t = {float(t[i])!r} s follows t = {float(t[i - 1])!r} s",
                           source=src)
        sp = _array(self.setpoint, "setpoint", src)
        if sp.ndim != 2 or sp.shape[0] != t.size or sp.shape[1] == 0:
            raise LogError(f"setpoint must have shape (N, n) = ({t.size}, n), got {sp.shape}", source=src)
        n = sp.shape[1]
        arrs = {"t": t, "setpoint": sp}
        if self.length is None and self.swivel is None:
            raise LogError("a stream needs the cable lengths or the swivel angles (or both)", source=src)
        for name, cols in (("length", n), ("swivel", n), ("tau", n), ("incl", 3)):
            value = getattr(self, name)
            if value is None:
                arrs[name] = None
                continue
            a = _array(value, name, src)
            if a.shape != (t.size, cols):
                raise LogError(f"{name} must have shape ({t.size}, {cols}), got {a.shape}", source=src)
            arrs[name] = a
        for name, a in arrs.items():
            if a is not None:
                a.setflags(write=False)
                object.__setattr__(self, name, a)

    @property
    def N(self) -> int:
        """The number of samples."""
        return int(self.t.size)

    @property
    def n(self) -> int:
        """The number of cables."""
        return int(self.setpoint.shape[1])

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors the stream holds: among ``"swivel"``, ``"length"``, ``"load-cell"``, ``"inclinometer"``."""
        have = (("swivel", self.swivel), ("length", self.length), ("load-cell", self.tau), ("inclinometer", self.incl))
        return tuple(name for name, a in have if a is not None)

    def window(self, start: int, stop: int) -> "SampleStream":
        """The samples start..stop-1 as a stream of their own."""
        if not 0 <= start < stop <= self.N:
            raise IndexError(f"window {start}:{stop} is not within the {self.N} samples")
        sl = slice(start, stop)
        return SampleStream(t=self.t[sl], setpoint=self.setpoint[sl],
                            length=None if self.length is None else self.length[sl],
                            swivel=None if self.swivel is None else self.swivel[sl],
                            tau=None if self.tau is None else self.tau[sl],
                            incl=None if self.incl is None else self.incl[sl],
                            source=self.source, tension_unit=self.tension_unit)


def stream_to_log(stream: SampleStream, picks, windows=None, *, flags=(), values=None) -> MeasurementLog:
    """The measurement log of the equilibria ``picks`` of ``stream``: one set per pick, the first the start.

    Parameters
    ----------
    stream : SampleStream
    picks : (K,) int
        The sample of each equilibrium (0-based), in the order of the sets: picks[0] is the
        start (row k = 0), the others the sets k = 1..K-1.
    windows : (K, 2) int, optional
        The settled window [start, stop) of each equilibrium: each reading is then the mean
        over its window (the set-point is the pick's), not the pick's sample.
    flags : the log's flags ``(k, kind, text)`` (:mod:`cdprlib.io.logflags`).
    values : optional
        The readings of the K equilibria, computed already (a
        :class:`cdprlib.io.detect.Detection` has them): an object with the attributes
        ``length``, ``swivel``, ``tau`` (K, n) and ``incl`` (K, 3), in the stream's units, each
        None exactly when the stream lacks that sensor. They are taken as they are instead of
        being read at ``picks`` or over ``windows`` (which must then be None); the set-points
        are still the picks'.

    Returns
    -------
    MeasurementLog
        T = the set-points (``stream.tension_unit``); dl, dsigma = the lengths and swivels
        minus those of the start; tau, incl as read (roll, pitch absolute; yaw as the stream's).
    """
    picks = np.asarray(picks)
    if picks.ndim != 1 or picks.size == 0 or not np.issubdtype(picks.dtype, np.integer):
        raise ValueError(f"picks must be a non-empty 1-d array of sample indices, got {picks!r}")
    if picks.min() < 0 or picks.max() >= stream.N:
        raise ValueError(f"picks must be sample indices in 0..{stream.N - 1}, got {picks.min()}..{picks.max()}")
    if values is not None:
        if windows is not None:
            raise ValueError("windows goes with no values: the values given are the readings already")
        read = _given_values(stream, values, picks.size)
    elif windows is None:
        def read(name):
            a = getattr(stream, name)
            return None if a is None else np.array(a[picks])
    else:
        windows = np.asarray(windows, dtype=int)
        if windows.shape != (picks.size, 2) or (windows[:, 0] >= windows[:, 1]).any() or windows.min() < 0 \
                or windows.max() > stream.N:
            raise ValueError(f"windows must be ({picks.size}, 2) sample ranges [start, stop) within the stream")

        def read(name):
            a = getattr(stream, name)
            return None if a is None else np.array([a[i:j].mean(axis=0) for i, j in windows])
    length, swivel = read("length"), read("swivel")
    return MeasurementLog(T=np.array(stream.setpoint[picks]), dl=None if length is None else length - length[0],
                          dsigma=None if swivel is None else swivel - swivel[0], source=stream.source,
                          tension_unit=stream.tension_unit, flags=tuple(flags), incl=read("incl"),
                          tau=read("tau"))


def _given_values(stream: SampleStream, values, K: int):
    """The reader of stream_to_log's ``values``: name -> a copy of ``values.<name>``, checked
    against the stream's sensors and shape (K, n) or (K, 3); ValueError otherwise."""
    for name in ("length", "swivel", "tau", "incl"):
        a, have = getattr(values, name), getattr(stream, name)
        if (a is None) != (have is None):
            raise ValueError(f"values.{name} must be given exactly when the stream has {name} readings")
        if a is not None and np.shape(a) != (K, have.shape[1]):
            raise ValueError(f"values.{name} must have shape ({K}, {have.shape[1]}), got {np.shape(a)}")

    def read(name):
        a = getattr(values, name)
        return None if a is None else np.array(a, dtype=np.float64)
    return read


def _array(value, name: str, src) -> np.ndarray:
    """``value`` as a new float64 array with finite values; LogError naming the field and sample otherwise."""
    try:
        a = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise LogError(f"{name} must be an array of numbers ({exc})", source=src) from None
    bad = ~np.isfinite(a)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise LogError(f"{name} has a value that is not finite ({float(a[tuple(idx)])!r}) at sample {int(idx[0])}",
                       source=src)
    return a

"""A 2025 controller log written from two sample streams: the inverse of the reader.

:func:`format_irma_log_2025` writes what :func:`~cdprlib.io.irma2025.read_irma_log_2025`
reads back as the same streams, to the print precision of the format (6 significant
digits): for the tests of the reader and for a simulator of such logs.
"""

from __future__ import annotations

import numpy as np

from ..irma.textformat import g6
from ..stream import SampleStream
from .constants import HOME_POSE, SWIVEL_RATIO, SWIVEL_SIGN, WINCH_RATIO
from .logread import home_references

__all__ = ["format_irma_log_2025"]

#: The motor-encoder count of a length equal to the model's at the homing pose.
COUNT_OFFSET = -10_000_000


def _time(t: float) -> str:
    """A time stamp to 0.1 ms."""
    return f"{t:.4f}".rstrip("0").rstrip(".")


def _check(stream: SampleStream, name: str, n: int, with_incl: bool) -> None:
    if stream.n != n:
        raise ValueError(f"the {name} stream has {stream.n} cables, the robot {n}")
    if stream.length is None or stream.swivel is None:
        raise ValueError(f"the {name} stream needs lengths and swivels (the format logs both)")
    if (stream.incl is not None) != with_incl:
        raise ValueError("both streams have an inclinometer or neither")


def _speeds(counts: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Counts/s from the differences to the sample before (0 for the first), rounded to integers."""
    v = np.zeros_like(counts)
    if t.size > 1:
        v[1:] = np.diff(counts, axis=0) / np.diff(t)[:, None]
    return np.rint(v) + 0.0


def format_irma_log_2025(experiment: SampleStream, homing: SampleStream, robot, *, t0=None, gap=None,
                         home_pose=HOME_POSE, winch_ratio=WINCH_RATIO, logged_ratios=None,
                         swivel_sign=SWIVEL_SIGN, swivel_ratio=SWIVEL_RATIO, count_offset=COUNT_OFFSET,
                         angle_offset=0.0, yaw_offset_deg=0.0, extras=False) -> str:
    """The text of a 2025 controller log holding a homing part and an experiment.

    Per sample: n type-3 lines (ids 0..n-1, 14 fields) then, when the streams have an
    inclinometer, one type-5 line, all with the sample's time stamp; with ``extras``, an
    all-zero type-6 line after each sample of the experiment. Read back with the same
    options (:func:`~cdprlib.io.irma2025.read_irma_log_2025`, ``correct_winch_ratio=True``
    and the same ``logged_ratios``) it gives the streams to the print precision, provided
    the homing stream's means are the references (mean length l_home, mean swivel
    sigma_home at ``home_pose``, mean yaw 0): the reader references the homing means to
    these, so any other mean comes back shifted by its difference.

    Parameters
    ----------
    experiment, homing : cdprlib.io.stream.SampleStream
        The two parts, n = robot.n cables, with lengths (m) and swivels (rad), absolute
        as the reader returns them; ``tau`` (N) is written as the load cells (the
        set-point when None), ``incl`` (rad) as the inclinometer (both or neither).
    robot : cdprlib.robot.Robot
        The model that gives l_home and sigma_home at ``home_pose``.
    t0 : float, optional
        The time of the first homing sample, s; default: the homing stream's own times.
    gap : float, optional
        The time from the last homing sample to the first of the experiment, s (it must
        exceed the reader's ``split_gap``); default: the experiment stream's own times.
    home_pose : array_like, shape (6,)
        The homing pose, m and rad.
    winch_ratio : float or array_like, shape (n,)
        m/count: ``motor_position = rint((l - l_home) / winch_ratio) + count_offset``.
    logged_ratios : array_like, shape (n,), optional
        The ratios the controller prints ``cable_length`` and ``cable_speed`` with, m/count;
        default ``winch_ratio`` (then the reader's ``correct_winch_ratio=False`` reads the
        same lengths too).
    swivel_sign : int
        +1 or -1: ``pulley_angle = swivel_sign * (sigma - sigma_home) + angle_offset``.
    swivel_ratio : float
        rad/count: ``aux_position = rint(pulley_angle / swivel_ratio)`` (the reader does not
        use it; ``pulley_angle`` is written unrounded to counts).
    count_offset : int
        The motor count of the length l_home.
    angle_offset : float
        The pulley angle of the swivel sigma_home, rad.
    yaw_offset_deg : float
        Added to the yaw, degrees (the sensor's yaw has an arbitrary zero).
    extras : bool
        Write an all-zero type-6 line after each experiment sample.

    Returns
    -------
    str
        The log's text, one line per message, newline-terminated.
    """
    n = robot.n
    with_incl = homing.incl is not None
    _check(homing, "homing", n, with_incl)
    _check(experiment, "experiment", n, with_incl)
    if swivel_sign not in (1, -1):
        raise ValueError(f"swivel_sign must be +1 or -1, got {swivel_sign!r}")
    ratio = np.broadcast_to(np.asarray(winch_ratio, dtype=np.float64), (n,))
    logged = ratio if logged_ratios is None else np.broadcast_to(np.asarray(logged_ratios, dtype=np.float64), (n,))
    l_home, s_home = home_references(robot, home_pose)
    th = homing.t if t0 is None else float(t0) + (homing.t - homing.t[0])
    te = experiment.t if gap is None else th[-1] + float(gap) + (experiment.t - experiment.t[0])
    if te[0] <= th[-1]:
        raise ValueError(f"the experiment starts at {te[0]!r} s, not after the homing part's end {th[-1]!r} s")
    out = []
    for stream, t, state in ((homing, th, 0), (experiment, te, 1)):
        counts = np.rint((stream.length - l_home) / ratio) + count_offset + 0.0  # + 0.0: no "-0"
        speed = _speeds(counts, t)
        angle = swivel_sign * (stream.swivel - s_home) + angle_offset
        aux = np.rint(angle / swivel_ratio) + 0.0
        tau = stream.setpoint if stream.tau is None else stream.tau
        for k in range(stream.N):
            ts = _time(t[k])
            for i in range(n):
                out.append(",".join(["3", ts, str(i), "9", f"{counts[k, i]:.0f}", f"{speed[k, i]:.0f}", "0",
                                     g6(counts[k, i] * logged[i]), g6(speed[k, i] * logged[i]), g6(tau[k, i]),
                                     g6(stream.setpoint[k, i]), f"{aux[k, i]:.0f}", str(state), g6(angle[k, i])]))
            if with_incl:
                roll, pitch, yaw = np.rad2deg(stream.incl[k])
                out.append(",".join(["5", ts, g6(roll), g6(pitch), g6(yaw + yaw_offset_deg)]))
            if extras and state == 1:
                out.append(",".join(["6", ts] + ["0"] * 10))
    return "\n".join(out) + "\n"

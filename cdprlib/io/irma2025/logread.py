"""The 2025 controller log read into two sample streams, the homing part and the experiment.

:func:`read_irma_log_2025` parses the log (:mod:`cdprlib.io.irma2025.loglines`), makes
the lengths and swivels absolute by referencing the homing part's mean to the model's
values at the homing pose, and returns the two :class:`~cdprlib.io.stream.SampleStream`
with an :class:`~cdprlib.io.irma2025.logreport.IrmaLog2025Report`.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ...kinematics import inverse_kinematics
from ...statics import check_split, tensions
from ..irma.checks import slope
from ..irma.errors import IrmaFormatError, read_text
from ..stream import SampleStream
from .constants import ACTUATOR_FIELDS, HOME_POSE, MAX_SPREAD, SPLIT_GAP, SWIVEL_SIGN, WINCH_RATIO
from .loglines import LogLines, Samples, group_samples, parse_log_text
from .logreport import IrmaLog2025Report

__all__ = ["home_references", "read_irma_log_2025"]

_F = {name: k for k, name in enumerate(ACTUATOR_FIELDS)}


def home_references(robot, home_pose=HOME_POSE) -> tuple[np.ndarray, np.ndarray]:
    """The model's lengths l_home (n,) m and swivels sigma_home (n,) rad at the homing pose (Eqs. 1-8)."""
    kin = inverse_kinematics(robot, np.asarray(home_pose, dtype=np.float64))
    return np.array(kin.l).reshape(-1), np.array(kin.sigma).reshape(-1)


def _per_cable(value, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    a = np.full(n, float(a)) if a.ndim == 0 else a
    if a.shape != (n,) or not np.isfinite(a).all() or (a == 0).any():
        raise ValueError(f"{name} must be a finite nonzero number or {n} of them, got {np.asarray(value).tolist()}")
    return a


def read_irma_log_2025(path, robot, *, home_pose=HOME_POSE, winch_ratio=WINCH_RATIO, logged_ratios=None,
                       correct_winch_ratio=True, swivel_sign=SWIVEL_SIGN, split_gap=SPLIT_GAP,
                       max_spread=MAX_SPREAD, split=None):
    """Read a 2025 controller log into the experiment's and the homing part's sample streams.

    Types 3 (actuator status), 5 (inclinometer) and 6 (logging extras, only reported) are
    read; a line of type 1, 2 or 4 (motor, winch, platform status: they do not occur in
    the 2025 logs) or of an unknown type is refused with an error naming it.

    Parameters
    ----------
    path : str or path-like
        The log (:mod:`cdprlib.io.irma2025` describes the format).
    robot : cdprlib.robot.Robot
        The robot; its number of cables n is the number of ids of a sample.
    home_pose : array_like, shape (6,)
        The pose of the platform during the homing part, [x y z] m, [phi theta psi] rad.
    winch_ratio : float or array_like, shape (n,)
        The corrected winch ratio, m/count (with ``correct_winch_ratio``).
    logged_ratios : array_like, shape (n,), optional
        The controller's ratios, m/count. Given, the counts are ``cable_length /
        logged_ratios`` (the lab's processing, to print precision); None (default): the
        logged integer ``motor_position``.
    correct_winch_ratio : bool
        True (default): lengths = counts * ``winch_ratio``; False: the logged
        ``cable_length`` as it is.
    swivel_sign : int
        +1 or -1: the model's swivel is ``swivel_sign * pulley_angle`` (default -1).
    split_gap : float
        The homing part ends at the first time gap longer than this, s.
    max_spread : float
        The largest spread of the time stamps within one sample tolerated, s.
    split : sequence of int, optional
        The wrench coordinates of the model's tensions at the home pose in the report
        (Eq. 12, :func:`cdprlib.statics.tensions`; e.g. a MAT file's ``controlled``, which
        at a pose with zero angles are the lab's controlled pose coordinates too); default
        :func:`cdprlib.statics.default_split`.

    Returns
    -------
    experiment, homing : cdprlib.io.stream.SampleStream
        ``t`` s (the log's clock); ``setpoint`` the field ``target``, N; ``length`` m and
        ``swivel`` rad, absolute: x - mean_homing(x) + the model's value at ``home_pose``
        (x the lengths or ``swivel_sign * pulley_angle``); ``tau`` the load cells
        ``cable_tension``, N; ``incl`` (roll, pitch, yaw - mean homing yaw), rad, or None
        when the log has no type-5 line.
    report : IrmaLog2025Report

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the field (see
        :func:`~cdprlib.io.irma2025.loglines.parse_log_text` and
        :func:`~cdprlib.io.irma2025.loglines.group_samples`).
    ValueError
        For bad options (a ratio that is zero, a sign other than +-1, ``logged_ratios``
        without ``correct_winch_ratio``).
    """
    n = robot.n
    ratio = _per_cable(winch_ratio, n, "winch_ratio")
    logged = None if logged_ratios is None else _per_cable(logged_ratios, n, "logged_ratios")
    if swivel_sign not in (1, -1):
        raise ValueError(f"swivel_sign must be +1 or -1, got {swivel_sign!r}")
    if logged is not None and not correct_winch_ratio:
        raise ValueError("logged_ratios is used only with correct_winch_ratio=True")
    split = check_split(robot, split)
    source, text = read_text(path, "an IRMA 2025 controller log", "not a controller log")
    log = parse_log_text(text, source, float(split_gap))
    has_incl = log.rows[5].shape[0] > 0
    parts = [_samples(log, experiment, n, has_incl, max_spread) for experiment in (False, True)]
    l_home, s_home = home_references(robot, home_pose)

    def lengths(S: Samples) -> np.ndarray:
        if not correct_winch_ratio:
            return S.act[:, :, _F["cable_length"]]
        counts = S.act[:, :, _F["motor_position"]] if logged is None else S.act[:, :, _F["cable_length"]] / logged
        return counts * ratio

    L = [lengths(S) for S in parts]
    W = [swivel_sign * S.act[:, :, _F["pulley_angle"]] for S in parts]
    L = [x - L[0].mean(axis=0) + l_home for x in L]
    W = [x - W[0].mean(axis=0) + s_home for x in W]
    yaw0 = float(np.deg2rad(parts[0].incl[:, 4]).mean()) if has_incl else None
    streams = []
    for S, length, swivel in zip(parts, L, W):
        incl = None
        if has_incl:
            incl = np.deg2rad(S.incl[:, 2:5])
            incl[:, 2] -= yaw0
        streams.append(SampleStream(t=S.t, setpoint=S.act[:, :, _F["target"]], length=length, swivel=swivel,
                                    tau=S.act[:, :, _F["cable_tension"]], incl=incl, source=source))
    homing, experiment = streams
    how = ("cable_length as logged (no correction)" if not correct_winch_ratio else
           "motor_position x winch_ratio" if logged is None else "cable_length / logged_ratios x winch_ratio")
    report = _report(log, parts, robot, home_pose, l_home, s_home, ratio, correct_winch_ratio, logged, how,
                     swivel_sign, split_gap, split, yaw0)
    return experiment, homing, report


def _samples(log: LogLines, experiment: bool, n: int, has_incl: bool, max_spread: float) -> Samples:
    part = "experiment" if experiment else "homing part"
    act, act_lines = log.part(3, experiment)
    incl, incl_lines = log.part(5, experiment) if has_incl else (None, None)
    return group_samples(act, act_lines, incl, incl_lines, n, log.source, max_spread, part)


def _counts(values: np.ndarray) -> dict:
    return {int(k): int(v) for k, v in sorted(Counter(values.reshape(-1).tolist()).items())}


def _report(log, parts, robot, home_pose, l_home, s_home, ratio, correct, logged, how, sign, split_gap, split,
            yaw0) -> IrmaLog2025Report:
    """The reader's report (see IrmaLog2025Report)."""
    home, exp = parts
    allact = np.concatenate([home.act, exp.act])
    # the slopes of the logged values over the counts (m/count, rad/count)
    inferred = tuple(slope(allact[:, i, _F["motor_position"]], allact[:, i, _F["cable_length"]])
                     for i in range(robot.n))
    swivel = tuple(slope(allact[:, i, _F["aux_position"]], allact[:, i, _F["pulley_angle"]])
                   for i in range(robot.n))
    scale = tuple(None if r is None else float(w / r) for w, r in zip(ratio, inferred))
    extras = log.rows[6]
    kin = inverse_kinematics(robot, np.asarray(home_pose, dtype=np.float64))
    try:
        model = tuple(float(x) for x in np.reshape(tensions(robot, kin, split=split), -1))
    except np.linalg.LinAlgError:
        model = None
    warnings = _warnings(log, parts, inferred)
    return IrmaLog2025Report(
        source=log.source, n_lines=log.n_lines, lines_by_type={k: int(v.shape[0]) for k, v in log.rows.items()},
        n_homing=int(home.t.size), n_experiment=int(exp.t.size), gap=log.gap, split_gap=float(split_gap),
        first_experiment_line=log.first_experiment_line,
        t_homing=(float(home.t[0]), float(home.t[-1])), t_experiment=(float(exp.t[0]), float(exp.t[-1])),
        dt_median=tuple(float(np.median(np.diff(S.t))) if S.t.size > 1 else None for S in parts),
        max_spread=max(home.spread, exp.spread),
        op_modes={"homing": _counts(home.act[:, :, _F["op_mode"]]), "experiment": _counts(exp.act[:, :, _F["op_mode"]])},
        states={"homing": _counts(home.act[:, :, _F["state"]]), "experiment": _counts(exp.act[:, :, _F["state"]])},
        extras_lines=int(extras.shape[0]), extras_all_zero=bool((extras[:, 2:] == 0).all()),
        extras_t=(float(extras[0, 1]), float(extras[-1, 1])) if extras.shape[0] else None,
        has_inclinometer=home.incl is not None, home_yaw_deg=None if yaw0 is None else float(np.rad2deg(yaw0)),
        home_pose=tuple(float(x) for x in home_pose), l_home=tuple(map(float, l_home)),
        sigma_home=tuple(map(float, s_home)), winch_ratio=tuple(map(float, ratio)), correct_winch_ratio=bool(correct),
        logged_ratios=None if logged is None else tuple(map(float, logged)), length_from=how,
        inferred_ratios=inferred, scale_factors=scale, inferred_swivel_ratio=swivel, swivel_sign=int(sign),
        home_load_cells=tuple(map(float, home.act[:, :, _F["cable_tension"]].mean(axis=0))),
        home_setpoint=tuple(map(float, home.act[:, :, _F["target"]].mean(axis=0))),
        home_model_tensions=model, split=tuple(split), warnings=warnings)


def _warnings(log: LogLines, parts, inferred) -> tuple[str, ...]:
    home, exp = parts
    out = []
    if home.incl is None:
        out.append("no inclinometer lines (type 5): incl is None")
    if not (home.act[:, :, _F["state"]] == 0).all() or not (exp.act[:, :, _F["state"]] == 1).all():
        out.append("state is not 0 throughout the homing part and 1 throughout the experiment")
    if log.rows[6].shape[0] and not (log.rows[6][:, 2:] == 0).all():
        out.append("the logging extras (type 6) hold nonzero values, which are not read")
    modes = set(np.unique(np.concatenate([home.act[:, :, _F["op_mode"]], exp.act[:, :, _F["op_mode"]]])))
    if modes - {9.0}:
        out.append("op_mode other than 9 on some lines: " + ", ".join(f"{m:g}" for m in sorted(modes - {9.0})))
    if any(r is None for r in inferred):
        out.append("a cable's motor_position is zero throughout: its logged ratio cannot be inferred")
    if home.t.size < 2:
        out.append(f"the homing part has only {home.t.size} sample: the references rest on it alone")
    return tuple(out)

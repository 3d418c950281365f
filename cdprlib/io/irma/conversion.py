"""An IRMA controller log converted into a :class:`~cdprlib.io.logs.MeasurementLog`.

The steps of :func:`read_irma_log`: the lines (:mod:`cdprlib.io.irma.logfile`), the drive
of each cable (and, given a configuration, its actuator), the equilibria grouped by
timestamp, the counts and values made increments from the first logged equilibrium, the
checks (:mod:`cdprlib.io.irma.checks`), and the log in the reading asked for
(``first_equilibrium``: the first logged equilibrium a measured set, or the start only),
with the unsettled and slack readings as its flags (:mod:`cdprlib.io.logflags`).

Names: ``e`` is a logged equilibrium (0 = the first logged, in time order), ``k`` a row of
the log returned (``k = log_row(e, first_equilibrium)``), ``i`` a cable.
"""

from __future__ import annotations


from dataclasses import dataclass

from ...robot import Robot
from ..logs import MIN_LAMBDA, LogError, MeasurementLog, with_start_as_set
from .checks import (controller_ratios, geometry_warnings, mode_check, near_duplicates, ratio_checks, slack_cables,
                     speed_check, unsettled_sets)
from .config import read_irma_robot
from .constants import FIRST_EQUILIBRIUM, MAX_STATIC_SPEED, SLACK_TORQUE, TENSION_UNIT, log_row
from .errors import IrmaFormatError, read_text
from .logfile import group_equilibria, parse_lines
from .reports import IrmaLogReport, IrmaRobotReport

__all__ = ["read_irma_log"]


def read_irma_log(path, robot: Robot, *, drives=None, config=None, first_equilibrium: str = "set",
                  duplicate_tolerance: tuple[float, float] = (1e-4, 1e-4),
                  speed_limit: float = MAX_STATIC_SPEED,
                  slack_torque: float = SLACK_TORQUE) -> tuple[MeasurementLog, IrmaLogReport]:
    """Read an IRMA controller log into a :class:`~cdprlib.io.logs.MeasurementLog`.

    See :mod:`cdprlib.io.irma` for the fields and the result.

    Parameters
    ----------
    path : str or path-like
        The controller log.
    robot : Robot
        The robot; its number of cables n must be the number of drives.
    drives : sequence of int, optional
        The drive id of each cable, in cable order (for a log whose ids were renumbered).
    config : str, path-like or IrmaRobotReport, optional
        The robot's IRMA configuration (or the report of :func:`~cdprlib.io.irma.read_irma_robot` on it):
        the drive ids, unless ``drives`` is given, and the transmission ratios checked
        against the log; given as a file (and without ``drives``), its geometry is also
        compared with ``robot``'s (a warning when they differ). When the drive ids (the
        log's, or ``drives``) are not the indices of its active actuators, they are matched
        to the active actuators in order (see below).
    first_equilibrium : {"set", "start"}, default "set"
        Which rows are the measured sets. ``"set"``: every logged equilibrium is a
        measured set, as the lab's homing code fits it (the controller recorded each one
        after the platform settled, the first included, relative to its own zero): row 0
        is the first logged equilibrium (the start), row 1 the same again with zero
        increments, row ``e + 1`` the logged equilibrium ``e``; lam = m for m logged
        equilibria. This log is :func:`cdprlib.io.logs.with_start_as_set` of the
        ``"start"`` one. ``"start"``: the paper's reading, the first logged equilibrium
        is the start only (row ``e`` = logged equilibrium ``e``, lam = m - 1), and the
        calibration gets its pose from Eq. (15) after the fit.
    duplicate_tolerance : (float, float), default (1e-4, 1e-4)
        Two consecutive equilibria whose cable lengths agree within the first (m) and
        pulley angles within the second (rad) are reported as near-duplicates.
    speed_limit : float, default :data:`~cdprlib.io.irma.MAX_STATIC_SPEED`
        A ``|speed|`` above it (counts/s) is an unsettled reading: the drive was not static.
    slack_torque : float, default :data:`~cdprlib.io.irma.SLACK_TORQUE`
        A motor torque that pushes (``>= 0``; negative pulls) or pulls less than this (per
        mille of the rated torque) is a slack cable reading.

    **The drives.** With ``drives``, cable i is drive ``drives[i]``. Without, given a
    configuration whose active actuators' indices include every drive id of the log
    (the 2019 layout: a drive's id is its actuator's index), cable i is the i-th active
    actuator and its drive; without a configuration, the cables are the log's drive ids
    in ascending order (the actuators' order, when the ids are their indices). When the
    drive ids (the log's in ascending order, or ``drives``) are not all indices of the
    configuration's active actuators, and there are as many, they are matched to the
    active actuators in their order (drive ids 0, 1, 2, 3 and active actuators 1, 2, 4, 5:
    drive 3 drives actuator 5, the fourth), and the report says so (``drive_match``).

    **Unsettled and slack readings.** Every logged value of a drive faster than
    ``speed_limit`` or a torque as above is reported (with the cable speed in mm/s:
    the speed times the winch ratio, the controller's from the log's slope, else the
    configuration's) and becomes a flag of the log (the ``flags`` of :class:`~cdprlib.io.logs.MeasurementLog`):
    ``unsettled`` or ``slack`` at the row of its equilibrium (under ``"set"``, one of the
    first logged equilibrium marks rows 0 and 1, as :func:`~cdprlib.io.logs.with_start_as_set`
    keeps it).

    Returns
    -------
    log : MeasurementLog
        ``T`` (lam + 1, n): the motor torques as logged, ``tension_unit =
        "permille_rated_torque"``; ``dl``, ``dsigma`` (lam + 1, n): the cable lengths (m)
        and pulley angles (rad) relative to the first logged equilibrium (row 0). lam + 1
        is m + 1 rows under ``"set"`` (rows 0 and 1 both the first logged equilibrium),
        m rows under ``"start"``. ``flags``: the unsettled and slack readings.
    report : IrmaLogReport
        The checks and what they found, with the reading used (``first_equilibrium``);
        every row ``k`` it names is a row of ``log``.

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the field: a file that is not a controller log, a
        wrong field count, a non-numeric or non-finite value, a drive missing or repeated
        at a timestamp, a drive id that is not one of the robot's, a drive count that is
        not the robot's n, drives that are neither the configuration's active actuators
        nor as many.
    ValueError
        When ``first_equilibrium`` is not one of :data:`~cdprlib.io.irma.FIRST_EQUILIBRIUM`.
    LogError
        When the log has too few logged equilibria for lam >= 3 measurement sets (the
        message counts them in the reading asked for), or the result is no valid
        measurement log.
    """
    if first_equilibrium not in FIRST_EQUILIBRIUM:
        raise ValueError(f"first_equilibrium {first_equilibrium!r}: expected one of "
                         + ", ".join(repr(c) for c in FIRST_EQUILIBRIUM))

    def row_of(e: int) -> int:
        return log_row(e, first_equilibrium)

    source, text = read_text(path, "an IRMA controller log", "not a controller log")
    rows = parse_lines(text, source)
    cfg_robot, cfg_report = _configuration(config)
    dr = _cable_drives(rows, robot, drives, cfg_report, source)
    eq = group_equilibria(rows, dr.ids, dr.origin, source)
    _enough_sets(len(eq.timestamps), first_equilibrium, source)
    table = eq.table  # (m, n, 11): logged equilibrium e, cable i, field
    counts, speed, torque = table[:, :, 4], table[:, :, 5], table[:, :, 6]
    length, aux, angle = table[:, :, 7], table[:, :, 8], table[:, :, 10]
    dl = length - length[0]
    dsigma = angle - angle[0]
    dc, da = counts - counts[0], aux - aux[0]

    warns: list[str] = list(dr.warnings)
    if cfg_robot is not None and cfg_robot.n == robot.n and drives is None:
        warns += geometry_warnings(cfg_robot, robot)
    max_speed, max_speed_at = speed_check(speed, dr.ids, eq.line_of, row_of)
    controller = controller_ratios(dc, dl, da, dsigma)
    checks = None
    if cfg_report is not None:
        checks, found = ratio_checks(cfg_report, dr.ids, dr.actuators, dc, dl, da, dsigma, row_of)
        warns += found
    m_per_count = _m_per_count(controller, checks)
    w = m_per_count[dr.ids.index(max_speed_at[1])]
    unsettled, found = unsettled_sets(speed, dr.ids, eq.line_of, row_of, speed_limit, m_per_count)
    warns += found
    slack, found = slack_cables(torque, dr.ids, eq.line_of, row_of, slack_torque)
    warns += found
    modes, states, found = mode_check(table[:, :, 3], table[:, :, 9])
    warns += found
    tol_l, tol_a = (float(x) for x in duplicate_tolerance)
    near, found = near_duplicates(length, angle, torque, dr.ids, row_of, (tol_l, tol_a))
    warns += found

    flags = sorted([(u.equilibrium, 0, u.cable, "unsettled", u.text()) for u in unsettled]
                   + [(c.equilibrium, 1, c.cable, "slack", c.text()) for c in slack])
    log = MeasurementLog(T=torque, dl=dl, dsigma=dsigma, source=source, tension_unit=TENSION_UNIT,
                         flags=tuple((e, kind, txt) for e, _, _, kind, txt in flags))  # rows k = e
    if first_equilibrium == "set":
        log = with_start_as_set(log)
    report = IrmaLogReport(
        source=source, n_lines=len(rows), drive_ids=tuple(dr.ids), drive_ids_from=dr.origin,
        timestamps=eq.timestamps, in_time_order=eq.in_time_order, max_speed=max_speed,
        max_speed_at=max_speed_at, speed_limit=float(speed_limit),
        modes=modes, states=states, near_duplicates=tuple(near), duplicate_tolerance=(tol_l, tol_a),
        controller_ratio=controller, ratio_checks=checks, warnings=tuple(warns),
        first_equilibrium=first_equilibrium, actuators=dr.actuators, drive_match=dr.match,
        unsettled=unsettled, slack=slack, slack_torque=float(slack_torque),
        max_cable_speed=None if w is None else 1e3 * max_speed * abs(w),
    )
    return log, report


def _enough_sets(m: int, first_equilibrium: str, source: str) -> None:
    """LogError unless ``m`` logged equilibria make lam >= :data:`~cdprlib.io.logs.MIN_LAMBDA` sets in this reading."""
    lam = m - (1 if first_equilibrium == "start" else 0)
    if lam >= MIN_LAMBDA:
        return
    if first_equilibrium == "start":
        how = (f"the first one the start only (first equilibrium: start), the other{'s' if m > 2 else ''} the "
               f"set{'s' if m > 2 else ''}" if m > 1 else "the first one the start only (first equilibrium: start)")
        need = f"at least {MIN_LAMBDA + 1} logged equilibria ({MIN_LAMBDA} with first equilibrium: set)"
    else:
        how = ("each one a measured set (first equilibrium: set), the first also the start, row k = 0")
        need = f"at least {MIN_LAMBDA} logged equilibria ({MIN_LAMBDA + 1} with first equilibrium: start)"
    sets = "no measurement set" if lam == 0 else f"lam = {lam} measurement set{'s' if lam > 1 else ''}"
    rows = "" if lam == 0 else f" (rows k = 1..{lam})" if lam > 1 else " (row k = 1)"
    raise LogError(f"{m} logged equilibri{'a' if m > 1 else 'um'}, {how}: {sets} after the start{rows}, under the "
                   f"minimum of {MIN_LAMBDA} the calibration needs (Eq. 20 is not overdetermined for lam <= 2): the "
                   f"log needs {need}", source=source)


def _m_per_count(controller: tuple, checks) -> list:
    """Per cable, the winch ratio that makes a motor speed a cable speed, m per count: the
    controller's (the log's slope), else the configuration's, else None."""
    cfg = [None] * len(controller) if checks is None else [rc.config_ratio for rc in checks
                                                           if rc.quantity == "cable length"]
    return [w if w is not None else c for (w, _), c in zip(controller, cfg)]


def _configuration(config) -> tuple[Robot | None, IrmaRobotReport | None]:
    """(robot, report) of the ``config`` argument: a file is read, a report is taken as it is (no robot)."""
    if config is None:
        return None, None
    if isinstance(config, IrmaRobotReport):
        return None, config
    return read_irma_robot(config)


@dataclass(frozen=True)
class _Drives:
    """The drive of each cable (``ids``), where they came from, the configuration's actuator
    of each cable (None without one), and how they were matched when not by index."""

    ids: list
    origin: str
    actuators: tuple | None = None
    match: str | None = None
    warnings: tuple = ()


def _cable_drives(rows: list, robot: Robot, drives, cfg_report: IrmaRobotReport | None, source: str) -> _Drives:
    """The drive id of each cable: ``drives``, the configuration's active actuators, or the
    log's ids in ascending order; and, given a configuration, the actuator of each."""
    n = robot.n
    log_ids = sorted({v[2] for _, v in rows})
    cfg = None if cfg_report is None else list(cfg_report.drive_ids)
    if drives is not None:
        ids = [int(x) for x in drives]
        if len(set(ids)) != len(ids):
            raise ValueError(f"drives {ids}: a drive id is repeated")
        if len(ids) != n:
            raise ValueError(f"drives {ids}: {len(ids)} drive id(s) for a robot of {n} cables")
        origin = "the drives given"
    elif cfg is not None:
        if len(cfg) != n:
            raise IrmaFormatError(f"the configuration has {len(cfg)} active actuator(s) (drives "
                                  f"{', '.join(map(str, cfg))}), the robot {robot.source or robot.name} has {n} cables",
                                  source=cfg_report.source)
        if set(log_ids) <= set(cfg) or len(log_ids) != n:  # the 2019 layout (or a stray id: an error at its line)
            return _Drives(cfg, f"the configuration {cfg_report.source}", tuple(cfg))
        ids, origin = log_ids, "the log's drive ids in ascending order"
    else:
        if len(log_ids) != n:
            raise IrmaFormatError(f"the log has {len(log_ids)} drive id(s) ({', '.join(map(str, log_ids))}), the "
                                  f"robot has {n} cables: give the drives of the cables", source=source)
        return _Drives(log_ids, "the log's drive ids in ascending order")
    if cfg is None:
        return _Drives(ids, origin)
    if set(ids) <= set(cfg):
        return _Drives(ids, origin, tuple(ids))
    return _matched_in_order(ids, origin, cfg, cfg_report.source)


def _matched_in_order(ids: list, origin: str, cfg: list, cfg_source: str) -> _Drives:
    """Drive ``ids[i]`` matched to the configuration's i-th active actuator ``cfg[i]``; a warning
    unless the ids are 0..n-1 (each active actuator's place among them: drive 3 is the fourth)."""
    listed = ", ".join(map(str, cfg))
    if len(cfg) != len(ids):
        raise IrmaFormatError(f"the drives {', '.join(map(str, ids))} ({origin}) are not the configuration's active "
                              f"actuators ({listed}) and not as many ({len(ids)} against {len(cfg)}): no drive can be "
                              "matched to an actuator", source=cfg_source)
    pairs = ", ".join(f"drive {d} -> actuator {a}" for d, a in zip(ids, cfg))
    match = (f"the drive ids ({origin}) are not the indices of the configuration's active actuators ({listed}): "
             f"matched to them in order: {pairs}")
    warns = ()
    if ids != list(range(len(ids))):  # neither the actuators' indices nor their places 0..n-1 among the active ones
        warns = (f"the drive ids {', '.join(map(str, ids))} are neither the indices of the configuration's active "
                 f"actuators ({listed}) nor their places 0..{len(ids) - 1} among them: matched in order all the "
                 "same; check the match (give the drives of the cables in order)",)
    return _Drives(ids, origin, tuple(cfg), match, warns)

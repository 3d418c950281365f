"""An IRMA controller log converted into a :class:`~cdprlib.io.logs.MeasurementLog`.

The steps of :func:`read_irma_log`: the lines (:mod:`cdprlib.io.irma.logfile`), the drive
of each cable, the equilibria grouped by timestamp, the counts and values made increments
from the first logged equilibrium, the checks (:mod:`cdprlib.io.irma.checks`), and the
log in the reading asked for (``first_equilibrium``: the first logged equilibrium a
measured set, or the start only).

Names: ``e`` is a logged equilibrium (0 = the first logged, in time order), ``k`` a row of
the log returned (``k = log_row(e, first_equilibrium)``), ``i`` a cable.
"""

from __future__ import annotations


from ...robot import Robot
from ..logs import MeasurementLog, with_start_as_set
from .checks import controller_ratios, geometry_warnings, mode_check, near_duplicates, ratio_checks, speed_check
from .config import read_irma_robot
from .constants import FIRST_EQUILIBRIUM, MAX_STATIC_SPEED, TENSION_UNIT, log_row
from .errors import IrmaFormatError, read_text
from .logfile import group_equilibria, parse_lines
from .reports import IrmaLogReport, IrmaRobotReport

__all__ = ["read_irma_log"]


def read_irma_log(path, robot: Robot, *, drives=None, config=None, first_equilibrium: str = "set",
                  duplicate_tolerance: tuple[float, float] = (1e-4, 1e-4),
                  speed_limit: float = MAX_STATIC_SPEED) -> tuple[MeasurementLog, IrmaLogReport]:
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
        compared with ``robot``'s (a warning when they differ).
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
        A ``|speed|`` above it (counts/s) is a warning: the drive was not static.

    Without ``drives`` and ``config`` the cables are the log's drive ids in ascending
    order: the actuators' order in their configuration, when the ids are the indices of
    the ``actuator`` list.

    Returns
    -------
    log : MeasurementLog
        ``T`` (lam + 1, n): the motor torques as logged, ``tension_unit =
        "permille_rated_torque"``; ``dl``, ``dsigma`` (lam + 1, n): the cable lengths (m)
        and pulley angles (rad) relative to the first logged equilibrium (row 0). lam + 1
        is m + 1 rows under ``"set"`` (rows 0 and 1 both the first logged equilibrium),
        m rows under ``"start"``.
    report : IrmaLogReport
        The checks and what they found, with the reading used (``first_equilibrium``);
        every row ``k`` it names is a row of ``log``.

    Raises
    ------
    IrmaFormatError
        Naming the file, the line and the field: a file that is not a controller log, a
        wrong field count, a non-numeric or non-finite value, a drive missing or repeated
        at a timestamp, a drive id that is not one of the robot's, a drive count that is
        not the robot's n.
    ValueError
        When ``first_equilibrium`` is not one of :data:`~cdprlib.io.irma.FIRST_EQUILIBRIUM`.
    LogError
        When the result is no valid measurement log (e.g. fewer than 3 sets).
    """
    if first_equilibrium not in FIRST_EQUILIBRIUM:
        raise ValueError(f"first_equilibrium {first_equilibrium!r}: expected one of "
                         + ", ".join(repr(c) for c in FIRST_EQUILIBRIUM))

    def row_of(e: int) -> int:
        return log_row(e, first_equilibrium)

    source, text = read_text(path, "an IRMA controller log", "not a controller log")
    rows = parse_lines(text, source)
    cfg_robot, cfg_report = _configuration(config)
    ids, ids_from = _cable_drives(rows, robot, drives, cfg_report, source)
    eq = group_equilibria(rows, ids, ids_from, source)
    table = eq.table  # (m, n, 11): logged equilibrium e, cable i, field
    counts, speed, torque = table[:, :, 4], table[:, :, 5], table[:, :, 6]
    length, aux, angle = table[:, :, 7], table[:, :, 8], table[:, :, 10]
    dl = length - length[0]
    dsigma = angle - angle[0]
    dc, da = counts - counts[0], aux - aux[0]

    warns: list[str] = []
    if cfg_robot is not None and cfg_robot.n == robot.n and drives is None:
        warns += geometry_warnings(cfg_robot, robot)
    max_speed, max_speed_at, found = speed_check(speed, ids, eq.line_of, row_of, speed_limit)
    warns += found
    modes, states, found = mode_check(table[:, :, 3], table[:, :, 9])
    warns += found
    tol_l, tol_a = (float(x) for x in duplicate_tolerance)
    near, found = near_duplicates(length, angle, torque, ids, row_of, (tol_l, tol_a))
    warns += found
    controller = controller_ratios(dc, dl, da, dsigma)
    checks = None
    if cfg_report is not None:
        checks, found = ratio_checks(cfg_report, ids, dc, dl, da, dsigma, row_of)
        warns += found

    log = MeasurementLog(T=torque, dl=dl, dsigma=dsigma, source=source, tension_unit=TENSION_UNIT)
    if first_equilibrium == "set":
        log = with_start_as_set(log)
    report = IrmaLogReport(
        source=source, n_lines=len(rows), drive_ids=tuple(ids), drive_ids_from=ids_from,
        timestamps=eq.timestamps, in_time_order=eq.in_time_order, max_speed=max_speed,
        max_speed_at=max_speed_at, speed_limit=float(speed_limit),
        modes=modes, states=states, near_duplicates=tuple(near), duplicate_tolerance=(tol_l, tol_a),
        controller_ratio=controller, ratio_checks=checks, warnings=tuple(warns),
        first_equilibrium=first_equilibrium,
    )
    return log, report


def _configuration(config) -> tuple[Robot | None, IrmaRobotReport | None]:
    """(robot, report) of the ``config`` argument: a file is read, a report is taken as it is (no robot)."""
    if config is None:
        return None, None
    if isinstance(config, IrmaRobotReport):
        return None, config
    return read_irma_robot(config)


def _cable_drives(rows: list, robot: Robot, drives, cfg_report: IrmaRobotReport | None,
                  source: str) -> tuple[list[int], str]:
    """The drive id of each cable, and where they came from: ``drives``, the configuration, or the log."""
    n = robot.n
    if drives is not None:
        ids = [int(x) for x in drives]
        if len(set(ids)) != len(ids):
            raise ValueError(f"drives {ids}: a drive id is repeated")
        if len(ids) != n:
            raise ValueError(f"drives {ids}: {len(ids)} drive id(s) for a robot of {n} cables")
        return ids, "the drives given"
    if cfg_report is not None:
        ids = list(cfg_report.drive_ids)
        if len(ids) != n:
            raise IrmaFormatError(f"the configuration has {len(ids)} active actuator(s) (drives "
                                  f"{', '.join(map(str, ids))}), the robot {robot.source or robot.name} has {n} cables",
                                  source=cfg_report.source)
        return ids, f"the configuration {cfg_report.source}"
    ids = sorted({v[2] for _, v in rows})
    if len(ids) != n:
        raise IrmaFormatError(f"the log has {len(ids)} drive id(s) ({', '.join(map(str, ids))}), the robot has "
                              f"{n} cables: give the drives of the cables", source=source)
    return ids, "the log's drive ids in ascending order"

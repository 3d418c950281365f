"""The IRMA formats' constants, and the two readings of a controller log's first equilibrium.

A logged equilibrium is numbered ``e`` (0 = the first logged, in time order); the row of
the measurement log that holds it is ``k = log_row(e, first_equilibrium)``.
"""

from __future__ import annotations

__all__ = [
    "G0",
    "LOG_FIELDS",
    "TENSION_UNIT",
    "FIRST_EQUILIBRIUM",
    "MAX_STATIC_SPEED",
    "SLACK_TORQUE",
    "ACTUATOR_STATUS",
    "TORQUE_CONTROL",
    "log_row",
]

#: Standard gravity, m/s^2: the magnitude of the gravity vector built from ``grav_ax``.
G0 = 9.80665

#: The fields of a controller log line, in order (field 1 is ``LOG_FIELDS[0]``).
LOG_FIELDS = (
    "message type", "timestamp", "drive id", "operating mode", "motor position", "motor speed",
    "motor torque", "cable length", "aux position", "state", "pulley angle",
)

#: The ``tension_unit`` of an imported log: the motor torque in per mille of its rated torque.
TENSION_UNIT = "permille_rated_torque"

#: The readings of a controller log's first equilibrium (:func:`~cdprlib.io.irma.read_irma_log`):
#: ``"set"`` (the default: every logged equilibrium is a measured set, as the lab's homing
#: code fits it) or ``"start"`` (the first logged equilibrium is the start only, the others
#: the sets).
FIRST_EQUILIBRIUM = ("set", "start")

#: The largest ``|motor speed|`` of a static drive, counts/s (at about 6e-8 m per count, 0.3 mm/s
#: of cable): above it, :func:`~cdprlib.io.irma.read_irma_log` reports the drive as not static.
MAX_STATIC_SPEED = 5000.0

#: The smallest pull of a taut cable, per mille of the motor's rated torque: a logged torque
#: that pushes (``>= 0``; in the lab's log a negative torque pulls) or pulls less than this
#: is reported by :func:`~cdprlib.io.irma.read_irma_log` as a slack cable. The 2019 run's
#: torques pull by 76 to 442.
SLACK_TORQUE = 10.0

#: The message type (field 1) of an actuator-status line: the only lines of a log.
ACTUATOR_STATUS = 3

#: The operating mode (field 4) "torque control".
TORQUE_CONTROL = 10


def log_row(e: int, first_equilibrium: str) -> int:
    """The row k of the imported log that holds logged equilibrium ``e`` (0-based, time order).

    ``e`` in the ``"start"`` reading, ``e + 1`` in the ``"set"`` one (row 0 the start again).
    """
    return e + (0 if first_equilibrium == "start" else 1)

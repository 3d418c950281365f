"""The constants of the IRMA lab's 2025 files: message types, fields, the conversions' defaults.

The numbers that are not in the files themselves (the homing pose, the corrected winch
ratio, the ratios the controller used, the swivel encoder's resolution) come from the
lab's processing code of the same runs (:mod:`cdprlib.io.irma2025` names the source);
the readers take each of them as an option with these defaults.
"""

from __future__ import annotations

__all__ = [
    "ACTUATOR_FIELDS",
    "DEFAULT_GRAVITY",
    "HOME_POSE",
    "INCLINOMETER_FIELDS",
    "EXTRAS_FIELDS",
    "LOGGED_WINCH_RATIOS",
    "MAX_SPREAD",
    "MESSAGE_TYPES",
    "SPLIT_GAP",
    "SWIVEL_RATIO",
    "SWIVEL_SIGN",
    "WINCH_RATIO",
]

#: Message type ids of the controller (its enumeration of messages).
MESSAGE_TYPES = {0: "none", 1: "motor status", 2: "winch status", 3: "actuator status", 4: "platform status",
                 5: "inclinometer", 6: "logging extras"}

#: The 14 fields of a type-3 line (actuator status), in order.
ACTUATOR_FIELDS = ("type", "t", "id", "op_mode", "motor_position", "motor_speed", "motor_torque", "cable_length",
                   "cable_speed", "cable_tension", "target", "aux_position", "state", "pulley_angle")
#: The 5 fields of a type-5 line (inclinometer / AHRS; angles in degrees).
INCLINOMETER_FIELDS = ("type", "t", "roll", "pitch", "yaw")
#: The 12 fields of a type-6 line (logging extras).
EXTRAS_FIELDS = ("type", "t") + tuple(f"double_{i}" for i in range(10))

#: The pose of the platform on its homing base, [x, y, z] m and [phi, theta, psi] rad.
HOME_POSE = (0.0, 0.0, -0.119, 0.0, 0.0, 0.0)
#: The corrected winch ratio, m of cable per motor-encoder count (one for every winch).
WINCH_RATIO = -2.676436866832799e-8
#: The per-winch ratios the controller used for ``cable_length`` in the 2025 logs, m/count
#: (the processing code's "old" ratios; the logs agree with them to 5e-6 relative).
LOGGED_WINCH_RATIOS = (-2.747236952757055e-8, -2.732421689203843e-8, -2.713028601161863e-8, -2.731442160182809e-8)
#: The swivel encoder's resolution, rad per count (``pulley_angle = aux_position * SWIVEL_RATIO``).
SWIVEL_RATIO = 2.397856e-5
#: The sign of the model's swivel angle relative to the logged ``pulley_angle``.
SWIVEL_SIGN = -1
#: The homing part ends at the first time gap longer than this, s.
SPLIT_GAP = 2.0
#: The largest spread of the time stamps within one sample that is tolerated, s.
MAX_SPREAD = 0.005
#: The gravity assumed when the model file gives none (it never does), m/s^2 along -z.
DEFAULT_GRAVITY = 9.81

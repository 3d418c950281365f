r"""The IRMA lab's 2025 files: a robot model (MAT file) and a continuous controller log.

The IRMA lab (University of Bologna) recorded in 2025 self-calibration runs of a 4-cable
suspended robot with swivel pulleys, load cells and an inclinometer. Its robot model is a
MATLAB struct in a MAT file; its controller writes a comma-separated log at a steady rate
(10 Hz), in which nothing marks the equilibria. This package reads the model into a
:class:`~cdprlib.robot.Robot` (:func:`read_irma_mat_robot`) and the log into two
:class:`~cdprlib.io.stream.SampleStream` (:func:`read_irma_log_2025`), the homing part
and the experiment; picking the equilibria of the experiment is another module's job.
:func:`format_irma_log_2025` writes such a log from two streams (the reader's inverse).
Each reader also returns a report of what it found, used, left out and assumed.

The format is that of the files of the public repository fzoffoli/UACDPR_SelfCalibration
(GitHub) at commit d6f1681a4f946dff3c00203bf0f95f9950878d4b, as read here and checked on
those files; the numbers the files do not hold (the homing pose, the winch ratios, the
swivel encoder's resolution) are that repository's processing code's, and are options
of the readers with those defaults (:mod:`cdprlib.io.irma2025.constants`). The files are
not distributed with cdprlib (that repository has no license); the tests that read them
run only when the environment variable ``IRMA4U_DATA`` names a folder holding them.

The robot model (MAT v5, struct ``s``)
--------------------------------------
SI units, base frame z up.

==============================================  ===========================================
``EndEffector.Platform.m``                      the platform's mass, kg
``EndEffector.Platform.PtoG``                   ``P p'_G``, platform frame, m
``EndEffector.Platform.points{i}``              ``P a'_i``, platform frame, m (cable i)
``Trasmission.Pulley{i}.CableEnterPosition``    ``D_i``, base frame, m
``Trasmission.Pulley{i}.r``                     ``r_i``, m
``Trasmission.Pulley{i}.FixedFrame{1,2,3}``     ``i_i, j_i, k_i``, base frame (``k_i`` the
                                                swivel axis); orthonormal, right-handed
==============================================  ===========================================

Not used, and listed in the report: ``InertialMatrix`` (the model is static),
``DependencyVect`` (the controlled coordinates, e.g. x, y, z, psi; the report gives them
as a split of :func:`cdprlib.statics.tensions`), ``GlobalForces``, ``LocalForces`` and
``GlobalMoments`` (external loads, zero in the lab's file; nonzero ones are a warning),
the winch and cable ids. The file holds no gravity: g = (0, 0, -9.81) m/s^2 is assumed,
and said, unless given. It holds no transmission ratios either.

The controller log
------------------
ASCII, one message per line, comma-separated, no header; numbers printed with 6
significant digits. Field 1 is the message type, field 2 the time stamp (s, the
application's clock, 0.1 ms resolution). Types 3, 5 and 6 are read; 1, 2 and 4 (motor,
winch and platform status) are refused with an error, as is any other type.

* Type 3, actuator status, one line per winch, 14 fields (:data:`ACTUATOR_FIELDS`): type,
  t, id (0..n-1, cable id + 1 of the model), op_mode, motor_position (counts),
  motor_speed (counts/s), motor_torque (not used), cable_length (m, arbitrary zero: the
  counts times the controller's ratio), cable_speed (m/s), cable_tension (the load cell,
  N), target (the tension set-point, N), aux_position (swivel encoder counts), state (0
  in the homing part, 1 in the experiment), pulley_angle (rad, arbitrary zero, the sign
  opposite to the model's swivel).
* Type 5, inclinometer, 5 fields: type, t, roll, pitch, yaw, degrees; roll and pitch are
  the angles phi, theta of R = Rx(phi) Ry(theta) Rz(psi), the yaw has an arbitrary zero.
* Type 6, logging extras, 12 fields: type, t and ten numbers (reported, not read).

A log holds a homing part (the platform resting at the homing pose) then, after a time
gap, the experiment; the reader splits it at the first gap longer than ``split_gap``
(2 s). A sample is n type-3 lines with ids 0..n-1 in order, then one type-5 line (when
the log has any); its time stamps may spread (up to ``max_spread``, 5 ms), and its time
is that of its type-5 line (else of its id-0 line). Absolute values are referenced to
the homing pose ``p_home`` through the model's inverse kinematics, l_home and
sigma_home: the lengths ``counts * winch_ratio - mean_home(counts * winch_ratio) +
l_home`` (the counts: ``motor_position``, or ``cable_length / logged_ratios``; without
the correction, the logged ``cable_length`` itself), the swivels ``swivel_sign *
pulley_angle - mean_home(...) + sigma_home``, the yaw minus its homing mean. The
correction matters: the controller's ratios (:data:`LOGGED_WINCH_RATIOS`) differ from
the corrected one (:data:`WINCH_RATIO`) by about 2 %, and the report gives the ratios the
file shows and the scale factors.

Errors
------
Bad input raises :class:`~cdprlib.io.irma.IrmaFormatError` naming the file, the line and
the field (the log) or the struct field (the model): a field missing, of the wrong shape
or not finite, a file that is not MAT v5, a wrong field count, a message type not read,
a sample with a wrong or missing id or type-5 line, a spread over the tolerance, no gap.

The modules
-----------
* :mod:`cdprlib.io.irma2025.matrobot` - the MAT file's robot (:func:`read_irma_mat_robot`);
* :mod:`cdprlib.io.irma2025.loglines` - the log's lines, the split, the samples;
* :mod:`cdprlib.io.irma2025.logread` - the log's streams (:func:`read_irma_log_2025`);
* :mod:`cdprlib.io.irma2025.logreport` - the log reader's report;
* :mod:`cdprlib.io.irma2025.logwrite` - the log written from streams (:func:`format_irma_log_2025`);
* :mod:`cdprlib.io.irma2025.constants` - the fields, the message types, the options' defaults.
"""

from .constants import (
    ACTUATOR_FIELDS,
    DEFAULT_GRAVITY,
    EXTRAS_FIELDS,
    HOME_POSE,
    INCLINOMETER_FIELDS,
    LOGGED_WINCH_RATIOS,
    MAX_SPREAD,
    MESSAGE_TYPES,
    SPLIT_GAP,
    SWIVEL_RATIO,
    SWIVEL_SIGN,
    WINCH_RATIO,
)
from .equilibria import read_targets, run_log
from .logread import home_references, read_irma_log_2025
from .logreport import IrmaLog2025Report
from .logwrite import format_irma_log_2025
from .matrobot import IrmaMatRobotReport, read_irma_mat_robot

__all__ = [
    "ACTUATOR_FIELDS",
    "DEFAULT_GRAVITY",
    "EXTRAS_FIELDS",
    "HOME_POSE",
    "INCLINOMETER_FIELDS",
    "LOGGED_WINCH_RATIOS",
    "MAX_SPREAD",
    "MESSAGE_TYPES",
    "SPLIT_GAP",
    "SWIVEL_RATIO",
    "SWIVEL_SIGN",
    "WINCH_RATIO",
    "IrmaLog2025Report",
    "IrmaMatRobotReport",
    "format_irma_log_2025",
    "home_references",
    "read_irma_log_2025",
    "read_irma_mat_robot",
    "read_targets",
    "run_log",
]

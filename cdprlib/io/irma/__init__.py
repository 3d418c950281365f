r"""The IRMA lab's file formats: a robot configuration (JSON) and a controller log.

The IRMA lab (University of Bologna) describes its cable robots in a JSON configuration
file and its controller writes a comma-separated log of the drives' status. This package
reads both into the project's own objects: the configuration into a :class:`~cdprlib.robot.Robot`
(:func:`read_irma_robot`), the log of a self-calibration ("homing") run into a
:class:`~cdprlib.io.logs.MeasurementLog` (:func:`read_irma_log`). Each reader also returns
a report that says what it found and what it did not use; nothing is dropped silently.
``data/real/grab33_2019/README.md`` describes a real pair of such files.

The configuration (JSON)
------------------------
``{"rotation_parametrization": "TAYT_BRYAN", "actuator": [...], "platform": {...}}``.
Vectors are MATLAB column vectors ``[[x], [y], [z]]`` (a flat ``[x, y, z]`` is accepted
too). Only actuators with ``"active": true`` are cables of the robot; cable ``i`` is the
``i``-th active actuator in the order of the ``actuator`` list, and in the 2019 files its
*drive id* (the id the controller log uses) is its index in that list. Per actuator:

=============================  ==========================================================
``pulley.pos_OD_glob``         ``D_i``, base frame, m (the robot's ``d[i]``)
``pulley.radius``              ``r_i``, m
``pulley.vers_i/j/k``          the pulley frame ``i_i, j_i, k_i`` (base frame; ``k_i`` is
                               the swivel axis), made orthonormal (see below)
``winch.pos_PA_loc``           ``P a'_i``, platform frame, m (the robot's ``attachment[i]``)
``winch.transmission_ratio``   m of cable per motor-encoder count: not part of the robot,
                               kept in the report for the log check
``pulley.transmission_ratio``  the pulley encoder's resolution: not part of the robot,
                               kept in the report. Turns per count in the 2019 files
                               (2^-18 for an 18-bit encoder; the controller converts
                               counts to an angle as ``2 pi * ratio`` rad), rad per count
                               in the later ones (``2 pi 2^-18``); the log's own
                               conversion tells which (:mod:`cdprlib.io.irma.checks`)
``winch.l0``                   not used (the calibration estimates the start lengths)
=============================  ==========================================================

The platform: ``mass`` (kg), ``pos_PG_loc`` (``P p'_G``, platform frame, m) and the
unit vector *opposite* to gravity in the base frame, ``grav_ax`` (the 2019 files) or
``gravity_axis`` (the later ones), so that the gravity vector is ``-G0 axis / |axis|``
with the standard gravity :data:`G0`; the two names are the same axis (the lab's
controller takes gravity as ``-9.80665 gravity_axis``, and the lab's later file of the
2019 robot holds its ``grav_ax`` under the new name). Not used, and listed in the report:
``inertia_mat_G_loc`` (the model is static), ``ext_force_loc`` and ``ext_torque_loc``
(the model has no external load; nonzero values are a warning), and at the top level
``controlled_vars_mask``. ``rotation_parametrization``, at the top level (2019) or under
``platform`` (a later layout), must be ``TAYT_BRYAN`` (the lab's spelling; ``TAIT_BRYAN``
is accepted), i.e. ``R = Rx(phi) Ry(theta) Rz(chi)``, the convention of
:mod:`cdprlib.rotation`; any other is refused, because the lab's poses (e.g. a start pose
it identified) would then mean other angles. A file may give a key of the two layouts
both ways when the two agree; when they disagree it is refused, naming both.

**Pulley frames.** The stored vectors are orthonormal only to about 1e-3, and the
:class:`~cdprlib.robot.Robot` requires 1e-6 (:data:`cdprlib.robot.FRAME_TOLERANCE`). So
by default they are made orthonormal, keeping the swivel axis: ``k`` normalised, then
``i = (j x k) / |j x k|``, then ``j = k x i`` (:func:`orthonormal_frame`); the report gives the largest change of any
component and where. There is no way to build the robot with the stored frames as they
are: ``orthonormalise=False`` is the strict choice, which accepts the stored frames only
when they already pass the robot's check and otherwise raises an
:class:`IrmaFormatError` naming the actuator and the vector. Either way the report keeps
the stored frames (``raw_frames``).

The controller log
------------------
No header; one line per drive per recorded equilibrium, 11 comma-separated fields
(:data:`LOG_FIELDS`): message type (3), timestamp (s; the drives of one equilibrium
share it), drive id, operating mode (10 = torque control), motor position (counts),
motor speed (counts/s), motor torque (per mille of the rated torque, signed: negative
pulls), cable length (m, relative to the controller's start), aux position (pulley
encoder counts), state word, pulley angle (rad, relative to the controller's start).

:func:`read_irma_log` groups the lines by timestamp into equilibria, in time order, and
maps the drive ids to the robot's cables. ``dl`` is the cable length minus that of the
first logged equilibrium, ``dsigma`` the pulley angle minus that of the first, and ``T``
the motor torques as logged, in ``tension_unit = "permille_rated_torque"`` (not newtons,
negative pulls: they only led the platform to its poses; a calibration cannot use them
as tensions).

**Which rows are the measured sets** (``first_equilibrium``). The controller writes a
line for every drive each time the platform has settled, the first time included, and
its lengths and angles are relative to its own zero, which is not exactly the first
logged line (up to 3e-7 m on the 2019 run). Every logged equilibrium is therefore a
recorded measurement, and the lab's own homing code fits them all. So by default
(``first_equilibrium="set"``) every logged equilibrium is a measured set of the fit: of
m logged equilibria, row ``k = 0`` is the start (the first one), row ``k = 1`` the first
one again (zero increments; the log is
:func:`cdprlib.io.logs.with_start_as_set` of the other reading) and row ``k = e + 1`` the
logged equilibrium ``e`` (``e = 0..m-1`` in time order): lam = m. With
``first_equilibrium="start"`` (the paper's reading of Eq. 21 and Eq. 15) the first
logged equilibrium is the start only: row ``k = e``, lam = m - 1, and the calibration gets
the start pose from Eq. (15) after fitting the others.

**Drives and actuators.** Given the configuration, the log's drive ids are the indices of
its active actuators (the 2019 files), or else, when there are as many, they are matched
in ascending order to the active actuators in the order of the ``actuator`` list (drive
ids 0..n-1: each active actuator's place among them); the report says how
(``drive_match``), and ``cdpr import-log`` says it on stderr.

The report states its checks: each equilibrium has each drive exactly once (else an
error), the drives are static (largest ``|speed|``; every reading above the limit is an
*unsettled* set, with the cable's speed in mm/s), no cable is slack (every torque that
pushes, ``>= 0``, or pulls less than :data:`SLACK_TORQUE`), the operating modes and
states, the near-duplicate equilibria (consecutive equilibria that friction kept in
place), the conversion counts -> length and counts -> angle that the controller used,
and, given the configuration, that conversion against the configuration's transmission
ratios (each read in the unit the log shows). Where it names an equilibrium by ``k``
that is the row of the log it returns (for the first logged equilibrium under ``"set"``:
row 1, the set); a near-duplicate, an unsettled set and a slack cable also carry the
logged equilibrium's own number ``e``. The unsettled and slack readings are also the
log's ``flags`` (:class:`~cdprlib.io.logs.MeasurementLog`), which its file keeps as
comment lines (:mod:`cdprlib.io.logflags`).

Errors
------
Bad input raises :class:`IrmaFormatError` (a ``ValueError``) naming the file, the line
and the field: a file that is not such a configuration or log (a robot TOML, the
project's CSV log), a non-numeric or non-finite value, a wrong field count, a
configuration without an active actuator, two keys of a configuration that disagree, a
drive missing or repeated at a timestamp, an unknown drive id. Too few logged equilibria
for 3 measurement sets is a :class:`~cdprlib.io.logs.LogError` that counts them in the
reading asked for. The ``cdpr`` command prints it in one line and exits with status 2.
A configuration's key is named by its path (``actuator[4].pulley.radius``) and the line
where its value starts, or, for a missing key, where the object that lacks it starts (no
line for a key missing at the top level).

The modules
-----------
One per job; the names above are exported here.

* :mod:`cdprlib.io.irma.config` - the configuration read into the robot
  (:func:`read_irma_robot`);
* :mod:`cdprlib.io.irma.jsontext` - the JSON text: where each value starts, for the
  messages, and the typed getters that name the key of a bad value;
* :mod:`cdprlib.io.irma.frames` - the pulley frames made orthonormal
  (:func:`orthonormal_frame`) and their departure from it;
* :mod:`cdprlib.io.irma.logfile` - the controller log's lines: their fields, grouped
  by timestamp into equilibria;
* :mod:`cdprlib.io.irma.conversion` - the counts and values made increments, the
  reading of the first equilibrium, the measurement log (:func:`read_irma_log`);
* :mod:`cdprlib.io.irma.checks` - the checks of a log: static drives (unsettled sets),
  slack cables, modes, near-duplicate equilibria, the conversion against the transmission
  ratios and the units of those;
* :mod:`cdprlib.io.irma.reports` - the two reports, as text and as a dict;
* :mod:`cdprlib.io.irma.textformat` - numbers as text (6 significant digits, ``n/a``), for
  the reports and the controllers' formats;
* :mod:`cdprlib.io.irma.constants` - the formats' constants, and the row of a logged
  equilibrium in each reading;
* :mod:`cdprlib.io.irma.errors` - :class:`IrmaFormatError`, and the reading of a file
  into text.
"""

from .checks import NearDuplicate, RatioCheck, SlackCable, UnsettledSet
from .config import read_irma_robot
from .constants import FIRST_EQUILIBRIUM, G0, LOG_FIELDS, MAX_STATIC_SPEED, SLACK_TORQUE, TENSION_UNIT
from .conversion import read_irma_log
from .errors import IrmaFormatError
from .frames import orthonormal_frame
from .reports import IrmaLogReport, IrmaRobotReport

__all__ = [
    "G0",
    "LOG_FIELDS",
    "MAX_STATIC_SPEED",
    "SLACK_TORQUE",
    "TENSION_UNIT",
    "FIRST_EQUILIBRIUM",
    "IrmaFormatError",
    "IrmaRobotReport",
    "IrmaLogReport",
    "NearDuplicate",
    "RatioCheck",
    "UnsettledSet",
    "SlackCable",
    "read_irma_robot",
    "read_irma_log",
    "orthonormal_frame",
]

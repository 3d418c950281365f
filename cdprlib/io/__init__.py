"""File formats: the project's measurement log and the readers of other programs' files.

* :mod:`cdprlib.io.logs` - the measurement log, the CSV file an acquisition (Sec. 4 of
  [IMC19]_) writes and the calibration reads (:class:`~cdprlib.io.logs.MeasurementLog`,
  :func:`~cdprlib.io.logs.read_log`, :func:`~cdprlib.io.logs.write_log`);
* :mod:`cdprlib.io.logcolumns` - the log's columns and their groups;
  :mod:`cdprlib.io.logparse` - reading its text;
* :mod:`cdprlib.io.logflags` - a log's flags, the comment lines that mark a set as
  unsettled or a cable as slack; :mod:`cdprlib.io.logerrors` - the log's error and warning;
* :mod:`cdprlib.io.sets` - choosing a log's sets (:func:`~cdprlib.io.sets.without_sets`:
  leaving some out);
* :mod:`cdprlib.io.plan` - the acquisition plan, the CSV file of the tension set-points a
  controller visits in order (:func:`~cdprlib.io.plan.read_plan`,
  :func:`~cdprlib.io.plan.write_plan`);
* :mod:`cdprlib.io.irma` - the IRMA lab's robot configuration (JSON) and controller log,
  read into a :class:`~cdprlib.robot.Robot` and a measurement log, with a report of what
  was found and not used;
* :mod:`cdprlib.io.irma2025` - the IRMA lab's 2025 files: the robot model of a MAT file,
  read into a :class:`~cdprlib.robot.Robot`, and the continuous controller log, read into
  the sample streams of its homing part and its experiment (and written from them);
* :mod:`cdprlib.io.stream` - a continuous controller log's samples
  (:class:`~cdprlib.io.stream.SampleStream`), before any equilibrium is picked, and the log of
  its picked equilibria (:func:`~cdprlib.io.stream.stream_to_log`); :mod:`cdprlib.io.detect`
  finds them (:mod:`cdprlib.io.motion`: the plateaus and the rates);
* :mod:`cdprlib.io.files` - the one way cdprlib writes a file (a temporary file in the same
  folder, then a rename: the old file or the complete new one, never a lost or half file),
  for one file or several that are written both or neither; the standard library only, so
  that the robot file, the logs and the study layer all use it.

The robot file (TOML) is read and written by :mod:`cdprlib.robot` itself. The modules
here import the numeric core (robot) and never the calibration or the study layer.
"""

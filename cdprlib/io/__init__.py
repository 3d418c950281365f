"""File formats: the project's measurement log and the readers of other programs' files.

* :mod:`cdprlib.io.logs` - the measurement log, the CSV file an acquisition (Sec. 4 of
  [IMC19]_) writes and the calibration reads (:class:`~cdprlib.io.logs.MeasurementLog`,
  :func:`~cdprlib.io.logs.read_log`, :func:`~cdprlib.io.logs.write_log`);
* :mod:`cdprlib.io.irma` - the IRMA lab's robot configuration (JSON) and controller log,
  read into a :class:`~cdprlib.robot.Robot` and a measurement log, with a report of what
  was found and not used.

The robot file (TOML) is read and written by :mod:`cdprlib.robot` itself. The modules
here import the numeric core (robot) and never the calibration or the study layer.
"""

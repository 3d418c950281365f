"""The SIMULATED cases that several study scripts share (a helper of the scripts, not a study).

* :data:`ROBOTS`: the paper's robot and the 4-cable example with the acquisition each is
  simulated with (experiments/search_recovery.py, experiments/consistency_calibration.py);
* :data:`SENSOR_SETS`: the sensor sets a study compares (experiments/sensors_study.py,
  experiments/consistency_calibration.py).
"""

from __future__ import annotations

import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: name -> (robot file, T0 (N), Tm (N), lam): the paper's robot at lam = 60, and the 4-cable
#: example at lam = 56 (60 is not a multiple of 2n = 8; 56 is the nearest below).
ROBOTS = {
    "cablecon2019": (ROOT / "data" / "robots" / "cablecon2019.toml", [40.0] * 3, [80.0] * 3, 60),
    "example_4cables": (ROOT / "data" / "robots" / "example_4cables.toml", [20.0] * 4, [35.0] * 4, 56),
}

#: label -> sensors
SENSOR_SETS = {
    "swivel+length (paper)": ("swivel", "length"),
    "length only": ("length",),
    "swivel only": ("swivel",),
    "length+accelerometer": ("length", "accelerometer"),
    "swivel+accelerometer": ("swivel", "accelerometer"),
    "all (swivel+length+accelerometer)": ("swivel", "length", "accelerometer"),
}

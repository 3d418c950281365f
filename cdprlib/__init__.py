"""cdprlib: initial-pose self-calibration of suspended under-actuated cable-driven parallel robots.

A numeric model of a CDPR with swivel pulleys (Eqs. 1-13 of [IMC19]_), its static and
forward geometrico-static problems (Eqs. 9, 14-15), and the self-calibration of the
start pose from incremental measurements (Eqs. 16-29).

The stable names used by scripts and tests:

* :func:`load_robot` / :class:`Robot` - robot files (TOML) and the immutable model;
* :func:`inverse_kinematics` - Eqs. (1)-(8), batched over poses (..., 6);
* :func:`static_equilibria` - every equilibrium for assigned tensions, with stability;
* :func:`solve_static` - one static solve (Eq. 9) from given starting poses;
* :func:`solve_fgs` - the forward geometrico-static problem (Eq. 15);
* :func:`tension_schedule`, :func:`simulate_acquisition` - the acquisition of Sec. 4;
* :func:`read_log`, :func:`write_log` - the measurement-log CSV format;
* :func:`calibrate` - the self-calibration NLLS (Eqs. 18-22) from the guess of Eq. (29).

Solvers report scipy's ``OptimizeResult`` vocabulary (``x``, ``fun``, ``cost``, ``status``,
``message``, ``success``) with the status codes of :data:`STATUS_MESSAGES`.

The layers: the numeric modules (robotfile, rotation, robot, kinematics, statics,
equilibria, fgs, lm, noise, continuation, acquisition, the file formats io, calibration,
design, symbolic)
import each other bottom-up, without cycles, and never the study layer
:mod:`cdprlib.studies` (runner, store, execution, files, tasks), which imports them; the
readers of other programs' files (:mod:`cdprlib.io.irma`) use robot and the log format only;
the command line :mod:`cdprlib.cli` sits on top.

The names are loaded when first used (``cdprlib.calibrate`` imports
:mod:`cdprlib.calibration` then; so does ``cdprlib.calibration`` itself), so that
``import cdprlib`` costs nothing and the ``cdpr`` command starts fast: ``cdpr --help``
needs neither numpy nor scipy. This lazy namespace is the package's only import inside a
function; the library's modules never import from it (they import from the module that
defines a name), so it can hide no import cycle.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_ (the Bibliography of the API reference).
"""


import importlib

__version__ = "0.1.0"

#: Where each name of the package is defined (a module of cdprlib).
_EXPORTS = {
    "Robot": "robot", "RobotFileError": "robotfile", "load_robot": "robot", "save_robot": "robot",
    "Kinematics": "kinematics", "KinematicsError": "kinematics", "inverse_kinematics": "kinematics",
    "default_split": "statics", "geometric_jacobian": "statics", "static_residual": "statics", "tensions": "statics",
    "Equilibrium": "equilibria", "StaticSolveResult": "equilibria", "solve_static": "equilibria",
    "static_equilibria": "equilibria",
    "FGSResult": "fgs", "solve_fgs": "fgs",
    "DEFAULT_NOISE": "noise", "MeasurementModel": "noise",
    "AcquisitionError": "continuation", "follow_equilibria": "continuation", "start_equilibrium": "continuation",
    "Acquisition": "acquisition", "noisy_log": "acquisition", "simulate_acquisition": "acquisition",
    "tension_schedule": "acquisition",
    "LogError": "io.logs", "LogWarning": "io.logs", "MeasurementLog": "io.logs", "read_log": "io.logs",
    "write_log": "io.logs",
    "CalibrationGuess": "calibration", "CalibrationProblem": "calibration", "CalibrationResult": "calibration",
    "calibrate": "calibration", "initial_guess": "calibration",
    "STATUS_MESSAGES": "lm",
}

#: The subpackages and modules reachable as attributes (``cdprlib.calibration``), imported when first used.
_SUBMODULES = ("acquisition", "calibration", "cli", "continuation", "design", "equilibria", "fgs", "io", "kinematics",
               "lm", "noise", "paperdata", "progress", "pulleys", "robot", "robotfile", "rotation", "statics",
               "studies", "symbolic")

__all__ = list(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    """Load a name of :data:`__all__` (or a submodule) when it is first used, and keep it."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_SUBMODULES))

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

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_ (the Bibliography of the API reference).
"""

from .robot import Robot, RobotFileError, load_robot, save_robot
from .kinematics import Kinematics, KinematicsError, inverse_kinematics
from .statics import default_split, geometric_jacobian, static_residual, tensions
from .equilibria import Equilibrium, StaticSolveResult, solve_static, static_equilibria
from .fgs import FGSResult, solve_fgs
# Sec. 4 (acquisition), the measurement log, and the calibration (Eqs. 16-22, 29).
from .noise import DEFAULT_NOISE, MeasurementModel
from .continuation import AcquisitionError, follow_equilibria, start_equilibrium
from .acquisition import Acquisition, noisy_log, simulate_acquisition, tension_schedule
from .io.logs import LogError, LogWarning, MeasurementLog, read_log, write_log
from .calibration import CalibrationGuess, CalibrationProblem, CalibrationResult, calibrate, initial_guess
from .lm import STATUS_MESSAGES

__version__ = "0.1.0"

__all__ = [
    "Robot", "RobotFileError", "load_robot", "save_robot",
    "Kinematics", "KinematicsError", "inverse_kinematics",
    "default_split", "geometric_jacobian", "static_residual", "tensions",
    "Equilibrium", "StaticSolveResult", "solve_static", "static_equilibria",
    "FGSResult", "solve_fgs",
    "Acquisition", "AcquisitionError", "MeasurementModel", "DEFAULT_NOISE", "follow_equilibria", "noisy_log",
    "simulate_acquisition", "start_equilibrium", "tension_schedule",
    "LogError", "LogWarning", "MeasurementLog", "read_log", "write_log",
    "CalibrationGuess", "CalibrationProblem", "CalibrationResult", "calibrate", "initial_guess",
    "STATUS_MESSAGES",
    "__version__",
]

"""Self-calibration of the start pose from incremental measurements, Eqs. (16)-(22) and (29).

The robot is led through tension set-points (Sec. 4); at each equilibrium k = 1..lam the
encoders give the increments Delta l*_k and Delta sigma*_k from the unknown start. The
calibration solves one nonlinear least-squares problem (Eq. 21) for the start lengths l^0,
the start swivel angles sigma^0 and every visited pose p_k, requiring each pose to be both
kinematically consistent with the measurements and in static equilibrium, then recovers
the start pose p0 from sigma^0 and l^0 by Eq. (15).

One module per concept:

* :mod:`cdprlib.calibration.blocks` - the measurement blocks (swivel Eq. 19, length Eq. 18,
  equilibrium Eq. 13, accelerometer, tension) and the parameter groups (winch-scale,
  swivel-axis), one module each, registered in one place; the paper's calibration is the
  block set swivel + length + equilibrium;
* :mod:`cdprlib.calibration.state` - the model at the poses that every block reads, and the
  rates it differentiates (Eqs. 9-13, 23-28);
* :mod:`cdprlib.calibration.layout` - the rows of a set, the shared unknowns, X of Eq. (20);
* :mod:`cdprlib.calibration.problem` - G(X) of Eq. (21) and its Jacobian (Eq. 22) as a stack
  of blocks: the only residual;
* :mod:`cdprlib.calibration.sparse` - the bordered pattern of Eq. (22), structural zeros dropped;
* :mod:`cdprlib.calibration.jacobians` - the Jacobian strategies: analytic, dense and sparse
  finite differences;
* :mod:`cdprlib.calibration.solver` - one damped Gauss-Newton core on the arrow structure,
  batched over starts, and scipy's least_squares;
* :mod:`cdprlib.calibration.guess` - the initial guess of Eq. (29);
* :mod:`cdprlib.calibration.search` - the guess that needs no tension (``guess="search"``);
* :mod:`cdprlib.calibration.multistart` - its start poses, batched solves and pool of minima;
* :mod:`cdprlib.calibration.start_pose` - p0 by Eq. (15);
* :mod:`cdprlib.calibration.evidence` - identifiability, uncertainty, bias, consistency,
  admissibility, and :func:`~cdprlib.calibration.evidence.diagnose` composing them;
* :mod:`cdprlib.calibration.result` - :class:`~cdprlib.calibration.result.CalibrationResult`;
* :mod:`cdprlib.calibration.calibrate` - :func:`~cdprlib.calibration.calibrate.calibrate`;
* :mod:`cdprlib.calibration.wiring` - the wiring check: the log refitted with its cables
  relabelled and its encoder signs flipped (``cdpr check-log``).

The measurement-log format is described in :mod:`cdprlib.io.logs`; ``cdpr simulate --truth``
writes the truth of a simulated log as ``{"p0": [6], "sigma0": [n], "l0": [n], "poses":
[[6], ...]}`` (poses p_1..p_lam).
"""

from .blocks import DEFAULT_SENSORS, GROUPS, MEASUREMENTS, PARAMETER_GROUPS, REFUSED_GROUPS, SENSORS
from .calibrate import EQ29_STARTS, GUESSES, JACOBIANS, LOSSES, calibrate
from .evidence import IdentifiabilityError, IdentifiabilityReport, diagnose, identifiability_report, precheck
from .guess import CalibrationGuess, initial_guess
from .jacobians import STRATEGIES, EvaluatedPoint, analytic_blocks, fd_dense_blocks, fd_dense_jacobian, fd_sparse_blocks
from .layout import Layout, check_estimate, check_sensors, equation_count, make_layout, pack_unknowns, truth_x
from .problem import CalibrationProblem, check_log
from .result import CalibrationResult
from .multistart import choose_minimum, sample_start_poses
from .search import SEARCH_STARTS, SearchError, SearchSummary, pose_guess, search_guess
from .solver import METHODS, SOLVERS, SolverRecord, arrow_least_squares, schur_least_squares, solve_schur, solve_scipy
from .sparse import BorderedPattern, blocks_from_jacobian
from .start_pose import StartPose, start_pose
from .state import PoseState, pose_block_reference

__all__ = [
    "JACOBIANS", "METHODS", "STRATEGIES", "SOLVERS", "LOSSES",
    "CalibrationGuess", "initial_guess",
    "GUESSES", "EQ29_STARTS", "SEARCH_STARTS", "SearchError", "SearchSummary", "search_guess", "pose_guess",
    "sample_start_poses",
    "choose_minimum",
    "CalibrationProblem", "PoseState", "check_log", "pack_unknowns", "truth_x", "pose_block_reference",
    "Layout", "make_layout", "check_sensors", "check_estimate", "equation_count",
    "EvaluatedPoint", "analytic_blocks", "fd_sparse_blocks", "fd_dense_blocks", "fd_dense_jacobian",
    "BorderedPattern", "blocks_from_jacobian",
    "MEASUREMENTS", "GROUPS", "SENSORS", "DEFAULT_SENSORS", "PARAMETER_GROUPS", "REFUSED_GROUPS",
    "IdentifiabilityError", "IdentifiabilityReport", "identifiability_report", "precheck", "diagnose",
    "SolverRecord", "arrow_least_squares", "schur_least_squares", "solve_schur", "solve_scipy",
    "StartPose", "start_pose",
    "CalibrationResult", "calibrate",
]

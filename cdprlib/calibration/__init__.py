"""Self-calibration of the start pose from incremental measurements, Eqs. (16)-(22) and (29).

The robot is led through tension set-points (Sec. 4); at each equilibrium k = 1..lam the
encoders give the increments Delta l*_k and Delta sigma*_k from the unknown start. The
calibration solves one nonlinear least-squares problem (Eq. 21) for the start lengths l^0,
the start swivel angles sigma^0 and every visited pose p_k, requiring each pose to be both
kinematically consistent with the measurements and in static equilibrium, then recovers
the start pose p0 from sigma^0 and l^0 by Eq. (15).

One module per concept:

* :mod:`cdprlib.calibration.model` - the residual G(X) of Eqs. (18)-(21), its per-pose
  blocks (Eqs. 23-28, fused), the unknowns' layout, the weights;
* :mod:`cdprlib.calibration.jacobians` - the Jacobian strategies: analytic (Eq. 22),
  dense and sparse finite differences;
* :mod:`cdprlib.calibration.sparse` - the arrow structure of Eq. (22): CSR assembly and back;
* :mod:`cdprlib.calibration.solvers` - the Schur-complement Gauss-Newton and scipy's
  least_squares, one common :class:`~cdprlib.calibration.solvers.SolverRecord`;
* :mod:`cdprlib.calibration.guess` - the initial guess of Eq. (29);
* :mod:`cdprlib.calibration.search` - the guess that needs no tension: a multi-start over
  the start pose (``guess="search"``);
* :mod:`cdprlib.calibration.start_pose` - p0 from sigma^0, l^0 by Eq. (15);
* :mod:`cdprlib.calibration.sensors` - the measurement blocks (swivel Eq. 19, length
  Eq. 18, equilibrium Eq. 13, accelerometer, tension) and the parameter groups estimated
  with the start pose (winch-scale, swivel-axis), ``calibrate(sensors=, estimate=)``;
* :mod:`cdprlib.calibration.identify` - the identifiability pre-check of a choice of
  sensors and groups (the count, the scaled singular values, the predicted std);
* :mod:`cdprlib.calibration.solve` - :func:`~cdprlib.calibration.solve.calibrate` and
  :class:`~cdprlib.calibration.solve.CalibrationResult`.

The measurement-log format is described in :mod:`cdprlib.logs`; ``cdpr simulate --truth``
writes the truth of a simulated log as ``{"p0": [6], "sigma0": [n], "l0": [n], "poses":
[[6], ...]}`` (poses p_1..p_lam).
"""

from .guess import CalibrationGuess, initial_guess
from .jacobians import (
    STRATEGIES,
    EvaluatedPoint,
    analytic_blocks,
    fd_dense_blocks,
    fd_dense_jacobian,
    fd_sparse_blocks,
)
from .model import CalibrationProblem, PoseState, check_log, fused_pose_block, pack_unknowns, pose_block_reference
from .search import SEARCH_STARTS, SearchSummary, choose_minimum, pose_guess, sample_start_poses, search_guess
from .solve import EQ29_STARTS, GUESSES, JACOBIANS, CalibrationResult, calibrate
from .solvers import METHODS, SOLVERS, SolverRecord, schur_least_squares, solve_schur, solve_scipy
from .identify import IdentifiabilityReport, identifiability_report, precheck
from .sensors import PARAMETER_GROUPS, REFUSED_GROUPS, SENSORS, IdentifiabilityError, sensor_log
from .sparse import ArrowPattern, BorderedPattern, blocks_from_jacobian
from .start_pose import StartPose, start_pose

__all__ = [
    "JACOBIANS", "METHODS", "STRATEGIES", "SOLVERS",
    "CalibrationGuess", "initial_guess",
    "GUESSES", "EQ29_STARTS", "SEARCH_STARTS", "SearchSummary", "search_guess", "pose_guess", "sample_start_poses",
    "choose_minimum",
    "CalibrationProblem", "PoseState", "check_log", "pack_unknowns", "fused_pose_block", "pose_block_reference",
    "EvaluatedPoint", "analytic_blocks", "fd_sparse_blocks", "fd_dense_blocks", "fd_dense_jacobian",
    "ArrowPattern", "BorderedPattern", "blocks_from_jacobian",
    "SENSORS", "PARAMETER_GROUPS", "REFUSED_GROUPS", "IdentifiabilityError", "sensor_log",
    "IdentifiabilityReport", "identifiability_report", "precheck",
    "SolverRecord", "schur_least_squares", "solve_schur", "solve_scipy",
    "StartPose", "start_pose",
    "CalibrationResult", "calibrate",
]

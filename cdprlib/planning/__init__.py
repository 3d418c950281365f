"""Planning the acquisition: the set-points that reach a stated accuracy of p0 in few sets, safely.

* :mod:`cdprlib.planning.setpoints`: the candidate set-points, their equilibria and the safety of
  a move (tension limits, continuation without a jump, stability, swivel clearance, box);
* :mod:`cdprlib.planning.information`: each candidate set's information and the predicted
  covariance of p0 of a selection (the calibration's covariance, summed set by set), and
  whether its own readings determine its pose and tensions;
* :mod:`cdprlib.planning.greedy`: the greedy sequential design, :func:`plan_acquisition`, and
  its :class:`Plan`.
"""

from .greedy import CRITERIA, MAX_SETS, Plan, PlanningError, Target, TimeModel, evaluate_setpoints, plan_acquisition
from .information import (DesignModel, design_model, determined, pose_determinacy,
                          selection_covariance, set_information, tension_determinacy)
from .setpoints import (MIN_CLEARANCE, MIN_POSE_DETERMINACY, MIN_TENSION_Z, Move, SafetyLimits, candidate_equilibria,
                        candidate_pool, check_poses, move, safe_candidates)

__all__ = ["CRITERIA", "MAX_SETS", "Plan", "PlanningError", "Target", "TimeModel", "evaluate_setpoints",
           "plan_acquisition", "DesignModel", "design_model", "selection_covariance", "set_information",
           "determined", "pose_determinacy", "tension_determinacy", "MIN_CLEARANCE", "MIN_POSE_DETERMINACY",
           "MIN_TENSION_Z", "Move", "SafetyLimits", "candidate_equilibria", "candidate_pool", "check_poses", "move",
           "safe_candidates"]

r"""The start pose from the calibrated shared unknowns: Eq. (15) with the start set's rows.

With sigma^0 and l^0 found, p0 solves the rows of the start set k = 0 at p0: the 6 + n
equations of Eq. (15) for the paper's sensors,
F(p) = [wrap(sigma(p) - sigma^0); l(p) - l^0; F3(p)] = 0, and with other sensors the same
rows of every block with zero increments and the start's own readings (an accelerometer,
load cells), the robot corrected by the estimated groups
(:meth:`~cdprlib.calibration.problem.CalibrationProblem.start_residual`). They are solved in
the least-squares sense by the same damped Gauss-Newton iteration as the NLLS
(:func:`cdprlib.calibration.solver.arrow_least_squares`, with no shared unknowns), with the
same model and the same ftol / xtol / gtol. Why not :func:`cdprlib.fgs.solve_fgs`: its one
tolerance serves both as a residual and as a gradient threshold, and with inconsistent
(noisy) sigma^0, l^0 it was seen to stop without converging. The tests check that both
give the same pose on consistent data.

**Weights.** With the paper's sensors Eq. (15) is solved unweighted, as printed (its rows
mix rad, m and N m). With other sensors or estimated groups the start row is weighted like
a measured set, by the problem's row weights when it has them: an accelerometer's m/s^2 and
a load cell's N then count by their declared noise (:func:`start_weights`).

The first start is the solved pose p_k whose measured increments are the smallest (in a
log of Sec. 4 the sets that close a ramp are back at T0, i.e. at p0 itself), so a step or
two suffice; if that fails, the guess start pose p_0,comp (tens of centimetres away in
Sec. 5.1) is the second start. This is the one linearisation point of Eq. (15) the
uncertainty propagation uses too (:func:`cdprlib.calibration.evidence.covariance.start_map`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fgs import wrap_angle
from .solver import schur_least_squares

__all__ = ["StartPose", "start_weights", "start_pose"]


@dataclass(frozen=True)
class StartPose:
    """The solution of Eq. (15) for the start pose.

    x : (6,) the pose p0 (m, rad); residual_norm : ||F(p0)|| (2-norm); success : bool (status > 0);
    status : a code of :data:`cdprlib.lm.STATUS_MESSAGES`; message : str.
    """

    x: np.ndarray
    residual_norm: float
    success: bool
    status: int
    message: str


def start_weights(problem) -> np.ndarray | None:
    """The weights (1, m) of the start row, or None for an unweighted Eq. (15) (module docstring)."""
    if problem.layout.paper or problem.w is None:
        return None
    return problem.w[:1]


def start_pose(problem, s, poses, fallback=None, *, ftol: float = 1e-12, xtol: float = 1e-12,
               gtol: float = 1e-12) -> StartPose:
    """Solve the start row (Eq. 15) for p0, given the shared unknowns s (ns,) and the solved poses
    (lam, 6) of ``problem`` (a :class:`~cdprlib.calibration.problem.CalibrationProblem`).

    Parameters
    ----------
    problem : CalibrationProblem
        Its model (robot, split, sensors, groups), its measured increments (to pick the
        first start) and its weights (:func:`start_weights`).
    s : (ns,) the shared unknowns: sigma^0 (rad; wrapped to (-pi, pi] here), l^0 (m), the groups.
    poses : (lam, 6) p_1..p_lam; the one with the smallest measured increments is the first start.
    fallback : (6,) optional second start (the guess's p_0,comp).
    ftol, xtol, gtol : termination, as for the NLLS.
    """
    s = np.array(s, dtype=float)
    if "sigma0" in problem.shared_slices:
        sl = problem.shared_slices["sigma0"]
        s[sl] = wrap_angle(s[sl])
    w0 = start_weights(problem)
    A0 = np.zeros((1, problem.m, 0))

    def residual(_s, Q):
        out = problem.start_residual(s, Q)
        if out is None or w0 is None:
            return out
        return out[0] * w0, out[1]

    def blocks(point):
        B = problem.pose_block(point.state, weighted=False, s=s, readings=problem.start_readings)
        return A0, B if w0 is None else B * w0[..., None]

    size = np.einsum("ki,ki->k", problem.dl, problem.dl) + np.einsum("ki,ki->k", problem.dsigma, problem.dsigma)
    starts = [np.asarray(poses, float)[int(np.argmin(size))]]
    if fallback is not None:
        starts.append(np.asarray(fallback, float))
    out = None
    for start in starts:
        out = schur_least_squares(residual, blocks, np.zeros(0), start[None], ftol=ftol, xtol=xtol, gtol=gtol,
                                  max_nfev=200, constant_A=True)
        if out.status > 0:
            break
    res = math.sqrt(2.0 * out.cost) if math.isfinite(out.cost) else math.nan
    return StartPose(x=np.array(out.x[-6:]), residual_norm=res, success=out.status > 0, status=int(out.status),
                     message=out.message)

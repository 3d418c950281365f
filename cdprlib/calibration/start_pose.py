r"""The start pose from the calibrated sigma^0 and l^0, Eq. (15).

With sigma^0 and l^0 found, p0 solves the 6 + n equations of Eq. (15),
F(p) = [wrap(sigma(p) - sigma^0); l(p) - l^0; F3(p)] = 0, in the least-squares sense,
unweighted. It is solved by the same damped Gauss-Newton iteration as the NLLS
(:func:`cdprlib.calibration.solvers.schur_least_squares`, with no shared unknowns), with
the same fused model and the same ftol / xtol / gtol. Why not
:func:`cdprlib.fgs.solve_fgs`: its one tolerance serves both as a residual and as a
gradient threshold, and with inconsistent (noisy) sigma^0, l^0 it was seen to stop
without converging. The tests check that both give the same pose on consistent data.

The first start is the solved pose p_k whose measured increments are the smallest (in a
log of Sec. 4 the sets that close a ramp are back at T0, i.e. at p0 itself), so a step or
two suffice; if that fails, the guess start pose p_0,comp (tens of centimetres away in
Sec. 5.1) is the second start. This is the one linearisation point of Eq. (15) the
uncertainty propagation uses too (:func:`cdprlib.uncertainty.start_pose_map`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fgs import wrap_angle
from .model import CalibrationProblem
from .solvers import schur_least_squares

__all__ = ["StartPose", "start_pose"]


@dataclass(frozen=True)
class StartPose:
    """The solution of Eq. (15) for the start pose.

    x : (6,) the pose p0 (m, rad); residual : ||F(p0)|| (2-norm); success : bool (status > 0);
    status : a code of :data:`cdprlib.lm.STATUS_MESSAGES`; message : str.
    """

    x: np.ndarray
    residual: float
    success: bool
    status: int
    message: str


def start_pose(problem: CalibrationProblem, sigma0, l0, poses, fallback=None, *, s=None, ftol: float = 1e-12,
               xtol: float = 1e-12, gtol: float = 1e-12) -> StartPose:
    """Solve Eq. (15) for p0 given sigma0, l0 (n,) and the solved poses (lam, 6) of ``problem``.

    For a problem with other sensors or estimated parameter groups, pass its solved shared
    unknowns ``s`` (ns,) instead (sigma0, l0 are then unused): p0 solves the rows of the
    start set k = 0 (:meth:`CalibrationProblem.start_residual`: zero increments, the start's
    accelerometer reading, its tensions, the equilibrium; the robot corrected by the
    estimated groups), weighted by the problem's weights of a set when it has them.

    Parameters
    ----------
    problem : CalibrationProblem
        Its model (robot, split) and measured increments (to pick the first start).
    sigma0, l0 : (n,) rad, m.
    poses : (lam, 6) p_1..p_lam; the one with the smallest measured increments is the first start.
    fallback : (6,) optional second start (the guess's p_0,comp).
    ftol, xtol, gtol : termination, as for the NLLS.
    """
    sigma0 = np.asarray(sigma0, float)
    l0 = np.asarray(l0, float)
    A0 = np.zeros((1, problem.m, 0))

    if s is None and not problem.default:
        raise ValueError("start_pose of a problem with other sensors or parameter groups needs its shared unknowns s=")

    def residual(_s, Q):
        st = problem.evaluate(Q)
        if st is None:
            return None
        r = np.concatenate([wrap_angle(st.kin.sigma - sigma0), st.kin.l - l0, st.F3], axis=1)
        return (r, st) if np.isfinite(r).all() else None

    def blocks(point):
        return A0, problem.pose_block(point.state, weighted=False)

    if s is not None:
        w0 = None if problem.w is None else problem.w[:1]

        def residual(_s, Q):  # noqa: F811 - the start set of any sensors
            out = problem.start_residual(s, Q)
            if out is None or w0 is None:
                return out
            return out[0] * w0, out[1]

        def blocks(point):  # noqa: F811
            B = problem.pose_block(point.state, weighted=False)
            return A0, B if w0 is None else B * w0[..., None]

    size = np.einsum("ki,ki->k", problem.dl, problem.dl) + np.einsum("ki,ki->k", problem.dsigma, problem.dsigma)
    starts = [np.asarray(poses, float)[int(np.argmin(size))]]
    if fallback is not None:
        starts.append(np.asarray(fallback, float))
    out = None
    for start in starts:
        out = schur_least_squares(residual, blocks, np.zeros(0), start[None], ftol=ftol, xtol=xtol, gtol=gtol,
                                  max_nfev=200)
        if out.status > 0:
            break
    res = math.sqrt(2.0 * out.cost) if math.isfinite(out.cost) else math.nan
    return StartPose(x=np.array(out.x[-6:]), residual=res, success=out.status > 0, status=int(out.status),
                     message=out.message)

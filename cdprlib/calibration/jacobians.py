"""The Jacobian strategies of the calibration: analytic (Eq. 22), dense and sparse finite differences.

Each strategy maps an evaluated point of the residual model to the blocks of Eq. (22),
``strategy(problem, point) -> (A (lam, m, ns), B (lam, m, 6))`` or None where the model is
not defined (``problem``: a :class:`~cdprlib.calibration.problem.CalibrationProblem`);
:data:`STRATEGIES` names them (``calibrate(jacobian=...)``):

* ``"analytic"``: the shared block -I and the per-pose blocks of Eqs. (23)-(28)
  (:meth:`~cdprlib.calibration.problem.CalibrationProblem.pose_block`), from the kinematics already computed for the
  residual at that point;
* ``"fd"``: dense forward differences, one residual evaluation per unknown (6 lam + ns
  per Jacobian), knowing nothing of the structure: the comparison of Sec. 5.1;
* ``"fd-sparse"``: forward differences that use the known structure: the pose
  coordinates of all poses are perturbed together (one residual evaluation per pose
  coordinate, since G_k depends on p_k only), the ns shared unknowns one at a time: 6 + ns
  evaluations per Jacobian, of which those of sigma^0, l^0 (and the winch scales) reuse the
  kinematics of the unperturbed poses.

Steps are those of scipy's 2-point rule: h = sqrt(eps) max(1, ||x||) with the sign of x;
backward where the forward point is outside the model's domain. As in scipy's ``trf``,
the residual evaluations made for finite differences are not counted in ``nfev``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .state import PoseState

__all__ = ["EvaluatedPoint", "STRATEGIES", "analytic_blocks", "fd_sparse_blocks", "fd_dense_blocks",
           "fd_dense_jacobian", "constant_shared_block"]

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class EvaluatedPoint:
    """A point (s, P) of the unknowns with the residual and the model state computed there.

    s : (ns,) the shared unknowns; P : (lam, 6) p_1..p_lam; r : (lam, m) the weighted
    residual; state : the :class:`~cdprlib.calibration.state.PoseState` at P.
    """

    s: np.ndarray
    P: np.ndarray
    r: np.ndarray
    state: PoseState


def analytic_blocks(problem, point: EvaluatedPoint):
    """(A, B) of Eq. (22) from the state of ``point`` (no new kinematics evaluation)."""
    if problem.A is not None:  # the shared block is constant (the default: -I)
        return problem.A, problem.pose_block(point.state)
    return problem.shared_block(point.s, point.state), problem.pose_block(point.state, s=point.s)


def _step(v):
    """scipy's 2-point step for the values v (array or float)."""
    return math.sqrt(_EPS) * np.where(np.asarray(v) >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(v))


def fd_sparse_blocks(problem, point: EvaluatedPoint):
    """(A, B) by forward differences that use the sparsity: 6 + ns residual evaluations.

    All poses are perturbed in the same coordinate at once (G_k depends on p_k only):
    6 evaluations. The ns shared unknowns are perturbed one at a time; the poses do not
    move then, so these evaluations reuse the kinematics of ``point.state``.
    """
    s, P, r = point.s, point.P, point.r
    B = np.empty((problem.lam, problem.m, 6))
    for c in range(6):
        col = P[:, c]
        h = _step(col)
        for sgn in (1.0, -1.0):
            Pp = P.copy()
            Pp[:, c] = col + sgn * h
            hh = Pp[:, c] - col
            out = problem.residual_state(s, Pp)
            if out is not None:
                break
        else:
            return None
        B[:, :, c] = (out[0] - r) / hh[:, None]
    A = np.empty((problem.lam, problem.m, problem.ns))
    for i in range(problem.ns):
        sp = s.copy()
        sp[i] = s[i] + float(_step(s[i]))
        if problem.kinematic:  # a group that moves the pulleys: the kinematics changes too
            out = problem.residual_state(sp, P)
            rp = None if out is None else out[0]
        else:
            rp = problem.residual_at(sp, point.state)
        if rp is None:
            return None
        A[:, :, i] = (rp - r) / (sp[i] - s[i])
    return A, B


def fd_dense_jacobian(problem, x, f0=None) -> np.ndarray | None:
    """Dense forward-difference Jacobian (lam m, ns + 6 lam): one residual per unknown.

    x : (ns + 6 lam,); f0 : the flat residual at x (computed if omitted). None where no
    forward or backward point is inside the model's domain.
    """
    x = np.asarray(x, dtype=float)
    f0 = problem.residual(x) if f0 is None else f0
    D = np.empty((problem.rows, problem.size))
    for j in range(problem.size):
        xp = x.copy()
        xp[j] = x[j] + float(_step(x[j]))
        fp = problem.residual(xp)
        if not np.isfinite(fp).all():
            xp[j] = x[j] - float(_step(x[j]))
            fp = problem.residual(xp)
            if not np.isfinite(fp).all():
                return None
        D[:, j] = (fp - f0) / (xp[j] - x[j])
    return D


def fd_dense_blocks(problem, point: EvaluatedPoint):
    """(A, B) taken out of the dense forward-difference Jacobian (:func:`fd_dense_jacobian`)."""
    D = fd_dense_jacobian(problem, problem.join_x(point.s, point.P), point.r.ravel())
    if D is None:
        return None
    lam, m, n2 = problem.lam, problem.m, problem.ns
    A = D[:, :n2].reshape(lam, m, n2)
    k = np.arange(lam)
    B = D[:, n2:].reshape(lam, m, lam, 6)[k, :, k, :]
    return A, B


#: The strategies by the names of ``calibrate(jacobian=...)``.
STRATEGIES = {"analytic": analytic_blocks, "fd": fd_dense_blocks, "fd-sparse": fd_sparse_blocks}


def constant_shared_block(problem, jacobian: str) -> bool:
    """Whether the strategy ``jacobian`` returns one constant shared block A at every point:
    the analytic one when ``problem.A`` is set (the paper's sensors: A = -I). Finite
    differences estimate A anew at each point (close to -I, not equal to it)."""
    return jacobian == "analytic" and problem.A is not None

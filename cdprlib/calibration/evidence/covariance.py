r"""How uncertain the answer is: the linearised covariance of the shared unknowns and of p0, one path.

The noise model
---------------
The measured rows of set k = 1..lam are the true values plus independent zero-mean errors
(:class:`cdprlib.noise.MeasurementModel`, the one noise description of cdprlib;
:func:`cdprlib.acquisition.measure` draws them), so that at the true unknowns X* the
residual of Eq. (20) is minus that noise on the measured rows: the static rows F3 (Eq. 13)
are model equations and carry none. A set-point (tension) error moves the true poses but
does not enter G at all (the poses are unknowns and the tensions are not used, the
footnote of Sec. 4), so it adds no row noise. The standard deviation of each row, with the
encoders' quantization, is :func:`cdprlib.noise.row_std`; the weights that give every
measured row unit variance and the exact rows a large weight are :func:`cdprlib.noise.row_weights`.

The linearised estimator
------------------------
Let J be the weighted Jacobian of Eq. (22) at X*, and e = W^{1/2} eps the weighted noise,
with diagonal covariance C (1 on measured rows under those weights, 0 on F3 rows). One
Gauss-Newton step from X* gives the first-order error of the estimate,

.. math:: \delta X = (J^T J)^{-1} J^T e, \qquad
          \mathrm{cov}(\delta X) = (J^T J)^{-1} J^T C J (J^T J)^{-1}.

This *sandwich* form is exact for a linear model with any weights. With W = Sigma^{-1} on
every row it reduces to the Gauss-Newton formula (J^T W J)^{-1}; here it does so only if
the F3 rows are read as noisy with standard deviation 1/w_3. As w_3 -> infinity both tend
to the covariance of the equality-constrained estimator (F3 = 0 exactly), which
:func:`shared_covariance` also computes directly (``exact_limit=True``).

Arrow structure: with J_k = [A_k, B_k] the rows of set k (A_k for the shared unknowns s,
B_k for p_k), eliminating the poses (as the Schur solver does) gives, with the projector
Q_k = I - B_k (B_k^T B_k)^{-1} B_k^T,

.. math:: S = \sum_k A_k^T Q_k A_k, \qquad
          \delta s = S^{-1} \sum_k A_k^T Q_k e_k, \qquad
          \mathrm{cov}(\delta s) = S^{-1} \Big(\sum_k A_k^T Q_k C_k Q_k A_k\Big) S^{-1},

O(lam) work. In the constrained limit the F3 rows of set k, B_{3,k} delta p_k = 0 (they do
not involve s), restrict delta p_k to the null space N_k of B_{3,k}: the same formulas hold
for the measured rows alone with B_k replaced by B_{m,k} N_k.

The start pose (Eq. 15)
-----------------------
p0 solves the start row r0(s, p0) = 0 in the least-squares sense with the start row's
weights W0 (:func:`cdprlib.calibration.start_pose.start_pose`; none for the paper's
sensors). Its stationarity condition, differentiated at a consistent point (r0 = 0, as at
the truth), gives delta p0 = G (A0 delta s + e0) with G = -pinv(W0 B0) W0, A0 and B0 the
Jacobians of the start row (:meth:`~cdprlib.calibration.problem.CalibrationProblem.start_blocks`)
and e0 the noise of the start's own readings (an accelerometer, load cells; the increments
are zero there by definition), so

.. math:: \mathrm{cov}(p_0) = M\, \mathrm{cov}(s)\, M^T + G C_0 G^T, \qquad M = G A_0

(:func:`start_map`). For the paper's sensors A0 = [-I; 0], W0 = I and there is no e0:
M = (B_0^T B_0)^{-1} B_0^T [I_2n; 0]. The terms dropped are of second order: they carry
r0, which is O(eps) at the estimate. :func:`problem_covariance` is the one covariance path
of cdprlib; :func:`predict_covariance` is it for a log and a point of the paper's sensors.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_, Secs. 3-5; the linearised covariance as in [BW88]_.


.. [BW88] D. M. Bates, D. G. Watts, *Nonlinear Regression Analysis and Its Applications*,
   Wiley, 1988 (the linearised covariance of a least-squares estimate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...io.logs import MeasurementLog
from ...noise import MeasurementModel, row_std
from ..problem import CalibrationProblem
from ..start_pose import start_weights

__all__ = ["project_out", "shared_covariance", "dense_covariance", "CovariancePrediction", "start_map",
           "problem_covariance", "predict_covariance"]


def project_out(B: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Q_k X_k with Q_k = I - B_k pinv(B_k) (the projector off the columns of B_k), batched.

    B (lam, m, p) of full column rank, X (lam, m, q); through the reduced QR of each B_k.
    """
    Qb, _ = np.linalg.qr(B)
    return X - Qb @ (np.swapaxes(Qb, 1, 2) @ X)


def shared_covariance(A, B, row_std, *, exact_limit: bool = False, prior_information=None) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the shared unknowns s of the linearised weighted least squares (sandwich form).

    Parameters
    ----------
    A : (lam, m, ns), B : (lam, m, p) the weighted Jacobian blocks of each set (Eq. 22:
        ns shared unknowns, p = 6 pose coordinates).
    row_std : broadcastable to (lam, m): standard deviation of the noise of each weighted
        residual row (weight times the row's noise std; 0 for the exact F3 rows).
    exact_limit : treat the rows with ``row_std == 0`` as exact constraints (the limit of
        an infinite weight on them) instead of using their weights.
    prior_information : optional (ns,) the information 1 / std^2 of a Gaussian prior on s
        (:class:`cdprlib.calibration.prior.Prior`, 0 where none): its rows, whitened, add it
        to S and, with unit variance, to the middle of the sandwich (the MAP's covariance).

    Returns
    -------
    cov : (ns, ns) S^{-1} (sum_k A_k^T Q_k C_k Q_k A_k) S^{-1}, C_k = diag(row_std_k^2).
    S : (ns, ns) sum_k A_k^T Q_k A_k (the information on s after the poses are eliminated;
        S^{-1} is the Gauss-Newton covariance when every row has unit weighted variance).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, ns = A.shape
    sd = np.broadcast_to(np.asarray(row_std, dtype=float), (lam, m))
    if exact_limit:
        exact = sd[0] == 0
        if not ((sd == 0) == exact[None, :]).all():
            raise ValueError("exact_limit needs the same exact rows in every set")
        if exact.any():
            noisy = ~exact
            B3 = B[:, exact, :]  # (lam, r, p)
            # null space of each B3_k: the last p - r right singular vectors
            _, sv, Vt = np.linalg.svd(B3)
            r = B3.shape[1]
            if (sv[:, -1] <= 1e-12 * sv[:, 0]).any():
                raise ValueError("the exact rows are rank deficient at some pose")
            N = np.swapaxes(Vt[:, r:, :], 1, 2)  # (lam, p, p - r)
            A, B, sd = A[:, noisy, :], B[:, noisy, :] @ N, sd[:, noisy]
    QA = project_out(B, A)  # Q_k A_k
    S = np.einsum("kmi,kmj->ij", A, QA)
    S = 0.5 * (S + S.T)
    mid = np.einsum("kmi,km,kmj->ij", QA, sd ** 2, QA)
    if prior_information is not None:
        L = np.diag(np.asarray(prior_information, float))
        S, mid = S + L, mid + L
    Sinv = np.linalg.inv(S)
    cov = Sinv @ mid @ Sinv
    return 0.5 * (cov + cov.T), S


def dense_covariance(J, row_std) -> np.ndarray:
    """The sandwich covariance (J^T J)^{-1} J^T C J (J^T J)^{-1} of all unknowns, dense.

    J : (rows, cols) weighted Jacobian; row_std : (rows,) std of the weighted row noise.
    The obviously-right reference :func:`shared_covariance` is tested against.
    """
    J = np.asarray(J.toarray() if hasattr(J, "toarray") else J, dtype=float)
    pinv = np.linalg.pinv(J)
    c = np.asarray(row_std, dtype=float) ** 2
    return (pinv * c[None, :]) @ pinv.T


@dataclass(frozen=True)
class CovariancePrediction:
    """Linearised covariance of a calibration (see the module docstring). SI units, rad.

    Attributes
    ----------
    cov_s : (ns, ns) covariance of the shared unknowns s (sandwich form).
    cov_p0 : (6, 6) covariance of p0 = [x, y, z, phi, theta, chi].
    std_p0 : (6,) sqrt(diag(cov_p0)).
    S : (ns, ns) the reduced information matrix of s (weighted).
    M : (6, ns) the start-pose map of Eq. (15) (:func:`start_map`).
    weights : (m,) or None, the row weights of a set; row_std : (lam, m) weighted row noise.
    exact_limit : whether F3 was treated as exact (infinite weight).
    cov_start : (6, 6) the part of cov_p0 from the noise of the start set's own readings,
        G C0 G^T (zero without an accelerometer or load cells).
    """

    cov_s: np.ndarray
    cov_p0: np.ndarray
    std_p0: np.ndarray
    S: np.ndarray
    M: np.ndarray
    weights: np.ndarray | None
    row_std: np.ndarray
    exact_limit: bool
    cov_start: np.ndarray | None = None

    @property
    def rms_position_error(self) -> float:
        """sqrt(E ||e_p||^2) = sqrt(trace of the position block of cov_p0), m."""
        return float(math.sqrt(np.trace(self.cov_p0[:3, :3])))

    @property
    def rms_angle_error(self) -> float:
        """sqrt(trace of the angle block of cov_p0), rad (the norm of the Tait-Bryan angle errors)."""
        return float(math.sqrt(np.trace(self.cov_p0[3:, 3:])))

    def to_json(self) -> dict:
        return {"cov_s": self.cov_s.tolist(), "cov_p0": self.cov_p0.tolist(), "std_p0": self.std_p0.tolist(),
                "M": self.M.tolist(), "exact_limit": self.exact_limit,
                "weights": None if self.weights is None else self.weights.tolist(),
                "rms_position_error": self.rms_position_error, "rms_angle_error": self.rms_angle_error}


def start_map(problem: CalibrationProblem, s, p0) -> tuple[np.ndarray, np.ndarray]:
    """(M (6, ns), G (6, m)): the start pose's linearised response, delta p0 = G (A0 delta s + e0)
    = M delta s + G e0 (module docstring), with G = -pinv(W0 B0) W0 and M = G A0 from
    :meth:`~cdprlib.calibration.problem.CalibrationProblem.start_blocks` at (s, p0) and the
    start row's weights W0 (:func:`cdprlib.calibration.start_pose.start_weights`).
    LinAlgError (a ValueError) where the start set's rows are not defined at p0."""
    out = problem.start_blocks(s, p0)
    if out is None:
        raise np.linalg.LinAlgError("the start set's rows are not defined at p0")
    A0, B0 = out
    w = start_weights(problem)
    w0 = np.ones(problem.m) if w is None else np.asarray(w, float)[0]
    G = -np.linalg.pinv(w0[:, None] * B0) * w0[None, :]  # (6, m)
    return G @ A0, G


def problem_covariance(problem: CalibrationProblem, A, B, s, p0, row_sd, start_sd=None, *,
                       exact_limit: bool = False) -> CovariancePrediction:
    r"""The covariance of the shared unknowns and of p0 of a calibration, for any sensors and groups.

    Parameters
    ----------
    problem : CalibrationProblem
    A : (lam, m, ns), B : (lam, m, 6)
        The weighted blocks of Eq. (22) at the solution (its weights are ``problem.w``).
    s : (ns,) the shared unknowns at the solution; p0 : (6,) the start pose.
    row_sd : (m,) the noise standard deviation of each (unweighted) residual row of a set;
        0 on the exact F3 rows (:func:`cdprlib.noise.row_std`).
    start_sd : (m,) optional, the noise of the start set's own readings (k = 0: the
        accelerometer and the tensions; its increments are zero by definition), not
        correlated with the sets 1..lam. Default: ``row_sd`` on the accelerometer and tension
        rows, 0 elsewhere.
    exact_limit : treat the F3 rows as exact constraints (w3 -> infinity) instead of their weight.

    cov_s is the sandwich covariance of :func:`shared_covariance` (with the problem's prior, if
    any: the MAP's covariance); cov_p0 = M cov_s M^T +
    G C0 G^T with M, G of :func:`start_map` and C0 = diag(start_sd^2) (module docstring).
    """
    lam, m = problem.lam, problem.m
    w = np.ones((lam, m)) if problem.w is None else np.asarray(problem.w, float)
    sd = np.asarray(row_sd, float)
    row_std_ = w * sd[None, :]
    cov_s, S = shared_covariance(A, B, row_std_, exact_limit=exact_limit,
                                 prior_information=None if problem.prior is None else problem.prior.information)
    M, G = start_map(problem, s, p0)
    if start_sd is None:
        start_sd = np.zeros(m)
        for kind in ("accelerometer", "tension"):
            if kind in problem.row_slices:
                start_sd[problem.row_slices[kind]] = sd[problem.row_slices[kind]]
    G0 = G * np.asarray(start_sd, float)[None, :]
    cov_start = G0 @ G0.T
    cov_p0 = M @ cov_s @ M.T + cov_start
    cov_p0 = 0.5 * (cov_p0 + cov_p0.T)
    return CovariancePrediction(cov_s=cov_s, cov_p0=cov_p0, std_p0=np.sqrt(np.clip(np.diag(cov_p0), 0.0, None)),
                                S=S, M=M, weights=None if problem.w is None else np.array(problem.w[0]),
                                row_std=row_std_, exact_limit=exact_limit, cov_start=0.5 * (cov_start + cov_start.T))


def predict_covariance(robot, log: MeasurementLog, x, p0, model: MeasurementModel, weights=None, *,
                       exact_limit: bool = False, split=None, jac=None) -> CovariancePrediction:
    """Predicted covariance of sigma^0, l^0 and p0 of ``calibrate(robot, log, weights=weights)``
    with the paper's sensors (:func:`problem_covariance`).

    Parameters
    ----------
    robot, log : the calibration's robot and (any) log of its set-points (the Jacobian does
        not depend on the measured values).
    x : (2n + 6 lam,) the point of linearisation: the solution X (``CalibrationResult.x``)
        or the truth (:func:`cdprlib.calibration.layout.truth_x`).
    p0 : (6,) the start pose there (``CalibrationResult.p0`` or the true p0).
    model : the noise model (:func:`cdprlib.noise.row_std`, quantization included).
    weights : the row weights the calibration used, broadcastable to (lam, 6 + n); None
        for the unweighted problem of the paper.
    exact_limit : F3 as exact constraints (w3 -> infinity) instead of its weight.
    jac : optional, the Jacobian (22) at ``x`` with these weights (``CalibrationResult.jac``,
        the final Jacobian of the solver); computed from the model if omitted.
    """
    problem = CalibrationProblem(robot, log, split=split, weights=weights)
    A, B = problem.pattern.blocks(jac) if jac is not None else problem.blocks(x)
    sd = row_std(problem.row_slices, problem.m, model, fill=False)
    return problem_covariance(problem, A, B, problem.split_x(x)[0], p0, sd, exact_limit=exact_limit)

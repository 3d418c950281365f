r"""Uncertainty and identifiability of the self-calibration: weights, predicted covariance, conditioning.

The noise model
---------------
The measured increments of set k = 1..lam are the true ones plus independent zero-mean
errors (:class:`cdprlib.acquisition.MeasurementModel`, the one noise description of
cdprlib; :func:`cdprlib.acquisition.measure` draws them),

.. math:: \Delta\sigma^*_k = \Delta\sigma_k + \epsilon^\sigma_k, \quad
          \Delta l^*_k = \Delta l_k + \epsilon^l_k, \qquad
          \epsilon^\sigma \sim N(0, s_\sigma^2), \ \epsilon^l \sim N(0, s_l^2),

so that at the true unknowns X* the residual of Eq. (20) is G_k(X*) = -[eps^sigma_k;
eps^l_k; 0]: the static rows F3 (Eq. 13) are model equations and carry no noise. A
set-point (tension) error moves the true poses but does not enter G at all (the poses are
unknowns and the tensions are not used, the footnote of Sec. 4), so it adds no row noise.
An encoder of resolution q with a random phase adds, to each increment, an error of mean
zero and variance q^2 f (1 - f) (f: the fractional part of the increment in counts), q^2/6
on average; :func:`residual_noise_std` adds that average to the Gaussian variance. It is an
approximation: the quantization errors of one encoder share its phase, so they are
correlated across k.

Weights (:func:`measurement_weights`): w = 1/s_sigma on the n swivel rows and 1/s_l on the
n length rows, so that every measured row of the weighted residual has unit variance, and
a chosen large weight w_3 on the 6 - n exact rows F3 (default :data:`F3_WEIGHT`).

The linearised estimator
------------------------
Let J be the weighted Jacobian of Eq. (22) at X*, and e = W^{1/2} eps the weighted noise,
with diagonal covariance C (1 on measured rows under the weights above, 0 on F3 rows). One
Gauss-Newton step from X* gives the first-order error of the estimate,

.. math:: \delta X = (J^T J)^{-1} J^T e, \qquad
          \mathrm{cov}(\delta X) = (J^T J)^{-1} J^T C J (J^T J)^{-1}.

This *sandwich* form is exact for a linear model with any weights. With W = Sigma^{-1} on
every row it reduces to the Gauss-Newton formula (J^T W J)^{-1}; here it does so only if
the F3 rows are read as noisy with standard deviation 1/w_3. As w_3 -> infinity both tend
to the covariance of the equality-constrained estimator (F3 = 0 exactly), which
:func:`shared_covariance` also computes directly (``exact_limit=True``).

Arrow structure: with J_k = [A_k, B_k] the rows of set k (A_k for the shared unknowns
s = [sigma^0; l^0], B_k for p_k), eliminating the poses (as the Schur solver of
:mod:`cdprlib.calibration` does) gives, with the projector Q_k = I - B_k (B_k^T B_k)^{-1} B_k^T,

.. math:: S = \sum_k A_k^T Q_k A_k, \qquad
          \delta s = S^{-1} \sum_k A_k^T Q_k e_k, \qquad
          \mathrm{cov}(\delta s) = S^{-1} \Big(\sum_k A_k^T Q_k C_k Q_k A_k\Big) S^{-1},

O(lam) work. In the constrained limit the F3 rows of set k, B_{3,k} delta p_k = 0 (they do
not involve s), restrict delta p_k to the null space N_k of B_{3,k}: the same formulas hold
for the measured rows alone with B_k replaced by B_{m,k} N_k.

The start pose (Eq. 15)
-----------------------
:func:`cdprlib.calibration.calibrate` finds p0 from sigma^0, l^0 by minimising ||F(p; s)||^2,
F = [sigma(p) - sigma^0; l(p) - l^0; F3(p)], unweighted. Its stationarity condition
B_0(p)^T F(p; s) = 0 (B_0 = dF/dp, (6 + n) x 6), differentiated at a consistent point
(F = 0, as at the truth), gives B_0^T (B_0 delta p0 - E delta s) = 0 with E = [I_2n; 0]:

.. math:: \delta p_0 = M \delta s, \quad M = (B_0^T B_0)^{-1} B_0^T E, \qquad
          \mathrm{cov}(p_0) = M\, \mathrm{cov}(s)\, M^T

(:func:`start_pose_map`). The terms dropped are of second order: they carry F, which is
O(eps) at the estimate.

Identifiability
---------------
:func:`jacobian_spectrum` gives the singular values of the (weighted) Jacobian (22), its
condition number and the weakest direction (the right singular vector of the smallest
singular value) split into its sigma^0, l^0, pose-position and pose-angle parts, and the
eigen-decomposition of S, the information on s left once the poses are eliminated.
Columns are in SI units (m, rad); a condition number depends on that choice.
:func:`conditioning` gives the unit-free condition number of the column-equilibrated
Jacobian and the predicted spread of P0 (the metric of the pulley-orientation study),
through :func:`predict_covariance`: there is one covariance path in cdprlib.
Acquisition designs beyond the one of Sec. 4 are in :mod:`cdprlib.design`; the Monte
Carlo and design-study tasks that use this module are in :mod:`cdprlib.studies.tasks`.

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

from .acquisition import Acquisition, MeasurementModel
# submodules, not the package: cdprlib.calibration.diagnostics uses this module
from .calibration.model import CalibrationProblem, pack_unknowns, pose_block_reference
from .calibration.sparse import blocks_from_jacobian
from .calibration.start_pose import start_pose
from .io.logs import MeasurementLog

__all__ = [
    "F3_WEIGHT",
    "residual_noise_std",
    "measurement_weights",
    "shared_covariance",
    "dense_covariance",
    "start_pose_map",
    "CovariancePrediction",
    "predict_covariance",
    "covariance_from_blocks",
    "problem_covariance",
    "problem_start_map",
    "truth_x",
    "JacobianSpectrum",
    "jacobian_spectrum",
    "conditioning",
    "Identifiability",
    "identifiability",
    "jackknife",
    "residual_variance_coefficients",
    "noise_from_residuals",
    "second_order_bias",
]

#: Default weight of the static rows F3 (Eq. 13), in 1/(N m) for the paper's robot (its F3
#: rows are the three moments): F3 read as known to 1 mN m, while the measured rows are
#: weighted to unit noise. On the Sec. 5.1 case at lam = 60 the predicted covariance of p0
#: is then within 1e-8 (relative) of the constrained limit w3 -> infinity, and the Schur
#: solver converges in a few iterations. Much larger weights buy nothing and hurt the
#: solver: measured there, w3 = 1e6 took about 16 000 residual evaluations and w3 = 1e8 did
#: not converge (the normal equations become too ill-conditioned for its damping).
F3_WEIGHT = 1e3

#: Rounds of the robust noise estimate of :func:`noise_from_residuals` (it stops earlier
#: when the variances change by less than 1e-6, relative; three or four rounds are usual).
ROBUST_NOISE_ROUNDS = 20


# --------------------------------------------------------------------------- weights

def residual_noise_std(model: MeasurementModel, n: int) -> np.ndarray:
    """Standard deviation of the noise on each residual row of one set, shape (6 + n,).

    Rows [sigma_1..sigma_n (rad), l_1..l_n (m), F3_1..F3_{6-n} (0: exact)]. With
    ``model.quantize`` the average quantization variance q^2/6 of each encoder is added
    (see the module docstring: an approximation). The tension error adds nothing.
    """
    var_s = model.dsigma_std ** 2
    var_l = model.dl_std ** 2
    if model.quantize:
        var_s += model.swivel_resolution ** 2 / 6.0
        var_l += model.length_resolution ** 2 / 6.0
    return np.concatenate([np.full(n, math.sqrt(var_s)), np.full(n, math.sqrt(var_l)), np.zeros(6 - n)])


def measurement_weights(model: MeasurementModel, n: int, f3_weight: float = F3_WEIGHT) -> np.ndarray:
    """Row weights of one set for ``calibrate(weights=...)``, shape (6 + n,).

    1/std on the swivel rows (1/rad) and length rows (1/m) from :func:`residual_noise_std`,
    ``f3_weight`` on the 6 - n static rows F3 (exact equations; see :data:`F3_WEIGHT`).
    Raises ValueError when the model has no noise on the swivel or the length increments
    (a zero standard deviation has no finite weight).
    """
    std = residual_noise_std(model, n)
    if not (std[: 2 * n] > 0).all():
        raise ValueError("measurement weights need a nonzero noise on both the swivel and the length "
                         f"increments (dsigma_std = {model.dsigma_std}, dl_std = {model.dl_std}, "
                         f"quantize = {model.quantize})")
    if not (math.isfinite(f3_weight) and f3_weight > 0):
        raise ValueError(f"f3_weight must be a finite number > 0, got {f3_weight!r}")
    w = np.empty(6 + n)
    w[: 2 * n] = 1.0 / std[: 2 * n]
    w[2 * n:] = f3_weight
    return w


# ------------------------------------------------------------ linearised covariance

def _project_out(B: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Q_k X_k with Q_k = I - B_k pinv(B_k) (the projector off the columns of B_k), batched.

    B (lam, m, p) of full column rank, X (lam, m, q); through the reduced QR of each B_k.
    """
    Qb, _ = np.linalg.qr(B)
    return X - Qb @ (np.swapaxes(Qb, 1, 2) @ X)


def shared_covariance(A, B, row_std, *, exact_limit: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the shared unknowns s of the linearised weighted least squares (sandwich form).

    Parameters
    ----------
    A : (lam, m, ns), B : (lam, m, p) the weighted Jacobian blocks of each set (Eq. 22:
        ns = 2n shared unknowns, p = 6 pose coordinates).
    row_std : broadcastable to (lam, m): standard deviation of the noise of each weighted
        residual row (weight times the row's noise std; 0 for the exact F3 rows).
    exact_limit : treat the rows with ``row_std == 0`` as exact constraints (the limit of
        an infinite weight on them) instead of using their weights.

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
    QA = _project_out(B, A)  # Q_k A_k
    S = np.einsum("kmi,kmj->ij", A, QA)
    S = 0.5 * (S + S.T)
    mid = np.einsum("kmi,km,kmj->ij", QA, sd ** 2, QA)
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


def start_pose_map(robot, p0, split=None) -> np.ndarray:
    """M (6, 2n) with delta p0 = M delta s: the start pose of Eq. (15) linearised (module docstring).

    Evaluated at the pose ``p0`` (6,) with the unweighted model of
    :func:`cdprlib.calibration.calibrate`'s start-pose solve.
    """
    B0 = pose_block_reference(robot, np.asarray(p0, dtype=float)[None], split)[0]  # (6 + n, 6)
    n = robot.n
    E = np.zeros((6 + n, 2 * n))
    E[np.arange(2 * n), np.arange(2 * n)] = 1.0
    return np.linalg.lstsq(B0, E, rcond=None)[0]


@dataclass(frozen=True)
class CovariancePrediction:
    """Linearised covariance of a calibration (see the module docstring). SI units, rad.

    Attributes
    ----------
    cov_s : (2n, 2n) covariance of [sigma^0; l^0] (sandwich form).
    cov_p0 : (6, 6) covariance of p0 = [x, y, z, phi, theta, chi].
    std_p0 : (6,) sqrt(diag(cov_p0)).
    S : (2n, 2n) the reduced information matrix of s (weighted).
    M : (6, 2n) the start-pose map of Eq. (15).
    weights : (6 + n,) or None, the row weights used; row_std : (lam, 6 + n) weighted row noise.
    exact_limit : whether F3 was treated as exact (infinite weight).
    """

    cov_s: np.ndarray
    cov_p0: np.ndarray
    std_p0: np.ndarray
    S: np.ndarray
    M: np.ndarray
    weights: np.ndarray | None
    row_std: np.ndarray
    exact_limit: bool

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


def predict_covariance(robot, log: MeasurementLog, x, p0, model: MeasurementModel, weights=None, *,
                       exact_limit: bool = False, split=None, jac=None) -> CovariancePrediction:
    """Predicted covariance of sigma^0, l^0 and p0 of ``calibrate(robot, log, weights=weights)``.

    Parameters
    ----------
    robot, log : the calibration's robot and (any) log of its set-points (the Jacobian does
        not depend on the measured values).
    x : (2n + 6 lam,) the point of linearisation: the solution X (``CalibrationResult.x``)
        or the truth (:func:`truth_x`).
    p0 : (6,) the start pose there (``CalibrationResult.p0`` or the true p0).
    model : the noise model (:func:`residual_noise_std`).
    weights : the row weights the calibration used, broadcastable to (lam, 6 + n); None
        for the unweighted problem of the paper.
    exact_limit : F3 as exact constraints (w3 -> infinity) instead of its weight.
    jac : optional, the Jacobian (22) at ``x`` with these weights (``CalibrationResult.jac``,
        the final Jacobian of the solver); computed from the model if omitted.
    """
    problem = CalibrationProblem(robot, log, split=split, weights=weights)
    if jac is not None:
        A, B = blocks_from_jacobian(jac, robot.n, log.lam)
    else:
        A, B = problem.blocks(x)
    return covariance_from_blocks(robot, A, B, p0, model, weights, split=problem.split, exact_limit=exact_limit)


def covariance_from_blocks(robot, A, B, p0, model: MeasurementModel, weights=None, *, split=None,
                           exact_limit: bool = False) -> CovariancePrediction:
    """:func:`predict_covariance` from the blocks A (lam, 6 + n, 2n), B (lam, 6 + n, 6) of the
    (weighted) Jacobian (22) at the solution, p0 (6,) and the row ``weights`` (broadcastable
    to (lam, 6 + n), or None) the blocks were weighted with: the one covariance path."""
    lam = A.shape[0]
    w = np.ones((lam, 6 + robot.n)) if weights is None else np.broadcast_to(np.asarray(weights, float),
                                                                            (lam, 6 + robot.n))
    row_std = w * residual_noise_std(model, robot.n)[None, :]
    cov_s, S = shared_covariance(A, B, row_std, exact_limit=exact_limit)
    M = start_pose_map(robot, p0, split=split)
    cov_p0 = M @ cov_s @ M.T
    cov_p0 = 0.5 * (cov_p0 + cov_p0.T)
    return CovariancePrediction(cov_s=cov_s, cov_p0=cov_p0, std_p0=np.sqrt(np.clip(np.diag(cov_p0), 0.0, None)),
                                S=S, M=M, weights=None if weights is None else np.array(weights, dtype=float),
                                row_std=row_std, exact_limit=exact_limit)


def problem_covariance(problem: CalibrationProblem, A, B, s, p0, row_sd, start_sd=None) -> CovariancePrediction:
    r"""The covariance of the shared unknowns and of p0 for any choice of sensors and parameter groups.

    The generalisation of :func:`covariance_from_blocks` to a
    :class:`~cdprlib.calibration.model.CalibrationProblem` with other sensors or estimated
    groups (the default problem gives the same numbers, tested; the calibration keeps
    :func:`covariance_from_blocks` on it).

    Parameters
    ----------
    problem : CalibrationProblem
    A : (lam, m, ns), B : (lam, m, 6)
        The weighted blocks of Eq. (22) at the solution (its weights are ``problem.w``).
    s : (ns,) the shared unknowns at the solution; p0 : (6,) the start pose.
    row_sd : (m,) the noise standard deviation of each (unweighted) residual row of a set;
        0 on the exact F3 rows.
    start_sd : (m,) optional, the noise of the start set's own readings (k = 0: the
        accelerometer and the tensions; its increments are zero by definition), not
        correlated with the sets 1..lam. Default: ``row_sd`` on the accelerometer and tension
        rows, 0 elsewhere.

    cov_s is the sandwich covariance of :func:`shared_covariance`. The start pose solves
    the start row r0(s, p0) = 0 (:meth:`CalibrationProblem.start_residual`) in the
    least-squares sense with the row weights w0 of a set (as
    :func:`cdprlib.calibration.start_pose.start_pose` does), so, linearised,
    delta p0 = G (A0 delta s + e0) with G = -pinv(W0 B0) W0, A0 and B0 from
    :meth:`CalibrationProblem.start_blocks`, e0 the noise of the start's readings:
    cov_p0 = M cov_s M^T + G C0 G^T with M = G A0 (6, ns), C0 = diag(start_sd^2). For the
    paper's sensors A0 = [-I; 0] and W0 = I: M is :func:`start_pose_map`.
    """
    lam, m = problem.lam, problem.m
    w = np.ones((lam, m)) if problem.w is None else np.asarray(problem.w, float)
    sd = np.asarray(row_sd, float)
    row_std = w * sd[None, :]
    cov_s, S = shared_covariance(A, B, row_std)
    M, G = problem_start_map(problem, s, p0)
    if start_sd is None:
        start_sd = np.zeros(m)
        for kind in ("accelerometer", "tension"):
            if kind in problem.row_slices:
                start_sd[problem.row_slices[kind]] = sd[problem.row_slices[kind]]
    G0 = G * np.asarray(start_sd, float)[None, :]
    cov_p0 = M @ cov_s @ M.T + G0 @ G0.T
    cov_p0 = 0.5 * (cov_p0 + cov_p0.T)
    return CovariancePrediction(cov_s=cov_s, cov_p0=cov_p0, std_p0=np.sqrt(np.clip(np.diag(cov_p0), 0.0, None)),
                                S=S, M=M, weights=None if problem.w is None else np.array(problem.w[0]),
                                row_std=row_std, exact_limit=False)


def problem_start_map(problem: CalibrationProblem, s, p0) -> tuple[np.ndarray, np.ndarray]:
    """(M (6, ns), G (6, m)): the start pose's linearised response, delta p0 = G (A0 delta s + e0)
    = M delta s + G e0 (:func:`problem_covariance`), with G = -pinv(W0 B0) W0 and M = G A0 from
    :meth:`CalibrationProblem.start_blocks` at (s, p0) and the row weights W0 of a set.
    LinAlgError (a ValueError) where the start set's rows are not defined at p0."""
    out = problem.start_blocks(s, p0)
    if out is None:
        raise np.linalg.LinAlgError("the start set's rows are not defined at p0")
    A0, B0 = out
    w0 = np.ones(problem.m) if problem.w is None else np.asarray(problem.w, float)[0]
    G = -np.linalg.pinv(w0[:, None] * B0) * w0[None, :]  # (6, m)
    return G @ A0, G


def truth_x(acq: Acquisition) -> np.ndarray:
    """The true unknowns X = [sigma^0; l^0; p_1; ...; p_lam] of an acquisition (Eq. 20), (2n + 6 lam,)."""
    return pack_unknowns(acq.sigma0, acq.l0, acq.poses[1:])


# ------------------------------------------------------------------ identifiability

@dataclass(frozen=True)
class JacobianSpectrum:
    """Singular values of the Jacobian (22) and its weakest direction.

    Attributes
    ----------
    singular_values : (2n + 6 lam,) ndarray
        Descending.
    condition : float
        Largest / smallest singular value.
    weakest : (2n + 6 lam,) ndarray
        Unit right singular vector of the smallest singular value.
    weakest_parts : dict
        Fractions of ``|weakest|^2`` in sigma^0, l^0, the pose positions and the pose
        angles (they sum to 1), and ``"pose_k"``: the set k (1-based) whose pose holds the
        largest share, with that share as ``"pose_k_share"``.
    S_eigenvalues : (2n,) ndarray
        Ascending eigenvalues of the reduced information S on s.
    S_weakest : (2n,) ndarray
        Unit eigenvector of the smallest one, [sigma^0; l^0] components.
    """

    singular_values: np.ndarray
    condition: float
    weakest: np.ndarray
    weakest_parts: dict
    S_eigenvalues: np.ndarray
    S_weakest: np.ndarray


def jacobian_spectrum(A, B) -> JacobianSpectrum:
    """The spectrum of J = Eq. (22) assembled from its blocks A (lam, m, 2n), B (lam, m, 6).

    Dense SVD of J (a few seconds at lam = 372 with one BLAS thread), plus the eigen-decomposition of the
    reduced information S = sum_k A_k^T Q_k A_k (:func:`shared_covariance`).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, ns = A.shape
    J = np.zeros((lam * m, ns + 6 * lam))
    for k in range(lam):
        J[k * m:(k + 1) * m, :ns] = A[k]
        J[k * m:(k + 1) * m, ns + 6 * k: ns + 6 * k + 6] = B[k]
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    v = Vt[-1]
    parts = _weakest_parts(v, ns)
    QA = _project_out(B, A)
    S = np.einsum("kmi,kmj->ij", A, QA)
    ev, evec = np.linalg.eigh(0.5 * (S + S.T))
    return JacobianSpectrum(singular_values=sv, condition=float(sv[0] / sv[-1]), weakest=v, weakest_parts=parts,
                            S_eigenvalues=ev, S_weakest=evec[:, 0])


def conditioning(robot, log: MeasurementLog, x, noise: MeasurementModel | None = None, p0=None) -> dict:
    """Conditioning of the unweighted calibration Jacobian (22) at ``x`` and the linearised P0 spread.

    Parameters
    ----------
    robot, log : the problem (its unweighted residual, as in the paper).
    x : (2n + 6 lam,) the point, normally the solution X = [sigma0; l0; p_1..p_lam].
    noise : the measurement noise for the linearised spread (None: skip it).
    p0 : (6,) the start pose belonging to x (default: Eq. (15) solved from x's sigma0, l0
        by :func:`cdprlib.calibration.start_pose`, as the calibration does).

    Returns
    -------
    dict with

    * ``kappa``: condition number of J_s = J D^{-1}, D = diag of the column 2-norms of J
      (rows unweighted: rad, m, N / N m). Column equilibration makes it independent of
      the units of the unknowns and, by van der Sluis' theorem [vdS69]_, within a factor
      sqrt(6 lam + 2n) of the best diagonal column scaling;
    * ``smin``, ``smax``: extreme singular values of J_s;
    * ``p0_std`` (m): sqrt(trace) of the position block of the covariance of P0 predicted
      by :func:`predict_covariance` (unweighted problem, the noise of ``noise`` on the
      Delta sigma* and Delta l* rows);
    * ``p0_std_angle`` (rad): the same for the three angles.

    .. [vdS69] A. van der Sluis, "Condition numbers and equilibration of matrices",
       Numerische Mathematik 14, 14-23, 1969.
    """
    x = np.asarray(x, float)
    problem = CalibrationProblem(robot, log)
    J = problem.jacobian(x).toarray()
    Js = J / np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(Js, compute_uv=False)
    out = {"kappa": float(sv[0] / sv[-1]), "smin": float(sv[-1]), "smax": float(sv[0])}
    if noise is not None:
        if p0 is None:
            s, P = problem.split_x(x)
            sp = start_pose(problem, s[: robot.n], s[robot.n:], P)
            if not sp.success:
                raise ValueError(f"the start pose (Eq. 15) did not converge at x: {sp.message}")
            p0 = sp.x
        pred = predict_covariance(robot, log, x, p0, noise)
        out["p0_std"] = pred.rms_position_error
        out["p0_std_angle"] = pred.rms_angle_error
    return out


# ------------------------------------------------------------ fast identifiability

@dataclass(frozen=True)
class Identifiability:
    """The extreme singular values of the column-scaled Jacobian (22), from its blocks.

    Attributes
    ----------
    smallest : float
        The smallest singular value relative to the largest (1 / condition_number), of
        J D^{-1} with D the column 2-norms (the scaling of the solvers' damping).
    condition_number : float
        Largest / smallest singular value (inf when a column or a pose block is zero).
    weakest : (2n + 6 lam,) ndarray
        Unit right singular vector of the smallest singular value, in the scaled unknowns.
    weakest_parts : dict
        Fractions of ``|weakest|^2`` in each group of shared unknowns (``sigma0``, ``l0`` by
        default), ``positions``, ``angles`` (sum 1), ``pose_k`` (1-based set holding the
        largest share) and ``pose_k_share``.
    """

    smallest: float
    condition_number: float
    weakest: np.ndarray
    weakest_parts: dict


def _weakest_parts(v: np.ndarray, ns: int, shared: dict | None = None) -> dict:
    """Shares of ``|v|^2`` (v: (ns + 6 lam,)) in each group of shared unknowns (``shared``: name ->
    slice of the ns shared unknowns; default ``sigma0`` the first ns // 2 and ``l0`` the rest),
    in the pose positions and angles, and ``pose_k`` (1-based set holding the largest share)
    with ``pose_k_share``."""
    if shared is None:
        shared = {"sigma0": slice(0, ns // 2), "l0": slice(ns // 2, ns)}
    P = v[ns:].reshape(-1, 6)
    share = np.sum(P ** 2, axis=1)
    out = {name: float(v[sl] @ v[sl]) for name, sl in shared.items()}
    out.update(positions=float(np.sum(P[:, :3] ** 2)), angles=float(np.sum(P[:, 3:] ** 2)),
               pose_k=int(np.argmax(share)) + 1 if share.size else 0,
               pose_k_share=float(share.max()) if share.size else 0.0)
    return out


def identifiability(A, B, shared: dict | None = None) -> Identifiability:
    """Condition of the column-scaled Jacobian (22) from its blocks, without forming it.

    A (lam, m, ns), B (lam, m, 6): the (weighted) blocks. ``shared``: the groups of the ns
    shared unknowns (name -> slice, ``CalibrationProblem.shared_slices``) that
    ``weakest_parts`` names; default sigma^0, l^0 (ns = 2n). J^T J is arrow-structured, so its
    inverse is applied by the Schur elimination of the calibration solver (one batched 6 x 6
    solve and one 2n x 2n solve); the largest eigenvalue of J^T J and the largest of its
    inverse come from Lanczos iterations (``scipy.sparse.linalg.eigsh``) on those
    operators. O(lam) work, a few milliseconds at lam = 60, where a dense SVD
    (:func:`jacobian_spectrum`) takes tens. A zero column, a singular pose block or a
    singular Schur complement is reported as an infinite condition number with the
    direction that causes it.
    """
    import scipy.sparse.linalg as sla

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, ns = A.shape
    size = ns + 6 * lam
    dA = np.sqrt(np.einsum("kmi,kmi->i", A, A))
    dB = np.sqrt(np.einsum("kmi,kmi->ki", B, B))
    scale = np.concatenate([dA, dB.ravel()])
    tiny = scale <= 1e-300
    if tiny.any():
        v = np.zeros(size)
        v[int(np.argmax(tiny))] = 1.0
        return Identifiability(0.0, math.inf, v, _weakest_parts(v, ns, shared))
    As, Bs = A / dA, B / dB[:, None, :]
    V = np.swapaxes(Bs, 1, 2) @ Bs  # (lam, 6, 6)
    W = np.swapaxes(Bs, 1, 2) @ As  # (lam, 6, ns)
    U = np.einsum("kmi,kmj->ij", As, As)

    def matvec(x):
        x = np.asarray(x, dtype=float).ravel()
        xs, xp = x[:ns], x[ns:].reshape(lam, 6)
        y = np.einsum("kmi,i->km", As, xs) + np.einsum("kmj,kj->km", Bs, xp)  # J x
        return np.concatenate([np.einsum("kmi,km->i", As, y), np.einsum("kmj,km->kj", Bs, y).ravel()])

    ev_V = np.linalg.eigvalsh(V)  # (lam, 6) ascending
    if (ev_V[:, 0] <= 1e-14 * ev_V[:, -1]).any():  # a pose not determined by its own rows
        k = int(np.argmin(ev_V[:, 0] / ev_V[:, -1]))
        w, vec = np.linalg.eigh(V[k])
        v = np.zeros(size)
        v[ns + 6 * k: ns + 6 * k + 6] = vec[:, 0]
        return Identifiability(0.0, math.inf, v, _weakest_parts(v, ns, shared))
    Vinv = np.linalg.inv(V)
    VW = Vinv @ W  # (lam, 6, ns)
    S = U - np.einsum("kji,kjl->il", W, VW)
    S = 0.5 * (S + S.T)
    ev_S = np.linalg.eigvalsh(S)
    try:
        # numerically singular (its smallest eigenvalue can come out <= 0 by roundoff: the
        # Lanczos iteration on its inverse below would then miss that direction)
        Sinv = None if ev_S[0] <= 1e-14 * ev_S[-1] else np.linalg.inv(S)
    except np.linalg.LinAlgError:
        Sinv = None
    if Sinv is None or not np.isfinite(Sinv).all():
        w, vec = np.linalg.eigh(S)
        xs = vec[:, 0]
        v = np.concatenate([xs, (-VW @ xs).ravel()])
        v /= np.linalg.norm(v)
        return Identifiability(0.0, math.inf, v, _weakest_parts(v, ns, shared))

    def solve(b):  # (J^T J)^{-1} b by the Schur elimination
        b = np.asarray(b, dtype=float).ravel()
        bs, bp = b[:ns], b[ns:].reshape(lam, 6)
        z = np.einsum("kij,kj->ki", Vinv, bp)
        xs = Sinv @ (bs - np.einsum("kji,kj->i", W, z))
        xp = z - np.einsum("kij,j->ki", VW, xs)
        return np.concatenate([xs, xp.ravel()])

    op = sla.LinearOperator((size, size), matvec=matvec, dtype=float)
    inv = sla.LinearOperator((size, size), matvec=solve, dtype=float)
    v0 = np.ones(size) / math.sqrt(size)
    # the largest eigenvalue is that of the stiffest pose block or just above it (the
    # coupling through s is weak): starting there, Lanczos needs about 100 products at
    # lam = 10,002 instead of about 1,500 from a flat start (7 s)
    k_top = int(np.argmax(ev_V[:, -1]))
    v_top = np.zeros(size)
    v_top[ns + 6 * k_top: ns + 6 * k_top + 6] = np.linalg.eigh(V[k_top])[1][:, -1]
    lmax = float(sla.eigsh(op, k=1, which="LA", v0=v_top + 1e-3 * v0, return_eigenvectors=False, tol=1e-6)[0])
    mu, vec = sla.eigsh(inv, k=1, which="LA", v0=v0, tol=1e-8)
    lmin = 1.0 / float(mu[0])
    v = vec[:, 0] / np.linalg.norm(vec[:, 0])
    smallest = math.sqrt(max(lmin, 0.0) / lmax)
    return Identifiability(smallest, 1.0 / smallest if smallest > 0 else math.inf, v, _weakest_parts(v, ns, shared))


def jackknife(A, B, r, M) -> tuple[np.ndarray, np.ndarray]:
    """Leave-one-set-out changes of [sigma0; l0] and p0, linearised at a solution.

    Parameters
    ----------
    A : (lam, m, 2n), B : (lam, m, 6), r : (lam, m)
        The weighted Jacobian blocks and residual at the solution of Eq. (21).
    M : (6, 2n)
        The start-pose map of Eq. (15) at p0 (:func:`start_pose_map`).

    Returns
    -------
    ds : (lam, 2n), dp0 : (lam, 6)
        The change of the shared unknowns and of p0 when set k is left out: one Gauss-Newton
        step from the solution for the problem without set k. At the solution the gradient
        vanishes (B_k^T r_k = 0 for every pose, sum_k A_k^T r_k = 0 for s), so without set k
        the gradient on s is -A_k^T r_k and the step is ds_k = S_{-k}^{-1} A_k^T r_k with
        S_{-k} = S - A_k^T Q_k A_k (the reduced information without set k).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    r = np.asarray(r, dtype=float)
    QA = _project_out(B, A)
    Sk = np.einsum("kmi,kmj->kij", A, QA)  # (lam, 2n, 2n)
    S = Sk.sum(axis=0)
    g = np.einsum("kmi,km->ki", QA, r)  # A_k^T Q_k r_k (= A_k^T r_k at the solution)
    ds = np.linalg.solve(S[None] - Sk, g[..., None])[..., 0]
    return ds, ds @ np.asarray(M, dtype=float).T


def residual_variance_coefficients(A, B, w, kinds, per_row: bool = False) -> np.ndarray:
    r"""How the noise of each kind of row shows in the residuals of each kind, linearised.

    With independent noise of variance v_b on the rows of kind b (none on the others), the
    unweighted residual at the solution of the weighted least squares is, to first order,
    r = W^{-1} (I - H) W e, H = J (J^T J)^{-1} J^T the hat matrix of the weighted Jacobian
    J = [A, B] (Eq. 22). So E[sum of r_i^2 over the rows of kind a] = sum_b C[a, b] v_b with

    .. math:: C_{ab} = \| W_a^{-1} (I - H) W_b \|_F^2

    (W_a: the weights of the rows of kind a, zero elsewhere). The fit absorbs part of the
    noise (the degrees of freedom) and moves part of it between kinds: noise on the lengths
    alone leaves residuals on the swivel rows too. H is never formed: with P_k the projector
    on the columns of B_k and A~_k = (I - P_k) A_k, H = blockdiag(P_k) + A~ S^{-1} A~^T with
    S = sum_k A~_k^T A~_k (the reduced normal matrix), so C costs O(lam) small products.

    Parameters
    ----------
    A : (lam, m, ns), B : (lam, m, 6)
        The weighted Jacobian blocks of each set.
    w : (lam, m) or None
        The row weights (None: all 1).
    kinds : sequence of K boolean masks (m,)
        The rows of one set that belong to each kind (e.g. swivel rows, length rows).

    per_row : return the coefficients of every row instead of their sums over each kind.

    Returns
    -------
    C : (K, K) ndarray; C[a, b] >= 0. With ``per_row``: c (lam, m, K), the variance of the
        residual of row i of set k is sum_b c[k, i, b] v_b (C[a, b] is the sum of c[..., b]
        over the rows of kind a).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, _ = A.shape
    W = np.ones((lam, m)) if w is None else np.broadcast_to(np.asarray(w, dtype=float), (lam, m))
    Qb, _ = np.linalg.qr(B)
    At = A - Qb @ (np.swapaxes(Qb, 1, 2) @ A)  # A~_k = (I - P_k) A_k
    S = np.einsum("kmi,kmj->ij", At, At)
    Sinv = np.linalg.pinv(S)
    N = np.eye(m)[None] - Qb @ np.swapaxes(Qb, 1, 2)  # I - P_k, (lam, m, m)
    G = At @ Sinv @ np.swapaxes(At, 1, 2)  # diagonal blocks of A~ S^-1 A~^T, (lam, m, m)
    with np.errstate(divide="ignore"):
        Winv = np.where(W > 0, 1.0 / W, 0.0)
    masks = [np.asarray(k, bool) for k in kinds]
    K = len(kinds)
    # row i of set k: ||(I - H)_(k,i) T_b||^2 / W_ki^2, with (I - H) = blockdiag(N_k) - A~ S^-1 A~^T:
    # within set k the square of N_k - G_k, across the sets the low-rank part alone
    c = np.zeros((lam, m, K))
    for b, kb in enumerate(masks):
        t2 = np.where(kb[None], W, 0.0) ** 2
        XTb = np.einsum("kmi,km,kmj->ij", At, t2, At)  # sum_k A~_k^T T_b^2 A~_k
        local = np.einsum("kij,kj->ki", N * N - 2.0 * N * G, t2)
        glob = np.einsum("kmi,ij,kmj->km", At, Sinv @ XTb @ Sinv, At)
        c[:, :, b] = Winv ** 2 * (local + glob)
    if per_row:
        return np.maximum(c, 0.0)
    return np.maximum(_kind_sums(c, masks), 0.0)


def _kind_sums(c, masks) -> np.ndarray:
    """C (K, K) from per-row coefficients c (lam, m, K): C[a] = the sum of c over the rows of kind a."""
    return np.stack([c[:, ka, :].sum(axis=(0, 1)) for ka in masks])


def noise_from_residuals(A, B, r, w, kinds, robust: bool = True) -> np.ndarray:
    """The noise standard deviation of each kind of row that explains the residuals, (K,).

    Solves sum_b C[a, b] v_b = R_a (:func:`residual_variance_coefficients`) for v >= 0 (a
    non-negative least-squares solve of the K x K system), with R_a the sum of squares of
    the unweighted residuals ``r`` (lam, m) on the rows of kind a: the plain sum when not
    ``robust``. When ``robust`` (so that a few outliers do not inflate it), from a robust
    scale: the rows of one kind do not have one variance (their leverages differ, and
    noise of one kind shows on the other), so each round predicts the variance of every
    row from v (the per-row coefficients) and takes R_a as the predicted sum over kind a
    times (1.4826 median ``|r_i| / predicted std_i``)^2, until v settles
    (at most ``ROBUST_NOISE_ROUNDS``, a constant of this module; the first round assumes one
    variance per kind).
    On the paper's lam = 60 case with 0.05 m of noise on the lengths alone, the estimate
    averages 0.048 m (a median over all the rows of a kind, as before, gave 0.043 m).
    Returns sqrt(v).
    """
    import scipy.optimize

    r = np.asarray(r, dtype=float)
    masks = [np.asarray(k, bool) for k in kinds]
    if not robust:
        C = residual_variance_coefficients(A, B, w, kinds)
        R = np.array([float(np.sum(r[:, k] ** 2)) for k in masks])
        return np.sqrt(scipy.optimize.nnls(C, R)[0])
    c = residual_variance_coefficients(A, B, w, kinds, per_row=True)  # (lam, m, K)
    C = _kind_sums(c, masks)  # (K, K)
    # start: every row of a kind with the same variance; then scale each kind's predicted
    # variances by the robust ratio of the actual residuals to them (their leverages differ)
    R = np.array([r[:, k].size * (1.4826 * float(np.median(np.abs(r[:, k])))) ** 2 for k in masks])
    v = scipy.optimize.nnls(C, R)[0]
    for _ in range(ROBUST_NOISE_ROUNDS):
        pred = c @ v  # (lam, m) predicted residual variances
        R_new = np.zeros(len(masks))
        for a, k in enumerate(masks):
            pk, rk = pred[:, k], np.abs(r[:, k])
            ok = pk > 0
            if not ok.any():
                R_new[a] = R[a]
                continue
            q = (1.4826 * float(np.median(rk[ok] / np.sqrt(pk[ok])))) ** 2
            R_new[a] = q * float(pk[ok].sum()) + float(np.sum(rk[~ok] ** 2))
        v_new = scipy.optimize.nnls(C, R_new)[0]
        done = np.allclose(v_new, v, rtol=1e-6, atol=0.0)
        v, R = v_new, R_new
        if done:
            break
    return np.sqrt(v)


def second_order_bias(problem: CalibrationProblem, x, A, B, row_std, h: float = 1e-6) -> np.ndarray:
    r"""The bias of the shared unknowns s to second order in the noise, (ns,) (Box's bias of least squares).

    The linearised estimator of the module docstring is unbiased; the nonlinear one is not.
    Expanding the normal equations J(X)^T r(X) = 0 of the weighted residual r = f(X) - y to
    second order in the noise e (covariance C = diag(row_std^2)) gives, with
    N = J^T J, delta_1 = N^{-1} J^T e the first-order error, P = J N^{-1} J^T and the
    second derivatives H_i = d^2 r_i / dX^2 of each row,

    .. math:: E[\hat X - X] = -N^{-1} \Big(\tfrac12 J^T v + c\Big), \quad
              v_i = \mathrm{tr}(H_i\, \mathrm{cov}\,\delta_1), \quad
              c_j = -\sum_i \sum_k (H_i)_{jk}\, \big[N^{-1} J^T C (I - P)\big]_{ki}

    ([Box71]_; c vanishes when the weights are the inverse noise variances, and is kept
    here because the paper's fit is unweighted). Each row of set k depends only on s and
    p_k, so every H_i lives on those ns + 6 unknowns, and all the terms are arrow-structured:
    with Q_k A_k = A_k - B_k Z_k^T, Z_k = A_k^T B_k (B_k^T B_k)^{-1}, S = sum_k A_k^T Q_k A_k,
    the first-order error is delta_s = S^{-1} sum_k (Q_k A_k)^T e_k and
    delta_{p_k} = (B_k^T B_k)^{-1} B_k^T e_k - Z_k^T delta_s; the covariances of (s, p_k) and
    their cross-covariances with e_k follow per set, O(lam) work. The H_i are taken by
    forward differences of the blocks (:meth:`CalibrationProblem.blocks`) along each shared
    unknown and along each pose coordinate of all poses at once (ns + 6 evaluations).

    The bias grows like the noise variance. It does not vanish as lam grows: every set
    brings its own pose (incidental unknowns), which is why a large noise on the lengths
    leaves p0 biased at any lam (measured in the uncertainty chapter of the book).

    Parameters
    ----------
    problem : CalibrationProblem
    x : (ns + 6 lam,) the solution; A : (lam, m, ns), B : (lam, m, 6) its weighted blocks.
    row_std : broadcastable to (lam, m): standard deviation of the noise of each weighted
        residual row (0 on the exact F3 rows).
    h : the difference step (m and rad).

    Returns
    -------
    (ns,) ndarray, the predicted E[s_hat - s]; the bias of p0 is M times it (M the start-pose
    map of :func:`start_pose_map` / :func:`problem_covariance`).

    .. [Box71] M. J. Box, "Bias in nonlinear estimation", J. R. Stat. Soc. B 33(2), 1971.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    x = np.asarray(x, dtype=float)
    lam, m, ns = A.shape
    L = ns + 6
    J = np.concatenate([A, B], axis=2)  # (lam, m, L)
    sig = np.broadcast_to(np.asarray(row_std, dtype=float), (lam, m)) ** 2
    Vi = np.linalg.inv(np.swapaxes(B, 1, 2) @ B)  # (lam, 6, 6)
    Z = np.swapaxes(A, 1, 2) @ B @ Vi  # (lam, ns, 6)
    R = A - B @ np.swapaxes(Z, 1, 2)  # Q_k A_k
    S = np.einsum("kmi,kmj->ij", A, R)
    Sinv = np.linalg.inv(0.5 * (S + S.T))
    Es = np.einsum("ij,kmj,km->kim", Sinv, R, sig)  # E[delta_s e_k^T], (lam, ns, m)
    Css = Sinv @ np.einsum("kmi,km,kmj->ij", R, sig, R) @ Sinv
    Ep = np.einsum("kab,kmb,km->kam", Vi, B, sig) - np.swapaxes(Z, 1, 2) @ Es  # E[delta_pk e_k^T]
    Csp = Es @ B @ Vi - Css[None] @ Z  # (lam, ns, 6)
    Cpp = Vi @ np.swapaxes(B, 1, 2) @ np.swapaxes(Ep, 1, 2) - np.swapaxes(Z, 1, 2) @ Csp
    C = np.empty((lam, L, L))
    C[:, :ns, :ns] = Css
    C[:, :ns, ns:] = Csp
    C[:, ns:, :ns] = np.swapaxes(Csp, 1, 2)
    C[:, ns:, ns:] = 0.5 * (Cpp + np.swapaxes(Cpp, 1, 2))
    G = np.concatenate([Es, Ep], axis=1) - C @ np.swapaxes(J, 1, 2)  # (lam, L, m)
    v = np.zeros((lam, m))
    c = np.zeros((lam, L))
    for b in range(L):
        e = np.zeros_like(x)
        if b < ns:
            e[b] = h
        else:
            e[b::6] = h  # pose coordinate b - ns of every pose
        Ab, Bb = problem.blocks(x + e)
        dJ = (np.concatenate([Ab, Bb], axis=2) - J) / h  # dJ[k, i, a] = d^2 r_ki / dX_a dX_b
        v += np.einsum("kia,ka->ki", dJ, C[:, :, b])
        c -= np.einsum("kia,ki->ka", dJ, G[:, b, :])
    gs = 0.5 * np.einsum("kmi,km->i", A, v) + c[:, :ns].sum(axis=0)
    gp = 0.5 * np.einsum("kmi,km->ki", B, v) + c[:, ns:]
    return -Sinv @ (gs - np.einsum("kij,kj->i", Z, gp))

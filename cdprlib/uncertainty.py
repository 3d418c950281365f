r"""Uncertainty and identifiability of the self-calibration: weights, predicted covariance, Monte Carlo.

The noise model
---------------
The measured increments of set k = 1..lam are the true ones plus independent zero-mean
errors (:class:`cdprlib.acquisition.MeasurementModel`),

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
:func:`cdprlib.calibration.calibrate` finds p0 from sigma^0, l^0 by minimising |F(p; s)|^2,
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
:func:`schedule` builds acquisition designs beyond the one of Sec. 4 (actuator order,
simultaneous or paired ramps, random set-points), and :func:`ideal_log` follows their
equilibria and records an ideal log with its true X.

Monte Carlo
-----------
:func:`monte_carlo_task` is a task function for :func:`cdprlib.studies.run_study`: one
noisy calibration per seed. The ideal acquisition and the guess of Eq. (29) depend only on
the set-points, so they are computed once per worker process and cached
(:func:`monte_carlo_case`); each task only draws the noise (:func:`noisy_log`, the same
draws as :func:`cdprlib.acquisition.simulate_acquisition` with the same seed) and calls
``calibrate(..., guess=guess)``.

References
----------
.. [IMC19] E. Idà, J.-P. Merlet, M. Carricato, "Automatic self-calibration of suspended
   under-actuated cable-driven parallel robot using incremental measurements",
   CableCon 2019, Mechanisms and Machine Science 74, Springer, 2019. Secs. 3-5.
.. [BW88] D. M. Bates, D. G. Watts, *Nonlinear Regression Analysis and Its Applications*,
   Wiley, 1988 (the linearised covariance of a least-squares estimate).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .acquisition import (
    Acquisition,
    MeasurementModel,
    follow_equilibria,
    simulate_acquisition,
    start_equilibrium,
    tension_schedule,
)
from .calibration import CalibrationProblem, calibrate, initial_guess, pose_block_reference
from .fgs import wrap_angle
from .kinematics import inverse_kinematics
from .logs import MeasurementLog
from .robot import load_robot
from .rotation import rotation_distance

__all__ = [
    "F3_WEIGHT",
    "residual_noise_std",
    "measurement_weights",
    "blocks_from_jacobian",
    "shared_covariance",
    "dense_covariance",
    "start_pose_map",
    "CovariancePrediction",
    "predict_covariance",
    "truth_x",
    "noisy_log",
    "monte_carlo_case",
    "monte_carlo_task",
    "SCHEDULES",
    "schedule",
    "ideal_log",
    "JacobianSpectrum",
    "jacobian_spectrum",
    "design_spectrum_task",
]

#: Default weight of the static rows F3 (Eq. 13), in 1/(N m) for the paper's robot (its F3
#: rows are the three moments): F3 read as known to 1 mN m, while the measured rows are
#: weighted to unit noise. On the Sec. 5.1 case at lam = 60 the predicted covariance of p0
#: is then within 1e-8 (relative) of the constrained limit w3 -> infinity, and the Schur
#: solver converges in a few iterations. Much larger weights buy nothing and hurt the
#: solver: measured there, w3 = 1e6 took about 16 000 residual evaluations and w3 = 1e8 did
#: not converge (the normal equations become too ill-conditioned for its damping).
F3_WEIGHT = 1e3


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

def blocks_from_jacobian(jac, n: int, lam: int) -> tuple[np.ndarray, np.ndarray]:
    """The blocks (A (lam, 6 + n, 2n), B (lam, 6 + n, 6)) of the Jacobian (22).

    ``jac`` : (lam (6 + n), 2n + 6 lam), sparse or dense, e.g. ``CalibrationResult.jac``
    (weighted when the calibration was). Inverse of :meth:`CalibrationProblem.assemble`.
    """
    m = 6 + n
    D = jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac, dtype=float)
    if D.shape != (lam * m, 2 * n + 6 * lam):
        raise ValueError(f"jac must have shape {(lam * m, 2 * n + 6 * lam)}, got {D.shape}")
    D = D.reshape(lam, m, 2 * n + 6 * lam)
    A = D[:, :, : 2 * n].copy()
    k = np.arange(lam)
    B = D[:, :, 2 * n:].reshape(lam, m, lam, 6)[k, :, k, :].copy()
    return A, B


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
        """sqrt(E |e_p|^2) = sqrt(trace of the position block of cov_p0), m."""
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
        s, P = problem.split_x(x)
        out = problem.analytic_blocks(s, P)
        if out is None:
            raise ValueError("the Jacobian is not defined at x")
        A, B = out
    w = np.ones((log.lam, 6 + robot.n)) if problem.w is None else problem.w
    row_std = w * residual_noise_std(model, robot.n)[None, :]
    cov_s, S = shared_covariance(A, B, row_std, exact_limit=exact_limit)
    M = start_pose_map(robot, p0, split=problem.split)
    cov_p0 = M @ cov_s @ M.T
    cov_p0 = 0.5 * (cov_p0 + cov_p0.T)
    return CovariancePrediction(cov_s=cov_s, cov_p0=cov_p0, std_p0=np.sqrt(np.diag(cov_p0)), S=S, M=M,
                                weights=None if weights is None else np.array(weights, dtype=float),
                                row_std=row_std, exact_limit=exact_limit)


# ------------------------------------------------------------------- Monte Carlo

def truth_x(acq: Acquisition) -> np.ndarray:
    """The true unknowns X = [sigma^0; l^0; p_1; ...; p_lam] of an acquisition (Eq. 20)."""
    return np.concatenate([acq.sigma0, acq.l0, acq.poses[1:].ravel()])


def noisy_log(acq: Acquisition, model: MeasurementModel, seed) -> MeasurementLog:
    """The log that ``simulate_acquisition(..., model=model, seed=seed)`` would record.

    ``acq`` is the *ideal* acquisition of the same set-points. Quantization and Gaussian
    noise are drawn exactly as :func:`cdprlib.acquisition.simulate_acquisition` draws them
    (same seed, same streams), without following the equilibria again. A tension error
    changes the true poses, so it needs the full simulation: ValueError.
    """
    if model.tension_std > 0:
        raise ValueError("a tension set-point error moves the poses: use simulate_acquisition")
    if not acq.model.ideal:
        raise ValueError("noisy_log needs the ideal acquisition of the set-points")
    n = acq.n
    _, rng_q, rng_l, rng_s = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4))
    if model.quantize:
        dl, dsigma = [], []
        for x, q, out in ((acq.l, model.length_resolution, dl), (acq.sigma, model.swivel_resolution, dsigma)):
            phase = rng_q.uniform(0.0, q, size=n)
            counts = np.floor((x - x[0] + phase) / q)
            out.append((counts - counts[0]) * q)
        dl, dsigma = dl[0], dsigma[0]
    else:
        dl, dsigma = acq.l - acq.l[0], acq.sigma - acq.sigma[0]
    lam = acq.lam
    if model.dl_std > 0:
        dl = dl + np.vstack([np.zeros((1, n)), rng_l.normal(0.0, model.dl_std, size=(lam, n))])
    if model.dsigma_std > 0:
        dsigma = dsigma + np.vstack([np.zeros((1, n)), rng_s.normal(0.0, model.dsigma_std, size=(lam, n))])
    dl = np.array(dl)
    dsigma = np.array(dsigma)
    dl[0] = 0.0
    dsigma[0] = 0.0
    return MeasurementLog(T=acq.T, dl=dl, dsigma=dsigma)


@functools.lru_cache(maxsize=16)
def monte_carlo_case(robot_file: str, T0: tuple, Tm: tuple, lam: int, guess_T0: tuple | None):
    """(robot, ideal Acquisition, CalibrationGuess) for one case, cached per process.

    The guess of Eq. (29) depends only on the set-points (and ``guess_T0``), not on the
    measured increments, so every noisy calibration of the case reuses it.
    """
    robot = load_robot(robot_file)
    acq = simulate_acquisition(robot, np.array(T0), np.array(Tm), int(lam))
    guess = initial_guess(robot, acq.to_log(), guess_T0=None if guess_T0 is None else np.array(guess_T0))
    return robot, acq, guess


def monte_carlo_task(params: Mapping, seed: int) -> dict:
    """One noisy calibration (a task function for :func:`cdprlib.studies.run_study`).

    params : ``robot`` (file path), ``T0``, ``Tm`` (N), ``lam``, ``guess_T0`` (N or None),
    ``dl_std`` (m), ``dsigma_std`` (rad), optional ``quantize``/``drum_radius``,
    ``weighting`` ("measurement": :func:`measurement_weights`, or "none": unweighted as in
    the paper), ``f3_weight`` (default :data:`F3_WEIGHT`), ``tol`` (ftol = xtol = gtol of
    the solver, default 1e-10).

    Returns {"success", "e_p0" (6: p0,opt - p0), "e_sigma0", "e_l0" (n), "e_p" (|position
    error|, m), "e_rot" (rotation angle between the two orientations, rad), "nfev", "cost",
    "status"}. Errors are NaN when the calibration failed.
    """
    robot, acq, guess = monte_carlo_case(
        str(params["robot"]), tuple(map(float, params["T0"])), tuple(map(float, params["Tm"])), int(params["lam"]),
        None if params.get("guess_T0") is None else tuple(map(float, params["guess_T0"])))
    model = MeasurementModel(dl_std=float(params["dl_std"]), dsigma_std=float(params["dsigma_std"]),
                             quantize=bool(params.get("quantize", False)), drum_radius=params.get("drum_radius"))
    log = noisy_log(acq, model, seed)
    weighting = params.get("weighting", "measurement")
    if weighting == "measurement":
        w = measurement_weights(model, robot.n, float(params.get("f3_weight", F3_WEIGHT)))
    elif weighting == "none":
        w = None
    else:
        raise ValueError(f"weighting must be 'measurement' or 'none', got {weighting!r}")
    tol = float(params.get("tol", 1e-10))
    res = calibrate(robot, log, guess=guess, weights=w, ftol=tol, xtol=tol, gtol=tol)
    nan = [math.nan] * 6
    ok = bool(res.success)
    e = (res.p0 - acq.p0) if ok else np.array(nan)
    return {
        "success": ok,
        "e_p0": e.tolist(),
        "e_sigma0": (wrap_angle(res.sigma0 - acq.sigma0) if ok else np.full(robot.n, math.nan)).tolist(),
        "e_l0": (res.l0 - acq.l0 if ok else np.full(robot.n, math.nan)).tolist(),
        "e_p": float(np.linalg.norm(e[:3])) if ok else math.nan,
        "e_rot": float(rotation_distance(res.p0[3:], acq.p0[3:])) if ok else math.nan,
        "nfev": int(res.nfev), "cost": float(res.cost), "status": int(res.status),
    }


# ------------------------------------------------------------------ acquisition designs

#: The designs :func:`schedule` builds.
SCHEDULES = ("one-at-a-time", "simultaneous", "pairs", "up-only", "random")


def schedule(kind: str, T0, Tm, lam: int, *, order=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Tension set-points of an acquisition design: (T_path (K + 1, n), recorded (K + 1,) bool).

    Row 0 is T0 (the start, not recorded); exactly ``lam`` rows are recorded. Rows that
    are not recorded are passed through (the platform moves there, nothing is measured).

    kind
        * ``"one-at-a-time"``: Sec. 4 (:func:`cdprlib.acquisition.tension_schedule`), with the
          actuators in ``order`` (a permutation of 0..n-1, default 0, 1, ..., n-1);
        * ``"simultaneous"``: all set-points ramp together from T0 to Tm and back, lam/2
          steps each way (lam even);
        * ``"pairs"``: like Sec. 4, but each ramp raises two actuators together, the n
          pairs (j, j + 1 mod n) in turn (lam a multiple of 2n);
        * ``"up-only"``: each actuator in turn climbs in lam/n steps of half the Sec. 4
          increment to Tm, recorded, and returns to T0 unrecorded;
        * ``"random"``: lam set-points drawn uniformly in the box [T0, Tm] (seeded),
          visited in that order.
    """
    T0 = np.asarray(T0, dtype=float)
    Tm = np.asarray(Tm, dtype=float)
    n = T0.size
    if kind == "one-at-a-time":
        base = tension_schedule(T0, Tm, lam)
        order = list(range(n)) if order is None else [int(j) for j in order]
        if sorted(order) != list(range(n)):
            raise ValueError(f"order must be a permutation of 0..{n - 1}, got {order}")
        per = lam // n
        rows = [0] + [1 + j * per + i for j in order for i in range(per)]
        T = base[rows]
        return T, np.r_[False, np.ones(lam, bool)]
    if kind == "simultaneous":
        if lam % 2:
            raise ValueError("the simultaneous ramp needs an even lam")
        m = lam // 2
        i = np.arange(1, lam + 1)
        level = np.where(i <= m, i, lam - i) / m
        T = np.vstack([T0, T0 + level[:, None] * (Tm - T0)])
        return T, np.r_[False, np.ones(lam, bool)]
    if kind == "pairs":
        if lam % (2 * n):
            raise ValueError(f"the paired ramps need lam a multiple of 2n = {2 * n}")
        m = lam // (2 * n)
        i = np.arange(1, 2 * m + 1)
        level = np.where(i <= m, i, 2 * m - i) / m
        rows = [T0]
        for j in range(n):
            mask = np.zeros(n)
            mask[[j, (j + 1) % n]] = 1.0
            rows.append(T0 + level[:, None] * (mask * (Tm - T0))[None, :])
        return np.vstack(rows), np.r_[False, np.ones(lam, bool)]
    if kind == "up-only":
        if lam % n:
            raise ValueError(f"up-only needs lam a multiple of n = {n}")
        m = lam // n
        rows, rec = [T0], [False]
        for j in range(n):
            for i in range(1, m + 1):
                t = T0.copy()
                t[j] += i / m * (Tm[j] - T0[j])
                rows.append(t)
                rec.append(True)
            for i in range(m - 1, -1, -1):  # back down, unrecorded
                t = T0.copy()
                t[j] += i / m * (Tm[j] - T0[j])
                rows.append(t)
                rec.append(False)
        return np.vstack(rows), np.array(rec)
    if kind == "random":
        rng = np.random.default_rng(seed)
        T = np.vstack([T0, T0 + rng.uniform(size=(lam, n)) * (Tm - T0)])
        return T, np.r_[False, np.ones(lam, bool)]
    raise ValueError(f"kind must be one of {', '.join(SCHEDULES)}, got {kind!r}")


def ideal_log(robot, T_path, recorded, *, start_pose=None, starts: int = 400, seed: int = 0):
    """Follow the equilibria of a design and record an ideal log: (log, x_true, p0).

    T_path (K + 1, n), recorded (K + 1,) from :func:`schedule`. The start is the unique
    stable equilibrium for T_path[0] (or the one reached from ``start_pose``); every row is
    reached by continuation (:func:`cdprlib.acquisition.follow_equilibria`), recorded or
    not. The log holds the recorded rows (with row 0 = the start), exact increments.
    """
    T_path = np.asarray(T_path, dtype=float)
    recorded = np.asarray(recorded, dtype=bool)
    p_start = start_equilibrium(robot, T_path[0], start_pose=start_pose, starts=starts, seed=seed)
    poses, _ = follow_equilibria(robot, T_path, p_start)
    kin = inverse_kinematics(robot, poses)
    sigma = np.unwrap(kin.sigma, axis=0)
    sigma = sigma - (sigma[0] - kin.sigma[0])
    keep = np.r_[0, 1 + np.flatnonzero(recorded[1:])]  # the start, then the recorded rows
    log = MeasurementLog(T=T_path[keep], dl=kin.l[keep] - kin.l[0], dsigma=sigma[keep] - sigma[0])
    x = np.concatenate([kin.sigma[0], kin.l[0], poses[keep[1:]].ravel()])
    return log, x, poses[0]


# ------------------------------------------------------------------ identifiability

@dataclass(frozen=True)
class JacobianSpectrum:
    """Singular values of the Jacobian (22) and its weakest direction.

    singular_values : (2n + 6 lam,) descending. condition : largest / smallest.
    weakest : (2n + 6 lam,) unit right singular vector of the smallest singular value.
    weakest_parts : fractions of |weakest|^2 in sigma^0, l^0, the pose positions and the
        pose angles (they sum to 1), and ``"pose_k"``: the set k (1-based) whose pose holds
        the largest share, with that share as ``"pose_k_share"``.
    S_eigenvalues : (2n,) ascending eigenvalues of the reduced information S on s.
    S_weakest : (2n,) unit eigenvector of the smallest one, [sigma^0; l^0] components.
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
    n = ns // 2
    P = v[ns:].reshape(lam, 6)
    parts = {"sigma0": float(v[:n] @ v[:n]), "l0": float(v[n:ns] @ v[n:ns]),
             "positions": float(np.sum(P[:, :3] ** 2)), "angles": float(np.sum(P[:, 3:] ** 2))}
    share = np.sum(P ** 2, axis=1)
    parts["pose_k"] = int(np.argmax(share)) + 1
    parts["pose_k_share"] = float(share.max())
    QA = _project_out(B, A)
    S = np.einsum("kmi,kmj->ij", A, QA)
    ev, evec = np.linalg.eigh(0.5 * (S + S.T))
    return JacobianSpectrum(singular_values=sv, condition=float(sv[0] / sv[-1]), weakest=v, weakest_parts=parts,
                            S_eigenvalues=ev, S_weakest=evec[:, 0])


def design_spectrum_task(params: Mapping, seed: int) -> dict:
    """One acquisition design (a task function for :func:`cdprlib.studies.run_study`).

    params : ``robot`` (file), ``T0`` (n,) N, ``Tm`` (a scalar: the same for every cable,
    N), ``lam``, ``kind`` / ``order`` / ``design_seed`` (:func:`schedule`), ``dl_std`` (m),
    ``dsigma_std`` (rad) of the noise model, optional ``check_final_jacobian`` with
    ``guess_T0`` (Sec. 4 design only). ``seed`` is not used (the design is deterministic).

    Follows the design's equilibria (:func:`ideal_log`) and, for the unweighted Jacobian
    (22) and the one weighted by :func:`measurement_weights`, both at X* (the solution of
    ideal data), returns the spectrum (:func:`jacobian_spectrum`), the predicted
    covariance of p0 (:func:`predict_covariance`) and the principal axis of its position
    block. A design whose equilibria cannot be followed gives ``{"feasible": False,
    "error": ...}``. With ``check_final_jacobian``, also calibrates the ideal log from the
    guess of ``guess_T0`` and returns the largest difference between the solver's final
    Jacobian and the one at X*, relative to the largest entry.
    """
    from .acquisition import AcquisitionError

    robot = load_robot(params["robot"])
    T0 = np.array(params["T0"], dtype=float)
    Tm = np.full(robot.n, float(params["Tm"]))
    lam = int(params["lam"])
    try:
        log, x, p0 = ideal_log(robot, *schedule(params["kind"], T0, Tm, lam, order=params.get("order"),
                                                seed=int(params.get("design_seed", 0))))
    except (AcquisitionError, ValueError) as exc:
        return {"feasible": False, "error": str(exc).splitlines()[0][:300]}
    model = MeasurementModel(dl_std=float(params["dl_std"]), dsigma_std=float(params["dsigma_std"]))
    w = measurement_weights(model, robot.n)
    P = x[2 * robot.n:].reshape(lam, 6)
    out = {"feasible": True, "error": "", "travel_m": float(np.ptp(P[:, :3], axis=0).max()),
           "travel_rad": float(np.ptp(P[:, 3:], axis=0).max())}
    for name, weights in (("unweighted", None), ("weighted", w)):
        prob = CalibrationProblem(robot, log, weights=weights)
        A, B = prob.analytic_blocks(*prob.split_x(x))
        sp = jacobian_spectrum(A, B)
        pr = predict_covariance(robot, log, x, p0, model, weights)
        ev, evec = np.linalg.eigh(pr.cov_p0[:3, :3])
        out[name] = {
            "singular_values": sp.singular_values.tolist(), "condition": sp.condition,
            "weakest_parts": sp.weakest_parts, "S_eigenvalues": sp.S_eigenvalues.tolist(),
            "S_condition": float(sp.S_eigenvalues[-1] / sp.S_eigenvalues[0]),
            "S_weakest": sp.S_weakest.tolist(), "S_weakest_p0": (pr.M @ sp.S_weakest).tolist(),
            "std_p0": pr.std_p0.tolist(), "rms_position_m": pr.rms_position_error,
            "rms_angle_rad": pr.rms_angle_error,
            "position_axis": evec[:, -1].tolist(), "position_axis_std_m": float(np.sqrt(ev[-1])),
        }
    if params.get("check_final_jacobian"):
        guess = initial_guess(robot, log, guess_T0=np.array(params["guess_T0"], dtype=float))
        res = calibrate(robot, log, guess=guess, weights=w)
        prob = CalibrationProblem(robot, log, weights=w)
        J_true = prob.assemble(*prob.analytic_blocks(*prob.split_x(x))).toarray()
        out["final_jacobian_rel_diff"] = float(np.abs(res.jac.toarray() - J_true).max() / np.abs(J_true).max())
        out["final_jacobian_success"] = bool(res.success)
    return out

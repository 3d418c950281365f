r"""What one more measurement set would tell: the information of each candidate set, and the predicted p0 covariance.

The calibration's covariance (:mod:`cdprlib.calibration.evidence.covariance`) is a sum over
the measurement sets once each set's pose is eliminated: with A_k, B_k the weighted
Jacobian blocks of set k (Eq. 22) at the truth, Q_k the projector off the columns of B_k and
C_k the (weighted) noise covariance of its rows,

.. math:: S = \sum_k A_k^T Q_k A_k, \qquad \Omega = \sum_k A_k^T Q_k C_k Q_k A_k, \qquad
          \mathrm{cov}(s) = S^{-1}\, \Omega\, S^{-1}, \qquad
          \mathrm{cov}(p_0) = M\, \mathrm{cov}(s)\, M^T + G C_0 G^T,

with M, G the start-pose map of Eq. (15) (:func:`~cdprlib.calibration.evidence.covariance.start_map`),
which depends on the start set alone. So each candidate set-point's terms S_k, Omega_k
(:func:`set_information`) are computed once, at its own equilibrium, and the covariance of
any selection of them is a sum and a small inverse (:func:`selection_covariance`): the
planner evaluates every candidate against the sets already chosen at the cost of one
(ns, ns) solve each. A prior on the estimated groups adds its information to S and Omega
(as in :func:`~cdprlib.calibration.evidence.covariance.shared_covariance`, whose S and middle
term are these sums).

:class:`DesignModel` ties this to a robot: the rows, weights and prior that
``calibrate(robot, log, noise=model, sensors=..., estimate=...)`` uses
(:func:`cdprlib.calibration.calibrate.calibration_problem`), evaluated at the true
parameters and the candidates' equilibria.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..acquisition import Acquisition, sensor_log, unwrapped_sigma
from ..calibration.calibrate import calibration_problem
from ..calibration.evidence.admissibility import tension_jacobians
from ..calibration.evidence.bias import second_order_bias
from ..calibration.evidence.covariance import problem_covariance, project_out
from ..kinematics import inverse_kinematics
from ..noise import MeasurementModel, row_std

__all__ = ["set_information", "selection_covariance", "DesignModel", "design_model", "ideal_acquisition",
           "tension_determinacy", "pose_determinacy", "determined", "PLAN_SENSORS"]

#: The sensors a plan can use: those a simulated log records from the set-points and poses
#: (:data:`cdprlib.acquisition.LOG_SENSORS`).
PLAN_SENSORS = ("swivel", "length", "accelerometer", "tension")


def set_information(A, B, row_sd) -> tuple[np.ndarray, np.ndarray]:
    """Each set's share of the reduced information and of the sandwich's middle: (S_k, Omega_k), (K, ns, ns).

    A : (K, m, ns), B : (K, m, 6) the weighted blocks of Eq. (22) of K sets; row_sd :
    broadcastable to (K, m), the noise std of each weighted row (0 on the F3 rows). S_k =
    A_k^T Q_k A_k and Omega_k = (Q_k A_k)^T diag(row_sd_k^2) (Q_k A_k) (module docstring).
    """
    A = np.asarray(A, float)
    QA = project_out(np.asarray(B, float), A)
    sd = np.broadcast_to(np.asarray(row_sd, float), A.shape[:2])
    S = np.einsum("kmi,kmj->kij", A, QA)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    Om = np.einsum("kmi,km,kmj->kij", QA, sd ** 2, QA)
    return S, Om


def selection_covariance(S, Om, M, cov_start, prior_information=None, ridge: float = 0.0) -> np.ndarray:
    """cov(p0) (..., 6, 6) of summed information S, Omega (..., ns, ns) (module docstring).

    M (6, ns) the start map, cov_start (6, 6) the start readings' part G C0 G^T;
    prior_information (ns,) or None; ridge: added to S's diagonal (a regularisation of the
    first picks, when the sets chosen so far do not determine s; 0 for the final answer).
    LinAlgError where S is singular.
    """
    S = np.array(S, float)
    Om = np.array(Om, float)
    ns = S.shape[-1]
    if prior_information is not None:
        L = np.diag(np.asarray(prior_information, float))
        S, Om = S + L, Om + L
    if ridge:
        S = S + ridge * np.eye(ns)
    Sinv = np.linalg.inv(S)
    cov_s = Sinv @ Om @ Sinv
    cov = M @ cov_s @ M.T + cov_start
    return 0.5 * (cov + np.swapaxes(cov, -1, -2))


@dataclass(frozen=True)
class DesignModel:
    """The information of the start and of candidate sets for one robot, noise, sensors and groups.

    Attributes
    ----------
    S, Om : (C, ns, ns) the candidates' terms (:func:`set_information`).
    M : (6, ns) the start map; cov_start : (6, 6) the start readings' share of cov(p0).
    prior_information : (ns,) or None, the prior of the estimated groups (their default
        prior, as :func:`cdprlib.calibration.calibrate` applies it).
    scale : a typical diagonal value of S (for the first picks' ridge).
    problem, x, A, B : the calibration problem of the log of all the candidates (row 0 the
        start), the truth X there and its weighted blocks (lam = C).
    whole : the :class:`~cdprlib.calibration.evidence.covariance.CovariancePrediction` of all
        the candidates together, by the calibration's own covariance path.
    row_sd : (m,) the noise std of each (unweighted) row of a set.
    """

    S: np.ndarray
    Om: np.ndarray
    M: np.ndarray
    cov_start: np.ndarray
    prior_information: np.ndarray | None
    scale: float
    problem: object
    x: np.ndarray
    A: np.ndarray
    B: np.ndarray
    whole: object
    row_sd: np.ndarray

    def bias(self) -> np.ndarray:
        """(6,) the predicted second-order bias of p0 of all the candidates together
        (:func:`cdprlib.calibration.evidence.bias.second_order_bias`, through M)."""
        return self.M @ second_order_bias(self.problem, self.x, self.A, self.B, self.whole.row_std)

    def covariance(self, chosen, ridge: float = 0.0) -> np.ndarray:
        """cov(p0) (6, 6) of the candidates ``chosen`` (indices, repeats counted)."""
        idx = np.asarray(chosen, int)
        return selection_covariance(self.S[idx].sum(0), self.Om[idx].sum(0), self.M, self.cov_start,
                                    self.prior_information, ridge)


def ideal_acquisition(robot, T, poses) -> Acquisition:
    """The noiseless acquisition of set-points T (K + 1, n), N, at equilibria poses (K + 1, 6)
    (row 0: the start): true lengths and unwrapped swivel angles, exact increments."""
    kin = inverse_kinematics(robot, np.asarray(poses, float))
    sigma = unwrapped_sigma(kin.sigma)
    T = np.asarray(T, float)
    return Acquisition(T=T, T_actual=T, poses=np.asarray(poses, float), sigma=sigma, l=kin.l,
                       dl=kin.l - kin.l[0], dsigma=sigma - sigma[0], margin=np.zeros(T.shape[0]))


def design_model(robot, T0, p0, pool, pool_poses, model: MeasurementModel, sensors=("swivel", "length"),
                 estimate=(), prior=None) -> DesignModel:
    """The information of each candidate set at its equilibrium (:class:`DesignModel`).

    T0 (n,), p0 (6,) the start; pool (C, n) the candidate set-points, N, and pool_poses
    (C, 6) their equilibria (:func:`cdprlib.planning.setpoints.candidate_equilibria`);
    model: the declared noise (it weights the rows, as ``calibrate(noise=model)`` does);
    sensors (among :data:`PLAN_SENSORS`), estimate (parameter groups, at their nominal
    values) and prior (``calibrate(prior=)``) as for the calibration. For a plan's own
    set-points (in order), ``whole`` and :meth:`DesignModel.bias` are its prediction.
    """
    bad = [x for x in sensors if x not in PLAN_SENSORS]
    if bad:
        raise ValueError(f"a plan can use the sensors {', '.join(PLAN_SENSORS)}, not {bad[0]!r}")
    acq = ideal_acquisition(robot, np.vstack([T0, pool]), np.vstack([p0, pool_poses]))
    log = sensor_log(acq, robot, sensors=sensors, acc_std=0.0, seed=None)
    problem = calibration_problem(robot, log, noise=model, sensors=sensors, estimate=estimate, prior=prior)
    s = problem.layout.pack_shared(acq.sigma0, acq.l0)
    x = problem.join_x(s, acq.poses[1:])
    A, B = problem.blocks(x)
    sd = row_std(problem.row_slices, problem.m, model, fill=True)
    w = np.ones((problem.lam, problem.m)) if problem.w is None else problem.w
    S, Om = set_information(A, B, w * sd[None, :])
    # the start map and the start readings' share, from the one covariance path (all the candidates)
    whole = problem_covariance(problem, A, B, s, p0, sd)
    info = None if problem.prior is None else np.asarray(problem.prior.information, float)
    scale = float(np.median(np.einsum("kii->k", S))) / max(problem.ns, 1)
    return DesignModel(S=S, Om=Om, M=whole.M, cov_start=whole.cov_start, prior_information=info, scale=scale,
                       problem=problem, x=x, A=A, B=B, whole=whole, row_sd=sd)


def tension_determinacy(dm: DesignModel) -> np.ndarray:
    r"""(C,) how well each candidate's own readings determine its tensions: min_i T_i / std(T_i).

    T_i is cable i's tension of Eq. (12) at the candidate's equilibrium (its set-point) and
    std(T_i) the standard deviation its pose's own uncertainty gives it, with the shared
    unknowns known: delta p_k = B_k^+ e_k, delta T_k = D_k delta p_k (D_k = dT/dp_k,
    :func:`cdprlib.calibration.evidence.admissibility.tension_jacobians`), so that
    var(T_k) = diag(D_k B_k^+ C_k B_k^{+T} D_k^T), C_k the weighted rows' noise covariance
    (the first term of :func:`cdprlib.calibration.evidence.admissibility.tension_std`: the
    calibration's std is at least this). Below 1 the statics barely fixes the tensions there
    (J_a of Eq. 12 near singular): the pose a tiny reading error allows makes a cable push,
    and the equilibrium rows F3 (Eq. 13) are strongly curved; the planner refuses such
    candidates (``SafetyLimits.min_tension_z`` of :class:`cdprlib.planning.setpoints.SafetyLimits`).
    Infinite where no tension varies with the readings; NaN where Eq. (12) is not defined.
    """
    problem = dm.problem
    s, P = problem.split_x(dm.x)
    st = problem.evaluate(P, s)
    if st is None:
        return np.full(P.shape[0], np.nan)
    D, _ = tension_jacobians(problem, P, s)  # (C, n, 6)
    w = np.ones((problem.lam, problem.m)) if problem.w is None else problem.w
    U = D @ np.linalg.pinv(dm.B)  # (C, n, m)
    sd = np.sqrt(np.einsum("knm,km,knm->kn", U, (w * dm.row_sd[None, :]) ** 2, U))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, np.asarray(st.T, float) / sd, np.inf)
    return z.min(-1)


def pose_determinacy(dm: DesignModel) -> np.ndarray:
    """(C,) how well each candidate's own readings and equilibrium rows fix its pose: the smallest
    singular value of its weighted pose block B_k (Eq. 22) with unit-norm columns, relative
    to the largest (the scaling of :func:`cdprlib.calibration.evidence.identifiability.identifiability`,
    for one set). Near 0 some motion of the platform there changes neither a reading nor the
    equilibrium: the calibration is then not identifiable, or does not converge, at the
    noisy poses. The planner uses candidates at ``SafetyLimits.min_pose_determinacy`` or above
    (:data:`cdprlib.planning.setpoints.MIN_POSE_DETERMINACY` by default).
    """
    B = np.asarray(dm.B, float)
    norms = np.linalg.norm(B, axis=1, keepdims=True)
    Bs = np.divide(B, norms, out=np.zeros_like(B), where=norms > 0)
    sv = np.linalg.svd(Bs, compute_uv=False)
    return np.divide(sv[:, -1], sv[:, 0], out=np.zeros(B.shape[0]), where=sv[:, 0] > 0)


def determined(dm: DesignModel, min_tension_z: float, min_pose_determinacy: float) -> tuple[np.ndarray, np.ndarray]:
    """(usable (C,) bool, tension_z (C,)): the candidates whose own readings determine their pose
    (:func:`pose_determinacy` at least ``min_pose_determinacy``) and their tensions
    (:func:`tension_determinacy` at least ``min_tension_z``), and the tension determinacy."""
    z = tension_determinacy(dm)
    return (z >= min_tension_z) & (pose_determinacy(dm) >= min_pose_determinacy), z

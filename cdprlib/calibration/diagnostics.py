r"""The evidence that comes with a calibration answer: identifiability, residuals, uncertainty, admissibility.

A least-squares solver that stops on a tolerance has found a stationary point, not
necessarily an answer. :func:`diagnose` looks at the solution of Eq. (21) and says

* whether it is *identifiable*: the column-scaled Jacobian (22) at the solution
  (:func:`cdprlib.uncertainty.identifiability`, the scaling of the solvers' damping) has a
  smallest singular value relative to the largest above :data:`IDENTIFIABILITY_TOL`; below
  it some combination of the unknowns (named: its shares in sigma^0, l^0, the pose
  positions and angles) is not determined by the log, e.g. when every increment is zero;
* how large the residuals are: the RMS of each kind (swivel angles in rad, lengths in m,
  the equilibrium rows F3 in N or N m), and the residuals standardized by the declared
  noise (:data:`DEFAULT_NOISE` when none is declared), with the rows (sets k) whose
  largest standardized residual exceeds :data:`OUTLIER_THRESHOLD`;
* whether they are *consistent* with that noise: a chi-square test of the standardized
  measured rows with n (lam - 2) degrees of freedom (the 2n lam measured rows less the
  2n + n lam unknowns the exact F3 rows leave free), consistent when its p-value is at
  least :data:`CONSISTENCY_LEVEL`. Reported, not turned into a failure: a real robot has
  model error, and the user must see it;
* how uncertain the answer is: the linearised covariance of sigma^0, l^0 and p0
  (:func:`cdprlib.uncertainty.predict_covariance`, the one covariance path of cdprlib)
  under the declared noise or, when none is declared, under the noise the residuals show
  (:func:`cdprlib.uncertainty.noise_from_residuals`: the noise of each kind whose
  linearised effect on the residuals matches each kind's robust scale, 1.4826 times the
  median absolute residual; the fit absorbs part of the noise and moves part of it from
  one kind of row to the other). Residuals of a real robot are
  systematic, and a covariance scaled from them can be far too small, so it is compared
  with the jackknife (each set left out in turn, :func:`cdprlib.uncertainty.jackknife`);
  when the jackknife spread of the position is larger, it is the one reported;
* whether the answer is *admissible*: the cable tensions that Eq. (12) implies at p0 and
  at every solved pose (N, for the robot file's mass) are positive. A cable that would
  have to push is not physical, however small the cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from ..acquisition import MeasurementModel
from .model import CalibrationProblem
from .sparse import blocks_from_jacobian

__all__ = [
    "DEFAULT_NOISE",
    "IDENTIFIABILITY_TOL",
    "OUTLIER_THRESHOLD",
    "CONSISTENCY_LEVEL",
    "Diagnostics",
    "diagnose",
]

#: The noise the residuals are standardized by when none is declared: 0.1 mm on each cable
#: length increment and 1 mrad on each swivel increment, a practical resolution of a winch
#: (drum winding included) and of a swivel encoder on its pulley. An assumption, stated:
#: declare the robot's own noise (``noise=``, ``--sigma-length`` / ``--sigma-swivel``).
DEFAULT_NOISE = MeasurementModel(dl_std=1e-4, dsigma_std=1e-3)

#: Smallest singular value of the column-scaled Jacobian (22), relative to the largest,
#: below which the problem is not identifiable (a condition number above 1e6). The paper's
#: case at lam = 60 has 2e-3 (condition number 510). The estimate goes through J^T J
#: (:func:`cdprlib.uncertainty.identifiability`), which resolves singular values down to
#: about sqrt(eps) = 1.5e-8 of the largest: a log with no increments, whose n directions
#: are undetermined, shows up near 1e-8, so the threshold sits two decades above that.
IDENTIFIABILITY_TOL = 1e-6

#: A set (row k of the log) is an outlier when one of its measured residuals exceeds this
#: many standard deviations of the declared noise.
OUTLIER_THRESHOLD = 4.0

#: The residuals are consistent with the declared noise when the chi-square test's p-value
#: is at least this.
CONSISTENCY_LEVEL = 1e-3


@dataclass(frozen=True)
class Diagnostics:
    """What :func:`diagnose` found (see the module docstring). SI units, rad.

    Attributes
    ----------
    identifiable : bool
    condition_number : float
        Of the column-scaled Jacobian (22) at the solution.
    weakest_parts : dict
        Shares of the weakest direction (:class:`cdprlib.uncertainty.Identifiability`).
    residual_rms : dict
        ``{"swivel_rad", "length_m", "equilibrium"}``: RMS of each kind of residual row,
        unweighted (the equilibrium rows in N or N m).
    standardized : (lam, 6 + n) ndarray
        Residuals over the declared noise's standard deviation; NaN on the F3 rows.
    rows : list of dict
        One per set k = 1..lam: ``{"k", "max_standardized", "measurement"}`` (the measured
        row with the largest ``|standardized|``, e.g. ``"dl_2"``).
    outliers : list of int
        The sets k whose ``max_standardized`` exceeds ``outlier_threshold``.
    outlier_threshold : float
    noise : MeasurementModel
        The noise used to standardize (declared, or :data:`DEFAULT_NOISE`).
    noise_declared : bool
    chi2, dof, p_value : float, int, float
        The chi-square test of the standardized measured rows.
    consistent : bool
    p0_std : (6,) ndarray
    l0_std, sigma0_std : (n,) ndarray
    uncertainty_source : str
        ``"declared noise"``, ``"residuals"``, ``"jackknife"`` or, with NaN standard
        deviations, ``"not identifiable"``.
    p0_std_covariance, p0_std_jackknife : (6,) ndarray
        Both estimates, whichever is reported.
    admissible : bool
    min_tension : float
        The smallest cable tension of Eq. (12) at p0 and the solved poses, N.
    min_tension_at : tuple
        ``(k, cable)``, 1-based cable, k = 0 for p0.
    notes : list of str
        One sentence per finding that the result's message should carry.
    """

    identifiable: bool
    condition_number: float
    weakest_parts: dict
    residual_rms: dict
    standardized: np.ndarray
    rows: list
    outliers: list
    outlier_threshold: float
    noise: MeasurementModel
    noise_declared: bool
    chi2: float
    dof: int
    p_value: float
    consistent: bool
    p0_std: np.ndarray
    l0_std: np.ndarray
    sigma0_std: np.ndarray
    uncertainty_source: str
    p0_std_covariance: np.ndarray
    p0_std_jackknife: np.ndarray
    admissible: bool
    min_tension: float
    min_tension_at: tuple
    notes: list = field(default_factory=list)


def _weakest_sentence(problem: CalibrationProblem, parts: dict) -> str:
    if not (np.abs(problem.dl).max(initial=0.0) > 0 or np.abs(problem.dsigma).max(initial=0.0) > 0):
        return "the start pose is not determined: all increments are zero"
    shares = [("sigma0", parts["sigma0"]), ("l0", parts["l0"]), ("pose positions", parts["positions"]),
              ("pose angles", parts["angles"])]
    text = ", ".join(f"{name} {100 * v:.0f} %" for name, v in shares if v >= 0.05)
    return (f"the weakest direction of the unknowns is not determined by the log ({text}; most of it in "
            f"the pose of set k = {parts['pose_k']})")


def _std_from(cov_s, cov_p0, n):
    d = np.sqrt(np.clip(np.diag(cov_s), 0.0, None))
    return np.sqrt(np.clip(np.diag(cov_p0), 0.0, None)), d[n:], d[:n]


def diagnose(problem: CalibrationProblem, x, jac, p0, noise: MeasurementModel | None = None,
             blocks=None) -> Diagnostics:
    """The evidence for the solution ``x`` (2n + 6 lam,) of ``problem``, with its Jacobian
    ``jac`` (22) (weighted as the problem) and its start pose ``p0`` (6,).

    noise : the declared measurement noise, or None (then :data:`DEFAULT_NOISE` standardizes
        the residuals and the uncertainty comes from the residuals).
    blocks : optional (A, B), the blocks ``jac`` was assembled from (the Schur solver keeps
        them: ``SolverRecord.blocks``); without them they are taken out of ``jac``.
    """
    from ..uncertainty import (covariance_from_blocks, identifiability, jackknife, noise_from_residuals,
                               start_pose_map)

    robot, n, lam = problem.robot, problem.n, problem.lam
    declared = noise is not None
    noise = noise if declared else DEFAULT_NOISE
    s, P = problem.split_x(x)
    notes: list[str] = []

    # identifiability
    A, B = blocks if blocks is not None else blocks_from_jacobian(jac, n, lam)
    ident = identifiability(A, B)
    identifiable = bool(ident.smallest >= IDENTIFIABILITY_TOL)
    if not identifiable:
        notes.append(f"not identifiable (smallest scaled singular value {ident.smallest:.1e} relative to the "
                     f"largest, below {IDENTIFIABILITY_TOL:g}): {_weakest_sentence(problem, ident.weakest_parts)}")

    # residuals, unweighted, and standardized by the noise
    st = problem.evaluate(P)
    r = problem.residual_at(s, st, weighted=False)
    rms = {"swivel_rad": float(np.sqrt(np.mean(r[:, :n] ** 2))),
           "length_m": float(np.sqrt(np.mean(r[:, n:2 * n] ** 2))),
           "equilibrium": float(np.sqrt(np.mean(r[:, 2 * n:] ** 2))) if 6 - n > 0 else 0.0}
    sd = np.concatenate([np.full(n, noise.dsigma_std), np.full(n, noise.dl_std)])
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, r[:, :2 * n] / sd, np.where(r[:, :2 * n] == 0, 0.0, np.inf))
    standardized = np.full_like(r, np.nan)
    standardized[:, :2 * n] = z
    names = [f"dsigma_{i + 1}" for i in range(n)] + [f"dl_{i + 1}" for i in range(n)]
    worst = np.argmax(np.abs(z), axis=1)
    zmax = np.abs(z)[np.arange(lam), worst]
    rows = [{"k": k + 1, "max_standardized": float(zmax[k]), "measurement": names[worst[k]]} for k in range(lam)]
    outliers = [k + 1 for k in range(lam) if zmax[k] > OUTLIER_THRESHOLD]
    dof = n * (lam - 2)
    chi2 = float(np.sum(z ** 2))
    p_value = float(scipy.stats.chi2.sf(chi2, dof)) if math.isfinite(chi2) else 0.0
    consistent = bool(p_value >= CONSISTENCY_LEVEL)
    if not consistent:
        notes.append(f"the residuals are not consistent with the {'declared' if declared else 'default'} noise "
                     f"({noise.dl_std:g} m, {noise.dsigma_std:g} rad): chi-square {chi2:.3g} on {dof} degrees of "
                     f"freedom, p = {p_value:.1e}, RMS {rms['length_m']:.2e} m and {rms['swivel_rad']:.2e} rad; "
                     f"largest at set k = {rows[int(np.argmax(zmax))]['k']} "
                     f"({rows[int(np.argmax(zmax))]['measurement']}, {zmax.max():.3g} sigma)"
                     + ("" if declared else "; the fit is unweighted (Eq. 21 as printed): declare the noise to "
                        "weight it and to test against it"))
    if outliers:
        shown = ", ".join(map(str, outliers[:10])) + (" ..." if len(outliers) > 10 else "")
        notes.append(f"{len(outliers)} set(s) with a residual above {OUTLIER_THRESHOLD:g} sigma: k = {shown}")

    # uncertainty: the covariance under the declared noise or the residuals' noise; the jackknife
    if declared:
        model, source = noise, "declared noise"
    else:
        # the noise of each kind that explains the residuals (robust scale of each kind,
        # 1.4826 x median |r|, not inflated by a few outliers), accounting for how the fit
        # absorbs noise and moves it between kinds (uncertainty.noise_from_residuals)
        j = np.arange(problem.m)  # the rows of one set: swivel, length, F3
        sd_s, sd_l = noise_from_residuals(A, B, r, problem.w, [j < n, (j >= n) & (j < 2 * n)])
        model = MeasurementModel(dl_std=float(sd_l), dsigma_std=float(sd_s))
        source = "residuals"
    nan6, nann = np.full(6, np.nan), np.full(n, np.nan)
    try:
        pred = covariance_from_blocks(robot, A, B, p0, model, problem.w, split=problem.split)
        p0_std, l0_std, sigma0_std = _std_from(pred.cov_s, pred.cov_p0, n)
        M = pred.M
    except (np.linalg.LinAlgError, ValueError):
        p0_std, l0_std, sigma0_std, M = nan6, nann, nann, start_pose_map(robot, p0, split=problem.split)
    p0_cov = p0_std
    try:
        rw = r if problem.w is None else r * problem.w
        ds, dp0 = jackknife(A, B, rw, M)
        f = (lam - 1) / lam
        jk_p0 = np.sqrt(f * np.sum((dp0 - dp0.mean(0)) ** 2, axis=0))
        jk_s = np.sqrt(f * np.sum((ds - ds.mean(0)) ** 2, axis=0))
    except np.linalg.LinAlgError:
        jk_p0, jk_s = nan6, np.full(2 * n, np.nan)
    if not identifiable:  # no finite uncertainty: some direction is not determined at all
        p0_std, l0_std, sigma0_std, source = nan6, nann, nann, "not identifiable"
    elif np.isfinite(jk_p0).all() and np.linalg.norm(jk_p0[:3]) > max(1e-9, np.linalg.norm(p0_std[:3])
                                                                      if np.isfinite(p0_std).all() else 0.0):
        p0_std, l0_std, sigma0_std, source = jk_p0, jk_s[n:], jk_s[:n], "jackknife"
        notes.append(f"the uncertainty is the jackknife's (each set left out in turn): it is larger than the "
                     f"covariance from the {'declared noise' if declared else 'residuals'} "
                     f"({1e3 * np.linalg.norm(jk_p0[:3]):.3g} mm against {1e3 * np.linalg.norm(p0_cov[:3]):.3g} mm)")

    # admissibility: tensions of Eq. (12) at p0 and at every solved pose
    st0 = problem.evaluate(np.asarray(p0, float)[None])
    T = np.vstack([st0.T if st0 is not None else np.full((1, n), np.nan), st.T])  # (lam + 1, n)
    k, i = np.unravel_index(int(np.nanargmin(T)), T.shape) if np.isfinite(T).any() else (0, 0)
    min_tension = float(T[k, i])
    admissible = bool(np.isfinite(T).all() and min_tension > 0)
    if not admissible:
        where = "at p0" if k == 0 else f"at the pose of set k = {k}"
        notes.append(f"not admissible: cable {i + 1} would have to push {where} (tension {min_tension:.3g} N "
                     "by Eq. (12))")

    return Diagnostics(
        identifiable=identifiable, condition_number=float(ident.condition_number), weakest_parts=ident.weakest_parts,
        residual_rms=rms, standardized=standardized, rows=rows, outliers=outliers,
        outlier_threshold=OUTLIER_THRESHOLD, noise=noise, noise_declared=declared, chi2=chi2, dof=dof,
        p_value=p_value, consistent=consistent, p0_std=np.asarray(p0_std), l0_std=np.asarray(l0_std),
        sigma0_std=np.asarray(sigma0_std), uncertainty_source=source, p0_std_covariance=np.asarray(p0_cov),
        p0_std_jackknife=np.asarray(jk_p0), admissible=admissible, min_tension=min_tension,
        min_tension_at=(int(k), int(i) + 1), notes=notes,
    )


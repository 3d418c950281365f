r"""The evidence that comes with a calibration answer: :func:`diagnose`, a composition of the questions.

A least-squares solver that stops on a tolerance has found a stationary point, not
necessarily an answer. :func:`diagnose` looks at the solution of Eq. (21) and asks, each
question answered by a module of its own:

* is it *identifiable*? (:mod:`.identifiability`: the column-scaled Jacobian (22) at the
  solution; below :data:`~cdprlib.calibration.evidence.identifiability.IDENTIFIABILITY_TOL`
  some combination of the unknowns, named, is not determined by the log);
* are the residuals *consistent* with the noise, which sets are outliers? (:mod:`.consistency`);
* how uncertain is it? The linearised covariance of the shared unknowns and of p0
  (:mod:`.covariance`) under the declared noise or, when none is declared, under the noise
  the residuals show (:mod:`.noise_estimate`); compared with the jackknife, each set left
  out in turn (:mod:`.jackknife`): residuals of a real robot are systematic, and a
  covariance scaled from them can be far too small, so when the jackknife spread of the
  position is larger, it is the one reported. The noise of the start's own readings (an
  accelerometer, load cells) is in no set that the jackknife leaves out: its predicted part
  of the covariance of p0 is added to the jackknife's in quadrature (without it the
  jackknife understated the angles of p0 with an accelerometer about tenfold, measured on
  the 4-cable example). sigma^0 or l^0 without their encoders are
  their values at p0, and their standard deviations follow through it;
* how biased is it? Neither spread contains the bias of the nonlinear estimator, which
  grows like the noise variance and does not shrink with lam (every set has its own pose):
  at 0.05 m of undeclared noise on the lengths the paper's case at lam = 60 has -26 mm in z.
  Its second-order prediction (:mod:`.bias`, under the same noise) is reported
  (``p0_bias``) and added in quadrature: the reported ``p0_std`` is the root mean square
  error, and a note says when the bias is comparable with the spread;
* is it *admissible*? (:mod:`.admissibility`: every cable tension of Eq. (12) at p0 and at
  the solved poses is positive).

The identifiability report at the solution (``report``: the count, the shared singular
values, the standard deviations under the declared or the default noise) completes it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ...kinematics import inverse_kinematics
from ...noise import DEFAULT_NOISE, MeasurementModel, row_std
from .admissibility import admissibility, tension_std
from .bias import second_order_bias
from .consistency import OUTLIER_THRESHOLD, consistency
from .covariance import problem_covariance, shared_covariance, start_map
from .identifiability import IDENTIFIABILITY_TOL, identifiability, identifiability_report
from .jackknife import jackknife, jackknife_std
from .noise_estimate import residual_noise

__all__ = ["Diagnostics", "diagnose"]


@dataclass(frozen=True)
class Diagnostics:
    """What :func:`diagnose` found (see the module docstring). SI units, rad.

    Attributes
    ----------
    identifiable : bool
    condition_number : float
        Of the column-scaled Jacobian (22) at the solution.
    weakest_parts : dict
        Shares of the weakest direction
        (:class:`~cdprlib.calibration.evidence.identifiability.Identifiability`).
    residual_rms, standardized, rows, outliers : the residuals
        (:class:`~cdprlib.calibration.evidence.consistency.Consistency`).
    outlier_threshold : float
    noise : MeasurementModel
        The noise used to standardize (declared, or :data:`cdprlib.noise.DEFAULT_NOISE`).
    noise_declared : bool
    chi2, dof, p_value, consistent : the chi-square test of the standardized measured rows.
    consistency_tested : str
        Whose residuals the test, the per-set rows and the outliers are of: ``"fit"``, or for
        an unweighted fit ``"noise-weighted fit"`` (:mod:`.consistency`).
    p0_std : (6,) ndarray
        The root mean square error of p0 per component: the standard deviation of
        ``uncertainty_source`` (the covariance's or the jackknife's) and the predicted bias
        ``p0_bias`` in quadrature (sqrt(std^2 + bias^2)).
    l0_std, sigma0_std : (n,) ndarray
        The same for l0 and sigma0 where they are unknowns of the fit (their encoders
        used); without their encoders they are values at p0, and their standard deviation
        comes through p0 and the shared unknowns, without the bias.
    uncertainty_source : str
        ``"declared noise"``, ``"residuals"``, ``"jackknife"`` or, with NaN standard
        deviations, ``"not identifiable"``.
    p0_std_covariance, p0_std_jackknife : (6,) ndarray
        Both standard deviations (without the bias), whichever is reported.
    admissible, min_tension, min_tension_at, min_tension_std : the tensions judged with their
        standard deviations
        (:class:`~cdprlib.calibration.evidence.admissibility.Admissibility`).
    kept : whether the answer is kept: the tensions at p0 admissible and a cable pushing at
        no more than :data:`~cdprlib.calibration.evidence.admissibility.ISOLATED_SETS` of the
        measured sets (False: no answer; True with ``admissible`` False: the answer is kept,
        flagged ``inadmissible``); ``admissible_p0`` is its former, deprecated name.
    notes : list of str
        One sentence per finding that the result's message should carry.
    shared_std : dict
        The standard deviation of each shared unknown (``shared_slices``: ``"sigma0"``,
        ``"l0"``, the estimated groups), from ``uncertainty_source``.
    p0_bias : (6,) ndarray
        The bias of p0 to second order in the noise of ``uncertainty_source`` (declared or
        the residuals'), through the start-pose map; NaN when not identifiable.
    report : the identifiability report at the solution
        (:class:`~cdprlib.calibration.evidence.identifiability.IdentifiabilityReport`).
    prior : with a prior on the groups (:mod:`cdprlib.calibration.prior`; the identifiability
        above is the MAP's), ``{"scales", "identifiable_without_prior",
        "condition_number_without_prior", "variance_ratio", "against_prior"}``: the data's own
        identifiability, the posterior-to-prior variance of each parameter (near 1: the prior
        decides it) and the groups whose estimate is more than 2 prior standard deviations
        from its mean; None without a prior.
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
    min_tension_std: float
    notes: list = field(default_factory=list)
    shared_std: dict = field(default_factory=dict)
    p0_bias: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    kept: bool = True
    report: object = None
    consistency_tested: str = "fit"
    prior: dict | None = None

    @property
    def admissible_p0(self) -> bool:
        """Deprecated name of ``kept`` (a DeprecationWarning)."""
        warnings.warn("Diagnostics.admissible_p0 is deprecated: it is named kept", DeprecationWarning, stacklevel=2)
        return self.kept


def _weakest_sentence(problem, parts: dict) -> str:
    if not (np.abs(problem.dl).max(initial=0.0) > 0 or np.abs(problem.dsigma).max(initial=0.0) > 0):
        return "the start pose is not determined: all increments are zero"
    shares = [(name, parts[name]) for name in problem.shared_slices] + [("pose positions", parts["positions"]),
                                                                         ("pose angles", parts["angles"])]
    text = ", ".join(f"{name} {100 * v:.0f} %" for name, v in shares if v >= 0.05)
    return (f"the weakest direction of the unknowns is not determined by the log ({text}; most of it in "
            f"the pose of set k = {parts['pose_k']})")


@dataclass
class _Spread:
    """The uncertainty of the answer while it is worked out (:func:`_uncertainty`)."""

    p0_std: np.ndarray
    shared_std: dict
    source: str
    p0_cov: np.ndarray
    jk_p0: np.ndarray
    p0_bias: np.ndarray
    derived: dict
    notes: list


def _covariance(problem, x, s, p0, A, B, model, declared, identifiable):
    """(pred or None, M, p0_bias, shared_bias): the covariance under ``model`` and the bias."""
    nan6 = np.full(6, np.nan)
    nan_s = {name: np.full(sl.stop - sl.start, np.nan) for name, sl in problem.shared_slices.items()}
    try:
        row_sd = row_std(problem.row_slices, problem.m, model, fill=declared)
        pred = problem_covariance(problem, A, B, s, p0, row_sd)
    except (np.linalg.LinAlgError, ValueError):
        return None, start_map(problem, s, p0)[0], nan6, nan_s
    # the second-order bias under the same noise, added in quadrature: the reported spread is
    # the root mean square error about the truth (it matters only at a large noise)
    p0_bias, shared_bias = nan6, nan_s
    if identifiable:
        try:
            bias_s = second_order_bias(problem, x, A, B, pred.row_std)
            p0_bias = pred.M @ bias_s
            shared_bias = {name: bias_s[sl] for name, sl in problem.shared_slices.items()}
        except (np.linalg.LinAlgError, ValueError):
            pass
    return pred, pred.M, p0_bias, shared_bias


def _uncertainty(problem, x, s, p0, A, B, r, noise, declared, identifiable) -> _Spread:
    """The standard deviations of p0 and of the shared unknowns, their source, the bias (module docstring)."""
    ss = problem.shared_slices
    nan6 = np.full(6, np.nan)
    nan_s = {name: np.full(sl.stop - sl.start, np.nan) for name, sl in ss.items()}
    # declared, or the noise of each kind that explains the residuals (it accounts for how
    # the fit absorbs noise and moves it between kinds)
    model = noise if declared else residual_noise(problem, A, B, r)
    pred, M, p0_bias, shared_bias = _covariance(problem, x, s, p0, A, B, model, declared, identifiable)
    if pred is not None:
        d = np.sqrt(np.clip(np.diag(pred.cov_s), 0.0, None))
        p0_std, shared_std = pred.std_p0, {name: d[sl] for name, sl in ss.items()}
    else:
        p0_std, shared_std = nan6, nan_s
    p0_cov, notes = p0_std, []
    try:
        ds, dp0 = jackknife(A, B, r if problem.w is None else r * problem.w, M,
                            None if problem.prior is None else problem.prior.information)
        jk_s = jackknife_std(ds)
        # the noise of the start's own readings (accelerometer, load cells) moves p0 but is in
        # no set that the jackknife leaves out: its predicted part is added in quadrature
        start_var = np.diag(pred.cov_start) if pred is not None and pred.cov_start is not None else 0.0
        jk_p0 = np.sqrt(jackknife_std(dp0) ** 2 + np.clip(start_var, 0.0, None))
    except (np.linalg.LinAlgError, ValueError):
        ds = dp0 = None
        jk_p0, jk_s = nan6, np.full(problem.ns, np.nan)
    source = "declared noise" if declared else "residuals"
    if not identifiable:  # no finite uncertainty: some direction is not determined at all
        p0_std, shared_std, source = nan6, nan_s, "not identifiable"
    elif np.isfinite(jk_p0).all() and np.linalg.norm(jk_p0[:3]) > max(1e-9, np.linalg.norm(p0_std[:3])
                                                                      if np.isfinite(p0_std).all() else 0.0):
        p0_std, shared_std, source = jk_p0, {name: jk_s[sl] for name, sl in ss.items()}, "jackknife"
        notes.append(f"the uncertainty is the jackknife's (each set left out in turn): it is larger than the "
                     f"covariance from the {'declared noise' if declared else 'residuals'} "
                     f"({1e3 * np.linalg.norm(jk_p0[:3]):.3g} mm against {1e3 * np.linalg.norm(p0_cov[:3]):.3g} mm)")
    if source != "not identifiable" and np.isfinite(p0_bias).all():
        # neither spread contains the bias: the reported uncertainty is the root mean square error
        p0_std = np.hypot(p0_std, p0_bias)
        shared_std = {name: np.hypot(v, shared_bias[name]) for name, v in shared_std.items()}
        if np.linalg.norm(p0_bias[:3]) > 0.5 * np.linalg.norm(p0_cov[:3]):
            notes.append(f"p0 is biased at this noise: the predicted second-order bias of its position, "
                         f"{1e3 * np.linalg.norm(p0_bias[:3]):.3g} mm, is comparable with its standard deviation "
                         f"({1e3 * np.linalg.norm(p0_cov[:3]):.3g} mm); p0_std includes it")
    derived = {} if source == "not identifiable" else _derived_std(problem, s, p0, source, ds, dp0, pred, M)
    return _Spread(p0_std=np.asarray(p0_std), shared_std={k: np.asarray(v) for k, v in shared_std.items()},
                   source=source, p0_cov=np.asarray(p0_cov), jk_p0=np.asarray(jk_p0), p0_bias=np.asarray(p0_bias),
                   derived=derived, notes=notes)


def _derived_std(problem, s, p0, source, ds, dp0, pred, M) -> dict:
    """sigma0 / l0 without their encoders: not unknowns, their values at p0; their std through it."""
    n, ss, derived = problem.n, problem.shared_slices, {}
    for name in ("sigma0", "l0"):
        if name in ss:
            continue
        D = _at_p0_jacobian(problem, s, p0, name)  # (n, ns + 6)
        if D is None:
            derived[name] = np.full(n, np.nan)
        elif source == "jackknife":
            derived[name] = jackknife_std(np.concatenate([ds, dp0], axis=1) @ D.T)
        elif pred is not None:
            C = np.block([[pred.cov_s, pred.cov_s @ M.T], [M @ pred.cov_s, pred.cov_p0]])
            derived[name] = np.sqrt(np.clip(np.einsum("ij,jk,ik->i", D, C, D), 0.0, None))
    return derived


def _at_p0_jacobian(problem, s, p0, name: str, h: float = 1e-7):
    """(n, ns + 6): d(sigma or l at p0, of the robot corrected by s)/d[s; p0], central differences;
    None where undefined."""
    def value(ss, q):
        robot = problem.robot_at(ss)
        kin = inverse_kinematics(robot, q[None], check=False) if robot is not None else None
        if kin is None or not kin.valid.all():
            raise ValueError
        return kin.sigma[0] if name == "sigma0" else kin.l[0]

    y = np.concatenate([np.asarray(s, float), np.asarray(p0, float)])
    ns = problem.ns
    D = np.empty((problem.n, y.size))
    try:
        for j in range(y.size):
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            vp, vm = value(yp[:ns], yp[ns:]), value(ym[:ns], ym[ns:])
            # wrapped through the unit circle: exact for the tiny differences of a step h
            # (wrap_angle's pi - x would round them to about 4e-16 rad)
            D[:, j] = (vp - vm if name == "l0" else np.angle(np.exp(1j * (vp - vm)))) / (2 * h)
    except ValueError:
        return None
    return D


def diagnose(problem, x, jac, p0, noise: MeasurementModel | None = None, blocks=None) -> Diagnostics:
    """The evidence for the solution ``x`` (ns + 6 lam,) of ``problem`` (a
    :class:`~cdprlib.calibration.problem.CalibrationProblem`), with its Jacobian ``jac`` (22)
    (weighted as the problem) and its start pose ``p0`` (6,), for any sensors and estimated
    parameter groups (module docstring).

    noise : the declared measurement noise, or None (then :data:`cdprlib.noise.DEFAULT_NOISE`
        standardizes the residuals and the uncertainty comes from the residuals).
    blocks : optional (A, B), the blocks ``jac`` was assembled from (the Schur solver keeps
        them: ``SolverRecord.blocks``); without them they are taken out of ``jac``.
    """
    declared = noise is not None
    noise = noise if declared else DEFAULT_NOISE
    s, P = problem.split_x(x)
    A, B = blocks if blocks is not None else problem.pattern.blocks(jac)
    notes: list[str] = []
    prior = problem.prior
    ident = identifiability(A, B, problem.shared_slices, None if prior is None else prior.information)
    identifiable = bool(ident.smallest >= IDENTIFIABILITY_TOL)
    if not identifiable:
        notes.append(f"not identifiable (smallest scaled singular value {ident.smallest:.1e} relative to the "
                     f"largest, below {IDENTIFIABILITY_TOL:g}): {_weakest_sentence(problem, ident.weakest_parts)}")
    st = problem.evaluate(P, s)
    r = problem.residual_at(s, st, weighted=False)
    cons = consistency(problem, r, noise, declared, blocks=(A, B), s=s)
    if cons.note:
        notes.append(cons.note)
    if cons.outliers:
        shown = ", ".join(map(str, cons.outliers[:10])) + (" ..." if len(cons.outliers) > 10 else "")
        notes.append(f"{len(cons.outliers)} set(s) with a residual above {OUTLIER_THRESHOLD:g} sigma: k = {shown}")
    unc = _uncertainty(problem, x, s, p0, A, B, r, noise, declared, identifiable)
    notes += unc.notes
    T_std = None  # the tensions' standard deviations under the stated noise (declared, or the default)
    if identifiable:
        try:
            T_std = tension_std(problem, s, P, p0, A, B, noise if declared else None)
        except (np.linalg.LinAlgError, ValueError):
            T_std = None
    adm = admissibility(problem, s, p0, st, T_std)
    if adm.note:
        notes.append(adm.note)
    nan_n = np.full(problem.n, np.nan)
    std = {name: unc.shared_std.get(name, unc.derived.get(name, nan_n)) for name in ("sigma0", "l0")}
    report = identifiability_report(problem, x, noise if declared else None, blocks=(A, B), ident=ident)
    prior_doc = None if prior is None else _prior_evidence(problem, A, B, s, noise, notes)
    return Diagnostics(
        identifiable=identifiable, condition_number=float(ident.condition_number), weakest_parts=ident.weakest_parts,
        residual_rms=cons.residual_rms, standardized=cons.standardized, rows=cons.rows, outliers=cons.outliers,
        outlier_threshold=OUTLIER_THRESHOLD, noise=noise, noise_declared=declared, chi2=cons.chi2, dof=cons.dof,
        p_value=cons.p_value, consistent=cons.consistent, p0_std=unc.p0_std, l0_std=np.asarray(std["l0"]),
        sigma0_std=np.asarray(std["sigma0"]), uncertainty_source=unc.source, p0_std_covariance=unc.p0_cov,
        p0_std_jackknife=unc.jk_p0, admissible=adm.admissible, min_tension=adm.min_tension,
        min_tension_at=adm.min_tension_at, min_tension_std=adm.min_tension_std, kept=adm.kept, notes=notes,
        shared_std=unc.shared_std, p0_bias=unc.p0_bias,
        report=report, consistency_tested=cons.tested, prior=prior_doc,
    )


def _prior_evidence(problem, A, B, s, noise, notes: list) -> dict:
    """The prior's part of the evidence (``Diagnostics.prior``); its findings appended to ``notes``.
    The variance ratio is that of the MAP's covariance under ``noise`` (declared, or the
    default: the noise the prior's weight is relative to), not inflated by the residuals."""
    prior = problem.prior
    alone = identifiability(A, B, problem.shared_slices)
    by_data = bool(alone.smallest >= IDENTIFIABILITY_TOL)
    w = np.ones((problem.lam, problem.m)) if problem.w is None else problem.w
    try:
        cov_s, _ = shared_covariance(A, B, w * row_std(problem.row_slices, problem.m, noise)[None, :],
                                     prior_information=prior.information)
    except (np.linalg.LinAlgError, ValueError):
        cov_s = np.full((problem.ns, problem.ns), np.nan)
    ratio = prior.variance_ratio(cov_s, problem.shared_slices)
    against = prior.against(s, problem.shared_slices)
    if not by_data:
        notes.append(f"identifiable only with the prior on {', '.join(prior.scales)} (the data alone: condition "
                     f"number {alone.condition_number:.2e}): the prior decides part of the answer")
    for g in against:
        notes.append(f"{g} is pushed against its prior (an estimate more than 2 prior standard deviations, "
                     f"{prior.scales[g]:g}, from nominal): the data want more than the prior allows")
    return {"scales": dict(prior.scales), "identifiable_without_prior": by_data,
            "condition_number_without_prior": float(alone.condition_number), "variance_ratio": ratio,
            "against_prior": against}


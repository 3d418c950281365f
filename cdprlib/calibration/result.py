"""What a calibration returns: :class:`CalibrationResult`, one flat result with its evidence.

One level of names, each with one meaning, in the vocabulary of scipy's ``OptimizeResult``
where it applies (``x``, ``fun``, ``jac``, ``cost``, ``nfev``, ``njev``, ``status``,
``message``, ``success``; besides, ``answered``: an answer, which may carry data warnings):
the answer (sigma0, l0, p0, the poses, the estimated groups), how the solve went, and the
evidence for the answer (identifiable, how uncertain, how biased, consistent, admissible),
with the whole of what :func:`~cdprlib.calibration.evidence.diagnose` found in
``evidence``. :func:`make_result` builds it from the pieces of
:func:`~cdprlib.calibration.calibrate.calibrate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from ..fgs import wrap_angle
from ..kinematics import inverse_kinematics
from ..rotation import canonical_angles
from .evidence import Diagnostics, implausible_parameters, plausible_limits
from .guess import CalibrationGuess
from .multistart import MIN_REACHED
from .search import SearchSummary

__all__ = ["CalibrationResult", "make_result"]


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`~cdprlib.calibration.calibrate.calibrate`. SI units, rad.

    When ``answered`` is False the numbers are the last iterate, *not* an answer, and
    ``message`` says why; :meth:`to_json` then gives null for them.

    Attributes
    ----------
    sigma0 : (n,) start swivel angles, rad, wrapped to (-pi, pi].
    l0 : (n,) start cable lengths, m.
    p0 : (6,) start pose from the shared unknowns by Eq. (15) (NaN when the NLLS did not
        converge), its angles canonical as the equilibria's: theta in [-pi/2, pi/2], phi
        and chi in (-pi, pi].
    poses : (lam, 6) p_1..p_lam.
    parameters : {group: ndarray} the estimated parameter groups (e.g. ``"winch-scale"`` (n,),
        ``"swivel-axis"`` (2n,) [alpha_1, beta_1, ...] rad); empty when none is estimated.
    x : (ns + 6 lam,) the solution X; fun : (lam, m) the residual G at it (weighted as the fit).
    jac : CSR (lam m, ns + 6 lam), the Jacobian (22) at the solution (the kind asked for).
    cost : 0.5 ||G(X)||^2 at the solution (weighted if weights were given).
    nfev, njev, iterations : residual and Jacobian evaluations and steps of the NLLS solver.
    status : the NLLS solver's code (:data:`cdprlib.lm.STATUS_MESSAGES`: > 0 converged,
        1 gtol, 2 ftol, 3 xtol, 5 zero residual; 0 evaluation limit; -1 stalled; -2 guess
        outside the model's domain).
    answered : bool, an answer was given: converged, the start pose found, identifiable,
        admissible and finite, and (with a tension-free guess) its minimum not ambiguous
        (``cdpr calibrate`` exits 0 or 3); message : str.
    success : (property) an answer that passed every check: ``answered`` and no
        ``checks_failed`` (``cdpr calibrate`` exits 0). An answer with only data warnings
        (``inconsistent``, ``implausible_parameter``, ``against_prior``, ``repeated_sets``: exit 3) is answered
        but not a success.
    converged : the solves of Eq. (21) and of Eq. (15) converged to a finite answer.
    time_s : wall time of the NLLS solve (Eq. 21) and the start-pose solve (Eq. 15), s;
        timings : {"guess_s" (when calibrate built the guess), "nlls_s", "start_pose_s",
        "diagnostics_s"}.
    method, jacobian : what was used. guess : the :class:`CalibrationGuess` (``guess.source``).
    search : the :class:`~cdprlib.calibration.search.SearchSummary` of a tension-free guess, or None.
    sensors, estimate : the sensors used and the parameter groups estimated.
    p0_residual : ||F|| of Eq. (15) at p0 (2-norm).
    identifiable : the column-scaled Jacobian (22) is well conditioned enough (None without evidence).
    condition_number : of the column-scaled Jacobian (22) at the solution.
    p0_std : (6,) the uncertainty of p0 (m, rad): its standard deviation (``uncertainty_source``
        says from what) with the predicted bias ``p0_bias`` in quadrature.
    p0_bias : (6,) the bias of p0 to second order in the noise.
    sigma0_std, l0_std : (n,) standard deviations, rad and m.
    parameters_std : {group: ndarray} the standard deviations of the estimated groups.
    uncertainty_source : ``"declared noise"``, ``"residuals"``, ``"jackknife"`` or ``"not identifiable"``.
    residual_rms : RMS of the residuals per kind (``{"swivel_rad", "length_m", "equilibrium", ...}``).
    outliers : the sets k whose standardized residual exceeds ``outlier_threshold``.
    consistent, p_value : the chi-square test of the residuals against the noise.
    admissible, min_tension, min_tension_std : no cable tension of Eq. (12) at p0 or at the
        solved poses is negative beyond its uncertainty (below -3 standard deviations:
        :mod:`cdprlib.calibration.evidence.admissibility`); the smallest of them, N, and its
        standard deviation (NaN when not computed; for an answer that is not admissible: the
        most significantly negative tension).
    precheck : the identifiability report at the guess
        (:class:`~cdprlib.calibration.evidence.IdentifiabilityReport`), made when the sensors
        or the estimated groups differ from the paper's; else None.
    implausible : one sentence per estimated group with an element outside its plausible range
        (:mod:`cdprlib.calibration.evidence.plausibility`); empty when all are plausible.
    repeated_sets : the groups of measurement sets that repeated one another exactly in the
        log (:func:`cdprlib.io.sets.repeated_sets`, the log's k): only the first of each group
        was fitted, so that a copied set does not count as a new measurement.
    set_numbers : the log's k of each fitted set 1..lam (None when every set was fitted).
    evidence : everything :func:`~cdprlib.calibration.evidence.diagnose` found
        (:class:`~cdprlib.calibration.evidence.Diagnostics`, with the report at the solution),
        or None when it was not asked for or there is no answer.

    With sensors other than the paper's, sigma0 (without swivel encoders) or l0 (without
    winch encoders) are not unknowns of Eq. (21): they are then the values at p0 (of the
    robot corrected by the estimated groups), with the standard deviation that p0's (and
    the groups') carry to them.
    """

    sigma0: np.ndarray
    l0: np.ndarray
    p0: np.ndarray
    poses: np.ndarray
    parameters: dict
    x: np.ndarray
    fun: np.ndarray
    jac: scipy.sparse.csr_matrix | None
    cost: float
    nfev: int
    njev: int
    iterations: int
    status: int
    answered: bool
    message: str
    time_s: float
    method: str
    jacobian: str
    guess: CalibrationGuess
    p0_residual: float
    timings: dict = field(default_factory=dict)
    search: SearchSummary | None = None
    sensors: tuple = ("swivel", "length")
    estimate: tuple = ()
    identifiable: bool | None = None
    condition_number: float = math.nan
    p0_std: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    p0_bias: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    sigma0_std: np.ndarray | None = None
    l0_std: np.ndarray | None = None
    parameters_std: dict = field(default_factory=dict)
    uncertainty_source: str | None = None
    residual_rms: dict | None = None
    outliers: list = field(default_factory=list)
    outlier_threshold: float | None = None
    consistent: bool | None = None
    p_value: float | None = None
    admissible: bool | None = None
    min_tension: float = math.nan
    min_tension_std: float = math.nan
    precheck: object = None
    implausible: list = field(default_factory=list)
    repeated_sets: list = field(default_factory=list)
    set_numbers: list | None = None
    evidence: Diagnostics | None = None
    converged: bool | None = None

    @property
    def success(self) -> bool:
        """An answer that passed every check (``answered`` and no ``checks_failed``): exit 0."""
        return bool(self.answered) and not self.checks_failed

    @property
    def checks_failed(self) -> list[str]:
        """The checks the answer failed, as short codes (empty for an answer that passed every
        one): ``not_converged`` (the solve of Eq. 21 or of Eq. 15 did not converge, or the
        answer is not finite), ``not_identifiable``, ``inadmissible`` (a cable would have to
        push), ``inconsistent`` (the residuals are not consistent with the noise: the model
        does not explain the data), ``implausible_parameter`` (an estimated group outside its
        plausible range: ``implausible``), ``against_prior`` (an estimated group more than 2 prior
        standard deviations from nominal: ``evidence.prior``), ``repeated_sets`` (the log repeats sets exactly:
        ``repeated_sets``), ``ambiguous_minimum`` (the tension-free search's minimum is not
        clearly the lowest: :mod:`cdprlib.calibration.search`). Without the evidence only
        ``not_converged``, ``repeated_sets`` and ``ambiguous_minimum`` are checked."""
        failed = []
        if self.converged is False or (self.converged is None and not self.answered and self.identifiable is not False
                                       and self.admissible is not False):
            failed.append("not_converged")
        if self.identifiable is False:
            failed.append("not_identifiable")
        if self.admissible is False:
            failed.append("inadmissible")
        if self.consistent is False:
            failed.append("inconsistent")
        if self.implausible:
            failed.append("implausible_parameter")
        if self.evidence is not None and self.evidence.prior is not None and self.evidence.prior["against_prior"]:
            failed.append("against_prior")
        if self.repeated_sets:
            failed.append("repeated_sets")
        if self.search is not None and self.search.ambiguous:
            failed.append("ambiguous_minimum")
        return failed

    def to_json(self) -> dict:
        """``{"sigma0", "l0", "p0", "poses", "cost", "nfev", "njev", "time_s", "success", "answered", "message",
        "checks_failed"}`` (``success``: an answer that passed every check, exit 0; ``answered``: an
        answer, exit 0 or 3)
        and the evidence ``{"identifiable", "condition_number", "p0_std", "p0_bias", "l0_std", "sigma0_std",
        "uncertainty_source", "residual_rms", "outliers", "outlier_threshold", "consistent",
        "p_value", "consistency_tested", "admissible", "min_tension", "min_tension_std"}``, the guess ``{"guess", "search"}`` (``search``:
        :meth:`cdprlib.calibration.search.SearchSummary.to_json`, or null for the guess of Eq. 29 or a given one),
        ``{"sensors", "estimate", "parameters", "parameters_std", "identifiability"}``
        (``identifiability``: the pre-check's report, or null), ``{"implausible", "repeated_sets",
        "set_numbers"}``; the answers are null when
        ``answered`` is False, and every non-finite number is null (the document is strict JSON)."""
        ok = bool(self.answered)

        def num(v):
            if v is None:
                return None
            v = float(v)
            return v if math.isfinite(v) else None

        def arr(a, show=True):
            return [num(v) for v in np.asarray(a, float).ravel()] if show and a is not None else None

        return {
            "sigma0": arr(self.sigma0, ok), "l0": arr(self.l0, ok), "p0": arr(self.p0, ok),
            "poses": np.asarray(self.poses).tolist() if ok else None,
            "cost": num(self.cost), "nfev": int(self.nfev), "njev": int(self.njev), "time_s": float(self.time_s),
            "success": self.success, "answered": ok, "message": str(self.message), "checks_failed": self.checks_failed,
            "identifiable": None if self.identifiable is None else bool(self.identifiable),
            "condition_number": None if self.evidence is None else num(self.condition_number),
            "p0_std": arr(self.p0_std, ok), "p0_bias": arr(self.p0_bias, ok), "l0_std": arr(self.l0_std, ok),
            "sigma0_std": arr(self.sigma0_std, ok), "uncertainty_source": self.uncertainty_source,
            "residual_rms": None if self.residual_rms is None else {k: num(v) for k, v in self.residual_rms.items()},
            "outliers": [int(k) for k in self.outliers], "outlier_threshold": num(self.outlier_threshold),
            "consistent": None if self.consistent is None else bool(self.consistent), "p_value": num(self.p_value),
            "consistency_tested": None if self.evidence is None else str(self.evidence.consistency_tested),
            "admissible": None if self.admissible is None else bool(self.admissible),
            "min_tension": None if self.evidence is None else num(self.min_tension),
            "min_tension_std": None if self.evidence is None else num(self.min_tension_std),
            "guess": str(getattr(self.guess, "source", "eq29")),
            "search": None if self.search is None else self.search.to_json(),
            "sensors": list(self.sensors), "estimate": list(self.estimate),
            "parameters": {k: arr(v, ok) for k, v in self.parameters.items()},
            "parameters_std": {k: arr(v, ok) for k, v in self.parameters_std.items()},
            "identifiability": None if self.precheck is None else self.precheck.to_json(),
            "implausible": [str(t) for t in self.implausible],
            "repeated_sets": [[int(k) for k in g] for g in self.repeated_sets],
            "set_numbers": None if self.set_numbers is None else [int(k) for k in self.set_numbers],
            "prior": None if self.evidence is None or self.evidence.prior is None else _prior_json(self.evidence.prior),
        }


def canonical_pose(p: np.ndarray) -> np.ndarray:
    """p (6,) with its angles in the canonical form of the equilibria (theta in [-pi/2, pi/2], phi
    and chi in (-pi, pi]; :func:`cdprlib.rotation.canonical_angles`). Angles already in that
    range are kept bit for bit; NaN stays NaN."""
    p = np.array(p, dtype=float)
    phi, theta, chi = p[3:]
    if np.isfinite(p).all() and not (-np.pi < phi <= np.pi and -np.pi / 2 <= theta <= np.pi / 2
                                     and -np.pi < chi <= np.pi):
        p[3:] = canonical_angles(p[3:])
    return p


def repeats_sentence(repeats) -> str:
    """The repeated sets of a log (groups of k), for the result's message."""
    shown = 4
    groups = "; ".join(f"k = {', '.join(map(str, g[1:]))} repeat{'s' if len(g) == 2 else ''} k = {g[0]}"
                       for g in repeats[:shown])
    if len(repeats) > shown:
        groups += f"; and {len(repeats) - shown} more groups"
    copies = sum(len(g) - 1 for g in repeats)
    return (f"the log repeats sets exactly, in every column: {copies} copies ({groups}); only the first of each "
            "was fitted, a copy being no new measurement")


#: The sets with the largest standardized residual that a flag of the log is named for (and every outlier).
WORST_SETS = 3


def flagged_sentence(flags, diag: Diagnostics | None) -> str:
    """The sets the log's importer flagged (``MeasurementLog.flags``: unsettled, slack) that are
    among the worst residuals (an outlier, or one of the :data:`WORST_SETS` largest), for the
    result's message; empty when none is."""
    if diag is None or not flags:
        return ""
    ranked = sorted(diag.rows, key=lambda row: -row["max_standardized"])
    worst = set(diag.outliers) | {row["k"] for row in ranked[:WORST_SETS]}
    named = [f"k = {k} ({kind}: {text})" for k, kind, text in flags if k in worst]
    if not named:
        return ""
    return "the log flags sets among the worst residuals: " + "; ".join(named)


def search_sentence(sm: SearchSummary) -> str:
    """What the search found, for the result's message."""
    text = (f"guess by a search over {sm.starts} start pose(s) (seed {sm.seed}): {sm.reached_best} reached this "
            f"minimum, {sm.converged} converged, {sm.minima} distinct minim{'um' if sm.minima == 1 else 'a'}")
    if sm.next_best_cost is not None:
        text += (f"; the next best costs {sm.next_best_cost:.3g} with its start pose {sm.next_best_p0_distance:.3g} m "
                 f"and {sm.next_best_p0_angle:.3g} rad away")
    if sm.skipped_inadmissible:
        what = "minimum" if sm.skipped_inadmissible == 1 else "minima"
        text += f"; {sm.skipped_inadmissible} lower {what} skipped: not admissible (a cable would push)"
    if not sm.admissible:
        text += "; no admissible minimum was found: this one is the lowest"
    if "few starts" in sm.ambiguity:
        text += (f"; AMBIGUOUS MINIMUM: only {sm.reached_best} start(s) reached it in {sm.rounds} round(s) (fewer than "
                 f"{MIN_REACHED}): a lower minimum may have been missed; try more starts or another seed")
    if "close minimum" in sm.ambiguity:
        text += (f"; AMBIGUOUS MINIMUM: another minimum fits as well (chi-square {sm.chi2_gap:.3g} above this one's, "
                 f"below {sm.threshold:.3g}) and is a different answer (Mahalanobis {sm.separation:.3g} >= "
                 f"{sm.threshold:.3g}): the data cannot tell them apart")
    return text


def _outcome(rec, sp, diag, finite: bool) -> tuple[str, bool, np.ndarray, float]:
    """(message, answered, p0, p0_residual) of a solver record, its start pose and its evidence."""
    if not rec.success:
        return f"the least-squares solve (Eq. 21) did not converge: {rec.message}", False, np.full(6, np.nan), math.nan
    if not sp.success:
        return (f"{rec.message}; but the start pose from sigma0, l0 (Eq. 15) did not converge: {sp.message}", False,
                canonical_pose(sp.x), sp.residual_norm)
    message, answered = f"{rec.message} (start pose by Eq. (15): |F| = {sp.residual_norm:.2e})", True
    if diag is not None and not (diag.identifiable and diag.kept):
        answered = False  # not determined, or a cable would have to push at p0: no answer
    if not finite:
        answered, message = False, message + "; but the answer has non-finite numbers"
    if diag is not None and diag.notes:
        message = message + "; " + "; ".join(diag.notes)
    return message, answered, canonical_pose(sp.x), sp.residual_norm


def _start_values(problem, s, p0) -> tuple[np.ndarray, np.ndarray]:
    """(sigma0, l0): the shared unknowns, or where they are not unknowns their values at p0."""
    n, sh = problem.n, problem.layout.shared(s)
    sigma0, l0 = sh.get("sigma0"), sh.get("l0")
    if sigma0 is None or l0 is None:  # not unknowns with these sensors: their values at p0
        robot = problem.robot_at(s)
        at = inverse_kinematics(robot, p0[None], check=False) if robot is not None else None
        sigma0 = sigma0 if sigma0 is not None else (at.sigma[0] if at is not None else np.full(n, np.nan))
        l0 = l0 if l0 is not None else (at.l[0] if at is not None else np.full(n, np.nan))
    return wrap_angle(sigma0), np.array(l0)


def _prior_json(doc: dict) -> dict:
    """``Diagnostics.prior`` as strict JSON (non-finite numbers as null)."""
    def num(v):
        v = float(v)
        return v if math.isfinite(v) else None
    return {"scales": {k: float(v) for k, v in doc["scales"].items()},
            "identifiable_without_prior": bool(doc["identifiable_without_prior"]),
            "condition_number_without_prior": num(doc["condition_number_without_prior"]),
            "variance_ratio": {k: [num(x) for x in v] for k, v in doc["variance_ratio"].items()},
            "against_prior": list(doc["against_prior"])}


def make_result(problem, rec, sp, guess, method: str, jacobian: str, timings: dict, diag: Diagnostics | None = None,
                search: SearchSummary | None = None, pre=None, plausible=None, repeats=(),
                set_numbers=None, flags=()) -> CalibrationResult:
    """The :class:`CalibrationResult` of a solver record (:class:`~cdprlib.calibration.solver.SolverRecord`),
    its start pose, its evidence, the pre-check's report ``pre``, the plausible ranges in force
    (:func:`~cdprlib.calibration.evidence.plausible_limits`; None: the defaults), and the repeated
    sets of the log left out of the fit (``repeats``, ``set_numbers``: see :class:`CalibrationResult`),
    and the flags of the fitted log (named when among the worst residuals: ``flagged_sentence``)."""
    s, P = problem.split_x(rec.x)
    finite = np.isfinite(rec.x).all() and (sp is None or np.isfinite(sp.x).all())
    message, answered, p0, p0_res = _outcome(rec, sp, diag, finite)
    converged = bool(rec.success and sp is not None and sp.success and finite)
    sh = problem.layout.shared(s)
    parameters = {g: np.array(sh[g]) for g in problem.estimate}
    implausible = implausible_parameters(parameters, plausible_limits(plausible)) if answered else []
    notes = list(implausible)
    flagged = flagged_sentence(flags, diag) if answered else ""
    if flagged:
        notes.append(flagged)
    if repeats:
        notes.append(repeats_sentence(repeats))
    if notes:
        message = message + "; " + "; ".join(notes)
    if search is not None:
        message = message + "; " + search_sentence(search)
        answered = answered and not search.ambiguous  # not clearly the lowest minimum: no answer
    sigma0, l0 = _start_values(problem, s, p0)
    ev = {}
    if diag is not None:
        ev = dict(identifiable=bool(diag.identifiable), condition_number=float(diag.condition_number),
                  p0_std=diag.p0_std, p0_bias=diag.p0_bias, sigma0_std=diag.sigma0_std, l0_std=diag.l0_std,
                  uncertainty_source=diag.uncertainty_source, residual_rms=diag.residual_rms,
                  outliers=list(diag.outliers), outlier_threshold=float(diag.outlier_threshold),
                  consistent=bool(diag.consistent), p_value=float(diag.p_value), admissible=bool(diag.admissible),
                  min_tension=float(diag.min_tension), min_tension_std=float(diag.min_tension_std))
    n = problem.n
    ev.setdefault("sigma0_std", np.full(n, np.nan))
    ev.setdefault("l0_std", np.full(n, np.nan))
    params_std = {g: np.array(diag.shared_std[g]) if diag is not None and g in diag.shared_std
                  else np.full(sh[g].size, np.nan) for g in problem.estimate}
    return CalibrationResult(
        sigma0=sigma0, l0=l0, p0=p0, poses=np.array(P), parameters=parameters,
        x=np.array(rec.x), fun=np.array(rec.fun if rec.fun is not None else np.full((problem.lam, problem.m), np.nan)),
        jac=rec.jac, cost=float(rec.cost), nfev=int(rec.nfev), njev=int(rec.njev), iterations=int(rec.iterations),
        status=int(rec.status), answered=bool(answered), message=message,
        time_s=timings["nlls_s"] + timings["start_pose_s"], method=method, jacobian=jacobian, guess=guess,
        p0_residual=p0_res, timings=timings, search=search, sensors=problem.sensors, estimate=problem.estimate,
        parameters_std=params_std, precheck=pre, implausible=implausible,
        repeated_sets=[tuple(int(k) for k in g) for g in repeats],
        set_numbers=None if set_numbers is None else [int(k) for k in set_numbers], evidence=diag, converged=converged, **ev,
    )

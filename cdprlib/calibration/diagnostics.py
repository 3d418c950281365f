r"""The evidence that comes with a calibration answer: identifiability, residuals, uncertainty, admissibility.

A least-squares solver that stops on a tolerance has found a stationary point, not
necessarily an answer. :func:`diagnose` looks at the solution of Eq. (21) and says

* whether it is *identifiable*: the column-scaled Jacobian (22) at the solution
  (:func:`cdprlib.uncertainty.identifiability`, the scaling of the solvers' damping) has a
  smallest singular value relative to the largest above :data:`IDENTIFIABILITY_TOL`; below
  it some combination of the unknowns (named: its shares in sigma^0, l^0, the pose
  positions and angles) is not determined by the log, e.g. when every increment is zero;
* how large the residuals are: the RMS of each kind present (swivel angles in rad, lengths
  in m, the equilibrium rows F3 in N or N m, the accelerometer in m/s^2, the tensions in N),
  and the residuals standardized by the declared noise of their kind
  (:func:`cdprlib.calibration.identify.row_noise_std`: :data:`DEFAULT_NOISE` and
  :data:`cdprlib.calibration.identify.DEFAULT_SENSOR_STD` when none is declared), with the
  rows (sets k) whose largest standardized residual exceeds :data:`OUTLIER_THRESHOLD`;
* whether they are *consistent* with that noise: a chi-square test of the standardized
  measured rows with (measured rows) - (free unknowns) degrees of freedom, the free
  unknowns being the shared ones (ns) and n per pose (the exact F3 rows fix 6 - n of its 6
  coordinates): n (lam - 2) for the paper's sensors (2n lam measured rows, 2n + n lam free
  unknowns). The accelerometer's 3 rows all count here, although they give only 2
  independent equations on the pose (:func:`cdprlib.calibration.sensors.equation_count`):
  f(p) stays on the sphere ||f|| = ||g||, so the fit can absorb the two tangential
  components of the reading's noise but never the radial one, which stays in the residual
  at its full variance (one more degree of freedom per set; measured: chi-square / dof
  averages 0.99 over 50 noisy logs with lengths and accelerometer). Consistent when the
  p-value is at least :data:`CONSISTENCY_LEVEL`. Reported, not turned into a failure: a
  real robot has model error, and the user must see it;
* how uncertain the answer is: the linearised covariance of the shared unknowns (sigma^0,
  l^0 where their encoders are used, the estimated parameter groups) and of p0
  (:func:`cdprlib.uncertainty.predict_covariance` for the paper's sensors;
  :func:`cdprlib.uncertainty.problem_covariance`, the same covariance through the start
  set's rows and with the noise of the start's own accelerometer and tension readings,
  for any other choice; sigma^0 or l^0 without their encoders are their values at p0, and
  their standard deviations follow through it)
  under the declared noise or, when none is declared, under the noise the residuals show
  (:func:`cdprlib.uncertainty.noise_from_residuals`: the noise of each kind whose
  linearised effect on the residuals matches each kind's robust scale, 1.4826 times the
  median absolute residual; the fit absorbs part of the noise and moves part of it from
  one kind of row to the other; for other sensors the same, over every measured kind of
  row present, accelerometer and tensions included). Residuals of a real robot are
  systematic, and a covariance scaled from them can be far too small, so it is compared
  with the jackknife (each set left out in turn, :func:`cdprlib.uncertainty.jackknife`,
  the same linearised step for any shared unknowns; it does not include the noise of the
  start's own readings); when the jackknife spread of the position is larger, it is the
  one reported. Neither contains the bias of the nonlinear estimator, which grows like
  the noise variance and does not shrink with lam (every set has its own pose): at 0.05 m
  of undeclared noise on the lengths the paper's case at lam = 60 has -26 mm in z. Its
  second-order prediction (:func:`cdprlib.uncertainty.second_order_bias`, under the same
  noise) is reported (``p0_bias``) and added in quadrature: the reported ``p0_std`` is
  the root mean square error, and a note says when the bias is comparable with the
  spread;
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
from .identify import row_noise_std
from .model import CalibrationProblem
from .sparse import blocks_from_jacobian

__all__ = [
    "DEFAULT_NOISE",
    "IDENTIFIABILITY_TOL",
    "OUTLIER_THRESHOLD",
    "CONSISTENCY_LEVEL",
    "RMS_KEYS",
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
        RMS of each kind of residual row present, unweighted: ``"swivel_rad"``, ``"length_m"``,
        ``"equilibrium"`` (N or N m), ``"accelerometer_ms2"``, ``"tension_n"`` (:data:`RMS_KEYS`).
    standardized : (lam, m) ndarray
        Residuals over the noise's standard deviation of their kind
        (:func:`cdprlib.calibration.identify.row_noise_std`);
        NaN on the F3 rows.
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
    p0_bias : (6,) ndarray
        The bias of p0 to second order in the noise of ``uncertainty_source`` (declared or
        the residuals'), :func:`cdprlib.uncertainty.second_order_bias` through the start-pose
        map; NaN when not identifiable. It grows like the noise variance.
    admissible : bool
    min_tension : float
        The smallest cable tension of Eq. (12) at p0 and the solved poses, N.
    min_tension_at : tuple
        ``(k, cable)``, 1-based cable, k = 0 for p0.
    notes : list of str
        One sentence per finding that the result's message should carry.
    shared_std : dict
        The standard deviation of each shared unknown (``CalibrationProblem.shared_slices``:
        ``"sigma0"``, ``"l0"``, the estimated groups), from ``uncertainty_source``.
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
    shared_std: dict = field(default_factory=dict)
    p0_bias: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))


def _weakest_sentence(problem: CalibrationProblem, parts: dict) -> str:
    if not (np.abs(problem.dl).max(initial=0.0) > 0 or np.abs(problem.dsigma).max(initial=0.0) > 0):
        return "the start pose is not determined: all increments are zero"
    shares = [(name, parts[name]) for name in problem.shared_slices] + [("pose positions", parts["positions"]),
                                                                         ("pose angles", parts["angles"])]
    text = ", ".join(f"{name} {100 * v:.0f} %" for name, v in shares if v >= 0.05)
    return (f"the weakest direction of the unknowns is not determined by the log ({text}; most of it in "
            f"the pose of set k = {parts['pose_k']})")


#: The keys of ``Diagnostics.residual_rms`` by kind of row (those present), and their units.
RMS_KEYS = {"swivel": "swivel_rad", "length": "length_m", "equilibrium": "equilibrium",
            "accelerometer": "accelerometer_ms2", "tension": "tension_n"}
_UNITS = {"swivel": "rad", "length": "m", "accelerometer": "m/s^2", "tension": "N"}


def _row_names(problem: CalibrationProblem) -> list:
    names = []
    for kind, sl in problem.row_slices.items():
        size = sl.stop - sl.start
        names += {"swivel": [f"dsigma_{i + 1}" for i in range(size)], "length": [f"dl_{i + 1}" for i in range(size)],
                  "equilibrium": [f"F3_{i + 1}" for i in range(size)], "accelerometer": ["acc_x", "acc_y", "acc_z"],
                  "tension": [f"T_{i + 1}" for i in range(size)]}[kind]
    return names


def _residual_model(problem: CalibrationProblem, A, B, r) -> MeasurementModel:
    """The noise the residuals show, per measured kind of row of ``problem`` (any sensors):
    :func:`cdprlib.uncertainty.noise_from_residuals` over the kinds present, as
    :func:`diagnose` gets it for the paper's sensors, but from the plain sums of squares
    (``robust=False``): the robust scale (a median over the rows of a kind) assumes that the
    rows of a kind have equal residual variances, and the accelerometer's do not: the fit
    absorbs the tangential components of its noise and leaves the radial one (mostly acc_z
    near the level platform), so the median of the three rows underestimates it. Measured,
    lengths + accelerometer, lam = 60, undeclared noise, 30 noisy logs: 2-sigma coverage of
    p0 47-80 % per component with the robust scale, 93-100 % with the sums. Outliers then
    inflate the estimate (the conservative side), and they are named among the outliers."""
    from ..uncertainty import noise_from_residuals

    kinds = [kind for kind in ("swivel", "length", "accelerometer", "tension") if kind in problem.row_slices]
    masks = []
    for kind in kinds:
        mask = np.zeros(problem.m, bool)
        mask[problem.row_slices[kind]] = True
        masks.append(mask)
    sd = dict(zip(kinds, (float(v) for v in noise_from_residuals(A, B, r, problem.w, masks, robust=False))))
    return MeasurementModel(dl_std=sd.get("length", 0.0), dsigma_std=sd.get("swivel", 0.0),
                            acc_std=sd.get("accelerometer", 0.0), tension_std=sd.get("tension", 0.0))


def diagnose(problem: CalibrationProblem, x, jac, p0, noise: MeasurementModel | None = None,
             blocks=None) -> Diagnostics:
    """The evidence for the solution ``x`` (ns + 6 lam,) of ``problem``, with its Jacobian
    ``jac`` (22) (weighted as the problem) and its start pose ``p0`` (6,), for any sensors
    and estimated parameter groups (module docstring).

    noise : the declared measurement noise, or None (then :data:`DEFAULT_NOISE` and
        :data:`cdprlib.calibration.identify.DEFAULT_SENSOR_STD` standardize the residuals
        and the uncertainty comes from the residuals).
    blocks : optional (A, B), the blocks ``jac`` was assembled from (the Schur solver keeps
        them: ``SolverRecord.blocks``); without them they are taken out of ``jac`` (the
        paper's sensors) or computed at x.
    """
    from ..uncertainty import (covariance_from_blocks, identifiability, jackknife, noise_from_residuals,
                               problem_covariance, problem_start_map, second_order_bias, start_pose_map)

    robot, n, lam = problem.robot, problem.n, problem.lam
    default = problem.default
    declared = noise is not None
    noise = noise if declared else DEFAULT_NOISE
    s, P = problem.split_x(x)
    notes: list[str] = []
    rs, ss = problem.row_slices, problem.shared_slices

    # identifiability
    if blocks is not None:
        A, B = blocks
    else:
        A, B = blocks_from_jacobian(jac, n, lam) if default else problem.blocks(x)
    ident = identifiability(A, B, problem.shared_slices)
    parts = ident.weakest_parts
    identifiable = bool(ident.smallest >= IDENTIFIABILITY_TOL)
    if not identifiable:
        notes.append(f"not identifiable (smallest scaled singular value {ident.smallest:.1e} relative to the "
                     f"largest, below {IDENTIFIABILITY_TOL:g}): {_weakest_sentence(problem, parts)}")

    # residuals, unweighted, and standardized by the noise of their kind
    st = problem.evaluate(P, s)
    r = problem.residual_at(s, st, weighted=False)
    rms = {RMS_KEYS[kind]: (float(np.sqrt(np.mean(r[:, sl] ** 2))) if sl.stop > sl.start else 0.0)
           for kind, sl in rs.items()}
    meas = np.ones(problem.m, bool)
    meas[rs["equilibrium"]] = False
    sd_rows = row_noise_std(problem, noise, quantization=False)  # (m,), by kind of row
    sd = sd_rows[meas]
    rm = r[:, meas]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, rm / sd, np.where(rm == 0, 0.0, np.inf))
    standardized = np.full_like(r, np.nan)
    standardized[:, meas] = z
    names = [name for name, keep in zip(_row_names(problem), meas) if keep]
    worst = np.argmax(np.abs(z), axis=1)
    zmax = np.abs(z)[np.arange(lam), worst]
    rows = [{"k": k + 1, "max_standardized": float(zmax[k]), "measurement": names[worst[k]]} for k in range(lam)]
    outliers = [k + 1 for k in range(lam) if zmax[k] > OUTLIER_THRESHOLD]
    # the measured rows less the unknowns the exact F3 rows leave free (n per pose, and the
    # shared ones); every accelerometer row counts: the fit moves f(p) on the sphere ||f|| = g,
    # so the radial component of the reading's noise is never absorbed (module docstring)
    dof = int(meas.sum()) * lam - (problem.ns + n * lam)
    chi2 = float(np.sum(z ** 2))
    p_value = float(scipy.stats.chi2.sf(chi2, dof)) if math.isfinite(chi2) else 0.0
    consistent = bool(p_value >= CONSISTENCY_LEVEL)
    kinds = [kind for kind in ("length", "swivel", "accelerometer", "tension") if kind in rs]

    def _and(items):
        return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]

    if not consistent:
        sd_kind = {kind: float(sd_rows[rs[kind]][0]) for kind in kinds}
        notes.append(f"the residuals are not consistent with the {'declared' if declared else 'default'} noise "
                     f"({', '.join(f'{sd_kind[kd]:g} {_UNITS[kd]}' for kd in kinds)}): chi-square {chi2:.3g} on "
                     f"{dof} degrees of freedom, p = {p_value:.1e}, RMS "
                     f"{_and([f'{rms[RMS_KEYS[kd]]:.2e} {_UNITS[kd]}' for kd in kinds])}; "
                     f"largest at set k = {rows[int(np.argmax(zmax))]['k']} "
                     f"({rows[int(np.argmax(zmax))]['measurement']}, {zmax.max():.3g} sigma)"
                     + ("" if declared else "; the fit is unweighted (Eq. 21 as printed): declare the noise to "
                        "weight it and to test against it"))
    if outliers:
        shown = ", ".join(map(str, outliers[:10])) + (" ..." if len(outliers) > 10 else "")
        notes.append(f"{len(outliers)} set(s) with a residual above {OUTLIER_THRESHOLD:g} sigma: k = {shown}")

    # uncertainty: the covariance under the declared noise or the residuals' noise; the jackknife
    if declared:
        model = noise
    elif default:
        # the noise of each kind that explains the residuals (robust scale of each kind,
        # 1.4826 x median |r|, not inflated by a few outliers), accounting for how the fit
        # absorbs noise and moves it between kinds (uncertainty.noise_from_residuals)
        j = np.arange(problem.m)  # the rows of one set: swivel, length, F3
        sd_s, sd_l = noise_from_residuals(A, B, r, problem.w, [j < n, (j >= n) & (j < 2 * n)])
        model = MeasurementModel(dl_std=float(sd_l), dsigma_std=float(sd_s))
    else:  # the same estimate over the kinds of rows this problem has
        model = _residual_model(problem, A, B, r)
    nan6 = np.full(6, np.nan)
    nan_s = {name: np.full(sl.stop - sl.start, np.nan) for name, sl in ss.items()}
    cov_p0_full = None
    try:
        if default:
            pred = covariance_from_blocks(robot, A, B, p0, model, problem.w, split=problem.split)
        else:
            row_sd = row_noise_std(problem, model, fill_defaults=declared, quantization=False)
            pred = problem_covariance(problem, A, B, s, p0, row_sd)
        d = np.sqrt(np.clip(np.diag(pred.cov_s), 0.0, None))
        p0_std, shared_std, M = pred.std_p0, {name: d[sl] for name, sl in ss.items()}, pred.M
        cov_s, cov_p0_full = pred.cov_s, pred.cov_p0
    except (np.linalg.LinAlgError, ValueError):
        p0_std, shared_std = nan6, nan_s
        M = start_pose_map(robot, p0, split=problem.split) if default else problem_start_map(problem, s, p0)[0]
    p0_cov = p0_std
    # the second-order bias under the same noise, added in quadrature: the reported spread is
    # the root mean square error about the truth (it matters only at a large noise)
    p0_bias, shared_bias = nan6, nan_s
    if identifiable and cov_p0_full is not None:
        try:
            bias_s = second_order_bias(problem, x, A, B, pred.row_std)
            p0_bias, shared_bias = M @ bias_s, {name: bias_s[sl] for name, sl in ss.items()}
        except (np.linalg.LinAlgError, ValueError):
            pass
    try:
        rw = r if problem.w is None else r * problem.w
        ds, dp0 = jackknife(A, B, rw, M)
        f = (lam - 1) / lam
        jk_p0 = np.sqrt(f * np.sum((dp0 - dp0.mean(0)) ** 2, axis=0))
        jk_s = np.sqrt(f * np.sum((ds - ds.mean(0)) ** 2, axis=0))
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
    # sigma0 / l0 without their encoders: not unknowns, their values at p0; their std through it
    derived = {}
    for name, kind in (("sigma0", "swivel"), ("l0", "length")):
        if name not in ss and source != "not identifiable":
            D = _at_p0_jacobian(problem, s, p0, name)  # (n, ns + 6)
            if D is None:
                derived[name] = np.full(n, np.nan)
            elif source == "jackknife":
                dv = np.concatenate([ds, dp0], axis=1) @ D.T
                derived[name] = np.sqrt(f * np.sum((dv - dv.mean(0)) ** 2, axis=0))
            elif cov_p0_full is not None:
                C = np.block([[cov_s, cov_s @ M.T], [M @ cov_s, cov_p0_full]])
                derived[name] = np.sqrt(np.clip(np.einsum("ij,jk,ik->i", D, C, D), 0.0, None))
    sigma0_std = shared_std["sigma0"] if "sigma0" in ss else derived.get("sigma0", np.full(n, np.nan))
    l0_std = shared_std["l0"] if "l0" in ss else derived.get("l0", np.full(n, np.nan))

    # admissibility: tensions of Eq. (12) at p0 and at every solved pose
    st0 = problem.evaluate(np.asarray(p0, float)[None], s)
    T = np.vstack([st0.T if st0 is not None else np.full((1, n), np.nan), st.T])  # (lam + 1, n)
    k, i = np.unravel_index(int(np.nanargmin(T)), T.shape) if np.isfinite(T).any() else (0, 0)
    min_tension = float(T[k, i])
    admissible = bool(np.isfinite(T).all() and min_tension > 0)
    if not admissible:
        where = "at p0" if k == 0 else f"at the pose of set k = {k}"
        notes.append(f"not admissible: cable {i + 1} would have to push {where} (tension {min_tension:.3g} N "
                     "by Eq. (12))")

    return Diagnostics(
        identifiable=identifiable, condition_number=float(ident.condition_number), weakest_parts=parts,
        residual_rms=rms, standardized=standardized, rows=rows, outliers=outliers,
        outlier_threshold=OUTLIER_THRESHOLD, noise=noise, noise_declared=declared, chi2=chi2, dof=dof,
        p_value=p_value, consistent=consistent, p0_std=np.asarray(p0_std), l0_std=np.asarray(l0_std),
        sigma0_std=np.asarray(sigma0_std), uncertainty_source=source, p0_std_covariance=np.asarray(p0_cov),
        p0_std_jackknife=np.asarray(jk_p0), admissible=admissible, min_tension=min_tension,
        min_tension_at=(int(k), int(i) + 1), notes=notes,
        shared_std={name: np.asarray(v) for name, v in shared_std.items()},
        p0_bias=np.asarray(p0_bias),
    )


def _at_p0_jacobian(problem: CalibrationProblem, s, p0, name: str, h: float = 1e-7):
    """(n, ns + 6): d(sigma or l at p0, of the robot corrected by s)/d[s; p0], central differences;
    None where undefined."""
    from ..kinematics import inverse_kinematics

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

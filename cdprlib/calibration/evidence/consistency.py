r"""Are the residuals consistent with the noise? Their size per kind, the outliers, a chi-square test.

The residuals of the solution, unweighted, are standardized by the noise of their kind
(:func:`cdprlib.noise.row_std`: the declared noise, or :data:`cdprlib.noise.DEFAULT_NOISE`
when none is declared; without the quantization term, as the robust losses scale them). A
set k is an *outlier* when one of its measured residuals exceeds :data:`OUTLIER_THRESHOLD`
standard deviations. The chi-square test of the standardized measured rows has
(measured rows) - (free unknowns) degrees of freedom, the free unknowns being the shared
ones (ns) and n per pose (the exact F3 rows fix 6 - n of its 6 coordinates): n (lam - 2)
for the paper's sensors (2n lam measured rows, 2n + n lam free unknowns). The
accelerometer's 3 rows all count here, although they give only 2 independent equations on
the pose (:func:`cdprlib.calibration.layout.equation_count`): f(p) stays on the sphere
||f|| = ||g||, so the fit can absorb the two tangential components of the reading's noise
but never the radial one, which stays in the residual at its full variance (one more
degree of freedom per set; measured: chi-square / dof averages 0.99 over 50 noisy logs
with lengths and accelerometer). Consistent when the p-value is at least
:data:`CONSISTENCY_LEVEL`. Reported, not turned into a failure: a real robot has model
error, and the user must see it.

An unweighted fit (Eq. 21 as printed, the default without a declared noise) minimises a
sum of squares in mixed units (m, rad, N m): it trades the rows of the noisier kind against
the others, and its own residuals are not what a chi-square test of the noise expects
(measured: a clean log at exactly the default noise failed the test with p = 0 and half
of its sets as outliers). The test is then made on the residuals of the fit *weighted* by
the noise it tests against (:func:`noise_weighted_residuals`: one Gauss-Newton step of
the weighted problem from the unweighted solution, with its Jacobian blocks; exact for a
model linear in the unknowns, and the two solutions differ by the size of the noise). The
answer reported stays the unweighted one; the statistic, the per-set rows and the outliers
are those of the weighted fit. The statistic is the weighted fit's minimum, which has the
chi-square distribution whatever the fit that was reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.special

from ...noise import F3_WEIGHT, row_std
from ..blocks import MEASUREMENTS
from ..schur import normal_equations, schur_step

__all__ = ["OUTLIER_THRESHOLD", "CONSISTENCY_LEVEL", "RMS_KEYS", "UNITS", "Consistency", "chi2_tail",
           "consistency", "noise_weighted_residuals"]

#: A set (row k of the log) is an outlier when one of its measured residuals exceeds this
#: many standard deviations of the declared noise.
OUTLIER_THRESHOLD = 4.0

#: The residuals are consistent with the declared noise when the chi-square test's p-value
#: is at least this.
CONSISTENCY_LEVEL = 1e-3


def _rms_key(kind: str, unit: str | None) -> str:
    """The key of a kind's residual RMS: its name and its unit's letters and digits, lower case
    (``length_m``, ``accelerometer_ms2``, ``load_cell_n``); the name alone without a unit."""
    if unit is None:
        return kind
    return kind.replace("-", "_") + "_" + "".join(c for c in unit.lower() if c.isalnum())


#: The units of each measured kind of row, from its block's ``UNIT``
#: (:data:`cdprlib.calibration.blocks.MEASUREMENTS`).
UNITS = {kind: block.UNIT for kind, block in MEASUREMENTS.items() if block.UNIT is not None}
#: The keys of the residual RMS by kind of row (those present): ``swivel_rad``, ``length_m``,
#: ``equilibrium``, ``accelerometer_ms2``, ``tension_n``, ``inclinometer_rad``, ``yaw_rad``,
#: ``load_cell_n``.
RMS_KEYS = {kind: _rms_key(kind, block.UNIT) for kind, block in MEASUREMENTS.items()}


@dataclass(frozen=True)
class Consistency:
    """What :func:`consistency` found.

    Attributes
    ----------
    residual_rms : dict
        RMS of each kind of residual row present, unweighted (:data:`RMS_KEYS`; rad, m, N or
        N m, m/s^2, N).
    standardized : (lam, m) ndarray
        Residuals over the noise's standard deviation of their kind; NaN on the F3 rows.
    rows : list of dict
        One per set k = 1..lam: ``{"k", "max_standardized", "measurement"}`` (the measured
        row with the largest ``|standardized|``, e.g. ``"dl_2"``).
    outliers : list of int
        The sets k whose ``max_standardized`` exceeds :data:`OUTLIER_THRESHOLD`.
    chi2, dof, p_value, consistent : the chi-square test.
    tested : str
        Whose residuals were tested: ``"fit"`` (the fit's own, weighted by the problem) or
        ``"noise-weighted fit"`` (an unweighted fit's, moved to the fit weighted by the noise:
        :func:`noise_weighted_residuals`).
    note : str
        Empty when consistent, else the sentence that says how not.
    """

    residual_rms: dict
    standardized: np.ndarray
    rows: list
    outliers: list
    chi2: float
    dof: int
    p_value: float
    consistent: bool
    tested: str = "fit"
    note: str = ""


def chi2_tail(chi2: float, dof: int) -> float:
    """P(X >= chi2) for X chi-square with ``dof`` degrees of freedom (the regularized upper
    incomplete gamma function, one ``scipy.special`` call); 0 for a non-finite chi2."""
    return float(scipy.special.chdtrc(dof, chi2)) if math.isfinite(chi2) else 0.0


def _and(items):
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def noise_weighted_residuals(r, A, B, w):
    """The residuals of Eq. (21) weighted by ``w``, to first order from a fit with other weights.

    Parameters
    ----------
    r : (lam, m) the residuals of a fit, unweighted.
    A : (lam, m, ns) or (m, ns) broadcastable, B : (lam, m, 6): its Jacobian blocks (22),
        unweighted, at the same point.
    w : (m,) the row weights of the weighted problem (1/std on the measured rows).

    Returns
    -------
    (lam, m) r + A_k ds + B_k dp_k, unweighted, where (ds, dp) is the Gauss-Newton step of
    the weighted problem from the fit (the normal equations by the Schur complement, without
    damping); None when that step is not defined (a singular weighted system).
    """
    wr = w[:, None]
    U, Wt, V, gs, gp = normal_equations(A * wr, B * wr, r * w)
    ds, dp = schur_step(U, Wt, V, gs, gp, 0.0, np.einsum("ii->i", U), np.einsum("kii->ki", V))
    if not (np.isfinite(ds).all() and np.isfinite(dp).all()):
        return None
    return r + A @ ds + np.einsum("kmi,ki->km", B, dp)


def consistency(problem, r, noise, declared: bool, blocks=None, s=None) -> Consistency:
    """The residuals ``r`` (lam, m, unweighted) at the solution of ``problem`` against ``noise``
    (a :class:`cdprlib.noise.MeasurementModel`; ``declared``: the user's, or the default).

    blocks : (A, B) the Jacobian blocks at the solution, weighted as the problem: with them an
        unweighted problem is tested by its noise-weighted fit (module docstring).
    s : (ns,) the shared unknowns at the solution: with a prior on the problem
        (:mod:`cdprlib.calibration.prior`), its whitened rows are part of the MAP's chi-square,
        one degree of freedom each.
    """
    rs, lam, n = problem.row_slices, problem.lam, problem.n
    rms = {RMS_KEYS[kind]: (float(np.sqrt(np.mean(r[:, sl] ** 2))) if sl.stop > sl.start else 0.0)
           for kind, sl in rs.items()}
    meas = np.ones(problem.m, bool)
    meas[rs["equilibrium"]] = False
    sd_rows = row_std(rs, problem.m, noise, quantization=False)  # (m,), by kind of row
    tested = "fit"
    if blocks is not None and problem.w is None and (sd_rows[meas] > 0).all():
        w = np.where(meas, 1.0 / np.where(meas, sd_rows, 1.0), F3_WEIGHT)
        with np.errstate(all="ignore"):
            moved = noise_weighted_residuals(r, blocks[0], blocks[1], w)
        if moved is not None:
            r, tested = moved, "noise-weighted fit"
    sd, rm = sd_rows[meas], r[:, meas]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0, rm / sd, np.where(rm == 0, 0.0, np.inf))
    standardized = np.full_like(r, np.nan)
    standardized[:, meas] = z
    names = [name for name, keep in zip(problem.layout.row_names(), meas) if keep]
    worst = np.argmax(np.abs(z), axis=1)
    zmax = np.abs(z)[np.arange(lam), worst]
    rows = [{"k": k + 1, "max_standardized": float(zmax[k]), "measurement": names[worst[k]]} for k in range(lam)]
    outliers = [k + 1 for k in range(lam) if zmax[k] > OUTLIER_THRESHOLD]
    # the measured rows less the unknowns the exact F3 rows leave free (n per pose, and the
    # shared ones); every accelerometer row counts (module docstring)
    dof = int(meas.sum()) * lam - (problem.ns + n * lam)
    chi2 = float(np.sum(z ** 2))
    if problem.prior is not None and s is not None:
        chi2 += float(np.sum(problem.prior.rows(s) ** 2))
        dof += problem.prior.count
    p_value = chi2_tail(chi2, dof)
    consistent = bool(p_value >= CONSISTENCY_LEVEL)
    note = ""
    if not consistent:
        kinds = [kind for kind in ("length", "swivel", "accelerometer", "tension") if kind in rs]
        sd_kind = {kind: float(sd_rows[rs[kind]][0]) for kind in kinds}
        top = rows[int(np.argmax(zmax))]
        note = (f"the residuals are not consistent with the {'declared' if declared else 'default'} noise "
                f"({', '.join(f'{sd_kind[kd]:g} {UNITS[kd]}' for kd in kinds)}): chi-square {chi2:.3g} on "
                f"{dof} degrees of freedom, p = {p_value:.1e}, RMS "
                f"{_and([f'{rms[RMS_KEYS[kd]]:.2e} {UNITS[kd]}' for kd in kinds])}; "
                f"largest at set k = {top['k']} ({top['measurement']}, {zmax.max():.3g} sigma)"
                + ("" if tested == "fit" else "; tested as the fit weighted by this noise, the answer given "
                   "is the unweighted fit (Eq. 21 as printed)")
                + ("" if declared else ": declare the noise to test against it"))
    return Consistency(residual_rms=rms, standardized=standardized, rows=rows, outliers=outliers, chi2=chi2,
                       dof=dof, p_value=p_value, consistent=consistent, tested=tested, note=note)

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.special

from ...noise import row_std

__all__ = ["OUTLIER_THRESHOLD", "CONSISTENCY_LEVEL", "RMS_KEYS", "UNITS", "Consistency", "chi2_tail",
           "consistency"]

#: A set (row k of the log) is an outlier when one of its measured residuals exceeds this
#: many standard deviations of the declared noise.
OUTLIER_THRESHOLD = 4.0

#: The residuals are consistent with the declared noise when the chi-square test's p-value
#: is at least this.
CONSISTENCY_LEVEL = 1e-3

#: The keys of the residual RMS by kind of row (those present), and the units of each kind.
RMS_KEYS = {"swivel": "swivel_rad", "length": "length_m", "equilibrium": "equilibrium",
            "accelerometer": "accelerometer_ms2", "tension": "tension_n"}
UNITS = {"swivel": "rad", "length": "m", "accelerometer": "m/s^2", "tension": "N"}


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
    note: str = ""


def chi2_tail(chi2: float, dof: int) -> float:
    """P(X >= chi2) for X chi-square with ``dof`` degrees of freedom (the regularized upper
    incomplete gamma function, one ``scipy.special`` call); 0 for a non-finite chi2."""
    return float(scipy.special.chdtrc(dof, chi2)) if math.isfinite(chi2) else 0.0


def _and(items):
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def consistency(problem, r, noise, declared: bool) -> Consistency:
    """The residuals ``r`` (lam, m, unweighted) at the solution of ``problem`` against ``noise``
    (a :class:`cdprlib.noise.MeasurementModel`; ``declared``: the user's, or the default)."""
    rs, lam, n = problem.row_slices, problem.lam, problem.n
    rms = {RMS_KEYS[kind]: (float(np.sqrt(np.mean(r[:, sl] ** 2))) if sl.stop > sl.start else 0.0)
           for kind, sl in rs.items()}
    meas = np.ones(problem.m, bool)
    meas[rs["equilibrium"]] = False
    sd_rows = row_std(rs, problem.m, noise, quantization=False)  # (m,), by kind of row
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
                + ("" if declared else "; the fit is unweighted (Eq. 21 as printed): declare the noise to "
                   "weight it and to test against it"))
    return Consistency(residual_rms=rms, standardized=standardized, rows=rows, outliers=outliers, chi2=chi2,
                       dof=dof, p_value=p_value, consistent=consistent, note=note)

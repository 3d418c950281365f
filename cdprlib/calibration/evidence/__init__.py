"""The evidence for a calibration answer: one module per question, and :func:`diagnose`, which composes them.

* :mod:`.identifiability` - is it identifiable? The one scaled-Schur Lanczos computation
  (:func:`identifiability`), the pre-check before solving (:func:`precheck`), the report
  (:func:`identifiability_report`), and the dense forms :func:`jacobian_spectrum`,
  :func:`conditioning`;
* :mod:`.covariance` - how uncertain? The linearised (sandwich) covariance of the shared
  unknowns and of p0, one path (:func:`problem_covariance`; :func:`predict_covariance` for a
  log of the paper's sensors);
* :mod:`.noise_estimate` - what noise do the residuals show? (:func:`noise_from_residuals`);
* :mod:`.noise_floor` - what noise does the log show by itself, at the poses it repeats?
  (:func:`noise_floor`, :class:`NoiseFloor`);
* :mod:`.bias` - how biased? (:func:`second_order_bias`);
* :mod:`.jackknife` - how much does one set move it? (:func:`jackknife`);
* :mod:`.consistency` - are the residuals consistent with the noise, which sets are outliers?
  (:func:`consistency`);
* :mod:`.admissibility` - is it physical? (:func:`admissibility`);
* :mod:`.plausibility` - is each estimated parameter within its stated range?
  (:func:`implausible_parameters`);
* :mod:`.diagnose` - all of them for a solution (:func:`diagnose`, :class:`Diagnostics`).
"""

from .admissibility import ADMISSIBILITY_Z, Admissibility, admissibility, admissibility_at, tension_std
from .bias import second_order_bias
from .consistency import CONSISTENCY_LEVEL, OUTLIER_THRESHOLD, RMS_KEYS, Consistency, chi2_tail, consistency
from .covariance import (CovariancePrediction, dense_covariance, predict_covariance, problem_covariance,
                         shared_covariance, start_map)
from .diagnose import Diagnostics, diagnose
from .identifiability import (IDENTIFIABILITY_TOL, Identifiability, IdentifiabilityError, IdentifiabilityReport,
                              JacobianSpectrum, conditioning, identifiability, identifiability_report,
                              jacobian_spectrum, precheck, weakest_parts)
from .jackknife import jackknife, jackknife_std
from .noise_estimate import noise_from_residuals, residual_noise, residual_variance_coefficients
from .noise_floor import REPEAT_TOL, NoiseFloor, SensorFloor, noise_floor
from .plausibility import PLAUSIBLE, implausible_parameters, plausible_limits

__all__ = [
    "ADMISSIBILITY_Z", "Admissibility", "admissibility", "admissibility_at", "tension_std", "second_order_bias",
    "CONSISTENCY_LEVEL", "OUTLIER_THRESHOLD", "RMS_KEYS", "Consistency", "chi2_tail", "consistency",
    "CovariancePrediction", "dense_covariance", "predict_covariance", "problem_covariance", "shared_covariance",
    "start_map", "Diagnostics", "diagnose",
    "IDENTIFIABILITY_TOL", "Identifiability", "IdentifiabilityError", "IdentifiabilityReport", "JacobianSpectrum",
    "conditioning", "identifiability", "identifiability_report", "jacobian_spectrum", "precheck", "weakest_parts",
    "jackknife", "jackknife_std", "noise_from_residuals", "residual_noise", "residual_variance_coefficients",
    "REPEAT_TOL", "NoiseFloor", "SensorFloor", "noise_floor",
    "PLAUSIBLE", "implausible_parameters", "plausible_limits",
]

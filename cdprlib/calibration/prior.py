r"""Gaussian priors on the parameter groups: the calibration becomes a MAP estimate.

A group whose parameters the log barely determines (the ``swivel-torque`` group: a constant
misalignment is absorbed by sigma^0) can be given a prior: each of its parameters theta_j
~ N(nominal_j, std_j^2). The fit of Eq. (21) then minimises

.. math:: \tfrac12 \|G(X)\|^2 + \tfrac12 \sum_j \big((\theta_j - \theta^{nom}_j) / \mathrm{std}_j\big)^2,

the residual rows whitened by the noise (the weights of a declared noise, or of the default
one, :data:`cdprlib.noise.DEFAULT_NOISE`: a prior in physical units needs the rows in units
of their noise). The prior rows touch the shared unknowns only, so in the normal equations
of the solver (:func:`cdprlib.calibration.solver.arrow_least_squares`) they add
``information = 1 / std^2`` to the diagonal of U and ``information (s - mean)`` to its
gradient; in the covariance (:func:`cdprlib.calibration.evidence.covariance.shared_covariance`)
they add the same information to S, and, as rows of unit whitened variance, to the middle of
the sandwich.

The default prior of a group is its module's ``PRIOR`` (None: no prior), e.g. 0.03 N m on
each torque of ``swivel-torque``; ``calibrate(prior={group: std})`` sets it, ``{group:
None}`` removes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .blocks import GROUPS

__all__ = ["Prior", "make_prior", "prior_scales", "PRIOR_RANGE"]

#: The accepted range of a prior's standard deviation, in the group's unit (relative, rad, N m).
PRIOR_RANGE = (1e-9, 1e3)


@dataclass(frozen=True)
class Prior:
    """The Gaussian prior on the shared unknowns of a layout.

    Attributes
    ----------
    mean : (ns,) the prior means (the groups' nominal values; 0 where no prior).
    information : (ns,) 1 / std^2 of each shared unknown's prior; 0 where it has none.
    scales : dict group -> std: the groups with a prior.
    """

    mean: np.ndarray
    information: np.ndarray
    scales: dict

    @property
    def weight(self) -> np.ndarray:
        """(ns,) 1 / std (0 where no prior): the weight of the prior rows."""
        return np.sqrt(self.information)

    @property
    def count(self) -> int:
        """The number of prior rows (shared unknowns with a prior)."""
        return int(np.count_nonzero(self.information))

    def rows(self, s) -> np.ndarray:
        """The whitened prior rows (s - mean) / std, (..., ns) (0 where no prior)."""
        return self.weight * (np.asarray(s, float) - self.mean)

    def cost(self, s) -> np.ndarray:
        """0.5 sum_j information_j (s_j - mean_j)^2, (...)."""
        d = np.asarray(s, float) - self.mean
        return 0.5 * np.einsum("...i,i,...i->...", d, self.information, d)

    def gradient(self, s) -> np.ndarray:
        """information (s - mean), (..., ns): the prior's part of J^T G."""
        return self.information * (np.asarray(s, float) - self.mean)

    def variance_ratio(self, cov_s, shared_slices) -> dict:
        """{group: (size,) posterior variance / prior variance} from the covariance cov_s (ns, ns)
        of the MAP estimate: near 1 the prior decides a parameter, near 0 the data do."""
        d = np.diag(np.asarray(cov_s, float))
        return {g: (d[shared_slices[g]] * self.information[shared_slices[g]]).tolist() for g in self.scales}

    def against(self, s, shared_slices, z: float = 2.0) -> list[str]:
        """The groups with an estimate more than ``z`` prior standard deviations from its mean:
        pushed against its prior (the data want more than the prior allows)."""
        r = np.abs(self.rows(s))
        return [g for g in self.scales if (r[shared_slices[g]] > z).any()]

    def to_json(self) -> dict:
        return {"scales": dict(self.scales)}


def prior_scales(estimate, prior=None) -> dict:
    """{group: std} of the groups of ``estimate`` that have a prior: each group's default
    (``PRIOR`` of its module) unless ``prior`` ({group: std or None}) sets it. ValueError for a
    group not estimated, or a std not within :data:`PRIOR_RANGE`."""
    estimate = tuple(estimate)
    given = {} if prior is None else dict(prior)
    for g, v in given.items():
        if g not in GROUPS:
            raise ValueError(f"prior on an unknown parameter group {g!r}: the groups are {', '.join(GROUPS)}")
        if g not in estimate:
            raise ValueError(f"prior on {g!r}, which is not estimated (estimate={list(estimate)})")
        if v is not None:
            lo, hi = PRIOR_RANGE
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise ValueError(f"the prior std of {g!r} must be a number within {lo:g} .. {hi:g} (in "
                                 f"{GROUPS[g].PLAUSIBLE_UNIT}), or None for no prior; got {v!r}")
    out = {}
    for g in estimate:
        v = given[g] if g in given else GROUPS[g].PRIOR
        if v is not None:
            out[g] = float(v)
    return out


def make_prior(layout, prior=None) -> Prior | None:
    """The :class:`Prior` of a :class:`~cdprlib.calibration.layout.Layout` (:func:`prior_scales`),
    or None when no estimated group has one."""
    scales = prior_scales(layout.estimate, prior)
    if not scales:
        return None
    mean = np.zeros(layout.ns)
    info = np.zeros(layout.ns)
    for g, std in scales.items():
        sl = layout.shared_slices[g]
        mean[sl] = GROUPS[g].nominal(layout.n)
        info[sl] = 1.0 / std ** 2
    return Prior(mean=mean, information=info, scales=scales)

r"""Is the answer physical? No cable tension of Eq. (12) at p0 or at a solved pose is negative beyond its uncertainty.

A cable that would have to push is not physical, however small the cost: the tensions that
Eq. (12) implies at the start pose and at every solved pose (N, for the robot file's mass)
must not be negative. But they are computed from estimated poses, and where the robot's
statics barely determine them (J_a of Eq. 12 near singular: on a random 5-cable robot its
smallest singular value was 0.005 m, so that a pose error of a few mm moved a 39 N tension
by over 100 N), a negative value can be the noise of the poses, not a pushing cable. So a
tension is judged with its standard deviation (:func:`tension_std`) under the stated noise
(the declared one, or :data:`cdprlib.noise.DEFAULT_NOISE`: the noise the consistency test
uses, never one inflated by the residuals, or a corrupted log, whose residuals are large,
would make every tension uncertain and every minimum admissible): the answer is not
admissible when some tension is below -:data:`ADMISSIBILITY_Z` standard deviations; a
negative tension within that is said, and the answer kept. Without a standard deviation
(none could be computed) the sign alone decides. A non-admissible answer is no answer when
a cable pushes at p0 or at more than :data:`ISOLATED_SETS` of the measured sets; at fewer
(an isolated set the model does not explain) it is kept, flagged ``inadmissible``.

The tensions' uncertainty
-------------------------
T_k = T(p_k, s): Eq. (12) at pose p_k of the robot corrected by the shared unknowns s (it
depends on s only through the estimated parameter groups). Linearised, delta T_k = D_k
delta p_k + E_k delta s with D_k = dT/dp_k, E_k = dT/ds (central differences). The solution
of the arrow-structured least squares (the notation of
:mod:`cdprlib.calibration.evidence.covariance`: weighted blocks A_k, B_k, row noise e_k with
covariance C_k, the information S and the sandwich cov(s))
moves as delta p_k = B_k^+ (e_k - A_k delta s), so that with U_k = D_k B_k^+ and
H_k = E_k - U_k A_k

.. math:: \delta T_k = U_k e_k + H_k \delta s, \qquad
          \mathrm{cov}(e_k, \delta s) = C_k Q_k A_k S^{-1},

.. math:: \mathrm{var}(T_k) = \mathrm{diag}\big(U_k C_k U_k^T + H_k\, \mathrm{cov}(s)\, H_k^T
          + 2\, U_k C_k Q_k A_k S^{-1} H_k^T\big).

At p0, delta p0 = M delta s + G e0 (:func:`~cdprlib.calibration.evidence.start_map`): var(T_0) = diag((D_0 M +
E_0) cov(s) (D_0 M + E_0)^T + D_0 cov_start D_0^T).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ...noise import DEFAULT_NOISE, row_std
from .covariance import problem_covariance, project_out

__all__ = ["ADMISSIBILITY_Z", "ISOLATED_SETS", "Admissibility", "admissibility", "tension_jacobians", "tension_std", "admissibility_at"]

#: A tension is negative beyond its uncertainty below -ADMISSIBILITY_Z standard deviations.
ADMISSIBILITY_Z = 3.0
#: The share of the measured sets (at least one set) at which a cable may have to push while
#: the answer is kept, flagged (exit 3), when p0's own tensions are admissible: an isolated
#: set that the model does not explain (on the lab's real 27-set run of 2025, 1 set, at the
#: symmetric centre of the workspace where Eq. (12) is ill-conditioned), not a fit that is
#: not physical as a whole (a dead winch encoder: 8 of 60 sets, p0 1.1 m off: no answer).
ISOLATED_SETS = 0.05
#: The central-difference steps of dT/dp (m, rad) and dT/ds.
_H = 1e-6


@dataclass(frozen=True)
class Admissibility:
    """What :func:`admissibility` found.

    admissible : bool; min_tension : the smallest tension, N; min_tension_at : ``(k, cable)``,
    1-based cable, k = 0 for p0; min_tension_std : its standard deviation, N (NaN when not
    computed); note : empty when every tension is positive, else the sentence that says where
    (and, for an admissible answer, that the negative tension is within its uncertainty);
    kept : whether the answer is kept: the tensions at p0 itself admissible and a cable
    pushing at no more than :data:`ISOLATED_SETS` of the measured sets (such an answer is
    flagged ``inadmissible``: the model and those sets disagree); ``at_p0`` is its former,
    deprecated name.
    """

    admissible: bool
    min_tension: float
    min_tension_at: tuple
    note: str = ""
    min_tension_std: float = float("nan")
    kept: bool = True

    @property
    def at_p0(self) -> bool:
        """Deprecated name of ``kept`` (a DeprecationWarning)."""
        warnings.warn("Admissibility.at_p0 is deprecated: it is named kept", DeprecationWarning, stacklevel=2)
        return self.kept


def _tensions(problem, P, s):
    """(B, n) Eq. (12) at the poses P (B, 6) for the shared unknowns s; None where undefined."""
    st = problem.evaluate(np.asarray(P, float), s)
    return None if st is None else np.asarray(st.T, float)


def tension_jacobians(problem, P, s):
    """(D (B, n, 6), E (B, n, ns)): dT/dp and dT/ds at the poses P (B, 6), central differences."""
    P = np.asarray(P, float)
    s = np.asarray(s, float)
    n, ns = problem.n, s.size
    D = np.empty((P.shape[0], n, 6))
    E = np.empty((P.shape[0], n, ns))
    for j in range(6):
        dP = np.zeros(6)
        dP[j] = _H
        tp, tm = _tensions(problem, P + dP, s), _tensions(problem, P - dP, s)
        if tp is None or tm is None:
            raise ValueError("Eq. (12) is not defined next to a pose")
        D[:, :, j] = (tp - tm) / (2 * _H)
    for j in range(ns):
        ds = np.zeros(ns)
        ds[j] = _H
        tp, tm = _tensions(problem, P, s + ds), _tensions(problem, P, s - ds)
        if tp is None or tm is None:
            raise ValueError("Eq. (12) is not defined next to the shared unknowns")
        E[:, :, j] = (tp - tm) / (2 * _H)
    return D, E


def tension_std(problem, s, P, p0, A, B, noise=None) -> np.ndarray:
    """(lam + 1, n) standard deviations of the tensions of Eq. (12), N: row 0 at p0 (6,), rows
    1..lam at the solved poses P (lam, 6) (module docstring).

    A (lam, m, ns), B (lam, m, 6) : the weighted blocks of Eq. (22) at the solution;
    noise : the declared MeasurementModel, or None for :data:`cdprlib.noise.DEFAULT_NOISE`
    (the covariance of :func:`~cdprlib.calibration.evidence.problem_covariance` under it).
    ValueError / LinAlgError where a part is not defined.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    declared = noise is not None
    sd = row_std(problem.row_slices, problem.m, noise if declared else DEFAULT_NOISE, fill=declared)
    pred = problem_covariance(problem, A, B, s, p0, sd)
    D, E = tension_jacobians(problem, np.vstack([np.asarray(p0, float)[None], np.asarray(P, float)]), s)
    D0, E0, D, E = D[0], E[0], D[1:], E[1:]
    C = np.asarray(pred.row_std, float) ** 2  # (lam, m)
    U = D @ np.linalg.pinv(B)  # (lam, n, m): D_k B_k^+
    H = E - U @ A  # (lam, n, ns)
    Sinv = np.linalg.inv(pred.S)
    QA = project_out(B, A)  # (lam, m, ns)
    var = (np.einsum("knm,km,knm->kn", U, C, U) + np.einsum("kni,ij,knj->kn", H, pred.cov_s, H)
           + 2.0 * np.einsum("knm,km,kmi,ij,knj->kn", U, C, QA, Sinv, H))
    H0 = D0 @ pred.M + E0  # (n, ns)
    var0 = np.einsum("ni,ij,nj->n", H0, pred.cov_s, H0)
    if pred.cov_start is not None:
        var0 = var0 + np.einsum("ni,ij,nj->n", D0, pred.cov_start, D0)
    return np.sqrt(np.clip(np.vstack([var0[None], var]), 0.0, None))


def admissibility(problem, s, p0, st, T_std=None) -> Admissibility:
    """The tensions at p0 (6,) and at the poses of ``st`` (the solution's PoseState), for the
    shared unknowns s of ``problem`` (the robot corrected by the estimated groups), judged with
    their standard deviations ``T_std`` (lam + 1, n) (:func:`tension_std`; None: the sign alone)."""
    n = problem.n
    st0 = problem.evaluate(np.asarray(p0, float)[None], s)
    T = np.vstack([st0.T if st0 is not None else np.full((1, n), np.nan), st.T])  # (lam + 1, n)
    sd = np.full(T.shape, np.nan) if T_std is None else np.asarray(T_std, float)
    finite = bool(np.isfinite(T).all())
    # beyond its uncertainty: below -z sd (a tension without a standard deviation: below 0)
    margin = np.where(np.isfinite(sd), T + ADMISSIBILITY_Z * sd, T)
    k, i = np.unravel_index(int(np.nanargmin(T)), T.shape) if np.isfinite(T).any() else (0, 0)
    if finite and (margin < 0).any():  # name the tension most significantly negative
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(np.isfinite(sd) & (sd > 0), T / sd, np.where(T < 0, -np.inf, np.inf))
        k, i = np.unravel_index(int(np.argmin(z)), T.shape)
    min_tension, min_sd = float(T[k, i]), float(sd[k, i])
    admissible = finite and not (margin < 0).any()
    bad_sets = int((margin[1:] < 0).any(axis=1).sum())
    kept = finite and not (margin[0] < 0).any() and bad_sets <= max(1, int(ISOLATED_SETS * (T.shape[0] - 1)))
    where = "at p0" if k == 0 else f"at the pose of set k = {k}"
    spread = f" +- {min_sd:.3g}" if np.isfinite(min_sd) else ""
    note = ""
    if not kept:
        many = f" (a cable pushes at {bad_sets} of the measured sets)" if bad_sets > 1 or (k == 0 and bad_sets) else ""
        note = (f"not admissible: cable {i + 1} would have to push {where}{many} (tension {min_tension:.3g}{spread} "
                "N by Eq. (12)): a slack cable, or the wrong minimum; no answer")
    elif not admissible:
        sets = sorted({int(x) for x in np.flatnonzero((margin < 0).any(axis=1))})
        note = (f"not admissible at {len(sets)} measured set(s) k = {', '.join(map(str, sets))}: cable {i + 1} "
                f"would have to push {where} (tension {min_tension:.3g}{spread} N by Eq. (12)), while p0's tensions "
                "are admissible: the model and those sets disagree (an unsettled or slack set, a model error) or "
                "the minimum is wrong; the answer is kept, flagged")
    elif min_tension <= 0:
        note = (f"cable {i + 1}'s tension {where} is {min_tension:.3g}{spread} N by Eq. (12), negative but within "
                f"{ADMISSIBILITY_Z:g} standard deviations of zero: the poses do not determine it, so it is no "
                "evidence of a pushing cable")
    return Admissibility(admissible=admissible, min_tension=min_tension, min_tension_at=(int(k), int(i) + 1),
                         note=note, min_tension_std=min_sd, kept=kept)


def admissibility_at(problem, x, p0, noise=None) -> Admissibility:
    """:func:`admissibility` of a point X (ns + 6 lam,) of ``problem`` with its start pose p0
    (6,), the tensions' standard deviations under ``noise`` (a MeasurementModel; None: the
    default noise, :data:`cdprlib.noise.DEFAULT_NOISE`) computed here from the problem's
    Jacobian at X (the tension-free search judges its minima so; the calibration's answer is
    judged in :func:`~cdprlib.calibration.evidence.diagnose`, under the same rule)."""
    s, P = problem.split_x(np.asarray(x, float))
    st = problem.evaluate(P, s)
    if st is None:
        return Admissibility(admissible=False, min_tension=float("nan"), min_tension_at=(0, 1),
                             note="not admissible: the model is not defined at the poses; no answer")
    T_std = None
    try:
        A, B = problem.pattern.blocks(problem.jacobian(np.asarray(x, float)))
        T_std = tension_std(problem, s, P, p0, A, B, noise)
    except (np.linalg.LinAlgError, ValueError):
        T_std = None
    return admissibility(problem, s, p0, st, T_std)

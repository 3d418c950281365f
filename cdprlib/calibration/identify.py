r"""Before solving: can this choice of sensors and parameter groups be estimated from this log?

Two checks, in order (:func:`precheck`, which :func:`cdprlib.calibration.calibrate` runs
whenever the sensors or the estimated groups differ from the paper's):

1. The count (:func:`cdprlib.calibration.sensors.equation_count`): Eq. (21) needs at least
   as many independent equations as unknowns. Lengths only, or swivel angles only, with the
   equilibrium condition give 6 equations per set for the 6 pose unknowns of that set, so
   6 lam equations for 6 lam + n unknowns: never identifiable, whatever lam.
2. The Jacobian (22) at the guess (:func:`identifiability_report`): its columns scaled to
   unit 2-norm (the scaling of the solvers' damping), the singular values of the shared
   unknowns once the poses are eliminated (the square roots of the eigenvalues of the
   Schur complement S = U - sum_k W_k V_k^{-1} W_k^T of the scaled J^T J, relative to the
   largest singular value of the scaled J), the condition number, and the standard
   deviation of every shared unknown predicted under the declared noise (the sandwich
   covariance of :func:`cdprlib.uncertainty.shared_covariance`; without a declared noise,
   :data:`cdprlib.calibration.diagnostics.DEFAULT_NOISE` and :data:`DEFAULT_SENSOR_STD`).
   A smallest relative singular value below
   :data:`cdprlib.calibration.diagnostics.IDENTIFIABILITY_TOL` is refused, naming the
   unknowns that make up the undetermined direction.

The same report at the solution gives the result's standard deviations of the estimated
parameters (``CalibrationResult.parameters_std``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import CalibrationProblem
from .sensors import IdentifiabilityError, count_sentence, equation_count

__all__ = ["DEFAULT_SENSOR_STD", "IdentifiabilityReport", "row_noise_std", "sensor_weights",
           "identifiability_report", "precheck"]

#: The noise assumed for the accelerometer (m/s^2, about 1 mrad of tilt) and the tension
#: rows (N) when none is declared (``noise=`` without ``acc_std`` / ``tension_std``, or no noise).
DEFAULT_SENSOR_STD = {"accelerometer": 1e-2, "tension": 0.5}


def row_noise_std(problem: CalibrationProblem, noise=None, fill_defaults: bool = True,
                  quantization: bool = True) -> np.ndarray:
    """(m,) noise standard deviation of each residual row of a set (0 on the exact F3 rows).

    noise : a :class:`cdprlib.acquisition.MeasurementModel` (``dsigma_std`` rad, ``dl_std``
    m, ``acc_std`` m/s^2, ``tension_std`` N), or None for the defaults
    (:data:`~cdprlib.calibration.diagnostics.DEFAULT_NOISE`, :data:`DEFAULT_SENSOR_STD`);
    with ``fill_defaults`` (or no noise) a zero std of the accelerometer or tension is
    replaced by the default. ``quantization``: with ``noise.quantize``, the swivel and
    length rows include the encoders' quantization variance
    (:func:`cdprlib.uncertainty.residual_noise_std`); without it they are ``dsigma_std`` and
    ``dl_std`` alone (what the residuals are standardized and the robust losses scaled by).
    """
    from ..uncertainty import residual_noise_std
    from .diagnostics import DEFAULT_NOISE

    model = DEFAULT_NOISE if noise is None else noise
    n, rs = problem.n, problem.row_slices
    if quantization:
        base = residual_noise_std(model, n)  # [sigma (n), l (n), F3 (6 - n)]
        sd_swivel, sd_length = base[:n], base[n:2 * n]
    else:
        sd_swivel, sd_length = model.dsigma_std, model.dl_std
    sd = np.zeros(problem.m)
    if "swivel" in rs:
        sd[rs["swivel"]] = sd_swivel
    if "length" in rs:
        sd[rs["length"]] = sd_length
    for name, attr in (("accelerometer", "acc_std"), ("tension", "tension_std")):
        if name in rs:
            v = float(getattr(model, attr))
            sd[rs[name]] = DEFAULT_SENSOR_STD[name] if (v == 0 and (noise is None or fill_defaults)) else v
    return sd


def sensor_weights(problem: CalibrationProblem, noise) -> np.ndarray:
    """(m,) row weights for ``noise``: 1/std on the measured rows, F3_WEIGHT on the F3 rows
    (:func:`cdprlib.uncertainty.measurement_weights` generalized to any sensors)."""
    from ..uncertainty import F3_WEIGHT

    sd = row_noise_std(problem, noise, fill_defaults=False)
    eq = np.zeros(problem.m, bool)
    eq[problem.row_slices["equilibrium"]] = True
    bad = ~eq & ~(sd > 0)
    if bad.any():
        kind = next(k for k, sl in problem.row_slices.items() if bad[sl].any())
        raise ValueError(f"measurement weights need a nonzero noise on every measured row: the {kind!r} rows have "
                         "none (declare dsigma_std, dl_std, acc_std, tension_std as used)")
    w = np.where(eq, F3_WEIGHT, 1.0 / np.where(sd > 0, sd, 1.0))
    return w


@dataclass(frozen=True)
class IdentifiabilityReport:
    """What :func:`identifiability_report` found (see the module docstring).

    Attributes
    ----------
    sensors, estimate : tuple of str
    count : dict, :func:`cdprlib.calibration.sensors.equation_count`.
    identifiable : bool
    smallest : float
        Smallest singular value of the column-scaled Jacobian (22) relative to the largest.
    condition_number : float
    shared_singular_values : (ns,) ndarray
        Singular values of the shared unknowns once the poses are eliminated (scaled,
        relative to the largest of the scaled J), ascending.
    weakest : dict
        Shares of the weakest shared direction by unknown: ``{"sigma0", "l0", <group>}`` (sum 1).
    std : dict
        Predicted standard deviation of each shared unknown (name -> (size,) array; NaN when
        not identifiable), under ``noise_source``.
    noise_source : str
        ``"declared noise"`` or ``"default noise"``.
    reason : str
        Empty when identifiable, else why not.
    """

    sensors: tuple
    estimate: tuple
    count: dict
    identifiable: bool
    smallest: float
    condition_number: float
    shared_singular_values: np.ndarray
    weakest: dict
    std: dict
    noise_source: str
    reason: str = ""

    def to_json(self) -> dict:
        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        return {"sensors": list(self.sensors), "estimate": list(self.estimate),
                "count": {k: v for k, v in self.count.items()}, "identifiable": bool(self.identifiable),
                "smallest": num(self.smallest), "condition_number": num(self.condition_number),
                "shared_singular_values": [num(v) for v in self.shared_singular_values],
                "weakest": {k: num(v) for k, v in self.weakest.items()},
                "std": {k: [num(x) for x in np.ravel(v)] for k, v in self.std.items()},
                "noise_source": self.noise_source, "reason": self.reason}


def identifiability_report(problem: CalibrationProblem, x, noise=None, blocks=None) -> IdentifiabilityReport:
    """The identifiability of ``problem`` at x (ns + 6 lam,) (module docstring).

    blocks : optional (A, B), the weighted blocks of Eq. (22) at x (computed when omitted).
    """
    import scipy.sparse.linalg as sla

    from ..uncertainty import shared_covariance
    from .diagnostics import IDENTIFIABILITY_TOL

    count = equation_count(problem.n, problem.lam, problem.sensors, problem.estimate)
    A, B = problem.blocks(x) if blocks is None else blocks
    ns, names = problem.ns, list(problem.shared_slices)
    dA = np.sqrt(np.einsum("kmi,kmi->i", A, A))
    dB = np.sqrt(np.einsum("kmi,kmi->ki", B, B))
    nan_std = {k: np.full(sl.stop - sl.start, np.nan) for k, sl in problem.shared_slices.items()}
    src = "default noise" if noise is None else "declared noise"

    def shares(v):
        v = np.asarray(v, float)
        tot = float(v @ v) or 1.0
        return {k: float(v[sl] @ v[sl]) / tot for k, sl in problem.shared_slices.items()}

    def refuse(reason, smallest=0.0, sv=np.zeros(0), weakest=None):
        return IdentifiabilityReport(problem.sensors, problem.estimate, count, False, smallest, math.inf,
                                     sv, weakest or {}, nan_std, src, reason)

    if not count["enough"]:
        return refuse(count_sentence(problem.n, problem.lam, problem.sensors, problem.estimate))
    if (dA <= 1e-300).any():
        j = int(np.argmax(dA <= 1e-300))
        name = next(k for k, sl in problem.shared_slices.items() if sl.start <= j < sl.stop)
        v = np.zeros(ns)
        v[j] = 1.0
        return refuse(f"not identifiable: the log does not depend on {name} (component "
                      f"{j - problem.shared_slices[name].start + 1}): its Jacobian column is zero", weakest=shares(v))
    if (dB <= 1e-300).any():
        return refuse("not identifiable: a pose coordinate does not enter the residual")
    As, Bs = A / dA, B / dB[:, None, :]
    V = np.swapaxes(Bs, 1, 2) @ Bs
    W = np.swapaxes(Bs, 1, 2) @ As
    U = np.einsum("kmi,kmj->ij", As, As)
    try:
        S = U - np.einsum("kji,kjl->il", W, np.linalg.solve(V, W))
        S = 0.5 * (S + S.T)
        ev, vec = np.linalg.eigh(S)
    except np.linalg.LinAlgError:
        return refuse("not identifiable: a pose is not determined by its own rows")
    J = problem.assemble(As, Bs)
    smax = float(sla.svds(J, k=1, return_singular_vectors=False, random_state=0)[0])
    sv = np.sqrt(np.clip(ev, 0.0, None)) / smax
    smallest = float(sv[0])
    if ev[0] > 1e-14 * ev[-1]:  # the smallest of the whole scaled J: Lanczos on (J^T J)^{-1} by the Schur elimination
        lam = problem.lam
        Vinv = np.linalg.inv(V)
        VW = Vinv @ W
        Sinv = np.linalg.inv(S)

        def solve(b):
            bs, bp = b[:ns], b[ns:].reshape(lam, 6)
            z = np.einsum("kij,kj->ki", Vinv, bp)
            xs = Sinv @ (bs - np.einsum("kji,kj->i", W, z))
            return np.concatenate([xs, (z - np.einsum("kij,j->ki", VW, xs)).ravel()])

        size = ns + 6 * lam
        inv = sla.LinearOperator((size, size), matvec=solve, dtype=float)
        mu = float(sla.eigsh(inv, k=1, which="LA", v0=np.ones(size) / math.sqrt(size), tol=1e-8,
                             return_eigenvectors=False)[0])
        smallest = min(smallest, 1.0 / math.sqrt(mu) / smax)
    weakest = shares(vec[:, 0] / dA)
    if not smallest >= IDENTIFIABILITY_TOL:
        top = ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(weakest.items(), key=lambda kv: -kv[1])
                        if v >= 0.05)
        reason = (f"not identifiable from this log: the smallest scaled singular value of the Jacobian (22) is "
                  f"{smallest:.1e} of the largest (condition number {1 / smallest if smallest > 0 else math.inf:.2e}, "
                  f"above the limit {1 / IDENTIFIABILITY_TOL:.0e}); the undetermined direction of the shared "
                  f"unknowns is made of {top}")
        return refuse(reason, smallest, sv, weakest)
    wrow = np.ones((problem.lam, problem.m)) if problem.w is None else problem.w
    row_std = wrow * row_noise_std(problem, noise)[None, :]
    try:
        cov, _ = shared_covariance(A, B, row_std)
        d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        std = {k: d[sl] for k, sl in problem.shared_slices.items()}
    except (np.linalg.LinAlgError, ValueError):
        std = nan_std
    return IdentifiabilityReport(problem.sensors, problem.estimate, count, True, smallest,
                                 1.0 / smallest, sv, weakest, std, src)


def precheck(problem: CalibrationProblem, x, noise=None) -> IdentifiabilityReport:
    """The count, then :func:`identifiability_report` at the guess x; raises
    :class:`~cdprlib.calibration.sensors.IdentifiabilityError` with the reason when the choice
    cannot be estimated, else returns the report."""
    count = equation_count(problem.n, problem.lam, problem.sensors, problem.estimate)
    if not count["enough"]:
        raise IdentifiabilityError(count_sentence(problem.n, problem.lam, problem.sensors, problem.estimate))
    try:
        report = identifiability_report(problem, x, noise)
    except ValueError as exc:
        raise IdentifiabilityError(f"the Jacobian (22) is not defined at the guess: {exc}") from None
    if not report.identifiable:
        raise IdentifiabilityError(report.reason, report)
    return report

r"""Is the answer identifiable? The one scaled-Schur Lanczos computation, the pre-check, and two dense forms.

The identifiability of a calibration is the conditioning of its Jacobian (22) with its
columns scaled to unit 2-norm (the scaling of the solvers' damping): :func:`identifiability`
gives the smallest singular value relative to the largest, the condition number, the
weakest direction and its parts, and the singular values of the shared unknowns once the
poses are eliminated (the square roots of the eigenvalues of the Schur complement
S = U - sum_k W_k V_k^{-1} W_k^T of the scaled J^T J), in O(lam) work (Lanczos iterations on
J^T J and on its inverse applied by the Schur elimination). Below
:data:`IDENTIFIABILITY_TOL` the problem is not identifiable: some combination of the
unknowns is not determined by the log (e.g. when every increment is zero).

Before solving (:func:`precheck`, for sensors or groups other than the paper's):

1. the count (:func:`cdprlib.calibration.layout.equation_count`): Eq. (21) needs at least
   as many independent equations as unknowns. Lengths only, or swivel angles only, with the
   equilibrium condition give 6 equations per set for the 6 pose unknowns of that set, so
   6 lam equations for 6 lam + n unknowns: never identifiable, whatever lam;
2. the Jacobian at the guess (:func:`identifiability_report`): :func:`identifiability`, and
   the standard deviation of every shared unknown predicted under the declared noise (the
   sandwich covariance of :func:`cdprlib.calibration.evidence.covariance.shared_covariance`;
   without a declared noise, :data:`cdprlib.noise.DEFAULT_NOISE`). A smallest relative
   singular value below the limit is refused, naming the unknowns that make up the
   undetermined direction. The same report at the solution is part of the evidence.

The dense forms, for small problems and as references: :func:`jacobian_spectrum` (the full
SVD of J, and the eigen-decomposition of S) and :func:`conditioning` (the unit-free
condition number of the column-equilibrated unweighted J and the predicted spread of p0:
the metric of the pulley-orientation designs).

References: [IMC19]_, Sec. 5.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as sla

from ...io.logs import MeasurementLog
from ...noise import MeasurementModel, row_std
from ..layout import count_sentence, equation_count
from ..problem import CalibrationProblem
from ..start_pose import start_pose
from .covariance import predict_covariance, project_out, shared_covariance

__all__ = ["IDENTIFIABILITY_TOL", "Identifiability", "weakest_parts", "identifiability", "IdentifiabilityError",
           "IdentifiabilityReport", "identifiability_report", "precheck", "JacobianSpectrum", "jacobian_spectrum",
           "conditioning"]

#: Smallest singular value of the column-scaled Jacobian (22), relative to the largest,
#: below which the problem is not identifiable (a condition number above 1e6). The paper's
#: case at lam = 60 has 2e-3 (condition number 510). The estimate goes through J^T J
#: (:func:`identifiability`), which resolves singular values down to about sqrt(eps) =
#: 1.5e-8 of the largest: a log with no increments, whose n directions are undetermined,
#: shows up near 1e-8, so the threshold sits two decades above that.
IDENTIFIABILITY_TOL = 1e-6


@dataclass(frozen=True)
class Identifiability:
    """The extreme singular values of the column-scaled Jacobian (22), from its blocks.

    Attributes
    ----------
    smallest : float
        The smallest singular value relative to the largest (1 / condition_number), of
        J D^{-1} with D the column 2-norms (the scaling of the solvers' damping).
    condition_number : float
        Largest / smallest singular value (inf when a column or a pose block is zero).
    weakest : (ns + 6 lam,) ndarray
        Unit right singular vector of the smallest singular value, in the scaled unknowns.
    weakest_parts : dict
        Fractions of ``|weakest|^2`` in each group of shared unknowns (``sigma0``, ``l0`` by
        default), ``positions``, ``angles`` (sum 1), ``pose_k`` (1-based set holding the
        largest share) and ``pose_k_share`` (:func:`weakest_parts`).
    largest : float
        The largest singular value of the scaled J (NaN when a column is zero).
    shared_singular_values : (ns,) ndarray
        The singular values of the shared unknowns once the poses are eliminated (square
        roots of the eigenvalues of the scaled Schur complement S), relative to ``largest``,
        ascending (empty when not computed).
    shared_weakest : (ns,) ndarray
        The unit eigenvector of S of the smallest one, in the scaled shared unknowns.
    """

    smallest: float
    condition_number: float
    weakest: np.ndarray
    weakest_parts: dict
    largest: float = math.nan
    shared_singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shared_weakest: np.ndarray = field(default_factory=lambda: np.zeros(0))


def weakest_parts(v: np.ndarray, ns: int, shared: dict | None = None) -> dict:
    """Shares of ``|v|^2`` (v: (ns + 6 lam,)) in each group of shared unknowns (``shared``: name ->
    slice of the ns shared unknowns; default ``sigma0`` the first ns // 2 and ``l0`` the rest),
    in the pose positions and angles, and ``pose_k`` (1-based set holding the largest share)
    with ``pose_k_share``."""
    if shared is None:
        shared = {"sigma0": slice(0, ns // 2), "l0": slice(ns // 2, ns)}
    P = v[ns:].reshape(-1, 6)
    share = np.sum(P ** 2, axis=1)
    out = {name: float(v[sl] @ v[sl]) for name, sl in shared.items()}
    out.update(positions=float(np.sum(P[:, :3] ** 2)), angles=float(np.sum(P[:, 3:] ** 2)),
               pose_k=int(np.argmax(share)) + 1 if share.size else 0,
               pose_k_share=float(share.max()) if share.size else 0.0)
    return out


def _lanczos_largest(As, Bs, ev_V, V, Ls=None) -> float:
    """The largest eigenvalue of the scaled J^T J (Lanczos on the operator J^T J); ``Ls`` (ns,):
    the scaled information of a prior on s, added to the diagonal of its block."""
    lam, m, ns = As.shape
    size = ns + 6 * lam

    def matvec(x):
        x = np.asarray(x, dtype=float).ravel()
        xs, xp = x[:ns], x[ns:].reshape(lam, 6)
        y = np.einsum("kmi,i->km", As, xs) + np.einsum("kmj,kj->km", Bs, xp)  # J x
        ys = np.einsum("kmi,km->i", As, y)
        if Ls is not None:
            ys = ys + Ls * xs
        return np.concatenate([ys, np.einsum("kmj,km->kj", Bs, y).ravel()])

    op = sla.LinearOperator((size, size), matvec=matvec, dtype=float)
    v0 = np.ones(size) / math.sqrt(size)
    # the largest eigenvalue is that of the stiffest pose block or just above it (the
    # coupling through s is weak): starting there, Lanczos needs about 100 products at
    # lam = 10,002 instead of about 1,500 from a flat start (7 s)
    k_top = int(np.argmax(ev_V[:, -1]))
    v_top = np.zeros(size)
    v_top[ns + 6 * k_top: ns + 6 * k_top + 6] = np.linalg.eigh(V[k_top])[1][:, -1]
    return float(sla.eigsh(op, k=1, which="LA", v0=v_top + 1e-3 * v0, return_eigenvectors=False, tol=1e-6)[0])


def _lanczos_smallest(W, Vinv, VW, Sinv) -> tuple[float, np.ndarray]:
    """The smallest eigenvalue of the scaled J^T J and its unit eigenvector (Lanczos on the
    inverse, applied by the Schur elimination of the calibration solver)."""
    lam, _, ns = W.shape
    size = ns + 6 * lam

    def solve(b):  # (J^T J)^{-1} b by the Schur elimination
        b = np.asarray(b, dtype=float).ravel()
        bs, bp = b[:ns], b[ns:].reshape(lam, 6)
        z = np.einsum("kij,kj->ki", Vinv, bp)
        xs = Sinv @ (bs - np.einsum("kji,kj->i", W, z))
        xp = z - np.einsum("kij,j->ki", VW, xs)
        return np.concatenate([xs, xp.ravel()])

    inv = sla.LinearOperator((size, size), matvec=solve, dtype=float)
    mu, vec = sla.eigsh(inv, k=1, which="LA", v0=np.ones(size) / math.sqrt(size), tol=1e-8)
    return 1.0 / float(mu[0]), vec[:, 0] / np.linalg.norm(vec[:, 0])


def identifiability(A, B, shared: dict | None = None, prior_information=None) -> Identifiability:
    """Condition of the column-scaled Jacobian (22) from its blocks, without forming it.

    A (lam, m, ns), B (lam, m, 6): the (weighted) blocks. ``shared``: the groups of the ns
    shared unknowns (name -> slice, ``CalibrationProblem.shared_slices``) that
    ``weakest_parts`` names; default sigma^0, l^0 (ns = 2n). J^T J is arrow-structured, so its
    inverse is applied by the Schur elimination of the calibration solver (one batched 6 x 6
    solve and one ns x ns solve); the largest eigenvalue of J^T J and the largest of its
    inverse come from Lanczos iterations (``scipy.sparse.linalg.eigsh``) on those
    operators. O(lam) work, a few milliseconds at lam = 60, where a dense SVD
    (:func:`jacobian_spectrum`) takes tens. A zero column, a singular pose block or a
    singular Schur complement is reported as an infinite condition number with the
    direction that causes it.

    prior_information : optional (ns,), the information 1 / std^2 of a Gaussian prior on s
    (:class:`cdprlib.calibration.prior.Prior`): its rows, whitened, are part of J (the MAP's
    conditioning); without it, the data's alone.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, ns = A.shape
    size = ns + 6 * lam
    info = np.zeros(ns) if prior_information is None else np.asarray(prior_information, float)
    dA = np.sqrt(np.einsum("kmi,kmi->i", A, A) + info)
    dB = np.sqrt(np.einsum("kmi,kmi->ki", B, B))
    scale = np.concatenate([dA, dB.ravel()])
    tiny = scale <= 1e-300
    if tiny.any():
        v = np.zeros(size)
        v[int(np.argmax(tiny))] = 1.0
        return Identifiability(0.0, math.inf, v, weakest_parts(v, ns, shared))
    As, Bs = A / dA, B / dB[:, None, :]
    V = np.swapaxes(Bs, 1, 2) @ Bs  # (lam, 6, 6)
    W = np.swapaxes(Bs, 1, 2) @ As  # (lam, 6, ns)
    U = np.einsum("kmi,kmj->ij", As, As)
    Ls = None
    if prior_information is not None:
        Ls = info / dA ** 2
        U = U + np.diag(Ls)
    ev_V = np.linalg.eigvalsh(V)  # (lam, 6) ascending
    lmax = _lanczos_largest(As, Bs, ev_V, V, Ls)
    largest = math.sqrt(lmax)
    if (ev_V[:, 0] <= 1e-14 * ev_V[:, -1]).any():  # a pose not determined by its own rows
        k = int(np.argmin(ev_V[:, 0] / ev_V[:, -1]))
        w, vec = np.linalg.eigh(V[k])
        v = np.zeros(size)
        v[ns + 6 * k: ns + 6 * k + 6] = vec[:, 0]
        return Identifiability(0.0, math.inf, v, weakest_parts(v, ns, shared), largest)
    Vinv = np.linalg.inv(V)
    VW = Vinv @ W  # (lam, 6, ns)
    S = U - np.einsum("kji,kjl->il", W, VW)
    S = 0.5 * (S + S.T)
    ev_S, vec_S = np.linalg.eigh(S)
    sv = np.sqrt(np.clip(ev_S, 0.0, None)) / largest
    try:
        # numerically singular (its smallest eigenvalue can come out <= 0 by roundoff: the
        # Lanczos iteration on its inverse below would then miss that direction)
        Sinv = None if ev_S[0] <= 1e-14 * ev_S[-1] else np.linalg.inv(S)
    except np.linalg.LinAlgError:
        Sinv = None
    if Sinv is None or not np.isfinite(Sinv).all():
        xs = vec_S[:, 0]
        v = np.concatenate([xs, (-VW @ xs).ravel()])
        v /= np.linalg.norm(v)
        return Identifiability(0.0, math.inf, v, weakest_parts(v, ns, shared), largest, sv, vec_S[:, 0])
    lmin, v = _lanczos_smallest(W, Vinv, VW, Sinv)
    smallest = math.sqrt(max(lmin, 0.0) / lmax)
    return Identifiability(smallest, 1.0 / smallest if smallest > 0 else math.inf, v,
                           weakest_parts(v, ns, shared), largest, sv, vec_S[:, 0])


class IdentifiabilityError(ValueError):
    """The chosen sensors and parameter groups cannot be estimated from this log (with the reason).

    ``report`` is the :class:`IdentifiabilityReport` when the refusal comes from the Jacobian
    at the guess, None when it comes from the count.
    """

    def __init__(self, message: str, report=None) -> None:
        super().__init__(message)
        self.report = report


@dataclass(frozen=True)
class IdentifiabilityReport:
    """What :func:`identifiability_report` found (see the module docstring).

    Attributes
    ----------
    sensors, estimate : tuple of str
    count : dict, :func:`cdprlib.calibration.layout.equation_count`.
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


def _shares(problem, v) -> dict:
    """The shares of ``|v|^2`` (v: (ns,)) in each shared group of ``problem`` (sum 1)."""
    v = np.asarray(v, float)
    tot = float(v @ v) or 1.0
    return {k: float(v[sl] @ v[sl]) / tot for k, sl in problem.shared_slices.items()}


def identifiability_report(problem: CalibrationProblem, x, noise=None, blocks=None,
                           ident: Identifiability | None = None) -> IdentifiabilityReport:
    """The identifiability of ``problem`` at x (ns + 6 lam,) (module docstring), with the
    problem's prior if it has one (its rows part of the Jacobian: the MAP's).

    blocks : optional (A, B), the weighted blocks of Eq. (22) at x (computed when omitted);
    ident : optional, :func:`identifiability` of them (computed when omitted).
    """
    count = equation_count(problem.n, problem.lam, problem.sensors, problem.estimate)
    nan_std = {k: np.full(sl.stop - sl.start, np.nan) for k, sl in problem.shared_slices.items()}
    src = "default noise" if noise is None else "declared noise"

    def refuse(reason, smallest=0.0, sv=np.zeros(0), weakest=None):
        return IdentifiabilityReport(problem.sensors, problem.estimate, count, False, smallest, math.inf,
                                     sv, weakest or {}, nan_std, src, reason)

    if not count["enough"]:
        return refuse(count_sentence(problem.n, problem.lam, problem.sensors, problem.estimate))
    A, B = problem.blocks(x) if blocks is None else blocks
    info = None if problem.prior is None else problem.prior.information
    dA = np.sqrt(np.einsum("kmi,kmi->i", A, A) + (0.0 if info is None else info))
    if (dA <= 1e-300).any():
        j = int(np.argmax(dA <= 1e-300))
        name = next(k for k, sl in problem.shared_slices.items() if sl.start <= j < sl.stop)
        v = np.zeros(problem.ns)
        v[j] = 1.0
        return refuse(f"not identifiable: the log does not depend on {name} (component "
                      f"{j - problem.shared_slices[name].start + 1}): its Jacobian column is zero",
                      weakest=_shares(problem, v))
    if (np.einsum("kmi,kmi->ki", B, B) <= 1e-300).any():
        return refuse("not identifiable: a pose coordinate does not enter the residual")
    ident = identifiability(A, B, problem.shared_slices, info) if ident is None else ident
    if ident.shared_weakest.size == 0:
        return refuse("not identifiable: a pose is not determined by its own rows")
    sv, weakest = ident.shared_singular_values, _shares(problem, ident.shared_weakest / dA)
    if not ident.smallest >= IDENTIFIABILITY_TOL:
        top = ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(weakest.items(), key=lambda kv: -kv[1])
                        if v >= 0.05)
        smallest = ident.smallest
        reason = (f"not identifiable from this log: the smallest scaled singular value of the Jacobian (22) is "
                  f"{smallest:.1e} of the largest (condition number {1 / smallest if smallest > 0 else math.inf:.2e}, "
                  f"above the limit {1 / IDENTIFIABILITY_TOL:.0e}); the undetermined direction of the shared "
                  f"unknowns is made of {top}")
        return refuse(reason, smallest, sv, weakest)
    wrow = np.ones((problem.lam, problem.m)) if problem.w is None else problem.w
    row_sd = wrow * row_std(problem.row_slices, problem.m, noise)[None, :]
    try:
        cov, _ = shared_covariance(A, B, row_sd, prior_information=info)
        d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        std = {k: d[sl] for k, sl in problem.shared_slices.items()}
    except (np.linalg.LinAlgError, ValueError):
        std = nan_std
    return IdentifiabilityReport(problem.sensors, problem.estimate, count, True, ident.smallest,
                                 ident.condition_number, sv, weakest, std, src)


def precheck(problem: CalibrationProblem, x, noise=None) -> IdentifiabilityReport:
    """The count, then :func:`identifiability_report` at the guess x; raises
    :class:`IdentifiabilityError` with the reason when the choice cannot be estimated, else
    returns the report."""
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


@dataclass(frozen=True)
class JacobianSpectrum:
    """Singular values of the Jacobian (22) and its weakest direction.

    Attributes
    ----------
    singular_values : (ns + 6 lam,) ndarray
        Descending.
    condition : float
        Largest / smallest singular value.
    weakest : (ns + 6 lam,) ndarray
        Unit right singular vector of the smallest singular value.
    weakest_parts : dict
        Fractions of ``|weakest|^2`` in sigma^0, l^0, the pose positions and the pose
        angles (they sum to 1), and ``"pose_k"``: the set k (1-based) whose pose holds the
        largest share, with that share as ``"pose_k_share"``.
    S_eigenvalues : (ns,) ndarray
        Ascending eigenvalues of the reduced information S on s.
    S_weakest : (ns,) ndarray
        Unit eigenvector of the smallest one, [sigma^0; l^0] components.
    """

    singular_values: np.ndarray
    condition: float
    weakest: np.ndarray
    weakest_parts: dict
    S_eigenvalues: np.ndarray
    S_weakest: np.ndarray


def jacobian_spectrum(A, B) -> JacobianSpectrum:
    """The spectrum of J = Eq. (22) assembled from its blocks A (lam, m, 2n), B (lam, m, 6).

    Dense SVD of J (a few seconds at lam = 372 with one BLAS thread), plus the eigen-decomposition of the
    reduced information S = sum_k A_k^T Q_k A_k (:func:`shared_covariance`).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    lam, m, ns = A.shape
    J = np.zeros((lam * m, ns + 6 * lam))
    for k in range(lam):
        J[k * m:(k + 1) * m, :ns] = A[k]
        J[k * m:(k + 1) * m, ns + 6 * k: ns + 6 * k + 6] = B[k]
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    v = Vt[-1]
    parts = weakest_parts(v, ns)
    QA = project_out(B, A)
    S = np.einsum("kmi,kmj->ij", A, QA)
    ev, evec = np.linalg.eigh(0.5 * (S + S.T))
    return JacobianSpectrum(singular_values=sv, condition=float(sv[0] / sv[-1]), weakest=v, weakest_parts=parts,
                            S_eigenvalues=ev, S_weakest=evec[:, 0])


def conditioning(robot, log: MeasurementLog, x, noise: MeasurementModel | None = None, p0=None) -> dict:
    """Conditioning of the unweighted calibration Jacobian (22) at ``x`` and the linearised P0 spread.

    Parameters
    ----------
    robot, log : the problem (its unweighted residual, as in the paper).
    x : (2n + 6 lam,) the point, normally the solution X = [sigma0; l0; p_1..p_lam].
    noise : the measurement noise for the linearised spread (None: skip it).
    p0 : (6,) the start pose belonging to x (default: Eq. (15) solved from x's sigma0, l0
        by :func:`cdprlib.calibration.start_pose`, as the calibration does).

    Returns
    -------
    dict with

    * ``kappa``: condition number of J_s = J D^{-1}, D = diag of the column 2-norms of J
      (rows unweighted: rad, m, N / N m). Column equilibration makes it independent of
      the units of the unknowns and, by van der Sluis' theorem [vdS69]_, within a factor
      sqrt(6 lam + 2n) of the best diagonal column scaling;
    * ``smin``, ``smax``: extreme singular values of J_s;
    * ``p0_std`` (m): sqrt(trace) of the position block of the covariance of P0 predicted
      by :func:`predict_covariance` (unweighted problem, the noise of ``noise`` on the
      Delta sigma* and Delta l* rows);
    * ``p0_std_angle`` (rad): the same for the three angles.

    .. [vdS69] A. van der Sluis, "Condition numbers and equilibration of matrices",
       Numerische Mathematik 14, 14-23, 1969.
    """
    x = np.asarray(x, float)
    problem = CalibrationProblem(robot, log)
    J = problem.jacobian(x).toarray()
    Js = J / np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(Js, compute_uv=False)
    out = {"kappa": float(sv[0] / sv[-1]), "smin": float(sv[-1]), "smax": float(sv[0])}
    if noise is not None:
        if p0 is None:
            s, P = problem.split_x(x)
            sp = start_pose(problem, s, P)
            if not sp.success:
                raise ValueError(f"the start pose (Eq. 15) did not converge at x: {sp.message}")
            p0 = sp.x
        pred = predict_covariance(robot, log, x, p0, noise)
        out["p0_std"] = pred.rms_position_error
        out["p0_std_angle"] = pred.rms_angle_error
    return out

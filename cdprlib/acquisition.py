r"""The data-acquisition procedure of Section 4, simulated: tension set-points, equilibria, sensors.

The procedure
-------------
The robot is first brought, under tension control, to a start tension vector T0 chosen so
that the static problem (Eq. 9) has exactly one stable solution, the start pose p0. Then,
one actuator at a time (j = 1, ..., n), the tension set-point of cable j is raised in
lam/(2n) equal steps of

.. math:: \Delta T_j = 2n\,(T_{m,j} - T_{0,j}) / \lambda

up to its maximum T_{m,j}, then lowered by as many steps back to T_{0,j}, while the other
set-points stay at T0. After each set-point change k = 1, ..., lam the platform settles
and the encoders give the increments of cable length and swivel angle with respect to the
start, Delta l*_k and Delta sigma*_k (Eqs. 16-17, 19). The swivel encoders count turns, so
Delta sigma*_k is an *unwrapped* angle: it can leave (-pi, pi].

:func:`tension_schedule` builds the set-points, :func:`follow_equilibria` follows the
equilibria quasi-statically (each one by continuation from the previous one, and each one
checked stable), and :func:`simulate_acquisition` puts both together with an optional,
seeded :class:`MeasurementModel` and returns an :class:`Acquisition` (the truth and the
measurements); :meth:`Acquisition.to_log` gives the measurement log of
:mod:`cdprlib.logs`.

Continuation
------------
From an equilibrium p at tensions T_a, the equilibrium at T_b is predicted to first order
by differentiating Eq. (9) with respect to p and T,

.. math:: K(p, T_a)\,\delta p + J(p)^T (T_b - T_a) = 0,

with K the derivative of J^T T - W with T held fixed (:func:`cdprlib.statics.wrench_residual_jacobian`),
then corrected by :func:`cdprlib.equilibria.solve_static`. The step is accepted when the
corrector converges and moves the pose by at most half the predicted step (the error of a
first-order prediction shrinks quadratically with the step; a much larger correction means
the solver landed on another branch). Otherwise the tension increment is halved, down to
2^-max_halvings of the increment (after a success it may double again). A set-point whose
equilibrium cannot be reached this way is *lost* (a fold of the equilibrium branch: the
real platform would jump), and that is an error that names k; so is a reached equilibrium
that is not stable under tension control.

The continuation is sequential, its static solves are not: :func:`follow_equilibria`
makes candidate equilibria for every set-point at once, checks every step k - 1 -> k of
the continuation at once (the same predictor, corrector and test, from candidate k - 1),
and takes the sequential path only for a set-point whose step fails (its docstring says how).

Measurement models (Sec. 5.2)
-----------------------------
All optional, all seeded (``numpy.random.SeedSequence(seed)``, one independent stream per
effect, so turning one effect on does not change the draws of another):

* tension set-point error: the platform settles under T_k + e_k, e_k ~ N(0, tension_std^2)
  per cable and set-point (k = 0 included, so the real start pose differs from the
  computed one); the log records the commanded T_k. The calibration does not use the
  tensions (they only lead the platform to stable poses), which is the point the paper
  makes in its footnote to Sec. 4.
* encoder quantization: a swivel encoder of ``swivel_bits`` bits per turn has the
  resolution q_sigma = 2 pi / 2^bits rad; a motor encoder of ``motor_bits`` bits on a winch
  drum of radius r_d gives q_l = 2 pi r_d / 2^bits m of cable. Each encoder counts
  floor((x - x_0 + phase) / q) with a random phase in [0, q), so the measured increment
  (count_k - count_0) q is within one q of the true one.
* Gaussian noise on each measured increment, standard deviations ``dl_std`` (m) and
  ``dsigma_std`` (rad), k = 1..lam (row k = 0 stays exactly zero by definition).

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_, Secs. 4 and 5.
"""

from __future__ import annotations

import math
import sys
import threading
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from .equilibria import solve_static, stability, static_equilibria
from .kinematics import inverse_kinematics
from .statics import geometric_jacobian, wrench_residual_jacobian

__all__ = [
    "AcquisitionError",
    "MeasurementModel",
    "Acquisition",
    "tension_schedule",
    "check_lambda",
    "start_equilibrium",
    "clear_start_cache",
    "follow_equilibria",
    "SAME_EQUILIBRIUM_TOL",
    "simulate_acquisition",
    "measure",
    "noisy_log",
    "unwrapped_sigma",
]


class AcquisitionError(ValueError):
    """A failure of the simulated acquisition or of a continuation.

    Attributes
    ----------
    k : int or None
        The set-point index (0 = the start) where it happened, when there is one.
    """

    def __init__(self, message: str, k: int | None = None) -> None:
        super().__init__(message)
        self.k = k


# --------------------------------------------------------------------------- schedule

def check_lambda(lam, n: int) -> int:
    """lam as an int, checked: a positive multiple of 2n (Sec. 4). Raises ValueError."""
    if isinstance(lam, bool) or not isinstance(lam, Integral):
        if isinstance(lam, float) and lam.is_integer():
            lam = int(lam)
        else:
            raise ValueError(f"lambda must be an integer, got {lam!r}")
    lam = int(lam)
    if lam <= 0 or lam % (2 * n) != 0:
        raise ValueError(
            f"lambda must be a positive multiple of 2n = {2 * n} (lam/(2n) steps up and as many "
            f"down per actuator, Sec. 4), got {lam}"
        )
    return lam


def _tension_vector(T, name: str, n: int | None = None) -> np.ndarray:
    arr = np.asarray(T, dtype=float)
    if arr.ndim != 1 or arr.size == 0 or (n is not None and arr.shape != (n,)):
        want = f"{n} values" if n is not None else "a vector of one value per cable"
        raise ValueError(f"{name} must be {want}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if (arr <= 0).any():
        raise ValueError(f"{name} must be > 0 N (a slack cable is not modelled), got {arr.tolist()}")
    return arr


def tension_schedule(T0, Tm, lam) -> np.ndarray:
    """The tension set-points of the acquisition procedure (Sec. 4), start row included.

    Actuator j = 1..n in turn: lam/(2n) increments of dT_j = 2n (Tm_j - T0_j) / lam up to
    Tm_j, then lam/(2n) decrements back to T0_j; every other set-point stays at T0.

    Parameters
    ----------
    T0 : (n,) start tensions, N, > 0.
    Tm : (n,) maximum tensions, N, Tm > T0.
    lam : int, the number of measurement sets, a positive multiple of 2n.

    Returns
    -------
    T : (lam + 1, n) set-points in N. Row k = 0 is T0 (the start, no measurement); rows
        k = 1..lam are the set-points after which measurement set k is recorded. The top
        of each ramp is exactly Tm_j, and the end of each ramp exactly T0_j (so the
        platform returns to the start pose n times).
    """
    T0 = _tension_vector(T0, "T0")
    n = T0.size
    Tm = _tension_vector(Tm, "Tm", n)
    lam = check_lambda(lam, n)
    if not (Tm > T0).all():
        j = int(np.flatnonzero(~(Tm > T0))[0])
        raise ValueError(
            f"Tm must exceed T0 for every cable (cable {j + 1}: T0 = {float(T0[j])!r} N, Tm = {float(Tm[j])!r} N)"
        )
    m = lam // (2 * n)
    dT = (Tm - T0) / m
    # level[i] for the 2m set-points of one actuator: 1, 2, ..., m, m-1, ..., 0
    i = np.arange(1, 2 * m + 1)
    level = np.where(i <= m, i, 2 * m - i)
    T = np.tile(T0, (lam + 1, 1))
    rows = 1 + np.arange(n)[:, None] * 2 * m + (i - 1)[None, :]  # (n, 2m) row of each step
    for_j = T0[:, None] + level[None, :] * dT[:, None]  # (n, 2m)
    for_j = np.where(level[None, :] == m, Tm[:, None], for_j)
    T[rows, np.arange(n)[:, None]] = for_j
    return T


# --------------------------------------------------------------------- sensor models

@dataclass(frozen=True)
class MeasurementModel:
    """Optional sensor and actuation errors of a simulated acquisition (all off by default).

    Attributes
    ----------
    quantize : bool
        Quantize the increments by the encoder resolutions below.
    swivel_bits : int
        Counts per turn of each swivel encoder are 2**swivel_bits (Sec. 5.2: 16).
    motor_bits : int
        Counts per turn of each motor encoder are 2**motor_bits (Sec. 5.2: 20).
    drum_radius : float or None
        Winch drum radius in m (cable per motor turn = 2 pi drum_radius); required with
        ``quantize`` (the paper does not give it). Fold a gear ratio into it if needed.
    dl_std : float
        Standard deviation of the Gaussian error on each Delta l*, m.
    dsigma_std : float
        Standard deviation of the Gaussian error on each Delta sigma*, rad.
    tension_std : float
        Standard deviation of the error on each tension set-point (all rows, k = 0
        included), N. For the calibration's ``"tension"`` sensor it is the noise of the T
        columns against the true tensions (a load cell's, or the set-point's error).
    acc_std : float
        Standard deviation of the error on each accelerometer component, m/s^2 (the
        calibration's ``"accelerometer"`` sensor; :func:`cdprlib.calibration.sensors.sensor_log`
        draws it).
    """

    quantize: bool = False
    swivel_bits: int = 16
    motor_bits: int = 20
    drum_radius: float | None = None
    dl_std: float = 0.0
    dsigma_std: float = 0.0
    tension_std: float = 0.0
    acc_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("swivel_bits", "motor_bits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Integral) or not 1 <= int(v) <= 62:
                raise ValueError(f"{name} must be an integer in 1..62, got {v!r}")
        for name in ("dl_std", "dsigma_std", "tension_std", "acc_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.drum_radius is not None:
            r = self.drum_radius
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
                raise ValueError(f"drum_radius must be a finite number > 0 m, got {r!r}")
        if self.quantize and self.drum_radius is None:
            raise ValueError("quantization needs the winch drum radius (drum_radius, m): the paper does not give it")

    @property
    def ideal(self) -> bool:
        """True when no effect is on (perfect measurements, exact set-points)."""
        return (not self.quantize and self.dl_std == 0 and self.dsigma_std == 0 and self.tension_std == 0
                and self.acc_std == 0)

    @property
    def swivel_resolution(self) -> float:
        """q_sigma = 2 pi / 2**swivel_bits, rad."""
        return 2.0 * math.pi / 2.0 ** self.swivel_bits

    @property
    def length_resolution(self) -> float:
        """q_l = 2 pi drum_radius / 2**motor_bits, m (NaN without a drum radius)."""
        if self.drum_radius is None:
            return float("nan")
        return 2.0 * math.pi * self.drum_radius / 2.0 ** self.motor_bits

    def to_json(self) -> dict:
        return {
            "quantize": self.quantize, "swivel_bits": int(self.swivel_bits), "motor_bits": int(self.motor_bits),
            "drum_radius": self.drum_radius, "dl_std": self.dl_std, "dsigma_std": self.dsigma_std,
            "tension_std": self.tension_std, "acc_std": self.acc_std,
        }


# --------------------------------------------------------------------- equilibria

#: The start poses found by the multi-start of :func:`start_equilibrium`, by robot content and
#: arguments (``_start_key``), most recently used last; at most ``_START_CACHE_SIZE`` of them.
_START_CACHE: dict[tuple, np.ndarray] = {}
_START_CACHE_SIZE = 64
_START_CACHE_LOCK = threading.Lock()  # threads of one process (a Dask worker's) share the cache


def _start_key(robot, T0: np.ndarray, starts: int, seed: int, tol: float) -> tuple:
    """What the multi-start of :func:`start_equilibrium` depends on: every number of the robot
    that enters Eq. (9) (not its name or source), T0 and the arguments, as bytes."""
    arrays = (robot.d, robot.frames, robot.radius, robot.attachment, robot.center_of_mass, robot.gravity_vector,
              np.array([robot.mass, tol]), T0)
    return tuple(np.ascontiguousarray(a, dtype=float).tobytes() for a in arrays) + (int(starts), int(seed))


def clear_start_cache() -> None:
    """Forget the start poses :func:`start_equilibrium` has kept, so that the next call runs its
    multi-start again (the benchmarks time that "cold" call this way)."""
    with _START_CACHE_LOCK:
        _START_CACHE.clear()


def start_equilibrium(robot, T0, start_pose=None, starts: int = 400, seed: int = 0, tol: float = 1e-10) -> np.ndarray:
    """The start pose p0 for the start tensions T0 (Sec. 4), shape (6,).

    Without ``start_pose``: the unique stable (tension-control) equilibrium of Eq. (9) found
    by :func:`cdprlib.equilibria.static_equilibria` (``starts``, ``seed``). No stable one is
    an error; several are an error too, listing them, unless ``start_pose`` picks one.
    With ``start_pose`` (6,): the equilibrium that :func:`solve_static` reaches from it,
    which must be stable.

    Sec. 4 computes this pose "off-line and just once" for a robot and its T0. So does this
    function: the multi-start (tens of milliseconds, the same at every lam) runs once per
    process for the same robot numbers (geometry, mass, gravity), T0, ``starts``, ``seed``
    and ``tol``, and later calls return a copy of the pose it found (the same bits: the
    multi-start is a deterministic function of these). Errors are not kept: an ambiguous T0
    raises every time. :func:`clear_start_cache` forgets the kept poses.

    Raises
    ------
    AcquisitionError (a ValueError) with k = 0.
    """
    T0 = _tension_vector(T0, "T0", robot.n)
    if start_pose is not None:
        guess = np.asarray(start_pose, dtype=float)
        if guess.shape != (6,) or not np.isfinite(guess).all():
            raise ValueError(f"start pose must be 6 finite numbers [x, y, z, phi, theta, chi], got shape {guess.shape}")
        sol = solve_static(robot, T0, guess[None], tol=tol)
        if not bool(sol.converged[0]):
            raise AcquisitionError(
                f"k = 0: no equilibrium for T0 = {T0.tolist()} N found from the start pose {guess.tolist()}"
                f" (residual {float(sol.residual[0]):.3e} after {int(sol.iterations[0])} iterations)", k=0)
        p = sol.poses[0]
        _, _, st, _ = stability(robot, p[None], T0)
        if not bool(st[0]):
            raise AcquisitionError(
                f"k = 0: the equilibrium {np.round(p, 6).tolist()} reached from the start pose is not stable "
                f"under tension control for T0 = {T0.tolist()} N", k=0)
        return p
    key = _start_key(robot, T0, starts, seed, tol)
    with _START_CACHE_LOCK:
        kept = _START_CACHE.pop(key, None)
        if kept is not None:
            _START_CACHE[key] = kept  # most recently used last
            return kept.copy()
    eqs = static_equilibria(robot, T0, starts=starts, seed=seed, tol=tol)
    stable = [e for e in eqs if e.stable]
    if not stable:
        raise AcquisitionError(
            f"k = 0: no stable equilibrium for T0 = {T0.tolist()} N ({len(eqs)} equilibria found from "
            f"{starts} seeded starts, none stable); choose another T0", k=0)
    if len(stable) > 1:
        listing = "; ".join(str(np.round(e.pose, 4).tolist()) for e in stable)
        raise AcquisitionError(
            f"k = 0: {len(stable)} stable equilibria for T0 = {T0.tolist()} N ({listing}): the start pose is "
            "ambiguous; pass the start pose (start_pose=, --start-pose) or choose a T0 with a unique stable "
            "equilibrium (Sec. 4)", k=0)
    p0 = stable[0].pose.copy()
    p0.flags.writeable = False
    with _START_CACHE_LOCK:
        _START_CACHE[key] = p0
        while len(_START_CACHE) > _START_CACHE_SIZE:
            del _START_CACHE[next(iter(_START_CACHE))]  # the least recently used
    return p0.copy()


def _tangent_step(robot, P, T_from, T_to) -> np.ndarray:
    """First-order predictor steps dp (B, 6) from equilibria P (B, 6) at T_from to T_to (B, n):
    K(p, T_from) dp + J(p)^T (T_to - T_from) = 0 (module docstring); zero where K is singular."""
    kin = inverse_kinematics(robot, P, check=False)
    Kmat = wrench_residual_jacobian(robot, kin, T_from)
    rhs = np.einsum("bni,bn->bi", geometric_jacobian(kin), T_to - T_from)
    try:
        return -np.linalg.solve(Kmat, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.zeros_like(rhs)
        for b in range(rhs.shape[0]):
            try:
                out[b] = -np.linalg.solve(Kmat[b], rhs[b])
            except np.linalg.LinAlgError:
                pass
        return out


def _accepted(sol, pred, dp) -> np.ndarray:
    """The continuation's test of a step (module docstring): converged, and moved by at most
    half the predicted step from the prediction (else the solver landed on another branch)."""
    moved = np.abs(sol.poses - pred).max(-1)
    return sol.converged & (moved <= 0.5 * np.abs(dp).max(-1) + 1e-9)


def _continuation_step(robot, p, Ta, Tb, k, tol, max_halvings, what) -> np.ndarray:
    """The equilibrium for Tb reached from the equilibrium p for Ta, one sub-step at a time:
    the sequential continuation (module docstring), the fallback of :func:`follow_equilibria`.
    Raises AcquisitionError naming k when the equilibrium is lost."""
    frac, done = 1.0, 0.0
    min_frac = 0.5 ** max_halvings
    while done < 1.0:
        step = min(frac, 1.0 - done)
        T_from = Ta + done * (Tb - Ta)
        T_to = Tb if done + step >= 1.0 else Ta + (done + step) * (Tb - Ta)
        dp = _tangent_step(robot, p[None], T_from[None], T_to[None])
        pred = p[None] + dp
        sol = solve_static(robot, T_to, pred, tol=tol)
        if bool(_accepted(sol, pred, dp)[0]):
            p = sol.poses[0]
            done += step
            if done >= 1.0 - 1e-15:
                done = 1.0
            frac = min(1.0, 2.0 * step)  # let the step grow back
        elif step / 2.0 < min_frac * (1.0 - 1e-12):
            # every accepted sub-step is >= min_frac, so this loop ends
            raise AcquisitionError(
                f"k = {k}: the equilibrium was lost between {what}s k = {k - 1} and k = {k} "
                f"(T from {Ta.tolist()} to {Tb.tolist()} N; continuation failed at "
                f"{done:.4f} of the way even with the step halved {max_halvings} times: the "
                "equilibrium branch folds or leaves the region where the cable model holds)",
                k=k,
            )
        else:
            frac = step / 2.0
    return p


#: Two equilibria closer than this (max over the coordinates, m and rad) are the same one
#: (:func:`follow_equilibria`: a candidate equals the pose the chain reached).
SAME_EQUILIBRIUM_TOL = 1e-7
#: After this many rows in a row off the candidates, :func:`follow_equilibria` makes new
#: candidates from the pose reached.
_REBUILD_AFTER = 4


#: Iterations allowed to the corrector of a step of :func:`_homotopy` (candidates only).
_HOMOTOPY_ITER = 8
#: Sweeps of :func:`_chain` that replace a candidate by the corrector from its predecessor.
_SWEEPS = 8


def _steps(robot, T, prev, rows, tol):
    """The continuation's full steps to the set-points ``rows`` from the poses ``prev`` (B, 6)
    (equilibria for T[rows - 1]), batched: (corrected poses (B, 6), passed (B,)). Rows whose
    set-point equals the previous one keep the pose and pass; a NaN pose fails."""
    same = (T[rows] == T[rows - 1]).all(-1)
    live = np.isfinite(prev).all(-1) & ~same
    q = np.array(prev, dtype=float)
    ok = same & np.isfinite(prev).all(-1)
    if live.any():
        r = rows[live]
        dp = _tangent_step(robot, prev[live], T[r - 1], T[r])
        pred = prev[live] + dp
        sol = solve_static(robot, T[r], pred, tol=tol)
        q[live] = sol.poses
        ok[live] = _accepted(sol, pred, dp)
    return q, ok


def _homotopy(robot, T_base, base, T_to, tol, max_halvings):
    """Equilibria for the set-points T_to (B, n), each by continuation along the straight line
    from T_base (n,) (where ``base`` is the equilibrium), all B at once: every round takes one
    batched predictor-corrector step on each row not yet there, halving a row's step when it
    fails the continuation's test and doubling it after a success. (B, 6), NaN for a row whose
    step fell below 2**-max_halvings of its way."""
    B = T_to.shape[0]
    P = np.tile(np.asarray(base, float), (B, 1))
    tau = np.zeros(B)
    frac = np.ones(B)
    dead = np.zeros(B, dtype=bool)
    dT = T_to - T_base
    min_frac = 0.5 ** max_halvings
    while True:
        act = np.flatnonzero((tau < 1.0) & ~dead)
        if act.size == 0:
            break
        s = np.minimum(frac[act], 1.0 - tau[act])
        end = tau[act] + s >= 1.0 - 1e-15
        T_from = T_base + tau[act, None] * dT[act]
        T_step = np.where(end[:, None], T_to[act], T_base + (tau[act] + s)[:, None] * dT[act])
        dp = _tangent_step(robot, P[act], T_from, T_step)
        pred = P[act] + dp
        # a step whose corrector needs many iterations lands far from its prediction and
        # would fail the test anyway: it is halved after _HOMOTOPY_ITER instead
        sol = solve_static(robot, T_step, pred, tol=tol, max_iter=_HOMOTOPY_ITER)
        acc = _accepted(sol, pred, dp)
        i = act[acc]
        P[i] = sol.poses[acc]
        tau[i] = np.where(end[acc], 1.0, tau[i] + s[acc])
        frac[i] = np.minimum(1.0, 2.0 * s[acc])
        j = act[~acc]
        frac[j] = s[~acc] / 2.0
        dead[j[frac[j] < min_frac * (1.0 - 1e-12)]] = True
    P[dead] = np.nan
    return P


def _chain(robot, T, base, k0, tol, max_halvings):
    """Candidates and the batched check of the steps k0..K (see :func:`follow_equilibria`).

    Returns cand (K + 1, 6), q (K + 1, 6) and ok (K + 1,), meaningful for rows k >= k0:
    cand[k] an equilibrium for T[k] (NaN if none was found), q[k] the corrector of the full
    step of the continuation from cand[k - 1] (from ``base``, the equilibrium for T[k0 - 1],
    for k0) and ok[k] whether that step passes the continuation's test.
    """
    K = T.shape[0] - 1
    rows = np.arange(k0, K + 1)
    cand = np.full((K + 1, 6), np.nan)
    q = np.full((K + 1, 6), np.nan)
    ok = np.zeros(K + 1, dtype=bool)
    # 1. candidates: each distinct set-point reached along the straight line from T[k0 - 1]
    uniq, inverse = np.unique(T[rows], axis=0, return_inverse=True)
    cand[rows] = _homotopy(robot, T[k0 - 1], base, uniq, tol, max_halvings)[inverse.ravel()]

    def prev_of(r):
        p = cand[r - 1].copy()
        p[r == k0] = base
        return p

    # 2. every step k - 1 -> k from the candidates, batched
    q[rows], ok[rows] = _steps(robot, T, prev_of(rows), rows, tol)
    # 3. where a step passed but lands elsewhere than the candidate (another branch, or
    # none), the landing point is the better candidate: take it and check the next step
    # again (a few sweeps, each on those rows only)
    for _ in range(_SWEEPS):
        off = rows[ok[rows] & ~(np.abs(q[rows] - cand[rows]).max(-1) <= SAME_EQUILIBRIUM_TOL)]
        if off.size == 0:
            break
        cand[off] = q[off]
        nxt = off[off < K] + 1
        if nxt.size == 0:
            break
        q[nxt], ok[nxt] = _steps(robot, T, prev_of(nxt), nxt, tol)
    return cand, q, ok


def follow_equilibria(
    robot,
    T,
    start_pose,
    tol: float = 1e-10,
    max_halvings: int = 10,
    what: str = "set-point",
    progress: bool = False,
    batched: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Follow the equilibria of Eq. (9) through the set-points ``T`` quasi-statically.

    Each equilibrium is the one the continuation from the previous one reaches
    (predictor-corrector, see the module docstring), and each is checked stable under
    tension control.

    Parameters
    ----------
    T : (K + 1, n) set-points, N; row 0 belongs to ``start_pose``.
    start_pose : (6,) an equilibrium for T[0] (not re-solved).
    tol : tolerance of :func:`cdprlib.equilibria.solve_static`.
    max_halvings : the smallest sub-step is 2**-max_halvings of a set-point increment;
        an equilibrium that needs a smaller one counts as lost.
    what : how messages call the rows ("set-point", "guess set-point", ...).
    progress : a progress bar over the set-points on stderr (tqdm); off by default.
    batched : True (default): the static solves of all the set-points at once (below);
        False: the continuation one set-point after the other, every step by the fallback.

    Returns
    -------
    poses : (K + 1, 6) the equilibria (row 0 is ``start_pose``).
    margin : (K + 1,) smallest eigenvalue of the Hessian of V (stability margin).

    Raises
    ------
    AcquisitionError naming k, when an equilibrium is lost or unstable.

    Notes
    -----
    The continuation is sequential by nature (each pose starts from the previous one);
    its static solves are not. Batched: (1) candidates for every set-point, one batched
    solve of Eq. (9) from the first-order prediction made at the start; (2) every step of
    the continuation checked at once: the prediction from candidate k - 1 to set-point k,
    corrected (one batched solve) and tested as the continuation tests a full step
    (converged, and within half the predicted step of the prediction). Then, in order of
    k, the pose of row k is that corrected one when the step passed and candidate k - 1
    is the pose the chain reached for k - 1 (within :data:`SAME_EQUILIBRIUM_TOL`): the
    very step the sequential continuation takes, from the same pose to solver precision.
    A row that fails is taken by the sequential continuation (sub-steps, halvings) from the
    pose reached; when the chain has left the candidates for a few rows, new candidates
    are made from where it is. So the equilibria are the sequential continuation's (the
    tests compare both), and every error it reports (lost, unstable) is reported, naming k.
    """
    T = np.asarray(T, dtype=float)
    if T.ndim != 2 or T.shape[1] != robot.n:
        raise ValueError(f"set-points must have shape (K + 1, {robot.n}), got {T.shape}")
    p = np.asarray(start_pose, dtype=float).reshape(6).copy()
    K = T.shape[0] - 1
    poses = np.empty((K + 1, 6))
    poses[0] = p
    from tqdm import tqdm

    bar = tqdm(total=K, desc=f"continuation over the {what}s", unit=what.split()[-1], file=sys.stderr,
               disable=not progress, dynamic_ncols=True, mininterval=0.5)
    same = np.zeros(K + 1, dtype=bool)
    same[1:] = (T[1:] == T[:-1]).all(-1)
    try:
        k, k0, off = 1, 1, 0
        cand = q = ok = match = None
        while k <= K:
            if batched and (cand is None or off >= _REBUILD_AFTER):
                cand, q, ok = _chain(robot, T, poses[k - 1], k, tol, max_halvings)
                match = np.abs(cand - q).max(-1) <= SAME_EQUILIBRIUM_TOL
                k0, off = k, 0
            if cand is not None and (k == k0 or np.abs(cand[k - 1] - poses[k - 1]).max() <= SAME_EQUILIBRIUM_TOL):
                # the run of rows k..f-1 the chain gives: each step passed, from the candidate
                # before it, which is where the run had arrived
                good = ok[k:] & np.concatenate([[True], match[k:-1]])
                f = k + (int(np.argmin(good)) if not good.all() else good.size)
                if f > k:
                    run = np.arange(k, f)
                    # a repeated set-point keeps the pose (as the sequential continuation does)
                    src = np.maximum.accumulate(np.where(same[run], 0, run))
                    poses[run] = np.where((src >= k)[:, None], q[np.maximum(src, k)], poses[k - 1])
                    bar.update(f - k)
                    k, off = f, 0
                    continue
            if same[k]:
                poses[k] = poses[k - 1]
            else:
                poses[k] = _continuation_step(robot, poses[k - 1], T[k - 1], T[k], k, tol, max_halvings, what)
                off = 0 if cand is not None and np.abs(cand[k] - poses[k]).max() <= SAME_EQUILIBRIUM_TOL \
                    else off + 1
            k += 1
            bar.update(1)
    finally:
        bar.close()
    eig, _, stable, _ = stability(robot, poses, T)
    if not stable.all():
        k = int(np.flatnonzero(~stable)[0])
        raise AcquisitionError(
            f"k = {k}: the equilibrium for {what} k = {k} (T = {T[k].tolist()} N, pose "
            f"{np.round(poses[k], 6).tolist()}) is not stable under tension control (smallest "
            f"Hessian eigenvalue {eig[k, 0]:.4g})",
            k=k,
        )
    return poses, eig[:, 0]


# --------------------------------------------------------------------- simulation

@dataclass(frozen=True)
class Acquisition:
    """A simulated acquisition (Sec. 4): the truth and the measurements. SI units, rad.

    Attributes
    ----------
    T : (lam + 1, n) commanded tension set-points, N (row 0 = T0).
    T_actual : (lam + 1, n) tensions the platform actually settled under (= T without a
        set-point error).
    poses : (lam + 1, 6) true equilibria [x, y, z, phi, theta, chi] (m, rad); row 0 = p0.
    sigma : (lam + 1, n) true swivel angles, unwrapped along the path from sigma[0] in (-pi, pi].
    l : (lam + 1, n) true total cable lengths, m.
    dl : (lam + 1, n) measured Delta l*_k (Eq. 17), m; row 0 is zero.
    dsigma : (lam + 1, n) measured Delta sigma*_k (Eq. 16), unwrapped, rad; row 0 is zero.
    margin : (lam + 1,) stability margin of each true equilibrium (smallest Hessian eigenvalue).
    model : the :class:`MeasurementModel` used; seed : its seed.
    """

    T: np.ndarray
    T_actual: np.ndarray
    poses: np.ndarray
    sigma: np.ndarray
    l: np.ndarray
    dl: np.ndarray
    dsigma: np.ndarray
    margin: np.ndarray
    model: MeasurementModel = field(default_factory=MeasurementModel)
    seed: int | None = None

    @property
    def lam(self) -> int:
        return int(self.T.shape[0] - 1)

    @property
    def n(self) -> int:
        return int(self.T.shape[1])

    @property
    def p0(self) -> np.ndarray:
        """(6,) the true start pose."""
        return self.poses[0]

    @property
    def sigma0(self) -> np.ndarray:
        """(n,) the true start swivel angles, in (-pi, pi]."""
        return self.sigma[0]

    @property
    def l0(self) -> np.ndarray:
        """(n,) the true start cable lengths, m."""
        return self.l[0]

    def to_log(self, source: str | None = None):
        """The measurement log (:class:`cdprlib.logs.MeasurementLog`): commanded T, dl, dsigma."""
        from .io.logs import MeasurementLog

        return MeasurementLog(T=self.T, dl=self.dl, dsigma=self.dsigma, source=source)

    def truth(self) -> dict:
        """The truth as JSON data: ``{"p0": [6], "sigma0": [n], "l0": [n], "poses": [[6], ...]}``;
        ``poses`` are p_1..p_lam (the unknowns of Eq. 20), not p0."""
        return {
            "p0": self.p0.tolist(),
            "sigma0": self.sigma0.tolist(),
            "l0": self.l0.tolist(),
            "poses": self.poses[1:].tolist(),
        }


def _quantized_increment(x: np.ndarray, q: float, rng: np.random.Generator) -> np.ndarray:
    """(K + 1, n) increments x - x[0] as an incremental encoder of resolution q reports them."""
    phase = rng.uniform(0.0, q, size=x.shape[1])
    counts = np.floor((x - x[0] + phase) / q)
    return (counts - counts[0]) * q


def unwrapped_sigma(sigma) -> np.ndarray:
    """Swivel angles (K + 1, n) along a path, unwrapped (as encoders count them), row 0 kept in (-pi, pi]."""
    sigma = np.asarray(sigma, dtype=float)
    u = np.unwrap(sigma, axis=0)
    return u - (u[0] - sigma[0])


def _streams(seed) -> list[np.random.Generator]:
    """The four independent streams of a seed: set-points, quantization phases, lengths, swivels."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]


def measure(l, sigma, model: MeasurementModel, seed=0) -> tuple[np.ndarray, np.ndarray]:
    """The increments the encoders report for the true lengths and swivel angles: (dl, dsigma).

    The one place where measurement errors are drawn (quantization, then Gaussian noise;
    the module docstring): :func:`simulate_acquisition` and :func:`noisy_log` both call it.

    Parameters
    ----------
    l : (K + 1, n) true cable lengths, m (row 0: the start).
    sigma : (K + 1, n) true swivel angles, unwrapped along the path, rad.
    model : MeasurementModel
    seed : the seed of the draws (its quantization, length and swivel streams; the
        set-point stream is :func:`simulate_acquisition`'s).

    Returns
    -------
    dl, dsigma : (K + 1, n) the measured increments from row 0, m and rad; row 0 is zero.
    """
    l = np.asarray(l, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    _, rng_q, rng_l, rng_s = _streams(seed)
    if model.quantize:
        dl = _quantized_increment(l, model.length_resolution, rng_q)
        dsigma = _quantized_increment(sigma, model.swivel_resolution, rng_q)
    else:
        dl = l - l[0]
        dsigma = sigma - sigma[0]
    K1, n = l.shape
    if model.dl_std > 0:
        dl = dl + np.vstack([np.zeros((1, n)), rng_l.normal(0.0, model.dl_std, size=(K1 - 1, n))])
    if model.dsigma_std > 0:
        dsigma = dsigma + np.vstack([np.zeros((1, n)), rng_s.normal(0.0, model.dsigma_std, size=(K1 - 1, n))])
    dl = np.array(dl)
    dsigma = np.array(dsigma)
    dl[0] = 0.0
    dsigma[0] = 0.0
    return dl, dsigma


def noisy_log(acq: "Acquisition", model: MeasurementModel, seed=0):
    """The log that ``simulate_acquisition(..., model=model, seed=seed)`` would record.

    ``acq`` is the *ideal* acquisition of the same set-points (the truth does not depend on
    the measurement noise). The errors are drawn by :func:`measure`, exactly as
    :func:`simulate_acquisition` draws them (same seed, same streams), without following
    the equilibria again. A tension error changes the true poses, so it needs the full
    simulation: ValueError. Returns a :class:`cdprlib.logs.MeasurementLog` with the
    commanded set-points.
    """
    from .io.logs import MeasurementLog

    if model.tension_std > 0:
        raise ValueError("a tension set-point error moves the poses: use simulate_acquisition")
    if not acq.model.ideal:
        raise ValueError("noisy_log needs the ideal acquisition of the set-points")
    dl, dsigma = measure(acq.l, acq.sigma, model, seed)
    return MeasurementLog(T=acq.T, dl=dl, dsigma=dsigma)


def simulate_acquisition(
    robot,
    T0,
    Tm,
    lam,
    model: MeasurementModel | None = None,
    seed: int | None = 0,
    start_pose=None,
    starts: int = 400,
    equilibria_seed: int = 0,
    tol: float = 1e-12,
    progress: bool = False,
) -> Acquisition:
    """Simulate the acquisition procedure of Sec. 4 on ``robot``.

    Parameters
    ----------
    robot : Robot
    T0, Tm : (n,) start and maximum tensions, N (Tm > T0 > 0).
    lam : number of measurement sets, a positive multiple of 2n.
    model : optional :class:`MeasurementModel` (default: ideal measurements).
    seed : seed of the measurement model's random draws.
    start_pose : (6,) optional; picks the start equilibrium when T0 has several stable
        ones (see :func:`start_equilibrium`). With a tension error the start equilibrium
        is the one for the perturbed T0, reached from this pose or from the unique stable
        equilibrium for the commanded T0.
    starts, equilibria_seed : the multi-start of :func:`static_equilibria` for the start.
    tol : static-solve tolerance (relative to m g).
    progress : a progress bar of the continuation over the set-points on stderr; off by default.

    Returns
    -------
    Acquisition

    Raises
    ------
    ValueError (lam, tensions), AcquisitionError naming k (no unique stable start, a lost
    or unstable equilibrium).
    """
    model = MeasurementModel() if model is None else model
    T = tension_schedule(T0, Tm, lam)
    if T.shape[1] != robot.n:
        raise ValueError(f"T0 has {T.shape[1]} values, the robot has {robot.n} cables")
    rng_T = _streams(seed)[0]
    T_act = T.copy()
    if model.tension_std > 0:
        T_act = T + rng_T.normal(0.0, model.tension_std, size=T.shape)
        if (T_act <= 0).any():
            k = int(np.argwhere(T_act <= 0)[0, 0])
            raise AcquisitionError(f"k = {k}: the tension error makes a set-point non-positive; lower tension_std", k=k)
    p_start = start_equilibrium(robot, T[0], start_pose=start_pose, starts=starts, seed=equilibria_seed)
    if model.tension_std > 0:
        # the real platform settles under the perturbed start tension: follow it there
        path = np.stack([T[0], T_act[0]])
        p_start = follow_equilibria(robot, path, p_start, tol=tol, what="start tension")[0][1]
    poses, margin = follow_equilibria(robot, T_act, p_start, tol=tol, progress=progress)
    kin = inverse_kinematics(robot, poses)
    sigma = unwrapped_sigma(kin.sigma)
    l = kin.l
    dl, dsigma = measure(l, sigma, model, seed)
    return Acquisition(
        T=T, T_actual=T_act, poses=poses, sigma=sigma, l=l, dl=dl, dsigma=dsigma, margin=margin,
        model=model, seed=seed,
    )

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
seeded :class:`~cdprlib.noise.MeasurementModel` and returns an :class:`Acquisition` (the truth and the
measurements); :meth:`Acquisition.to_log` gives the measurement log of
:mod:`cdprlib.io.logs`. :func:`simulate_acquisition` also follows any other path of
set-points (``setpoints=``, e.g. an acquisition plan of :mod:`cdprlib.io.plan`), the same way.

The start pose and the continuation (:func:`~cdprlib.continuation.start_equilibrium`,
:func:`~cdprlib.continuation.follow_equilibria`) are in :mod:`cdprlib.continuation`; the
noise description (:class:`~cdprlib.noise.MeasurementModel`) is in :mod:`cdprlib.noise`.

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

from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from .continuation import AcquisitionError, follow_equilibria, start_equilibrium, tension_vector
from .kinematics import inverse_kinematics
from .io.logs import MeasurementLog
from .noise import MeasurementModel
from .pulley_torque import friction_torque, misalignment, stiffness, torques
from .statics import specific_force

__all__ = [
    "Acquisition",
    "tension_schedule",
    "check_lambda",
    "simulate_acquisition",
    "measure",
    "noisy_log",
    "unwrapped_sigma",
    "LOG_SENSORS",
    "sensor_log",
]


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
    T0 = tension_vector(T0, "T0")
    n = T0.size
    Tm = tension_vector(Tm, "Tm", n)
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


# --------------------------------------------------------------------- simulation

@dataclass(frozen=True)
class Acquisition:
    """A simulated acquisition (Sec. 4): the truth and the measurements. SI units, rad.

    Attributes
    ----------
    T : (lam + 1, n) commanded tension set-points, N (row 0 = T0): the schedule of Sec. 4, or
        the set-points given to :func:`simulate_acquisition` (then lam is their number of sets).
    T_actual : (lam + 1, n) tensions the platform actually settled under (= T without a
        set-point error).
    poses : (lam + 1, 6) true equilibria [x, y, z, phi, theta, chi] (m, rad); row 0 = p0.
    sigma : (lam + 1, n) true swivel angles, unwrapped along the path from sigma[0] in (-pi, pi]
        (with ``swivel_torque``, the pulleys' true angles: the cable's plane plus the
        misalignment of :func:`cdprlib.pulley_torque.misalignment`).
    l : (lam + 1, n) true total cable lengths, m.
    dl : (lam + 1, n) measured Delta l*_k (Eq. 17), m; row 0 is zero.
    dsigma : (lam + 1, n) measured Delta sigma*_k (Eq. 16), unwrapped, rad; row 0 is zero.
    margin : (lam + 1,) stability margin of each true equilibrium (smallest Hessian eigenvalue).
    model : the :class:`MeasurementModel` used; seed : its seed.
    swivel_torque : (2n,) the pulleys' torques [a_1, b_1, ...] (N m) that turned them out of the
        cables' planes, or None (free pulleys, Eqs. 2-3).
    swivel_friction : (n,) the friction torques of their hinges (N m), or None.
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
    swivel_torque: np.ndarray | None = None
    swivel_friction: np.ndarray | None = None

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
        """The measurement log (:class:`cdprlib.io.logs.MeasurementLog`): commanded T, dl, dsigma."""
        return MeasurementLog(T=self.T, dl=self.dl, dsigma=self.dsigma, source=source)

    def truth(self) -> dict:
        """The truth as JSON data: ``{"p0": [6], "sigma0": [n], "l0": [n], "poses": [[6], ...]}``;
        ``poses`` are p_1..p_lam (the unknowns of Eq. 20), not p0."""
        return {
            "p0": self.p0.tolist(),
            "sigma0": self.sigma0.tolist(),
            "l0": self.l0.tolist(),
            "poses": self.poses[1:].tolist(),
        } | ({} if self.swivel_torque is None else {"swivel_torque": np.asarray(self.swivel_torque).tolist()}) \
          | ({} if self.swivel_friction is None else {"swivel_friction": np.asarray(self.swivel_friction).tolist()})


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
    simulation: ValueError. Returns a :class:`cdprlib.io.logs.MeasurementLog` with the
    commanded set-points.
    """
    if model.tension_std > 0:
        raise ValueError("a tension set-point error moves the poses: use simulate_acquisition")
    if not acq.model.ideal:
        raise ValueError("noisy_log needs the ideal acquisition of the set-points")
    dl, dsigma = measure(acq.l, acq.sigma, model, seed)
    return MeasurementLog(T=acq.T, dl=dl, dsigma=dsigma)


def simulate_acquisition(
    robot,
    T0=None,
    Tm=None,
    lam=None,
    model: MeasurementModel | None = None,
    seed: int | None = 0,
    start_pose=None,
    starts: int = 400,
    equilibria_seed: int = 0,
    tol: float = 1e-12,
    progress: bool = False,
    swivel_torque=None,
    swivel_friction=None,
    setpoints=None,
) -> Acquisition:
    """Simulate the acquisition procedure of Sec. 4 on ``robot``, or one along given set-points.

    The set-points are those of Sec. 4 (:func:`tension_schedule` of T0, Tm, lam) or, with
    ``setpoints``, any path: the platform follows them in order, quasi-statically (the
    controller moves linearly from each row to the next), and a measurement set is recorded
    at every row k >= 1. Everything else (the tension error, the start equilibrium, the
    continuation, the pulleys' torques and friction, the measurement) is the same.

    Parameters
    ----------
    robot : Robot
    T0, Tm : (n,) start and maximum tensions, N (Tm > T0 > 0); None with ``setpoints``.
    lam : number of measurement sets, a positive multiple of 2n; None with ``setpoints``.
    model : optional :class:`MeasurementModel` (default: ideal measurements).
    seed : seed of the measurement model's random draws.
    start_pose : (6,) optional; picks the start equilibrium when T0 has several stable
        ones (see :func:`start_equilibrium`). With a tension error the start equilibrium
        is the one for the perturbed T0, reached from this pose or from the unique stable
        equilibrium for the commanded T0.
    starts, equilibria_seed : the multi-start of :func:`cdprlib.equilibria.static_equilibria` for the start.
    tol : static-solve tolerance (relative to m g).
    progress : a progress bar of the continuation over the set-points on stderr; off by default.
    swivel_torque : optional (2n,) torques [a_1, b_1, ..., a_n, b_n] (N m) on the swivel pulleys
        (:mod:`cdprlib.pulley_torque`): each pulley rests turned out of its cable's plane by
        delta_i, balanced by the cable's restoring torque at the true tensions, and its
        encoder reads sigma_i + delta_i. The platform and the cable lengths are those of
        the aligned pulleys (the model's first order).
    swivel_friction : optional (n,) friction torques f_i >= 0 (N m) of the pulleys' hinges: moving
        into a set, pulley i stops short of its balance by f_i (:func:`cdprlib.pulley_torque.friction_torque`),
        or stays where it was when its net torque there is within +-f_i (set by set: ``_with_friction``).
    setpoints : optional (K + 1, n) tension set-points, N, finite and > 0, K >= 1 (e.g. an
        acquisition plan, :func:`cdprlib.io.plan.read_plan`): row 0 is the start tensions,
        rows 1..K the sets, in the order visited; a row may repeat the previous one (the
        platform keeps its pose). Instead of T0, Tm and lam, which must then be None.

    Returns
    -------
    Acquisition
        Its arrays have K + 1 rows (``lam`` = K with ``setpoints``). Its :meth:`~Acquisition.to_log`
        is a valid measurement log for K >= 3 (:data:`cdprlib.io.logs.MIN_LAMBDA`).

    Raises
    ------
    ValueError (lam, tensions, set-points; T0, Tm, lam given with ``setpoints``),
    AcquisitionError naming k (no unique stable start, a lost or unstable equilibrium).
    """
    model = MeasurementModel() if model is None else model
    T = _commanded(robot, T0, Tm, lam, setpoints)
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
    torque = _pulley_values(swivel_torque, 2 * robot.n, "swivel_torque", "[a_1, b_1, ...]")
    friction = _pulley_values(swivel_friction, robot.n, "swivel_friction", "[f_1, ..., f_n] >= 0")
    if friction is not None and (friction < 0).any():
        raise ValueError(f"swivel_friction must be >= 0, got {friction.tolist()!r}")
    if torque is not None or friction is not None:
        a, b = (0.0, 0.0) if torque is None else torques(torque, robot.n)
        kappa = stiffness(robot, kin, T_act)
        delta = misalignment(kin.sigma, kappa, a, b)
        if friction is not None:
            delta = _with_friction(sigma, kin.sigma, kappa, a, b, friction)
        if not np.isfinite(delta).all():
            k = int(np.argwhere(~np.isfinite(delta))[0, 0])
            raise AcquisitionError(f"k = {k}: a pulley's torque exceeds the cable's restoring torque (no balance)", k=k)
        sigma = sigma + delta
    l = kin.l
    dl, dsigma = measure(l, sigma, model, seed)
    return Acquisition(
        T=T, T_actual=T_act, poses=poses, sigma=sigma, l=l, dl=dl, dsigma=dsigma, margin=margin,
        model=model, seed=seed, swivel_torque=torque, swivel_friction=friction,
    )


def _commanded(robot, T0, Tm, lam, setpoints) -> np.ndarray:
    """The (K + 1, n) commanded set-points, N: ``tension_schedule(T0, Tm, lam)`` or the checked
    ``setpoints`` (exactly one of the two given); ValueError otherwise."""
    if setpoints is None:
        if T0 is None or Tm is None or lam is None:
            raise ValueError("simulate_acquisition needs T0, Tm and lam (the schedule of Sec. 4) or setpoints")
        T = tension_schedule(T0, Tm, lam)
        if T.shape[1] != robot.n:
            raise ValueError(f"T0 has {T.shape[1]} values, the robot has {robot.n} cables")
        return T
    given = [name for name, v in (("T0", T0), ("Tm", Tm), ("lam", lam)) if v is not None]
    if given:
        raise ValueError(f"setpoints replace T0, Tm and lam; {', '.join(given)} given too: pass one or the other")
    try:
        T = np.array(setpoints, dtype=float, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"setpoints must be an array of numbers, N ({exc})") from None
    if T.ndim != 2 or T.shape[0] < 2 or T.shape[1] != robot.n:
        raise ValueError(f"setpoints must have shape (K + 1, n) = (K + 1, {robot.n}) with K >= 1 (the start row "
                         f"and at least one set), got {T.shape}")
    bad = ~np.isfinite(T) | ~(T > 0)
    if bad.any():
        k, i = (int(x) for x in np.argwhere(bad)[0])
        raise ValueError(f"setpoints must be finite and > 0 N (a slack cable is not modelled): row k = {k}, "
                         f"cable {i + 1} is {float(T[k, i])!r}")
    return T


def _with_friction(sigma, plane, kappa, a, b, friction) -> np.ndarray:
    """(K, n) the pulleys' misalignments along the acquisition with hinge friction, set by set:
    pulley i rests at r_{k-1}; where the net torque there, -kappa sin(r - sigma_k) + a cos(r) +
    b sin(r), is within +-f_i the hinge holds it (it stays), else it moves the way that torque
    pushes (m = its sign) and stops at the balance with the friction -f_i m
    (:func:`cdprlib.pulley_torque.misalignment`). The start rests at the balance without friction.

    sigma : (K, n) the cables' planes' angles unwrapped; plane : (K, n) the same wrapped
    (Eq. 3); kappa : (K, n); a, b : the bracket torques; friction : (n,)."""
    delta = np.empty_like(sigma)
    delta[0] = misalignment(plane[0], kappa[0], a, b)
    for k in range(1, sigma.shape[0]):
        rest = sigma[k - 1] + delta[k - 1]  # the pulley's angle, unwrapped like sigma
        off = rest - sigma[k]
        phi = plane[k] + off  # the rest in the pulley frame's angle
        net = -kappa[k] * np.sin(off) + a * np.cos(phi) + b * np.sin(phi)
        m = np.where(np.abs(net) > friction, np.sign(net), 0.0)
        moved = misalignment(plane[k], kappa[k], a, b, friction_torque(friction, m))
        delta[k] = np.where(m != 0, moved, off)
    return delta


def _pulley_values(values, count: int, name: str, what: str) -> np.ndarray | None:
    """``values`` as a float array of ``count`` finite values, or None; ValueError otherwise."""
    if values is None:
        return None
    v = np.asarray(values, float).ravel()
    if v.shape != (count,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be {count} finite values {what} N m, got {np.asarray(values).tolist()!r}")
    return v


#: The sensors a simulated log can record (:func:`sensor_log`); the T columns are always there.
LOG_SENSORS = ("swivel", "length", "accelerometer", "tension")


def sensor_log(acq: Acquisition, robot, sensors=("swivel", "length", "accelerometer"), acc_std: float | None = None,
               seed: int | None = 0, source: str | None = None) -> MeasurementLog:
    """The measurement log of a simulated acquisition as a robot with ``sensors`` records it.

    acq : the :class:`Acquisition` (its dl, dsigma, commanded T, true poses); robot : the
    robot it was simulated on (for the accelerometer, f = R^T (-g) at the true poses,
    :func:`cdprlib.statics.specific_force`). The dl_i / dsigma_i columns are left out without
    "length" / "swivel"; acc_x, acc_y, acc_z are added with "accelerometer", with Gaussian
    noise of ``acc_std`` m/s^2 (default ``acq.model.acc_std``), drawn with ``seed``.
    ("tension" reads the T columns, always there.) ValueError for an unknown sensor.
    """
    sensors = tuple(sensors.replace(",", " ").split()) if isinstance(sensors, str) else tuple(sensors)
    unknown = [x for x in sensors if x not in LOG_SENSORS]
    if unknown:
        raise ValueError(f"unknown sensor {unknown[0]!r}: the sensors are {', '.join(LOG_SENSORS)}")
    acc = None
    if "accelerometer" in sensors:
        acc = specific_force(robot, inverse_kinematics(robot, acq.poses).R)
        sd = acq.model.acc_std if acc_std is None else acc_std
        if sd > 0:
            acc = acc + np.random.default_rng(seed).normal(0.0, sd, acc.shape)
    return MeasurementLog(T=acq.T, dl=acq.dl if "length" in sensors else None,
                          dsigma=acq.dsigma if "swivel" in sensors else None, source=source, acc=acc)

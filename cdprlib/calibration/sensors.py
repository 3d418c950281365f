r"""The measurement blocks and the systematic-parameter groups of the calibration residual.

The residual G_k of Eq. (20) of one measurement set k is a stack of *blocks*, one per sensor
the robot has, plus the equilibrium condition, always. Each block is a model of what a
sensor reads at the pose p_k, an analytic Jacobian (tested against finite differences in
tests/test_sensors.py) and a noise (the row weights). The blocks, in the row order of G_k:

===================  =====  ==============================================  ====================
sensors=             rows   residual                                         noise (``noise=``)
===================  =====  ==============================================  ====================
``"swivel"``         n      wrap(sigma(p_k) - sigma^0 - Delta sigma*_k),     ``dsigma_std`` rad
                            Eq. (19), swivel encoders (log ``dsigma_i``)
``"length"``         n      l(p_k) - l^0 - c o Delta l*_k, Eq. (18), winch   ``dl_std`` m
                            encoders (log ``dl_i``; c = 1 unless
                            winch-scale is estimated)
(equilibrium)        6 - n  F3(p_k), Eq. (13), always                        exact (F3_WEIGHT)
``"accelerometer"``  3      f(p_k) - f*_k, f = R^T (-g) in the platform      ``acc_std`` m/s^2
                            frame, an inclinometer / AHRS at rest (log
                            ``acc_x, acc_y, acc_z``)
``"tension"``        n      T(p_k) - T*_k, T of Eq. (12)                     ``tension_std`` N
                            (:func:`cdprlib.statics.tensions`), load cells
                            (the log's T columns, in newtons)
===================  =====  ==============================================  ====================

Pose Jacobians (rows of B_k, Eq. 22): Eq. (23) for sigma and l, Eq. (28) for F3; for the
accelerometer, with d R = [omega]x R and omega = H d eps (Eq. 24),
d f = -R^T (omega x (-g)), i.e. d f/d p = [0, R^T [-g]x H]; for the tensions, differentiating
J_a^T T = W_a, d T/d p = -J_a^{-T} K_a with K the matrix of Eq. (28) (the same K as dF3/dp).

The accelerometer gives 3 rows but only 2 independent equations on the pose:
``||f|| = ||g||`` at every pose, so the count of equations (:func:`equation_count`) takes 2 for it.

Parameter groups (``estimate=``)
--------------------------------
Systematic parameters estimated along with the start pose join the shared ("border")
unknowns of Eq. (21), after sigma^0 (with swivel encoders) and l^0 (with winch encoders):

* ``"winch-scale"`` (n): one factor c_i per winch: the true length increment is c_i times
  the logged one (a transmission ratio or drum radius off by c_i - 1). Nominal 1. Needs the
  winch encoders. Jacobian: -Delta l*_{k,i} on the length row i.
* ``"swivel-axis"`` (2n): two small tilt angles (alpha_i, beta_i) per pulley, rad: the true
  pulley frame is the nominal one turned about D_i by R_i = exp(alpha_i [i_i]x) exp(beta_i [j_i]x)
  (i_i, j_i the nominal frame's axes; the swivel axis k_i tilts with it; rows of the true
  ``frames[i]`` = R_i applied to the nominal rows). Nominal 0. A frame turned by a small
  rotation omega (base frame) reads, for the attachment point A_i, what the nominal frame
  reads for the point D_i + Rot(-omega)(a_i - d_i): so with v = a_i - d_i, for any scalar q
  of the cable (sigma, l, psi) with base-frame gradient g_q = dq/da (Eqs. 23, 27),
  dq/d omega = g_q x v, and the cable direction t_i = Rot(omega) t(...) gives
  dt/d omega = -[t]x + w sin(psi) (dsigma/d omega)^T + n (dpsi/d omega)^T (Eq. 26). The
  angular velocities of the parameters are omega_alpha = i_i and omega_beta =
  exp(alpha_i [i_i]x) j_i. The equilibrium and tension rows follow through K (Eq. 28).

Refused, with the reason (:data:`REFUSED_GROUPS`): ``"swivel-offset"`` (a zero offset of
each swivel encoder, or a turn of the pulley frame about its swivel axis k_i) and
``"length-offset"`` (a zero offset of each winch encoder): sigma^0 and l^0 are unknowns
already, and an offset shifts every sigma_i(p_k) (or l_i) by the same constant, so its
Jacobian column equals the column of sigma^0_i (l^0_i): only the sum is identifiable.

References: [IMC19]_, Eqs. (13), (18)-(28).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "SENSORS",
    "DEFAULT_SENSORS",
    "PARAMETER_GROUPS",
    "REFUSED_GROUPS",
    "SENSOR_COLUMNS",
    "IdentifiabilityError",
    "check_sensors",
    "check_estimate",
    "group_size",
    "nominal_parameters",
    "tilt_rotations",
    "tilted_frames",
    "specific_force",
    "equation_count",
    "count_sentence",
    "sensor_log",
]

#: The sensors of ``calibrate(sensors=...)``, in the row order of G_k (the equilibrium rows
#: of Eq. 13 come after ``"length"``, always).
SENSORS = ("swivel", "length", "accelerometer", "tension")

#: The sensors of the paper (Eqs. 18-19): the default whenever the log holds them.
DEFAULT_SENSORS = ("swivel", "length")

#: The log columns each sensor reads.
SENSOR_COLUMNS = {"swivel": "dsigma_i", "length": "dl_i", "accelerometer": "acc_x, acc_y, acc_z",
                  "tension": "T_i (in newtons)"}

#: The parameter groups of ``calibrate(estimate=...)``: name -> one-line description.
PARAMETER_GROUPS = {
    "winch-scale": "one factor per winch: true length increment = factor x logged increment (nominal 1)",
    "swivel-axis": "two tilt angles (alpha_i about i_i, beta_i about j_i, rad) of each pulley frame, hence of "
                   "its swivel axis k_i, about D_i (nominal 0)",
}

#: Groups that are refused, with the reason.
REFUSED_GROUPS = {
    "swivel-offset": "a swivel-encoder offset (or a turn of the pulley frame about its swivel axis) adds the same "
                     "constant to sigma_i(p_k) at every set, so its Jacobian column equals that of sigma^0_i: it is "
                     "absorbed by the unknown start angles sigma^0 and is not separately identifiable",
    "length-offset": "a winch-encoder offset adds the same constant to l_i(p_k) at every set, so its Jacobian "
                     "column equals that of l^0_i: it is absorbed by the unknown start lengths l^0 and is not "
                     "separately identifiable",
}


class IdentifiabilityError(ValueError):
    """The chosen sensors and parameter groups cannot be estimated from this log (with the reason).

    ``report`` is the :class:`cdprlib.calibration.identify.IdentifiabilityReport` when the
    refusal comes from the Jacobian at the guess, None when it comes from the count.
    """

    def __init__(self, message: str, report=None) -> None:
        super().__init__(message)
        self.report = report


def _names(value, what: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        value = [x for x in value.replace(",", " ").split() if x]
    try:
        names = tuple(value)
    except TypeError:
        raise ValueError(f"{what} must be a sequence of names, got {value!r}") from None
    for x in names:
        if not isinstance(x, str):
            raise ValueError(f"{what} must be names (strings), got {x!r}")
    return names


def check_sensors(sensors) -> tuple[str, ...]:
    """The sensor names in canonical order (:data:`SENSORS`); ValueError for an unknown or repeated one.

    ``sensors`` : a sequence of names or a comma/space separated string. The equilibrium
    condition is not a sensor (always used); ``"equilibrium"`` is accepted and dropped.
    """
    names = [x for x in _names(sensors, "sensors") if x != "equilibrium"]
    for x in names:
        if x not in SENSORS:
            raise ValueError(f"unknown sensor {x!r}: the sensors are {', '.join(SENSORS)}")
        if names.count(x) > 1:
            raise ValueError(f"sensor {x!r} is given twice")
    if not ("swivel" in names or "length" in names):
        raise ValueError("the sensors must include the swivel encoders ('swivel') or the winch encoders "
                         "('length'): the calibration is made of their increments (Eqs. 18-19)")
    return tuple(x for x in SENSORS if x in names)


def check_estimate(estimate, sensors) -> tuple[str, ...]:
    """The parameter groups in canonical order (:data:`PARAMETER_GROUPS`); ValueError with the
    reason for an unknown, repeated or refused group, or one whose sensor is missing."""
    names = list(_names(estimate, "estimate"))
    for x in names:
        if x in REFUSED_GROUPS:
            raise ValueError(f"cannot estimate {x!r}: {REFUSED_GROUPS[x]}")
        if x not in PARAMETER_GROUPS:
            raise ValueError(f"unknown parameter group {x!r}: the groups are {', '.join(PARAMETER_GROUPS)}")
        if names.count(x) > 1:
            raise ValueError(f"parameter group {x!r} is given twice")
    if "winch-scale" in names and "length" not in sensors:
        raise ValueError("cannot estimate 'winch-scale' without the winch encoders (sensor 'length'): it scales "
                         "their increments")
    return tuple(x for x in PARAMETER_GROUPS if x in names)


def group_size(name: str, n: int) -> int:
    """Number of unknowns of a parameter group for n cables."""
    return {"winch-scale": n, "swivel-axis": 2 * n}[name]


def nominal_parameters(name: str, n: int) -> np.ndarray:
    """The nominal values of a group (what the robot file assumes): the start of the solve."""
    return np.ones(n) if name == "winch-scale" else np.zeros(group_size(name, n))


def _rodrigues(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) by ``angle`` (...,) about unit ``axis`` (..., 3)."""
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    K = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)
    outer = axis[..., :, None] * axis[..., None, :]
    return c * np.eye(3) + s * K + (1.0 - c) * outer


def tilt_rotations(frames, tilts) -> tuple[np.ndarray, np.ndarray]:
    """(R (n, 3, 3), omega (n, 2, 3)) of the swivel-axis tilts.

    frames : (n, 3, 3) the nominal pulley frames (rows i_i, j_i, k_i, base frame);
    tilts : (2n,) [alpha_1, beta_1, ..., alpha_n, beta_n] rad.
    R_i = exp(alpha_i [i_i]x) exp(beta_i [j_i]x) (base frame), and omega[i] = the angular
    velocities (base frame) of d/d alpha_i and d/d beta_i: i_i and exp(alpha_i [i_i]x) j_i.
    """
    F = np.asarray(frames, float)
    ab = np.asarray(tilts, float).reshape(-1, 2)
    Ra = _rodrigues(F[:, 0], ab[:, 0])
    Rb = _rodrigues(F[:, 1], ab[:, 1])
    R = Ra @ Rb
    omega = np.stack([F[:, 0], np.einsum("nij,nj->ni", Ra, F[:, 1])], axis=1)
    return R, omega


def tilted_frames(frames, tilts) -> np.ndarray:
    """The true pulley frames (n, 3, 3) of nominal ``frames`` tilted by ``tilts`` (2n,): row m of
    frame i is R_i applied to the nominal row m (:func:`tilt_rotations`)."""
    R, _ = tilt_rotations(frames, tilts)
    return np.einsum("nij,nmj->nmi", R, np.asarray(frames, float))


def specific_force(robot, R) -> np.ndarray:
    """What an accelerometer on the platform reads at rest, f = R^T (-g), shape (B, 3), m/s^2.

    R : (B, 3, 3) platform rotations (``Kinematics.R``); g = ``robot.gravity_vector`` (base
    frame); f is in the platform frame (axes along it): f = R^T [0, 0, 9.81] for gravity
    along -z.
    """
    return np.einsum("...ji,j->...i", np.asarray(R, float), -np.asarray(robot.gravity_vector, float))


def equation_count(n: int, lam: int, sensors, estimate=()) -> dict:
    """The count of equations and unknowns of Eq. (21) for a choice of sensors and groups.

    Per set: n rows for each of swivel, length and tension, 6 - n equilibrium rows, and 2
    independent equations from the accelerometer's 3 rows (``||f|| = ||g||``). Unknowns: 6 per set
    and the shared ones: sigma^0 (n, with swivel encoders), l^0 (n, with winch encoders)
    and each group's. Returns ``{"per_set", "equations", "unknowns", "shared",
    "min_lambda", "enough"}`` (``min_lambda`` None when no lam is enough).
    """
    sensors = tuple(sensors)
    per = (6 - n) + n * sum(x in sensors for x in ("swivel", "length", "tension")) + 2 * ("accelerometer" in sensors)
    shared = n * sum(x in sensors for x in ("swivel", "length")) + sum(group_size(g, n) for g in estimate)
    eqs, unk = lam * per, 6 * lam + shared
    min_lam = None if per <= 6 else max(1, math.ceil(shared / (per - 6)))
    return {"per_set": per, "equations": eqs, "unknowns": unk, "shared": shared, "min_lambda": min_lam,
            "enough": eqs >= unk}


def count_sentence(n: int, lam: int, sensors, estimate=()) -> str:
    """Why a choice fails the count (:func:`equation_count`), one sentence."""
    c = equation_count(n, lam, sensors, estimate)
    what = " + ".join(["equilibrium"] + list(sensors)) + (f", estimating {', '.join(estimate)}" if estimate else "")
    text = (f"not identifiable: with {what}, Eq. (21) has {c['equations']} equations ({c['per_set']} per set: "
            f"6 - n = {6 - n} equilibrium rows" + "".join(
                f", {2 if x == 'accelerometer' else n} {x}" for x in sensors)
            + f") for {c['unknowns']} unknowns (6 per set and {c['shared']} shared) at lam = {lam}")
    if c["min_lambda"] is None:
        text += "; no number of sets is enough: each set brings at most as many equations as pose unknowns"
    else:
        text += f"; it needs lam >= {c['min_lambda']}"
    return text


def sensor_log(acq, robot, sensors=("swivel", "length", "accelerometer"), acc_std: float | None = None,
               seed: int | None = 0, source: str | None = None):
    """The measurement log of a simulated acquisition as a robot with ``sensors`` records it.

    acq : :class:`cdprlib.acquisition.Acquisition` (its dl, dsigma, commanded T, true poses);
    robot : the robot it was simulated on (for the accelerometer, f = R^T (-g) at the true
    poses). The dl_i / dsigma_i columns are left out without "length" / "swivel"; acc_x,
    acc_y, acc_z are added with "accelerometer", with Gaussian noise of ``acc_std`` m/s^2
    (default ``acq.model.acc_std``), drawn with ``seed``. ("tension" reads the T columns,
    always there.)
    """
    from ..kinematics import inverse_kinematics
    from ..io.logs import MeasurementLog

    sensors = check_sensors(sensors)
    acc = None
    if "accelerometer" in sensors:
        acc = specific_force(robot, inverse_kinematics(robot, acq.poses).R)
        sd = acq.model.acc_std if acc_std is None else acc_std
        if sd > 0:
            acc = acc + np.random.default_rng(seed).normal(0.0, sd, acc.shape)
    return MeasurementLog(T=acq.T, dl=acq.dl if "length" in sensors else None,
                          dsigma=acq.dsigma if "swivel" in sensors else None, source=source, acc=acc)

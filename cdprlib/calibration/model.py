r"""The residual model of the self-calibration: G(X) of Eqs. (18)-(21) and its pose blocks.

Incremental encoders give, for each measurement set k = 1..lam, the swivel angles and
cable lengths only up to their unknown values sigma^0, l^0 at the start pose (Eqs. 16, 17,
19): sigma*_k = sigma^0 + Delta sigma*_k, l*_k = l^0 + Delta l*_k. Each set k contributes
the 6 + n equations of the forward geometrico-static problem (Eq. 15) at its own unknown
pose p_k,

.. math::

    G_k(X) = \begin{bmatrix} \mathrm{wrap}(\sigma(p_k) - \sigma^0 - \Delta\sigma^*_k) \\
             l(p_k) - l^0 - \Delta l^*_k \\ F_3(p_k) \end{bmatrix},

and stacking them (Eq. 20) gives lam (6 + n) equations in the 6 lam + 2n unknowns
X = [sigma^0; l^0; p_1; ...; p_lam] (:func:`pack_unknowns`), overdetermined for lam > 2.
Swivel-angle residuals are wrapped to (-pi, pi]; the measured Delta sigma* are unwrapped
(encoder counts), so the wrap only removes whole turns.

The Jacobian (Eq. 22) is an *arrow* matrix: row block k holds -I in the sigma^0 and l^0
columns (for the sigma and l rows), the (6 + n) x 6 block [d sigma/dp; d l/dp; dF3/dp] of
Eqs. (23)-(28) at p_k in the columns of p_k, and zeros elsewhere (98 % zeros at lam = 60).
:class:`CalibrationProblem` evaluates G and these blocks batched over the lam poses; the
per-pose block comes from a fused form of Eqs. (23)-(28) (:func:`fused_pose_block`,
tested against :func:`pose_block_reference`, which calls the core functions).

Weights
-------
Unweighted by default, as in the paper (the residual mixes rad, m and N). ``weights=``
multiplies the residual rows: an array broadcastable to (lam, 6 + n) (rows ordered
sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}), e.g. inverse standard deviations of the
measurements (:func:`cdprlib.uncertainty.measurement_weights`).

References: [IMC19]_, Secs. 3-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fgs import fgs_jacobian, wrap_angle
from ..kinematics import Kinematics, inverse_kinematics
from ..io.logs import MIN_LAMBDA, LogError, MeasurementLog
from ..rotation import cross
from ..statics import check_split, complement, external_wrench, geometric_jacobian, wrench_residual_jacobian
from .sparse import ArrowPattern

__all__ = [
    "PoseState",
    "CalibrationProblem",
    "check_log",
    "pack_unknowns",
    "fused_pose_block",
    "pose_block_reference",
]


def pack_unknowns(sigma0, l0, poses) -> np.ndarray:
    """X = [sigma^0; l^0; p_1; ...; p_lam] of Eq. (20), shape (2n + 6 lam,).

    sigma0, l0 : (n,) rad, m; poses : (lam, 6) p_1..p_lam (not p0). The one place where
    the layout of the unknowns is written; :meth:`CalibrationProblem.split_x` undoes it.
    """
    return np.concatenate([np.asarray(sigma0, float).ravel(), np.asarray(l0, float).ravel(),
                           np.asarray(poses, float).ravel()])


def check_log(robot, log) -> None:
    """Raise TypeError / :class:`cdprlib.logs.LogError` unless ``log`` is a usable log for ``robot``."""
    if not isinstance(log, MeasurementLog):
        raise TypeError(f"log must be a MeasurementLog (see cdprlib.logs.read_log), got {type(log).__name__}")
    if log.n != robot.n:
        raise LogError(f"the log has n = {log.n} cables, the robot {robot.name!r} has {robot.n}", source=log.source)
    if log.lam < MIN_LAMBDA:  # MeasurementLog already enforces it; kept for clarity
        raise LogError(f"lam = {log.lam} < {MIN_LAMBDA}: Eq. (21) is underdetermined", source=log.source)


@dataclass
class PoseState:
    """What the residual computes at the lam poses and the Jacobian reuses.

    Attributes
    ----------
    kin : Kinematics
        At the poses, batch shape (lam,).
    J : (lam, n, 6) ndarray
        The geometric Jacobian of Eq. (9), base frame.
    Jinv : (lam, n, n) ndarray
        J_a^{-T} (Eq. 12).
    T : (lam, n) ndarray
        The tensions of Eq. (12), N.
    F3 : (lam, 6 - n) ndarray
        The static residual of Eq. (13), N or N m.
    """

    kin: Kinematics
    J: np.ndarray
    Jinv: np.ndarray
    T: np.ndarray
    F3: np.ndarray


def _inv_small(M: np.ndarray) -> np.ndarray | None:
    """Batched inverse of M (B, k, k); closed forms for k <= 3, LAPACK above. None if singular.

    At these sizes LAPACK's per-matrix overhead dominates: the adjugate formulas are
    several times faster for a few hundred 3 x 3 matrices.
    """
    k = M.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if k == 1:
            inv = 1.0 / M
        elif k == 2:
            a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
            det = a * d - b * c
            inv = np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]
        elif k == 3:
            c0, c1, c2 = M[..., :, 0], M[..., :, 1], M[..., :, 2]
            r0 = cross(c1, c2)
            det = np.einsum("...i,...i->...", c0, r0)
            inv = np.stack([r0, cross(c2, c0), cross(c0, c1)], -2) / det[..., None, None]
        else:
            try:
                inv = np.linalg.inv(M)
            except np.linalg.LinAlgError:
                return None
    if not np.isfinite(inv).all():
        return None
    return inv


def fused_pose_block(robot, st: PoseState, split) -> np.ndarray:
    r"""[d sigma/dp; d l/dp; dF3/dp] at every pose, shape (lam, 6 + n, 6): Eqs. (23)-(28), fused.

    Parameters
    ----------
    robot : Robot
    st : PoseState
        The kinematics and statics at the lam poses (:meth:`CalibrationProblem.evaluate`).
    split : tuple of int
        The J_a wrench coordinates of Eq. (13) (:func:`cdprlib.statics.check_split`).

    Notes
    -----
    The same quantities as :func:`cdprlib.fgs.fgs_jacobian`, arranged for speed (tested
    against it): the three kinds of rows of Eqs. (23) and (27) come from one cross product,
    K = sum_i T_i dJ_i^T/dp - dW/dp (T from Eq. 12) is Eq. (25) contracted with the
    tensions before it is formed (:func:`cdprlib.statics.wrench_residual_jacobian`, from
    these rows),
    and Eq. (28) reads dF3/dp = K_u - J_u^T J_a^{-T} K_a.
    """
    dsig, dl, K = _fused_parts(robot, st)
    ac, uc = list(split), list(complement(tuple(split)))
    dF3 = K[:, uc, :] - np.swapaxes(st.J[..., uc], -1, -2) @ (st.Jinv @ K[:, ac, :])  # Eq. (28)
    return np.concatenate([dsig, dl, dF3], axis=1)


def _fused_parts(robot, st: PoseState):
    """(d sigma/dp (lam, n, 6), d l/dp (lam, n, 6), K (lam, 6, 6)) of :func:`fused_pose_block`:
    Eq. (23) and K = sum_i T_i dJ_i^T/dp - dW/dp of Eq. (28)."""
    kin = st.kin
    ar, w, t, nv, H, T = kin.a_rel, kin.w, kin.t, kin.n, kin.H, st.T
    X = np.stack([w, t, nv], axis=-2)  # (lam, n, 3 kinds, 3)
    CH = cross(ar[..., None, :], X) @ H[:, None]  # (a' x x)^T H, Eqs. (23), (27)
    dsig = np.concatenate([w, CH[:, :, 0]], axis=-1) / kin.s[..., None]  # Eq. (23)
    dl = np.concatenate([t, CH[:, :, 1]], axis=-1)  # Eq. (23)
    dpsi = np.concatenate([nv, CH[:, :, 2]], axis=-1) / kin.rho_norm[..., None]  # Eq. (27)
    K = wrench_residual_jacobian(robot, kin, T, dsigma=dsig, dpsi=dpsi)  # contracted Eq. (25)
    return dsig, dl, K


def pose_block_reference(robot, P, split=None) -> np.ndarray:
    """The per-pose block of Eq. (22) from the core functions (:func:`cdprlib.fgs.fgs_jacobian`), (lam, 6 + n, 6).

    P : (lam, 6) poses. The slow, obviously-right path :func:`fused_pose_block` is tested
    against, and the unweighted block of Eq. (15) at a single pose.
    """
    return fgs_jacobian(robot, inverse_kinematics(robot, P), split)


class CalibrationProblem:
    """G(X) of Eq. (20) for one log, batched over the lam poses, with its per-pose blocks.

    The default (the paper's): sensors ("swivel", "length"), nothing else estimated:
    X = [sigma0 (n); l0 (n); p_1 (6); ...; p_lam (6)], size 2n + 6 lam
    (:func:`pack_unknowns`), and the residual is ordered pose by pose: rows k (6 + n) =
    [sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}] of set k (rad, m, N or N m), times
    ``weights``. The Jacobian strategies (:mod:`cdprlib.calibration.jacobians`) and the
    solvers (:mod:`cdprlib.calibration.solvers`) are built on four methods:
    :meth:`evaluate` (kinematics and statics at the poses), :meth:`residual_at` (G from
    them), :meth:`residual_state` (both), :meth:`pose_block` (the B_k blocks of Eq. 22)
    and :meth:`shared_block` (the A_k blocks).

    Other sensors and parameter groups (:mod:`cdprlib.calibration.sensors`): the rows of
    set k are the blocks of ``sensors`` in the order [swivel (n), length (n), F3 (6 - n),
    accelerometer (3), tension (n)] (``row_slices``), and the shared ("border")
    unknowns s = [sigma0 (n, with "swivel"); l0 (n, with "length"); each group of
    ``estimate``] (``shared_slices``), X = [s; p_1; ...; p_lam]. The default keeps its
    own fast code (the fused block, the constant A), bit for bit.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    split : the J_a wrench coordinates of Eq. (13) (default :func:`cdprlib.statics.default_split`).
    weights : optional, broadcastable to (lam, m), finite and >= 0.
    sensors : the sensors used (default: ("swivel", "length"), or with a log that lacks some
        of them, the ones it holds among swivel, length, accelerometer). LogError when the
        log lacks the columns of a sensor asked for.
    estimate : parameter groups estimated with the start pose (default none).

    Attributes
    ----------
    n, lam, m : cables, measurement sets, rows per set (6 + n by default).
    ns : number of shared unknowns (2n by default).
    size, rows : number of unknowns (ns + 6 lam) and of residual rows (lam m).
    dsigma, dl : (lam, n) the measured increments of sets 1..lam, rad and m (zeros without the sensor).
    acc : (lam, 3) accelerometer readings (m/s^2) or None; T_meas : (lam, n) the T columns or None.
    w : (lam, m) weights or None.
    A : (lam, m, ns) the shared block of Eq. (22) where it is constant (weighted), else None.
    pattern : the sparsity structure of Eq. (22).
    """

    def __init__(self, robot, log: MeasurementLog, split=None, weights=None, sensors=None, estimate=()) -> None:
        from .sensors import DEFAULT_SENSORS, check_estimate, check_sensors

        check_log(robot, log)
        self.robot = robot
        self.split = check_split(robot, split)
        n, lam = robot.n, log.lam
        if sensors is None:
            have = log.sensors
            sensors = DEFAULT_SENSORS if all(x in have for x in DEFAULT_SENSORS) else have
        self.sensors = check_sensors(sensors)
        self.estimate = check_estimate(estimate, self.sensors)
        self.default = self.sensors == DEFAULT_SENSORS and not self.estimate
        cols = {"swivel": (log.dsigma, "dsigma_1"), "length": (log.dl, "dl_1"), "accelerometer": (log.acc, "acc_x")}
        for x in self.sensors:
            if x in cols and cols[x][0] is None:
                raise LogError(f"the log has no {cols[x][1]}.. columns, needed by the sensor {x!r} (a log may leave "
                               f"out the columns of a sensor the robot does not have; then do not select it)",
                               source=log.source, column=cols[x][1])
        if "tension" in self.sensors and not log.in_newtons:
            raise LogError(f"the sensor 'tension' reads the T columns as measured tensions in newtons; this log's are "
                           f"in {log.tension_unit!r}", source=log.source)
        self.n, self.lam = n, lam
        self.source = log.source
        self.dsigma = np.array(log.dsigma[1:]) if log.dsigma is not None else np.zeros((lam, n))  # (lam, n)
        self.dl = np.array(log.dl[1:]) if log.dl is not None else np.zeros((lam, n))
        self.acc = np.array(log.acc[1:]) if "accelerometer" in self.sensors else None
        self.T_meas = np.array(log.T[1:]) if "tension" in self.sensors else None
        self._start_rows = {"acc": None if log.acc is None else np.array(log.acc[:1]),
                            "T": np.array(log.T[:1])}
        # row layout
        sizes = {"swivel": n, "length": n, "equilibrium": 6 - n, "accelerometer": 3, "tension": n}
        order = [x for x in ("swivel", "length")
                 if x in self.sensors] + ["equilibrium"] + [x for x in ("accelerometer", "tension")
                                                             if x in self.sensors]
        self.row_slices, j = {}, 0
        for x in order:
            self.row_slices[x] = slice(j, j + sizes[x])
            j += sizes[x]
        self.m = j
        # shared unknowns
        from .sensors import group_size
        shared = [(x, n) for x, y in (("sigma0", "swivel"), ("l0", "length")) if y in self.sensors]
        shared += [(g, group_size(g, n)) for g in self.estimate]
        self.shared_slices, j = {}, 0
        for name, size in shared:
            self.shared_slices[name] = slice(j, j + size)
            j += size
        self.ns = j
        self.kinematic = "swivel-axis" in self.estimate  # the groups that change the kinematics
        self.size = self.ns + 6 * lam
        self.rows = lam * self.m
        self._set_weights(weights)
        self._robot_cache = None
        self.A = self._constant_A() if not self.kinematic else None
        if self.default:
            self.pattern = ArrowPattern(n, lam)
        else:
            from .sparse import BorderedPattern
            self.pattern = BorderedPattern(lam, self.m, self.ns)

    def _set_weights(self, weights) -> None:
        lam = self.lam
        if weights is None:
            self.w = None
            return
        w = np.asarray(weights, dtype=float)
        try:
            w = np.broadcast_to(w, (lam, self.m)).copy()
        except ValueError:
            what = "(lam, 6 + n)" if self.default else "(lam, m)"
            raise ValueError(f"weights must broadcast to {what} = {(lam, self.m)}, got shape {w.shape}") from None
        if not np.isfinite(w).all() or (w < 0).any():
            raise ValueError("weights must be finite and >= 0")
        self.w = w

    def _constant_A(self) -> np.ndarray:
        """A (lam, m, ns) when it does not depend on the point: -I for sigma0, l0 (Eqs. 18-19),
        -Delta l* for the winch scales; weighted."""
        n, lam = self.n, self.lam
        A = np.zeros((lam, self.m, self.ns))
        if self.default:
            A[:, np.arange(2 * n), np.arange(2 * n)] = -1.0
        else:
            self._fill_A(A, None)
        if self.w is not None:
            A *= self.w[..., None]
        return A

    def _fill_A(self, A, s, start: bool = False) -> None:
        """The point-independent entries of the unweighted A (lam, m, ns), in place; ``start``:
        of the start row (its increments are zero, so its winch-scale columns vanish)."""
        i = np.arange(self.n)
        rs, ss = self.row_slices, self.shared_slices
        if "sigma0" in ss:
            A[:, rs["swivel"].start + i, ss["sigma0"].start + i] = -1.0
        if "l0" in ss:
            A[:, rs["length"].start + i, ss["l0"].start + i] = -1.0
        if "winch-scale" in ss and not start:
            A[:, rs["length"].start + i, ss["winch-scale"].start + i] = -self.dl

    # ---- X <-> (s, P)
    def split_x(self, x):
        """x (ns + 6 lam,) -> (s (ns,) the shared unknowns, P (lam, 6)), views."""
        x = np.asarray(x, dtype=float)
        return x[: self.ns], x[self.ns:].reshape(self.lam, 6)

    def join_x(self, s, P) -> np.ndarray:
        """(s (ns,), P (lam, 6)) -> x (ns + 6 lam,), the inverse of :meth:`split_x`."""
        return np.concatenate([np.asarray(s, float).ravel(), np.asarray(P, float).ravel()])

    def shared(self, s) -> dict:
        """The shared unknowns s (ns,) by name: ``{"sigma0", "l0", <group>: array}`` (those present)."""
        s = np.asarray(s, float)
        return {name: s[sl] for name, sl in self.shared_slices.items()}

    def pack_shared(self, sigma0=None, l0=None, **groups) -> np.ndarray:
        """s (ns,) from sigma0, l0 (n,) and the groups (by name, ``winch_scale=`` etc.; nominal
        values where not given, :func:`cdprlib.calibration.sensors.nominal_parameters`)."""
        from .sensors import nominal_parameters
        s = np.empty(self.ns)
        for name, sl in self.shared_slices.items():
            if name == "sigma0":
                v = sigma0
            elif name == "l0":
                v = l0
            else:
                v = groups.get(name.replace("-", "_"))
                v = nominal_parameters(name, self.n) if v is None else v
            s[sl] = np.asarray(v, float).ravel()
        return s

    def x_from_guess(self, guess) -> np.ndarray:
        """X_guess for this problem from a :class:`~cdprlib.calibration.guess.CalibrationGuess` (nominal parameters)."""
        if self.default:
            return guess.x
        return self.join_x(self.pack_shared(guess.sigma0, guess.l0), guess.poses[1:])

    def robot_at(self, s=None):
        """The robot with the kinematic parameter groups of s applied (the swivel-axis tilts:
        :func:`cdprlib.calibration.sensors.tilted_frames`); ``self.robot`` without them."""
        if not self.kinematic or s is None:
            return self.robot
        import dataclasses

        from .sensors import tilted_frames
        tilts = np.asarray(s, float)[self.shared_slices["swivel-axis"]]
        key = tilts.tobytes()
        if self._robot_cache is not None and self._robot_cache[0] == key:
            return self._robot_cache[1]
        if not np.isfinite(tilts).all():
            return None
        robot = dataclasses.replace(self.robot, frames=tilted_frames(self.robot.frames, tilts))
        self._robot_cache = (key, robot)
        return robot

    # ---- the model
    def evaluate(self, P, s=None) -> PoseState | None:
        """Kinematics and statics at the poses P (lam', 6), any lam'; None where undefined.

        s : the shared unknowns, needed only when a kinematic group is estimated
        (``swivel-axis``: the kinematics is that of the tilted pulleys). Undefined: a cable
        cannot be modelled at some pose, or J_a is singular there.
        """
        robot = self.robot_at(s)
        if robot is None:
            return None
        kin = inverse_kinematics(robot, P, check=False)
        if not kin.valid.all():
            return None
        J = geometric_jacobian(kin)  # (lam, n, 6), rows [t^T, (a' x t)^T] (Eq. 9)
        W = external_wrench(robot, kin)  # (lam, 6)
        ac, uc = list(self.split), list(complement(self.split))
        Jinv = _inv_small(np.swapaxes(J[..., ac], -1, -2))  # J_a^{-T}
        if Jinv is None:
            return None
        T = np.einsum("kij,kj->ki", Jinv, W[:, ac])  # Eq. (12)
        F3 = np.einsum("kni,kn->ki", J[..., uc], T) - W[:, uc]  # Eq. (13)
        return PoseState(kin=kin, J=J, Jinv=Jinv, T=T, F3=F3)

    def residual_at(self, s, st: PoseState, weighted: bool = True) -> np.ndarray | None:
        """The residual G (lam, m) for the shared unknowns s (ns,) and the pose terms of
        ``st``, times the row weights unless ``weighted`` is False; None if it is not finite."""
        n = self.n
        r = np.empty((st.F3.shape[0], self.m))
        if self.default:
            r[:, :n] = wrap_angle(st.kin.sigma - s[:n] - self.dsigma)  # Eq. (19)
            r[:, n:2 * n] = st.kin.l - s[n:] - self.dl  # Eq. (18)
            r[:, 2 * n:] = st.F3  # Eq. (13)
        else:
            self._blocks_residual(r, s, st, self.dsigma, self.dl, self.acc, self.T_meas)
        if not np.isfinite(r).all():
            return None
        if weighted and self.w is not None:
            r *= self.w
        return r

    def _blocks_residual(self, r, s, st, dsigma, dl, acc, T_meas) -> None:
        """Fill r (lam, m) block by block (the module docstring of :mod:`.sensors`)."""
        rs, sh = self.row_slices, self.shared(s)
        if "swivel" in rs:  # Eq. (19)
            r[:, rs["swivel"]] = wrap_angle(st.kin.sigma - sh["sigma0"] - dsigma)
        if "length" in rs:  # Eq. (18), the winch scales c: true increment = c x logged
            scale = sh.get("winch-scale")
            r[:, rs["length"]] = st.kin.l - sh["l0"] - (dl if scale is None else scale * dl)
        r[:, rs["equilibrium"]] = st.F3  # Eq. (13)
        if "accelerometer" in rs:  # f = R^T (-g), platform frame
            from .sensors import specific_force
            r[:, rs["accelerometer"]] = specific_force(self.robot, st.kin.R) - acc
        if "tension" in rs:  # Eq. (12) against the load cells
            r[:, rs["tension"]] = st.T - T_meas

    def residual_state(self, s, P):
        """(r (lam, m) weighted, PoseState) at (s, P), or None where the model is not defined."""
        st = self.evaluate(P, s)
        if st is None:
            return None
        r = self.residual_at(s, st)
        return None if r is None else (r, st)

    def pose_block(self, st: PoseState, weighted: bool = True) -> np.ndarray:
        """The per-pose blocks B_k (lam, m, 6) of Eq. (22) at the poses of ``st``
        (:func:`fused_pose_block` by default), times the row weights unless ``weighted`` is False."""
        if self.default:
            B = fused_pose_block(self.robot, st, self.split)
        else:
            B = self._blocks_pose(st)
        if weighted and self.w is not None:
            B = B * self.w[..., None]
        return B

    def _blocks_pose(self, st: PoseState) -> np.ndarray:
        """B (lam, m, 6) block by block: Eqs. (23), (28), the accelerometer and the tensions."""
        rs = self.row_slices
        dsig, dl, K = _fused_parts(self.robot, st)
        ac, uc = list(self.split), list(complement(self.split))
        dT = -(st.Jinv @ K[:, ac, :])  # d T/dp from J_a^T T = W_a
        B = np.empty((dsig.shape[0], self.m, 6))
        if "swivel" in rs:
            B[:, rs["swivel"]] = dsig
        if "length" in rs:
            B[:, rs["length"]] = dl
        B[:, rs["equilibrium"]] = K[:, uc, :] + np.swapaxes(st.J[..., uc], -1, -2) @ dT  # Eq. (28)
        if "accelerometer" in rs:  # d f = R^T [-g]x omega, omega = H d eps
            B[:, rs["accelerometer"], :3] = 0.0
            from ..rotation import skew
            B[:, rs["accelerometer"], 3:] = np.swapaxes(st.kin.R, -1, -2) @ skew(-self.robot.gravity_vector) \
                @ st.kin.H
        if "tension" in rs:
            B[:, rs["tension"]] = dT
        return B

    def shared_block(self, s, st: PoseState, weighted: bool = True) -> np.ndarray:
        """The shared blocks A_k (lam, m, ns) of Eq. (22) at (s, poses of ``st``), weighted
        unless ``weighted`` is False: -I for sigma0 and l0, -Delta l* for the winch scales,
        and the swivel-axis columns (:mod:`cdprlib.calibration.sensors`)."""
        if self.A is not None and st.F3.shape[0] == self.lam:
            if weighted or self.w is None:
                return self.A
            return self.A / np.where(self.w == 0, 1.0, self.w)[..., None]
        A = np.zeros((st.F3.shape[0], self.m, self.ns))
        self._fill_A(A, s)
        if self.kinematic:
            self._tilt_columns(A, s, st)
        if weighted and self.w is not None:
            A *= self.w[..., None]
        return A

    def _tilt_columns(self, A, s, st: PoseState) -> None:
        """The swivel-axis columns of A (unweighted), in place: see :mod:`.sensors`."""
        from .sensors import tilt_rotations
        n, rs = self.n, self.row_slices
        kin = st.kin
        _, omega = tilt_rotations(self.robot.frames, np.asarray(s, float)[self.shared_slices["swivel-axis"]])
        v = kin.a - self.robot.d  # (lam, n, 3)
        gs = kin.w / kin.s[..., None]
        gp = kin.n / kin.rho_norm[..., None]
        # dq/d theta = omega . (g_q x v), (lam, n, 2)
        dsig = np.einsum("ncj,knj->knc", omega, cross(gs, v))
        dl = np.einsum("ncj,knj->knc", omega, cross(kin.t, v))
        dpsi = np.einsum("ncj,knj->knc", omega, cross(gp, v))
        # dt/d theta = omega x t + w sin(psi) dsigma + n dpsi, (lam, n, 2, 3)
        dt = cross(np.broadcast_to(omega[None], dsig.shape + (3,)), kin.t[:, :, None, :]) \
            + (kin.w * np.sin(kin.psi)[..., None])[:, :, None, :] * dsig[..., None] \
            + kin.n[:, :, None, :] * dpsi[..., None]
        Tdt = st.T[:, :, None, None] * dt
        K = np.concatenate([Tdt, cross(np.broadcast_to(kin.a_rel[:, :, None, :], Tdt.shape), Tdt)], axis=-1)
        lam = K.shape[0]
        K = np.swapaxes(K.reshape(lam, 2 * n, 6), 1, 2)  # (lam, 6, 2n): column 2i + c is (cable i, angle c)
        ac, uc = list(self.split), list(complement(self.split))
        dT = -(st.Jinv @ K[:, ac, :])
        cols = self.shared_slices["swivel-axis"]
        i2 = np.repeat(np.arange(n), 2)
        j = np.arange(cols.start, cols.stop)
        if "swivel" in rs:
            A[:, rs["swivel"].start + i2, j] += dsig.reshape(lam, 2 * n)
        if "length" in rs:
            A[:, rs["length"].start + i2, j] += dl.reshape(lam, 2 * n)
        A[:, rs["equilibrium"], cols] += K[:, uc, :] + np.swapaxes(st.J[..., uc], -1, -2) @ dT
        if "tension" in rs:
            A[:, rs["tension"], cols] += dT

    # ---- the start set (Eq. 15 and its generalization)
    def start_residual(self, s, Q) -> tuple | None:
        """(r (1, m) unweighted, PoseState) of the start row k = 0 at the pose Q (1, 6), for the
        shared unknowns s: zero increments, the start's accelerometer reading and tensions; the
        equations that give p0 (Eq. 15 with these sensors). None where undefined."""
        st = self.evaluate(Q, s)
        if st is None:
            return None
        r = np.empty((1, self.m))
        z = np.zeros((1, self.n))
        self._blocks_residual(r, s, st, z, z, self._start_rows["acc"] if self.acc is not None else None,
                              self._start_rows["T"] if self.T_meas is not None else None)
        return (r, st) if np.isfinite(r).all() else None

    def start_blocks(self, s, Q) -> tuple[np.ndarray, np.ndarray] | None:
        """(A0 (m, ns), B0 (m, 6)): the Jacobian of the start row k = 0
        (:meth:`start_residual`) with respect to the shared unknowns and to the start pose Q
        (1, 6), unweighted; None where undefined. The increments of the start set are zero by
        definition, so the winch-scale columns vanish; -1 in the sigma0 / l0 columns, and the
        swivel-axis columns of :meth:`shared_block`."""
        s = np.asarray(s, float)
        st = self.evaluate(np.asarray(Q, float).reshape(1, 6), s)
        if st is None:
            return None
        A = np.zeros((1, self.m, self.ns))
        self._fill_A(A, s, start=True)
        if self.kinematic:
            self._tilt_columns(A, s, st)
        B = self.pose_block(st, weighted=False)
        return A[0], B[0]

    # ---- flat forms (scipy's least_squares, tests, linearisations)
    def residual(self, x) -> np.ndarray:
        """G(X) flat, shape (lam m,); NaN where the model is not defined (scipy shrinks the step)."""
        out = self.residual_state(*self.split_x(x))
        if out is None:
            return np.full(self.rows, np.nan)
        return out[0].ravel()

    def blocks(self, x) -> tuple[np.ndarray, np.ndarray]:
        """The analytic blocks (A (lam, m, ns), B (lam, m, 6)) of Eq. (22) at x, weighted.

        Raises ValueError where the model is not defined.
        """
        s, P = self.split_x(x)
        st = self.evaluate(P, s)
        if st is None:
            raise ValueError("the Jacobian is not defined at this point (a cable cannot be modelled, "
                             "or J_a of Eq. (13) is singular)")
        return self.shared_block(s, st), self.pose_block(st)

    def jacobian(self, x):
        """The analytic Jacobian (22) at x as CSR (lam m, ns + 6 lam)."""
        return self.pattern.assemble(*self.blocks(x))

    def assemble(self, A, B):
        """Eq. (22) as CSR from its blocks (:meth:`ArrowPattern.assemble`)."""
        return self.pattern.assemble(A, B)

    def sparsity(self):
        """The sparsity pattern of Eq. (22) (ones), for scipy's ``jac_sparsity=``."""
        return self.pattern.sparsity()

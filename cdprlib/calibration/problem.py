r"""G(X) of Eq. (21) and its Jacobian (Eq. 22), as a stack of measurement blocks: the only residual.

Incremental encoders give, for each measurement set k = 1..lam, the swivel angles and
cable lengths only up to their unknown values sigma^0, l^0 at the start pose (Eqs. 16, 17,
19). Each set contributes the rows of its measurement blocks at its own unknown pose p_k
(:mod:`cdprlib.calibration.blocks`; for the paper's sensors the 6 + n equations of the
forward geometrico-static problem, Eq. 15),

.. math::

    G_k(X) = \begin{bmatrix} \mathrm{wrap}(\sigma(p_k) - \sigma^0 - \Delta\sigma^*_k) \\
             l(p_k) - l^0 - \Delta l^*_k \\ F_3(p_k) \end{bmatrix},

and stacking them (Eq. 20) gives lam m equations in the ns + 6 lam unknowns
X = [s; p_1; ...; p_lam] (:mod:`cdprlib.calibration.layout`), overdetermined for lam > 2
with the paper's sensors.

The Jacobian (Eq. 22) is an *arrow* matrix: row block k holds A_k = dG_k/ds in the shared
columns (-I in the sigma^0 and l^0 columns of the swivel and length rows for the paper's
sensors), the m x 6 block B_k = dG_k/dp_k in the columns of p_k (Eqs. 23-28) and zeros
elsewhere (:mod:`cdprlib.calibration.sparse`). :class:`CalibrationProblem` evaluates G and
these blocks batched over the lam poses (and over many points of the unknowns at once, for
the search): the model at the poses once (:func:`cdprlib.calibration.state.evaluate`), then
each block's rows.

Weights
-------
Unweighted by default, as in the paper (the residual mixes rad, m and N). ``weights=``
multiplies the residual rows: an array broadcastable to (lam, m) (rows ordered as
``row_slices``), e.g. inverse standard deviations of the measurements
(:func:`cdprlib.noise.row_weights`).

References: [IMC19]_, Secs. 3-4.
"""

from __future__ import annotations

import copy

import numpy as np

from ..io.logs import MIN_LAMBDA, LogError, MeasurementLog
from ..statics import check_split
from .blocks import DEFAULT_SENSORS, GROUPS, MEASUREMENTS, BlockInput, offset_pattern
from .blocks import swivel_axis
from .layout import make_layout
from .sparse import BorderedPattern
from .state import PoseState, evaluate, pose_rates

__all__ = ["CalibrationProblem", "check_log"]


#: An increment no robot could make: a length increment above this many times the robot's
#: size (the largest distance between two pulleys plus the platform's and the pulleys' own
#: size), or a swivel increment above pi (half a turn of a pulley between the start and a
#: set). Such logs are in the wrong unit (cm, mm, degrees), and the solver would spend tens
#: of seconds on them before failing.
MAX_DL_PER_SIZE = 3.0
MAX_DSIGMA = np.pi


def robot_size(robot) -> float:
    """A length scale of ``robot``, m: the largest distance between two pulley points d_i, plus
    twice the largest attachment distance and pulley radius."""
    d = np.asarray(robot.d, float)
    span = float(np.max(np.linalg.norm(d[:, None] - d[None], axis=-1)))
    return span + 2.0 * float(np.max(np.linalg.norm(robot.attachment, axis=-1))) + 2.0 * float(np.max(robot.radius))


def _check_increments(robot, log) -> None:
    """LogError for an increment no robot could make (:data:`MAX_DL_PER_SIZE`, :data:`MAX_DSIGMA`),
    naming the set, the column and the likely unit."""
    size = robot_size(robot)
    for name, data, limit, unit in (("dl", log.dl, MAX_DL_PER_SIZE * size, "m: in cm or mm?"),
                                    ("dsigma", log.dsigma, MAX_DSIGMA, "rad: in degrees?")):
        if data is None:
            continue
        big = np.abs(np.asarray(data, float)) > limit
        if big.any():
            k, i = (int(v) for v in np.argwhere(big)[0])
            what = (f"{MAX_DL_PER_SIZE:g} x the robot's size ({size:.3g} m)" if name == "dl"
                    else "pi (half a turn of the pulley)")
            raise LogError(f"{name}_{i + 1} = {float(data[k, i]):.6g} at k = {k} is more than {what}: no robot makes "
                           f"that increment; {int(big.sum())} value(s) like it. The column must be in {unit}",
                           source=log.source, k=k, column=f"{name}_{i + 1}")


def check_log(robot, log) -> None:
    """Raise TypeError / :class:`cdprlib.io.logs.LogError` unless ``log`` is a usable log for ``robot``
    (its cable count, its number of sets, increments a robot could make)."""
    if not isinstance(log, MeasurementLog):
        raise TypeError(f"log must be a MeasurementLog (see cdprlib.io.logs.read_log), got {type(log).__name__}")
    if log.n != robot.n:
        raise LogError(f"the log has n = {log.n} cables, the robot {robot.name!r} has {robot.n}", source=log.source)
    if log.lam < MIN_LAMBDA:  # MeasurementLog already enforces it; kept for clarity
        raise LogError(f"lam = {log.lam} < {MIN_LAMBDA}: Eq. (21) is underdetermined", source=log.source)
    _check_increments(robot, log)


def _readings(log: MeasurementLog, layout) -> tuple[dict, dict]:
    """Each measurement block's readings for the sets 1..lam (lam, rows) and for the start row
    k = 0 (1, rows; the increments are zero there, as the log checks); LogError for a missing one."""
    sets, start = {}, {}
    for kind in layout.row_slices:
        block = MEASUREMENTS[kind]
        if kind == "equilibrium":
            continue
        data = block.readings(log)
        if data is None:
            raise LogError(f"the log has no {block.row_names(log.n)[0]}.. columns, needed by the sensor {kind!r} (a "
                           f"log may leave out the columns of a sensor the robot does not have; then do not select "
                           "it)", source=log.source, column=block.row_names(log.n)[0])
        sets[kind] = np.array(data[1:])
        start[kind] = np.array(data[:1])
    return sets, start


def _constant_columns(problem, A, readings) -> np.ndarray:
    """The point-independent entries of the unweighted A (N, m, ns) of ``problem``, in place: -I
    for each block's offset (sigma^0, l^0; Eqs. 18-19) and the columns of the groups that do not
    come through the kinematics (the winch scales: -Delta l*)."""
    for kind, rows in problem.row_slices.items():
        offset = MEASUREMENTS[kind].OFFSET
        if offset in problem.shared_slices:
            r, c = np.nonzero(offset_pattern(kind, problem.n))
            A[:, rows.start + r, problem.shared_slices[offset].start + c] = -1.0
    inp = BlockInput(robot=problem.robot, state=None, lead=(A.shape[0],), shared={}, readings=readings)
    for g in problem.estimate:
        for kind, rows in problem.row_slices.items():
            cols = GROUPS[g].columns(inp, kind)
            if cols is not None:
                A[:, rows, problem.shared_slices[g]] = cols
    return A


def _weights(problem, weights) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(w (lam, m) or None, A (lam, m, ns) weighted or None): the checked row weights of ``problem``
    and its constant shared block (None when a group changes the geometry)."""
    lam, m = problem.lam, problem.m
    w = None
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        try:
            w = np.broadcast_to(w, (lam, m)).copy()
        except ValueError:
            raise ValueError(f"weights must broadcast to (lam, m) = {(lam, m)}, got shape {w.shape}") from None
        if not np.isfinite(w).all() or (w < 0).any():
            raise ValueError("weights must be finite and >= 0")
    if not problem.layout.constant_shared:
        return w, None
    A = _constant_columns(problem, np.zeros((lam, m, problem.ns)), problem.readings)
    return w, (A if w is None else A * w[..., None])


class CalibrationProblem:
    """G(X) of Eq. (21) for one log, batched over the lam poses, with its Jacobian blocks.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    split : the J_a wrench coordinates of Eq. (13) (default :func:`cdprlib.statics.default_split`).
    weights : optional, broadcastable to (lam, m), finite and >= 0.
    sensors : the measurement blocks (default: ("swivel", "length"), or with a log that lacks some
        of them, the ones it holds among swivel, length, accelerometer); LogError when the log
        lacks the columns of a sensor asked for.
    estimate : parameter groups estimated with the start pose (default none).

    Attributes
    ----------
    robot, split, layout : the robot, the split and the :class:`~cdprlib.calibration.layout.Layout`.
    n, lam, m, ns, size, rows, sensors, estimate, row_slices, shared_slices : those of the layout.
    readings : dict kind -> (lam, rows) each block's readings for the sets 1..lam.
    dsigma, dl : (lam, n) the measured increments (zeros without the sensor).
    w : (lam, m) weights or None.
    A : (lam, m, ns) the shared block of Eq. (22), weighted, where it does not depend on the
        point (no estimated group changes the geometry or has columns that depend on the
        point, :attr:`~cdprlib.calibration.layout.Layout.constant_shared`), else None.
    pattern : the :class:`~cdprlib.calibration.sparse.BorderedPattern` of Eq. (22).
    prior : a :class:`~cdprlib.calibration.prior.Prior` on the shared unknowns, or None (the
        default; :meth:`with_prior`).
    """

    def __init__(self, robot, log: MeasurementLog, split=None, weights=None, sensors=None, estimate=()) -> None:
        check_log(robot, log)
        if sensors is None:
            have = log.sensors
            sensors = DEFAULT_SENSORS if all(x in have for x in DEFAULT_SENSORS) else have
        layout = make_layout(robot.n, log.lam, sensors, estimate)
        self.readings, self.start_readings = _readings(log, layout)
        if "tension" in layout.sensors and not log.in_newtons:
            raise LogError(f"the sensor 'tension' reads the T columns as measured tensions in newtons; this log's are "
                           f"in {log.tension_unit!r}", source=log.source)
        self.robot, self.split, self.layout, self.source = robot, check_split(robot, split), layout, log.source
        # the layout's numbers, by name (plain attributes: the residual reads them at every evaluation)
        self.n, self.lam, self.m, self.ns, self.size, self.rows = (layout.n, layout.lam, layout.m, layout.ns,
                                                                   layout.size, layout.rows)
        self.sensors, self.estimate, self.kinematic = layout.sensors, layout.estimate, layout.kinematic
        self.row_slices, self.shared_slices = layout.row_slices, layout.shared_slices
        zeros = np.zeros((layout.lam, layout.n))
        self.dsigma, self.dl = self.readings.get("swivel", zeros), self.readings.get("length", zeros)
        self._tilted = None  # (tilts as bytes, the tilted robot): the last robot_at
        self.pattern = BorderedPattern(layout)
        self.w, self.A = _weights(self, weights)
        self.prior = None


    def with_prior(self, prior) -> CalibrationProblem:
        """The same problem with a :class:`~cdprlib.calibration.prior.Prior` on its shared unknowns
        (or None): the fit is then the MAP (:mod:`cdprlib.calibration.prior`)."""
        new = copy.copy(self)
        new.prior = prior
        return new

    def with_weights(self, weights) -> CalibrationProblem:
        """The same problem with other row weights (the log, layout and pattern shared, not rebuilt)."""
        new = copy.copy(self)
        new.w, new.A = _weights(self, weights)
        return new

    # ---- X <-> (s, P), the layout's
    def split_x(self, x):
        """x (..., ns + 6 lam) -> (s (..., ns), P (..., lam, 6)), views."""
        return self.layout.split(x)

    def join_x(self, s, P) -> np.ndarray:
        """(s (ns,), P (lam, 6)) -> x (ns + 6 lam,)."""
        return self.layout.join(s, P)

    def x_from_guess(self, guess) -> np.ndarray:
        """X_guess for this problem from a :class:`~cdprlib.calibration.guess.CalibrationGuess`
        (the groups at their nominal values; the other blocks' offsets, such as the inclinometer's
        yaw offset, fitted to the guessed poses by the block's ``offset_start``)."""
        offsets = {MEASUREMENTS[k].OFFSET: MEASUREMENTS[k].offset_start(guess.poses[1:], self.readings[k])
                   for k in self.row_slices if hasattr(MEASUREMENTS[k], "offset_start")}
        return self.layout.join(self.layout.pack_shared(guess.sigma0, guess.l0, offsets), guess.poses[1:])

    # ---- the model
    def robot_at(self, s=None):
        """The robot with the groups of s that change the geometry applied (the swivel-axis
        tilts); ``self.robot`` without them; None where they are not finite."""
        if not self.kinematic or s is None:
            return self.robot
        tilts = np.asarray(s, float)[self.shared_slices[swivel_axis.NAME]]
        key = tilts.tobytes()
        if self._tilted is None or self._tilted[0] != key:
            self._tilted = (key, swivel_axis.tilted_robot(self.robot, tilts))
        return self._tilted[1]

    def evaluate(self, P, s=None) -> PoseState | None:
        """Kinematics and statics at the poses P (N, 6), any N; None where undefined
        (:func:`cdprlib.calibration.state.evaluate`). s: the shared unknowns, needed only when
        a group changes the geometry."""
        robot = self.robot_at(s)
        return None if robot is None else evaluate(robot, self.split, P)

    def _input(self, s, st: PoseState, readings: dict) -> BlockInput:
        s = np.asarray(s, float)
        N = st.F3.shape[0]
        if s.ndim == 1:
            lead, shared = (N,), self.layout.shared(s)
        else:  # b points at once: their shared unknowns broadcast over their poses
            lead = (s.shape[0], N // s.shape[0])
            shared = {name: v[:, None, :] for name, v in self.layout.shared(s).items()}
        robot = self.robot_at(s) if s.ndim == 1 else self.robot
        return BlockInput(robot=robot, state=st, lead=lead, shared=shared, readings=readings)

    def residual_at(self, s, st: PoseState, weighted: bool = True, readings=None, check: bool = True):
        """Eq. (21): the residual G(X) of the calibration, (lead..., m): each set's rows are its
        measurement blocks' (Eqs. 18, 19, 13 for the paper's sensors; :mod:`.blocks`) at the
        shared unknowns s (ns,) or (b, ns) and the poses of ``st`` (lam or b lam of them), times
        the row weights unless ``weighted`` is False.

        readings : the blocks' readings (default: the sets 1..lam). With ``check`` None is
        returned when G is not finite; without, it is returned as it is.
        """
        inp = self._input(s, st, self.readings if readings is None else readings)
        r = np.empty(inp.lead + (self.m,))
        for kind, rows in self.row_slices.items():
            r[..., rows] = MEASUREMENTS[kind].residual(inp)
        if check and not np.isfinite(r).all():
            return None
        if weighted and self.w is not None:
            r *= self.w
        return r

    def residual_state(self, s, P):
        """(r (lam, m) weighted, PoseState) at (s, P), or None where the model is not defined."""
        st = self.evaluate(P, s)
        if st is None:
            return None
        r = self.residual_at(s, st)
        return None if r is None else (r, st)

    def pose_block(self, st: PoseState, weighted: bool = True, s=None, readings=None) -> np.ndarray:
        """The pose blocks B_k (N, m, 6) of Eq. (22) at the poses of ``st``: each block's
        Jacobian of the pose rates (:func:`cdprlib.calibration.state.pose_rates`), times the row
        weights unless ``weighted`` is False. ``s`` (ns,): the shared unknowns, needed when an
        estimated group changes the pose blocks (``swivel-torque``, ``swivel-friction``; ValueError
        without); ``readings``: the blocks' readings at the poses (default: the sets 1..lam)."""
        turns = any(MEASUREMENTS[k].ANGULAR for k in self.row_slices)  # rows that read the angular rates
        rates = pose_rates(self.robot, st, angular=turns)
        shared = {}
        if self.layout.pointwise:
            if s is None:
                raise ValueError(f"the pose blocks depend on the groups {', '.join(self.layout.pointwise)}: pass s")
            values = self.layout.shared(s)
            shared = {g: values[g] for g in self.layout.pointwise}
        inp = BlockInput(robot=self.robot, state=st, lead=(st.F3.shape[0],), shared=shared,
                         readings=self.readings if readings is None else readings)
        B = np.empty((st.F3.shape[0], self.m, 6))
        for kind, rows in self.row_slices.items():
            B[:, rows] = MEASUREMENTS[kind].jacobian(inp, rates)
        if weighted and self.w is not None:
            B = B * self.w[..., None]
        return B

    def shared_block(self, s, st: PoseState, weighted: bool = True, readings=None) -> np.ndarray:
        """The shared blocks A_k (N, m, ns) of Eq. (22) at (s, poses of ``st``), weighted unless
        ``weighted`` is False: the constant columns, and the columns of the groups that change
        the geometry, each block's Jacobian of the group's rates (:mod:`.blocks.swivel_axis`)."""
        N = st.F3.shape[0]
        if self.A is not None and N == self.lam and readings is None:
            if weighted or self.w is None:
                return self.A
            return self.A / np.where(self.w == 0, 1.0, self.w)[..., None]
        readings = self.readings if readings is None else readings
        A = _constant_columns(self, np.zeros((N, self.m, self.ns)), readings)
        values = self.layout.shared(s)
        pointwise = {g: values[g] for g in self.layout.pointwise}
        if self.kinematic:
            tilts = np.asarray(s, float)[self.shared_slices[swivel_axis.NAME]]
            rates = swivel_axis.rates(self.robot, st, tilts)
            inp = BlockInput(robot=self.robot, state=st, lead=(N,), shared=pointwise, readings=readings)
            cols = self.shared_slices[swivel_axis.NAME]
            for kind, rows in self.row_slices.items():
                if swivel_axis.pattern(kind, self.n) is not None:
                    A[:, rows, cols] += MEASUREMENTS[kind].jacobian(inp, rates)
        if pointwise:
            inp = BlockInput(robot=self.robot, state=st, lead=(N,), shared=pointwise, readings=readings)
            for g in pointwise:
                for kind, rows in self.row_slices.items():
                    cols = GROUPS[g].point_columns(inp, kind)
                    if cols is not None:
                        A[:, rows, self.shared_slices[g]] += cols
        if weighted and self.w is not None:
            A *= self.w[..., None]
        return A

    # ---- the start set (the rows of Eq. 15 with these sensors)
    def start_residual(self, s, Q) -> tuple | None:
        """(r (1, m) unweighted, PoseState) of the start row k = 0 at the pose Q (1, 6), for the
        shared unknowns s: zero increments, the start's accelerometer reading and tensions; the
        equations that give p0 (Eq. 15 with these sensors). None where undefined."""
        st = self.evaluate(Q, s)
        if st is None:
            return None
        r = self.residual_at(s, st, weighted=False, readings=self.start_readings)
        return None if r is None else (r, st)

    def start_blocks(self, s, Q) -> tuple[np.ndarray, np.ndarray] | None:
        """(A0 (m, ns), B0 (m, 6)): the Jacobian of the start row (:meth:`start_residual`) with
        respect to the shared unknowns and to the start pose Q, unweighted; None where undefined."""
        s = np.asarray(s, float)
        st = self.evaluate(np.asarray(Q, float).reshape(1, 6), s)
        if st is None:
            return None
        A = self.shared_block(s, st, weighted=False, readings=self.start_readings)
        return A[0], self.pose_block(st, weighted=False, s=s, readings=self.start_readings)[0]

    # ---- flat forms (scipy's least_squares, tests, linearisations)
    def residual(self, x) -> np.ndarray:
        """G(X) flat, shape (lam m,); NaN where the model is not defined (scipy shrinks the step)."""
        out = self.residual_state(*self.split_x(x))
        return np.full(self.rows, np.nan) if out is None else out[0].ravel()

    def blocks(self, x) -> tuple[np.ndarray, np.ndarray]:
        """The analytic blocks (A (lam, m, ns), B (lam, m, 6)) of Eq. (22) at x, weighted.
        Raises ValueError where the model is not defined."""
        s, P = self.split_x(x)
        st = self.evaluate(P, s)
        if st is None:
            raise ValueError("the Jacobian is not defined at this point (a cable cannot be modelled, "
                             "or J_a of Eq. (13) is singular)")
        return self.shared_block(s, st), self.pose_block(st, s=s)

    def jacobian(self, x):
        """Eq. (22): the analytic Jacobian dG/dX of Eq. (21) at x, as CSR (lam m, ns + 6 lam): the
        shared blocks A_k (:meth:`shared_block`) and the pose blocks B_k (:meth:`pose_block`)
        in the bordered pattern (:class:`~cdprlib.calibration.sparse.BorderedPattern`)."""
        return self.pattern.assemble(*self.blocks(x))

    def assemble(self, A, B):
        """The Jacobian of Eq. (22) as CSR from its blocks (:meth:`BorderedPattern.assemble`)."""
        return self.pattern.assemble(A, B)

    def sparsity(self):
        """The sparsity pattern of Eq. (22) (ones), for scipy's ``jac_sparsity=``."""
        return self.pattern.sparsity()

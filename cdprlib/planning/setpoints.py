r"""Safe set-points for a planned acquisition: the candidates, their equilibria, and the moves between them.

A planned acquisition is a sequence of tension set-points T_1, ..., T_K visited from the
start tensions T0, the controller moving linearly from one to the next (the moves of Sec. 4
are such straight lines, one cable at a time). A set-point is *safe* (:func:`check_poses`,
:func:`move`) when

* every tension of the straight move to it lies within the limits (the limits are a box, so
  the end points suffice);
* the platform follows the move quasi-statically: the equilibrium at each intermediate
  set-point is reached by continuation from the previous one, and is stable under tension
  control (:func:`cdprlib.continuation.follow_equilibria`; a fold of the branch, where the
  real platform would jump, is refused);
* the equilibrium reached is the set-point's own (:func:`candidate_equilibria`, reached
  from the start): a set-point whose equilibrium depends on the way there has more than one
  stable equilibrium, and is refused as ambiguous;
* every cable stays clear of its swivel axis (:func:`cdprlib.design.axis_clearance` at least
  ``min_clearance``) and the platform's reference point inside the workspace box, all
  along the move.

:class:`SafetyLimits` also carries the limits of the two determinacy checks (each set's pose
and tensions determined by its own readings), which the planner applies with the
candidates' information (:func:`cdprlib.planning.information.determined`).

The candidates (:func:`candidate_pool`) are the corners of the tension box (every cable at
its lower or upper limit), the set-points of the Sec. 4 design (each cable alone at
``levels`` tensions, the others at T0) and ``random`` set-points drawn (seeded) in the box,
each of their tensions at a limit with probability ``snap``; the planner chooses among them.
The set-points on the faces of the box inform most: on the paper's robot, against the
std of its lambda = 60 schedule, a plan from 200 uniform random candidates needed 27 sets,
with the corners and the Sec. 4 set-points added 22, and with half the random tensions
snapped to a limit 17 (the planning study measures it). Their equilibria are found
all at once, from the start pose (:func:`candidate_equilibria`).

Frames and units: poses [x, y, z, phi, theta, chi] in the base frame (m, rad), tensions N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..continuation import AcquisitionError, accepted_step, follow_equilibria, tangent_step, tension_vector
from ..calibration.evidence.identifiability import IDENTIFIABILITY_TOL
from ..design import axis_clearance
from ..equilibria import solve_static, stability
from ..kinematics import KinematicsError

__all__ = ["SafetyLimits", "candidate_pool", "candidate_equilibria", "safe_candidates", "check_poses", "Move", "move",
           "MIN_CLEARANCE", "MIN_TENSION_Z", "MIN_POSE_DETERMINACY", "SUBSTEPS", "MAX_CORNER_CABLES", "MOVE_KINDS"]

#: The default smallest angle between a cable (D_i -> A_i) and its swivel axis, rad: near 0
#: the swivel angle of Eq. (3) is singular.
MIN_CLEARANCE = math.radians(10.0)
#: The default smallest tension determinacy of a set (``SafetyLimits.min_tension_z``).
#: On a random 5-cable robot whose plan took sets below 1 (down to 0.26), 14 % of the
#: simulated calibrations gave no answer (most did not converge within the iteration limit)
#: and half were flagged inadmissible (the planning chapter of the book).
MIN_TENSION_Z = 1.0
#: The default smallest pose determinacy of a set (``SafetyLimits.min_pose_determinacy``,
#: :func:`cdprlib.planning.information.pose_determinacy`): ten times the calibration's
#: identifiability limit, since the calibration judges it at poses the noise has moved. On
#: the lab's IRMA4U geometry a plan without this check took a set at 1.3e-6 (its other sets
#: above 9e-5), and half its simulated calibrations were not identifiable or did not
#: converge (the planning chapter of the book).
MIN_POSE_DETERMINACY = 10.0 * IDENTIFIABILITY_TOL
#: Intermediate set-points at which a move is checked (the continuation may take more).
SUBSTEPS = 4
#: The box's corners are candidates up to this many cables (2^n of them).
MAX_CORNER_CABLES = 8


@dataclass(frozen=True)
class SafetyLimits:
    """What a planned set-point must respect (module docstring).

    Attributes
    ----------
    tension_min, tension_max : (n,) the tension limits per cable, N, 0 < min < max.
    box : ((3,), (3,)) lower and upper corner of the workspace box for the platform's
        reference point P in the base frame, m, or None (no box).
    min_clearance : the smallest angle between a cable and its swivel axis, rad.
    min_tension_z : the smallest tension determinacy of a set, min_i T_i / std(T_i) with the
        std its own readings leave (:func:`cdprlib.planning.information.tension_determinacy`);
        0 turns the check off.
    min_pose_determinacy : the smallest pose determinacy of a set, in [0, 1]
        (:func:`cdprlib.planning.information.pose_determinacy`); 0 turns the check off.
    """

    tension_min: np.ndarray
    tension_max: np.ndarray
    box: tuple | None = None
    min_clearance: float = MIN_CLEARANCE
    min_tension_z: float = MIN_TENSION_Z
    min_pose_determinacy: float = MIN_POSE_DETERMINACY

    @classmethod
    def make(cls, n: int, tension_min, tension_max, box=None, min_clearance: float = MIN_CLEARANCE,
             min_tension_z: float = MIN_TENSION_Z, min_pose_determinacy: float = MIN_POSE_DETERMINACY):
        """Checked limits for n cables (ValueError naming what is wrong); scalars are broadcast."""
        lo = tension_vector(np.broadcast_to(np.asarray(tension_min, float), (n,)), "tension_min", n)
        hi = tension_vector(np.broadcast_to(np.asarray(tension_max, float), (n,)), "tension_max", n)
        if not (hi > lo).all():
            j = int(np.flatnonzero(~(hi > lo))[0])
            raise ValueError(f"tension_max must exceed tension_min: cable {j + 1} has {lo[j]:g} .. {hi[j]:g} N")
        if box is not None:
            b_lo, b_hi = (np.asarray(v, float).reshape(3) for v in box)
            if not (np.isfinite(b_lo).all() and np.isfinite(b_hi).all() and (b_hi > b_lo).all()):
                raise ValueError(f"the box needs finite corners with lower < upper, got {b_lo.tolist()} .. {b_hi.tolist()}")
            box = (b_lo, b_hi)
        if not (isinstance(min_clearance, (int, float)) and 0.0 <= min_clearance < math.pi / 2):
            raise ValueError(f"min_clearance must be an angle in [0, pi/2) rad, got {min_clearance!r}")
        if isinstance(min_tension_z, bool) or not (isinstance(min_tension_z, (int, float)) and
                                                   0.0 <= min_tension_z < math.inf):
            raise ValueError(f"min_tension_z must be a finite number >= 0, got {min_tension_z!r}")
        if isinstance(min_pose_determinacy, bool) or not (isinstance(min_pose_determinacy, (int, float)) and
                                                          0.0 <= min_pose_determinacy <= 1.0):
            raise ValueError(f"min_pose_determinacy must be a number in [0, 1], got {min_pose_determinacy!r}")
        return cls(lo, hi, box, float(min_clearance), float(min_tension_z), float(min_pose_determinacy))

    def holds_tensions(self, T) -> np.ndarray:
        """(...,) bool: each set-point of T (..., n) within the limits (to 1e-9 N)."""
        T = np.asarray(T, float)
        return ((T >= self.tension_min - 1e-9) & (T <= self.tension_max + 1e-9)).all(-1)


def candidate_pool(T0, limits: SafetyLimits, *, levels: int = 6, random: int = 300, snap: float = 0.5,
                   seed: int = 0) -> np.ndarray:
    """The candidate set-points, (C, n) N (module docstring).

    The 2^n corners of the box of the limits (for n <= :data:`MAX_CORNER_CABLES`), each cable
    alone at ``levels`` tensions evenly spaced from its lower to its upper limit (the others
    at T0), then ``random`` set-points uniform in the box (``numpy.random.default_rng(seed)``),
    each tension moved to its lower or upper limit (even odds) with probability ``snap``.
    Duplicates and T0 itself are dropped, order kept.
    """
    if not 0.0 <= snap <= 1.0:
        raise ValueError(f"snap must be a probability in [0, 1], got {snap!r}")
    T0 = np.asarray(T0, float)
    n = T0.size
    rows = []
    if n <= MAX_CORNER_CABLES:
        bits = (np.arange(2 ** n)[:, None] >> np.arange(n)[None, :]) & 1
        rows.extend(np.where(bits == 1, limits.tension_max[None, :], limits.tension_min[None, :]))
    for j in range(n):
        for t in np.linspace(limits.tension_min[j], limits.tension_max[j], max(int(levels), 2)):
            row = T0.copy()
            row[j] = t
            rows.append(row)
    rng = np.random.default_rng(seed)
    span = limits.tension_max - limits.tension_min
    inner = limits.tension_min + rng.uniform(size=(int(random), n)) * span
    at_limit = rng.uniform(size=inner.shape) < snap
    upper = rng.uniform(size=inner.shape) < 0.5
    rows.extend(np.where(at_limit, np.where(upper, limits.tension_max, limits.tension_min), inner))
    pool = np.asarray(rows, float).reshape(-1, n)
    _, first = np.unique(np.round(pool, 9), axis=0, return_index=True)
    keep = np.sort(first)
    pool = pool[keep]
    return pool[~np.all(np.abs(pool - T0) <= 1e-12, axis=1)]


def candidate_equilibria(robot, T0, p0, pool, tol: float = 1e-10, max_halvings: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The equilibrium of each candidate set-point, reached from the start: (poses (C, 6), ok (C,)).

    All the candidates move together along their straight moves from T0 (a batched
    continuation): each takes steps of its own size, 1/:data:`SUBSTEPS` of its move at first,
    each step a first-order prediction (:func:`cdprlib.continuation.tangent_step`) and a solve
    of Eq. (9) (:func:`cdprlib.equilibria.solve_static`, one batched call for all the
    candidates at each round), accepted as the continuation accepts one
    (:func:`cdprlib.continuation.accepted_step`). A refused step is halved, an accepted one
    doubles the next (up to the first size), as in :func:`cdprlib.continuation.follow_equilibria`;
    a candidate that needs a step below 2^-max_halvings of the first is lost (a fold on
    the way: the set-point is not reachable from the start). Every end pose is checked
    stable under tension control; ``ok`` is False (and the pose NaN) where none is reached.
    """
    pool = np.asarray(pool, float)
    T0 = np.asarray(T0, float)
    C = pool.shape[0]
    P = np.broadcast_to(np.asarray(p0, float), (C, 6)).copy()
    t = np.zeros(C)
    h0 = 1.0 / SUBSTEPS
    h = np.full(C, h0)
    lost = np.zeros(C, bool)
    dT = pool - T0[None, :]
    while True:
        idx = np.flatnonzero((t < 1.0) & ~lost)
        if idx.size == 0:
            break
        t_to = np.minimum(t[idx] + h[idx], 1.0)
        T_from = T0[None, :] + t[idx, None] * dT[idx]
        T_to = T0[None, :] + t_to[:, None] * dT[idx]
        dp = tangent_step(robot, P[idx], T_from, T_to)
        pred = P[idx] + dp
        sol = solve_static(robot, T_to, pred, tol=tol)
        good = accepted_step(sol, pred, dp) & np.isfinite(sol.poses).all(-1)
        P[idx[good]], t[idx[good]] = sol.poses[good], t_to[good]
        h[idx[good]] = np.minimum(2.0 * h[idx[good]], h0)
        h[idx[~good]] *= 0.5
        lost[idx[~good]] = h[idx[~good]] < h0 * 2.0 ** -max_halvings
    ok = ~lost
    idx = np.flatnonzero(ok)
    if idx.size:
        ok[idx] = stability(robot, P[idx], pool[idx])[2]  # T (B, n): each pose under its own set-point
    P[~ok] = np.nan
    return P, ok


def check_poses(robot, poses, limits: SafetyLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose checks of a set-point, batched: (clear (B,) bool, inside (B,) bool, clearance (B,) rad).

    poses : (B, 6). clearance is the smallest angle between a cable and its swivel axis
    (:func:`cdprlib.design.axis_clearance` per pose); clear where it is at least
    ``limits.min_clearance``; inside where P lies in ``limits.box`` (always without a box).
    """
    poses = np.asarray(poses, float).reshape(-1, 6)
    clearance = np.array([axis_clearance(robot, p[None, :]).min() for p in poses])
    clear = clearance >= limits.min_clearance
    if limits.box is None:
        inside = np.ones(poses.shape[0], bool)
    else:
        lo, hi = limits.box
        inside = ((poses[:, :3] >= lo) & (poses[:, :3] <= hi)).all(-1)
    return clear, inside, clearance


def safe_candidates(robot, T0, p0, limits: SafetyLimits, *, levels: int = 6, random: int = 300, snap: float = 0.5,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray, int]:
    """The candidates safe at their own equilibrium: (pool (C, n) N, poses (C, 6), the number drawn).

    :func:`candidate_pool` (``levels``, ``random``, ``snap``, ``seed``) from the start tensions
    T0 (n,) at the start pose p0 (6,), each candidate's equilibrium reached from the start
    (:func:`candidate_equilibria`), kept where it is reached, stable, clear of the swivel
    axes and inside the box (:func:`check_poses`).
    """
    pool = candidate_pool(T0, limits, levels=levels, random=random, snap=snap, seed=seed)
    poses, ok = candidate_equilibria(robot, T0, p0, pool)
    clear, inside, _ = check_poses(robot, np.where(ok[:, None], poses, np.asarray(p0, float)[None, :]), limits)
    safe = ok & clear & inside
    return pool[safe], poses[safe], int(pool.shape[0])


#: Why a move is refused (``Move.kind``), in the order :func:`move` checks.
MOVE_KINDS = ("tension outside the limits", "jump or lost stability", "near a swivel axis", "outside the box",
              "ambiguous set-point")


@dataclass(frozen=True)
class Move:
    """A straight move of the set-points and what the platform does along it.

    Attributes
    ----------
    ok : whether the move is safe (module docstring); reason : why not ("" when ok); kind :
        the reason's class, one of :data:`MOVE_KINDS` ("" when ok).
    pose : (6,) the equilibrium reached at the end (NaN when lost).
    margin : the smallest stability margin along the move (smallest Hessian eigenvalue of
        the potential, :func:`cdprlib.continuation.follow_equilibria`), N m or N.
    clearance : the smallest cable-to-swivel-axis angle along the move, rad.
    """

    ok: bool
    reason: str
    pose: np.ndarray
    margin: float
    clearance: float
    kind: str = ""


def move(robot, T_from, p_from, T_to, limits: SafetyLimits, expected=None, substeps: int = SUBSTEPS,
         tol: float = 1e-10) -> Move:
    """The straight move from set-point T_from (n,), at the equilibrium p_from (6,), to T_to (n,).

    Checked at ``substeps`` evenly spaced set-points (the continuation refines as it needs),
    each equilibrium stable, clear of the swivel axes and in the box. ``expected`` (6,): the
    set-point's own equilibrium (:func:`candidate_equilibria`); the move is refused as
    ambiguous when it ends elsewhere (by more than 1e-6 in any coordinate, m or rad).
    """
    T_from, T_to = np.asarray(T_from, float), np.asarray(T_to, float)
    nan = np.full(6, np.nan)
    if not limits.holds_tensions(T_to):
        return Move(False, "a tension outside the limits", nan, math.nan, math.nan, MOVE_KINDS[0])
    path = T_from[None, :] + np.linspace(0.0, 1.0, int(substeps) + 1)[:, None] * (T_to - T_from)[None, :]
    try:
        poses, margin = follow_equilibria(robot, path, np.asarray(p_from, float), tol=tol)
    except (AcquisitionError, KinematicsError, np.linalg.LinAlgError) as exc:
        return Move(False, f"the platform would jump or lose stability ({exc})", nan, math.nan, math.nan, MOVE_KINDS[1])
    clear, inside, clearance = check_poses(robot, poses[1:], limits)
    m, c = float(margin[1:].min()), float(clearance.min())
    if not clear.all():
        return Move(False, f"a cable within {math.degrees(c):.3g} deg of its swivel axis", poses[-1], m, c, MOVE_KINDS[2])
    if not inside.all():
        return Move(False, "the platform would leave the box", poses[-1], m, c, MOVE_KINDS[3])
    if expected is not None and not (np.abs(poses[-1] - expected) <= 1e-6).all():
        return Move(False, "another equilibrium than the set-point's own (ambiguous set-point)", poses[-1], m, c,
                    MOVE_KINDS[4])
    return Move(True, "", poses[-1], m, c)

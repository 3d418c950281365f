r"""How much the answer depends on the model: p0 refitted under the choices a careful user could defend.

The covariance, the bias and the jackknife (:mod:`cdprlib.calibration.evidence`) say how
uncertain p0 is *given the model*. On a real robot the model is not exact (the pulleys'
torques, a winch's ratio, a pulley's mounting), and the weights of a fit in mixed units
are a choice. :func:`model_spread` refits the log under each of these alternatives
(:data:`WEIGHTINGS`, each parameter group of :data:`cdprlib.calibration.blocks.GROUPS` that
the sensors allow, estimated with the prior of :data:`MODEL_PRIORS`, and all of them
together), warm-started
from the answer, and reports

* each alternative's p0 and its change from the answer;
* the envelope: the largest change of each coordinate over the alternatives that gave an
  answer with plausible parameters (``envelope``, (6,); a group that left its plausible range
  has absorbed something else, and is reported but not counted), and ``total_std = sqrt(p0_std^2 + envelope^2)``, the
  uncertainty that includes the model;
* whether the model's part dominates (the envelope's position or angle above the
  statistical one: ``dominates``);
* the largest change as a rigid motion of the platform, named physically
  (:func:`describe_motion`: "a swing of X deg about an axis through a point Y m above P").

Each refit costs one calibration from a warm start (tens of milliseconds to a second): the
report is an option (``cdpr calibrate --model-spread``), meant for real logs; Monte Carlo
studies of simulated logs, whose model is exact, leave it off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..noise import DEFAULT_NOISE, row_weights
from ..rotation import rotation_matrix
from .blocks import GROUPS
from .calibrate import calibrate
from .guess import CalibrationGuess
from .layout import make_layout

__all__ = ["WEIGHTINGS", "MODEL_PRIORS", "SCALED", "NEGLIGIBLE", "Alternative", "ModelSpread", "model_spread", "describe_motion",
           "scaled_weights"]

#: The weightings of Eq. (21) refitted: ``unweighted`` (SI units, as printed), ``default-noise``
#: (the rows over :data:`cdprlib.noise.DEFAULT_NOISE`, the equilibrium rows at 1 mN) and
#: ``scaled`` (:data:`SCALED`).
WEIGHTINGS = ("unweighted", "default-noise", "scaled")
#: The ``scaled`` weighting's scales: 1 mm on a length, 0.1 deg on a swivel angle, 1 % of the
#: platform's weight m g on an equilibrium row (N, N m).
SCALED = {"length_m": 1e-3, "swivel_rad": math.radians(0.1), "weight_fraction": 0.01}
#: The prior of each group when it is refitted: the size a careful user would defend for a
#: robot built to its drawings (winch factor 2 %, swivel axis 2 deg, pulley torque and hinge
#: friction 0.03 N m, a load cell's offset 10 N, the inclinometer's mounting angles 2 deg).
MODEL_PRIORS = {"winch-scale": 0.02, "swivel-axis": math.radians(2.0), "swivel-torque": 0.03,
                "swivel-friction": 0.03, "load-cell-offset": 10.0, "inclinometer-mount": math.radians(2.0)}


#: Changes of p0 below these (m, rad) are rounding, not the model's: they never dominate.
NEGLIGIBLE = (1e-9, 1e-9)


@dataclass(frozen=True)
class Alternative:
    """One refit: its name, whether it gave an answer, its p0 (6,) and the change from the answer."""

    name: str
    answered: bool
    p0: np.ndarray
    change: np.ndarray
    cost: float
    checks_failed: list

    def to_json(self) -> dict:
        ok = self.answered and np.isfinite(self.change).all()
        return {"name": self.name, "answered": bool(self.answered), "checks_failed": list(self.checks_failed),
                "p0": self.p0.tolist() if ok else None, "change": self.change.tolist() if ok else None,
                "cost": float(self.cost) if math.isfinite(self.cost) else None}


@dataclass(frozen=True)
class ModelSpread:
    """What :func:`model_spread` found (module docstring). SI units, rad.

    Attributes
    ----------
    alternatives : list of :class:`Alternative`.
    envelope : (6,) the largest abs(change) of each coordinate of p0 over the answered alternatives
        whose parameters are plausible.
    p0_std : (6,) the answer's own (statistical) p0_std.
    total_std : (6,) sqrt(p0_std^2 + envelope^2).
    dominates : bool, the envelope's position (or angle) norm above the statistical one.
    largest : the name of the alternative that moves p0 the most (position), or None.
    motion : :func:`describe_motion` of that change, or None.
    """

    alternatives: list
    envelope: np.ndarray
    p0_std: np.ndarray
    total_std: np.ndarray
    dominates: bool
    largest: str | None = None
    motion: dict | None = field(default=None)

    def sentence(self) -> str:
        """One sentence for a message."""
        env = self.envelope
        text = (f"the model's choices move p0 by up to {1e3 * np.linalg.norm(env[:3]):.3g} mm and "
                f"{math.degrees(float(np.max(env[3:]))):.3g} deg ({len(self.alternatives)} refits)")
        if self.motion is not None:
            text += f"; the largest ({self.largest}) is {self.motion['text']}"
        if self.dominates:
            text += "; this dominates the statistical uncertainty, and p0_std includes it"
        return text

    def to_json(self) -> dict:
        def arr(a):
            return [float(v) if math.isfinite(v) else None for v in np.asarray(a, float)]

        return {"alternatives": [a.to_json() for a in self.alternatives], "envelope": arr(self.envelope),
                "p0_std": arr(self.p0_std), "total_std": arr(self.total_std), "dominates": bool(self.dominates),
                "largest": self.largest, "motion": self.motion}


def scaled_weights(robot, layout) -> np.ndarray:
    """The (m,) row weights of the ``scaled`` weighting (:data:`SCALED`) for the rows of ``layout``."""
    w = np.ones(layout.m)
    for kind, sl in layout.row_slices.items():
        if kind == "swivel":
            w[sl] = 1.0 / SCALED["swivel_rad"]
        elif kind == "length":
            w[sl] = 1.0 / SCALED["length_m"]
        elif kind == "equilibrium":
            w[sl] = 1.0 / (SCALED["weight_fraction"] * robot.mass * robot.gravity)
        else:
            raise ValueError(f"the scaled weighting has no scale for the sensor {kind!r}")
    return w


def describe_motion(robot, p_from, p_to) -> dict:
    """The platform's rigid motion from pose ``p_from`` to ``p_to`` (6,) as a rotation about an axis:
    ``{"angle_deg", "axis", "point", "distance_m", "height_m", "text"}``.

    x -> R x + t with R = R_to R_from^T, t = p_to - R p_from (base frame). The axis direction is
    R's; ``point`` is the point of the motion's screw axis nearest to P (the platform's reference
    point at ``p_from``), ``distance_m`` its distance from P and ``height_m`` its height above P
    along -g. For a pure translation (angle below 1e-9 rad) the point is None.
    """
    p_from, p_to = np.asarray(p_from, float), np.asarray(p_to, float)
    R = rotation_matrix(p_to[3:]) @ rotation_matrix(p_from[3:]).T
    t = p_to[:3] - R @ p_from[:3]
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    if angle < 1e-9:
        d = float(np.linalg.norm(p_to[:3] - p_from[:3]))
        return {"angle_deg": 0.0, "axis": None, "point": None, "distance_m": None, "height_m": None,
                "text": f"a translation of {1e3 * d:.3g} mm"}
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-12 else np.linalg.eigh(R + R.T)[1][:, -1]
    t_perp = t - (t @ axis) * axis
    # the screw axis: points c with (I - R) c = t_perp; the one nearest to P
    c = p_from[:3] + np.linalg.lstsq(np.eye(3) - R, t_perp - (np.eye(3) - R) @ p_from[:3], rcond=None)[0]
    c = c - ((c - p_from[:3]) @ axis) * axis
    up = -np.asarray(robot.gravity_vector, float)
    up = up / np.linalg.norm(up)
    height = float((c - p_from[:3]) @ up)
    dist = float(np.linalg.norm(c - p_from[:3]))
    slide = float(t @ axis)
    text = (f"a swing of {math.degrees(angle):.3g} deg about an axis through a point {dist:.3g} m from P "
            f"({height:+.3g} m above it), axis [{axis[0]:+.2f}, {axis[1]:+.2f}, {axis[2]:+.2f}]"
            + (f", with a slide of {1e3 * slide:.3g} mm along it" if abs(slide) > 1e-4 else ""))
    return {"angle_deg": math.degrees(angle), "axis": axis.tolist(), "point": c.tolist(), "distance_m": dist,
            "height_m": height, "text": text}


def _alternatives(robot, result) -> list[tuple[str, dict]]:
    """(name, calibrate keywords) of each refit for ``result``'s sensors and groups."""
    layout = make_layout(robot.n, result.poses.shape[0], result.sensors, result.estimate)
    out, allowed = [], []
    for w in WEIGHTINGS:
        if w == "unweighted":
            kw = {"weights": None}
        elif w == "default-noise":
            kw = {"weights": row_weights(layout.row_slices, layout.m, DEFAULT_NOISE)}
        else:
            try:
                kw = {"weights": scaled_weights(robot, layout)}
            except ValueError:
                continue
        if result.estimate and kw["weights"] is None:
            continue  # a group with a prior needs noise-weighted rows
        out.append((f"weights {w}", kw | {"estimate": tuple(result.estimate)}))
    for g, module in GROUPS.items():
        if g in result.estimate:
            continue
        try:
            module.check(result.sensors)
        except ValueError:
            continue
        allowed.append(g)
        est = tuple(result.estimate) + (g,)
        prior = {h: MODEL_PRIORS[h] for h in est if h in MODEL_PRIORS}
        out.append((f"{g} (prior {MODEL_PRIORS[g]:.3g})", {"estimate": est, "prior": prior}))
    if len(allowed) > 1:  # the extensions together: the model errors need not come one at a time
        est = tuple(result.estimate) + tuple(allowed)
        prior = {h: MODEL_PRIORS[h] for h in est if h in MODEL_PRIORS}
        out.append(("all groups (their priors)", {"estimate": est, "prior": prior}))
    return out


def model_spread(robot, log, result, *, noise=None, progress: bool = False) -> ModelSpread:
    """Refit ``log`` (the one ``result`` = ``calibrate(robot, log, ...)`` answered) under each
    model alternative (module docstring), warm-started from the answer's poses.

    noise : the declared noise of the calibration (a :class:`cdprlib.noise.MeasurementModel`), or
        None; it weights the group refits (else :data:`cdprlib.noise.DEFAULT_NOISE`).

    ValueError when ``result`` is not an answer.
    """
    if not result.answered:
        raise ValueError("the model spread is that of an answer: this calibration gave none")
    guess = CalibrationGuess(T=np.asarray(log.T, float)[: result.poses.shape[0] + 1],
                             poses=np.vstack([result.p0, result.poses]), sigma0=np.asarray(result.sigma0, float),
                             l0=np.asarray(result.l0, float), margin=np.full(result.poses.shape[0] + 1, np.nan),
                             source="pose")
    alts = []
    for name, kw in _alternatives(robot, result):
        if "prior" in kw and noise is not None:
            kw = kw | {"noise": noise}
        try:
            res = calibrate(robot, log, guess=guess, sensors=result.sensors, progress=progress, **kw)
        except ValueError as exc:  # e.g. not identifiable at the guess
            alts.append(Alternative(name, False, np.full(6, np.nan), np.full(6, np.nan), math.inf, [str(exc)[:80]]))
            continue
        change = res.p0 - result.p0 if res.answered else np.full(6, np.nan)
        alts.append(Alternative(name, bool(res.answered), np.asarray(res.p0, float), np.asarray(change, float),
                                float(res.cost), list(res.checks_failed)))
    # a refit whose group left its plausible range has absorbed something else: not a choice to defend
    ok = [a for a in alts if a.answered and np.isfinite(a.change).all() and "implausible_parameter" not in a.checks_failed]
    env = np.max(np.abs([a.change for a in ok]), axis=0) if ok else np.zeros(6)
    stat = np.asarray(result.p0_std, float) if result.p0_std is not None else np.full(6, np.nan)
    total = np.hypot(np.nan_to_num(stat, nan=0.0), env) if np.isfinite(stat).all() else np.full(6, np.nan)
    # above the statistical part, and above what rounding moves (a perfect log refits to 1e-12)
    dominates = bool(np.isfinite(stat).all() and (
        np.linalg.norm(env[:3]) > max(np.linalg.norm(stat[:3]), NEGLIGIBLE[0])
        or np.linalg.norm(env[3:]) > max(np.linalg.norm(stat[3:]), NEGLIGIBLE[1])))
    largest = motion = None
    if ok:
        big = max(ok, key=lambda a: float(np.linalg.norm(a.change[:3])))
        largest, motion = big.name, describe_motion(robot, result.p0, big.p0)
    return ModelSpread(alternatives=alts, envelope=env, p0_std=stat, total_std=total, dominates=dominates,
                       largest=largest, motion=motion)

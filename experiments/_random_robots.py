r"""Random suspended robots with their simulated acquisition (a helper of the scripts and the tests, not a study).

One implementation of the random robots that experiments/search_random_robots.py studies
and tests/test_search_random.py samples: :func:`robot_specs` is the hypothesis strategy of
the design choices (how many cables and a seed, from which numpy draws the layout, the
swivel axes, where the platform is attached and lam), :func:`build_case` turns a spec into
a robot with its acquisition, drawing the continuous geometry from the seed with numpy and
drawing it again while the robot is not usable (:data:`REDRAW_REASONS`).

The robots
----------
* n = 2..5 swivel pulleys, on a regular polygon (circumradius 0.8-2.5 m, turned at
  random) or at the corners of a rectangle (sides 1.5-4 m and 1-4 m; n = 2: two opposite
  corners, n = 3: three corners, n = 5: the four corners and the middle of a long side),
  1.5-3 m high, each pulley within 0.1 m of that height; radii 1-5 cm.
* Swivel axes k_i: ``"horizontal"`` (any azimuth), ``"tilted"`` (20-70 degrees from the
  downward vertical, any azimuth) or ``"vertical"`` (straight down); i_i is any unit
  vector across k_i, j_i = k_i x i_i.
* The platform: 1-20 kg; its attachment points on a regular polygon (rectangle for a
  rectangle layout) of radius 0.1-0.35 m, cable i's on the side of pulley i, at a height
  z'_a above P; the centre of mass G at z'_G. ``"above"``: the attachment points above G
  (z'_a - z'_G in 0.05-0.3 m), ``"below"``: below it (0.02-0.15 m). With two cables the
  platform can only hang from above its centre of mass (it would turn over): n = 2 is
  always ``"above"``.
* The acquisition of Sec. 4 (:func:`cdprlib.simulate_acquisition`): T0_i = m g / (n cos
  theta_i) (1 + u_i), theta_i the angle from the vertical of cable i to a point 0.8-2 m
  below the centroid of the D_i, u_i uniform within +-0.25; Tm_i = T0_i (1.3-2.5); lam a
  multiple of 2n between 2n and 60 (uniformly among them; the spec draws it).

Usable robots
-------------
A drawn robot is used only when (else it is drawn again from the next seed, and the reason
recorded, :data:`REDRAW_REASONS`): the acquisition can be simulated (one stable start
equilibrium for T0, every equilibrium of the schedule found and stable); the platform
hangs level enough at the start (its z' axis within 45 degrees of the upward vertical);
at every pose of the acquisition P lies below every pulley by 0.2 m and horizontally
within the circle of the pulleys (centroid and farthest pulley); every cable is between
0.3 and 10 m long and at least 10 degrees away from its swivel axis (the model's
singularity); and the calibration from the truth converges and is identifiable (else no
guess could recover it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

import cdprlib
from cdprlib.calibration import CalibrationGuess, calibrate
from cdprlib.continuation import AcquisitionError
from cdprlib.robot import Robot
from cdprlib.rotation import rotation_matrix

LAYOUTS = ("polygon", "rectangle")
AXES = ("horizontal", "tilted", "vertical")
ATTACHMENTS = ("above", "below")
#: The largest lam of a random case.
MAX_LAMBDA = 60
#: The range of Tm_i / T0_i by the number of cables (with fewer cables, raising one tension
#: pulls the platform up to its pulley sooner: the equilibrium is lost).
TM_FACTOR = {2: (1.1, 1.4), 3: (1.2, 1.8), 4: (1.3, 2.5), 5: (1.3, 2.5)}
#: Draws of the geometry allowed per spec before it is given up (ValueError).
MAX_DRAWS = 40
#: Why a drawn robot was drawn again (the keys of ``RandomCase.redraws``).
REDRAW_REASONS = {
    "acquisition": "the acquisition could not be simulated (no unique stable start, or a lost or unstable "
                   "equilibrium)",
    "tilted": "the platform hangs more than 45 degrees from level at the start",
    "outside": "the platform leaves the region below and within the pulleys",
    "length": "a cable is shorter than 0.3 m or longer than 10 m",
    "axis": "a cable comes within 10 degrees of its swivel axis",
    "not_identifiable": "the calibration from the truth does not converge or is not identifiable",
}


class UnusableSpec(ValueError):
    """No draw of a spec was usable: ``redraws`` says why each was drawn again."""

    def __init__(self, spec, redraws: dict) -> None:
        super().__init__(f"no usable robot in {sum(redraws.values())} draws of {spec}: {redraws}")
        self.spec, self.redraws = spec, dict(redraws)


@dataclass(frozen=True)
class RobotSpec:
    """The design choices of a random robot (what the hypothesis strategy draws)."""

    n: int
    layout: str
    axes: str
    attachment: str
    lam: int
    seed: int


@dataclass(frozen=True)
class RandomCase:
    """A usable random robot, its acquisition and how it was drawn.

    Attributes
    ----------
    spec : the :class:`RobotSpec`.
    robot : the Robot.
    T0, Tm : (n,) start and maximum tensions, N.
    acquisition : the ideal :class:`cdprlib.acquisition.Acquisition` (lam sets).
    draw : which draw of the geometry was used (0: the first).
    redraws : {reason: count} of the draws rejected before it (:data:`REDRAW_REASONS`).
    """

    spec: RobotSpec
    robot: Robot
    T0: np.ndarray
    Tm: np.ndarray
    acquisition: object
    draw: int
    redraws: dict

    @property
    def lam(self) -> int:
        return self.spec.lam


def lambdas(n: int) -> list[int]:
    """The lam of a random n-cable case: the multiples of 2n from 2n to :data:`MAX_LAMBDA`."""
    return list(range(2 * n, MAX_LAMBDA + 1, 2 * n))


def spec_from_seed(n: int, seed: int) -> RobotSpec:
    """The design choices of the n-cable robot of ``seed``: layout, swivel axes, attachment and
    lam, each uniform over its choices (:data:`LAYOUTS`, :data:`AXES`, :data:`ATTACHMENTS`,
    :func:`lambdas`), drawn by numpy from (n, seed)."""
    rng = np.random.default_rng([int(n), int(seed)])
    layout = LAYOUTS[rng.integers(len(LAYOUTS))]
    axes = AXES[rng.integers(len(AXES))]
    attachment = "above" if n == 2 else ATTACHMENTS[rng.integers(len(ATTACHMENTS))]
    lam = int(rng.choice(lambdas(n)))
    return RobotSpec(n=int(n), layout=layout, axes=axes, attachment=attachment, lam=lam, seed=int(seed))


def robot_specs(n=None):
    """Hypothesis strategy of :class:`RobotSpec`: the number of cables (``n``, else 2..5) and a
    seed drawn by hypothesis, the rest by numpy from them (:func:`spec_from_seed`: uniform,
    where hypothesis would favour the first of each choice and the smallest lam)."""
    cables = st.integers(min_value=2, max_value=5) if n is None else st.just(int(n))
    return st.tuples(cables, st.integers(min_value=0, max_value=2 ** 32 - 1)).map(lambda t: spec_from_seed(*t))


def _pulley_points(rng, n: int, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """(the D_i's horizontal positions (n, 2), the attachment points' (n, 2) on a polygon or
    rectangle of circumradius 1, turned as the pulleys)."""
    turn = rng.uniform(0, 2 * np.pi)
    if layout == "polygon":
        R = rng.uniform(0.8, 2.5)
        ang = turn + 2 * np.pi * np.arange(n) / n
        unit = np.stack([np.cos(ang), np.sin(ang)], -1)
        return R * unit, unit
    a, b = rng.uniform(1.5, 4.0), rng.uniform(1.0, 4.0)  # the sides along x and y before the turn
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    unit = corners[{2: [0, 2], 3: [0, 1, 2], 4: [0, 1, 2, 3], 5: [0, 1, 2, 3]}[n]]
    if n == 5:  # and the middle of a long side, between the corners it joins
        unit = np.insert(unit, 1, [0.0, 1.0], axis=0) if a >= b else np.insert(unit, 0, [1.0, 0.0], axis=0)
    Rz = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    aspect = rng.uniform(0.6, 1.0)  # the platform's rectangle
    att = unit * np.array([1.0, aspect]) / np.hypot(1.0, aspect)
    return (unit * np.array([a / 2, b / 2])) @ Rz.T, att @ Rz.T


def _frames(rng, n: int, axes: str) -> np.ndarray:
    """Pulley frames (n, 3, 3), rows i_i, j_i, k_i."""
    az = rng.uniform(0, 2 * np.pi, n)
    if axes == "horizontal":
        tilt = np.full(n, np.pi / 2)
    elif axes == "tilted":
        tilt = np.radians(rng.uniform(20.0, 70.0, n))
    else:
        tilt = np.zeros(n)
    k = np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)], -1)
    frames = np.empty((n, 3, 3))
    for i in range(n):
        v = rng.normal(size=3)
        v -= (v @ k[i]) * k[i]
        ii = v / np.linalg.norm(v)
        frames[i] = [ii, np.cross(k[i], ii), k[i]]
    return frames


def draw_robot(spec: RobotSpec, rng: np.random.Generator) -> tuple[Robot, np.ndarray, np.ndarray]:
    """One draw of the geometry and tensions of ``spec`` (module docstring): (robot, T0, Tm)."""
    n = spec.n
    xy, unit = _pulley_points(rng, n, spec.layout)
    H = rng.uniform(1.5, 3.0)
    d = np.column_stack([xy, H + rng.uniform(-0.1, 0.1, n)])
    frames = _frames(rng, n, spec.axes)
    radius = rng.uniform(0.01, 0.05, n)
    att_xy = rng.uniform(0.1, 0.35) * unit
    z_g = rng.uniform(0.0, 0.2)
    gap = rng.uniform(0.05, 0.3) if spec.attachment == "above" else -rng.uniform(0.02, 0.1)
    attachment = np.column_stack([att_xy, np.full(n, z_g + gap)])
    com = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), z_g])
    mass = float(rng.uniform(1.0, 20.0))
    robot = Robot(name=f"random-{n}-{spec.layout}-{spec.axes}-{spec.attachment}", gravity=9.81, mass=mass,
                  center_of_mass=com, d=d, radius=radius, attachment=attachment, frames=frames)
    depth = rng.uniform(0.8, 2.0)
    target = np.array([xy[:, 0].mean(), xy[:, 1].mean(), d[:, 2].min() - depth])
    to = target - d
    cos_t = np.abs(to[:, 2]) / np.linalg.norm(to, axis=1)
    T0 = mass * 9.81 / (n * cos_t) * (1 + rng.uniform(-0.25, 0.25, n))
    Tm = T0 * rng.uniform(*TM_FACTOR[n], n)
    return robot, T0, Tm


def _reject(robot: Robot, acq, T0) -> str | None:
    """Why an acquisition is not usable (a key of :data:`REDRAW_REASONS`), or None."""
    P = acq.poses
    R0 = rotation_matrix(P[0, 3:])
    if R0[2, 2] < math.cos(math.radians(45.0)):
        return "tilted"
    c = robot.d[:, :2].mean(0)
    reach = np.linalg.norm(robot.d[:, :2] - c, axis=1).max()
    if (np.linalg.norm(P[:, :2] - c, axis=1) > reach).any() or (P[:, 2] > robot.d[:, 2].min() - 0.2).any():
        return "outside"
    if (acq.l < 0.3).any() or (acq.l > 10.0).any():
        return "length"
    R = rotation_matrix(P[:, 3:])
    a = P[:, None, :3] + np.einsum("kij,nj->kni", R, robot.attachment)
    v = a - robot.d[None]
    cos_axis = np.abs(np.einsum("kni,ni->kn", v, robot.frames[:, 2])) / np.linalg.norm(v, axis=-1)
    if (cos_axis > math.cos(math.radians(10.0))).any():
        return "axis"
    return None


def truth_guess(acq) -> CalibrationGuess:
    """The guess at the truth (its sigma0, l0 and poses): the reference the search is judged against."""
    return CalibrationGuess(T=acq.T, poses=acq.poses, sigma0=acq.sigma0, l0=acq.l0,
                            margin=np.full(acq.poses.shape[0], np.nan), source="truth")


def build_case(spec: RobotSpec, max_draws: int = MAX_DRAWS) -> RandomCase:
    """The first usable draw of ``spec`` (module docstring), deterministic in ``spec.seed``.

    Raises :class:`UnusableSpec` (a ValueError) when none of ``max_draws`` draws is usable.
    """
    ss = np.random.SeedSequence(spec.seed)
    redraws: dict = {}
    for k, child in enumerate(ss.spawn(max_draws)):
        rng = np.random.default_rng(child)
        robot, T0, Tm = draw_robot(spec, rng)
        try:
            acq = cdprlib.simulate_acquisition(robot, T0, Tm, spec.lam)
        except AcquisitionError:
            why = "acquisition"
        else:
            why = _reject(robot, acq, T0)
            if why is None:
                ref = calibrate(robot, acq.to_log(), guess=truth_guess(acq))
                if not ref.success or "not_identifiable" in ref.checks_failed:
                    why = "not_identifiable"
        if why is None:
            return RandomCase(spec=spec, robot=robot, T0=T0, Tm=Tm, acquisition=acq, draw=k, redraws=redraws)
        redraws[why] = redraws.get(why, 0) + 1
    raise UnusableSpec(spec, redraws)


def random_cases(n=None):
    """Hypothesis strategy of usable :class:`RandomCase` (built from :func:`robot_specs`)."""
    return robot_specs(n).map(build_case)


def draw_specs(n: int, count: int, study_seed: int) -> list[RobotSpec]:
    """``count`` distinct specs of n-cable robots drawn from :func:`robot_specs` by hypothesis,
    deterministically: its generation phase alone, seeded with ``study_seed + n``, no example
    database (the sample depends on the hypothesis version, which a study records)."""
    out: list = []

    @seed(study_seed + n)
    @settings(max_examples=4 * count, database=None, phases=[Phase.generate], deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(robot_specs(n=n))
    def collect(spec):
        if len(out) < count and spec not in out:
            out.append(spec)

    collect()
    return out

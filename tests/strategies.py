"""Random robots and poses for property tests (seeded numpy generators driven by hypothesis).

A random robot has n = 1..5 pulleys spread around a circle 1-3 m wide at 1.5-2.5 m height,
each with a random pulley frame (a uniformly random rotation) and radius 1-5 cm; the
attachment points lie within 0.35 m of P, the centre of mass within 0.2 m. Gravity is
9.81 m/s^2 along -z for a quarter of the robots, and otherwise tilted from -z by up to 15
degrees in a random direction (a base frame that is not levelled). Poses are drawn
below the pulleys with moderate angles. Helpers filter out poses near the model's
singularities (swivel axis, pulley circle, zero wrap), where finite differences are not a
fair reference.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from cdprlib.robot import Robot
from cdprlib.rotation import quaternion_to_matrix


def random_rotation(rng: np.random.Generator, size=None) -> np.ndarray:
    """Uniform random rotation matrices (size, 3, 3) from unit quaternions."""
    shape = () if size is None else (size,)
    q = rng.normal(size=shape + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    R = quaternion_to_matrix(q)
    return R


#: The largest angle between gravity and -z of the base frame in the random robots, degrees.
MAX_GRAVITY_TILT_DEG = 15.0


def random_gravity(rng: np.random.Generator, max_tilt_deg: float = MAX_GRAVITY_TILT_DEG):
    """9.81 (along -z) with probability 1/4, else a 9.81 m/s^2 vector up to ``max_tilt_deg`` from -z."""
    if rng.random() < 0.25:
        return 9.81
    tilt = np.radians(max_tilt_deg) * np.sqrt(rng.random())  # uniform over the spherical cap (small angles)
    az = rng.uniform(0.0, 2 * np.pi)
    return (9.81 * np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])).tolist()


def make_random_robot(rng: np.random.Generator, n: int, gravity=None) -> Robot:
    """A random n-cable robot (see the module docstring); ``gravity`` overrides the random gravity."""
    radius_ring = rng.uniform(0.5, 1.5)
    ang = 2 * np.pi * (np.arange(n) / n) + rng.uniform(-0.3, 0.3, n)
    d = np.stack([radius_ring * np.cos(ang), radius_ring * np.sin(ang), rng.uniform(1.5, 2.5, n)], -1)
    frames = random_rotation(rng, n)  # rows of a rotation are orthonormal and right-handed
    frames = np.swapaxes(frames, -1, -2)  # columns -> rows, still a proper rotation
    att_ang = 2 * np.pi * (np.arange(n) / n) + rng.uniform(-0.4, 0.4, n)
    att_r = rng.uniform(0.1, 0.3, n)
    attachment = np.stack([att_r * np.cos(att_ang), att_r * np.sin(att_ang), rng.uniform(0.0, 0.2, n)], -1)
    g = random_gravity(rng) if gravity is None else gravity  # drawn last: the geometry stays as before
    return Robot(
        name=f"random-{n}",
        gravity=g,
        mass=float(rng.uniform(1.0, 20.0)),
        center_of_mass=rng.uniform(-0.1, 0.1, 3) + np.array([0, 0, 0.1]),
        d=d,
        radius=rng.uniform(0.01, 0.05, n),
        attachment=attachment,
        frames=frames,
    )


def random_poses(rng: np.random.Generator, count: int) -> np.ndarray:
    pos = np.stack(
        [rng.uniform(-0.5, 0.5, count), rng.uniform(-0.5, 0.5, count), rng.uniform(-0.5, 1.0, count)], -1
    )
    eps = rng.uniform(-0.6, 0.6, (count, 3))
    return np.concatenate([pos, eps], -1)


def well_conditioned(kin, margin: float = 0.05) -> np.ndarray:
    """(B,) mask of poses away from the model's singularities, for finite-difference checks."""
    return (
        kin.ok
        & (np.nan_to_num(kin.s, nan=0.0) > margin).all(-1)
        & (np.nan_to_num(kin.rho_norm, nan=0.0) > margin).all(-1)
        & (np.abs(np.pi - np.nan_to_num(kin.psi, nan=np.pi)) > margin).all(-1)
    )


seeds = st.integers(min_value=0, max_value=2**32 - 1)
cable_counts = st.integers(min_value=1, max_value=5)

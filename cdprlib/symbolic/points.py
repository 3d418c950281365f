r"""Random valid robots and poses with *exact rational* values of every quantity.

The closed forms of the model involve atan2, acos and square roots, so a random rational
robot and pose would give irrational sigma, psi, ||rho||. We build the point the other way
round, from the quantities the derivatives are written with:

* every angle alpha (the pose angles, sigma_i, psi_i, and the angle beta_i below) is drawn
  through its rational half-angle tangent tau: cos = (1 - tau^2)/(1 + tau^2),
  sin = 2 tau/(1 + tau^2);
* every pulley frame is the rotation of a rational quaternion (1, b, c, d), so it is
  exactly orthonormal;
* the straight length is ||rho|| = r tan(beta), so sqrt(||rho||^2 + r^2) = r / cos(beta) is
  rational too;
* the cable vector is then e_i = a_i - d_i = r (u + n) + ||rho|| t (Eqs. 5, 7 hold by
  construction) and the entry point is d_i = p_P + R Pa'_i - e_i.

At such a point all cosines and sines, u.(a - d) = r (1 + cos psi) + ||rho|| sin psi and all
square roots of the closed forms are rational, so every derivative evaluates exactly.
The angles themselves are irrational: the joint symbols sigma_i, psi_i only enter through
their cosines and sines, and l_i only through ||rho_i|| = l_i - r_i (pi - psi_i), for which
the point substitutes l_i -> ||rho_i|| + r_i (pi - psi_i) symbolically.

Validity (checked with mpmath at 50 digits when the point is made): u.(a - d) > 0, the
cable leaves the pulley (||rho|| > 0), psi in (-pi, pi), and the closed forms
sigma = atan2(j.(a-d), i.(a-d)), psi = atan2(h, s - r) + acos(r / R0) return the drawn
angles (so the point lies on the branch the numeric code uses).

:func:`derived_at_point` evaluates the derivation of :mod:`cdprlib.symbolic.model` at such
a point, exactly (:func:`exact_value`): the joint rates by the implicit-function theorem
and by the closed forms, dt/dp, da'/dp, dJ^T/dp, H, W and dW/dp; the check
(:mod:`cdprlib.symbolic.check`) compares them with the paper's forms.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

import functools
import math
import random
from dataclasses import dataclass, field
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

from .model import EPS, POSE, cable_model, platform_model, pose_model, quaternion_frame, rotation_matrix

__all__ = ["ExactPoint", "random_exact_point", "half_angle", "exact_value", "derived_at_point"]


def _rat(rng: random.Random, lo: float, hi: float, den: int = 64) -> sp.Rational:
    return sp.Rational(rng.randint(math.ceil(lo * den), math.floor(hi * den)), den)


def half_angle(angle: float, den: int = 64) -> tuple[sp.Rational, sp.Rational, sp.Rational]:
    """(tau, cos, sin) of a rational tau close to tan(angle / 2)."""
    tau = sp.Rational(Fraction(math.tan(angle / 2.0)).limit_denominator(den))
    return tau, (1 - tau**2) / (1 + tau**2), 2 * tau / (1 + tau**2)


def _angle(tau) -> mpmath.mpf:
    return 2 * mpmath.atan(mpmath.mpf(tau.p) / tau.q)


@dataclass
class ExactPoint:
    """A robot with ``n`` cables at one pose, every quantity exact.

    Attributes
    ----------
    n : int
        Number of cables.
    subs : dict
        For ``xreplace`` on expressions of ``cable_model(1)`` and ``platform_model()``
        (:mod:`cdprlib.symbolic.model`):
        pose, cos/sin of the pose angles, platform parameters.
    cable_subs : list of dict
        Per cable, the dict mapping the symbols of ``cable_model(1)`` (parameters,
        cos/sin of sigma_1, psi_1, and l_1) to cable i's values.
    values : list of dict
        Per cable, exact u, w, n, t, e (= a - d), rho_norm, sin_psi (sympy matrices).
    floats : dict
        A float description (pose, per-cable d, r, frame, Pa', sigma, psi, l) for
        messages and for building numeric robots.
    """

    n: int
    subs: dict
    cable_subs: list
    values: list
    floats: dict = field(default_factory=dict)

    def robot_subs(self) -> dict:
        """One ``xreplace`` dict for :func:`~cdprlib.symbolic.model.robot_model` (n cables).

        Cable i's values are mapped onto the symbols of ``cable_model(i)`` (1-based).
        """
        c1 = cable_model(1)
        out = dict(self.subs)
        for i, cs in enumerate(self.cable_subs, start=1):
            ci = cable_model(i)
            rename = dict(zip(c1.parameters + (c1.sigma, c1.psi, c1.l),
                              ci.parameters + (ci.sigma, ci.psi, ci.l)))
            for key, val in cs.items():
                out[key.xreplace(rename)] = val.xreplace(rename)
        return out


def random_exact_point(rng: random.Random, n: int = 3, max_tries: int = 200) -> ExactPoint:
    """Draw a random valid robot with ``n`` cables and a pose, exactly (see module doc)."""
    pm_R = rotation_matrix(*EPS)
    c1 = cable_model(1)
    plat = platform_model()

    pose_pos = [_rat(rng, -2, 2) for _ in range(3)]
    ang_ranges = [(-2.5, 2.5), (-1.3, 1.3), (-2.5, 2.5)]
    subs: dict = {}
    pose_angles = []
    for sym, (lo, hi) in zip(EPS, ang_ranges):
        tau, c, s = half_angle(rng.uniform(lo, hi))
        subs[sp.cos(sym)], subs[sp.sin(sym)] = c, s
        pose_angles.append(float(_angle(tau)))
    for sym, v in zip(POSE[:3], pose_pos):
        subs[sym] = v
    trig_pose = {sp.cos(a): subs[sp.cos(a)] for a in EPS}
    trig_pose.update({sp.sin(a): subs[sp.sin(a)] for a in EPS})
    R = pm_R.xreplace(trig_pose)
    position = sp.Matrix(pose_pos)

    m = _rat(rng, 1, 20, 8)
    # a general gravity vector: up to about 15 degrees from -z (a base frame not levelled)
    g = sp.Matrix([_rat(rng, -1.8, 1.8), _rat(rng, -1.8, 1.8), -sp.Rational(981, 100)])
    com = sp.Matrix([_rat(rng, -0.3, 0.3) for _ in range(3)])
    subs[plat.m] = m
    subs.update(dict(zip(plat.gvec, g)))
    subs.update(dict(zip(plat.com_body, com)))

    cable_subs, values = [], []
    fl = {
        "pose": [float(v) for v in pose_pos] + pose_angles,
        "d": [], "radius": [], "frames": [], "attachment": [], "sigma": [], "psi": [], "l": [],
        "mass": float(m), "gravity": [float(v) for v in g], "center_of_mass": [float(v) for v in com],
    }
    for _ in range(n):
        for _try in range(max_tries):
            Q = quaternion_frame(*[_rat(rng, -1.5, 1.5, 16) for _ in range(3)])
            fi, fj, fk = Q[0, :].T, Q[1, :].T, Q[2, :].T
            r = _rat(rng, 0.01, 0.1, 400)
            rho_target = rng.uniform(0.3, 2.5)
            tb, cb, sb = half_angle(math.atan(rho_target / float(r)), 4096)
            rho_norm = r * sb / cb  # r tan(beta): then sqrt(rho^2 + r^2) = r / cos(beta)
            ts, cs, ss = half_angle(rng.uniform(-3.0, 3.0))
            tp, cp, sps = half_angle(rng.uniform(-1.2, 3.0))
            beta, psi = _angle(tb), _angle(tp)
            if not (0 < cb and rho_norm > 0):
                continue
            s_val = r * (1 + cp) + rho_norm * sps  # u . (a - d)
            if s_val <= 0 or psi - beta <= -mpmath.pi + 1e-3 or psi >= mpmath.pi - 1e-3:
                continue
            u = cs * fi + ss * fj
            w = -ss * fi + cs * fj
            nvec = cp * u + sps * fk
            t = sps * u - cp * fk
            e = r * (u + nvec) + rho_norm * t
            a_body = sp.Matrix([_rat(rng, -0.4, 0.4) for _ in range(3)])
            d = position + R * a_body - e
            # the closed forms must return the drawn angles (branch of the numeric code)
            if not _closed_form_matches(e, Q, r, ts, tp, rho_norm):
                continue
            break
        else:  # pragma: no cover - the ranges above make this practically impossible
            raise RuntimeError("could not draw a valid cable")
        cs_map = dict(zip(c1.d, d))
        cs_map[c1.r] = r
        cs_map.update(dict(zip(list(c1.frame), list(Q))))
        cs_map.update(dict(zip(c1.a_body, a_body)))
        cs_map[sp.cos(c1.sigma)], cs_map[sp.sin(c1.sigma)] = cs, ss
        cs_map[sp.cos(c1.psi)], cs_map[sp.sin(c1.psi)] = cp, sps
        cs_map[c1.l] = rho_norm + r * (sp.pi - c1.psi)
        cable_subs.append(cs_map)
        values.append({"u": u, "w": w, "n": nvec, "t": t, "e": e, "rho_norm": rho_norm,
                       "sin_psi": sps, "cos_psi": cp, "r": r})
        fl["d"].append([float(v) for v in d])
        fl["radius"].append(float(r))
        fl["frames"].append([[float(v) for v in Q[k, :]] for k in range(3)])
        fl["attachment"].append([float(v) for v in a_body])
        sigma_f = float(_angle(ts))
        fl["sigma"].append(sigma_f)
        fl["psi"].append(float(psi))
        fl["l"].append(float(rho_norm + r * (mpmath.pi - psi)))
    return ExactPoint(n=n, subs=subs, cable_subs=cable_subs, values=values, floats=fl)


def _closed_form_matches(e, Q, r, ts, tp, rho_norm) -> bool:
    """mpmath (50 digits): do the closed forms give sigma = 2 atan(ts), psi = 2 atan(tp)?"""
    with mpmath.workdps(50):
        ev = [mpmath.mpf(v.p) / v.q for v in e]
        rows = [[mpmath.mpf(v.p) / v.q for v in Q[k, :]] for k in range(3)]
        X = sum(a * b for a, b in zip(rows[0], ev))
        Y = sum(a * b for a, b in zip(rows[1], ev))
        h = sum(a * b for a, b in zip(rows[2], ev))
        rr = mpmath.mpf(r.p) / r.q
        sigma = mpmath.atan2(Y, X)
        s = mpmath.sqrt(X**2 + Y**2)
        R0 = mpmath.sqrt((s - rr) ** 2 + h**2)
        if R0 <= rr:
            return False
        psi = mpmath.atan2(h, s - rr) + mpmath.acos(rr / R0)
        rn = mpmath.sqrt(R0**2 - rr**2)
        tol = mpmath.mpf(10) ** -40
        ok_sigma = abs(mpmath.sin((sigma - _angle(ts)) / 2)) < tol
        ok_psi = abs(psi - _angle(tp)) < tol
        ok_rho = abs(rn - mpmath.mpf(rho_norm.p) / rho_norm.q) < tol
        return bool(ok_sigma and ok_psi and ok_rho and -mpmath.pi < psi < mpmath.pi)


def robot_arrays(point: ExactPoint) -> dict:
    """Float arrays of the point's robot, in the layout of ``cdprlib.robot.Robot``."""
    f = point.floats
    return {
        "gravity": f["gravity"],
        "mass": f["mass"],
        "center_of_mass": np.array(f["center_of_mass"]),
        "d": np.array(f["d"]),
        "radius": np.array(f["radius"]),
        "attachment": np.array(f["attachment"]),
        "frames": np.array(f["frames"]),
    }


# ----------------------------------------------------------------------------- derived values

def exact_value(expr, subs) -> sp.Matrix:
    """Evaluate ``expr`` (a sympy matrix or expression) with ``subs`` exactly; every entry must come out a
    rational number (ValueError otherwise). Used at the exact rational points of this module."""
    out = sp.Matrix(expr).xreplace(subs)
    out = out.applyfunc(lambda v: v if v.is_Rational else sp.expand(v))
    bad = [v for v in out if not v.is_Rational]
    if bad:
        raise ValueError(f"not an exact rational after substitution: {bad[0]}")
    return out


@functools.lru_cache(maxsize=None)
def _pieces():
    """Symbolic derivatives of cable 1 and of the platform, computed once."""
    c = cable_model(1)
    pm = pose_model()
    plat = platform_model()
    Fq, Fp = c.partials
    q = c.joints
    X = sp.Matrix(c.local)
    cfl = c.cf_local
    loc_vals = sp.Matrix([cfl["sigma"], cfl["psi"], cfl["l"]])
    return {
        "Fq": Fq,
        "Fp": Fp,
        "t_p": c.t.jacobian(POSE),
        "t_q": c.t.jacobian(q),
        "a_p": c.a_rel.jacobian(POSE),
        "JT": c.JT,
        "JT_p": c.JT.jacobian(POSE),
        "JT_q": c.JT.jacobian(q),
        "e_p": c.e.jacobian(POSE),
        "H": pm.H,
        "W": plat.W,
        "W_p": plat.W.jacobian(POSE),
        "g_rel": plat.g_rel,
        # closed forms in pulley-frame components, differentiated directly
        "cf_q_local": loc_vals.jacobian(X),
        "cf_t_local": cfl["t"].jacobian(X),
    }


def derived_at_point(point: ExactPoint) -> dict:
    """Exact derived quantities at ``point``: per cable and for the platform.

    Returns a dict with ``H``, ``W``, ``dW`` (6 x 6), ``g_rel``, ``J`` (n x 6), and
    ``cables``: a list of dicts with ``dq`` (3 x 6: rows dsigma, dpsi, dl, implicit route),
    ``dt`` (3 x 6), ``da`` (3 x 6), ``JT`` (6 x 1), ``dJT`` (6 x 6), ``a_rel``, ``cf_dq``
    and ``cf_dt`` (the closed-form route), and the basic vectors of ``point.values``.
    """
    P = _pieces()
    c = cable_model(1)
    out = {
        "H": exact_value(P["H"], point.subs),
        "W": exact_value(P["W"], point.subs),
        "dW": exact_value(P["W_p"], point.subs),
        "g_rel": exact_value(P["g_rel"], point.subs),
        "cables": [],
    }
    for cs_map, vals in zip(point.cable_subs, point.values):
        s = {**point.subs, **cs_map}
        Fq, Fp = exact_value(P["Fq"], s), exact_value(P["Fp"], s)
        dq = -Fq.LUsolve(Fp)  # implicit-function theorem, exact
        dt = exact_value(P["t_p"], s) + exact_value(P["t_q"], s) * dq
        da = exact_value(P["a_p"], s)
        dJT = exact_value(P["JT_p"], s) + exact_value(P["JT_q"], s) * dq
        a_rel = exact_value(c.a_rel, s)
        # closed-form route: d(.)/dp = d(.)/d[X, Y, h] * Q * de/dp
        Q = exact_value(c.frame, s)
        local = Q * vals["e"]
        ls = dict(zip(c.local, local))
        ls[c.r] = vals["r"]
        dXdp = Q * exact_value(P["e_p"], s)
        cf_dq = exact_value(P["cf_q_local"], ls) * dXdp
        cf_dt = Q.T * exact_value(P["cf_t_local"], ls) * dXdp
        out["cables"].append(
            {**vals, "dq": dq, "dt": dt, "da": da, "JT": exact_value(P["JT"], s), "dJT": dJT,
             "a_rel": a_rel, "cf_dq": cf_dq, "cf_dt": cf_dt}
        )
    out["J"] = sp.Matrix.vstack(*[cb["JT"].T for cb in out["cables"]])
    return out

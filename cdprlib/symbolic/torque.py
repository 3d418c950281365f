r"""The torque balance of a swivel pulley, derived from first principles (sympy).

The model of :mod:`cdprlib.pulley_torque` is derived here again, in the generic symbols of
:func:`cdprlib.symbolic.model.cable_model` (cable 1: the entry point D, the radius r, the
pulley frame i, j, k, the swivel angle sigma, the wrap angle psi), and the module is
checked against the derivation (:mod:`cdprlib.symbolic.numeric` compares the numbers,
:func:`cdprlib.symbolic.check.run_check` reports it all). Nothing printed in
:mod:`cdprlib.pulley_torque` is used to build the derivation.

**The turned pulley** (:func:`moment_model`). On the cable's solution (Eqs. 3, 5, 7) the
attachment point is A = D + r (u + n) + ||rho|| t, with ||rho|| a free positive symbol,
so that s = u . (A - D) and h = k . (A - D) are what the closed forms of Eq. (7) give.
Turn the pulley by delta about k out of the cable's plane: u' = cos(delta) u +
sin(delta) w, and the tangent point turns with it rigidly,
B' = D + r (1 + cos psi) u' + r sin(psi) k. The cable pulls the pulley at B' with the
force T (A - B') / norm(A - B'); its moment about the swivel axis through D is

.. math:: M(\delta) = k \cdot \big((B' - D) \times T \tfrac{A - B'}{|A - B'|}\big).

(The cable also enters along k at D: that force lies on the axis and has no moment about
it.) Sympy shows, as identities in sigma, psi, delta, r, ||rho||, T and D:

1. norm(A - B'(delta))^2 = ||rho||^2 + 2 r (1 + cos psi) s (1 - cos delta), so that
   norm(A - B'(0)) = ||rho||;
2. M(delta) norm(A - B'(delta)) = -T r (1 + cos psi) s sin(delta): the moment of the
   docstring of :mod:`cdprlib.pulley_torque`, exactly, and with 1.,
   M(delta) = -kappa sin(delta) / sqrt(1 + 2 r (1 + cos psi) s (1 - cos delta) / ||rho||^2);
3. M(0) = 0 (sympy evaluates M at delta = 0);
4. -dM/d delta at delta = 0 (sympy's derivative of M, the 1/norm(A - B') factor included)
   equals kappa = T r (1 + cos psi) s / ||rho||.

These identities are proved with the pulley frame equal to the base frame. They hold in
every frame: every vector of the model is Q^T times its value at Q = I (Q the rotation
whose rows are i, j, k), and dot and cross products commute with a proper rotation, which
sympy checks with Q a rational quaternion rotation (:func:`frame_invariance`). Statement 2
holds for any psi, so kappa, the slope at delta = 0, is the same if the tangent point also
slides in the turned plane as delta grows.

**The balance** (:func:`balance_model`). The bracket's torque at the pulley angle
phi = sigma + delta is a cos(phi) + b sin(phi); the pulley rests where
g(delta) = -kappa sin(delta) + a cos(sigma + delta) + b sin(sigma + delta) = 0. With
N = a cos(sigma) + b sin(sigma), D = kappa + a sin(sigma) - b cos(sigma) and
E = sqrt(N^2 + D^2), sin(delta) = N / E and cos(delta) = D / E, i.e.
delta = atan2(N, D), make g vanish, and there g'(delta) = -E < 0: that root is the stable
one for any kappa, a, b (the other root, delta + pi, has g' = +E). When kappa >
sqrt(a^2 + b^2), D > 0 and abs(delta) < pi / 2. The partial derivatives of delta are
sympy's derivatives of atan2(N, D), checked against the implicit-function theorem on g
(-g_x / g_delta) and against the formulas of
:func:`cdprlib.pulley_torque.misalignment_partials` (transcribed here,
:func:`partial_formulas`).

**kappa as a function of A** (:func:`stiffness_model`). The closed forms of s, psi and
||rho|| in the pulley-frame components [X, Y, h] = [i.(A - D), j.(A - D), k.(A - D)]
(:func:`cdprlib.symbolic.model.closed_form_local`) give kappa(A, T) explicitly; sympy
differentiates it with respect to A's base-frame components and to T.
:func:`exact_stiffness_statement` evaluates it at the exact rational points of
:mod:`cdprlib.symbolic.points`: its value must equal kappa of statement 4 at the cable's
drawn angles, and its pose derivative (dkappa/dA . de/dp) the total derivative of
kappa(q, p) = T r (1 + cos psi) u.(a - d) / ||rho|| through the implicit joint rates of
the model (a second route), both exactly.

References: [IMC19]_, Eqs. (2)-(8).
"""

from __future__ import annotations

import functools
import random
import time
from dataclasses import dataclass

import sympy as sp

from . import model as M
from .points import ExactPoint, exact_value

__all__ = ["LABEL", "NAME", "COVERS", "DELTA", "TENSION", "RHO_NORM", "KAPPA", "TORQUE_A", "TORQUE_B",
           "ATTACHMENT", "SYMBOLIC", "EXACT", "Statement", "MomentModel", "moment_model", "frame_invariance",
           "derived_stiffness", "BalanceModel", "balance_model", "partial_formulas", "StiffnessModel",
           "stiffness_model", "symbolic_statements", "exact_stiffness_statement"]

#: The pulley's turn out of the cable's plane, rad.
DELTA = sp.Symbol("delta1", real=True)
#: The cable's tension, N.
TENSION = sp.Symbol("T1", positive=True)
#: ||rho||, the straight length of the cable, m (a free symbol on the cable's solution).
RHO_NORM = sp.Symbol("rho_norm1", positive=True)
#: The cable's restoring stiffness kappa as a symbol (the balance), N m per rad.
KAPPA = sp.Symbol("kappa1", real=True)
#: The bracket's torque coefficients a, b, N m.
TORQUE_A, TORQUE_B = sp.symbols("a1 b1", real=True)
#: The attachment point A (base frame) of :func:`stiffness_model`.
ATTACHMENT = sp.Matrix(sp.symbols("A1x A1y A1z", real=True))

#: The label of the check's result (:func:`cdprlib.symbolic.check.run_check`), its name in the
#: check's output and what it covers.
LABEL, NAME = "torque", "Torque model"
COVERS = "M(delta), kappa, delta = atan2(N, D) and their derivatives (cdprlib.pulley_torque)"

#: The methods, as the check reports them.
SYMBOLIC = "symbolic identity"
EXACT = "exact rational arithmetic"


@dataclass
class Statement:
    """One checked statement of the derivation: its name, how it was settled, the outcome."""

    name: str
    method: str
    ok: bool
    detail: str
    seconds: float = 0.0


def _entries(x) -> list:
    return list(x) if isinstance(x, sp.MatrixBase) else [x]


def _zero(exprs, angles) -> bool:
    """True iff every entry of ``exprs`` vanishes identically (:func:`~cdprlib.symbolic.model.trig_normal_form`)."""
    return all(M.trig_normal_form(v, angles) == 0 for v in _entries(exprs))


# ----------------------------------------------------------------------------- the turned pulley

@dataclass(frozen=True)
class MomentModel:
    """The pulley turned by delta out of the cable's plane, one cable (module docstring).

    ``vectors`` holds u, w, k, A - D, u', B' - D and A - B' (3 x 1, base frame), all in
    the joint symbols sigma, psi of ``cable_model(1)``, :data:`DELTA` and :data:`RHO_NORM`.
    """

    frame: sp.Matrix
    vectors: dict
    s: sp.Expr
    chord_sq: sp.Expr
    lever: sp.Expr
    moment: sp.Expr
    stiffness: sp.Expr

    @property
    def angles(self) -> tuple:
        c = M.cable_model(1)
        return (c.sigma, c.psi, DELTA)


def _turned_vectors(frame) -> dict:
    """u, w, k, A - D, u', B' - D, A - B' in the pulley frame ``frame`` (rows i, j, k)."""
    c = M.cable_model(1)
    geo = M.pulley_geometry(sp.zeros(3, 1), frame, c.r, c.sigma, c.psi, c.l)
    u, w, n, t = geo["u"], geo["w"], geo["n"], geo["t"]
    k = frame[2, :].T
    a_d = c.r * (u + n) + RHO_NORM * t  # Eqs. (5), (7): A - D on the cable's solution
    u_turned = sp.cos(DELTA) * u + sp.sin(DELTA) * w
    b_d = c.r * (1 + sp.cos(c.psi)) * u_turned + c.r * sp.sin(c.psi) * k  # B' - D, turning rigidly
    return {"u": u, "w": w, "k": k, "A - D": a_d, "u'": u_turned, "B' - D": b_d, "A - B'": a_d - b_d}


@functools.lru_cache(maxsize=None)
def moment_model() -> MomentModel:
    """The (cached) moment of the cable about the swivel axis, pulley frame = base frame."""
    c = M.cable_model(1)
    frame = sp.eye(3)
    v = _turned_vectors(frame)
    # the points themselves: A = D + (A - D), B' = D + (B' - D); D cancels in every difference
    A, B = c.d + v["A - D"], c.d + v["B' - D"]
    chord = A - B
    chord_sq = chord.dot(chord)
    lever = v["k"].dot((B - c.d).cross(TENSION * chord))
    s = v["u"].dot(A - c.d)
    return MomentModel(frame=frame, vectors=v, s=s, chord_sq=chord_sq, lever=lever,
                       moment=lever / sp.sqrt(chord_sq),
                       stiffness=TENSION * c.r * (1 + sp.cos(c.psi)) * s / RHO_NORM)


def frame_invariance() -> bool:
    """Every vector of :func:`moment_model` in a frame Q (a rational quaternion rotation) is Q^T
    times its value at Q = I, and (Q^T x) . (Q^T y) = x . y, (Q^T x) x (Q^T y) = Q^T (x x y)."""
    Q = M.quaternion_frame(*sp.symbols("qb qc qd", real=True))
    vq, vi = _turned_vectors(Q), _turned_vectors(sp.eye(3))
    ok = all(sp.cancel(e) == 0 for name in vi for e in vq[name] - Q.T * vi[name])
    x, y = sp.Matrix(sp.symbols("x1:4", real=True)), sp.Matrix(sp.symbols("y1:4", real=True))
    ok = ok and sp.cancel((Q.T * x).dot(Q.T * y) - x.dot(y)) == 0
    return ok and all(sp.cancel(e) == 0 for e in (Q.T * x).cross(Q.T * y) - Q.T * x.cross(y))


def _at_aligned(expr, mm: MomentModel):
    """``expr`` at delta = 0, with |A - B'(0)| written as ||rho|| where sympy's powers of
    |A - B'(0)|^2 appear (statement 1 at delta = 0, checked for each such power)."""
    e = expr.subs(DELTA, 0)

    def aligned(p):
        return RHO_NORM ** (2 * p.exp) if _zero(p.base - RHO_NORM**2, mm.angles) else p

    return e.replace(lambda x: x.is_Pow and x.exp.is_Rational and x.exp.q == 2, aligned)


@functools.lru_cache(maxsize=None)
def derived_stiffness() -> sp.Expr:
    """-dM/d delta at delta = 0, sympy's derivative of M (the 1/norm(A - B') factor included) in the
    normal form of :func:`~cdprlib.symbolic.model.trig_normal_form`, on the cable's solution."""
    mm = moment_model()
    return -M.trig_normal_form(_at_aligned(sp.diff(mm.moment, DELTA), mm), mm.angles)


def _moment_statements() -> list[Statement]:
    """Statements 1-4 of the module docstring, and the frame invariance that extends them."""
    c = M.cable_model(1)
    mm = moment_model()
    ang = mm.angles
    c1 = 1 + sp.cos(c.psi)
    checks = [
        ("frame invariance", frame_invariance,
         "every vector in a quaternion frame Q is Q^T times its value at Q = I; dot and cross products commute "
         "with Q: the identities below hold in every pulley frame"),
        ("|A - B'|", lambda: _zero(mm.chord_sq - (RHO_NORM**2 + 2 * c.r * c1 * mm.s * (1 - sp.cos(DELTA))), ang),
         "|A - B'(delta)|^2 = ||rho||^2 + 2 r (1 + cos psi) s (1 - cos delta)"),
        ("M(delta)", lambda: _zero(mm.lever + TENSION * c.r * c1 * mm.s * sp.sin(DELTA), ang),
         "M(delta) |A - B'(delta)| = -T r (1 + cos psi) s sin(delta), exactly"),
        ("M(0)", lambda: _zero(_at_aligned(mm.moment, mm), ang), "M(0) = 0"),
        ("kappa", lambda: _zero(derived_stiffness() - mm.stiffness, ang),
         "-dM/d delta (0) = T r (1 + cos psi) s / ||rho|| = kappa (sympy's derivative of M)"),
    ]
    return _timed(checks)


def _timed(checks) -> list:
    """A :class:`Statement` for each ``(name, check, text)``: the check run and timed (it returns
    whether the identity holds)."""
    out = []
    for name, fn, text in checks:
        t0 = time.perf_counter()
        ok = bool(fn())
        out.append(Statement(name, SYMBOLIC, ok, text if ok else f"{name}: the identity does not hold",
                             time.perf_counter() - t0))
    return out


# ----------------------------------------------------------------------------- the balance

@dataclass(frozen=True)
class BalanceModel:
    """The torque balance g(delta) = -kappa sin(delta) + a cos(sigma + delta) + b sin(sigma + delta).

    ``N``, ``D``, ``E`` = sqrt(N^2 + D^2) and ``root`` = atan2(N, D) as in the module
    docstring; ``partials`` {"sigma", "kappa", "a", "b"}: sympy's derivatives of ``root``;
    ``variables`` the same names to their symbols.
    """

    g: sp.Expr
    N: sp.Expr
    D: sp.Expr
    E: sp.Expr
    root: sp.Expr
    partials: dict
    variables: dict


@functools.lru_cache(maxsize=None)
def balance_model() -> BalanceModel:
    """The (cached) balance of one pulley, in sigma of ``cable_model(1)``, :data:`KAPPA`,
    :data:`TORQUE_A` and :data:`TORQUE_B`."""
    sigma = M.cable_model(1).sigma
    a, b = TORQUE_A, TORQUE_B
    g = -KAPPA * sp.sin(DELTA) + a * sp.cos(sigma + DELTA) + b * sp.sin(sigma + DELTA)
    N = a * sp.cos(sigma) + b * sp.sin(sigma)
    D = KAPPA + a * sp.sin(sigma) - b * sp.cos(sigma)
    root = sp.atan2(N, D)
    variables = {"sigma": sigma, "kappa": KAPPA, "a": a, "b": b}
    return BalanceModel(g=g, N=N, D=D, E=sp.sqrt(N**2 + D**2), root=root,
                        partials={k: sp.diff(root, v) for k, v in variables.items()}, variables=variables)


def partial_formulas(sigma, kappa, a, b) -> dict:
    """The formulas of :func:`cdprlib.pulley_torque.misalignment_partials`, transcribed as printed
    there: d delta = (D dN - N dD) / E^2 with dN/dsigma = kappa - D, dD/dsigma = N, dN/da = cos sigma,
    dD/da = sin sigma, dN/db = sin sigma, dD/db = -cos sigma, dD/dkappa = 1."""
    cs, sn = sp.cos(sigma), sp.sin(sigma)
    N = a * cs + b * sn
    D = kappa + a * sn - b * cs
    E = N * N + D * D
    return {"sigma": (D * (kappa - D) - N * N) / E, "kappa": -N / E, "a": (D * cs - N * sn) / E,
            "b": (D * sn + N * cs) / E}


def _on_root(expr, bm: BalanceModel, sign: int = 1):
    """``expr``(delta) with sin, cos of the root sign * (N, D) written as sign * N / E, sign * D / E."""
    e = sp.expand_trig(expr)
    return e.xreplace({sp.sin(DELTA): sign * bm.N / bm.E, sp.cos(DELTA): sign * bm.D / bm.E})


def _balance_statements() -> list[Statement]:
    """The root of the balance, its stability, and the partial derivatives of delta."""
    bm = balance_model()
    sigma = M.cable_model(1).sigma
    gd = sp.diff(bm.g, DELTA)
    E2 = sp.expand(bm.N**2 + bm.D**2)
    printed = partial_formulas(sigma, KAPPA, TORQUE_A, TORQUE_B)

    def root():
        # sympy itself writes sin(atan2(N, D)) as N / E: the substitution is that identity
        same = sp.simplify(sp.sin(bm.root) - bm.N / bm.E) == 0 and sp.simplify(sp.cos(bm.root) - bm.D / bm.E) == 0
        return same and _zero(sp.expand(_on_root(bm.g, bm) * bm.E), (sigma,))

    def stable():
        # g'(root) E = -(N^2 + D^2) = -E^2 (so g' = -E < 0); at the other root, +E^2
        return (_zero(sp.expand(_on_root(gd, bm) * bm.E) + E2, (sigma,))
                and _zero(sp.expand(_on_root(gd, bm, -1) * bm.E) - E2, (sigma,)))

    def implicit():
        # the implicit-function theorem on g: d delta/dx = -g_x / g_delta at the root
        return all(_zero(sp.cancel(-_on_root(sp.diff(bm.g, v), bm) / _on_root(gd, bm)) - bm.partials[k], (sigma,))
                   for k, v in bm.variables.items())

    def formulas():
        return all(_zero(bm.partials[k] - printed[k], (sigma,)) for k in bm.variables)

    checks = [
        ("delta = atan2(N, D)", root,
         "g(atan2(N, D)) = 0 with sin, cos of atan2(N, D) = N / sqrt(N^2 + D^2), D / sqrt(N^2 + D^2)"),
        ("stability", stable, "g'(atan2(N, D)) = -sqrt(N^2 + D^2) < 0: the stable root for any kappa, a, b "
                              "(the other root, atan2(-N, -D), has g' = +sqrt(N^2 + D^2))"),
        ("d delta (implicit)", implicit,
         "sympy's derivatives of atan2(N, D) w.r.t. sigma, kappa, a, b equal -g_x / g_delta at the root"),
        ("d delta (pulley_torque's formulas)", formulas,
         "sympy's derivatives of atan2(N, D) equal the formulas of pulley_torque.misalignment_partials"),
    ]
    return _timed(checks)


def symbolic_statements() -> list[Statement]:
    """The symbolic statements of the module docstring (moment, then balance), timed one by one."""
    return _moment_statements() + _balance_statements()


# ----------------------------------------------------------------------------- kappa(A)

@dataclass(frozen=True)
class StiffnessModel:
    """kappa(A, T) from the closed forms of s, psi, ||rho|| (module docstring), and its derivatives.

    ``args`` are the symbols the expressions depend on, in the order
    :data:`ATTACHMENT` (3), d (3), r, the pulley frame (9, rows i, j, k), :data:`TENSION`.
    """

    kappa: sp.Expr
    dkappa_dT: sp.Expr
    dkappa_dA: sp.Matrix
    args: tuple


@functools.lru_cache(maxsize=None)
def stiffness_model() -> StiffnessModel:
    """The (cached) stiffness of cable 1 as an explicit function of its attachment point."""
    c = M.cable_model(1)
    cfl = c.cf_local
    kappa_local = TENSION * c.r * (1 + cfl["cos_psi"]) * cfl["s"] / cfl["rho_norm"]
    local = c.frame * (ATTACHMENT - c.d)  # [X, Y, h] = [i.(A - d), j.(A - d), k.(A - d)]
    kappa = kappa_local.xreplace(dict(zip(c.local, local)))
    return StiffnessModel(kappa=kappa, dkappa_dT=sp.diff(kappa, TENSION),
                          dkappa_dA=sp.Matrix([kappa]).jacobian(ATTACHMENT),
                          args=tuple(ATTACHMENT) + tuple(c.d) + (c.r,) + tuple(c.frame) + (TENSION,))


@functools.lru_cache(maxsize=None)
def _implicit_stiffness():
    """kappa(q, p) = T r (1 + cos psi) u.(a - d) / ||rho|| of cable 1 (||rho|| = l - r (pi - psi)), with
    its partials: (kappa, d kappa/dp at fixed q, d kappa/dq)."""
    c = M.cable_model(1)
    kq = TENSION * c.r * (1 + sp.cos(c.psi)) * c.u.dot(c.e) / c.rho_norm
    row = sp.Matrix([kq])
    return kq, row.jacobian(M.POSE), row.jacobian(c.joints)


def exact_stiffness_statement(points: list[ExactPoint], seed: int) -> Statement:
    """kappa(A) of :func:`stiffness_model` at exact rational points (module docstring), exactly.

    At every cable of every point, with a random rational tension: its value against kappa of
    the turned pulley at the drawn angles, dkappa/dT against kappa / T, and dkappa/dA . de/dp
    against the implicit route.
    """
    t0 = time.perf_counter()
    rng = random.Random(seed)
    c = M.cable_model(1)
    sm, mm = stiffness_model(), moment_model()
    kq, kq_p, kq_q = _implicit_stiffness()
    count, bad = 0, []
    for ip, pt in enumerate(points):
        for ic, (cs_map, v) in enumerate(zip(pt.cable_subs, pt.values)):
            T = sp.Rational(rng.randint(10, 2000), 10)
            s = {**pt.subs, **cs_map, TENSION: T}
            d = sp.Matrix([cs_map[x] for x in c.d])
            sa = {**s, **dict(zip(ATTACHMENT, d + v["e"]))}
            kappa = exact_value(sp.Matrix([sm.kappa]), sa)[0]
            turned = exact_value(sp.Matrix([mm.stiffness]), {**s, RHO_NORM: v["rho_norm"]})[0]  # -dM/d delta (0)
            Fq, Fp = exact_value(c.partials[0], s), exact_value(c.partials[1], s)
            implicit = exact_value(kq_p, s) + exact_value(kq_q, s) * (-Fq.LUsolve(Fp))
            closed = exact_value(sm.dkappa_dA, sa) * exact_value(c.e.jacobian(M.POSE), s)
            count += 1
            dT = exact_value(sp.Matrix([sm.dkappa_dT]), sa)[0]
            for what, x, y in (("kappa", kappa, turned), ("dkappa/dT", dT, kappa / T),
                               ("dkappa/dp", closed, implicit)):
                if _entries(x) != _entries(y):
                    bad.append(f"point {ip}, cable {ic + 1}: {what}")
    ok = count > 0 and not bad
    detail = (f"kappa(A) of the closed forms equals kappa of the turned pulley, dkappa/dT = kappa / T and "
              f"dkappa/dA . de/dp equals the implicit route, exactly at {count} cables of {len(points)} points"
              if ok else f"kappa(A): MISMATCH at {len(bad)} of {count} cables; first at {bad[0] if bad else '-'}")
    return Statement("kappa(A)", EXACT, ok, detail, time.perf_counter() - t0)

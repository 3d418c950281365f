r"""Symbolic geometrico-static model of a CDPR with swivel pulleys, Eqs. (1)-(13).

Everything here is a sympy expression in generic parameters; nothing is numeric. The
module only *builds* the model and its derivatives; :mod:`cdprlib.symbolic.check`
compares them with the closed forms printed in the paper (:mod:`cdprlib.symbolic.paper`).

Symbols
-------
Pose p = [x, y, z, phi, theta, chi], R = Rx(phi) Ry(theta) Rz(chi). For cable i: the entry
point d_i (3 symbols, base frame), the radius r_i, the pulley frame as nine free entries
(rows i_i, j_i, k_i; orthonormality is *not* built in, it is imposed by the values
substituted at check points, or by :func:`quaternion_frame` for symbolic identities), the
platform-frame attachment Pa'_i. Platform: Pp'_G, m, g.

Two independent ways to the derivatives
---------------------------------------
*Implicit* (the main route). The joint variables q_i = (sigma_i, psi_i, l_i) are kept as
symbols and tied to the pose by the three constraints of one cable,

.. math::

    f_i(q_i, p) = \begin{bmatrix} w_i \cdot (a_i - d_i) \\ n_i \cdot \rho_i \\
        \rho_i^T \rho_i - \|\rho_i\|^2 \end{bmatrix} = 0
    \quad\text{(Eqs. 3, 7, 8, with } \|\rho_i\| = l_i - r_i(\pi - \psi_i)
    \text{ from Eq. 6)},

so that, by the implicit-function theorem,
:math:`\mathrm{d}q_i/\mathrm{d}p = -(\partial f_i/\partial q_i)^{-1}\,\partial f_i/\partial p`.
Sympy computes both partial Jacobians; no hand-made formula enters. Any quantity X(q, p)
(the unit vector t_i, the Jacobian row J_i, ...) then has the total derivative
:math:`\partial X/\partial p + \partial X/\partial q \, \mathrm{d}q/\mathrm{d}p`.

*Closed form* (the cross-check). sigma, psi and l written as explicit functions (atan2,
acos and square roots, as in the numeric code) of the pulley-frame components
[X, Y, h] = Q (a - d) and differentiated directly by sympy; the derivative with respect
to p follows by the chain rule through Q de/dp. The angle sums are expanded into
algebraic cosines and sines, e.g. cos(atan2(Y, X)) = X / sqrt(X^2 + Y^2): identities, not
derivative formulas.

Statics (:func:`robot_model`, n cables): J_i = [t_i^T, (a'_i x t_i)^T] (wrench
coordinates: force, then moment about P), W = m [g; p'_G x g] for the gravity vector g
(the paper's -m g [k; p'_G x k] when g = -g k), T = J_a^{-T} W_a
(Eq. 12), F3 = J_u^T J_a^{-T} W_a - W_u (Eq. 13), where "a" is a tuple of n wrench
coordinates (the split, by default the first n: for n = 3 the force columns) and "u" the
others in increasing order.

H of Eq. (24) is *derived* here from R: with R depending on time, the skew matrix
:math:`\tilde\omega = \dot R R^T` gives omega, and H is the Jacobian of omega with
respect to the angle rates.

The model is built from the definitions of [IMC19]_, never from its printed derivatives.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

__all__ = [
    "POSE",
    "EPS",
    "E_Z",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_matrix",
    "skew",
    "vee",
    "trig_normal_form",
    "derive_angular_velocity_map",
    "quaternion_frame",
    "PoseModel",
    "CableModel",
    "PlatformModel",
    "pose_model",
    "pulley_geometry",
    "closed_form_local",
    "cable_model",
    "platform_model",
    "RobotModel",
    "robot_model",
    "complement",
    "static_residual_of",
]

x, y, z, phi, theta, chi = sp.symbols("x y z phi theta chi", real=True)
#: The pose p = [x, y, z, phi, theta, chi] (6 x 1).
POSE = sp.Matrix([x, y, z, phi, theta, chi])
#: The angles eps = [phi, theta, chi].
EPS = (phi, theta, chi)
#: The vertical unit vector k = e_z of the base frame (the paper's gravity acts along -E_Z).
E_Z = sp.Matrix([0, 0, 1])


def rot_x(a) -> sp.Matrix:
    """Elementary rotation about x by the angle ``a``."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a) -> sp.Matrix:
    """Elementary rotation about y by the angle ``a``."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a) -> sp.Matrix:
    """Elementary rotation about z by the angle ``a``."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation_matrix(phi_, theta_, chi_) -> sp.Matrix:
    """R = Rx(phi) Ry(theta) Rz(chi) (Sec. 2.1): v_base = R v_platform."""
    return rot_x(phi_) * rot_y(theta_) * rot_z(chi_)


def skew(v) -> sp.Matrix:
    """The 3 x 3 matrix ṽ with ṽ x = v x x."""
    v = sp.Matrix(v)
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def vee(S) -> sp.Matrix:
    """Inverse of :func:`skew` (reads the three independent entries of a skew matrix)."""
    return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])


def trig_normal_form(expr, angles) -> sp.Expr:
    """A canonical form of a rational function of cos/sin of ``angles`` (and other symbols).

    cos(a), sin(a) are replaced by polynomial variables c_a, s_a, the expression is put over
    one denominator, and the numerator is reduced modulo c_a^2 + s_a^2 - 1 (a Groebner
    basis, with s_a before c_a, so s_a^2 is rewritten as 1 - c_a^2). The result is zero iff
    ``expr`` vanishes identically for all real angles (where the denominator does not).
    Returned in the c_a, s_a variables mapped back to cos(a), sin(a).
    """
    cs = {}
    back = {}
    rel, s_vars, c_vars = [], [], []
    for a_ in angles:
        C, S = sp.Dummy(f"c_{a_}"), sp.Dummy(f"s_{a_}")
        cs[sp.cos(a_)], cs[sp.sin(a_)] = C, S
        back[C], back[S] = sp.cos(a_), sp.sin(a_)
        rel.append(C**2 + S**2 - 1)
        s_vars.append(S)
        c_vars.append(C)
    num, den = sp.fraction(sp.together(sp.sympify(expr).xreplace(cs)))
    num = sp.expand(num)
    if num != 0 and rel:
        num = sp.reduced(num, rel, *s_vars, *c_vars)[1]
    if num == 0:
        return sp.Integer(0)
    den = sp.expand(den)
    if rel and den.free_symbols & set(back):
        den = sp.reduced(den, rel, *s_vars, *c_vars)[1]
    return (num / den).xreplace(back)


@functools.lru_cache(maxsize=None)
def derive_angular_velocity_map() -> tuple[sp.Matrix, sp.Matrix]:
    r"""H derived from R: omega = H(eps) eps_dot, with omega-tilde = R_dot R^T.

    R_dot = sum_k dR/deps_k eps_dot_k; the entries of R_dot R^T are brought to the normal
    form of :func:`trig_normal_form` (this is where R R^T = I is used).

    Returns
    -------
    H : sympy.Matrix, 3 x 3
        The derived H.
    residual : sympy.Matrix, 3 x 3
        The symmetric part of R_dot R^T, which must vanish (it does: R R^T = I makes
        R_dot R^T skew).
    """
    rates = sp.symbols("phidot thetadot chidot", real=True)
    R = rotation_matrix(*EPS)
    Rdot = sum((R.diff(e) * r for e, r in zip(EPS, rates)), sp.zeros(3, 3))
    Omega = (Rdot * R.T).applyfunc(lambda v: trig_normal_form(v, EPS))
    residual = (Omega + Omega.T).applyfunc(lambda v: trig_normal_form(v, EPS))
    omega = vee(Omega)
    H = omega.jacobian(sp.Matrix(rates)).applyfunc(lambda v: trig_normal_form(v, EPS))
    return H, residual


def quaternion_frame(b, c, d) -> sp.Matrix:
    """A rotation matrix, rational in (b, c, d), from the quaternion (1, b, c, d).

    Orthonormal and proper *identically* (as rational functions), so it stands for a
    generic pulley frame in symbolic identities, and gives exact rational frames at
    rational (b, c, d). It misses only the half-turns.
    """
    a = sp.Integer(1)
    n2 = a**2 + b**2 + c**2 + d**2
    M = sp.Matrix(
        [
            [a**2 + b**2 - c**2 - d**2, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a**2 - b**2 + c**2 - d**2, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a**2 - b**2 - c**2 + d**2],
        ]
    )
    return M / n2


@dataclass(frozen=True)
class PoseModel:
    """The pose and what depends only on it.

    Attributes
    ----------
    p : sympy.Matrix, 6 x 1
        The pose symbols.
    position : sympy.Matrix, 3 x 1
        p_P.
    R : sympy.Matrix, 3 x 3
        Rx Ry Rz.
    H : sympy.Matrix, 3 x 3
        Derived from R (Eq. 24).
    """

    p: sp.Matrix
    position: sp.Matrix
    R: sp.Matrix
    H: sp.Matrix


@functools.lru_cache(maxsize=None)
def pose_model() -> PoseModel:
    """The (cached) pose model."""
    H, _ = derive_angular_velocity_map()
    return PoseModel(p=POSE, position=POSE[:3, :], R=rotation_matrix(*EPS), H=H)


@dataclass(frozen=True)
class CableModel:
    """One cable: generic parameters, joint symbols and the expressions of Eqs. (1)-(8).

    Base-frame components throughout. ``e`` is a_i - d_i.

    Parameters (symbols): ``d`` (3 x 1), ``r``, ``frame`` (3 x 3, rows i, j, k),
    ``a_body`` (Pa'_i, 3 x 1). Joint symbols: ``sigma``, ``psi``, ``l``.

    Implicit-route expressions (functions of p and of the joint symbols):
    ``a_rel`` (a'_i = R Pa'_i), ``a``, ``e``, ``u``, ``w`` (Eq. 2), ``nvec``, ``t`` (Eq. 4),
    ``rho`` (Eq. 5), ``rho_norm`` (Eq. 6: l - r (pi - psi)), ``constraints`` (Eqs. 3, 7, 8),
    ``JT`` (J_i^T, 6 x 1).

    Closed-form expressions: ``cf_local`` (see :func:`closed_form_local`) in the pulley-frame
    components ``local`` = [X, Y, h] of a - d, and ``cf``, the same explicit in p (with u, w,
    n, t in base-frame components, and JT).
    """

    index: int
    d: sp.Matrix
    r: sp.Symbol
    frame: sp.Matrix
    a_body: sp.Matrix
    sigma: sp.Symbol
    psi: sp.Symbol
    l: sp.Symbol
    a_rel: sp.Matrix
    a: sp.Matrix
    e: sp.Matrix
    u: sp.Matrix
    w: sp.Matrix
    nvec: sp.Matrix
    t: sp.Matrix
    rho: sp.Matrix
    rho_norm: sp.Expr
    constraints: sp.Matrix
    JT: sp.Matrix
    local: sp.Matrix
    cf_local: dict
    cf: dict

    @property
    def joints(self) -> sp.Matrix:
        """q_i = [sigma_i, psi_i, l_i] (3 x 1)."""
        return sp.Matrix([self.sigma, self.psi, self.l])

    @property
    def parameters(self) -> tuple[sp.Symbol, ...]:
        """All parameter symbols of the cable: d (3), r, frame (9, row-major), Pa' (3)."""
        return tuple(self.d) + (self.r,) + tuple(self.frame) + tuple(self.a_body)

    # ---- implicit route ---------------------------------------------------------------
    @functools.cached_property
    def partials(self) -> tuple[sp.Matrix, sp.Matrix]:
        """(df/dq (3 x 3), df/dp (3 x 6)) of the constraints f = [Eq. 3; Eq. 7; Eq. 8]."""
        f = self.constraints
        return f.jacobian(self.joints), f.jacobian(POSE)

    def total_derivative(self, X: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
        """(dX/dp at fixed q, dX/dq) for an expression X(q, p); flattened to a column."""
        X = sp.Matrix(X).reshape(len(X), 1)
        return X.jacobian(POSE), X.jacobian(self.joints)


def pulley_geometry(e, frame, r, sigma, psi, l) -> dict:
    """Eqs. (2)-(8) for one cable, for any vector ``e`` = a - d (base frame).

    Returns a dict with u, w (Eq. 2), n, t (Eq. 4), rho (Eq. 5), rho_norm (Eq. 6) and
    constraints = [w.e (Eq. 3); n.rho (Eq. 7); rho.rho - rho_norm^2 (Eq. 8)]. ``e`` may be
    a - d(p) or three free symbols (the latter isolates what depends on the pose only
    through e).
    """
    e = sp.Matrix(e)
    fi, fj, fk = frame[0, :].T, frame[1, :].T, frame[2, :].T
    u = sp.cos(sigma) * fi + sp.sin(sigma) * fj  # Eq. (2)
    w = -sp.sin(sigma) * fi + sp.cos(sigma) * fj
    nvec = sp.cos(psi) * u + sp.sin(psi) * fk  # Eq. (4)
    t = sp.sin(psi) * u - sp.cos(psi) * fk
    rho = e - r * (u + nvec)  # Eq. (5)
    rho_norm = l - r * (sp.pi - psi)  # Eq. (6)
    constraints = sp.Matrix(
        [
            w.dot(e),  # Eq. (3)
            nvec.dot(rho),  # Eq. (7)
            rho.dot(rho) - rho_norm**2,  # Eq. (8)
        ]
    )
    return {"u": u, "w": w, "n": nvec, "t": t, "rho": rho, "rho_norm": rho_norm,
            "constraints": constraints}


def closed_form_local(local, r) -> dict:
    r"""The closed forms of sigma, psi, l in the pulley-frame components of a - d.

    With [X, Y, h] = [i.(a-d), j.(a-d), k.(a-d)] (Eq. 3 and the tangency Eq. 7 solved):

    * sigma = atan2(Y, X), so cos(sigma) = X / s, sin(sigma) = Y / s with s = sqrt(X^2 + Y^2)
      = u.(a - d);
    * (s - r) cos(psi) + h sin(psi) = r (Eq. 7), solved as psi = alpha + beta with
      alpha = atan2(h, s - r), beta = acos(r / R0), R0 = sqrt((s - r)^2 + h^2);
    * ||rho|| = sqrt(R0^2 - r^2), l = ||rho|| + r (pi - psi) (Eq. 6).

    cos(psi), sin(psi) are written by the angle-sum rule (an identity), so that derivatives
    of u, w, n, t are algebraic. The vectors are returned in pulley-frame components
    (u_local = [cos sigma, sin sigma, 0], ...).
    """
    X, Y, h = local
    s = sp.sqrt(X**2 + Y**2)
    cs, ss = X / s, Y / s
    q0 = s - r
    R0 = sp.sqrt(q0**2 + h**2)
    rho_norm = sp.sqrt(q0**2 + h**2 - r**2)
    ca, sa, cb, sb = q0 / R0, h / R0, r / R0, rho_norm / R0
    cpsi, spsi = ca * cb - sa * sb, sa * cb + ca * sb
    psi = sp.atan2(h, q0) + sp.acos(r / R0)
    u = sp.Matrix([cs, ss, 0])
    w = sp.Matrix([-ss, cs, 0])
    k = sp.Matrix([0, 0, 1])
    return {
        "sigma": sp.atan2(Y, X),
        "psi": psi,
        "l": rho_norm + r * (sp.pi - psi),
        "rho_norm": rho_norm,
        "s": s,
        "cos_sigma": cs,
        "sin_sigma": ss,
        "cos_psi": cpsi,
        "sin_psi": spsi,
        "u": u,
        "w": w,
        "n": cpsi * u + spsi * k,
        "t": spsi * u - cpsi * k,
    }


@functools.lru_cache(maxsize=None)
def cable_model(i: int = 1) -> CableModel:
    """The (cached) symbolic model of cable ``i`` (1-based, used in the symbol names)."""
    pm = pose_model()
    d = sp.Matrix(sp.symbols(f"d{i}x d{i}y d{i}z", real=True))
    r = sp.Symbol(f"r{i}", positive=True)
    frame = sp.Matrix(3, 3, sp.symbols(f"i{i}x i{i}y i{i}z j{i}x j{i}y j{i}z k{i}x k{i}y k{i}z", real=True))
    a_body = sp.Matrix(sp.symbols(f"a{i}x a{i}y a{i}z", real=True))
    sigma, psi = sp.symbols(f"sigma{i} psi{i}", real=True)
    l = sp.Symbol(f"l{i}", positive=True)
    fi, fj, fk = frame[0, :].T, frame[1, :].T, frame[2, :].T

    a_rel = pm.R * a_body  # Eq. (1), base frame
    a = pm.position + a_rel
    e = a - d
    geo = pulley_geometry(e, frame, r, sigma, psi, l)
    u, w, nvec, t, rho = geo["u"], geo["w"], geo["n"], geo["t"], geo["rho"]
    rho_norm, constraints = geo["rho_norm"], geo["constraints"]
    JT = t.col_join(a_rel.cross(t))

    # ---- closed forms (explicit in p) -------------------------------------------------
    local = sp.Matrix(sp.symbols(f"X{i} Y{i} h{i}", real=True))
    cfl = closed_form_local(local, r)
    to_p = dict(zip(local, [fi.dot(e), fj.dot(e), fk.dot(e)]))
    cf = {k: (v.xreplace(to_p) if isinstance(v, (sp.Basic, sp.MatrixBase)) else v)
          for k, v in cfl.items()}
    for name in ("u", "w", "n", "t"):  # base-frame components: v = Q^T v_local
        cf[name] = frame.T * cf[name]
    cf["JT"] = cf["t"].col_join(a_rel.cross(cf["t"]))
    return CableModel(
        index=i, d=d, r=r, frame=frame, a_body=a_body, sigma=sigma, psi=psi, l=l,
        a_rel=a_rel, a=a, e=e, u=u, w=w, nvec=nvec, t=t, rho=rho, rho_norm=rho_norm,
        constraints=constraints, JT=JT, local=local, cf_local=cfl, cf=cf,
    )


@dataclass(frozen=True)
class PlatformModel:
    """Mass properties and the gravity wrench.

    Attributes
    ----------
    m : sympy.Symbol
        Mass (kg).
    gvec : sympy.Matrix, 3 x 1
        The gravity vector g (m/s^2, base frame), symbols ``g_x, g_y, g_z``: a general
        direction; the paper's case is g = -g k.
    com_body : sympy.Matrix, 3 x 1
        Pp'_G, platform frame (symbols ``gx, gy, gz``).
    g_rel : sympy.Matrix, 3 x 1
        p'_G = R Pp'_G, base frame.
    W : sympy.Matrix, 6 x 1
        m [g; p'_G x g], force then moment about P (the paper's -m g [k; p'_G x k]
        for g = -g k).
    """

    m: sp.Symbol
    gvec: sp.Matrix
    com_body: sp.Matrix
    g_rel: sp.Matrix
    W: sp.Matrix

    @property
    def parameters(self) -> tuple[sp.Symbol, ...]:
        """All parameter symbols of the platform: m, g (3), Pp'_G (3)."""
        return (self.m,) + tuple(self.gvec) + tuple(self.com_body)


@functools.lru_cache(maxsize=None)
def platform_model() -> PlatformModel:
    """The (cached) platform model."""
    pm = pose_model()
    m = sp.Symbol("m", positive=True)
    gvec = sp.Matrix(sp.symbols("g_x g_y g_z", real=True))
    com_body = sp.Matrix(sp.symbols("gx gy gz", real=True))
    g_rel = pm.R * com_body
    W = m * gvec.col_join(g_rel.cross(gvec))
    return PlatformModel(m=m, gvec=gvec, com_body=com_body, g_rel=g_rel, W=W)


def complement(split) -> tuple[int, ...]:
    """The "u" wrench coordinates: 0..5 without ``split``, increasing."""
    return tuple(c for c in range(6) if c not in split)


def static_residual_of(J: sp.Matrix, W: sp.Matrix, split) -> sp.Matrix:
    """F3 = J_u^T J_a^{-T} W_a - W_u (Eq. 13) for any J (n x 6) and W (6 x 1).

    J_a = the columns ``split`` of J, J_u the others in increasing order; the inverse is
    taken by sympy (adjugate over determinant), so this works for symbolic entries too.
    """
    split = tuple(split)
    uc = complement(split)
    Ja = J.extract(list(range(J.rows)), list(split))
    Ju = J.extract(list(range(J.rows)), list(uc))
    Wa = W.extract(list(split), [0])
    Wu = W.extract(list(uc), [0])
    JaT = Ja.T
    T = JaT.adjugate() * Wa / JaT.det()  # Eq. (12)
    return Ju.T * T - Wu


@dataclass(frozen=True)
class RobotModel:
    """n cables and the platform: the statics of Eqs. (9)-(13) in the joint symbols.

    The inverse of J_a is formed in free symbols standing for the entries of J and W
    (``J_symbols``, ``W_symbols``), so that T and F3 stay small; ``T`` and ``F3`` substitute
    the model's J and W into them (cheap: no determinant of large entries is expanded).

    Attributes
    ----------
    cables : tuple of CableModel
        Cable i uses the symbols with index i, 1-based.
    platform : PlatformModel
    split : tuple of int
        The n wrench coordinates forming J_a (0..5: fx, fy, fz, mx, my, mz).
    J : sympy.Matrix, n x 6
        Rows J_i = [t_i^T, (a'_i x t_i)^T] (Eq. 9), in p and the joint symbols.
    W : sympy.Matrix, 6 x 1
        The gravity wrench.
    J_symbols, W_symbols : sympy.Matrix
        Free symbols for the entries of J and W.
    T_of : sympy.Matrix, n x 1
        J_a^{-T} W_a (Eq. 12) in J_symbols, W_symbols (adjugate over determinant).
    F3_of : sympy.Matrix, (6 - n) x 1
        J_u^T J_a^{-T} W_a - W_u (Eq. 13) in J_symbols, W_symbols.
    """

    cables: tuple
    platform: PlatformModel
    split: tuple
    J: sp.Matrix
    W: sp.Matrix
    J_symbols: sp.Matrix
    W_symbols: sp.Matrix
    T_of: sp.Matrix
    F3_of: sp.Matrix

    @property
    def statics_map(self) -> dict:
        """{J_symbols, W_symbols: the model's J, W entries}."""
        return dict(zip(list(self.J_symbols) + list(self.W_symbols), list(self.J) + list(self.W)))

    @property
    def T(self) -> sp.Matrix:
        """Eq. (12) in p and the joint symbols."""
        return self.T_of.xreplace(self.statics_map)

    @property
    def F3(self) -> sp.Matrix:
        """Eq. (13) in p and the joint symbols."""
        return self.F3_of.xreplace(self.statics_map)


@functools.lru_cache(maxsize=None)
def robot_model(n: int = 3, split: tuple | None = None) -> RobotModel:
    """The (cached) n-cable model; ``split`` defaults to the first n wrench coordinates.

    For n = 3 the default split is the paper's: J_a = the three force columns.
    """
    if not 1 <= n <= 5:
        raise ValueError(f"an under-actuated robot has 1 to 5 cables, got {n}")
    split = tuple(range(n)) if split is None else tuple(int(c) for c in split)
    if len(split) != n or len(set(split)) != n or not all(0 <= c < 6 for c in split):
        raise ValueError(f"split must be {n} distinct wrench coordinates in 0..5, got {split}")
    cables = tuple(cable_model(i) for i in range(1, n + 1))
    plat = platform_model()
    J = sp.Matrix.vstack(*[c.JT.T for c in cables])
    Js = sp.Matrix(n, 6, lambda i, j: sp.Symbol(f"J_{i + 1}{j + 1}"))
    Ws = sp.Matrix(6, 1, lambda i, j: sp.Symbol(f"W_{i + 1}"))
    JaT = Js.extract(list(range(n)), list(split)).T
    T_of = JaT.adjugate() * Ws.extract(list(split), [0]) / JaT.det()
    F3_of = static_residual_of(Js, Ws, split)
    return RobotModel(cables=cables, platform=plat, split=split, J=J, W=plat.W,
                      J_symbols=Js, W_symbols=Ws, T_of=T_of, F3_of=F3_of)

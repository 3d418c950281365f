r"""Check the paper's closed forms, Eqs. (23)-(28), against independently derived ones; and cdprlib.pulley_torque.

The derived side comes from :mod:`cdprlib.symbolic.model` (implicit differentiation of
the constraints (3), (7), (8); sympy's Jacobians of J_i^T, W and F3; H from R), the
paper's side from :mod:`cdprlib.symbolic.paper`. Each equation is checked *in isolation*:
the ingredients a formula is written with (for instance dsigma/dp and dpsi/dp inside
Eq. 26, or dJ^T/dp inside Eq. 28) are the derived ones, so a wrong equation is reported
as itself and not as a failure of everything that uses it.

Methods
-------
*symbolic*: the difference, as a rational function of cos/sin of the angles and of the
other symbols, is reduced to zero (numerator modulo cos^2 + sin^2 - 1, see
:func:`cdprlib.symbolic.model.trig_normal_form`). For Eqs. (23) and (27) this is done in
two steps that together are a proof for every robot and pose:

1. the constraints depend on the pulley frame Q (rows i, j, k) only through the
   components Q (a - d): f(q, a - d; Q) = f(q, Q (a - d); I) for every rotation Q
   (checked with Q a rational quaternion rotation), and the paper's vectors transform the
   same way (w^T = w_local^T Q, ...), so an identity at Q = I holds at every Q;
2. at Q = I, with d eliminated by the constraints (a - d = r (u + n) + ||rho|| t,
   l = ||rho|| + r (pi - psi)), the implicit derivative minus the paper's form reduces to
   zero for a generic pose, attachment point, radius, sigma, psi and ||rho||.

Eq. (25) (dJ^T/dp) and Eq. (26) (dt/dp) are identities in the joint-rate matrix
dq/dp; they are checked with dq/dp replaced by a matrix of free symbols.

*exact*: at random valid robots and poses built with rational values of every quantity
(:mod:`cdprlib.symbolic.points`), the derived and the printed forms are evaluated in exact
rational arithmetic and must agree exactly. This is the only method for Eq. (28): sympy
differentiates F3 (Eq. 13, as a function of free J and W, with J_a^{-T} as adjugate over
determinant) with respect to the entries of J and W, and the chain rule through the
derived dJ_i^T/dp and dW/dp gives dF3/dp. The same points also
compare the implicit derivatives with the direct derivatives of the closed forms
(atan2, acos, sqrt): two derivations that must agree.

The full check uses 20 points with 3 cables (two splits each: the force columns and a
random one) and a few points with 1, 2 and 4 cables; ``fast=True`` uses 4 points.

*The pulley torque.* A last result, labelled ``"torque"``, checks :mod:`cdprlib.pulley_torque`
against its derivation (:mod:`cdprlib.symbolic.torque`): the symbolic statements there, the
closed-form stiffness kappa(A) exactly at the same points, and the numeric module against
the lambdified derivation in floating point (:func:`cdprlib.symbolic.numeric.torque_statements`).

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

import argparse
import functools
import random
import sys
import time
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from . import model as M
from . import numeric
from . import torque as TQ
from .latex import write_latex
from .paper import PAPER, PaperForms
from .points import ExactPoint, derived_at_point, exact_value, random_exact_point

__all__ = ["CheckResult", "EQUATIONS", "run_check", "main_check", "write_latex", "format_results",
           "result_name", "derived_at_point"]

#: What each equation of the paper gives, in the order printed.
EQUATIONS = {
    "(23)": "d sigma_i/dp and d l_i/dp",
    "(24)": "H: angle rates to angular velocity for R = Rx Ry Rz",
    "(25)": "d J_i^T/dp and dW/dp",
    "(26)": "d t_i/dp and d a'_i/dp",
    "(27)": "d psi_i/dp",
    "(28)": "dF3/dp (Eq. 13 differentiated)",
}

SEED = 2019


@dataclass(frozen=True)
class CheckResult:
    """The outcome of the check of one equation.

    Attributes
    ----------
    label : str
        The equation, ``"(23)"`` ... ``"(28)"``.
    covers : str
        What the equation gives.
    method : str
        How it was settled (symbolic identity, exact rational points, ...).
    verified : bool
        True iff every sub-check passed.
    detail : str
        One line per sub-check.
    seconds : float
        Wall time spent on this equation.
    """

    label: str
    covers: str
    method: str
    verified: bool
    detail: str
    seconds: float = 0.0


@dataclass
class _Sub:
    name: str
    method: str
    ok: bool
    detail: str
    seconds: float = 0.0


@dataclass
class _Acc:
    """Accumulates the comparisons of one quantity over points."""

    name: str
    count: int = 0
    worst: float = 0.0
    failure: str = ""

    def compare(self, derived: sp.Matrix, printed: sp.Matrix, where: str) -> None:
        """Record whether ``derived`` and ``printed`` (or a second derivation) are equal."""
        self.count += 1
        diff = sp.Matrix(derived) - sp.Matrix(printed)
        if any(v != 0 for v in diff):
            scale = max(1.0, max(abs(float(v)) for v in derived))
            rel = max(abs(float(v)) for v in diff) / scale
            self.worst = max(self.worst, rel)
            if not self.failure:
                k = next(j for j, v in enumerate(diff) if v != 0)
                self.failure = (
                    f"{where}: entry {divmod(k, diff.cols)} derived {float(derived[k]):.12g}"
                    f" vs printed {float(sp.Matrix(printed)[k]):.12g}"
                )

    @property
    def ok(self) -> bool:
        return self.count > 0 and not self.failure

    def summary(self) -> str:
        if self.ok:
            return f"{self.name}: equal exactly at {self.count} evaluations"
        if self.count == 0:
            return f"{self.name}: not evaluated"
        return f"{self.name}: MISMATCH (max relative difference {self.worst:.3g}); first at {self.failure}"


# ----------------------------------------------------------------------------- helpers

def _is_zero(exprs, angles) -> bool:
    return all(M.trig_normal_form(v, angles) == 0 for v in sp.Matrix(exprs))


@functools.lru_cache(maxsize=None)
def _F3_gradient(n: int, split: tuple):
    """Sympy's gradient of F3 (Eq. 13) w.r.t. the entries of J (n x 6) and W (6), lambdified.

    J and W are free symbols here, J_a^{-T} is adjugate over determinant, and the two
    Jacobians are rational functions with integer coefficients; they are turned into plain
    Python functions so that they can be evaluated on :class:`fractions.Fraction` exactly.
    """
    Js = sp.Matrix(n, 6, lambda i, j: sp.Symbol(f"J{i}{j}"))
    Ws = sp.Matrix(6, 1, lambda i, j: sp.Symbol(f"W{i}"))
    F3 = M.static_residual_of(Js, Ws, split)
    gJ = F3.jacobian(list(Js))  # columns in row-major order of J
    gW = F3.jacobian(list(Ws))
    args = list(Js) + list(Ws)
    return (sp.lambdify(args, gJ.tolist(), modules="math", cse=True),
            sp.lambdify(args, gW.tolist(), modules="math", cse=True))


def _frac(v) -> Fraction:
    v = sp.Rational(v)
    return Fraction(int(v.p), int(v.q))


def _derived_dF3(J: sp.Matrix, W: sp.Matrix, dJT: list, dW: sp.Matrix, split) -> sp.Matrix:
    """dF3/dp by the chain rule through sympy's gradient of Eq. (13), exactly.

    dF3/dp = dF3/dJ . dJ/dp + dF3/dW . dW/dp, where dJ_i/dp (the rows of J) is the
    derived dJ_i^T/dp and the gradient is :func:`_F3_gradient`.
    """
    n = J.rows
    gJ_f, gW_f = _F3_gradient(n, tuple(split))
    vals = [_frac(v) for v in list(J) + list(W)]
    gJ = sp.Matrix(gJ_f(*vals)).applyfunc(lambda v: sp.Rational(v.numerator, v.denominator))
    gW = sp.Matrix(gW_f(*vals)).applyfunc(lambda v: sp.Rational(v.numerator, v.denominator))
    # d vec(J)/dp, row-major: row 6 i + j is d J_ij / dp = row j of dJ_i^T/dp.
    dJ = sp.Matrix.vstack(*[dJT[i] for i in range(n)])
    return gJ * dJ + gW * dW


# ----------------------------------------------------------------------------- symbolic

_SYMBOLIC = "symbolic identity (sympy; numerator reduced modulo cos^2 + sin^2 - 1)"


def _symbolic_checks(forms: PaperForms) -> dict[str, list[_Sub]]:
    """The symbolic sub-checks of each equation, {label: [_Sub]}, timed one by one."""
    c = M.cable_model(1)
    pm = M.pose_model()
    plat = M.platform_model()
    H = pm.H
    res: dict[str, list[_Sub]] = {k: [] for k in EQUATIONS}

    def timed(label, name, fn):
        t0 = time.perf_counter()
        ok, detail = fn()
        res[label].append(_Sub(name, _SYMBOLIC, ok, detail, time.perf_counter() - t0))

    timed("(24)", "H", lambda: _check_H(forms))
    timed("(26)", "da'/dp", lambda: _check_da_rel(forms, c, H))
    timed("(25)", "dW/dp", lambda: _check_dW(forms, plat, H))
    # (26), left, and (25), left: identities in a free joint-rate matrix D = dq/dp.
    D = sp.Matrix(3, 6, lambda i, j: sp.Symbol(f"D{i}{j}", real=True))
    t_der = c.t.jacobian(M.POSE) + c.t.jacobian(c.joints) * D
    timed("(26)", "dt/dp", lambda: _check_dt(forms, c, D, t_der))
    timed("(25)", "dJ^T/dp", lambda: _check_dJT(forms, c, D, t_der))
    for label, sub in _implicit_rate_checks(forms, c, H):
        res[label].append(sub)
    return res


def _check_H(forms: PaperForms) -> tuple[bool, str]:
    """(24): H derived from R (omega~ = R_dot R^T) against the printed H."""
    Hd, resid = M.derive_angular_velocity_map()
    ok_res = all(v == 0 for v in resid)
    ok = ok_res and _is_zero(Hd - forms.angular_velocity_map(M.phi, M.theta), M.EPS)
    return ok, ("R_dot R^T is skew; derived H equals Eq. (24)" if ok else
                f"derived H = {Hd.tolist()} differs from the printed form")


def _check_da_rel(forms: PaperForms, c, H) -> tuple[bool, str]:
    """(26), right: da'/dp = Jacobian of R Pa' against [0, -ã H]."""
    d = c.a_rel.jacobian(M.POSE) - forms.da_rel_dp(c.a_rel, H)
    ok = _is_zero(d, M.EPS)
    return ok, "da'/dp: Jacobian of R Pa'_i equals [0, -ã H]" if ok else "da'/dp differs"


def _check_dW(forms: PaperForms, plat, H) -> tuple[bool, str]:
    """(25), right: dW/dp."""
    d = plat.W.jacobian(M.POSE) - forms.dW_dp(plat.m, plat.gvec, plat.g_rel, H)
    ok = _is_zero(d, M.EPS)
    return ok, ("dW/dp: Jacobian of m [g; p'_G x g] (any gravity vector g) equals the printed form"
                if ok else "dW/dp differs")


def _check_dt(forms: PaperForms, c, D, t_der) -> tuple[bool, str]:
    """(26), left: dt/dp for the free joint rates D, against w sin(psi) dsigma/dp + n dpsi/dp."""
    d = t_der - forms.dt_dp(c.w, c.nvec, sp.sin(c.psi), D[0, :], D[1, :])
    ok = _is_zero(d, M.EPS + (c.sigma, c.psi))
    return ok, ("dt/dp: total derivative of t(sigma, psi) equals w sin(psi) dsigma/dp + n dpsi/dp"
                " for any dsigma/dp, dpsi/dp" if ok else "dt/dp differs")


def _check_dJT(forms: PaperForms, c, D, t_der) -> tuple[bool, str]:
    """(25), left: dJ_i^T/dp for the free joint rates D."""
    d_der = c.JT.jacobian(M.POSE) + c.JT.jacobian(c.joints) * D
    d = d_der - forms.dJT_dp(t_der, c.a_rel, c.t, c.a_rel.jacobian(M.POSE))
    ok = _is_zero(d, M.EPS + (c.sigma, c.psi))
    return ok, ("dJ_i^T/dp: total derivative of [t; a' x t] equals the printed form for any"
                " dq/dp" if ok else "dJ^T/dp differs")


def _frame_invariance(c) -> bool:
    """Step 1 of (23), (27): the constraints and the vectors u, w, n, t move with the pulley frame Q."""
    E = sp.Matrix(sp.symbols("e1 e2 e3", real=True))
    Q = M.quaternion_frame(*sp.symbols("qb qc qd", real=True))
    g1 = M.pulley_geometry(E, Q, c.r, c.sigma, c.psi, c.l)
    g2 = M.pulley_geometry(Q * E, sp.eye(3), c.r, c.sigma, c.psi, c.l)
    ok = all(sp.cancel(sp.expand(v)) == 0 for v in g1["constraints"] - g2["constraints"])
    for name in ("u", "w", "n", "t"):
        ok = ok and all(sp.cancel(v) == 0 for v in g1[name] - Q.T * g2[name])
    return ok


def _implicit_joint_rates(c) -> sp.Matrix:
    """dq/dp (3 x 6, rows dsigma, dpsi, dl) of Eqs. (3), (7), (8) by implicit differentiation."""
    Fq, Fp = c.partials
    dq = sp.zeros(3, 6)
    # Eq. (3) involves sigma only, Eq. (7) sigma and psi: df/dq is lower triangular.
    assert Fq[0, 1] == 0 and Fq[0, 2] == 0 and Fq[1, 2] == 0
    dq[0, :] = -Fp[0, :] / Fq[0, 0]
    dq[1, :] = -(Fp[1, :] + Fq[1, 0] * dq[0, :]) / Fq[1, 1]
    dq[2, :] = -(Fp[2, :] + Fq[2, 0] * dq[0, :] + Fq[2, 1] * dq[1, :]) / Fq[2, 2]
    return dq


def _on_solution_manifold(c):
    """Step 2 of (23), (27): a map of expressions to Q = I with d and l eliminated by the constraints.

    a - d = r (u + n) + ||rho|| t and l = ||rho|| + r (pi - psi), with ||rho|| a free positive symbol.
    """
    L = sp.Symbol("rho_norm", positive=True)
    identity = dict(zip(list(c.frame), list(sp.eye(3))))
    geo = M.pulley_geometry(sp.zeros(3, 1), sp.eye(3), c.r, c.sigma, c.psi, c.l)
    e_sol = c.r * (geo["u"] + geo["n"]) + L * geo["t"]
    pm_ = M.pose_model()
    d_sol = dict(zip(c.d, list(pm_.position + c.a_rel - e_sol)))
    l_sol = {c.l: L + c.r * (sp.pi - c.psi)}

    def on_manifold(expr):
        return sp.Matrix(expr).xreplace(identity).xreplace(d_sol).xreplace(l_sol)

    return on_manifold


def _implicit_rate_checks(forms: PaperForms, c, H) -> list[tuple[str, _Sub]]:
    """(23), (27): frame invariance, then the identity at Q = I on the solution manifold.

    One ``(label, _Sub)`` per rate (dsigma/dp, dpsi/dp, dl/dp); each is charged a third
    of the invariance lemma's time.
    """
    inv_t0 = time.perf_counter()
    inv_ok = _frame_invariance(c)
    inv_s = time.perf_counter() - inv_t0

    dq = _implicit_joint_rates(c)
    on_manifold = _on_solution_manifold(c)
    angles = M.EPS + (c.sigma, c.psi)
    printed = {
        "dsigma/dp": forms.dsigma_dp(c.w, c.u, c.e, c.a_rel, H),
        "dpsi/dp": forms.dpsi_dp(c.nvec, c.rho_norm, c.a_rel, H),
        "dl/dp": forms.dl_dp(c.t, c.a_rel, H),
    }
    out = []
    for k, (name, label) in enumerate(
        (("dsigma/dp", "(23)"), ("dpsi/dp", "(27)"), ("dl/dp", "(23)"))
    ):
        t0 = time.perf_counter()
        ok = inv_ok and _is_zero(on_manifold(dq[k, :] - printed[name]), angles)
        detail = (
            f"{name}: implicit derivative of Eqs. (3), (7), (8) equals the printed form"
            " (frame invariance + identity at Q = I for a generic pose)"
            if ok else
            (f"{name}: the implicit derivative differs from the printed form"
             if inv_ok else "the frame-invariance lemma failed")
        )
        out.append((label, _Sub(name, _SYMBOLIC, ok, detail, time.perf_counter() - t0 + inv_s / 3)))
    return out


# ----------------------------------------------------------------------------- exact points

def _exact_checks(forms: PaperForms, points: list[ExactPoint], splits: list[list[tuple]]) -> dict:
    accs = {
        "(23)": [_Acc("dsigma/dp"), _Acc("dl/dp"), _Acc("closed-form dsigma/dp, dl/dp (cross-check)")],
        "(24)": [_Acc("H")],
        "(25)": [_Acc("dJ^T/dp"), _Acc("dW/dp")],
        "(26)": [_Acc("dt/dp"), _Acc("da'/dp"), _Acc("closed-form dt/dp (cross-check)")],
        "(27)": [_Acc("dpsi/dp"), _Acc("closed-form dpsi/dp (cross-check)")],
        "(28)": [_Acc("dF3/dp"), _Acc("composed: dF3/dp with (23)-(27) also printed forms")],
    }
    seconds = {k: 0.0 for k in accs}
    for ip, (pt, pt_splits) in enumerate(zip(points, splits)):
        t0 = time.perf_counter()
        dv = derived_at_point(pt)
        setup = time.perf_counter() - t0
        for k in seconds:
            seconds[k] += setup / 6
        H = dv["H"]
        H_printed = exact_value(forms.angular_velocity_map(M.phi, M.theta), pt.subs)
        where = f"point {ip} (n = {pt.n})"
        t0 = time.perf_counter()
        accs["(24)"][0].compare(H, H_printed, where)
        seconds["(24)"] += time.perf_counter() - t0
        comp_dJT = []
        for ic, cb in enumerate(dv["cables"]):
            w_ = f"{where}, cable {ic + 1}"
            t0 = time.perf_counter()
            ds = forms.dsigma_dp(cb["w"], cb["u"], cb["e"], cb["a_rel"], H)
            accs["(23)"][0].compare(cb["dq"][0, :], ds, w_)
            accs["(23)"][1].compare(cb["dq"][2, :], forms.dl_dp(cb["t"], cb["a_rel"], H), w_)
            accs["(23)"][2].compare(cb["cf_dq"].extract([0, 2], list(range(6))),
                                    cb["dq"].extract([0, 2], list(range(6))), w_)
            seconds["(23)"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            dp = forms.dpsi_dp(cb["n"], cb["rho_norm"], cb["a_rel"], H)
            accs["(27)"][0].compare(cb["dq"][1, :], dp, w_)
            accs["(27)"][1].compare(cb["cf_dq"][1, :], cb["dq"][1, :], w_)
            seconds["(27)"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            dtp = forms.dt_dp(cb["w"], cb["n"], cb["sin_psi"], cb["dq"][0, :], cb["dq"][1, :])
            accs["(26)"][0].compare(cb["dt"], dtp, w_)
            accs["(26)"][1].compare(cb["da"], forms.da_rel_dp(cb["a_rel"], H), w_)
            accs["(26)"][2].compare(cb["cf_dt"], cb["dt"], w_)
            seconds["(26)"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            accs["(25)"][0].compare(cb["dJT"], forms.dJT_dp(cb["dt"], cb["a_rel"], cb["t"], cb["da"]), w_)
            seconds["(25)"] += time.perf_counter() - t0
            # the all-printed chain, for the composed (28) comparison
            ds_p = forms.dsigma_dp(cb["w"], cb["u"], cb["e"], cb["a_rel"], H_printed)
            dp_p = forms.dpsi_dp(cb["n"], cb["rho_norm"], cb["a_rel"], H_printed)
            dt_p = forms.dt_dp(cb["w"], cb["n"], cb["sin_psi"], ds_p, dp_p)
            da_p = forms.da_rel_dp(cb["a_rel"], H_printed)
            comp_dJT.append(forms.dJT_dp(dt_p, cb["a_rel"], cb["t"], da_p))
        t0 = time.perf_counter()
        plat = M.platform_model()
        gvec = plat.gvec.xreplace(pt.subs)
        dW_printed = forms.dW_dp(pt.subs[plat.m], gvec, dv["g_rel"], H)
        accs["(25)"][1].compare(dv["dW"], dW_printed, where)
        seconds["(25)"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        dJT = [cb["dJT"] for cb in dv["cables"]]
        dW_comp = forms.dW_dp(pt.subs[plat.m], gvec, dv["g_rel"], H_printed)
        for split in pt_splits:
            derived = _derived_dF3(dv["J"], dv["W"], dJT, dv["dW"], split)
            accs["(28)"][0].compare(derived, forms.dF3_dp(dv["J"], dv["W"], dJT, dv["dW"], split),
                                    f"{where}, split {split}")
            accs["(28)"][1].compare(derived, forms.dF3_dp(dv["J"], dv["W"], comp_dJT, dW_comp, split),
                                    f"{where}, split {split}")
        seconds["(28)"] += time.perf_counter() - t0
    return accs, seconds


def _make_points(fast: bool, seed: int):
    rng = random.Random(seed)
    plan = [3] * (4 if fast else 20)
    if not fast:
        plan += [1, 1, 2, 2, 2, 4, 4]
    points, splits = [], []
    for n in plan:
        pt = random_exact_point(rng, n)
        sp_list = []
        if n == 3:
            sp_list.append((0, 1, 2))  # the paper's split: J_a = the force columns
        while len(sp_list) < (2 if n == 3 else 1):
            cand = tuple(sorted(rng.sample(range(6), n)))
            if cand not in sp_list:
                sp_list.append(cand)
        points.append(pt)
        splits.append(sp_list)
    return points, splits


# ----------------------------------------------------------------------------- the pulley torque

def _torque_result(points: list[ExactPoint], seed: int) -> CheckResult:
    """The check of :mod:`cdprlib.pulley_torque`: the statements of :mod:`cdprlib.symbolic.torque`, the
    exact points, and the numeric module against the lambdified derivation."""
    subs = (TQ.symbolic_statements() + [TQ.exact_stiffness_statement(points, seed)]
            + numeric.torque_statements(points, seed))
    methods = [TQ.SYMBOLIC, f"{TQ.EXACT} at {len(points)} random robots/poses",
               "floating point against the lambdified derivation"]
    lines = [st.detail + ("" if st.ok else "  [FAILED]") for st in subs]
    return CheckResult(label=TQ.LABEL, covers=TQ.COVERS, method=" + ".join(methods),
                       verified=all(st.ok for st in subs), detail="\n".join(lines),
                       seconds=sum(st.seconds for st in subs))


def result_name(result: CheckResult) -> str:
    """``"Eq. (23)"`` for an equation of the paper, ``"Torque model"`` for the check of cdprlib.pulley_torque."""
    return f"Eq. {result.label}" if result.label.startswith("(") else TQ.NAME


# ----------------------------------------------------------------------------- driver

def run_check(fast: bool = False, forms: PaperForms = PAPER, seed: int = SEED) -> list[CheckResult]:
    """Check Eqs. (23)-(28) and the pulley-torque model: one :class:`CheckResult` per equation, in
    order, then one labelled ``"torque"`` (:mod:`cdprlib.symbolic.torque`, at the same points).

    Parameters
    ----------
    fast : bool
        4 random points instead of 20 (+ 7 with other numbers of cables); the symbolic
        identities are run in both modes.
    forms : PaperForms
        The closed forms under test (default: the paper's). Pass an altered set to see
        the check fail.
    seed : int
        Seed of the random robots and poses.
    """
    sym = _symbolic_checks(forms)
    points, splits = _make_points(fast, seed)
    accs, seconds = _exact_checks(forms, points, splits)
    counts = {}
    for pt in points:
        counts[pt.n] = counts.get(pt.n, 0) + 1
    npts = ", ".join(f"{v} with {k} cable{'s' if k > 1 else ''}" for k, v in sorted(counts.items()))
    exact_method = f"exact rational arithmetic at {len(points)} random robots/poses"
    results = []
    for label, covers in EQUATIONS.items():
        subs = sym[label]
        acc = accs[label]
        ok_sym = all(s.ok for s in subs)
        main_acc = [a for a in acc if "cross-check" not in a.name and "composed" not in a.name]
        extra_acc = [a for a in acc if a not in main_acc]
        ok_exact = all(a.ok for a in main_acc)
        ok_cross = all(a.ok for a in extra_acc if "cross-check" in a.name)
        verified = ok_sym and ok_exact and ok_cross
        methods = []
        if subs:
            methods.append("symbolic identity")
        methods.append(exact_method)
        lines = [s.detail + ("" if s.ok else "  [FAILED]") for s in subs]
        lines += [a.summary() for a in acc]
        lines.append(f"points: {npts} (seed {seed})")
        results.append(
            CheckResult(
                label=label, covers=covers, method=" + ".join(methods), verified=verified,
                detail="\n".join(lines),
                seconds=sum(s.seconds for s in subs) + seconds[label],
            )
        )
    results.append(_torque_result(points, seed))
    return results


def format_results(results: list[CheckResult], verbose: bool = False) -> str:
    """One line per result: its name (:func:`result_name`), what it covers, method, verified/FAILED."""
    lines = []
    for r in results:
        status = "verified" if r.verified else "FAILED"
        lines.append(f"{result_name(r)} {r.covers}: {r.method}: {status} ({r.seconds:.1f} s)")
        if verbose or not r.verified:
            lines += ["    " + d for d in r.detail.splitlines()]
    return "\n".join(lines)


def main_check(argv=None) -> int:
    """Command-line entry: one line per equation (23)-(28), one for the torque model; exit status 1 on failure."""
    parser = argparse.ArgumentParser(
        prog="cdpr derive --check",
        description="Check the closed forms of Eqs. (23)-(28), and cdprlib.pulley_torque, against sympy derivations.",
    )
    parser.add_argument("--fast", action="store_true", help="4 random points instead of 27")
    parser.add_argument("--verbose", "-v", action="store_true", help="print every sub-check")
    parser.add_argument("--seed", type=int, default=SEED)
    args = parser.parse_args([] if argv is None else list(argv))
    t0 = time.perf_counter()
    results = run_check(fast=args.fast, seed=args.seed)
    print(format_results(results, verbose=args.verbose))
    ok = all(r.verified for r in results)
    print(f"{'all verified' if ok else 'FAILED'} in {time.perf_counter() - t0:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main_check(sys.argv[1:]))

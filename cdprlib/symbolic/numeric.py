r"""The derived expressions of :mod:`cdprlib.symbolic.model` and :mod:`cdprlib.symbolic.torque`, lambdified for numpy.

This is the bridge from the symbolic model to the numeric library: :func:`reference`
evaluates the *derived* quantities (not the paper's closed forms) at a batch of poses of
a :class:`cdprlib.robot.Robot`, and :func:`compare_with_numeric` measures how far the
numeric code (``cdprlib.kinematics``, ``cdprlib.statics``, ``cdprlib.pulley_torque``) is
from them.

How the reference is computed, per cable and vectorised over poses:

1. sigma, psi, l from the closed forms (Eqs. 3, 7, 8 solved) evaluated at p;
2. the joint rates dq/dp = -(df/dq)^{-1} df/dp of the implicit route, with both partial
   Jacobians lambdified and the 3 x 3 system solved numerically;
3. dt/dp, dJ_i^T/dp as total derivatives (df/dp + df/dq dq/dp) of the lambdified partials;
4. T from Eq. (12), and dF3/dp by the chain rule through J and W, with the partials of
   Eqs. (12)-(13) (tensions as unknowns, implicit-function theorem) from sympy;
5. the pulleys' restoring stiffness kappa(A, T) at those tensions and its derivatives
   (:func:`stiffness_reference`).

The pulley's misalignment delta = atan2(N, D) and its partials depend on four scalars only;
:func:`compare_misalignment` compares them at any arrays of (sigma, kappa, a, b).

Also returned: the direct derivatives of the closed forms (``cf_dsigma``, ...), a second
reference for Eqs. (23) and (27). Any n from 1 to 5 cables.

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

import functools
import time

import numpy as np
import sympy as sp

from .. import kinematics as K
from .. import pulley_torque as PT
from .. import statics as S
from ..robot import Robot
from . import model as M
from . import torque as TQ
from .points import robot_arrays

__all__ = ["reference", "compare_with_numeric", "relative_error", "MAX_CABLES", "stiffness_reference",
           "compare_stiffness", "misalignment_reference", "compare_misalignment", "PARTIALS",
           "torque_statements", "STIFFNESS_TOL", "MISALIGNMENT_TOL"]

#: Largest number of cables :func:`reference` supports.
MAX_CABLES = 5
#: Largest relative error of pulley_torque.stiffness, stiffness_gradient against the derivation
#: (:func:`torque_statements`).
STIFFNESS_TOL = 1e-10
#: Largest relative error of pulley_torque.misalignment, misalignment_partials against the
#: derivation (:func:`torque_statements`).
MISALIGNMENT_TOL = 1e-12


def _vectorized(exprs: sp.Matrix, args):
    """Lambdify a matrix so that it broadcasts: f(*arrays) -> array (batch + shape)."""
    exprs = sp.Matrix(exprs)
    shape = exprs.shape
    flat = list(exprs)
    f = sp.lambdify(args, flat, modules="numpy", cse=True)

    def call(*vals):
        out = f(*vals)
        batch = np.broadcast_shapes(*[np.shape(v) for v in vals])
        arr = np.stack([np.broadcast_to(np.asarray(o, dtype=float), batch) for o in out], axis=-1)
        return arr.reshape(batch + shape)

    return call


@functools.lru_cache(maxsize=None)
def _cable_functions():
    """Lambdified per-cable expressions of cable_model(1)."""
    c = M.cable_model(1)
    pm = M.pose_model()
    Fq, Fp = c.partials
    q = c.joints
    p_args = list(M.POSE) + list(c.parameters)
    pq_args = p_args + list(q)
    cfl = c.cf_local
    X = sp.Matrix(c.local)
    fns = {
        # closed forms, values
        "closed": _vectorized(sp.Matrix([c.cf["sigma"], c.cf["psi"], c.cf["l"], c.cf["rho_norm"]]), p_args),
        "e": _vectorized(c.e, p_args),
        "e_p": _vectorized(c.e.jacobian(M.POSE), p_args),
        "cf_q_local": _vectorized(sp.Matrix([cfl["sigma"], cfl["psi"], cfl["l"]]).jacobian(X),
                                  list(X) + [c.r]),
        # implicit route
        "Fq": _vectorized(Fq, pq_args),
        "Fp": _vectorized(Fp, pq_args),
        "t_q": _vectorized(c.t.jacobian(q), pq_args),
        "t_p": _vectorized(c.t.jacobian(M.POSE), pq_args),
        "JT": _vectorized(c.JT, pq_args),
        "JT_p": _vectorized(c.JT.jacobian(M.POSE), pq_args),
        "JT_q": _vectorized(c.JT.jacobian(q), pq_args),
        "vectors": _vectorized(sp.Matrix.hstack(c.u, c.w, c.nvec, c.t, c.rho, c.a, c.a_rel), pq_args),
        "constraints": _vectorized(c.constraints, pq_args),
        "R": _vectorized(pm.R, list(M.POSE)),
        "H": _vectorized(pm.H, list(M.POSE)),
    }
    return fns


@functools.lru_cache(maxsize=None)
def _platform_functions():
    plat = M.platform_model()
    args = list(M.POSE) + list(plat.parameters)
    f = M.pose_model().R.T * (-plat.gvec)  # what an accelerometer at rest reads, platform frame
    return {
        "W": _vectorized(plat.W, args),
        "W_p": _vectorized(plat.W.jacobian(M.POSE), args),
        "g_rel": _vectorized(plat.g_rel, args),
        "f": _vectorized(f, args),
        "f_p": _vectorized(f.jacobian(M.POSE), args),
    }


@functools.lru_cache(maxsize=None)
def statics_functions(n: int, split: tuple):
    """Lambdified partials of Eqs. (12)-(13) with the tensions T as unknowns.

    g(T, J, W) = J_a^T T - W_a = 0 (Eq. 12) defines T; F3 = J_u^T T - W_u (Eq. 13). By the
    implicit-function theorem dT = -(dg/dT)^{-1} dg/d(J, W), and
    dF3/d(J, W) = dF3/d(J, W)|_T + dF3/dT dT/d(J, W). Sympy gives the four partials.
    """
    if not 1 <= n <= MAX_CABLES:
        raise ValueError(f"the symbolic reference supports 1 <= n <= {MAX_CABLES} cables, got {n}")
    Js = sp.Matrix(n, 6, lambda i, j: sp.Symbol(f"J{i}{j}"))
    Ws = sp.Matrix(6, 1, lambda i, j: sp.Symbol(f"W{i}"))
    Ts = sp.Matrix(n, 1, lambda i, j: sp.Symbol(f"T{i}"))
    uc = M.complement(split)
    rows = list(range(n))
    g = Js.extract(rows, list(split)).T * Ts - Ws.extract(list(split), [0])
    F3 = Js.extract(rows, list(uc)).T * Ts - Ws.extract(list(uc), [0])
    JW = list(Js) + list(Ws)
    args = JW + list(Ts)
    return {
        "g_T": _vectorized(g.jacobian(Ts), args),
        "g_JW": _vectorized(g.jacobian(JW), args),
        "F3": _vectorized(F3, args),
        "F3_T": _vectorized(F3.jacobian(Ts), args),
        "F3_JW": _vectorized(F3.jacobian(JW), args),
    }


@functools.lru_cache(maxsize=None)
def _torque_functions():
    """Lambdified kappa(A, T) and its derivatives (:func:`cdprlib.symbolic.torque.stiffness_model`), and
    delta = atan2(N, D), its partials and the balance g (:func:`cdprlib.symbolic.torque.balance_model`)."""
    sm = TQ.stiffness_model()
    bm = TQ.balance_model()
    bargs = [bm.variables[k] for k in PARTIALS]
    return {
        "stiffness": _vectorized(sp.Matrix([sm.kappa, sm.dkappa_dT]).col_join(sm.dkappa_dA.T), list(sm.args)),
        "misalignment": _vectorized(sp.Matrix([bm.root] + [bm.partials[k] for k in PARTIALS]), bargs),
        "balance": _vectorized(sp.Matrix([bm.g]), bargs + [TQ.DELTA]),
    }


#: The variables of the partial derivatives of delta, as :func:`cdprlib.pulley_torque.misalignment_partials` names them.
PARTIALS = ("sigma", "kappa", "a", "b")


def _cable_params(robot, i: int) -> list[float]:
    return (list(robot.d[i]) + [robot.radius[i]] + list(np.asarray(robot.frames[i]).reshape(9))
            + list(robot.attachment[i]))


def reference(robot, poses, split=None) -> dict:
    """Derived quantities at ``poses`` (..., 6) of ``robot``, from the lambdified model.

    Parameters
    ----------
    robot : cdprlib.robot.Robot
        Or any object with its attributes.
    poses : array (..., 6)
    split : tuple of int, optional
        The n wrench coordinates forming J_a; None skips T, F3, dF3/dp.

    Returns
    -------
    dict of arrays
        Named as in ``cdprlib.kinematics`` / ``cdprlib.statics``: sigma, psi, l, rho_norm
        (..., n); u, w, n, t, rho, a, a_rel (..., n, 3); R, H (..., 3, 3); g_rel (..., 3);
        dsigma_dp, dpsi_dp, dl_dp (..., n, 6) (implicit route); cf_dsigma_dp, cf_dpsi_dp,
        cf_dl_dp (closed-form route); dt_dp (..., n, 3, 6); J (..., n, 6); dJT_dp
        (..., n, 6, 6); W (..., 6); dW_dp (..., 6, 6); constraint_residual (..., n, 3);
        specific_force (..., 3) and dspecific_force_dp (..., 3, 6): what an accelerometer at
        rest reads, R^T (-g) in the platform frame, and its derivative; and with a split:
        T (..., n), dT_dp (..., n, 6), F3 (..., 6 - n), dF3_dp (..., 6 - n, 6), and the
        pulleys' restoring stiffness at these tensions (:func:`stiffness_reference`): kappa,
        dkappa_dT (..., n), dkappa_dA (..., n, 3).
    """
    poses = np.asarray(poses, dtype=float)
    batch = poses.shape[:-1]
    pv = [poses[..., k] for k in range(6)]
    cf = _cable_functions()
    n = len(robot.radius)
    per = {k: [] for k in ("sigma", "psi", "l", "rho_norm", "u", "w", "n", "t", "rho", "a", "a_rel",
                           "dsigma_dp", "dpsi_dp", "dl_dp", "cf_dsigma_dp", "cf_dpsi_dp", "cf_dl_dp",
                           "dt_dp", "J", "dJT_dp", "constraint_residual")}
    for i in range(n):
        par = _cable_params(robot, i)
        closed = cf["closed"](*pv, *par)  # (..., 4, 1)
        sigma, psi, l, rn = (closed[..., k, 0] for k in range(4))
        qv = [sigma, psi, l]
        args = pv + par + qv
        Fq, Fp = cf["Fq"](*args), cf["Fp"](*args)
        dq = -np.linalg.solve(Fq, Fp)  # (..., 3, 6)
        dt = cf["t_p"](*args) + cf["t_q"](*args) @ dq
        dJT = cf["JT_p"](*args) + cf["JT_q"](*args) @ dq
        vec = cf["vectors"](*args)  # (..., 3, 7)
        # closed-form route: d(.)/d[X, Y, h] . Q . de/dp
        Q = np.asarray(robot.frames[i], dtype=float)
        local = np.einsum("kj,...j->...k", Q, cf["e"](*pv, *par)[..., 0])
        dloc = cf["cf_q_local"](local[..., 0], local[..., 1], local[..., 2], robot.radius[i])
        cf_dq = dloc @ (Q @ cf["e_p"](*pv, *par))
        for k, v in zip(("sigma", "psi", "l", "rho_norm"), (sigma, psi, l, rn)):
            per[k].append(np.broadcast_to(v, batch))
        for col, k in enumerate(("u", "w", "n", "t", "rho", "a", "a_rel")):
            per[k].append(vec[..., :, col])
        per["dsigma_dp"].append(dq[..., 0, :])
        per["dpsi_dp"].append(dq[..., 1, :])
        per["dl_dp"].append(dq[..., 2, :])
        per["cf_dsigma_dp"].append(cf_dq[..., 0, :])
        per["cf_dpsi_dp"].append(cf_dq[..., 1, :])
        per["cf_dl_dp"].append(cf_dq[..., 2, :])
        per["dt_dp"].append(dt)
        per["J"].append(cf["JT"](*args)[..., 0])
        per["dJT_dp"].append(dJT)
        per["constraint_residual"].append(cf["constraints"](*args)[..., 0])
    out = {k: np.stack(v, axis=len(batch)) for k, v in per.items()}
    pf = _platform_functions()
    pp = [robot.mass] + list(robot.gravity_vector) + list(robot.center_of_mass)
    out["W"] = pf["W"](*pv, *pp)[..., 0]
    out["dW_dp"] = pf["W_p"](*pv, *pp)
    out["g_rel"] = pf["g_rel"](*pv, *pp)[..., 0]
    out["specific_force"] = pf["f"](*pv, *pp)[..., 0]
    out["dspecific_force_dp"] = pf["f_p"](*pv, *pp)
    out["R"] = cf["R"](*pv)
    out["H"] = cf["H"](*pv)
    if split is not None:
        split = tuple(int(c) for c in split)
        sf = statics_functions(n, split)
        JW = [out["J"][..., i, j] for i in range(n) for j in range(6)] + [out["W"][..., k] for k in range(6)]
        zeros = [np.zeros(batch)] * n
        g_T = sf["g_T"](*JW, *zeros)  # J_a^T, independent of T
        T = np.linalg.solve(g_T, out["W"][..., list(split), None])[..., 0]  # g(T) = 0, Eq. (12)
        args = JW + [T[..., i] for i in range(n)]
        dT = -np.linalg.solve(g_T, sf["g_JW"](*args))  # dT/d(J, W)
        dF3_dJW = sf["F3_JW"](*args) + sf["F3_T"](*args) @ dT
        dJW_dp = np.concatenate([out["dJT_dp"].reshape(batch + (6 * n, 6)), out["dW_dp"]], axis=-2)
        out["T"] = T
        out["dT_dp"] = dT @ dJW_dp  # Eq. (12) differentiated: J_a^T dT = -d(J_a^T) T + dW_a
        out["F3"] = sf["F3"](*args)[..., 0]
        out["dF3_dp"] = dF3_dJW @ dJW_dp  # row 6 i + j of dJW_dp: dJ_ij/dp; then dW/dp
        out.update(stiffness_reference(robot, out["a"], T))
    return out


def stiffness_reference(robot, a, T) -> dict:
    """kappa, dkappa_dT (..., n) and dkappa_dA (..., n, 3) of the derivation
    (:func:`cdprlib.symbolic.torque.stiffness_model`, lambdified) at the attachment points ``a``
    (..., n, 3, base frame) and the tensions ``T`` (..., n) of ``robot``'s cables."""
    a, T = np.asarray(a, dtype=float), np.asarray(T, dtype=float)
    f = _torque_functions()["stiffness"]
    vals = np.stack([f(*[a[..., i, k] for k in range(3)], *_cable_params(robot, i)[:13], T[..., i])[..., 0]
                     for i in range(len(robot.radius))], axis=-2)  # (..., n, 5)
    return {"kappa": vals[..., 0], "dkappa_dT": vals[..., 1], "dkappa_dA": vals[..., 2:]}


def misalignment_reference(sigma, kappa, a, b) -> dict:
    """delta = atan2(N, D) (``"delta"``) and its partials (the names of :data:`PARTIALS`) of the
    derivation (:func:`cdprlib.symbolic.torque.balance_model`, lambdified), broadcast."""
    vals = _torque_functions()["misalignment"](sigma, kappa, a, b)[..., 0]
    return {"delta": vals[..., 0], **{k: vals[..., 1 + j] for j, k in enumerate(PARTIALS)}}


def relative_error(numeric, ref, batch_ndim: int, floor: float = 0.0) -> np.ndarray:
    """Per pose: ``max |numeric - ref| / max(max |ref|, floor)`` over the trailing axes.

    Norm-wise, so that entries that vanish in the reference do not blow up the measure;
    a reference that is zero everywhere at a pose is compared absolutely. ``floor`` is
    used for angles (1 rad), which may all be ~0 at a pose.
    """
    numeric, ref = np.asarray(numeric, float), np.asarray(ref, float)
    axes = tuple(range(batch_ndim, ref.ndim))
    diff = np.abs(numeric - ref).max(axis=axes) if axes else np.abs(numeric - ref)
    scale = np.abs(ref).max(axis=axes) if axes else np.abs(ref)
    scale = np.maximum(scale, floor)
    return diff / np.where(scale > 0, scale, 1.0)


def compare_with_numeric(robot, poses, split=None) -> dict[str, np.ndarray]:
    """Relative errors (per pose) of the numeric library against :func:`reference`.

    Calls ``cdprlib.kinematics``, ``cdprlib.statics`` and ``cdprlib.pulley_torque`` (its stiffness
    at the derived tensions, :func:`compare_stiffness`). ``split`` defaults to the library's
    ``default_split(robot)``. Returns ``{quantity name: array (...)}``; the names are the
    library's function or attribute names. sigma is compared modulo 2 pi; the angles
    sigma, psi relative to ``max(|angle|, 1 rad)``.
    """
    poses = np.asarray(poses, dtype=float)
    bnd = poses.ndim - 1
    if split is None:
        split = S.default_split(robot)
    split = tuple(int(c) for c in split)
    ref = reference(robot, poses, split)
    kin = K.inverse_kinematics(robot, poses)
    errs = {}
    # sigma comes from atan2 on both sides; next to the cut at +-pi the two can land on
    # opposite sides (rounding of j.(a - d) ~ 0), so it is compared modulo 2 pi.
    dsig = np.angle(np.exp(1j * (kin.sigma - ref["sigma"])))
    errs["sigma"] = relative_error(ref["sigma"] + dsig, ref["sigma"], bnd, floor=1.0)
    errs["psi"] = relative_error(kin.psi, ref["psi"], bnd, floor=1.0)
    for name in ("l", "rho_norm", "u", "w", "n", "t", "rho", "a", "a_rel", "R", "H", "g_rel"):
        errs[name] = relative_error(getattr(kin, name), ref[name], bnd)
    errs["dsigma_dp"] = relative_error(K.dsigma_dp(kin), ref["dsigma_dp"], bnd)
    errs["dl_dp"] = relative_error(K.dl_dp(kin), ref["dl_dp"], bnd)
    errs["dpsi_dp"] = relative_error(K.dpsi_dp(kin), ref["dpsi_dp"], bnd)
    errs["dt_dp"] = relative_error(K.dt_dp(kin), ref["dt_dp"], bnd)
    errs["geometric_jacobian"] = relative_error(S.geometric_jacobian(kin), ref["J"], bnd)
    errs["external_wrench"] = relative_error(S.external_wrench(robot, kin), ref["W"], bnd)
    errs["tensions"] = relative_error(S.tensions(robot, kin, split=split), ref["T"], bnd)
    errs["static_residual"] = relative_error(S.static_residual(robot, kin, split=split), ref["F3"], bnd)
    errs["dJT_dp"] = relative_error(S.dJT_dp(kin), ref["dJT_dp"], bnd)
    errs["dW_dp"] = relative_error(S.dW_dp(robot, kin), ref["dW_dp"], bnd)
    errs["dF3_dp"] = relative_error(S.dF3_dp(robot, kin, split=split), ref["dF3_dp"], bnd)
    errs.update(compare_stiffness(robot, kin, ref["T"], ref))
    return errs


def compare_stiffness(robot, kin, T, ref=None) -> dict[str, np.ndarray]:
    """Relative errors (per pose) of :func:`cdprlib.pulley_torque.stiffness` and
    :func:`~cdprlib.pulley_torque.stiffness_gradient` against the derivation, at the tensions ``T``
    (..., n): ``{"stiffness", "stiffness_gradient"}`` (the latter the larger of the errors of
    dkappa/dT and dkappa/dA).

    kin : the numeric :class:`cdprlib.kinematics.Kinematics` at the poses; ``ref`` the derived
    kappa, dkappa_dT, dkappa_dA (default :func:`stiffness_reference` at ``kin.a``).
    """
    bnd = len(kin.batch_shape)
    if ref is None:
        ref = stiffness_reference(robot, kin.a, T)
    dT, dA = PT.stiffness_gradient(robot, kin, T)
    return {"stiffness": relative_error(PT.stiffness(robot, kin, T), ref["kappa"], bnd),
            "stiffness_gradient": np.maximum(relative_error(dT, ref["dkappa_dT"], bnd),
                                             relative_error(dA, ref["dkappa_dA"], bnd))}


def compare_misalignment(sigma, kappa, a, b) -> dict[str, np.ndarray]:
    """Relative errors (per point, the broadcast shape of the arguments) of
    :func:`cdprlib.pulley_torque.misalignment` and :func:`~cdprlib.pulley_torque.misalignment_partials`
    against the derivation.

    ``"misalignment"``: abs(delta - delta_ref) (modulo 2 pi) / max(abs(delta_ref), 1 rad);
    ``"misalignment_partials"``: the largest difference of the four partials over the largest of
    them; ``"balance"``: abs(g(delta)) of the derived balance at the numeric delta over
    abs(kappa) + sqrt(a^2 + b^2).
    """
    args = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in (sigma, kappa, a, b)])
    ref = misalignment_reference(*args)
    delta = PT.misalignment(*args)
    part = PT.misalignment_partials(*args)
    num = np.stack([part[k] for k in PARTIALS], axis=-1)
    den = np.stack([ref[k] for k in PARTIALS], axis=-1)
    g = _torque_functions()["balance"](*args, delta)[..., 0, 0]
    wrapped = ref["delta"] + np.angle(np.exp(1j * (delta - ref["delta"])))
    return {"misalignment": relative_error(wrapped, ref["delta"], delta.ndim, floor=1.0),
            "misalignment_partials": relative_error(num, den, delta.ndim),
            "balance": np.abs(g) / (np.abs(args[1]) + np.hypot(args[2], args[3]))}


def torque_statements(points, seed: int, stiffness_tol: float = STIFFNESS_TOL,
                      misalignment_tol: float = MISALIGNMENT_TOL) -> list:
    """cdprlib.pulley_torque against the lambdified derivation, as two
    :class:`cdprlib.symbolic.torque.Statement`: the stiffness at the robots and poses of ``points``
    (:class:`cdprlib.symbolic.points.ExactPoint`, in floating point; random tensions) to the relative
    tolerance ``stiffness_tol``, and delta and its partials at random (sigma, kappa, a, b) to
    ``misalignment_tol`` (:func:`compare_stiffness`, :func:`compare_misalignment`)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    worst = {"stiffness": 0.0, "stiffness_gradient": 0.0}
    for pt in points:
        robot = Robot(name=f"exact-point-{pt.n}", **robot_arrays(pt))
        kin = K.inverse_kinematics(robot, np.array(pt.floats["pose"]))
        for k, v in compare_stiffness(robot, kin, rng.uniform(1.0, 200.0, pt.n)).items():
            worst[k] = max(worst[k], float(np.max(v)))
    ok = all(v < stiffness_tol for v in worst.values())
    out = [TQ.Statement("kappa (numeric)", "floating point", ok,
                        f"pulley_torque.stiffness, stiffness_gradient against the lambdified kappa(A): max relative "
                        f"error {worst['stiffness']:.1e}, {worst['stiffness_gradient']:.1e} at {len(points)} "
                        f"robots/poses (tolerance {stiffness_tol:g})",
                        time.perf_counter() - t0)]
    t0 = time.perf_counter()
    m = 20000
    errs = compare_misalignment(rng.uniform(-np.pi, np.pi, m), rng.uniform(0.01, 5.0, m),
                                        rng.uniform(-1.0, 1.0, m), rng.uniform(-1.0, 1.0, m))
    worst = {k: float(np.max(v)) for k, v in errs.items()}
    ok = all(v < misalignment_tol for v in worst.values())
    out.append(TQ.Statement("delta (numeric)", "floating point", ok,
                            f"pulley_torque.misalignment, misalignment_partials against the lambdified atan2(N, D) and "
                            f"its sympy derivatives at {m} random (sigma, kappa, a, b), kappa down to 0.01 and "
                            f"|a|, |b| up to 1: max relative error {worst['misalignment']:.1e}, "
                            f"{worst['misalignment_partials']:.1e}; balance residual {worst['balance']:.1e} "
                            f"(tolerance {misalignment_tol:g})",
                            time.perf_counter() - t0))
    return out

r"""Write the derived forms of Eqs. (23)-(28) and of the pulley's torque balance as LaTeX (MyST Markdown) for the book.

:func:`write_latex` writes one file per equation, ``eq23.md`` ... ``eq28.md``, one for the
torque balance of :mod:`cdprlib.symbolic.torque`, ``torque.md``, and an ``index.md`` that
lists them. Each file states what the equation gives, a short
derivation in the project's words (the implicit differentiation that
:mod:`cdprlib.symbolic.model` carries out), the resulting closed form, and, when results
of :func:`cdprlib.symbolic.check.run_check` are passed, how it was verified. Matrices that
sympy derives in explicit form (H from R, the gravity block of dW/dp) are printed with
:func:`sympy.latex` from the model, so the text cannot drift from the code.

Notation: ã is the skew matrix of a'_i = R Pa'_i, t̃ that of t_i, k = e_z; all vectors in
base-frame components; rows are derivatives with respect to p = [x, y, z, phi, theta, chi].

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from ..io.files import atomic_write_text
from . import model as M
from . import torque as TQ

__all__ = ["write_latex", "equation_texts", "torque_text"]

_AT = r"\tilde a'_i"


def _derived_H_latex() -> str:
    H, _ = M.derive_angular_velocity_map()
    return sp.latex(H, mat_delim="[")


def _gravity_block_latex() -> str:
    g = sp.Matrix(sp.symbols("p'_{Gx} p'_{Gy} p'_{Gz}", real=True))
    blk = M.skew(M.E_Z) * M.skew(g) * M.pose_model().H
    return sp.latex(blk.applyfunc(sp.expand), mat_delim="[")


def equation_texts() -> dict[str, tuple[str, str]]:
    """{label: (title, Markdown body)} for Eqs. (23)-(28)."""
    return {"(23)": _eq23(), "(24)": _eq24(), "(25)": _eq25(), "(26)": _eq26(), "(27)": _eq27(), "(28)": _eq28()}


def _eq23() -> tuple[str, str]:
    """Title and Markdown body of Eq. (23)."""
    return (
        "Swivel angle and cable length rates, Eq. (23)",
        rf"""
Both quantities depend on the pose only through the attachment point, whose
differential is $\mathrm{{d}}a_i = \mathrm{{d}}p_P + \omega \times a'_i
= [\,I_3,\; -{_AT} H\,]\,\mathrm{{d}}p$ (Eq. 24 gives $\omega = H\,\mathrm{{d}}\epsilon$).

*Swivel angle.* Differentiate the pulley-plane condition $w_i \cdot (a_i - d_i) = 0$
(Eq. 3). Since $\partial w_i/\partial\sigma_i = -u_i$,
$-u_i^T(a_i - d_i)\,\mathrm{{d}}\sigma_i + w_i^T \mathrm{{d}}a_i = 0$, hence

$$
\frac{{\partial \sigma_i}}{{\partial p}} =
\frac{{\left[\, w_i^T,\; -w_i^T {_AT} H \,\right]}}{{u_i^T (a_i - d_i)}} .
$$

*Cable length.* From $\|\rho_i\|^2 = \rho_i^T\rho_i$ (Eq. 8),
$\mathrm{{d}}\|\rho_i\| = t_i^T \mathrm{{d}}\rho_i$. In
$\mathrm{{d}}\rho_i = \mathrm{{d}}a_i - r_i(\mathrm{{d}}u_i + \mathrm{{d}}n_i)$ (Eq. 5) the
term $t_i^T\mathrm{{d}}u_i$ vanishes ($\mathrm{{d}}u_i \parallel w_i$) and
$t_i^T\mathrm{{d}}n_i = -\mathrm{{d}}\psi_i$, so
$\mathrm{{d}}\|\rho_i\| = t_i^T\mathrm{{d}}a_i + r_i\,\mathrm{{d}}\psi_i$. With Eq. (6),
$\mathrm{{d}}l_i = \mathrm{{d}}\|\rho_i\| - r_i\,\mathrm{{d}}\psi_i$: the wrapped arc
exactly compensates, and

$$
\frac{{\partial l_i}}{{\partial p}} = \left[\, t_i^T,\; -t_i^T {_AT} H \,\right] .
$$
""",
    )


def _eq24() -> tuple[str, str]:
    """Title and Markdown body of Eq. (24)."""
    return (
        "Angular velocity map, Eq. (24)",
        rf"""
For $R = R_x(\phi)R_y(\theta)R_z(\chi)$ the angular velocity in the base frame follows
from $\tilde\omega = \dot R R^T$. Sympy forms $\dot R R^T$, checks that it is skew
(this uses $R R^T = I$) and reads $\omega = H\,\dot\epsilon$ off its entries:

$$
H = {_derived_H_latex()} .
$$

Its columns are the three rotation axes seen in the base frame: $e_x$, $R_x e_y$ and
$R_x R_y e_z$. $H$ is singular at $\cos\theta = 0$.
""",
    )


def _eq25() -> tuple[str, str]:
    """Title and Markdown body of Eq. (25)."""
    return (
        "Jacobian-row and gravity-wrench rates, Eq. (25)",
        rf"""
The transposed row of the geometric Jacobian is $J_i^T = [\,t_i;\; a'_i \times t_i\,]$
(force, then moment about $P$). The product rule with
$\mathrm{{d}}(a'_i \times t_i) = a'_i \times \mathrm{{d}}t_i - t_i \times \mathrm{{d}}a'_i$
gives

$$
\frac{{\partial J_i^T}}{{\partial p}} =
\begin{{bmatrix}} \partial t_i/\partial p \\
{_AT}\,\partial t_i/\partial p - \tilde t_i\,\partial a'_i/\partial p \end{{bmatrix}}
\quad (6 \times 6).
$$

Gravity gives $W = m\,[\,g;\; p'_G \times g\,]$ with $p'_G = R\,{{}}^P p'_G$ and $g$ the
gravity vector of the robot file (base frame); the paper's case is $g = -g\,k$, for which
$W = -m g\,[\,k;\; p'_G \times k\,]$. Only the moment depends on the pose, through
$\mathrm{{d}}p'_G = -\tilde p'_G H\,\mathrm{{d}}\epsilon$, and
$\mathrm{{d}}(p'_G\times g) = -\tilde g\,\mathrm{{d}}p'_G$:

$$
\frac{{\partial W}}{{\partial p}} = m
\begin{{bmatrix}} 0_{{3\times3}} & 0_{{3\times3}} \\ 0_{{3\times3}} & \tilde g\,\tilde p'_G H
\end{{bmatrix}}
\;\overset{{g = -g k}}{{=}}\; -m g
\begin{{bmatrix}} 0_{{3\times3}} & 0_{{3\times3}} \\ 0_{{3\times3}} & \tilde k\,\tilde p'_G H
\end{{bmatrix}},
\qquad
\tilde k\,\tilde p'_G H = {_gravity_block_latex()} .
$$

The check below uses a general gravity vector (up to about 15° from $-z$) at every
random point, so it covers a base frame that is not levelled as well as the paper's.

(The text extraction of the paper shows this block as $\tilde k \tilde r' H$ under a
$0_{{3\times1}}$; the blocks above are the ones that check.)
""",
    )


def _eq26() -> tuple[str, str]:
    """Title and Markdown body of Eq. (26)."""
    return (
        "Cable-direction and attachment-vector rates, Eq. (26)",
        rf"""
$t_i = \sin\psi_i\,u_i - \cos\psi_i\,k_i$ depends on the pose through $\sigma_i$ and
$\psi_i$ only. With $\partial u_i/\partial\sigma_i = w_i$ and
$\partial t_i/\partial\psi_i = \cos\psi_i\,u_i + \sin\psi_i\,k_i = n_i$:

$$
\frac{{\partial t_i}}{{\partial p}} = w_i \sin\psi_i \,\frac{{\partial\sigma_i}}{{\partial p}}
+ n_i\,\frac{{\partial\psi_i}}{{\partial p}} \quad (3\times 6),
\qquad
\frac{{\partial a'_i}}{{\partial p}} = \left[\, 0_{{3\times3}},\; -{_AT} H \,\right] .
$$

The second form is $\mathrm{{d}}a'_i = \omega\times a'_i = -{_AT}\,\omega$.
""",
    )


def _eq27() -> tuple[str, str]:
    """Title and Markdown body of Eq. (27)."""
    return (
        "Wrap angle rate, Eq. (27)",
        rf"""
Differentiate the tangency condition $n_i \cdot \rho_i = 0$ (Eq. 7). With
$\partial n_i/\partial\psi_i = -t_i$, $\partial n_i/\partial\sigma_i = \cos\psi_i\,w_i$,
$\rho_i = \|\rho_i\| t_i$ (Eq. 5) and $w_i\cdot\rho_i = 0$ (Eq. 3, and $w_i \perp u_i, n_i$),
the $\sigma$ terms cancel and $n_i\cdot\mathrm{{d}}n_i = 0$, leaving
$-\|\rho_i\|\,\mathrm{{d}}\psi_i + n_i^T\mathrm{{d}}a_i = 0$:

$$
\frac{{\partial \psi_i}}{{\partial p}} =
\frac{{\left[\, n_i^T,\; -n_i^T {_AT} H \,\right]}}{{\|\rho_i\|}} .
$$
""",
    )


def _eq28() -> tuple[str, str]:
    """Title and Markdown body of Eq. (28)."""
    return (
        "Static-constraint rate, Eq. (28)",
        r"""
With the split of the wrench coordinates into $n$ "a" coordinates ($J_a$, invertible) and
$6-n$ "u" coordinates, $T = J_a^{-T} W_a$ (Eq. 12) and
$F_3 = J_u^T J_a^{-T} W_a - W_u$ (Eq. 13). Using
$\mathrm{d}(J_a^{-T}) = -J_a^{-T}\,\mathrm{d}J_a^T\,J_a^{-T}$:

$$
\frac{\partial F_3}{\partial p} =
\left(\frac{\partial J_u^T}{\partial p} - J_u^T J_a^{-T}\frac{\partial J_a^T}{\partial p}\right)
J_a^{-T} W_a + J_u^T J_a^{-T}\frac{\partial W_a}{\partial p} - \frac{\partial W_u}{\partial p},
$$

where a product $(\partial J^T/\partial p)\,T$ means $\sum_i T_i\,\partial J_i^T/\partial p$
(a $6\times 6$ matrix whose rows are then split into "a" and "u"). Equivalently, with
$K = \sum_i T_i\,\partial J_i^T/\partial p - \partial W/\partial p$ (the derivative of
Eq. 9 at fixed tensions), $\partial F_3/\partial p = K_u - J_u^T J_a^{-T} K_a$.
""",
    )


def _torque_latex(expr) -> str:
    """A derived expression of :mod:`cdprlib.symbolic.torque` in the book's notation."""
    c = M.cable_model(1)
    names = {c.r: "r", c.psi: r"\psi", c.sigma: r"\sigma", TQ.RHO_NORM: r"\|\rho\|", TQ.TENSION: "T",
             TQ.DELTA: r"\delta"}
    return sp.latex(expr, symbol_names=names)


def torque_text() -> tuple[str, str]:
    """Title and Markdown body of the pulley's torque balance (:mod:`cdprlib.symbolic.torque`).

    -dM/d delta at delta = 0 and M(delta) norm(A - B') / sin(delta) are printed from sympy's
    derivation (on the cable's solution, where s = r (1 + cos psi) + ||rho|| sin psi)."""
    mm = TQ.moment_model()
    slope = sp.factor(TQ.derived_stiffness())
    lever = sp.factor(M.trig_normal_form(mm.lever / sp.sin(TQ.DELTA), mm.angles))
    return (
        "The pulley's torque balance (cdprlib.pulley_torque)",
        rf"""
A torque about the swivel axis $k_i$ (a bracket's weight off the axis) turns the pulley by
$\delta_i$ out of the cable's plane: $u'_i = \cos\delta_i\,u_i + \sin\delta_i\,w_i$, and
the tangent point turns with it, $B'_i = D_i + r_i(1 + \cos\psi_i)\,u'_i + r_i\sin\psi_i\,k_i$.
On the cable's solution $A_i = D_i + r_i(u_i + n_i) + \|\rho_i\|\,t_i$, so
$s_i = u_i^T(A_i - D_i) = r_i(1 + \cos\psi_i) + \|\rho_i\|\sin\psi_i$. The cable pulls at
$B'_i$ with $T_i (A_i - B'_i)/\|A_i - B'_i\|$; its moment about the axis through $D_i$ is
$M(\delta) = k_i\cdot\big((B'_i - D_i)\times T_i (A_i - B'_i)/\|A_i - B'_i\|\big)$, and sympy
gives (index $i$ dropped)

$$
\|A - B'\|^2 = \|\rho\|^2 + 2 r (1 + \cos\psi)\, s\,(1 - \cos\delta), \qquad
M(\delta)\,\|A - B'(\delta)\| = {_torque_latex(lever)}\,\sin\delta ,
$$

that is $M(\delta) = -T r (1 + \cos\psi)\, s \sin\delta / \|A - B'(\delta)\|$ exactly, and

$$
\kappa = -\left.\frac{{\mathrm{{d}}M}}{{\mathrm{{d}}\delta}}\right|_{{\delta = 0}}
= {_torque_latex(slope)}
= \frac{{T r (1 + \cos\psi)\, s}}{{\|\rho\|}} .
$$

With the closed forms of $s$, $\psi$ and $\|\rho\|$ in $A$, $\kappa(A, T)$ is explicit, and sympy
differentiates it (the total derivative of $\kappa(q, p)$ through the implicit joint rates
agrees with it exactly). `pulley_torque.stiffness_gradient` computes
$\partial\kappa/\partial A = \frac{{T r}}{{\|\rho\|}}\big[-\frac{{s\sin\psi}}{{\|\rho\|}}\,n^T
+ (1 + \cos\psi)\,u^T - \frac{{(1 + \cos\psi)\,s}}{{\|\rho\|^2}}(A - C)^T\big]$, with
$C = D + r u$, and matches sympy's derivative to rounding.

*The balance.* With the bracket's torque $a\cos\varphi + b\sin\varphi$ at $\varphi = \sigma + \delta$,
$g(\delta) = -\kappa\sin\delta + a\cos(\sigma + \delta) + b\sin(\sigma + \delta) = N\cos\delta - D\sin\delta$
with $N = a\cos\sigma + b\sin\sigma$, $D = \kappa + a\sin\sigma - b\cos\sigma$ (not the entry
point $D_i$). Its root

$$
\delta = \operatorname{{atan2}}(N, D), \qquad g'(\delta) = -\sqrt{{N^2 + D^2}} < 0,
\qquad \frac{{\partial\delta}}{{\partial x}} = \frac{{D\,\partial_x N - N\,\partial_x D}}{{N^2 + D^2}}
\quad (x = \sigma, \kappa, a, b),
$$

is the stable one for any $\kappa$, $a$, $b$ ($D > 0$, $|\delta| < \pi/2$ when
$\kappa > \sqrt{{a^2 + b^2}}$), with $\partial_\sigma N = \kappa - D$, $\partial_\sigma D = N$,
$\partial_a N = \cos\sigma$, $\partial_a D = \sin\sigma$, $\partial_b N = \sin\sigma$,
$\partial_b D = -\cos\sigma$, $\partial_\kappa D = 1$.
""",
    )


def _status_md(result) -> str:
    status = "verified" if result.verified else "**FAILED**"
    lines = "\n".join(f"- {d}" for d in result.detail.splitlines())
    return f"\n## Check\n\n{status}: {result.method}.\n\n{lines}\n"


def write_latex(directory, results=None) -> list[Path]:
    """Write ``eq23.md`` ... ``eq28.md``, ``torque.md`` (:func:`torque_text`) and ``index.md`` into ``directory``.

    Parameters
    ----------
    directory : str or Path
        Created if missing; existing files of the same names are overwritten, each atomically
        (:func:`cdprlib.io.files.atomic_write_text`).
    results : list of CheckResult, optional
        If given (from :func:`cdprlib.symbolic.check.run_check`), each file ends with how
        its equation (or the torque model) was verified.

    Returns
    -------
    The paths written, index last.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    by_label = {r.label: r for r in (results or [])}
    written = []
    index = [
        "# Derived forms of Eqs. (23)-(28) and of the pulley's torque balance",
        "",
        "Written by `cdpr derive --latex` from `cdprlib.symbolic`; checked by "
        "`cdpr derive --check`. Reference: Idà, Merlet, Carricato, CableCon 2019.",
        "",
        "| equation | gives | file | check |",
        "|---|---|---|---|",
    ]
    items = [(label, f"Eq. {label}", f"eq{label.strip('()')}.md", title, title.split(", Eq.")[0], body)
             for label, (title, body) in equation_texts().items()]
    title, body = torque_text()
    items.append((TQ.LABEL, TQ.NAME, "torque.md", title, title.split(" (")[0], body))
    for label, name, file_name, title, gives, body in items:
        path = out / file_name
        text = f"# {title}\n{body}"
        if label in by_label:
            text += _status_md(by_label[label])
        atomic_write_text(path, text)
        written.append(path)
        status = ("verified" if by_label[label].verified else "FAILED") if label in by_label else "-"
        index.append(f"| {name} | {gives} | [{path.name}]({path.name}) | {status} |")
    idx = out / "index.md"
    atomic_write_text(idx, "\n".join(index) + "\n")
    written.append(idx)
    return written

r"""The closed forms of Eqs. (23)-(28) as printed in the paper, to be checked.

Each function takes the quantities the paper's formula is written with (sympy matrices:
symbolic for identities, exact rationals at check points) and returns the formula's
value. Nothing here is used to *derive* anything: :mod:`cdprlib.symbolic.model` derives,
:mod:`cdprlib.symbolic.check` compares.

Notation (base frame; ã = skew(a'_i), a'_i = R Pa'_i; rows are 1 x 6 derivatives w.r.t.
p = [x, y, z, phi, theta, chi]):

* Eq. (23): dsigma/dp = [w^T, -w^T ã H] / (u^T (a - d)),  dl/dp = [t^T, -t^T ã H].
* Eq. (24): H = [[1, 0, s_theta], [0, c_phi, -s_phi c_theta], [0, s_phi, c_phi c_theta]].
* Eq. (25): dJ_i^T/dp = [dt/dp; ã dt/dp - t̃ da'/dp] (6 x 6);
  dW/dp = -m g [0_{3x6}; 0_{3x3}, k̃ p̃'_G H]. The text extraction shows the lower-right
  block as "k̃ r̃' H"; r' is p'_G, and the zero block is 3 x 6 (shown as 0_{3x1}).
* Eq. (26): dt/dp = w sin(psi) dsigma/dp + n dpsi/dp (3 x 6),  da'/dp = [0_{3x3}, -ã H].
* Eq. (27): dpsi/dp = [n^T, -n^T ã H] / ||rho||.
* Eq. (28): dF3/dp = (dJ_u^T/dp - J_u^T J_a^{-T} dJ_a^T/dp) J_a^{-T} W_a
  + J_u^T J_a^{-T} dW_a/dp - dW_u/dp, where a matrix of the form (dJ^T/dp) T stands for
  sum_i T_i dJ_i^T/dp.

:data:`PAPER` bundles them; :func:`dataclasses.replace` on it gives a deliberately altered
set, which is how the tests make sure the check can fail.

As printed in [IMC19]_, Sec. 3 (Eqs. 23-28), transcribed once for the check.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import sympy as sp

from .model import complement, skew

__all__ = [
    "dsigma_dp",
    "dl_dp",
    "angular_velocity_map",
    "dJT_dp",
    "dW_dp",
    "dt_dp",
    "da_rel_dp",
    "dpsi_dp",
    "dF3_dp",
    "PaperForms",
    "PAPER",
]


def _pose_row(v: sp.Matrix, a_rel: sp.Matrix, H: sp.Matrix) -> sp.Matrix:
    """[v^T, -v^T ã H] (1 x 6)."""
    return v.T.row_join(-v.T * skew(a_rel) * H)


def dsigma_dp(w, u, e, a_rel, H) -> sp.Matrix:
    """Eq. (23), left: [w^T, -w^T ã H] / (u^T (a - d)); ``e`` = a - d."""
    return _pose_row(w, a_rel, H) / (u.T * e)[0, 0]


def dl_dp(t, a_rel, H) -> sp.Matrix:
    """Eq. (23), right: [t^T, -t^T ã H]."""
    return _pose_row(t, a_rel, H)


def angular_velocity_map(phi, theta) -> sp.Matrix:
    """Eq. (24)."""
    c, s = sp.cos, sp.sin
    return sp.Matrix(
        [
            [1, 0, s(theta)],
            [0, c(phi), -s(phi) * c(theta)],
            [0, s(phi), c(phi) * c(theta)],
        ]
    )


def dJT_dp(dt, a_rel, t, da_rel) -> sp.Matrix:
    """Eq. (25), left: [dt/dp; ã dt/dp - t̃ da'/dp] (6 x 6)."""
    return dt.col_join(skew(a_rel) * dt - skew(t) * da_rel)


def dW_dp(m, gvec, g_rel, H) -> sp.Matrix:
    """Eq. (25), right: m [0_{3x6}; 0_{3x3}, g̃ p̃'_G H] (6 x 6), g the gravity vector (3 x 1).

    As printed, for gravity along -z (g = -g k): -m g [0; 0, k̃ p̃'_G H]; the printed
    form with -g k written as the vector g, which is what a base frame that is not
    levelled needs.
    """
    lower = sp.zeros(3, 3).row_join(skew(gvec) * skew(g_rel) * H)
    return m * sp.zeros(3, 6).col_join(lower)


def dt_dp(w, n, sin_psi, dsigma, dpsi) -> sp.Matrix:
    """Eq. (26), left: w sin(psi) dsigma/dp + n dpsi/dp (3 x 6)."""
    return w * sin_psi * dsigma + n * dpsi


def da_rel_dp(a_rel, H) -> sp.Matrix:
    """Eq. (26), right: [0_{3x3}, -ã H] (3 x 6)."""
    return sp.zeros(3, 3).row_join(-skew(a_rel) * H)


def dpsi_dp(n, rho_norm, a_rel, H) -> sp.Matrix:
    """Eq. (27): [n^T, -n^T ã H] / ||rho||."""
    return _pose_row(n, a_rel, H) / rho_norm


def dF3_dp(J, W, dJT, dW, split) -> sp.Matrix:
    """Eq. (28) for J (n x 6), W (6 x 1), dJT (list of n 6 x 6), dW (6 x 6), ``split``.

    The n-column blocks: J_a = J[:, split], J_u = J[:, others]; W_a, W_u likewise.
    """
    split = tuple(split)
    uc = complement(split)
    rows = list(range(J.rows))
    Ja, Ju = J.extract(rows, list(split)), J.extract(rows, list(uc))
    JaTinv = Ja.T.inv()
    T = JaTinv * W.extract(list(split), [0])  # J_a^{-T} W_a
    # (dJ^T/dp) T contracted over the cables: a 6 x 6 matrix, rows = wrench coordinates.
    G = sp.zeros(6, 6)
    for Ti, dJi in zip(T, dJT):
        G += Ti * dJi
    Ga, Gu = G.extract(list(split), list(range(6))), G.extract(list(uc), list(range(6)))
    dWa, dWu = dW.extract(list(split), list(range(6))), dW.extract(list(uc), list(range(6)))
    return Gu - Ju.T * JaTinv * Ga + Ju.T * JaTinv * dWa - dWu


@dataclass(frozen=True)
class PaperForms:
    """The set of closed forms a check is run against (default: :data:`PAPER`)."""

    dsigma_dp: Callable = dsigma_dp
    dl_dp: Callable = dl_dp
    angular_velocity_map: Callable = angular_velocity_map
    dJT_dp: Callable = dJT_dp
    dW_dp: Callable = dW_dp
    dt_dp: Callable = dt_dp
    da_rel_dp: Callable = da_rel_dp
    dpsi_dp: Callable = dpsi_dp
    dF3_dp: Callable = dF3_dp


#: The paper's closed forms (with the extraction damage repaired as documented above).
PAPER = PaperForms()

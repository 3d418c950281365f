r"""Symbolic derivation and check of the derivatives of Eqs. (23)-(28), and of the pulleys' torque balance (sympy).

Modules
-------
:mod:`~cdprlib.symbolic.model`
    The model of Eqs. (1)-(13) in generic symbols; H derived from R; the joint rates by
    implicit differentiation of Eqs. (3), (7), (8); the closed forms of sigma, psi, l.
:mod:`~cdprlib.symbolic.paper`
    The paper's closed forms of Eqs. (23)-(28), the statements under test.
:mod:`~cdprlib.symbolic.points`
    Random valid robots and poses at which every quantity is an exact rational, and the
    derived quantities evaluated there exactly.
:mod:`~cdprlib.symbolic.torque`
    The torque balance of a swivel pulley (:mod:`cdprlib.pulley_torque`) derived from first
    principles: the cable's moment about the swivel axis when the pulley is turned out of
    the cable's plane, the stiffness kappa, the misalignment delta = atan2(N, D) and their
    derivatives.
:mod:`~cdprlib.symbolic.check`
    :func:`run_check` / :func:`main_check` (``cdpr derive --check``) and
    :func:`write_latex` (``cdpr derive --latex DIR``).
:mod:`~cdprlib.symbolic.numeric`
    The derived expressions lambdified for numpy, and the comparison with the numeric
    library (``cdprlib.kinematics``, ``cdprlib.statics``, ``cdprlib.pulley_torque``).
:mod:`~cdprlib.symbolic.latex`
    The derived forms as MyST Markdown with LaTeX, one file per equation.

The numeric library does not import this package; :mod:`cdprlib.symbolic.numeric` imports
the numeric kinematics, statics and pulley torque, to compare them with the derivation
(:func:`cdprlib.symbolic.numeric.compare_with_numeric`).

References
----------
Idà, Merlet, Carricato, CableCon 2019 [IMC19]_.
"""

from .check import CheckResult, main_check, run_check, write_latex

__all__ = ["CheckResult", "run_check", "main_check", "write_latex"]

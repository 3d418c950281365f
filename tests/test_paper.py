"""Section 5.1 of the paper reproduced: the start poses (values from data/paper/section5.csv).

Tolerances: 2 mm on positions and lengths, 2 mrad on angles (the paper prints 3 decimals).
"""

import numpy as np
import pytest

from cdprlib import load_robot, static_equilibria
from conftest import PRINTED_ROBOT

POS_TOL, ANG_TOL = 2e-3, 2e-3


def _stable(robot, T, starts=400):
    eqs = static_equilibria(robot, T, starts=starts)
    return [e for e in eqs if e.stable], eqs


def test_T0_has_exactly_one_stable_equilibrium_at_p0(paper_robot, paper):
    stable, eqs = _stable(paper_robot, paper["T0"])
    assert len(stable) == 1, [e.pose for e in stable]
    assert len(eqs) > 1  # the other equilibria exist and are unstable
    e = stable[0]
    assert np.abs(e.pose[:3] - paper["p0"][:3]).max() < POS_TOL
    assert np.abs(e.pose[3:] - paper["p0"][3:]).max() < ANG_TOL
    assert np.abs(e.l - paper["l0"]).max() < POS_TOL
    # MODEL-NOTES: a clear minimum, smallest Hessian eigenvalue about 16 (SI)
    assert 14 < e.min_eigenvalue < 18


def test_sigma0_discrepancy_is_the_documented_offset(paper_robot, paper):
    """Sigma by Eq. (3) differs from the printed sigma0 by
    a near-constant offset per pulley (about 0.11, 0.08, 0.04 rad), also in sigma0,comp.
    This test pins the discrepancy so a change of convention cannot hide it."""
    e0 = _stable(paper_robot, paper["T0"])[0][0]
    ec = _stable(paper_robot, paper["T0_pert"])[0][0]
    off0 = e0.sigma - paper["sigma0"]
    offc = ec.sigma - paper["sigma0_comp"]
    np.testing.assert_allclose(off0, [0.11, 0.08, 0.04], atol=0.01)
    np.testing.assert_allclose(offc, off0, atol=0.01)


def test_perturbed_start_tension_gives_p0_comp(paper_robot, paper):
    stable, _ = _stable(paper_robot, paper["T0_pert"])
    assert len(stable) == 1
    e = stable[0]
    assert np.abs(e.pose[:3] - paper["p0_comp"][:3]).max() < POS_TOL
    assert np.abs(e.pose[3:] - paper["p0_comp"][3:]).max() < ANG_TOL
    assert np.abs(e.l - paper["l0_comp"]).max() < POS_TOL


def test_printed_perturbed_tension_is_about_11mm_off(paper_robot, paper):
    """Fact 2: the printed 46.9 N lands about 11 mm away from the printed p0,comp."""
    e = _stable(paper_robot, paper["T0_pert_printed"])[0][0]
    dist = np.linalg.norm(e.pose[:3] - paper["p0_comp"][:3])
    assert 0.008 < dist < 0.015


def test_as_printed_attachment_does_not_reproduce_p0(paper):
    robot = load_robot(PRINTED_ROBOT)
    stable, _ = _stable(robot, paper["T0"])
    for e in stable:
        assert np.linalg.norm(e.pose[:3] - paper["p0"][:3]) > 0.01 or np.abs(e.l - paper["l0"]).max() > 0.01

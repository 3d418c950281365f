"""Section 5.1 of the paper reproduced: the start poses (values from data/paper/section5.csv).

Tolerances: those of the book's verdicts, data/paper/tolerances.csv (half a unit of the printed
digit plus the effect of rounding Table 1 to 1 mm; the file says why).
"""

import numpy as np
import pytest

from cdprlib import load_robot, static_equilibria
from cdprlib.paperdata import read_tolerances
from conftest import PRINTED_ROBOT, ROOT

TOLERANCES = read_tolerances(ROOT / "data" / "paper" / "tolerances.csv")


def _within(quantity, component, ours, ref):
    """Our value within the stated tolerance of the paper's (data/paper/tolerances.csv)."""
    return TOLERANCES[("section5.csv", quantity, component)].holds(ours, ref)


def _stable(robot, T, starts=400):
    eqs = static_equilibria(robot, T, starts=starts)
    return [e for e in eqs if e.stable], eqs


def test_T0_has_exactly_one_stable_equilibrium_at_p0(paper_robot, paper):
    stable, eqs = _stable(paper_robot, paper["T0"])
    assert len(stable) == 1, [e.pose for e in stable]
    assert len(eqs) > 1  # the other equilibria exist and are unstable
    e = stable[0]
    assert _within("p0", "position", e.pose[:3], paper["p0"][:3])
    assert _within("p0", "angle", e.pose[3:], paper["p0"][3:])
    assert _within("l0", "all", e.l, paper["l0"])
    # a clear minimum: smallest Hessian eigenvalue about 16 (SI)
    assert 14 < e.min_eigenvalue < 18


def test_sigma0_discrepancy_is_the_documented_offset(paper_robot, paper):
    """The open swivel-angle discrepancy (equilibria chapter): sigma by Eq. (3) at our
    equilibria differs from the printed sigma0 by a near-constant offset per pulley (about
    0.11, 0.08, 0.04 rad), also in sigma0,comp, far beyond the sigma tolerance. This test
    pins the discrepancy so a change of convention cannot hide it."""
    e0 = _stable(paper_robot, paper["T0"])[0][0]
    ec = _stable(paper_robot, paper["T0_pert"])[0][0]
    off0 = e0.sigma - paper["sigma0"]
    offc = ec.sigma - paper["sigma0_comp"]
    np.testing.assert_allclose(off0, [0.11, 0.08, 0.04], atol=0.01)
    np.testing.assert_allclose(offc, off0, atol=0.01)
    assert not _within("sigma0", "all", e0.sigma, paper["sigma0"])


def test_perturbed_start_tension_gives_p0_comp(paper_robot, paper):
    stable, _ = _stable(paper_robot, paper["T0_pert"])
    assert len(stable) == 1
    e = stable[0]
    assert _within("p0_comp", "position", e.pose[:3], paper["p0_comp"][:3])
    assert _within("p0_comp", "angle", e.pose[3:], paper["p0_comp"][3:])
    assert _within("l0_comp", "all", e.l, paper["l0_comp"])


def test_printed_perturbed_tension_is_about_11mm_off(paper_robot, paper):
    """The erratum of T0,pert: the printed 46.9 N lands about 11-13 mm away from the printed
    p0,comp (46.6 N lands within 1 mm of it, test above)."""
    e = _stable(paper_robot, paper["T0_pert_printed"])[0][0]
    dist = np.linalg.norm(e.pose[:3] - paper["p0_comp"][:3])
    assert 0.008 < dist < 0.015


def test_as_printed_attachment_does_not_reproduce_p0(paper):
    robot = load_robot(PRINTED_ROBOT)
    stable, _ = _stable(robot, paper["T0"])
    for e in stable:
        assert np.linalg.norm(e.pose[:3] - paper["p0"][:3]) > 0.01 or np.abs(e.l - paper["l0"]).max() > 0.01

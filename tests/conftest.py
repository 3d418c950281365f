import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/strategies.py

PAPER_ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PRINTED_ROBOT = ROOT / "data" / "robots" / "cablecon2019_as_printed.toml"
PAPER_VALUES = ROOT / "data" / "paper" / "section5.csv"


def _paper_values() -> dict:
    from cdprlib.paperdata import read_paper_values

    return read_paper_values(PAPER_VALUES)


# The paper's Sec. 5 constants, from data/paper/section5.csv (their one source): the start
# and maximum tensions, the perturbed start tension of the guess (T0,pert as read: the
# printed 46.9 is a typo for 46.6, see the equilibria chapter), p0 and p0,comp.
_PAPER = _paper_values()
T0 = _PAPER["T0"]
TM = _PAPER["Tm"]
T0_PERT = _PAPER["T0_pert"]
P0_PAPER = _PAPER["p0"]
P0_COMP_PAPER = _PAPER["p0_comp"]


@pytest.fixture(scope="session")
def robot():
    """The paper's robot (Table 1 corrected), loaded once."""
    from cdprlib import load_robot

    return load_robot(PAPER_ROBOT)


@pytest.fixture(scope="session")
def paper_robot():
    from cdprlib import load_robot

    return load_robot(PAPER_ROBOT)


@pytest.fixture(scope="session")
def paper():
    from cdprlib.paperdata import read_paper_values

    return read_paper_values(PAPER_VALUES)


def run_cli(capsys, *argv):
    """(exit status, stdout, stderr) of ``cdpr ARGV`` run in this process (argparse's bad usage as
    its exit status)."""
    from cdprlib.cli import main

    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err

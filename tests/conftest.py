import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/strategies.py

PAPER_ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
PRINTED_ROBOT = ROOT / "data" / "robots" / "cablecon2019_as_printed.toml"
PAPER_VALUES = ROOT / "data" / "paper" / "section5.csv"


@pytest.fixture(scope="session")
def paper_robot():
    from cdprlib import load_robot

    return load_robot(PAPER_ROBOT)


@pytest.fixture(scope="session")
def paper():
    from cdprlib.paperdata import read_paper_values

    return read_paper_values(PAPER_VALUES)

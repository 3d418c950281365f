"""The progress bars: the no-op bar answers every call cdprlib makes on a bar, and a shown bar writes to stderr."""

from __future__ import annotations

import pathlib
import re

import pytest

from cdprlib.progress import NoBar, progress_bar

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _bar_calls() -> set[str]:
    calls = set()
    for path in (ROOT / "cdprlib").rglob("*.py"):
        calls |= set(re.findall(r"\bbar\.([a-z_]+)\(", path.read_text()))
    return calls


def test_the_no_op_bar_has_every_method_cdprlib_calls():
    calls = _bar_calls()
    assert {"update", "close"} <= calls  # the scan finds the loops' calls
    tqdm = pytest.importorskip("tqdm").tqdm
    for name in calls:
        assert callable(getattr(NoBar, name, None)), f"NoBar lacks {name}"
        assert callable(getattr(tqdm, name, None)), f"tqdm lacks {name}"


def test_no_progress_is_a_no_op_bar_and_progress_writes_to_stderr(capsys):
    quiet = progress_bar(False, "quiet", "it", total=3)
    assert isinstance(quiet, NoBar)
    quiet.update(1)
    quiet.set_postfix_str("cost 1", refresh=False)
    quiet.set_postfix(failed=0, refresh=False)
    quiet.close()
    assert capsys.readouterr().err == ""
    for notebook in (False, True):
        bar = progress_bar(True, f"shown {notebook}", "it", total=2, notebook=notebook)
        bar.update(2)
        bar.close()
        err = capsys.readouterr().err
        assert f"shown {notebook}" in err and "2/2" in err

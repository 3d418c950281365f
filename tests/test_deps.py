"""experiments/deps.py: the project files an experiment script imports, read with ast."""

from __future__ import annotations

import pathlib
import sys
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

import deps  # noqa: E402


def write(root: pathlib.Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        p = root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")


@pytest.fixture
def tree(tmp_path):
    """A repository with a package ``lib`` (a subpackage, relative imports) and scripts."""
    write(tmp_path, {
        "lib/__init__.py": "from .core import f\n__version__ = '1'\n",
        "lib/core.py": "import numpy as np\nfrom . import util\n",
        "lib/util.py": "from .sub.leaf import g\n",
        "lib/sub/__init__.py": "",
        "lib/sub/leaf.py": "from .. import __version__\nfrom ..extra import h\n",
        "lib/extra.py": "",
        "lib/lazy.py": "def f():\n    from lib import late\n",
        "lib/late.py": "",
        "lib/typed.py": ("from typing import TYPE_CHECKING\n"
                         "if TYPE_CHECKING:\n    from lib import unused\nelse:\n    from lib import used\n"),
        "lib/unused.py": "", "lib/used.py": "",
        "lib/dyn.py": "import importlib\nm = importlib.import_module('lib.extra')\n",
        "lib/alone.py": "",
        "exp/_helper.py": "import lib.sub\n",
        "exp/run.py": "import sys\nif __name__ == '__main__':\n    from _helper import x\n",
    })
    return tmp_path


def rel(root, files):
    return sorted(p.relative_to(root).as_posix() for p in files)


def test_relative_and_subpackage_imports(tree):
    got = rel(tree, deps.closure(tree / "lib" / "core.py", roots=[tree]))
    # core -> lib (its package runs first), util; util -> sub/__init__, sub/leaf;
    # leaf -> lib (``from .. import __version__`` is a name) and extra
    assert got == ["lib/__init__.py", "lib/core.py", "lib/extra.py", "lib/sub/__init__.py",
                   "lib/sub/leaf.py", "lib/util.py"]


def test_a_submodule_imports_its_parent_packages(tree):
    got = rel(tree, deps.closure(tree / "exp" / "run.py", roots=[tree / "exp", tree]))
    # run -> _helper (under __main__) -> lib.sub: lib/__init__ and everything it imports
    assert "exp/_helper.py" in got and "lib/sub/__init__.py" in got and "lib/__init__.py" in got
    assert "lib/core.py" in got and "lib/extra.py" in got
    assert "lib/alone.py" not in got and "lib/lazy.py" not in got


def test_function_level_type_checking_and_importlib(tree):
    roots = [tree]
    assert "lib/late.py" in rel(tree, deps.closure(tree / "lib" / "lazy.py", roots=roots))
    typed = rel(tree, deps.closure(tree / "lib" / "typed.py", roots=roots))
    assert "lib/used.py" in typed and "lib/unused.py" not in typed
    assert "lib/extra.py" in rel(tree, deps.closure(tree / "lib" / "dyn.py", roots=roots))


def test_from_package_import_name_or_module(tree):
    write(tree, {"lib/names.py": "from lib import f, alone\n"})
    got = rel(tree, deps.closure(tree / "lib" / "names.py", roots=[tree]))
    assert "lib/alone.py" in got  # a submodule
    assert "lib/f.py" not in got  # a name (there is no such file either)


def test_the_real_scripts():
    derive = rel(ROOT, deps.script_inputs(ROOT / "experiments" / "derive_check.py"))
    assert "cdprlib/symbolic/check.py" in derive
    assert "cdprlib/symbolic/latex.py" in derive  # imported inside a function
    assert "cdprlib/fgs.py" in derive  # through cdprlib/__init__.py
    sweep = rel(ROOT, deps.script_inputs(ROOT / "experiments" / "lambda_sweep.py"))
    assert "experiments/_blas.py" in sweep and "experiments/lambda_sweep.py" in sweep
    assert "cdprlib/design.py" not in sweep and "cdprlib/symbolic/check.py" not in sweep
    pulley = rel(ROOT, deps.script_inputs(ROOT / "experiments" / "pulley_orientation_study.py"))
    assert "cdprlib/design.py" in pulley


def test_make_include_lists_every_script():
    text = deps.make_include()
    for s in deps.scripts():
        assert f"\nDEPS_{s.stem} := " in text
    assert "DEPS_SOURCES_SEEN := " in text
    assert "DEPS__provenance" not in text and "DEPS_deps " not in text


def test_digest_of_a_source_ignores_docstrings_and_comments(tmp_path, monkeypatch):
    import _provenance

    monkeypatch.setattr(_provenance, "ROOT", tmp_path)
    src = tmp_path / "m.py"

    def digest(text):
        src.write_text(textwrap.dedent(text), encoding="utf-8")
        return _provenance.files_digest([src])

    base = digest('"""Doc."""\n\ndef f(x):\n    """What f is."""\n    return 2 * x\n')
    assert digest('"""Other words."""\n# a comment\n\ndef f(x):\n    """Reworded."""\n\n    return 2 * x  # note\n') == base
    assert digest('def f(x):\n    return 2 * x\n') == base  # no docstrings at all
    assert digest('"""Doc."""\n\ndef f(x):\n    """What f is."""\n    return 3 * x\n') != base  # the code changed
    assert digest('"""Doc."""\n\ndef f(x):\n    """Only a docstring."""\n') != base
    data = tmp_path / "d.csv"
    data.write_text("a\n1\n")
    one = _provenance.files_digest([data])
    data.write_text("a\n2\n")
    assert _provenance.files_digest([data]) != one  # data files by their bytes

"""The layout the README describes, checked: layers, and no reaching into private names.

* no numeric module of cdprlib imports the study layer (``cdprlib.studies``), and nothing
  in cdprlib imports ``experiments/`` or ``book/``;
* no module (library, tests, experiment scripts, book helpers) imports a private name
  (``_name``) of another module, or reads a private attribute of an object it did not
  define (``obj._name`` where ``obj`` is not ``self``/``cls``).
"""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "cdprlib"
STUDY_LAYER = "cdprlib.studies"


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: pathlib.Path):
    """(imported module, [names]) of every import in ``path``, relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod, [a.name for a in node.names]


def _library_files():
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def _numeric_files():
    return [p for p in _library_files() if not _module_name(p).startswith(STUDY_LAYER)]


def test_the_files_are_found():
    names = {_module_name(p) for p in _library_files()}
    assert {"cdprlib.calibration.model", "cdprlib.studies.runner", "cdprlib.kinematics"} <= names


@pytest.mark.parametrize("path", _numeric_files(), ids=lambda p: _module_name(p))
def test_numeric_modules_do_not_import_the_study_layer(path):
    for mod, names in _imports(path):
        targets = [mod] + [f"{mod}.{n}" for n in names]
        bad = [t for t in targets if t == STUDY_LAYER or t.startswith(STUDY_LAYER + ".")]
        assert not bad, f"{_module_name(path)} imports {bad[0]}: numerics must not depend on the study layer"


@pytest.mark.parametrize("path", _library_files(), ids=lambda p: _module_name(p))
def test_the_library_does_not_import_scripts_or_the_book(path):
    for mod, _ in _imports(path):
        root = mod.split(".")[0]
        assert root not in {"experiments", "book", "bookhelpers", "bookfigures", "bookverdicts", "booksummary",
                            "_provenance", "_blas", "conftest"}, \
            f"{_module_name(path)} imports {mod}"


def _all_sources():
    files = _library_files() + sorted((ROOT / "tests").glob("*.py")) + sorted((ROOT / "experiments").glob("*.py"))
    return files + sorted((ROOT / "book").glob("*.py"))


#: Private names of the standard library that are its documented API.
_STDLIB_PRIVATE = {("os", "_exit"), ("sys", "_getframe")}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@pytest.mark.parametrize("path", _all_sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_names_of_other_modules(path):
    here = _module_name(path) if PKG in path.parents else path.stem
    for mod, names in _imports(path):
        if mod.startswith("cdprlib") or mod in {"_provenance", "bookhelpers", "bookfigures", "bookverdicts",
                                                 "booksummary", "conftest", "strategies"}:
            bad = [n for n in names if _private(n)]
            assert not bad, f"{here} imports the private name(s) {bad} of {mod}"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr) and isinstance(node.value, ast.Name):
            if node.value.id in {"self", "cls"} or (node.value.id, node.attr) in _STDLIB_PRIVATE:
                continue
            # module-level names of the same file (e.g. a cache dict) are its own
            assert False, (f"{path.relative_to(ROOT)}:{node.lineno}: {node.value.id}.{node.attr} reads a private "
                           "attribute of another object or module")

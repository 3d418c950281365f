"""The layout the README describes, checked: layers, cycles, sizes, and no reaching into private names.

* no numeric module of cdprlib imports the study layer (``cdprlib.studies``), and nothing
  in cdprlib imports ``experiments/`` or ``book/``;
* there is no import cycle among the modules of cdprlib (module-level imports), and no
  function imports a cdprlib module (the command line's subcommands excepted: they import
  what they need when they run), so that no cycle hides inside a function;
* every module of the calibration's blocks (:mod:`cdprlib.calibration.blocks`) is registered
  and has its finite-difference test (tests/test_blocks.py);
* no library function is over 80 lines of code (docstring, comments and blank lines not
  counted), no library module over 600 lines, and the book's helper under 300;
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


def _nodes(tree, where: str):
    """The import nodes of a module: ``"all"``, those at module level (``"module"``, not in a
    function), or those inside functions (``"function"``)."""
    def walk(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                if where == "all" or (where == "function") == in_function:
                    yield child
            yield from walk(child, inner)
    yield from walk(tree, False)


def _imports(path: pathlib.Path, where: str = "all"):
    """(imported module, [names]) of every import in ``path`` (``where``: see :func:`_nodes`),
    relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    for node in _nodes(tree, where):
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
    assert {"cdprlib.calibration.problem", "cdprlib.calibration.blocks.swivel", "cdprlib.studies.runner",
            "cdprlib.kinematics"} <= names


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


# ------------------------------------------------------------------ cycles and lazy imports

def _module_graph() -> dict[str, set[str]]:
    """cdprlib module -> the cdprlib modules it imports at module level (``from a import b``
    counts as importing a.b when a.b is a module, else a)."""
    modules = {_module_name(p): p for p in _library_files()}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for mod, names in _imports(path, "module"):
            if not mod.startswith("cdprlib"):
                continue
            subs = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in modules]
            deps.update(subs if subs and len(subs) == len(names) else subs + [mod])
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    """Package __init__ modules import their submodules, which must not import them back."""
    graph = _module_graph()
    assert len(graph) > 40
    assert not _cycles(graph), _cycles(graph)


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c"]]


#: The modules whose functions may import cdprlib modules: the command line's subcommands
#: import what they need when they run (startup time).
LAZY_IMPORTS_ALLOWED = ("cdprlib.cli",)


@pytest.mark.parametrize("path", _library_files(), ids=lambda p: _module_name(p))
def test_no_function_level_import_of_a_cdprlib_module(path):
    name = _module_name(path)
    if name.startswith(LAZY_IMPORTS_ALLOWED):
        return
    inner = [mod for mod, _ in _imports(path, "function") if mod.startswith("cdprlib")]
    assert not inner, f"{name} imports {inner} inside a function: import at the top (no cycle to dodge)"


def test_every_block_module_is_registered_and_has_its_finite_difference_test():
    from cdprlib.calibration.blocks import GROUPS, MEASUREMENTS
    from test_blocks import FD_CASES

    files = {p.stem for p in (PKG / "calibration" / "blocks").glob("*.py")} - {"__init__", "base"}
    registered = {m.__name__.rsplit(".", 1)[1] for m in list(MEASUREMENTS.values()) + list(GROUPS.values())}
    assert files == registered, f"block modules not registered: {sorted(files - registered)}"
    assert files == set(FD_CASES), f"block modules without a finite-difference case: {sorted(files - set(FD_CASES))}"


# ------------------------------------------------------------------ sizes

MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 600
MAX_BOOK_HELPER_LINES = 300


def _code_lines(lines: list[str], node) -> int:
    """Lines of code of a function: its body without the docstring, comments and blank lines."""
    body = node.body
    if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
        body = body[1:]
    if not body:
        return 0
    text = lines[body[0].lineno - 1: node.end_lineno]
    return sum(1 for line in text if line.strip() and not line.strip().startswith("#"))


@pytest.mark.parametrize("path", _library_files(), ids=lambda p: _module_name(p))
def test_library_functions_and_modules_are_small(path):
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert len(lines) <= MAX_MODULE_LINES, f"{_module_name(path)} has {len(lines)} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = _code_lines(lines, node)
            assert n <= MAX_FUNCTION_LINES, f"{_module_name(path)}.{node.name}: {n} lines of code"


def test_the_book_helper_is_small():
    assert len((ROOT / "book" / "bookhelpers.py").read_text(encoding="utf-8").splitlines()) < MAX_BOOK_HELPER_LINES


@pytest.mark.parametrize("path", _library_files(), ids=lambda p: _module_name(p))
def test_the_library_does_not_import_from_the_lazy_package_namespace(path):
    """``cdprlib/__init__.py`` loads its names when first used (a lazy namespace, for start-up);
    the library imports every name from the module that defines it, so the namespace can hide
    no import cycle. (``__version__`` is defined in the package itself.)"""
    modules = {_module_name(p) for p in _library_files()}
    for mod, names in _imports(path):
        if mod == "cdprlib":
            bad = [n for n in names if f"cdprlib.{n}" not in modules and n != "__version__"]
            assert not bad, f"{_module_name(path)} imports {bad} from the package cdprlib: import from their module"

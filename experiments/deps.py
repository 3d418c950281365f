"""What each experiment script imports from this repository, read from the sources.

An experiment's results depend on its script, on every project module the script
imports (directly or through other modules: ``cdprlib`` and its subpackages, and the
helpers next to the scripts such as ``_blas.py``), and on its data files. This module
computes the first two from the source code with :mod:`ast`, without importing
anything, so it keeps up when library modules are added, moved or renamed:

* ``import a.b.c`` runs ``a/__init__.py``, ``a/b/__init__.py`` and ``a/b/c`` (a module
  ``c.py`` or a package ``c/``), in that order, and each of those files' own imports;
* ``from a.b import x`` runs ``a`` and ``a.b``, and ``a.b.x`` too when ``x`` is a
  submodule or subpackage rather than a name defined in ``a/b/__init__.py``;
* relative imports (``from . import x``, ``from .x import y``, ``from ..x import y``)
  are resolved against the package of the importing file (for an ``__init__.py``, the
  package itself);
* imports anywhere in a file count (inside functions, and under ``if __name__ ==
  "__main__":``), except under ``if TYPE_CHECKING:``; so do
  ``importlib.import_module("a.b")`` and ``__import__("a.b")`` with a literal name;
* a package's lazy namespace counts as importing what it exports: a module-level
  ``_EXPORTS = {"name": "module", ...}`` (``cdprlib/__init__.py``: each name is loaded
  from ``cdprlib.<module>`` when first used) is read as ``from .<module> import name``
  for each entry.

A module is looked up in the script's own folder, then in the repository root (the
scripts put both on ``sys.path``); names found in neither (numpy, the standard library)
are not project files and are left out.

Used in two places, so that both agree on what a result depends on:

* the Makefile: ``python experiments/deps.py --out experiments/deps.mk`` writes one
  variable ``DEPS_<script>`` per script (the script and its project imports), which the
  Makefile's rules take as prerequisites; the Makefile regenerates the file when a source
  changes or the set of sources does;
* ``experiments/_provenance.py``: the input digest of a result covers the same files
  (:func:`script_inputs`), less the provenance machinery itself.

Run ``python experiments/deps.py SCRIPT...`` to print the inputs of some scripts.
"""

from __future__ import annotations

import argparse
import ast
import os
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"

#: the sources the generated make include file is computed from (``experiments/*.py`` and
#: ``cdprlib/**/*.py``; the Makefile lists the same set to see when one is added or removed)
SOURCE_GLOBS = (("experiments", "*.py"), ("cdprlib", "**/*.py"))


def _module_file(roots, parts) -> pathlib.Path | None:
    """The file that importing the dotted name ``parts`` runs: ``x/__init__.py`` or ``x.py``.

    A folder without ``__init__.py`` (a namespace package) runs no file; it is returned
    as the folder, so that its submodules can still be found.
    """
    for root in roots:
        base = root.joinpath(*parts)
        if (base / "__init__.py").is_file():
            return base / "__init__.py"
        if base.with_suffix(".py").is_file():
            return base.with_suffix(".py")
    for root in roots:
        base = root.joinpath(*parts)
        if base.is_dir() and len(parts) > 0:
            return base
    return None


def _package_of(path: pathlib.Path, roots) -> list[str] | None:
    """Dotted package (as parts) that a file belongs to, relative to the first root holding it."""
    for root in roots:
        try:
            rel = path.relative_to(root)
        except ValueError:
            continue
        parts = list(rel.parts)
        parts[-1] = parts[-1][:-3]  # drop .py
        if parts[-1] == "__init__":
            return parts[:-1]  # an __init__ is its package
        return parts[:-1]
    return None


def _type_checking_test(node: ast.AST) -> bool:
    return (isinstance(node, ast.Name) and node.id == "TYPE_CHECKING") or (
        isinstance(node, ast.Attribute) and node.attr == "TYPE_CHECKING")


def _lazy_exports(tree: ast.AST):
    """The imports a lazy namespace stands for: ``_EXPORTS = {"name": "module"}`` at module level."""
    for node in getattr(tree, "body", []):
        if (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_EXPORTS" for t in node.targets)
                and isinstance(node.value, ast.Dict)):
            for key, value in zip(node.value.keys, node.value.values):
                if isinstance(key, ast.Constant) and isinstance(value, ast.Constant) and isinstance(value.value, str):
                    yield ast.ImportFrom(module=value.value, names=[ast.alias(name=key.value)], level=1)


def _import_nodes(tree: ast.AST):
    """Every Import / ImportFrom / literal importlib call, skipping ``if TYPE_CHECKING:`` bodies, and
    the imports of a lazy namespace (:func:`_lazy_exports`)."""
    yield from _lazy_exports(tree)
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _type_checking_test(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            if name in ("import_module", "__import__"):
                yield ast.Import(names=[ast.alias(name=node.args[0].value)])
        stack.extend(ast.iter_child_nodes(node))


def _requested(node, package: list[str] | None):
    """(module parts, names imported from it or None) for one import statement."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name.split("."), None
        return
    if node.level:
        if package is None or node.level - 1 > len(package):
            return  # a relative import that leaves the roots: not ours
        base = package[: len(package) - (node.level - 1)]
    else:
        base = []
    mod = base + (node.module.split(".") if node.module else [])
    yield mod, [a.name for a in node.names if a.name != "*"]


def imported_files(path: pathlib.Path, roots) -> list[pathlib.Path]:
    """The project files that one file imports directly (each with its parent packages)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _package_of(path, roots)
    out: list[pathlib.Path] = []
    for node in _import_nodes(tree):
        for mod, names in _requested(node, package):
            chain = [mod[:i] for i in range(1, len(mod) + 1)]
            for name in names or ():
                chain.append(mod + [name])  # kept only if it is a submodule
            for i, parts in enumerate(chain):
                f = _module_file(roots, parts)
                if f is None:
                    if i < len(mod):
                        break  # not a project module (or a missing one): stop this chain
                    continue  # ``from m import x``: x is a name, not a submodule
                out.append(f)
    return out


def closure(path, roots=None) -> list[pathlib.Path]:
    """``path`` and every project file it imports, transitively, as sorted absolute paths."""
    path = pathlib.Path(path).resolve()
    if roots is None:
        roots = [path.parent, ROOT]
    roots = [pathlib.Path(r).resolve() for r in roots]
    seen: set[pathlib.Path] = set()
    todo = [path]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        if f.is_file():
            todo.extend(imported_files(f, roots))
    return sorted(p for p in seen if p.is_file())


def script_inputs(script) -> list[pathlib.Path]:
    """The script and every project module it imports (transitively), absolute paths."""
    return closure(script)


def scripts() -> list[pathlib.Path]:
    """The experiment scripts: ``experiments/*.py`` less the helpers (``_*.py``) and this file."""
    return sorted(p for p in EXPERIMENTS.glob("*.py")
                  if not p.name.startswith("_") and p.name != pathlib.Path(__file__).name)


def sources() -> list[pathlib.Path]:
    """The files of SOURCE_GLOBS (what the generated file was computed from)."""
    out = []
    for d, pattern in SOURCE_GLOBS:
        out.extend(p for p in (ROOT / d).glob(pattern) if "__pycache__" not in p.parts and p.is_file())
    return sorted(out)


def _rel(p: pathlib.Path) -> str:
    return p.resolve().relative_to(ROOT).as_posix()


def make_include() -> str:
    """Text of the make include file: DEPS_<script> for each script, and the sources seen."""
    lines = [
        "# Generated by experiments/deps.py from the imports in the sources; do not edit.",
        "# DEPS_<script>: experiments/<script>.py and every project module it imports,",
        "# transitively. The Makefile remakes this file when a source changes or the set",
        "# of sources does (DEPS_SOURCES_SEEN).",
        "",
    ]
    deps = set()
    for s in scripts():
        files = [_rel(p) for p in script_inputs(s)]
        deps.update(files)
        lines.append(f"DEPS_{s.stem} := " + " \\\n  ".join(files))
        lines.append("")
    lines.append("DEPS_SOURCES_SEEN := " + " \\\n  ".join(_rel(p) for p in sources()))
    lines.append("")
    # Every dependency is also a target without recipe (as `gcc -MP` does): a module that
    # was deleted or moved away then makes its dependents stale instead of stopping make.
    lines.append("# a deleted module makes its dependents stale rather than stopping make")
    lines.append(" ".join(sorted(deps)) + ":")
    return "\n".join(lines) + "\n"


def _write_if_changed(path: pathlib.Path, text: str) -> None:
    """Write atomically; a file with the same text is left alone apart from its time.

    Not cdprlib.studies.atomic_write_text on purpose: make runs this script with the
    system Python before .venv exists, where cdprlib (and numpy) cannot be imported.
    """
    if path.exists() and path.read_text(encoding="utf-8") == text:
        os.utime(path)  # up to date for make, contents unchanged
        return
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scripts", nargs="*", type=pathlib.Path, help="print the inputs of these scripts")
    ap.add_argument("--out", type=pathlib.Path, help="write the make include file here")
    args = ap.parse_args(argv)
    if args.out:
        _write_if_changed(args.out, make_include())
    for s in args.scripts:
        print(f"{s}:")
        for p in script_inputs(s):
            print(f"  {_rel(p)}")
    if not args.out and not args.scripts:
        sys.stdout.write(make_include())
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""pyproject.toml, environment.yml and the lock constraints.txt must agree.

pyproject.toml is what pip (and CI) installs; environment.yml is the conda route to the
same environment. Both are edited by hand, so this test compares them by package name:
[project] dependencies plus every optional extra, against the conda dependencies plus
the nested ``pip:`` list. Version specifiers and environment markers are ignored, names
are normalised as in PEP 503.

constraints.txt (the lock, written by ``make lock``: a ``pip freeze``) holds the exact
version of every package; ``make venv`` installs with it. The lock must pin every direct
dependency of pyproject.toml whose marker holds on the Python the lock was made with, at a
version that pyproject allows; every version pinned in environment.yml must be the lock's,
and every direct dependency in the lock must be pinned there. Run in the project's
``.venv``, the installed packages (``pip freeze``) must be exactly the lock's: a fresh
machine gets the same versions.

Intentional differences, and nothing else:

- ``python`` and ``pip`` are conda entries with no pyproject counterpart; ``python``
  must state the same lower bound as ``requires-python``.
- the pip line ``-e .`` installs cdprlib itself.

environment.yml is read with a small line parser for the subset of YAML it uses (a
mapping of scalars and lists, one nested ``- pip:`` list), so that the test needs no
YAML library; it fails loudly on anything outside that subset.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"
ENVIRONMENT = ROOT / "environment.yml"
LOCK = ROOT / "constraints.txt"
VENV = ROOT / ".venv"

# conda entries with no counterpart in pyproject's dependency lists (see module docstring)
CONDA_ONLY = {"python", "pip"}
# pip-section entries that are not packages from an index
PIP_SELF_INSTALL = {"-e ."}


def normalise(name: str) -> str:
    """PEP 503 normalised project name."""
    return re.sub(r"[-_.]+", "-", name).lower()


_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def requirement_name(spec: str) -> str:
    """Project name of a PEP 508 requirement or a conda match spec ("numpy>=1.2; ...")."""
    match = _NAME.match(spec)
    if match is None:
        raise ValueError(f"cannot read a package name from {spec!r}")
    return normalise(match.group(1))


def pyproject_requirements(text: str) -> list[str]:
    """All requirement strings of [project]: dependencies plus every optional extra."""
    project = tomllib.loads(text)["project"]
    specs = list(project.get("dependencies", []))
    for extra in project.get("optional-dependencies", {}).values():
        specs.extend(extra)
    return specs


def parse_environment(text: str) -> dict:
    """Parse the YAML subset used by environment.yml.

    Returns ``{"name": str, "channels": [str], "dependencies": [str], "pip": [str]}``.
    Raises ``ValueError`` on any line it does not understand.
    """
    result: dict = {"channels": [], "dependencies": [], "pip": []}
    section = None  # top-level key whose list is being read
    in_pip = False
    pip_indent = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = re.sub(r"(^|\s)#.*$", "", raw).rstrip()  # comments: "# ..." or "  # ..."
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        body = line.strip()
        if indent == 0:
            in_pip = False
            key, sep, value = body.partition(":")
            if not sep or key.startswith("-"):
                raise ValueError(f"environment.yml:{lineno}: expected 'key:' at top level: {raw!r}")
            value = value.strip()
            if value:
                result[key] = value
                section = None
            else:
                section = key
                result.setdefault(key, [])
            continue
        if not body.startswith("- "):
            raise ValueError(f"environment.yml:{lineno}: expected a list item: {raw!r}")
        item = body[2:].strip()
        if in_pip and indent > pip_indent:
            result["pip"].append(item)
            continue
        in_pip = False
        if section is None:
            raise ValueError(f"environment.yml:{lineno}: list item outside a list: {raw!r}")
        if section == "dependencies" and item == "pip:":
            in_pip, pip_indent = True, indent
            continue
        if item.endswith(":"):
            raise ValueError(f"environment.yml:{lineno}: unsupported nested mapping: {raw!r}")
        result[section].append(item)
    return result


def _lower_bound(spec: str) -> str:
    match = re.search(r">=\s*([0-9.]+)", spec)
    if match is None:
        raise ValueError(f"no '>=' lower bound in {spec!r}")
    return match.group(1)


# -- the parser itself ------------------------------------------------------------------


def test_parser_reads_the_subset():
    text = (
        "# comment\n"
        "name: demo   # trailing comment\n"
        "channels:\n"
        "  - conda-forge\n"
        "dependencies:\n"
        "  - python>=3.10\n"
        "  - numpy  # why\n"
        "  - pip:\n"
        "      - foo-bar>=1\n"
        "      - -e .\n"
        "  - scipy\n"
    )
    env = parse_environment(text)
    assert env["name"] == "demo"
    assert env["channels"] == ["conda-forge"]
    assert env["dependencies"] == ["python>=3.10", "numpy", "scipy"]
    assert env["pip"] == ["foo-bar>=1", "-e ."]


@pytest.mark.parametrize(
    "text",
    [
        "dependencies:\n  numpy\n",  # not a list item
        "  - numpy\n",  # item before any key
        "dependencies:\n  - conda:\n      - numpy\n",  # unknown nested mapping
        "- numpy\n",  # list at top level
    ],
)
def test_parser_rejects_what_it_does_not_understand(text):
    with pytest.raises(ValueError):
        parse_environment(text)


@pytest.mark.parametrize(
    "spec, name",
    [
        ("numpy", "numpy"),
        ("tomli; python_version<'3.11'", "tomli"),
        ("jupyter-book>=1.0,<2", "jupyter-book"),
        ("Jupyter_Book >=1.0", "jupyter-book"),
        ("sphinx.mathjax-offline==0.0.2", "sphinx-mathjax-offline"),
    ],
)
def test_requirement_name(spec, name):
    assert requirement_name(spec) == name


# -- the two files ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def pyproject_specs() -> list[str]:
    return pyproject_requirements(PYPROJECT.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def environment() -> dict:
    return parse_environment(ENVIRONMENT.read_text(encoding="utf-8"))


def conda_side_specs(env: dict) -> list[str]:
    """Conda and pip specs of environment.yml, less the self-install line."""
    return env["dependencies"] + [s for s in env["pip"] if s not in PIP_SELF_INSTALL]


def conda_side_names(env: dict) -> list[str]:
    names = [requirement_name(s) for s in conda_side_specs(env)]
    return [n for n in names if n not in CONDA_ONLY]


def test_environment_uses_conda_forge(environment):
    assert environment["channels"] == ["conda-forge"]


def test_no_duplicates(pyproject_specs, environment):
    py_names = [requirement_name(s) for s in pyproject_specs]
    conda_names = conda_side_names(environment)
    assert len(py_names) == len(set(py_names)), py_names
    assert len(conda_names) == len(set(conda_names)), conda_names


def test_same_dependency_names(pyproject_specs, environment):
    py_names = {requirement_name(s) for s in pyproject_specs}
    conda_names = set(conda_side_names(environment))
    # the runtime core must be there on both sides, whatever else changes
    assert {"numpy", "scipy", "sympy", "pandas", "pytest", "jupyter-book"} <= py_names
    assert py_names - conda_names == set(), "in pyproject.toml only"
    assert conda_names - py_names == set(), "in environment.yml only"


def test_python_bound_matches_requires_python(environment):
    requires = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]["requires-python"]
    (python,) = [s for s in environment["dependencies"] if requirement_name(s) == "python"]
    assert _lower_bound(python) == _lower_bound(requires)


def test_environment_installs_the_project_itself(environment):
    assert "-e ." in environment["pip"]


def test_book_stays_on_jupyter_book_1(pyproject_specs, environment):
    """The book is a Sphinx (Jupyter Book 1.x) project: both files must exclude 2.x
    (pyproject.toml by an upper bound, environment.yml by it or by an exact 1.x pin)."""
    for specs in (pyproject_specs, conda_side_specs(environment)):
        (spec,) = [s for s in specs if requirement_name(s) == "jupyter-book"]
        exact_1 = specs is not pyproject_specs and re.search(r"==\s*1\.", spec)
        assert re.search(r"<\s*2(\.0)*\b", spec) or exact_1, spec


# -- the lock ---------------------------------------------------------------------------


def parse_lock(text: str) -> dict[str, str]:
    """``{normalised name: version}`` of the ``name==version`` lines of a lock / freeze."""
    pins = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        match = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;]+)", line)
        if match is None:
            raise ValueError(f"line {lineno}: not a 'name==version' pin: {raw!r}")
        name = normalise(match.group(1))
        if name in pins:
            raise ValueError(f"line {lineno}: {name} pinned twice")
        pins[name] = match.group(2)
    return pins


def lock_python(text: str) -> str:
    """The Python version the lock was made with (its "# Made on: python X.Y.Z" line)."""
    match = re.search(r"^# Made on: python (\d+\.\d+\.\d+)", text, re.M)
    if match is None:
        raise ValueError("the lock does not say which Python it was made with")
    return match.group(1)


def test_parse_lock():
    assert parse_lock("# c\npip==26.3\nJupyter_Book==1.0.4.post1  # x\n\n") == {
        "pip": "26.3", "jupyter-book": "1.0.4.post1"}
    for bad in ("numpy>=2\n", "numpy==1\nnumpy==2\n", "-e .\n"):
        with pytest.raises(ValueError):
            parse_lock(bad)


@pytest.fixture(scope="module")
def lock_text() -> str:
    return LOCK.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def lock(lock_text) -> dict[str, str]:
    return parse_lock(lock_text)


def test_lock_pins_every_direct_dependency(pyproject_specs, lock, lock_text):
    """Each direct dependency whose marker holds on the lock's Python, at an allowed version."""
    requirements = pytest.importorskip("packaging.requirements")
    full = lock_python(lock_text)
    env = {"python_version": ".".join(full.split(".")[:2]), "python_full_version": full}
    missing, outside = [], []
    for spec in pyproject_specs:
        req = requirements.Requirement(spec)
        if req.marker is not None and not req.marker.evaluate(env):
            continue  # e.g. tomli, only below Python 3.11
        name = normalise(req.name)
        if name not in lock:
            missing.append(spec)
        elif not req.specifier.contains(lock[name], prereleases=True):
            outside.append(f"{spec} (lock: {lock[name]})")
    assert not missing, f"not pinned in constraints.txt (run `make lock`): {missing}"
    assert not outside, f"the lock's version is not allowed by pyproject.toml: {outside}"


def _exact_pin(spec: str) -> str | None:
    match = re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*\s*==\s*([^\s,;]+)", spec.strip())
    return match.group(1) if match else None


def test_environment_pins_are_the_locks(environment, lock):
    """environment.yml: every pinned version is the lock's; every locked direct dependency is pinned."""
    wrong, unpinned = [], []
    for spec in conda_side_specs(environment):
        name = requirement_name(spec)
        if name in CONDA_ONLY:
            continue
        version = _exact_pin(spec)
        if version is not None:
            if lock.get(name) != version:
                wrong.append(f"{spec} (lock: {lock.get(name, 'not pinned')})")
        elif name in lock:
            unpinned.append(f"{spec} (lock: {lock[name]})")
    assert not wrong, f"environment.yml pins another version than constraints.txt: {wrong}"
    assert not unpinned, f"environment.yml does not pin the lock's version: {unpinned}"


def _in_project_venv() -> bool:
    try:
        return Path(sys.prefix).resolve() == VENV.resolve()
    except OSError:  # pragma: no cover
        return False


@pytest.mark.skipif(not _in_project_venv(), reason="not run in the project's .venv (made by `make venv`)")
def test_venv_has_exactly_the_locked_versions(lock):
    """`pip freeze --exclude-editable` of .venv is the lock (less pip itself, which freeze omits)."""
    import subprocess

    out = subprocess.run([sys.executable, "-m", "pip", "--disable-pip-version-check", "freeze",
                          "--exclude-editable"], check=True, capture_output=True, text=True).stdout
    installed = parse_lock(out)
    expected = {k: v for k, v in lock.items() if k != "pip"}
    diff = sorted(
        [f"- {n}=={v} (locked, not installed)" for n, v in expected.items() if n not in installed]
        + [f"+ {n}=={v} (installed, not locked)" for n, v in installed.items() if n not in expected]
        + [f"~ {n}: locked {expected[n]}, installed {installed[n]}"
           for n in expected.keys() & installed.keys() if expected[n] != installed[n]])
    assert not diff, ("the venv is not the lock (`make distclean venv` makes it anew):\n"
                      + "\n".join(diff))

"""Provenance of experiment results: a content digest of everything a result depends on.

Every experiment script writes its outputs into ``data/results/`` together with a
``<name>.meta.json`` that records the digest of its inputs: the script, every project
module it imports (``cdprlib`` and the helpers next to the scripts, found from the
sources by ``experiments/deps.py``, the same list the Makefile's rules depend on), the
data files it reads and its parameters. A script called again with the same digest
returns at once (``up to date``) without writing anything, so a fresh clone (where file
times mean nothing) reuses the committed results, and ``make`` (which reruns a script
when one of its inputs is newer than its outputs, then touches the outputs) rewrites
nothing unless the inputs really changed. ``--force`` reruns.

Python sources enter the digest as their syntax tree without docstrings (and so without
comments, line numbers or formatting): a result depends on the code that computed it,
not on its documentation, so editing a docstring does not make a 20-minute study stale.
Data files enter as their bytes.

The provenance machinery itself (this file and ``deps.py``) is not in the digest: it
decides which inputs are tracked and how the meta file is written, not what a script
computes. :data:`SCHEME` is part of the digest; raising it makes every result stale.

Usage in a script::

    from _provenance import Provenance
    prov = Provenance("lambda_sweep", script=__file__, data=[ROBOT], params=vars(args))
    if prov.is_fresh([out]) and not args.force:
        return 0
    ...                      # compute, write the CSV atomically (cdprlib.studies.atomic_write_text)
    prov.write_meta(extra={"rows": len(df)})
"""

from __future__ import annotations

import ast
import hashlib
import json
import pathlib
import platform
import time

import deps
from cdprlib.studies import atomic_write_text, code_version

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "data" / "results"

#: version of the digest's definition (2: inputs from the sources' imports, experiments/deps.py;
#: 3: Python sources as syntax trees without docstrings)
SCHEME = 3
#: imported by the scripts, but not an input of what they compute (see the module docstring)
MACHINERY = frozenset({pathlib.Path(__file__).resolve(), pathlib.Path(deps.__file__).resolve()})


def results_dir(out, default_out) -> pathlib.Path:
    """Where a study script writes its summary files (CSV, JSON, meta): ``data/results/`` when
    its study folder is the default one, else the ``--out`` folder itself. So an exploratory
    run with ``--out scratch/x`` writes everything under ``scratch/x`` and never overwrites
    the results the book reads, which only the default run writes."""
    out = pathlib.Path(out)
    if str(out) == str(default_out) or out.resolve() == pathlib.Path(default_out).resolve():
        return RESULTS
    return out


def code_text(path) -> bytes:
    """What of a Python source a result depends on: its syntax tree, docstrings removed."""
    tree = ast.parse(pathlib.Path(path).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False).encode()


def files_digest(paths) -> str:
    """SHA-256 over the files' paths (relative to the repository) and contents (:func:`code_text`
    for Python sources, the bytes for anything else)."""
    h = hashlib.sha256()
    for p in sorted({pathlib.Path(p).resolve() for p in paths}):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(b"\0")
        h.update(code_text(p) if p.suffix == ".py" else p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def code_files(script) -> list[pathlib.Path]:
    """The script and the project modules it imports, transitively, less the provenance machinery."""
    return [p for p in deps.script_inputs(script) if p not in MACHINERY]


def library_files(script) -> list[pathlib.Path]:
    """The ``cdprlib`` modules that ``script`` imports, transitively (from its sources)."""
    pkg = (ROOT / "cdprlib").resolve()
    return [p for p in deps.script_inputs(script) if pkg in p.parents]


class Provenance:
    """Digest of a result's inputs, and its ``<results_dir>/<name>.meta.json``."""

    def __init__(self, name: str, script, data=(), params=None, results_dir=RESULTS):
        self.name = name
        self.params = {k: v for k, v in (params or {}).items() if k not in ("force", "out")}
        self.meta_path = pathlib.Path(results_dir) / f"{name}.meta.json"
        files = code_files(script) + [pathlib.Path(d) for d in data]
        h = hashlib.sha256(files_digest(files).encode())
        h.update(json.dumps(self.params, sort_keys=True, default=str).encode())
        h.update(f"scheme {SCHEME}".encode())
        self.digest = h.hexdigest()

    def read_meta(self) -> dict:
        """The meta file as written by the last run, ``{}`` if there is none (or it is unreadable)."""
        try:
            return json.loads(self.meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}

    def is_fresh(self, outputs=()) -> bool:
        """True if the meta file records this digest and every output exists."""
        meta = self.read_meta()
        fresh = meta.get("input_digest") == self.digest and all(pathlib.Path(o).exists() for o in outputs)
        if fresh:
            print(f"{self.name}: up to date (inputs unchanged since {meta.get('finished', '?')})")
        return fresh

    def write_meta(self, extra=None) -> None:
        meta = {
            "name": self.name,
            "input_digest": self.digest,
            "params": self.params,
            "git_revision": code_version()["git"],
            "python": platform.python_version(),
            "machine": platform.machine(),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        meta.update(extra or {})
        atomic_write_text(self.meta_path, json.dumps(meta, indent=2, default=str) + "\n")

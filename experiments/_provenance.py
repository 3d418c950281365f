"""Provenance of experiment results: a content digest of everything a result depends on.

Every experiment script writes its outputs into ``data/results/`` together with a
``<name>.meta.json`` that records the digest of its inputs: the source of every
``cdprlib`` module the script has imported, the script itself, the data files it reads and its parameters.
A script called again with the same digest returns at once (``up to date``), so
``make book`` reruns only what a code or parameter change made stale, and a fresh
clone (where file times mean nothing) reuses the committed results. ``--force`` reruns.

Usage in a script::

    from _provenance import Provenance
    prov = Provenance("lambda_sweep", script=__file__, data=[ROBOT], params=vars(args))
    if prov.is_fresh() and not args.force:
        return 0
    ...                      # compute, write the CSV atomically
    prov.write_meta(extra={"rows": len(df)})
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import platform
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "data" / "results"


def files_digest(paths) -> str:
    h = hashlib.sha256()
    for p in sorted({pathlib.Path(p).resolve() for p in paths}):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def library_files() -> list[pathlib.Path]:
    """The cdprlib modules this process has imported (call after the script's imports).

    A result depends on the library code it ran, not on modules it never loaded (a
    change to cdprlib/design.py does not make the lambda sweep stale). Falls back to
    every module of the package when none is loaded yet.
    """
    import sys

    pkg = (ROOT / "cdprlib").resolve()
    files = set()
    for name, mod in list(sys.modules.items()):
        f = getattr(mod, "__file__", None)
        if (name == "cdprlib" or name.startswith("cdprlib.")) and f:
            p = pathlib.Path(f).resolve()
            if pkg in p.parents:
                files.add(p)
    return sorted(files) if files else sorted(pkg.rglob("*.py"))


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class Provenance:
    """Digest of a result's inputs, and its ``data/results/<name>.meta.json``."""

    def __init__(self, name: str, script, data=(), params=None, results_dir=RESULTS):
        self.name = name
        self.params = {k: v for k, v in (params or {}).items() if k not in ("force", "out")}
        self.meta_path = pathlib.Path(results_dir) / f"{name}.meta.json"
        files = library_files() + [pathlib.Path(script), pathlib.Path(__file__)] + [pathlib.Path(d) for d in data]
        h = hashlib.sha256(files_digest(files).encode())
        h.update(json.dumps(self.params, sort_keys=True, default=str).encode())
        self.digest = h.hexdigest()

    def is_fresh(self, outputs=()) -> bool:
        """True if the meta file records this digest and every output exists."""
        try:
            meta = json.loads(self.meta_path.read_text())
        except (OSError, ValueError):
            return False
        fresh = meta.get("input_digest") == self.digest and all(pathlib.Path(o).exists() for o in outputs)
        if fresh:
            print(f"{self.name}: up to date (inputs unchanged since {meta.get('finished', '?')})")
        return fresh

    def write_meta(self, extra=None) -> None:
        try:
            rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        except OSError:
            rev = ""
        meta = {
            "name": self.name,
            "input_digest": self.digest,
            "params": self.params,
            "git_revision": rev or None,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        meta.update(extra or {})
        atomic_write_text(self.meta_path, json.dumps(meta, indent=2, default=str) + "\n")

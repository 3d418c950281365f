"""Compare two versions of the results folder number by number.

    python experiments/compare_results.py OLD_DIR NEW_DIR [--rtol 1e-12] [--atol 0]
    python experiments/compare_results.py --git REV [--rtol 1e-12]   # data/results at REV against the work tree

Every CSV (by column, rows in order) and JSON file (by key path) present in both is
compared: numbers within ``rtol`` (relative to the larger magnitude) or ``atol``, text
exactly. Meta files (``*.meta.json``: provenance, timings, versions) and the timing
measurements (``bench_*``) are skipped, and so are columns and keys that are timings
(their names say so: ``time``, ``*_s``, ``*_ms``, ``seconds``, ``wall``). Prints one line
per file that differs, with its largest relative difference and where, and exits 1 when
any file differs (2 for bad arguments).

This is the check of a change that must leave every published number as it was.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import pathlib
import re
import subprocess
import sys
import tempfile

TIMING = re.compile(r"(^|_)(time|times|seconds|wall|elapsed|duration)($|_)|_s$|_ms$|^t_|_time_")
SKIP_FILES = re.compile(r"\.meta\.json$|^bench_")


def _number(text: str):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _close(a: float, b: float, rtol: float, atol: float) -> tuple[bool, float]:
    if math.isnan(a) and math.isnan(b):
        return True, 0.0
    if a == b:
        return True, 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return False, math.inf
    d = abs(a - b)
    rel = d / max(abs(a), abs(b))
    return (d <= atol or rel <= rtol), rel


def _compare_values(path: str, a, b, rtol, atol, out: list) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if TIMING.search(str(k)):
                continue
            if k not in a or k not in b:
                out.append((math.inf, f"{path}.{k}: only in {'new' if k in b else 'old'}"))
                continue
            _compare_values(f"{path}.{k}", a[k], b[k], rtol, atol, out)
        return
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append((math.inf, f"{path}: length {len(a)} -> {len(b)}"))
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _compare_values(f"{path}[{i}]", x, y, rtol, atol, out)
        return
    na = a if isinstance(a, (int, float)) and not isinstance(a, bool) else None
    nb = b if isinstance(b, (int, float)) and not isinstance(b, bool) else None
    if na is not None and nb is not None:
        ok, rel = _close(float(na), float(nb), rtol, atol)
        if not ok:
            out.append((rel, f"{path}: {a!r} -> {b!r} (rel {rel:.2e})"))
        return
    if a != b:
        out.append((math.inf, f"{path}: {str(a)[:80]!r} -> {str(b)[:80]!r}"))


def _compare_csv(text_a: str, text_b: str, rtol, atol, out: list) -> None:
    ra = list(csv.reader(io.StringIO(text_a)))
    rb = list(csv.reader(io.StringIO(text_b)))
    ra = [r for r in ra if r and not r[0].startswith("#")]
    rb = [r for r in rb if r and not r[0].startswith("#")]
    if not ra or not rb:
        if ra != rb:
            out.append((math.inf, "one file is empty"))
        return
    ha, hb = ra[0], rb[0]
    if ha != hb:
        out.append((math.inf, f"header {ha} -> {hb}"))
    if len(ra) != len(rb):
        out.append((math.inf, f"rows {len(ra) - 1} -> {len(rb) - 1}"))
    cols = [c for c in ha if c in hb and not TIMING.search(c)]
    ia = {c: ha.index(c) for c in cols}
    ib = {c: hb.index(c) for c in cols}
    for row, (x, y) in enumerate(zip(ra[1:], rb[1:]), start=1):
        for c in cols:
            u, v = x[ia[c]] if ia[c] < len(x) else "", y[ib[c]] if ib[c] < len(y) else ""
            if u == v:
                continue
            nu, nv = _number(u), _number(v)
            if nu is not None and nv is not None:
                ok, rel = _close(nu, nv, rtol, atol)
                if not ok:
                    out.append((rel, f"row {row} {c}: {u} -> {v} (rel {rel:.2e})"))
            elif u.strip().startswith(("{", "[")) and v.strip().startswith(("{", "[")):
                try:
                    _compare_values(f"row {row} {c}", json.loads(u), json.loads(v), rtol, atol, out)
                except json.JSONDecodeError:
                    out.append((math.inf, f"row {row} {c}: {u[:60]!r} -> {v[:60]!r}"))
            else:
                out.append((math.inf, f"row {row} {c}: {u[:60]!r} -> {v[:60]!r}"))


def compare_dirs(old: pathlib.Path, new: pathlib.Path, rtol: float, atol: float, verbose: int = 3) -> int:
    """Print the differences between the results folders ``old`` and ``new``; the number of files that differ."""
    names = sorted({p.relative_to(old).as_posix() for p in old.rglob("*") if p.is_file()}
                   | {p.relative_to(new).as_posix() for p in new.rglob("*") if p.is_file()})
    bad = 0
    for name in names:
        if SKIP_FILES.search(pathlib.PurePosixPath(name).name):
            continue
        a, b = old / name, new / name
        if not a.exists() or not b.exists():
            print(f"{name}: only in {'new' if b.exists() else 'old'}")
            bad += 1
            continue
        ta, tb = a.read_text(encoding="utf-8"), b.read_text(encoding="utf-8")
        if ta == tb:
            continue
        out: list = []
        if name.endswith(".csv"):
            _compare_csv(ta, tb, rtol, atol, out)
        elif name.endswith(".json"):
            _compare_values("", json.loads(ta), json.loads(tb), rtol, atol, out)
        else:
            out.append((math.inf, "text differs"))
        if out:
            bad += 1
            out.sort(key=lambda t: -t[0])
            print(f"{name}: {len(out)} difference(s); largest: {out[0][1]}")
            for _, line in out[1:verbose]:
                print(f"    {line}")
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?")
    ap.add_argument("new", nargs="?")
    ap.add_argument("--git", metavar="REV", help="compare data/results at REV with the work tree's")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--atol", type=float, default=0.0)
    ap.add_argument("--show", type=int, default=3, help="differences shown per file")
    args = ap.parse_args(argv)
    root = pathlib.Path(__file__).resolve().parents[1]
    if args.git:
        with tempfile.TemporaryDirectory() as tmp:
            archive = subprocess.run(["git", "-C", str(root), "archive", args.git, "data/results"],
                                     check=True, capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
            bad = compare_dirs(pathlib.Path(tmp) / "data" / "results", root / "data" / "results", args.rtol,
                               args.atol, args.show)
    elif args.old and args.new:
        bad = compare_dirs(pathlib.Path(args.old), pathlib.Path(args.new), args.rtol, args.atol, args.show)
    else:
        ap.error("give OLD_DIR NEW_DIR, or --git REV")
        return 2
    print("identical within the tolerance" if bad == 0 else f"{bad} file(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

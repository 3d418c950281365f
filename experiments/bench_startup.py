"""Benchmark of the ``cdpr`` command's startup: whole processes, wall clock. Not a test.

Run: ``python experiments/bench_startup.py [--repeat N] [--importtime-repeat M] [--write] [--blas-threads T]``

Each case is a whole process, timed from its start to its exit (``subprocess.run``, wall
clock; the median of ``--repeat`` runs, default 11, after one untimed run):

* ``help``: ``cdpr --help``;
* ``calibrate``: ``cdpr calibrate --robot data/robots/cablecon2019.toml --log LOG --json``, LOG a
  simulated lambda = 60 log of the paper robot (ideal measurements), made once into a
  temporary folder by ``cdpr simulate --robot data/robots/cablecon2019.toml --T0 40 40 40
  --Tm 80 80 80 --lambda 60 --out LOG``: the imports, the guess of Eq. (29) (its 400-start
  multi-start included), the solve, the evidence and the JSON;
* ``import``: ``python -c "import cdprlib"`` (the lazy namespace alone);
* ``python``: ``python -c pass``, the interpreter's own start, for reference.

``cdpr`` is the console script installed next to the interpreter (``python -m cdprlib``
when there is none; the meta file says which).

Bytecode: this environment sets ``PYTHONDONTWRITEBYTECODE=1``, so that cdprlib's own
modules would be compiled from source at every start (tens of milliseconds). The script
first runs ``python -m compileall -q cdprlib``, as ``pip install`` does for an installed
package, and says so; numpy's and scipy's bytecode comes with their installation.

The targets (medians, on this shared 2-core machine): ``calibrate`` within 0.6 s as a
whole process, ``help`` within 0.3 s. Where the time of a ``calibrate`` process goes:
``--importtime-repeat`` runs (default 5) under ``python -X importtime``: the imports'
self-times summed by package (numpy, scipy, cdprlib, tqdm; what a package imports counts
for it: the numpy modules scipy imports for scipy), the heaviest modules by
cumulative time, and the rest of the process (interpreter start, the guess, the solve,
the evidence) as the run's wall time less its imports; medians over the runs (importtime
itself slows the imports a little).

BLAS is pinned to one thread in the timed processes (as in bench_calibration.py) unless
``--blas-threads`` says otherwise. Machine caveat: 2 cores shared with other jobs; the
timings move by tens of percent from one moment to the next (the load average is
recorded).

Prints the medians and the breakdown; with ``--write`` also writes
data/results/bench_startup.csv (one row per case) and data/results/bench_startup.meta.json
(parameters, versions, the breakdown, the targets and whether they were met); the
Makefile makes them when missing and ``make bench-startup`` measures them again.
"""

from __future__ import annotations

import argparse
import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import csv  # noqa: E402
import datetime  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.studies import atomic_write_text, code_version  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
SIMULATE = ["simulate", "--robot", str(ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80", "--lambda", "60"]
TARGETS_S = {"calibrate": 0.6, "help": 0.3}
#: The groups of the import-time breakdown: top-level package names; every other module is "other".
GROUPS = ("numpy", "scipy", "cdprlib", "tqdm")
_IMPORTTIME = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")


def cdpr_command() -> list[str]:
    """How to start ``cdpr``: the console script next to the interpreter, else ``python -m cdprlib``."""
    script = pathlib.Path(sys.executable).with_name("cdpr")
    return [str(script)] if script.exists() else [sys.executable, "-m", "cdprlib"]


def run_once(cmd: list[str]) -> float:
    """Wall time of one whole process, s (its output discarded; a failure is an error)."""
    t = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT)
    dt = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr.decode()[-500:]}")
    return dt


def timed(name: str, cmd: list[str], repeat: int) -> dict:
    run_once(cmd)  # untimed: the file cache
    times = [run_once(cmd) for _ in range(repeat)]
    row = {"case": name, "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
           "repeats": repeat, "command": " ".join(os.path.relpath(c, ROOT) if c.startswith(str(ROOT)) else c
                                                  for c in cmd)}
    print(f"{name:10s} median {row['median_s'] * 1e3:7.1f} ms  (min {row['min_s'] * 1e3:7.1f}, "
          f"max {row['max_s'] * 1e3:7.1f}, {repeat} runs)", flush=True)
    return row


def importtime(cmd: list[str]) -> tuple[dict, dict, float, float]:
    """One run under -X importtime: ({group: s}, {module: cumulative s}, total import s, the run's wall s).

    Each module's self-time goes to a group (:data:`GROUPS`): whatever numpy, scipy or tqdm
    import counts for them (the numpy modules that scipy imports count for scipy); a module
    that cdprlib imports counts for its own package if it is one of the groups, else for
    cdprlib (the standard library it needs); the rest (the interpreter's site) is "other"."""
    argv = [sys.executable, "-X", "importtime", *cmd[1:]] if cmd[0] == sys.executable else \
        [sys.executable, "-X", "importtime", *cmd]
    t = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT, check=True)
    wall = time.perf_counter() - t
    rows = [(int(m[1]) * 1e-6, int(m[2]) * 1e-6, len(m[3]) // 2, m[4])
            for m in map(_IMPORTTIME.match, proc.stderr.splitlines()) if m]
    groups, cumulative, stack = dict.fromkeys(GROUPS + ("other",), 0.0), {}, []
    for self_s, cum_s, depth, name in reversed(rows):  # reversed: a module comes before what it imported
        del stack[depth:]
        top, parent = name.split(".")[0], stack[-1] if stack else None
        if parent in ("numpy", "scipy", "tqdm"):
            group = parent
        else:
            group = top if top in GROUPS else (parent or "other")
        stack.append(group)
        groups[group] += self_s
        cumulative[name] = cum_s
    return groups, cumulative, sum(groups.values()), wall


def breakdown(cmd: list[str], repeat: int) -> dict:
    """Medians over ``repeat`` runs of :func:`importtime`: the groups, the heaviest modules, the rest."""
    runs = [importtime(cmd) for _ in range(repeat)]
    groups = {g: statistics.median(r[0][g] for r in runs) for g in runs[0][0]}
    names = set.intersection(*(set(r[1]) for r in runs))
    heavy = sorted(((statistics.median(r[1][n] for r in runs), n) for n in names), reverse=True)[:15]
    return {"imports_by_package_s": groups, "imports_total_s": statistics.median(r[2] for r in runs),
            "process_s": statistics.median(r[3] for r in runs),
            "not_imports_s": statistics.median(r[3] - r[2] for r in runs),
            "heaviest_modules_cumulative_s": {n: t for t, n in heavy}, "runs": repeat}


def print_breakdown(b: dict) -> None:
    print(f"\nwhere a calibrate process goes (medians of {b['runs']} runs under -X importtime, which slows the "
          f"imports: process {b['process_s'] * 1e3:.0f} ms):")
    for g, t in sorted(b["imports_by_package_s"].items(), key=lambda kv: -kv[1]):
        print(f"  imports of {g:10s} {t * 1e3:7.1f} ms (with what it imports)")
    print(f"  imports, total      {b['imports_total_s'] * 1e3:7.1f} ms")
    print(f"  the rest            {b['not_imports_s'] * 1e3:7.1f} ms (interpreter start, the guess, the solve, "
          "the evidence, the JSON)")
    print("  heaviest modules (cumulative):")
    for n, t in b["heaviest_modules_cumulative_s"].items():
        print(f"    {t * 1e3:7.1f} ms  {n}")


def write(rows: list[dict], meta: dict, out: pathlib.Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out, buf.getvalue())
    atomic_write_text(out.with_suffix(".meta.json"), json.dumps(meta, indent=2) + "\n")
    print(f"wrote {out} and {out.with_suffix('.meta.json')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=11, help="timed runs per case (>= 5; the median is reported)")
    ap.add_argument("--importtime-repeat", type=int, default=5, help="runs under -X importtime (>= 1)")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads ('default' leaves the environment alone)")
    ap.add_argument("--write", action="store_true", help="write the CSV and the meta file (default: print only)")
    ap.add_argument("--out", default=str(ROOT / "data" / "results" / "bench_startup.csv"),
                    help="the CSV that --write writes (the meta file next to it)")
    args = ap.parse_args(argv)
    if args.repeat < 5 or args.importtime_repeat < 1:
        ap.error("--repeat must be >= 5 and --importtime-repeat >= 1")

    print("precompiling cdprlib (python -m compileall -q cdprlib, as pip install does; this environment sets "
          f"PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')!s})", flush=True)
    subprocess.run([sys.executable, "-m", "compileall", "-q", "cdprlib"], cwd=ROOT, check=True)
    cdpr = cdpr_command()
    with tempfile.TemporaryDirectory() as tmp:
        log = pathlib.Path(tmp) / "lambda60.csv"
        subprocess.run([*cdpr, *SIMULATE, "--out", str(log)], cwd=ROOT, check=True, stderr=subprocess.DEVNULL)
        calibrate = [*cdpr, "calibrate", "--robot", str(ROBOT), "--log", str(log), "--json"]
        rows = [timed("help", [*cdpr, "--help"], args.repeat),
                timed("calibrate", calibrate, args.repeat),
                timed("import", [sys.executable, "-c", "import cdprlib"], args.repeat),
                timed("python", [sys.executable, "-c", "pass"], args.repeat)]
        medians = {r["case"]: r["median_s"] for r in rows}
        detail = breakdown(calibrate, args.importtime_repeat)
    for r in rows:
        r["command"] = r["command"].replace(str(log), "LOG")
    print_breakdown(detail)
    met = {f"{case}_within_{t:g}s": bool(medians[case] <= t) for case, t in TARGETS_S.items()}
    print()
    for k, v in met.items():
        print(f"  {k:24s} {'ok' if v else 'MISSED'}")
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    print(f"  load average {load}")
    meta = {
        "script": "experiments/bench_startup.py",
        "command": " ".join([os.path.basename(sys.executable), "experiments/bench_startup.py", *(argv or sys.argv[1:])]),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "git_commit": code_version()["git"], "cdprlib": cdprlib.__version__,
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "load_average": load, "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "cdpr": "console script" if len(cdpr) == 1 else "python -m cdprlib",
        "bytecode": "cdprlib precompiled (python -m compileall -q cdprlib) before timing",
        "case": {"robot": "data/robots/cablecon2019.toml", "T0": [40.0] * 3, "Tm": [80.0] * 3, "lambda": 60,
                 "measurements": "ideal", "log": "cdpr " + " ".join(os.path.relpath(a, ROOT) if a == str(ROBOT)
                                                                 else a for a in SIMULATE) + " --out LOG"},
        "timing": "wall clock of whole processes (subprocess.run), medians after one untimed run",
        "medians_s": medians, "targets_s": TARGETS_S, "met": met, "calibrate_breakdown": detail,
        "machine_note": "2 cores shared with other jobs: timings move by tens of percent between runs",
    }
    if args.write:
        write(rows, meta, pathlib.Path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())

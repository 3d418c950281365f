"""Benchmark of the lab's 2025 IRMA4U runs: reading + detecting, and the 27-set calibration. Not a test.

Run: ``python experiments/bench_irma2025.py --data FOLDER [--repeat N] [--blas-threads N]`` (or
the folder in the environment variable ``IRMA4U_DATA``; ``make bench-irma2025 IRMA4U_DATA=FOLDER``).

The files are those of ``irma2025_accuracy`` (the public repository
fzoffoli/UACDPR_SelfCalibration at commit d6f1681a4f946dff3c00203bf0f95f9950878d4b, no license:
read, never copied); this script is not part of ``make results``, since they are not in the
repository. For each run with the author's workspace (``irma2025_author.RUNS``) it times, as
the median wall time of ``--repeat`` calls (default 7, at least 5) after one warm-up call:

* ``read+detect``: :func:`cdprlib.io.irma2025.read_irma_log_2025` of the log,
  :func:`~cdprlib.io.irma2025.read_targets` of its targets and
  :func:`~cdprlib.io.irma2025.run_log` (the detection of the equilibria, the measurement log);
* ``calibrate +inclinometer`` (the 27-set runs only): :func:`cdprlib.calibration.calibrate`
  with swivel, length and the inclinometer on the detected equilibria, the declared noise of
  ``irma2025_accuracy.NOISE``, the library's default guess; the whole call, the evidence
  (checks, uncertainty) included. Its target, :data:`TARGET_S`, is the one the chapter
  ``book/irma2025.md`` holds the library to.

BLAS is pinned to one thread unless ``--blas-threads`` says otherwise (experiments/_blas.py).

Writes ``data/results/bench_irma2025.json``: the rows (run, step, sets, median, min, max in
s, the repeat count) and the provenance (the sha256 of every input file, the source, the
command, the date, the git revision, the versions, the machine, the BLAS threads), and
prints a table.
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

import cdprlib  # noqa: E402
from cdprlib.calibration import calibrate  # noqa: E402
from cdprlib.io.irma2025 import read_irma_log_2025, read_irma_mat_robot, read_targets, run_log  # noqa: E402
from cdprlib.studies import atomic_write_text, code_version  # noqa: E402
from _provenance import RESULTS  # noqa: E402
import irma2025_author as author  # noqa: E402
from irma2025_accuracy import NOISE, SOURCE  # noqa: E402

#: The sensors of the timed calibration.
SENSORS = "swivel,length,inclinometer"
#: The target of a 27-set calibration with the inclinometer, evidence included (s).
TARGET_S = 1.0
OUT = RESULTS / "bench_irma2025.json"


def timed(fn, repeat: int) -> tuple[object, list[float]]:
    """(the last result, the wall times of ``repeat`` calls in s), after one warm-up call."""
    out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, times


def row(run: str, step: str, sets: int, times: list[float]) -> dict:
    """One row of the table: the median, min and max of ``times`` (s)."""
    return {"run": run, "step": step, "sets": sets, "median_s": float(np.median(times)),
            "min_s": float(min(times)), "max_s": float(max(times)), "repeat": len(times)}


def bench_run(data: pathlib.Path, robot, name: str, repeat: int) -> list[dict]:
    """The rows of one run (a name of ``irma2025_author.RUNS``)."""
    spec = author.run_spec(name)

    def read_detect():
        stream, _, _ = read_irma_log_2025(data / spec.log, robot)
        targets = read_targets(data / spec.targets, robot.n)
        return run_log(stream, targets=targets)

    (log, det), times = timed(read_detect, repeat)
    rows = [row(name, "read+detect", len(det.equilibria), times)]
    if spec.K == 27:
        res, times = timed(lambda: calibrate(robot, log, sensors=SENSORS, noise=NOISE), repeat)
        if not res.answered:
            raise RuntimeError(f"{name}: the calibration gave no answer ({res.checks_failed})")
        rows.append(row(name, "calibrate +inclinometer", len(det.equilibria), times))
    return rows


def provenance(files, args) -> dict:
    """Where the timings come from: inputs by content (their folder is the user's: the command
    says FOLDER), command, versions, machine."""
    return {
        "script": "experiments/bench_irma2025.py",
        "command": f"python experiments/bench_irma2025.py --data FOLDER --repeat {args.repeat} "
                   f"--blas-threads {args.blas_threads}",
        "source": SOURCE, "inputs": {f.name: author.sha256(f) for f in files},
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "git_commit": code_version()["git"],
        "cdprlib": cdprlib.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "timing": f"wall time (time.perf_counter), median of {args.repeat} calls after one warm-up",
        "noise": NOISE.to_json(), "sensors": SENSORS,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("IRMA4U_DATA"),
                    help="the folder of the lab's 2025 files (default: $IRMA4U_DATA)")
    ap.add_argument("--repeat", type=int, default=7, help="timed calls per step (at least 5; default 7)")
    ap.add_argument("--blas-threads", default="1", help="BLAS threads ('default' leaves the environment alone)")
    args = ap.parse_args(argv)
    if not args.data:
        ap.error("give the folder of the lab's 2025 files: --data FOLDER or IRMA4U_DATA=FOLDER")
    if args.repeat < 5:
        ap.error("--repeat must be at least 5")
    data = pathlib.Path(args.data)
    files = [author.robot_file(data)] + [data / f for name in author.RUNS
                                         for f in author.run_spec(name).files()[:2]]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        ap.error(f"{data}: missing {', '.join(missing)}")
    robot, _ = read_irma_mat_robot(files[0])
    rows = [r for name in author.RUNS for r in bench_run(data, robot, name, args.repeat)]
    cal = [r for r in rows if r["step"].startswith("calibrate")]
    met = {r["run"]: bool(r["median_s"] <= TARGET_S) for r in cal}
    doc = {"rows": rows, "target_calibrate_s": TARGET_S, "met": met,
           "provenance": provenance(files, args)}
    atomic_write_text(OUT, json.dumps(doc, indent=2) + "\n")
    print(f"{'run':16s} {'step':24s} {'sets':>4s} {'median s':>9s} {'min s':>8s} {'max s':>8s}")
    for r in rows:
        print(f"{r['run']:16s} {r['step']:24s} {r['sets']:4d} {r['median_s']:9.4f} {r['min_s']:8.4f} {r['max_s']:8.4f}")
    for run, ok in met.items():
        print(f"{run}: 27-set calibration with the inclinometer, target <= {TARGET_S:g} s: {'ok' if ok else 'MISSED'}")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

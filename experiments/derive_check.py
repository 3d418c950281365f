"""The check of Eqs. (23)-(28) as files for the book: derived forms and a verification table.

Runs :func:`cdprlib.symbolic.check.run_check` (what ``cdpr derive --check`` prints) and
writes into ``data/results/derive/`` (or ``--out DIR``):

* ``eq23.md`` ... ``eq28.md``, ``torque.md`` (the pulley's torque balance), ``index.md``:
  the derived forms as MyST Markdown with LaTeX, each ending with how it was verified
  (:func:`cdprlib.symbolic.check.write_latex`, what ``cdpr derive --check --latex DIR``
  writes);
* ``check.csv``: one row per equation, and one for the torque model (its "equation"
  ``Torque model``), columns equation, what, method, verified, seconds, detail (the
  sub-check lines joined by " | ");
* ``check.meta.json``: the inputs (fast or full check, seed), their digest
  (experiments/_provenance.py), the library version, the git revision and the total wall
  time.

When the inputs (this script, the library modules it imports, the parameters) are those
recorded in ``check.meta.json`` and every equation was verified, the script returns at
once and writes nothing (``--force`` reruns). The exit status is 1 if an equation is not
verified (the files are written anyway, so that the failure can be read; the next run
checks again). Run: ``python experiments/derive_check.py`` (about 27 s; ``--fast`` about
11 s).
"""

from __future__ import annotations

import argparse
import csv
import io
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402
from cdprlib.symbolic.check import SEED, format_results, result_name, run_check, write_latex  # noqa: E402

sys.path.insert(0, str(ROOT / "experiments"))
from _provenance import Provenance  # noqa: E402

COLUMNS = ("equation", "what", "method", "verified", "seconds", "detail")


#: the files written besides check.meta.json (write_latex's, then the table)
OUTPUTS = tuple(f"eq{k}.md" for k in range(23, 29)) + ("torque.md", "index.md", "check.csv")


def write_table(path: pathlib.Path, results) -> None:
    """check.csv: one row per CheckResult."""
    buf = io.StringIO(newline="")
    wr = csv.writer(buf)
    wr.writerow(COLUMNS)
    for r in results:
        wr.writerow([result_name(r), r.covers, r.method, r.verified, f"{r.seconds:.3f}",
                     " | ".join(r.detail.splitlines())])
    atomic_write_text(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "data" / "results" / "derive",
                    help="output directory (default data/results/derive)")
    ap.add_argument("--fast", action="store_true", help="the quick subset of the check (4 points)")
    ap.add_argument("--seed", type=int, default=SEED, help=f"seed of the random points (default {SEED})")
    ap.add_argument("--force", action="store_true", help="rerun even if the inputs are unchanged")
    args = ap.parse_args(argv)

    prov = Provenance("check", script=__file__, params={"fast": args.fast, "seed": args.seed},
                      results_dir=args.out)
    if (not args.force and prov.read_meta().get("all_verified")
            and prov.is_fresh([args.out / name for name in OUTPUTS])):
        return 0

    t0 = time.perf_counter()
    results = run_check(fast=args.fast, seed=args.seed)
    total = time.perf_counter() - t0
    print(format_results(results))

    args.out.mkdir(parents=True, exist_ok=True)
    written = write_latex(args.out, results)
    table = args.out / "check.csv"
    write_table(table, results)
    ok = all(r.verified for r in results)
    prov.write_meta(extra={
        "script": "experiments/derive_check.py",
        "cdprlib_version": cdprlib.__version__,
        "fast": args.fast,
        "seed": args.seed,
        "all_verified": ok,
        "seconds": round(total, 3),
        "files": [p.name for p in written] + [table.name],
    })
    print(f"{'all verified' if ok else 'FAILED'} in {total:.1f} s; wrote {table}, "
          f"{len(written)} Markdown files and check.meta.json into {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""``cdpr derive``: the symbolic derivation and check of Eqs. (23)-(28) and of the pulley torque model
(:mod:`cdprlib.symbolic`).

sympy and the symbolic subpackage are imported when the subcommand runs.
"""

from __future__ import annotations

import sys
import time

from .common import CLIError

__all__ = ["cmd_derive"]


def cmd_derive(args) -> int:
    """Check the paper's closed forms (exit 1 when one is not verified); with --latex, write them as LaTeX."""
    try:
        from ..symbolic import check as symcheck
    except ImportError as exc:  # pragma: no cover - the subpackage ships with cdprlib
        raise CLIError(f"the symbolic module is not available: {exc}") from exc
    if not args.latex:
        return int(symcheck.main_check(["--fast"] if args.fast else []))
    results = None
    if args.check:
        t0 = time.perf_counter()
        results = symcheck.run_check(fast=args.fast)
        print(symcheck.format_results(results))
        ok = all(r.verified for r in results)
        print(f"{'all verified' if ok else 'FAILED'} in {time.perf_counter() - t0:.1f} s")
    symcheck.write_latex(args.latex, results=results)
    print(f"cdpr derive: LaTeX written to {args.latex}", file=sys.stderr)
    return 0 if results is None or all(r.verified for r in results) else 1

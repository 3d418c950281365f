"""Pin the BLAS thread pools of a benchmark before numpy is imported.

Timings on this shared 2-core machine are only repeatable with one BLAS thread: with the
default pools, scipy's dense solves at lambda = 60 took anywhere from 3 to 50 s. A script
calls :func:`pin_blas` with its arguments before its first numpy import; its
``--blas-threads N`` option (``default`` leaves the environment alone) sets the count.
"""

from __future__ import annotations

import os


def pin_blas(argv) -> str:
    """Set OPENBLAS/OMP/MKL_NUM_THREADS from ``--blas-threads`` in ``argv`` (default 1)."""
    threads = "1"
    for i, a in enumerate(argv):
        if a == "--blas-threads" and i + 1 < len(argv):
            threads = argv[i + 1]
        elif a.startswith("--blas-threads="):
            threads = a.split("=", 1)[1]
    if threads != "default":
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = threads
    return threads

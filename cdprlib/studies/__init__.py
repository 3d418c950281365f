"""The study layer: running many seeded tasks (serially or on Dask) and the tasks cdprlib's studies run.

This subpackage is orchestration, kept apart from the numerics: no numeric module of
cdprlib imports it (a test checks it). It lives inside the installed package, not next
to ``experiments/``, because Dask workers import task functions by their qualified name:
on a remote cluster only an installed module can be imported, and the tests run the
runner and the tasks like any other part of the library.

* :mod:`cdprlib.studies.runner` - :func:`run_study`, :func:`collect`: seeded tasks, atomic
  resumable parts, Dask distributed (general job-running code, nothing CDPR-specific),
  built on :mod:`cdprlib.studies.store` (the study directory: task list, manifest, parts,
  lock) and :mod:`cdprlib.studies.execution` (seeds, chunks, this process or Dask);
* :mod:`cdprlib.studies.files` - the atomic file writer (defined in :mod:`cdprlib.io.files`)
  and the one reader of the code version (git revision), also used by the experiment scripts;
* :mod:`cdprlib.studies.tasks` - the task functions of the Monte Carlo, identifiability,
  pulley-orientation and convergence-basin studies: they parse a ``params`` dict, keep
  per-process caches and call the numeric modules;
* :mod:`cdprlib.studies.toy` - a toy study for the tests and as an example
  (``python -m cdprlib.studies``).
"""

from .files import TMP_PREFIX, atomic_write_text, code_version, git_revision
from .execution import MAX_CHUNK, THREAD_ENV, task_seed
from .runner import (
    StudyCodeChangedWarning,
    StudyResult,
    add_study_arguments,
    collect,
    failures,
    positive_int,
    run_study,
    study_options,
)
from .store import FORMAT, LOCK, MANIFEST, PARTS, TASKS, StudyError, StudyLockedError, StudyMismatchError

__all__ = [
    "FORMAT", "LOCK", "MANIFEST", "MAX_CHUNK", "PARTS", "TASKS", "THREAD_ENV", "TMP_PREFIX",
    "StudyError", "StudyMismatchError", "StudyLockedError", "StudyCodeChangedWarning", "StudyResult",
    "run_study", "collect", "failures", "task_seed", "add_study_arguments", "study_options", "positive_int",
    "atomic_write_text", "code_version", "git_revision",
]

"""Writing files so that none is ever lost: a temporary file in the same folder, then a rename.

Every file cdprlib writes (measurement logs, robot files, the truth of a simulation, the
study layer's results) goes through :func:`atomic_write_text` or, for several files that
belong together, :func:`atomic_write_texts`:

* the text is written to a hidden temporary file next to the target (``.tmp-<name>-<pid>-<random>``:
  :data:`TMP_PREFIX`; each process and call has its own), flushed and ``fsync``-ed, then
  renamed over the target with :func:`os.replace`, which is atomic on one file system: a
  reader, or the file after the process is killed at any moment, is the old file or the
  complete new one, never a mix or a truncated file (a killed process may leave its
  temporary file behind; readers skip the ``.tmp-`` prefix);
* the folder is ``fsync``-ed after the rename, so that the rename survives a power loss;
* a link is followed: the file it points to is replaced, the link stays; the permission
  bits of a file that is replaced are kept;
* on any error (``KeyboardInterrupt`` included) before the renames, the temporary files
  are removed and no target is touched.

Several files (:func:`atomic_write_texts`) are written both or neither as far as errors
go: every temporary file is written first, and only then are they renamed, one after the
other, holding an exclusive lock (``flock``, where the platform has it) on each target's
folder, so that two processes writing the same pair never leave one file of each. What
no rename can give: a process killed *between* two renames leaves the first target new
and the second old.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from pathlib import Path

try:  # POSIX; elsewhere the renames of atomic_write_texts are not serialized between processes
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["TMP_PREFIX", "atomic_write_text", "atomic_write_texts", "target_path", "temporary_name"]

#: Prefix of the hidden temporary files of :func:`atomic_write_text` (readers skip them).
TMP_PREFIX = ".tmp-"

#: The longest target name kept in a temporary file's name (file names are limited to 255 bytes).
_NAME_CHARS = 120


def temporary_name(path: str | os.PathLike) -> Path:
    """A fresh hidden temporary file name next to ``path``: ``.tmp-<name>-<pid>-<8 hex>``."""
    path = Path(path)
    return path.with_name(f"{TMP_PREFIX}{path.name[:_NAME_CHARS]}-{os.getpid()}-{os.urandom(4).hex()}")


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows, where directories cannot be opened
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def target_path(path: str | os.PathLike, make_parents: bool = False) -> Path:
    """The file that writing ``path`` replaces (links followed), checked before anything is written.

    Raises
    ------
    FileNotFoundError
        When its folder does not exist (unless ``make_parents``: then it is made).
    IsADirectoryError
        When ``path`` is a folder. Both name ``path`` as given.
    """
    given = os.fspath(path)
    real = Path(os.path.realpath(given))
    if make_parents:
        real.parent.mkdir(parents=True, exist_ok=True)
    if not real.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), given)
    if real.is_dir():
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), given)
    return real


def _write_temporary(tmp: Path, target: Path, text: str, given: str) -> None:
    """``text`` into ``tmp`` (UTF-8, ``\\n`` line ends), synced, with ``target``'s permission bits."""
    try:
        with open(str(tmp), "x", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))
    except OSError as exc:  # name the file asked for, not the temporary one
        if exc.errno is None or exc.filename not in (str(tmp), tmp):
            raise
        raise type(exc)(exc.errno, exc.strerror, given) from None


@contextlib.contextmanager
def _folders_locked(folders):
    """An exclusive ``flock`` on each folder (in a fixed order: no deadlock), released at exit."""
    fds = []
    try:
        for folder in sorted(set(folders)) if fcntl is not None else ():
            fd = os.open(folder, os.O_RDONLY)
            fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in reversed(fds):
            os.close(fd)  # closing releases the lock


def atomic_write_texts(files, *, make_parents: bool = True) -> None:
    """Write several text files (UTF-8) atomically, both or neither (see the module docstring).

    Parameters
    ----------
    files : mapping or iterable of (path, text)
        The files and their contents, renamed in this order.
    make_parents : bool
        Make missing parent folders (default); with False a missing folder is a
        ``FileNotFoundError`` naming the path, before anything is written.

    Raises
    ------
    OSError
        When a target's folder is missing or not writable, or a target is a folder; no
        target is then touched and no temporary file is left.
    """
    items = list(files.items() if hasattr(files, "items") else files)
    targets = [target_path(p, make_parents) for p, _ in items]
    if len({str(t) for t in targets}) != len(targets):
        raise ValueError(f"the same file twice among {[os.fspath(p) for p, _ in items]}")
    staged = []
    try:
        for (given, text), target in zip(items, targets):
            staged.append(temporary_name(target))
            _write_temporary(staged[-1], target, text, os.fspath(given))
        with _folders_locked(t.parent for t in targets) if len(targets) > 1 else contextlib.nullcontext():
            for tmp, target in zip(staged, targets):
                os.replace(tmp, target)
    except BaseException:
        for tmp in staged:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise
    for folder in dict.fromkeys(t.parent for t in targets):
        _fsync_dir(folder)


def atomic_write_text(path: str | os.PathLike, text: str, *, make_parents: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: readers see the old file or the new one.

    The text goes to a hidden ``.tmp-*`` file in the same folder, which is flushed,
    ``fsync``-ed and renamed over ``path`` with :func:`os.replace`; the folder is then
    ``fsync``-ed so that the rename survives a power loss. On any error (including
    ``KeyboardInterrupt``) the temporary file is removed. ``make_parents``: make missing
    parent folders (default), else a missing folder is a ``FileNotFoundError``.
    """
    atomic_write_texts([(path, text)], make_parents=make_parents)

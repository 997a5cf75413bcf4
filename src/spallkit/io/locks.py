"""Locks on output destinations, and a final rename that never clobbers another run's output.

Two runs writing the same output both "succeeded", the later silently replacing the
earlier. Now every output goes through two steps:

* :func:`claim` takes an exclusive lock on the destination (``fcntl.flock`` on a hidden
  lock file beside it, ``.NAME.lock``: the operating system releases it when the process
  ends, even on ``kill -9``, so a lock is never stale) and notes what is there now (the
  file's identity, or nothing). A second run that claims the same destination is refused
  at once, in one line. Commands claim their outputs when they check them, before any work
  (:func:`spallkit.io.outputs.check_output_file`,
  :func:`~spallkit.io.outputs.check_output_folder`).
* :func:`place` moves a finished temporary file onto the destination only if the
  destination is still what the claim found: a file that another process made or replaced
  meanwhile is kept, and this run's output is dropped with an error. A new file is put in
  place with ``os.link``, which fails if the name exists (the standard library has no
  rename that refuses to replace), so even a writer that takes no lock is never clobbered.

Where ``fcntl`` is missing (Windows) there is no lock, but the check of :func:`place` holds.
"""

from __future__ import annotations

import contextlib
import errno
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import SpallkitError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


@dataclass
class _Claim:
    fd: int | None  # the open, locked lock file (None: no locking here)
    lock: Path
    found: tuple | None  # identity of what was at the destination when claimed


_claims: dict[Path, _Claim] = {}


def _key(path: str | Path) -> Path:
    return Path(os.path.abspath(path))


def identity(path: str | Path) -> tuple | None:
    """``(device, inode, size, mtime_ns)`` of the file at ``path``, or None if there is
    none: two different files, or one file rewritten, never have the same identity."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def lock_path(path: str | Path) -> Path:
    """The lock file of the destination ``path``: ``.NAME.lock`` beside it."""
    key = _key(path)
    return key.parent / f".{key.name}.lock"


def claim(path: str | Path) -> None:
    """Lock the destination ``path`` for this process and note what is there now.

    Claiming a destination this process already holds does nothing. A folder that does
    not exist or cannot be written takes no lock: the write itself will say why.

    Raises
    ------
    SpallkitError
        Another process holds the destination (one line, with its process id).
    """
    key = _key(path)
    if key in _claims:
        return
    lock = lock_path(key)
    _claims[key] = _Claim(_lock(lock, key), lock, identity(key))


def _lock(lock: Path, target: Path) -> int | None:
    if fcntl is None:
        return None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _holder(fd)
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                return None  # a file system without locks: the identity check remains
            raise SpallkitError(f"{target} is being written by another run{holder}; wait "
                                "for it to end, or choose another destination") from None
        # the last holder removes the lock file on release: if it did so between our open
        # and our lock, ours is a removed file that locks nothing; take the new one
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except OSError:
            same = False
        if same:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError, ValueError):
        pid = int(os.pread(fd, 32, 0).decode().strip())
        return f" (process {pid})"
    return ""


def claimed(path: str | Path) -> tuple | None:
    """What was at ``path`` when it was claimed (``identity``), claiming it now if it is
    not yet."""
    claim(path)
    return _claims[_key(path)].found


def place(tmp: str | Path, path: str | Path, *, expected: tuple | None) -> None:
    """Move the finished file ``tmp`` onto ``path`` if ``path`` holds no file or still
    ``expected`` (its identity when claimed; None: there was none).

    Raises
    ------
    SpallkitError
        ``path`` was made or replaced by another process meanwhile; it is left as it is.
    OSError
        The move itself failed.
    """
    def refuse() -> SpallkitError:
        return SpallkitError(f"{path} was written by another process while this run worked; "
                             "it is kept, and this run's output was dropped: choose another "
                             "destination, or run again")

    now = identity(path)
    if now is not None and now != expected:
        raise refuse()
    if now is not None:  # the file that was there when claimed (with --force): replaced
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)  # fails if the name exists: never replaces
    except FileExistsError:
        raise refuse() from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV,
                             errno.EMLINK, errno.ENOSYS):
            raise
        os.replace(tmp, path)  # no hard links here: the check above must do
        return
    os.unlink(tmp)


def release(path: str | Path) -> None:
    """Unlock the destination ``path`` (if this process holds it) and remove its lock file."""
    c = _claims.pop(_key(path), None)
    if c is None or c.fd is None:
        return
    with contextlib.suppress(OSError):
        os.unlink(c.lock)  # while still locked: see _lock for the race this leaves
    os.close(c.fd)


def release_all() -> None:
    """Unlock every destination this process holds (the command line, at its end)."""
    for key in list(_claims):
        release(key)

"""Writing outputs safely: destinations checked first, free space, atomic locked files.

Three rules, for every output of every command (the writers of :mod:`.writers` and the
applications' own files follow them through :func:`atomic_write`):

* **Check before work.** :func:`check_output_file` and :func:`check_output_folder` refuse a
  destination that cannot be written (missing or read-only folder, a folder where a file is
  wanted, an existing file without ``--force``) before anything is computed, by creating
  and removing a probe file there: the only test that also holds for read-only mounts,
  network file systems and root. They claim the destination (:mod:`.locks`), and
  :func:`check_free_space` refuses an output its file system cannot hold.
* **Atomic.** :func:`atomic_write` writes to a hidden temporary file beside the target and
  renames it onto the target only when complete, so an interrupted run never leaves a
  half-written output. The temporary file's name carries this host and process id, so that
  one left behind by a killed run (``kill -9``) is recognised as stale by the next write to
  the same target and removed (:data:`removed_stale` lists them for the command line).
* **Interruptible.** C libraries (HDF5 under netCDF) must not be interrupted half-way: an
  interrupt there can leave their locks held and hang the process. The netCDF writers
  therefore hold Ctrl-C (:func:`held_interrupts`) while the library runs and act on it
  between variables, so an interrupt ends the write within one variable's time.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import signal
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from ..errors import SpallkitError
from .locks import claim, claimed, place, release

#: Stale temporary files removed by :func:`atomic_write` in this process (for a note).
removed_stale: list[Path] = []

#: A temporary file this old is stale whoever wrote it (a write keeps its file fresh).
STALE_AGE_S = 3600.0

_HOST = re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:12] or "host"


# --- destinations ------------------------------------------------------------------------

def _probe(folder: Path) -> str | None:
    """None if a file can be created in ``folder``, else the reason."""
    try:
        fd, name = tempfile.mkstemp(prefix=".spallkit-probe.", dir=folder)
    except OSError as exc:
        return disk_full(folder, exc) or exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def check_output_file(path: str | Path, *, force: bool = False, option: str = "--out",
                      suffixes: tuple[str, ...] | None = None) -> Path:
    """Refuse, before any work, an output file that could not be written.

    Parameters
    ----------
    path : str or Path
        The file a command will write.
    force : bool
        Allow replacing an existing file.
    option : str
        The option that named it, for the message (``--out``, ``--plot``).
    suffixes : tuple of str, optional
        Allowed suffixes, lower case with the dot (``(".csv", ".nc")``).

    Returns
    -------
    Path

    Raises
    ------
    SpallkitError
        One line naming the problem and what to do.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> check_output_file(folder / "x.csv", suffixes=(".csv",)).name
    'x.csv'
    >>> check_output_file(folder / "missing" / "x.csv")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    spallkit.errors.SpallkitError: cannot write ...x.csv: folder ...missing does not exist; ...
    """
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise SpallkitError(f"{option} {path}: the suffix must be {either(suffixes)}")
    if path.is_dir():
        raise SpallkitError(f"{option} {path} is a folder; give a file name in it, e.g. "
                            f"{path / ('out' + (suffixes[0] if suffixes else ''))}")
    if path.exists() and not force:
        raise SpallkitError(f"{path} exists; pass --force to overwrite it")
    folder = path.parent
    if not folder.exists():
        raise SpallkitError(f"cannot write {path}: folder {folder} does not exist; create it "
                            "first or choose another " + option)
    if not folder.is_dir():
        raise SpallkitError(f"cannot write {path}: {folder} is a file, not a folder")
    reason = _probe(folder)
    if reason is not None:
        raise SpallkitError(f"cannot write {path}: folder {folder} is not writable "
                            f"({reason}); choose another {option}")
    claim(path)  # locked for this run: a second run writing it is refused now
    return path


def check_output_folder(path: str | Path, *, option: str = "--out") -> Path:
    """Refuse, before any work, an output folder that could not be created or written.

    A folder that does not exist yet is fine if its nearest existing parent is a writable
    folder. Whether an existing folder's content may be replaced is the caller's business.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SpallkitError(f"{option} {path} is a file, not a folder; choose a folder name")
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise SpallkitError(f"cannot create {path}: {probe} is a file, not a folder")
    reason = _probe(probe)
    if reason is not None:
        raise SpallkitError(f"cannot write in {probe} ({reason}); choose another {option}")
    claim(path)  # locked for this run: a second run writing into it is refused now
    return path


def check_free_space(path: str | Path, n_bytes: float, *, what: str,
                     error: type[Exception] = SpallkitError) -> None:
    """Refuse, before any work, an output of about ``n_bytes`` at ``path`` (a file or a
    folder, which need not exist yet) that its file system cannot hold."""
    folder = _existing(Path(path))
    free = free_bytes(folder)
    if free is not None and n_bytes > free:
        raise error(f"{what} needs about {format_size(n_bytes)} but {folder} has "
                    f"{format_size(free)} free; free some space or write elsewhere")


def _existing(path: Path) -> Path:
    """``path`` if it is a folder, else its nearest existing parent folder."""
    folder = path if path.is_dir() else path.parent
    while not folder.is_dir() and folder.parent != folder:
        folder = folder.parent
    return folder


def free_bytes(folder: str | Path) -> int | None:
    """Bytes an unprivileged user may still write in ``folder``'s file system, or None
    if unknown (``os.statvfs``: blocks available times the fragment size)."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):  # AttributeError: no statvfs (Windows)
        return None
    return st.f_bavail * st.f_frsize


#: a write that fails with less than this free on its disk failed for want of space,
#: whatever the library said (netCDF/HDF5 reports a full disk as "Permission denied")
DISK_FULL_BYTES = 1 << 20


def disk_full(folder: str | Path, exc: BaseException) -> str | None:
    """The words for a write in ``folder`` that failed with ``exc`` because the disk is
    full (``ENOSPC``/``EDQUOT``, or almost no space left), else None."""
    free = free_bytes(_existing(Path(folder)))
    if getattr(exc, "errno", None) not in (errno.ENOSPC, errno.EDQUOT) and (
            free is None or free >= DISK_FULL_BYTES):
        return None
    left = "" if free is None else f", {format_size(free)} free"
    return f"disk full ({_existing(Path(folder))}{left}); free some space or write elsewhere"


def either(words: tuple[str, ...] | list[str]) -> str:
    """``"a, b or c"``.

    >>> either((".png", ".svg", ".pdf"))
    '.png, .svg or .pdf'
    """
    words = list(words)
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def format_size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000.0:
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} TB"


# --- atomic writes, stale temporaries ------------------------------------------------------

def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def remove_stale(path: Path) -> list[Path]:
    """Remove the temporary files of ``path`` left by runs that were killed: those of a dead
    process on this host, and any older than :data:`STALE_AGE_S`. Returns them."""
    folder = path.parent if str(path.parent) else Path(".")
    mine = re.compile(re.escape(f".{path.name}.") + r"(?P<host>[A-Za-z0-9]+)-(?P<pid>\d+)-")
    gone = []
    try:
        found = list(folder.glob(f".{glob_escape(path.name)}.*.part"))
    except OSError:
        return gone
    now = time.time()
    for tmp in found:
        m = mine.match(tmp.name)
        try:
            old = now - tmp.stat().st_mtime > STALE_AGE_S
        except OSError:
            continue
        dead = m is not None and m["host"] == _HOST and not _alive(int(m["pid"]))
        if dead or old:
            with contextlib.suppress(OSError):
                tmp.unlink()
                gone.append(tmp)
    removed_stale.extend(gone)
    return gone


def glob_escape(name: str) -> str:
    """``name`` with glob metacharacters escaped."""
    return re.sub(r"([*?\[])", r"[\1]", name)


@contextlib.contextmanager
def atomic_write(path: str | Path, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    On any exception (an interrupt included) the temporary file is removed and ``path`` is
    left as it was. Stale temporary files of ``path`` from killed runs are removed first.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise SpallkitError(f"{path} exists; pass --force to overwrite it")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SpallkitError(f"cannot write {path}: folder {folder} does not exist")
    expected = claimed(path)  # what may be replaced: what was there when the run began
    try:
        remove_stale(path)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_HOST}-{os.getpid()}-",
                                       suffix=".part", dir=folder)
        except OSError as exc:
            raise SpallkitError(f"cannot write {path}: "
                                f"{disk_full(folder, exc) or exc.strerror or exc}") from None
        os.close(fd)
        tmp_path = Path(tmp)
        try:
            yield tmp_path
            # mkstemp makes the file private (0600); give it the permissions of a normal file
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp_path, 0o666 & ~umask)
            place(tmp_path, path, expected=expected)  # never over another run's output
        except (OSError, RuntimeError) as exc:  # RuntimeError: netCDF's "HDF error"
            if isinstance(exc, SpallkitError):
                raise
            full = disk_full(folder, exc)
            if full is None and not isinstance(exc, OSError):
                raise
            raise SpallkitError(f"cannot write {path}: {full or exc.strerror or exc}"
                                ) from None
        finally:
            if tmp_path.exists():
                tmp_path.unlink()
    finally:
        release(path)


# --- interrupts around C libraries ---------------------------------------------------------

@contextlib.contextmanager
def held_interrupts() -> Iterator[Callable[[], None]]:
    """Hold SIGINT and SIGTERM while a C library runs; yield ``check()``, which acts on a
    held signal at a safe point. A signal still held at the end is delivered then.

    Outside the main thread (where Python delivers signals anyway) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    held: list[int] = []
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def hold(signum, frame) -> None:
        held.append(signum)

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)

    def check() -> None:
        if held:
            restore()
            signal.raise_signal(held.pop(0))  # the usual handler acts on it (raises)

    for s in old:
        signal.signal(s, hold)
    try:
        yield check
    finally:
        restore()
    if held:
        signal.raise_signal(held[0])

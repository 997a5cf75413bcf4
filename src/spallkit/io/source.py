"""Is a path a recording file that can be read? One line saying why not, if it is not.

Only regular files are read. A device (``/dev/zero``, ``/dev/urandom``) never ends, a
named pipe blocks until someone writes to it, and the binary formats' libraries seek in
their files: these are refused before a single byte is read, so nothing is read from a
file that is not a regular one.

Examples
--------
>>> check_recording_path("/dev/zero")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
spallkit.errors.SignalError: /dev/zero: a character device, not a recording file; ...
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from ..errors import SignalError
from .textfiles import special_kind


def check_recording_path(path: str | Path, *, suffixes: str = "") -> Path:
    """``path`` if it is a regular, readable file; else a :class:`SignalError` that gives
    the real reason (missing, a broken or looping link, a folder, a device, a pipe, no
    permission). ``suffixes`` lists the formats, for the message about a folder."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if path.is_symlink():
            raise SignalError(f"{path}: a symbolic link to {os.readlink(path)}, which does "
                              "not exist") from None
        raise SignalError(f"{path}: no such file") from None
    except NotADirectoryError:
        raise SignalError(f"{path}: no such file (a folder on its path is a file)") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise SignalError(f"{path}: a symbolic link loop (the links lead back to "
                              "themselves); point it at a recording file") from None
        raise SignalError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        hint = f" ({suffixes})" if suffixes else ""
        raise SignalError(f"{path} is a folder; give a recording file{hint}")
    kind = special_kind(st.st_mode)
    if kind is not None:
        raise SignalError(f"{path}: {kind}, not a recording file; save the recording to "
                          "a file and give that")
    if not os.access(path, os.R_OK):
        raise SignalError(f"{path}: cannot read it (permission denied)")
    return path

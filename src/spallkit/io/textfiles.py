"""Reading the small text files a user writes (case and sweep files): their bytes
decoded as people save them, TOML parsed with one-line errors, and the names of the files
that are not files (a pipe, a device), for every reader's messages."""

from __future__ import annotations

import stat
from pathlib import Path

from ..errors import SpallkitError
from .outputs import format_size

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISSOCK, "a socket"))


def special_kind(mode: int) -> str | None:
    """What a file that is not a regular file or a folder is (``os.stat().st_mode``), for
    messages: ``"a named pipe (FIFO)"``, ``"a character device"``, ...; None for a regular file
    or a folder (both read or refused elsewhere)."""
    return next((kind for test, kind in _KINDS if test(mode)), None)


def parse_toml(text: str, path: str | Path, *, error: type[Exception] = SpallkitError
               ) -> dict:
    """``tomllib.loads(text)``, or one line ``error`` naming ``path`` and why not: invalid
    TOML, or arrays and tables nested too deeply for the parser (its recursion runs out).

    >>> parse_toml("x = " + "[" * 5000, "deep.toml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    spallkit.errors.SpallkitError: deep.toml: not valid TOML (arrays or tables nested ...
    """
    import tomllib

    from ..validation import one_line

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(one_line(f"{path}: not valid TOML ({exc})")) from None
    except RecursionError:
        raise error(f"{path}: not valid TOML (arrays or tables nested too deeply to read); "
                    "is it the right file?") from None

_BOMS = ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe", "utf-16"), (b"\xfe\xff", "utf-16"))


def read_text(path: str | Path, *, what: str, error: type[Exception] = SpallkitError,
              max_bytes: int = 1_000_000, example: str = "") -> str:
    """The text of a small UTF-8 input file (case or sweep file), or one line saying why not.

    UTF-8 with or without a byte-order mark and UTF-16 with one (as Windows editors save)
    are read. A file that is missing, a folder, unreadable, larger than ``max_bytes``,
    binary, or not UTF-8 raises ``error`` naming the place of the first bad byte.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "case.toml"
    >>> _ = p.write_bytes("# Prüfstand\\nx = 1\\n".encode("latin-1"))
    >>> read_text(p, what="case file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    spallkit.errors.SpallkitError: ...case.toml: line 1, column 5: byte 0xfc is not UTF-8 (...
    """
    path = Path(path)
    hint = f" such as {example}" if example else ""
    too_large = (f"is far too large for a {what} (a small TOML text file); is it the right "
                 "file?")
    try:
        mode = path.stat().st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError
        if not stat.S_ISREG(mode):  # checked before opening: a FIFO would block forever
            raise error(f"{path} is {special_kind(mode) or 'not a regular file'}, "
                        f"not a file; give the path of a {what}{hint}")
        with open(path, "rb") as fh:  # at most max_bytes + 1: the size may lie (/proc)
            raw = fh.read(max_bytes + 1)
        if len(raw) > max_bytes:
            raise error(f"{path}: more than {format_size(max_bytes)} {too_large}")
    except FileNotFoundError:
        raise error(f"{path}: no such file; give the path of a {what}{hint}") from None
    except IsADirectoryError:
        raise error(f"{path} is a folder; give the path of a {what}{hint}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read it ({exc.strerror or exc})") from None
    for bom, codec in _BOMS:
        if raw.startswith(bom):
            try:
                return raw.decode(codec)
            except UnicodeDecodeError:
                break
    if b"\0" in raw:
        raise error(f"{path}: a binary file, not a {what} (TOML text); is it the right file?")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        byte = raw[exc.start]
        guess = bytes([byte]).decode("cp1252", errors="replace")
        raise error(f"{path}: line {line}, column {column}: byte 0x{byte:02x} is not UTF-8 "
                    f"(a Windows/Latin-1 {guess!r}?); save the file as UTF-8") from None

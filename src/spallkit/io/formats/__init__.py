"""The one registry of recording formats, shared by every command.

Each :class:`Format` declares its name, its suffixes, the signatures its content starts
with and its reader (a function from a path to :class:`Columns`). A file is recognised by
its content (its first bytes), not only by its name, and a name that promises another
format than the content is refused: a renamed file is the commonest way for a recording
not to be what it seems. A suffix may belong to several formats (``.mat``: MATLAB v4 to v7
or v7.3); the content picks one.

Examples
--------
>>> [f.key for f in formats_for(".mat")]
['mat', 'mat73']
>>> ".wav" in SUFFIXES and ".csv" in SUFFIXES
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ...errors import SignalError
from . import matlab, mdf, netcdf, numpy_files, parquet, tdms, text, uff, wav
from ._base import Columns

__all__ = ["FORMATS", "SUFFIXES", "Columns", "Format", "format_of", "formats_for",
           "read_columns", "suffix_list"]

HDF5 = b"\x89HDF\r\n\x1a\n"
#: content that several formats share, named once (for messages)
_SHARED = {HDF5: "an HDF5 file (netCDF-4 or MATLAB v7.3)"}
#: bytes read to recognise a file (MATLAB v7.3 puts HDF5 after a 512-byte header)
HEAD_BYTES = 1024


@dataclass(frozen=True)
class Format:
    """One recording format: how it is recognised and read.

    ``magic`` holds ``(offset, bytes)`` signatures, any of which recognises the content;
    ``sniff`` (where given) recognises it instead from the first :data:`HEAD_BYTES`;
    ``bare`` formats have no signature and are read from any binary content under their
    suffix (MATLAB v4). ``library`` names the package that reads it, for the README and
    for the message when it is missing.
    """

    key: str
    name: str
    suffixes: tuple[str, ...]
    reader: Callable[[Path], Columns]
    magic: tuple[tuple[int, bytes], ...] = ()
    sniff: Callable[[bytes], bool] | None = None
    bare: bool = False
    library: str = ""

    def recognises(self, head: bytes) -> bool:
        """Does content starting with ``head`` belong to this format?"""
        if self.sniff is not None:
            return self.sniff(head)
        return any(head[at:at + len(sig)] == sig for at, sig in self.magic)


def _is_text(head: bytes) -> bool:
    """Text has no control bytes but tab, line breaks and form feed (any encoding)."""
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):  # UTF-16 has NULs: its mark says text
        return True
    return not any(b < 32 and b not in (9, 10, 12, 13) for b in head[:512])


FORMATS: tuple[Format, ...] = (
    Format("text", "a text table", (".csv", ".txt", ".dat", ".tsv"), text.read,
           sniff=_is_text, library="numpy.loadtxt"),
    Format("wav", "a WAV file", (".wav",), wav.read, magic=((0, b"RIFF"), (0, b"RF64")),
           library="scipy.io.wavfile"),
    Format("npy", "a NumPy .npy file", (".npy",), numpy_files.read_npy,
           magic=((0, b"\x93NUMPY"),), library="numpy"),
    Format("npz", "a NumPy .npz archive", (".npz",), numpy_files.read_npz,
           magic=((0, b"PK\x03\x04"),), library="numpy"),
    Format("mat", "a MATLAB file", (".mat",), matlab.read, magic=((0, b"MATLAB 5.0"),),
           bare=True, library="scipy.io.loadmat"),
    Format("mat73", "a MATLAB v7.3 file", (".mat",), matlab.read_v73,
           magic=((0, b"MATLAB 7.3"), (0, HDF5)), library="h5py"),
    Format("nc", "a netCDF file", (".nc", ".netcdf", ".nc4", ".cdf"), netcdf.read,
           magic=((0, b"CDF\x01"), (0, b"CDF\x02"), (0, b"CDF\x05"), (0, HDF5)),
           library="xarray (netCDF4)"),
    Format("tdms", "a TDMS file", (".tdms",), tdms.read, magic=((0, b"TDSm"),),
           library="npTDMS"),
    Format("uff", "a UFF file", (".uff", ".unv"), uff.read, sniff=uff.sniff, library="pyuff"),
    Format("mdf", "an MDF file", (".mf4", ".mdf", ".mf3", ".dat"), mdf.read,
           magic=((0, b"MDF     "), (0, b"UnFinMF ")), library="asammdf"),
    Format("parquet", "a Parquet file", (".parquet", ".pq"), parquet.read,
           magic=((0, b"PAR1"),), library="pyarrow"),
)

#: the order in which content is recognised: signatures first, text (what is left) last
_DETECTION = sorted(FORMATS, key=lambda f: (not f.magic, f.sniff is _is_text))
#: every suffix of a recording, in the registry's order
SUFFIXES: tuple[str, ...] = tuple(dict.fromkeys(s for f in FORMATS for s in f.suffixes))


def suffix_list() -> str:
    """The suffixes of recordings, for messages: ``".wav, .npy, ... or .tsv"``."""
    return ", ".join(SUFFIXES[:-1]) + " or " + SUFFIXES[-1]


def formats_for(suffix: str) -> list[Format]:
    """The formats a file named ``*suffix`` may hold (any case)."""
    return [f for f in FORMATS if suffix.lower() in f.suffixes]


def _content_name(head: bytes, fmt: Format | None) -> str:
    for sig, name in _SHARED.items():
        if head.startswith(sig):
            return name
    return fmt.name if fmt is not None else "a binary file"


def format_of(path: Path) -> Format:
    """The format of ``path`` by its content, checked against its suffix."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(HEAD_BYTES)
    except OSError as exc:
        raise SignalError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    named = formats_for(path.suffix)
    # the formats the name promises first: HDF5 is netCDF-4 under .nc, MATLAB under .mat
    content = next((f for f in [*named, *_DETECTION] if f.recognises(head)), None)
    if not named:
        hint = f" (it looks like {_content_name(head, content)})" if content else ""
        raise SignalError(f"{path}: unknown format {path.suffix!r}{hint}; use "
                          f"{suffix_list()}")
    if content in named:
        return content
    bare = next((f for f in named if f.bare), None)
    if bare is not None and content is None:  # MATLAB v4 files have no text header
        return bare
    if not head:
        raise SignalError(f"{path}: the file is empty")
    raise SignalError(f"{path}: named like {named[0].name} but its content is "
                      f"{_content_name(head, content)}; rename it or export it again")


def read_columns(path: Path) -> Columns:
    """Read any registered recording into :class:`Columns`."""
    fmt = format_of(path)
    try:
        cols = fmt.reader(path)
    except MemoryError:
        raise SignalError(f"{path}: too large to read into memory ({_size(path)}); cut the "
                          "record into shorter ones") from None
    cols.format = fmt.key
    return cols


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"

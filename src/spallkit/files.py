"""Writing results: destinations checked first, atomic files, CSV signals, labelled netCDF.

Three rules, for every output of every command:

* **Check before work.** :func:`check_output_file` and :func:`check_output_folder` refuse a
  destination that cannot be written (missing or read-only folder, a folder where a file is
  wanted, an existing file without ``--force``) before anything is computed, by creating
  and removing a probe file there: the only test that also holds for read-only mounts,
  network file systems and root.
* **Atomic.** :func:`atomic_write` writes to a hidden temporary file beside the target and
  renames it onto the target only when complete, so an interrupted run never leaves a
  half-written output. The temporary file's name carries this host and process id, so that
  one left behind by a killed run (``kill -9``) is recognised as stale by the next write to
  the same target and removed (:data:`removed_stale` lists them for the command line).
* **Interruptible.** C libraries (HDF5 under netCDF) must not be interrupted half-way: an
  interrupt there can leave their locks held and hang the process. :func:`write_netcdf`
  therefore holds Ctrl-C (:func:`held_interrupts`) while the library runs and acts on it
  between variables, so an interrupt ends the write within one variable's time.

netCDF outputs follow the CF conventions (:func:`cf_attributes`): every variable has
``long_name`` and ``units``, ``time_s`` has ``standard_name = "time"``.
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
from typing import TYPE_CHECKING

import numpy as np

from .errors import SpallkitError
from .filelock import claim, claimed, place, release

if TYPE_CHECKING:  # xarray costs ~0.25 s to import; only netCDF writers need it
    import xarray as xr

#: Stale temporary files removed by :func:`atomic_write` in this process (for a note).
removed_stale: list[Path] = []

#: A temporary file this old is stale whoever wrote it (a write keeps its file fresh).
STALE_AGE_S = 3600.0

_HOST = re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:12] or "host"
#: Significant digits kept in netCDF floats: those of the CSV writer (``%.9e``), far below
#: the integration tolerance (rtol ~5e-7), and a third smaller files than lossless.
NETCDF_DIGITS = 10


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


# --- writers -------------------------------------------------------------------------------

def write_csv(path: str | Path, columns: dict[str, np.ndarray], *, overwrite: bool = True,
              fmt: str = "%.9e") -> None:
    """Write equal-length columns with a header line (e.g. ``t,ax,ay``)."""
    write_csv_pieces(path, list(columns), [columns], overwrite=overwrite, fmt=fmt)


def write_csv_pieces(path: str | Path, names: list[str], pieces, *, overwrite: bool = True,
                     fmt: str = "%.9e") -> None:
    """Write a CSV of the columns ``names`` from consecutive pieces (each a dict of
    equal-length columns), each piece as it comes: a record longer than memory streams to
    disk. Atomic: on an error or interrupt nothing is left but what was there before."""
    with atomic_write(path, overwrite=overwrite) as tmp, open(tmp, "w", encoding="ascii") as fh:
        fh.write(",".join(names) + "\n")
        for columns in pieces:
            data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
            if not np.all(np.isfinite(data)):
                raise SpallkitError(f"refusing to write non-finite values to {path}")
            np.savetxt(fh, data, delimiter=",", fmt=fmt)


def _netcdf_encoding(var) -> dict:
    """Compression of a variable: zlib level 1, floats kept to :data:`NETCDF_DIGITS`
    significant digits (granular bit rounding, which compresses)."""
    if var.dtype.kind not in "fiu":
        return {}
    enc = {"zlib": True, "complevel": 1}
    if var.dtype.kind == "f":
        enc.update(significant_digits=NETCDF_DIGITS, quantize_mode="GranularBitRound")
    return enc


def _check_finite(ds: xr.Dataset, path) -> None:
    for name, var in ds.data_vars.items():
        if var.dtype.kind == "f" and not np.all(np.isfinite(var.values)):
            raise SpallkitError(f"refusing to write non-finite values of {name} to {path}")


def write_netcdf(path: str | Path, ds: xr.Dataset, *, overwrite: bool = True,
                 allow_nan: bool = False) -> None:
    """Write a dataset as netCDF4, compressed, with CF attributes, atomically.

    Floats are kept to :data:`NETCDF_DIGITS` significant digits and compressed (zlib level
    1). The variables are written one at a time with interrupts held in between
    (:func:`held_interrupts`), so Ctrl-C ends the write promptly and leaves nothing.
    """
    if not allow_nan:
        _check_finite(ds, path)
    ds = cf_attributes(ds)
    with atomic_write(path, overwrite=overwrite) as tmp, held_interrupts() as check:
        ds.drop_vars(list(ds.data_vars)).to_netcdf(tmp, engine="netcdf4")
        for name in ds.data_vars:
            check()
            one = ds[[name]]
            one = one.drop_vars(list(one.coords))
            one.to_netcdf(tmp, mode="a", engine="netcdf4",
                          encoding={name: _netcdf_encoding(one[name])})
        check()


#: chunk length along the streamed dimension of :func:`write_netcdf_pieces`
CHUNK_SAMPLES = 1 << 17


def write_netcdf_pieces(path: str | Path, pieces, *, n: int, dim: str,
                        overwrite: bool = True) -> None:
    """Write consecutive pieces along ``dim`` of one dataset of ``n`` samples into one
    netCDF4 file, each piece as it comes (a record longer than memory streams to disk).

    Values, attributes and encodings are those :func:`write_netcdf` gives the joined
    dataset, with the global attributes of the last piece; the layout differs (chunks of
    :data:`CHUNK_SAMPLES` along ``dim``). Every piece must have the first one's variables
    and sizes. The file is laid out from the first piece with the netCDF4 library, which
    xarray's writer cannot append to along a dimension. Interrupts are held while a piece
    is written, not while the next one is computed.
    """
    if n < 1:
        raise SpallkitError(f"{path}: nothing to write (0 samples)")
    with atomic_write(path, overwrite=overwrite) as tmp:
        nc = None
        layout = None
        offset = 0
        try:
            for ds in pieces:
                _check_finite(ds, path)
                ds = cf_attributes(ds)
                shape = ({k: v.dims for k, v in ds.variables.items()},
                         {d: z for d, z in ds.sizes.items() if d != dim})
                size = ds.sizes.get(dim, 0)
                if layout is not None and shape != layout or offset + size > n:
                    raise SpallkitError(
                        f"{path}: piece at sample {offset} does not continue the record "
                        "(other variables or sizes, or past its end); nothing was written")
                with held_interrupts() as check:
                    if nc is None:
                        layout = shape
                        nc = _netcdf_layout(tmp, ds, n=n, dim=dim)
                    for name, var in ds.variables.items():
                        if dim in var.dims:
                            where = tuple(slice(offset, offset + size) if d == dim
                                          else slice(None) for d in var.dims)
                            nc[name][where] = var.values
                    nc.setncatts(ds.attrs)
                    check()
                offset += size
                del ds
            if offset != n:
                raise SpallkitError(f"{path}: {offset} of {n} samples were written")
        finally:
            if nc is not None:
                nc.close()


def _netcdf_layout(tmp: Path, ds: xr.Dataset, *, n: int, dim: str):
    """An open netCDF4 file with the dimensions and variables of ``ds`` (``dim`` of size
    ``n``), their encodings (:func:`_netcdf_encoding`, ``_FillValue`` NaN for floats as
    xarray writes) and attributes, and the variables without ``dim`` written."""
    import netCDF4

    nc = netCDF4.Dataset(tmp, "w", format="NETCDF4")
    for d, size in ds.sizes.items():
        nc.createDimension(d, n if d == dim else size)
    for name, var in ds.variables.items():
        enc = _netcdf_encoding(var) if name in ds.data_vars else {}
        chunk = tuple(min(n, CHUNK_SAMPLES) if d == dim else ds.sizes[d] for d in var.dims)
        if var.dims:
            enc["chunksizes"] = chunk
        fill = np.nan if var.dtype.kind == "f" else None
        v = nc.createVariable(name, var.dtype, var.dims, fill_value=fill, **enc)
        if var.dims:
            # HDF5 caches chunks per variable (16 MiB each by default, and the memory grew
            # by that much for every variable as a long record was written): one chunk,
            # the one being filled, is enough
            v.set_var_chunk_cache(size=int(np.prod(chunk)) * var.dtype.itemsize + 4096,
                                  nelems=7, preemption=1.0)
        v.setncatts(var.attrs)
        if dim not in var.dims:
            v[...] = var.values
    return nc


# --- CF conventions ------------------------------------------------------------------------

_RING = {"inner": "inner ring", "outer": "outer ring", "resonator": "resonator"}
_DIRECTION = {"x": "horizontal", "y": "vertical"}
_UNIT_SUFFIX = re.compile(r"_(m_per_s2|m_per_s|N_per_m|Ns_per_m|m|s|N|rad|deg|hz|Hz|um|mm|"
                          r"kg|1)(?=_|$)")
_KNOWN = {
    "ax": "housing acceleration, horizontal (sensor)",
    "ay": "housing acceleration, vertical (sensor)",
    "time_s": "time",
    "ball": "ball index j",
    "cage_angle_rad": "cage angle",
    "Q_N": "contact load of ball j (dynamic)",
    "Q_static_N": "contact load of ball j (quasi-static)",
    "F_x_N": "horizontal contact force of ball j (dynamic)",
    "F_y_N": "vertical contact force of ball j (dynamic)",
    "F_x_static_N": "horizontal contact force of ball j (quasi-static)",
    "F_y_static_N": "vertical contact force of ball j (quasi-static)",
    "status": "point status",
    "message": "why a point failed",
}
_STATE = re.compile(r"^(v|a)?([xy])_(inner|outer|resonator)_")


def long_name_of(name: str) -> str:
    """A readable ``long_name`` for a spallkit variable name.

    >>> long_name_of("vy_outer_m_per_s"), long_name_of("k_yy_N_per_m_mean")
    ('outer ring vertical velocity', 'k yy mean')
    """
    if name in _KNOWN:
        return _KNOWN[name]
    m = _STATE.match(name)
    if m:
        what = {None: "displacement", "v": "velocity", "a": "acceleration"}[m[1]]
        return f"{_RING[m[3]]} {_DIRECTION[m[2]]} {what}"
    words = _UNIT_SUFFIX.sub("", name).replace(".", " ").replace("_", " ").strip()
    return words or name


def cf_attributes(ds: xr.Dataset) -> xr.Dataset:
    """A copy of ``ds`` with CF attributes: ``long_name`` on every variable that lacks one,
    ``standard_name``/``axis`` on time and ``Conventions`` (CF-1.10)."""
    ds = ds.copy()
    for name in [*ds.data_vars, *ds.coords]:
        attrs = ds[name].attrs
        if not attrs.get("long_name"):
            attrs["long_name"] = long_name_of(str(name))
        if ds[name].dtype.kind in "iu" and "units" not in attrs:
            attrs["units"] = "1"  # an index or a count (CF: dimensionless)
        if name == "time_s":
            attrs.setdefault("standard_name", "time")
            attrs.setdefault("axis", "T")
            attrs.setdefault("units", "s")
    ds.attrs.setdefault("Conventions", "CF-1.10")
    return ds

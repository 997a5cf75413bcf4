"""Recordings written by each format's own library, for the tests of tests/io/.

Every writer takes the same record (time, channels in their units) so that the same
samples can be compared across formats. The samples are multiples of 1/256 below 16 in
magnitude, exact in float32, in text and in every format's number encoding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FS = 20000.0
N = 4000
_rng = np.random.default_rng(11)
X = _rng.integers(-4000, 4000, size=N) / 256.0
Y = _rng.integers(-4000, 4000, size=N) / 256.0
TACHO = np.where((np.arange(N) % 400) < 20, 5.0, 0.0)
T = np.arange(N) / FS


def csv(path: Path, *, ax_unit="g", ay_unit="m/s^2") -> Path:
    rows = "\n".join(f"{t!r},{x!r},{y!r}" for t, x, y in zip(T.tolist(), X.tolist(), Y.tolist(),
                                                           strict=True))
    path.write_text(f"t [s],ax [{ax_unit}],ay [{ay_unit}]\n{rows}\n")
    return path


def tdms(path: Path, *, waveform=True, tacho=True) -> Path:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    def props(unit):
        p = {"unit_string": unit}
        if waveform:
            p.update(wf_increment=1.0 / FS, wf_start_offset=0.0, wf_samples=N)
        return p

    objects = [RootObject({"name": "rig"}), GroupObject("Vibration", {}),
               ChannelObject("Vibration", "Accel X", X, props("g")),
               ChannelObject("Vibration", "Accel Y", Y, props("m/s^2"))]
    if tacho:
        objects.append(ChannelObject("Speed", "Tacho", TACHO, props("V")))
    with TdmsWriter(str(path)) as writer:
        writer.write_segment(objects)
    return path


def uff(path: Path, *, binary=0) -> Path:
    import pyuff

    def record(id1, direction, data, unit):
        return pyuff.prepare_58(
            binary=binary, func_type=1, rsp_node=1, rsp_dir=direction, ref_node=0, ref_dir=0,
            id1=id1, ord_data_type=4, abscissa_spacing=1, abscissa_spec_data_type=17,
            ordinate_spec_data_type=12, orddenom_spec_data_type=0,
            abscissa_axis_units_lab="s", ordinate_axis_units_lab=unit, data=data, x=T,
            abscissa_inc=1.0 / FS, abscissa_min=0.0)

    pyuff.UFF(str(path)).write_sets([record("ax", 1, X, "g"), record("ay", 2, Y, "m/s^2")],
                                    mode="overwrite")
    return path


def mdf(path: Path, *, version="4.10", tacho_rate=FS) -> Path:
    from asammdf import MDF, Signal

    m = MDF(version=version)
    m.append([Signal(X, T, name="ax", unit="g"), Signal(Y, T, name="ay", unit="m/s^2")],
             comment="vibration")
    n = int(round(N * tacho_rate / FS))
    m.append([Signal(np.resize(TACHO, n), np.arange(n) / tacho_rate, name="tacho", unit="V")],
             comment="speed")
    m.save(str(path), overwrite=True)
    m.close()
    return path


def mat73(path: Path, variables: dict) -> Path:
    """A MATLAB v7.3 file: HDF5 after MATLAB's 512-byte header, each array stored
    transposed (MATLAB is column-major), a struct as a group. ``variables`` holds arrays in
    MATLAB's shape (a 1-D array is a column, N x 1) and structs as dicts."""
    import h5py

    def put(where, name, value):
        a = np.asarray(value, dtype=float)
        a = a[:, None] if a.ndim == 1 else np.atleast_2d(a)
        ds = where.create_dataset(name, data=a.T)
        ds.attrs["MATLAB_class"] = np.bytes_("double")

    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            if isinstance(value, dict):
                g = f.create_group(name)
                g.attrs["MATLAB_class"] = np.bytes_("struct")
                for field, v in value.items():
                    put(g, field, v)
            elif isinstance(value, str):
                ds = f.create_dataset(name, data=np.frombuffer(value.encode("utf-16-le"),
                                                               dtype=np.uint16)[:, None])
                ds.attrs["MATLAB_class"] = np.bytes_("char")
            else:
                put(f, name, value)
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Fri Dec 18 12:00:00 2026 " \
           b"HDF5 schema 1.00 ."
    header = text.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM"
    with open(path, "r+b") as fh:
        fh.write(header.ljust(512, b"\x00"))
    return path


def parquet(path: Path, *, time=True, metadata=None) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {"t [s]": T} if time else {}
    columns.update({"ax [g]": X, "ay [m/s^2]": Y})
    table = pa.table(columns)
    if metadata:
        table = table.replace_schema_metadata({k: str(v) for k, v in metadata.items()})
    pq.write_table(table, path)
    return path

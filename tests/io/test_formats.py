"""Issue 23: the files measurement systems write (TDMS, UFF-58, MDF4/MDF3, MATLAB v7.3,
Parquet), written by each format's own library, read back with the same samples, rate and
SI unit; the same record in CSV and in each format is the same Signal; odd files are
refused with one line each."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from spallkit import cli
from spallkit.errors import SignalError
from spallkit.io import read_signal
from spallkit.io.units import G
from tests.clirun import run_cli_err

from . import formats_writers as w

pytest.importorskip("nptdms")
pytest.importorskip("pyuff")
pytest.importorskip("asammdf")
pytest.importorskip("h5py")

FS, X, Y = w.FS, w.X, w.Y
#: each format as written by its library, and its key in the registry
WRITERS = {
    "tdms": (lambda d: w.tdms(d / "r.tdms"), "tdms"),
    "uff": (lambda d: w.uff(d / "r.uff"), "uff"),
    "mdf4": (lambda d: w.mdf(d / "r.mf4"), "mdf"),
    "mdf3": (lambda d: w.mdf(d / "r.mdf", version="3.30"), "mdf"),
    "parquet": (lambda d: w.parquet(d / "r.parquet"), "parquet"),
    "parquet, rate in metadata": (lambda d: w.parquet(d / "r.parquet", time=False,
                                                       metadata={"sample_rate_hz": FS}),
                                  "parquet"),
    "mat73": (lambda d: w.mat73(d / "r.mat", {"rec": {"ax": X * G, "ay": Y, "fs": FS}}),
              "mat73"),
}


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_round_trip_same_samples_rate_and_si_unit(tmp_path, fmt):
    make, key = WRITERS[fmt]
    s = read_signal(make(tmp_path))
    assert s.sample_rate_hz == FS and s.n_samples == X.size
    assert np.array_equal(s.ax, X * G) and np.array_equal(s.ay, Y)  # g -> m/s^2, m/s^2
    if fmt != "mat73":  # MATLAB states no unit
        assert s.units == {"ax": "g -> m/s^2 x 9.80665", "ay": "m/s^2"}
    assert s.source_format == key


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_the_same_record_in_csv_and_in_each_format_is_the_same_signal(tmp_path, fmt):
    csv = read_signal(w.csv(tmp_path / "r.csv"))
    other = read_signal(WRITERS[fmt][0](tmp_path))
    assert other.sample_rate_hz == csv.sample_rate_hz
    assert np.array_equal(other.ax, csv.ax) and np.array_equal(other.ay, csv.ay)


def test_tdms_channels_by_group_and_name_and_a_tacho_in_the_same_file(tmp_path):
    p = w.tdms(tmp_path / "r.tdms")
    s = read_signal(p, channel="ay=Vibration/Accel X", tacho="Speed/Tacho")
    assert s.ax is None and np.array_equal(s.ay, X * G)
    assert np.array_equal(s.tacho, w.TACHO) and s.units["tacho"] == "V (file units)"
    assert np.array_equal(read_signal(p, channel="ay=accel y").ay, Y)  # its name alone
    with pytest.raises(SignalError) as info:
        read_signal(p, channel="ay=Vibration/Accel Z")
    assert str(info.value).endswith("it has: Speed/Tacho, Vibration/Accel X, "
                                    "Vibration/Accel Y")


def test_uff_records_are_channels_by_id_and_by_number(tmp_path):
    p = w.uff(tmp_path / "r.uff")
    s = read_signal(p, channel="ax=2,ay=1")
    assert np.array_equal(s.ax, Y) and np.array_equal(s.ay, X * G)
    with pytest.raises(SignalError, match="no channel 'az'.*it has: ax, ay"):
        read_signal(p, channel="ay=az")


def test_mdf_groups_at_different_rates_need_an_explicit_resampling(tmp_path):
    p = w.mdf(tmp_path / "r.mf4", tacho_rate=FS / 2)
    assert np.array_equal(read_signal(p).ay, Y)  # ax and ay share a group: one rate
    with pytest.raises(SignalError, match=r"'tacho' \(10000 Hz\) .* different rates; give "
                                          "--resample-hz"):
        read_signal(p, tacho="tacho")
    s = read_signal(p, tacho="tacho", resample_hz=FS)
    assert s.sample_rate_hz == FS and s.tacho.size == s.n_samples
    assert "resampled 10000 -> 20000 Hz (scipy.signal.resample_poly, up 2, down 1)" \
        in s.units["tacho"]
    assert np.array_equal(s.ay, Y) and s.units["ay"] == "m/s^2"  # already at 20 kHz
    import scipy.signal

    assert np.array_equal(s.tacho, scipy.signal.resample_poly(w.TACHO[: w.N // 2], 2, 1))


def test_matlab_v73_reads_the_layouts_of_v5(tmp_path):
    import scipy.io

    layouts = {"column": {"ay": Y, "fs": FS},
               "matrix": {"data": np.column_stack([X, Y]), "sample_rate_hz": FS},
               "struct": {"rec": {"ax": X, "ay": Y, "fs": FS}}}
    for name, variables in layouts.items():
        v73 = read_signal(w.mat73(tmp_path / f"{name}73.mat", variables),
                          channel="ax=data_1,ay=data_2" if name == "matrix" else None)
        scipy.io.savemat(tmp_path / f"{name}5.mat", variables)
        v5 = read_signal(tmp_path / f"{name}5.mat",
                         channel="ax=data_1,ay=data_2" if name == "matrix" else None)
        assert v73.source_format == "mat73" and v5.source_format == "mat"
        assert v73.sample_rate_hz == v5.sample_rate_hz == FS
        assert np.array_equal(v73.ay, Y) and np.array_equal(v5.ay, Y), name
        assert (v73.ax is None) == (v5.ax is None) == (name == "column")


def test_parquet_rate_from_given_rate_or_timestamps(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = w.parquet(tmp_path / "r.parquet", time=False)
    with pytest.raises(SignalError, match="give --sample-rate"):
        read_signal(p)
    assert read_signal(p, sample_rate_hz=FS).sample_rate_hz == FS
    stamps = np.datetime64("2026-12-18T12:00:00", "ns") + (np.arange(w.N) * 50_000).astype(
        "timedelta64[ns]")  # 50 us steps
    pq.write_table(pa.table({"timestamp": stamps, "vib": Y}), tmp_path / "s.parquet")
    s = read_signal(tmp_path / "s.parquet")
    assert s.sample_rate_hz == FS and np.array_equal(s.ay, Y)
    assert s.units["ay"] == "no unit stated: read as m/s^2"
    assert np.array_equal(read_signal(tmp_path / "s.parquet", calibration=G).ay, Y * G)


# --- odd files: one line each -----------------------------------------------------------------

def _uff_151(path):
    import pyuff

    header = pyuff.prepare_151(model_name="rig", description="x", db_app="spallkit",
                               program="spallkit")
    pyuff.UFF(str(path)).write_sets([header], mode="overwrite")
    return path


def _mdf_mixed(path):
    from asammdf import MDF, Signal

    m = MDF(version="4.10")
    m.append([Signal(X, w.T, name="ax", unit="g")])
    m.append([Signal(Y[::2], w.T[::2], name="ay", unit="g")])
    m.save(str(path), overwrite=True)
    m.close()
    return path


def _parquet_text(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"machine": ["pump"] * 20, "note": ["ok"] * 20}), path)
    return path


ODD = {
    "tdms without waveform properties": (lambda d: w.tdms(d / "r.tdms", waveform=False),
                                         "no waveform properties (wf_increment)"),
    "uff without dataset 58": (lambda d: _uff_151(d / "r.uff"),
                               "no dataset 58 (a measured function) in the UFF file; it "
                               "holds dataset types 151"),
    "mdf at two rates": (lambda d: _mdf_mixed(d / "r.mf4"),
                         "run at different rates; give --resample-hz"),
    "v7.3 without numbers": (lambda d: w.mat73(d / "r.mat", {"name": "pump 1"}),
                             "no numeric variable"),
    "parquet without numbers": (lambda d: _parquet_text(d / "r.parquet"),
                                "no numeric column in the Parquet table (it holds machine "
                                "(string), note (string))"),
}


def _cut(make, keep):
    def write(d):
        p = make(d)
        data = p.read_bytes()
        p.write_bytes(data[: int(len(data) * keep)])
        return p
    return write


for _fmt in ("tdms", "uff", "mdf4", "mdf3", "mat73", "parquet"):
    for _keep in (0.02, 0.3, 0.97):  # (0.5 of a UFF file of two records is one whole)
        ODD[f"{_fmt} cut to {_keep:.0%}"] = (_cut(WRITERS[_fmt][0], _keep), "")


run = run_cli_err


@pytest.mark.parametrize("name", list(ODD))
def test_odd_files_are_refused_with_one_line(tmp_path, capsys, case, name):
    make, needle = ODD[name]
    p = make(tmp_path)
    with pytest.raises(SignalError) as info:
        read_signal(p)
    assert needle in str(info.value) and "\n" not in str(info.value)
    if "cut" in name:  # never half-read: what it says is about the damage
        assert any(word in str(info.value) for word in
                   ("truncated", "cut short", "not a readable", "no numeric", "empty")), \
            str(info.value)
    code, err = run(["estimate", str(p), "--case", str(case)], capsys)
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("module,fmt", [("nptdms", "tdms"), ("pyuff", "uff"),
                                        ("asammdf", "mdf4"), ("h5py", "mat73")])
def test_a_missing_library_names_the_extra(tmp_path, monkeypatch, module, fmt):
    p = WRITERS[fmt][0](tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    with pytest.raises(SignalError, match=r'not installed; pip install "spallkit\[formats\]"'):
        read_signal(p)


def test_the_fleet_manifest_accepts_every_format_in_one_plant(tmp_path):
    import scipy.io
    import scipy.io.wavfile

    from spallkit.casefile import paper_case_text
    from spallkit.fleet.manifest import load_manifest
    from spallkit.io.formats import FORMATS

    (tmp_path / "pump.toml").write_text(paper_case_text())
    files = [w.csv(tmp_path / "a.csv"), w.tdms(tmp_path / "a.tdms"), w.uff(tmp_path / "a.uff"),
             w.mdf(tmp_path / "a.mf4"), w.mdf(tmp_path / "a.mdf", version="3.30"),
             w.parquet(tmp_path / "a.parquet"),
             w.mat73(tmp_path / "a73.mat", {"ay": Y, "fs": FS})]
    (tmp_path / "a.tsv").write_text("t\tay\n0\t1\n0.001\t2\n")
    scipy.io.wavfile.write(tmp_path / "a.wav", int(FS), Y.astype(np.float32))
    scipy.io.savemat(tmp_path / "a5.mat", {"ay": Y, "fs": FS})
    np.save(tmp_path / "a.npy", Y)
    np.savez(tmp_path / "a.npz", ay=Y, fs=FS)
    import xarray as xr

    xr.Dataset({"ay": ("time_s", Y)}, coords={"time_s": w.T}).to_netcdf(tmp_path / "a.nc")
    files += [tmp_path / n for n in ("a.tsv", "a.wav", "a5.mat", "a.npy", "a.npz", "a.nc")]
    rows = [f"{p.name},pump-1,2026-01-{k + 1:02d},pump.toml" for k, p in enumerate(files)]
    (tmp_path / "fleet.csv").write_text("path,machine,timestamp,case\n" + "\n".join(rows))
    m = load_manifest(tmp_path / "fleet.csv")
    assert len(m.records) == len(files)
    keys = {f.key for f in FORMATS}
    read = {read_signal(p, sample_rate_hz=FS if p.suffix == ".npy" else None).source_format
            for p in files}
    assert read == keys  # every format of the registry, in one plant


def test_the_command_line_help_names_a_suffix_of_every_format():
    import re

    from spallkit.io.formats import FORMATS

    named = set(re.findall(r"\.\w+", cli.FORMATS_HELP))
    for fmt in FORMATS:
        assert named & set(fmt.suffixes), fmt.key


def test_io_sits_low_in_the_layers(tmp_path):
    """Reading a recording imports no model, estimator or numba (spallkit.io is below them)."""
    import subprocess
    from pathlib import Path

    import spallkit

    p = w.tdms(tmp_path / "r.tdms")
    code = ("import sys; from spallkit.io import read_signal; read_signal(sys.argv[1]); "
            "bad = [m for m in sys.modules if m.split('.')[0] == 'numba' or m.startswith("
            "('spallkit.model', 'spallkit.estimator', 'spallkit.signal.', 'spallkit.fleet'))]; "
            "print(bad)")
    src = str(Path(spallkit.__file__).parents[1])
    out = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True,
                         env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin"}, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_parquet_from_pandas_and_names_given_twice(tmp_path):
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    frame = pd.DataFrame({"t": w.T, "vib [g]": Y}, index=np.arange(w.N) + 7)
    frame.to_parquet(tmp_path / "p.parquet")  # pandas keeps its index as a column
    s = read_signal(tmp_path / "p.parquet", channel="ay=vib")  # the name without its unit
    assert s.sample_rate_hz == FS and np.array_equal(s.ay, Y * G)
    pq.write_table(pa.table([pa.array(w.T), pa.array(X), pa.array(Y)], names=["t", "ax", "ax"]),
                   tmp_path / "d.parquet")
    with pytest.raises(SignalError, match=r"names 2 columns 'ax' \(columns 2 and 3\)"):
        read_signal(tmp_path / "d.parquet")
    s = read_signal(tmp_path / "d.parquet", channel="ax=2,ay=3")
    assert np.array_equal(s.ax, X) and np.array_equal(s.ay, Y)


def test_estimate_resamples_mdf_groups_only_when_asked(tmp_path, capsys, case):
    p = _mdf_mixed(tmp_path / "r.mf4")
    code, err = run(["estimate", str(p), "--case", str(case)], capsys)
    assert code == 2 and "different rates; give --resample-hz" in err
    code, err = run(["estimate", str(p), "--case", str(case), "--resample-hz", "20000"], capsys)
    # read at one rate: what stops it now is the record's length (0.2 s), not its rates
    assert code == 2 and "ball passes" in err and "rates" not in err, err


def test_a_tacho_column_stays_in_file_units_and_out_of_the_accelerations(tmp_path):
    p = tmp_path / "r.csv"
    rows = "\n".join(f"{t!r},{y!r},{k!r}" for t, y, k in zip(w.T.tolist(), Y.tolist(),
                                                           w.TACHO.tolist(), strict=True))
    p.write_text(f"t,vib [g],tacho [V]\n{rows}\n")
    with pytest.raises(SignalError, match="cannot tell which channel is which"):
        read_signal(p)  # two named columns, neither named like an axis
    for tacho in ("tacho", "3"):  # by name or by number
        s = read_signal(p, tacho=tacho)
        assert s.ax is None and np.array_equal(s.ay, Y * G)
        assert np.array_equal(s.tacho, w.TACHO)
        assert s.units == {"ay": "g -> m/s^2 x 9.80665", "tacho": "V (file units)"}
    with pytest.raises(SignalError, match="no channel 'speed' for the tachometer; it has: "
                                          "tacho, vib"):
        read_signal(p, tacho="speed")


def test_the_provenance_says_how_each_channel_was_converted(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("t,ax [V],ay\n" + "\n".join(f"{k / FS!r},{k % 7},{k % 5}" for k in range(99)))
    s = read_signal(p, calibration=9.81)
    assert s.units == {"ax": "V -> m/s^2 x 9.81 (--calibration)",
                       "ay": "file units -> m/s^2 x 9.81 (--calibration)"}
    assert read_signal(p, channel="ay=ay").units == {"ay": "no unit stated: read as m/s^2"}

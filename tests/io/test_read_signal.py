"""Reading recordings (CSV, WAV, MAT, NPY/NPZ, netCDF) and refusing unfit ones."""

import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile

from spallkit.errors import SignalError
from spallkit.estimator.recording import check_signal
from spallkit.io import parse_channel_map, read_signal

FS = 20000.0
N = 4000


@pytest.fixture
def xy():
    rng = np.random.default_rng(0)
    return rng.normal(size=N), rng.normal(size=N)


def test_csv_with_header_and_time(tmp_path, xy):
    p = tmp_path / "a.csv"
    t = np.arange(N) / FS
    np.savetxt(p, np.column_stack([t, *xy]), delimiter=",", header="t,ax,ay", comments="")
    s = read_signal(p)
    assert s.sample_rate_hz == pytest.approx(FS, rel=1e-9)
    assert np.allclose(s.ax, xy[0]) and np.allclose(s.ay, xy[1])


def test_csv_single_named_channel(tmp_path, xy):
    p = tmp_path / "a.csv"
    t = np.arange(N) / FS
    np.savetxt(p, np.column_stack([t, xy[1]]), delimiter=",", header="t,ay", comments="")
    s = read_signal(p)
    assert s.ax is None and np.allclose(s.ay, xy[1])


def test_whitespace_without_header_or_time(tmp_path, xy):
    p = tmp_path / "a.txt"
    np.savetxt(p, np.column_stack(xy))
    with pytest.raises(SignalError, match="--sample-rate"):
        read_signal(p)
    s = read_signal(p, sample_rate_hz=FS)
    assert np.allclose(s.ax, xy[0]) and np.allclose(s.ay, xy[1])
    s = read_signal(p, sample_rate_hz=FS, channel="ay=1")
    assert s.ax is None and np.allclose(s.ay, xy[0])


def test_unnamed_time_column_is_recognised(tmp_path, xy):
    p = tmp_path / "a.csv"
    np.savetxt(p, np.column_stack([np.arange(N) / FS, xy[1]]), delimiter=",")
    s = read_signal(p)
    assert s.sample_rate_hz == pytest.approx(FS) and np.allclose(s.ay, xy[1])


def test_wav_with_calibration(tmp_path, xy):
    p = tmp_path / "a.wav"
    scipy.io.wavfile.write(p, int(FS), xy[1].astype(np.float32))
    s = read_signal(p, calibration=9.81)
    assert s.sample_rate_hz == FS
    assert np.allclose(s.ay, 9.81 * xy[1].astype(np.float32))


def test_mat_like_cwru(tmp_path, xy):
    p = tmp_path / "97.mat"
    scipy.io.savemat(p, {"X097_DE_time": xy[1][:, None], "X097_FE_time": xy[0][:, None],
                         "X097RPM": np.array([[1796]])})
    with pytest.raises(SignalError, match="X097_DE_time"):
        read_signal(p, sample_rate_hz=12000)
    s = read_signal(p, sample_rate_hz=12000, channel="X097_DE_time")
    assert s.ax is None and np.allclose(s.ay, xy[1])


def test_npy_and_npz(tmp_path, xy):
    p = tmp_path / "a.npy"
    np.save(p, np.column_stack(xy))
    s = read_signal(p, sample_rate_hz=FS)
    assert np.allclose(s.ay, xy[1])
    q = tmp_path / "a.npz"
    np.savez(q, ax=xy[0], ay=xy[1], sample_rate_hz=np.array([FS]))
    s = read_signal(q)
    assert s.sample_rate_hz == FS and np.allclose(s.ax, xy[0])


def test_spallkit_netcdf(tmp_path, paper):
    from spallkit.io.writers import write_netcdf
    from spallkit.model.dynamics import simulate

    p = tmp_path / "a.nc"
    res = simulate(paper, duration_s=0.02)
    write_netcdf(p, res.to_xarray(static=False))
    s = read_signal(p)
    assert s.sample_rate_hz == pytest.approx(32768.0)
    assert np.allclose(s.ay, res.sensor_acceleration[:, 1])


@pytest.mark.parametrize("t_edit,needle", [
    (lambda t: t[::-1], "not increasing"),
    (lambda t: t * np.linspace(1, 1.2, t.size), "not uniform"),
])
def test_bad_time_columns(tmp_path, xy, t_edit, needle):
    p = tmp_path / "a.csv"
    t = t_edit(np.arange(N) / FS)
    np.savetxt(p, np.column_stack([t, xy[1]]), delimiter=",", header="t,ay", comments="")
    with pytest.raises(SignalError, match=needle):
        read_signal(p)


def test_rate_disagreeing_with_time_column(tmp_path, xy):
    p = tmp_path / "a.csv"
    np.savetxt(p, np.column_stack([np.arange(N) / FS, xy[1]]), delimiter=",",
               header="t,ay", comments="")
    with pytest.raises(SignalError, match="disagrees"):
        read_signal(p, sample_rate_hz=2 * FS)


def test_reader_errors(tmp_path):
    with pytest.raises(SignalError, match="no such file"):
        read_signal(tmp_path / "missing.csv")
    bad = tmp_path / "a.xyz"
    bad.write_text("1")
    with pytest.raises(SignalError, match="unknown format"):
        read_signal(bad)
    junk = tmp_path / "j.csv"
    junk.write_text("t,ay\n0,1\n1,abc\n")
    with pytest.raises(SignalError, match="not a numeric table"):
        read_signal(junk)
    with pytest.raises(SignalError, match="map to 'ax' or 'ay'"):
        parse_channel_map("az=3")


def test_check_signal_messages(xy):
    from spallkit.io import Signal

    ok = Signal(FS, ay=np.sin(np.arange(N)) + 0.01 * xy[1])
    check_signal(ok, f_pass_hz=100.0, band_top_hz=5000.0)
    with pytest.raises(SignalError, match="ball passes"):
        check_signal(ok, f_pass_hz=1.0, band_top_hz=5000.0)
    with pytest.raises(SignalError, match="too low"):
        check_signal(ok, f_pass_hz=100.0, band_top_hz=15000.0)

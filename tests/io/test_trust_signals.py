"""Issue 13, items 7, 8, 10 and 21: recordings as analysts export them are read right, or
refused with the header that was found and the --channel that would read it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io.wavfile

from spallkit.errors import SignalError
from spallkit.estimator.recording import check_signal
from spallkit.io import Signal, read_signal

FS = 20000.0
N = 4000
rng = np.random.default_rng(0)
X, Y = rng.normal(size=N), rng.normal(size=N)
T = np.arange(N) / FS


def write(path, header, cols, *, sep=",", decimal=".", bom=False, fmt="{:.9e}", pre=""):
    lines = [] if header is None else [header]
    lines += [sep.join(fmt.format(v).replace(".", decimal) for v in row)
              for row in np.column_stack(cols)]
    text = pre + "\n".join(lines) + "\n"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8"))
    return path


@pytest.mark.parametrize("header,kw", [
    ("time_s,acc_x,acc_y", {}),
    ("t [s],ax [m/s^2],ay [m/s^2]", {}),
    ("Time (s);Accel X (m/s2);Accel Y (m/s2)", {"sep": ";", "decimal": ","}),
    ("t\tax\tay", {"sep": "\t"}),
    ("t,ax,ay", {"bom": True}),
    ("time,x,y", {}),
])
def test_usual_headers_separators_and_decimal_commas(tmp_path, header, kw):
    s = read_signal(write(tmp_path / "a.csv", header, [T, X, Y], **kw))
    assert s.sample_rate_hz == FS
    assert np.allclose(s.ax, X) and np.allclose(s.ay, Y)


def test_units_in_the_header_are_converted(tmp_path):
    s = read_signal(write(tmp_path / "a.csv", "t [ms],ax [g],ay [g]", [T * 1e3, X, Y]))
    assert s.sample_rate_hz == FS and np.allclose(s.ay, 9.80665 * Y)
    v = read_signal(write(tmp_path / "v.csv", "t,ax [V],ay [V]", [T, X, Y]), calibration=2.0)
    assert np.allclose(v.ax, 2 * X)


def test_metadata_lines_give_the_rate(tmp_path):
    p = write(tmp_path / "a.csv", "ax;ay", [X, Y], sep=";", decimal=",",
              pre="Device: DAQ 9\nSample rate: 20 kHz\n")
    s = read_signal(p)
    assert s.sample_rate_hz == FS and np.allclose(s.ay, Y)


def test_unknown_header_shows_it_and_the_channel_that_reads_it(tmp_path):
    p = write(tmp_path / "a.csv", "Zeit;Kanal 1;Kanal 2", [T, X, Y], sep=";", decimal=",")
    with pytest.raises(SignalError) as info:
        read_signal(p)
    msg = str(info.value)
    assert "'Zeit;Kanal 1;Kanal 2'" in msg and "--channel 't=Zeit,ax=Kanal 1,ay=Kanal 2'" in msg
    s = read_signal(p, channel="t=Zeit,ax=Kanal 1,ay=Kanal 2")
    assert s.sample_rate_hz == FS and np.allclose(s.ax, X)
    s = read_signal(p, channel="t=1,ax=2,ay=3")  # by number, counted from 1
    assert np.allclose(s.ay, Y)


def test_timestamps_with_few_digits_still_give_the_rate(tmp_path):
    p = write(tmp_path / "a.csv", "t,ax,ay", [T, X, Y], fmt="{:.6f}")  # 50 us steps, 1 us
    assert read_signal(p).sample_rate_hz == FS


def test_same_samples_same_rate_from_csv_and_wav(tmp_path):
    """Item 21: a time column written to 10 digits gives 32767.99999997 Hz; rounded to the
    nominal 32768 Hz, the CSV and the WAV of the same samples are the same record."""
    from spallkit.io.writers import write_csv

    fs = 32768.0
    t = np.arange(8192) / fs
    write_csv(tmp_path / "a.csv", {"t": t, "ax": np.resize(X, 8192), "ay": np.resize(Y, 8192)})
    csv = read_signal(tmp_path / "a.csv")
    scipy.io.wavfile.write(tmp_path / "a.wav", int(fs), np.column_stack([csv.ax, csv.ay]))
    wav = read_signal(tmp_path / "a.wav")
    assert 1.0 / np.diff(np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1,
                                    usecols=0)).mean() != fs  # the raw rate is off
    assert csv.sample_rate_hz == wav.sample_rate_hz == fs
    assert np.array_equal(csv.ax, wav.ax) and np.array_equal(csv.ay, wav.ay)


def test_wav_rate_and_given_rate_must_agree(tmp_path):
    p = tmp_path / "a.wav"
    scipy.io.wavfile.write(p, 32768, (1000 * Y).astype(np.int16))
    with pytest.raises(SignalError, match="disagrees with the WAV header"):
        read_signal(p, sample_rate_hz=16384)
    assert read_signal(p, sample_rate_hz=32768).sample_rate_hz == 32768


def test_eight_bit_wav_is_centred_and_not_called_clipped(tmp_path):
    p = tmp_path / "a.wav"
    x = np.round(40 * np.sin(2 * np.pi * 50 * T) + 5 * Y)  # many samples share the peak
    scipy.io.wavfile.write(p, int(FS), (x + 128).astype(np.uint8))
    s = read_signal(p)
    assert abs(s.ay.mean()) < 2 and s.full_scale == 127.0
    check_signal(s, f_pass_hz=100.0, band_top_hz=5000.0)  # no "clipped"
    clipped = tmp_path / "c.wav"
    scipy.io.wavfile.write(clipped, int(FS), np.clip(60 * Y + 128, 0, 255).astype(np.uint8))
    with pytest.raises(SignalError, match="clipped"):
        check_signal(read_signal(clipped), f_pass_hz=100.0, band_top_hz=5000.0)


def test_truncated_wav_is_refused_not_half_read(tmp_path):
    p = tmp_path / "a.wav"
    scipy.io.wavfile.write(p, int(FS), (1000 * Y).astype(np.int16))
    data = p.read_bytes()
    (tmp_path / "cut.wav").write_bytes(data[: len(data) // 2])
    with pytest.raises(SignalError, match="truncated"):
        read_signal(tmp_path / "cut.wav")


def test_npy_and_npz_columns(tmp_path):
    rec = np.rec.fromarrays([T, X, Y], names="t,ax,ay")
    np.save(tmp_path / "s.npy", rec)  # structured: fields are named channels
    s = read_signal(tmp_path / "s.npy")
    assert s.sample_rate_hz == FS and np.allclose(s.ax, X)
    np.save(tmp_path / "r.npy", np.vstack([T, X, Y]))  # rows: the longer axis is time
    s = read_signal(tmp_path / "r.npy")
    assert s.sample_rate_hz == FS and np.allclose(s.ay, Y)
    np.savez(tmp_path / "a.npz", time=T, ay=Y)
    s = read_signal(tmp_path / "a.npz")
    assert s.ax is None and s.sample_rate_hz == FS
    for bad, needle in ((np.ones(N, dtype=bool), "true/false"), (X + 1j * Y, "complex"),
                        (np.zeros(0), "no samples")):
        np.save(tmp_path / "b.npy", bad)
        with pytest.raises(SignalError, match=needle):
            read_signal(tmp_path / "b.npy", sample_rate_hz=FS)


def test_integer_full_scale_is_where_clipping_is_judged():
    s = Signal(FS, ay=np.round(1000 * Y), full_scale=32767.0)
    check_signal(s, f_pass_hz=100.0, band_top_hz=5000.0)

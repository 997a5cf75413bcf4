"""Issue 22, causes 4, 11, 12 and 13: recordings that were read wrong or refused with the
wrong reason. Each is checked through read_signal and, where the command line adds
something (exit code 2, one ``error:`` line), through ``spallkit estimate``."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from spallkit.errors import SignalError
from spallkit.io import read_signal
from tests.clirun import run_cli_err

FS = 20000.0
N = 4000
rng = np.random.default_rng(3)
T = np.arange(N) / FS
X, Y = rng.normal(size=N), rng.normal(size=N)


run = run_cli_err


def refused_by_estimate(capsys, case, signal, *extra):
    code, err = run(["estimate", str(signal), "--case", str(case), *extra], capsys)
    assert code == 2 and err.startswith("error: ") and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    return err


def table(path, header, cols, *, sep=",", end="", quote=False):
    q = '"' if quote else ""
    rows = [sep.join(f"{q}{v:.9e}{q}" for v in row) + end for row in np.column_stack(cols)]
    path.write_text("\n".join(([header] if header is not None else []) + rows) + "\n")
    return path


# --- cause 4: a name given to two columns ----------------------------------------------------

def test_duplicate_column_names_are_refused_and_numbers_pick_them(tmp_path, capsys, case):
    p = table(tmp_path / "dup.csv", "t,ax,ax", [T, X, Y])
    with pytest.raises(SignalError, match=r"names 2 columns 'ax' \(columns 2 and 3\)"):
        read_signal(p)
    with pytest.raises(SignalError, match="--channel 'ax=2,ay=3'"):
        read_signal(p, channel="ay=ax")  # a name cannot pick one of them
    s = read_signal(p, channel="ax=2,ay=3")  # numbers can
    assert np.array_equal(s.ax, np.loadtxt(p, delimiter=",", skiprows=1)[:, 1])
    assert np.array_equal(s.ay, np.loadtxt(p, delimiter=",", skiprows=1)[:, 2])
    assert "columns 'ax'" in refused_by_estimate(capsys, case, p)


def test_names_differing_in_case_only_are_duplicates(tmp_path):
    p = table(tmp_path / "dup.csv", "t,AY,ay", [T, X, Y])
    with pytest.raises(SignalError, match="names 2 columns 'AY'"):
        read_signal(p)


# --- cause 11: not a file, and the real reason -----------------------------------------------

def test_links_folders_and_devices_give_the_real_reason(tmp_path, capsys, case):
    (tmp_path / "a.csv").symlink_to(tmp_path / "b.csv")
    (tmp_path / "b.csv").symlink_to(tmp_path / "a.csv")
    (tmp_path / "gone.csv").symlink_to(tmp_path / "missing.csv")
    (tmp_path / "file.csv").write_text("t,ay\n")
    cases = {tmp_path / "a.csv": "symbolic link loop",
             tmp_path / "gone.csv": "a symbolic link to",
             tmp_path / "file.csv" / "x.csv": "a folder on its path is a file",
             tmp_path / "none.csv": "no such file"}
    for dev in ("/dev/zero", "/dev/urandom"):
        if os.path.exists(dev):
            cases[dev] = "a character device, not a recording file"
    for path, needle in cases.items():
        with pytest.raises(SignalError, match=needle):
            read_signal(path)
        assert needle in refused_by_estimate(capsys, case, path)


def test_a_named_pipe_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "rec.csv"
    os.mkfifo(fifo)
    outcome = []

    def read():
        try:
            read_signal(fifo)
        except SignalError as exc:
            outcome.append(str(exc))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=20)
    if reader.is_alive():  # it blocks: unblock it, so that the test ends
        with open(fifo, "w"):
            pass
        pytest.fail("reading a named pipe waited for a writer")
    assert outcome and "a named pipe (FIFO), not a recording file" in outcome[0]


def test_fleet_manifest_names_the_real_reason(tmp_path):
    from spallkit.casefile import paper_case_text
    from spallkit.fleet.manifest import ManifestError, load_manifest

    (tmp_path / "c.toml").write_text(paper_case_text())
    (tmp_path / "a.csv").symlink_to(tmp_path / "b.csv")
    (tmp_path / "b.csv").symlink_to(tmp_path / "a.csv")
    (tmp_path / "fleet.csv").write_text(
        "path,machine,timestamp,case\na.csv,m,2024-01-01,c.toml\n"
        "/dev/zero,m,2024-01-02,c.toml\n")
    with pytest.raises(ManifestError) as info:
        load_manifest(tmp_path / "fleet.csv")
    lines = info.value.problems
    assert "column path: a.csv: a symbolic link loop" in lines[0]
    assert "column path: /dev/zero: a character device" in lines[1]


# --- cause 12: spreadsheet exports -----------------------------------------------------------

@pytest.mark.parametrize("kw", [
    {"end": ","},  # t,ax,ay, and 0.1,2.3,
    {"quote": True},  # "0.1","2.3"
    {"quote": True, "end": ","},
    {"sep": ";", "end": ";"},
])
def test_trailing_separators_and_quoted_numbers_are_read_as_pandas_reads_them(tmp_path, kw):
    import pandas as pd

    header = kw.get("sep", ",").join(['"t"', '"ax"', '"ay"'] if kw.get("quote") else
                                     ["t", "ax", "ay"]) + kw.get("end", "")
    p = table(tmp_path / "a.csv", header, [T, X, Y], **kw)
    s = read_signal(p)
    frame = pd.read_csv(p, sep=kw.get("sep", ","))
    assert s.sample_rate_hz == FS
    assert np.array_equal(s.ax, frame["ax"].to_numpy()) and np.array_equal(s.ay, frame["ay"])


def test_a_quoted_header_name_may_hold_the_separator(tmp_path):
    p = table(tmp_path / "a.csv", '"t","Accel, X","Accel, Y"', [T, X, Y], quote=True)
    s = read_signal(p)
    assert np.allclose(s.ax, X) and np.allclose(s.ay, Y)


# --- cause 13: samples that cannot be computed with ------------------------------------------

@pytest.mark.parametrize("values,extra,needle", [
    (1e300 * Y, (), f"reaches {np.abs(1e300 * Y).max():.3g} m/s^2, beyond 1e+100"),
    (1e95 * Y, ("--calibration", "1e10"), "beyond 1e+100"),  # the converted value
    (1e-200 * Y, (), "below 1e-100"),
    (np.where(T > 0.05, np.inf, Y), (), "2999 NaN or infinite samples (the first is sample "
                                        "1002)"),
])
def test_samples_beyond_double_precision_are_refused_at_reading(tmp_path, capsys, case,
                                                                values, extra, needle):
    p = table(tmp_path / "a.csv", "t,ay", [T, values])
    with pytest.raises(SignalError, match="channel ay"):
        read_signal(p, calibration=float(extra[1]) if extra else None)
    assert needle in refused_by_estimate(capsys, case, p, *extra)


def test_a_file_rate_that_is_no_rate_is_refused(tmp_path):
    np.savez(tmp_path / "a.npz", ay=Y, fs=np.array(np.inf))
    with pytest.raises(SignalError, match="member 'fs' gives a sample rate of inf Hz"):
        read_signal(tmp_path / "a.npz")

"""A catalogue of user mistakes across case files, sweep files, signals and CLI options.

Each one must end the command with exit code 2 and a single line ``error: ...`` that names
what is wrong, with no traceback, and must leave no output file behind.
"""

import sys

import numpy as np
import pytest

from tests.clirun import run_cli

FS = 32768.0


run = run_cli


@pytest.fixture(scope="module")
def paper_text():
    from spallkit.casefile import paper_case_text

    return paper_case_text()


def _case(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _unknown(text):
    return text[: text.index("\n[defect]\n")] + text[text.index("\n[simulation]\n"):]


CASE_MISTAKES = [
    # (edit of the paper case text, words the message must contain)
    (lambda t: t.replace("[bearing]\n", "[bearings]\n"), "unknown table [bearings]"),
    (lambda t: t.replace("ball_radius_mm = 3.97", "ball_radus_mm = 3.97"), "ball_radus_mm"),
    (lambda t: t.replace("ball_radius_mm = 3.97", "ball_radius_m = 0.00397"),
     "did you mean 'ball_radius_mm'"),
    (lambda t: t.replace("extent_deg = 20.0", "extent_deg = 400.0"), "extent_deg = 400.0"),
    (lambda t: t.replace("n_balls = 9", "n_balls = 0"), "n_balls = 0"),
    (lambda t: t.replace("load_y_N = -400.0", "load_y_N = 0.0"), "no load zone"),
    (lambda t: t.replace("ball_radius_mm = 3.97", "ball_radius_mm = 25.0"),
     "smaller than pitch_radius_mm"),
    (lambda t: t.replace("inner_mass_kg = 0.3", "inner_mass_kg = -0.3"), "inner_mass_kg"),
    (lambda t: t.replace("depth_um = 50.0", "depth_um = 0.0"), "depth_um = 0.0"),
    (lambda t: t.replace("n_balls = 9", 'n_balls = "nine"'), "n_balls"),
    (lambda t: t.replace("[assembly]", "[assembly"), "not valid TOML"),
    (lambda t: t[: t.index("[bearing]")], "missing table [bearing]"),
    (lambda t: t.replace("shaft_speed_hz = 20.0\n", ""), "missing key 'shaft_speed_hz'"),
    (lambda t: t.replace('race = "outer"', 'race = "cage"'), "race"),
    (lambda t: t.replace("# contact_damping_Ns_per_m = 158.1", "contact_damping_Ns_per_m = 1.0"),
     "not both"),
]


@pytest.mark.parametrize("edit,needle", CASE_MISTAKES)
def test_case_file_mistakes(tmp_path, capsys, paper_text, edit, needle):
    p = _case(tmp_path, edit(paper_text))
    code, out, err = run(["modes", str(p)], capsys)
    assert code == 2 and err.startswith("error: ") and needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_defect_too_large_for_equilibrium(tmp_path, capsys, paper_text):
    p = _case(tmp_path, paper_text.replace("extent_deg = 20.0", "extent_deg = 250.0"))
    code, _, err = run(["modes", str(p)], capsys)
    assert code == 2 and "no quasi-static equilibrium at cage angle" in err


SWEEP_MISTAKES = [
    ('base = "case.toml"\ncompute = "modes"\n[axes]\n"defect.extent_deg" = []\n', "empty"),
    ('base = "case.toml"\ncompute = "modes"\n[axes]\n"defect.extnt_deg" = [10.0]\n',
     "defect.extnt_deg"),
    ('base = "case.toml"\ncompute = "modes"\n[axes]\n"defect.extent_deg" = [10.0, 400.0]\n',
     "400"),
    ('base = "case.toml"\ncompute = "modal"\n[axes]\n"defect.extent_deg" = [10.0]\n',
     "compute"),
    ('base = "nope.toml"\ncompute = "modes"\n[axes]\n"defect.extent_deg" = [10.0]\n',
     "nope.toml"),
    ('base = "case.toml"\ncompute = "modes"\ncolour = 1\n[axes]\n"defect.extent_deg" = [1.0]\n',
     "colour"),
]


@pytest.mark.parametrize("text,needle", SWEEP_MISTAKES)
def test_sweep_file_mistakes(tmp_path, capsys, paper_text, text, needle):
    _case(tmp_path, paper_text)
    sweep = _case(tmp_path, text, "sweep.toml")
    out_dir = tmp_path / "out"
    code, _, err = run(["sweep", str(sweep), "--out", str(out_dir)], capsys)
    assert code == 2 and err.startswith("error: ") and needle in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (out_dir / "sweep.nc").exists()


def _write_csv(path, t, cols, header):
    np.savetxt(path, np.column_stack([t, *cols]), delimiter=",", header=header, comments="")


@pytest.fixture(scope="module")
def good_signal():
    from spallkit.casefile import paper_case
    from spallkit.model.dynamics import simulate

    return simulate(paper_case(), duration_s=0.5).sensor_acceleration


def signal_mistakes():
    def nan(a, t):
        b = a.copy()
        b[10, 1] = np.nan
        return t, b, "NaN"

    return [
        nan,
        lambda a, t: (t[:2000], a[:2000], "ball passes"),
        lambda a, t: (t[::8], a[::8], "too low"),
        lambda a, t: (t, np.ones_like(a), "constant"),
        lambda a, t: (t[::-1], a, "not increasing"),
        lambda a, t: (t * np.linspace(1, 1.3, t.size), a, "not uniform"),
        lambda a, t: (t, np.clip(a, -10, 10), "clipped"),
    ]


@pytest.mark.parametrize("k", range(7))
def test_signal_mistakes(tmp_path, capsys, paper_text, good_signal, k):
    case = _case(tmp_path, _unknown(paper_text))
    t = np.arange(len(good_signal)) / FS
    t2, a2, needle = signal_mistakes()[k](good_signal, t)
    p = tmp_path / "sig.csv"
    _write_csv(p, t2, [a2[:, 0], a2[:, 1]], "t,ax,ay")
    code, _, err = run(["estimate", str(p), "--case", str(case)], capsys)
    assert code == 2 and err.startswith("error: ") and needle in err, err
    assert len(err.strip().splitlines()) == 1


def test_signal_reader_mistakes(tmp_path, capsys, paper_text, good_signal):
    case = _case(tmp_path, _unknown(paper_text))
    p = tmp_path / "sig.csv"
    t = np.arange(len(good_signal)) / FS
    _write_csv(p, t, [good_signal[:, 1]], "t,ay")
    cases = [
        (["estimate", str(tmp_path / "none.csv"), "--case", str(case)], "no such file"),
        (["estimate", str(p), "--case", str(case), "--sample-rate", "1000"], "disagrees"),
        (["estimate", str(p), "--case", str(case), "--channel", "az=1"], "map to 'ax' or 'ay'"),
        (["estimate", str(p), "--case", str(case), "--channel", "ay=vib"], "no channel 'vib'"),
        (["estimate", str(p), "--case", str(case), "--plot", str(tmp_path / "x.gif")],
         "must be .png"),
    ]
    for args, needle in cases:
        code, _, err = run(args, capsys)
        assert code == 2 and needle in err, (args, err)


def test_cli_option_mistakes(tmp_path, capsys, paper_text):
    case = _case(tmp_path, paper_text)
    existing = tmp_path / "exists.csv"
    existing.write_text("keep me")
    cases = [
        (["modes", str(case), "--cage-steps", "3"], "--cage-steps"),
        (["modes", str(case), "--frobnicate"], "No such option"),
        (["simulate", str(case), "--duration", "-1"], "--duration"),
        (["simulate", str(case), "--out", str(tmp_path / "x.txt")], "must be .csv or .nc"),
        (["simulate", str(case), "--out", str(existing)], "--force"),
        (["simulate", str(case), "--out", str(tmp_path / "no" / "dir.csv")], "does not exist"),
        (["estimate", str(case)], "--case"),
        (["teleport"], "No such command"),
    ]
    for args, needle in cases:
        code, _, err = run(args, capsys)
        assert code == 2 and err.startswith("error: ") and needle in err, (args, err)
    assert existing.read_text() == "keep me"  # nothing overwritten


def test_failing_simulation_writes_nothing(tmp_path, capsys, paper_text, monkeypatch):
    import functools

    import spallkit.model.dynamics as dynamics

    # a case the integrator cannot finish (absurd stiffnesses are refused by the case file's
    # bounds now): too few steps allowed
    monkeypatch.setattr(dynamics, "simulate_segments", functools.partial(
        dynamics.simulate_segments, max_steps=50))
    case = _case(tmp_path, paper_text)
    out = tmp_path / "sig.nc"
    code, _, err = run(["simulate", str(case), "--duration", "0.01", "--out", str(out)],
                       capsys)
    assert code == 2 and "failed at t =" in err and "[x_i, y_i, x_o, y_o]" in err
    assert not out.exists() and not list(tmp_path.glob(".*.part"))


def test_internal_error_exit_1_and_debug_traceback(monkeypatch, capsys, tmp_path, paper_text):
    import spallkit.model.modes

    case = _case(tmp_path, paper_text)

    def boom(*a, **k):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(spallkit.model.modes, "modal_analysis", boom)
    code, _, err = run(["modes", str(case)], capsys)
    assert code == 1 and "internal error" in err and "report" in err
    assert "Traceback" not in err
    code, _, err = run(["--debug", "modes", str(case)], capsys)
    assert code == 1 and "Traceback" in err


# --- issue 13: mistakes of every kind, each through the real command line ----------------
#
# Each entry runs `python -m spallkit ...` in its own process: exit code 2, one line
# `error: ...` naming the problem, no traceback, no temporary file left, and the files the
# user had are unchanged. Kinds: encoding, truncation, type, range, rate, destination.

import os  # noqa: E402
import subprocess  # noqa: E402
from concurrent.futures import ThreadPoolExecutor  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

SRC = Path(__file__).resolve().parents[2] / "src"


@dataclass
class Mistake:
    name: str
    args: list  # placeholders: {case} the paper case, {unknown} it without [defect], {t} tmp
    needle: str
    files: dict = field(default_factory=dict)  # name -> bytes or str to create first
    keep: tuple = ()  # files that must be unchanged afterwards


def _latin1(text):
    return ("# Prüfstand 3, Lager µ-Serie\n" + text).encode("latin-1")


def _wav(rate=32768, n=4096, dtype=np.int16):
    import io

    import scipy.io.wavfile

    buf = io.BytesIO()
    x = np.random.default_rng(0).normal(size=n)
    data = (1000 * x).astype(dtype) if dtype != np.float32 else x.astype(np.float32)
    scipy.io.wavfile.write(buf, rate, data)
    return buf.getvalue()


def _npy(arr):
    import io

    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _npz(**arrays):
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _csv(header, n=2000, fs=FS, sep=",", time=True):
    rng = np.random.default_rng(1)
    rows = [sep.join(([f"{k / fs:.9e}"] if time else []) + [f"{v:.6e}" for v in
                     rng.normal(size=2)]) for k in range(n)]
    return ((header + "\n") if header else "") + "\n".join(rows) + "\n"


def _sweep_nc():
    import io

    import xarray as xr

    x = np.random.default_rng(2).normal(size=(3, 2000))
    ds = xr.Dataset({"ax": (("point", "time_s"), x), "ay": (("point", "time_s"), x)},
                    coords={"time_s": np.arange(2000) / FS})
    buf = io.BytesIO()
    ds.to_netcdf(buf, engine="scipy")  # netCDF-3 bytes in memory
    return buf.getvalue()


def _paper():
    from spallkit.casefile import paper_case_text

    return paper_case_text()


def _edit(old, new):
    return _paper().replace(old, new)


P = _paper()
U = _unknown(P)
E = ["estimate", "{t}/noise.csv", "--case", "{unknown}"]
NOISE = {"noise.csv": _csv("t,ax,ay")}
S = "simulate"
SWEEP = ('base = "{case}"\ncompute = "modes"\ncage_steps = 16\n[axes]\n'
         '"operating.load_y_N" = [-300.0]\n')

class _Fifo:
    """A named pipe to create in place of a file: nobody writes to it, so reading blocks."""


@dataclass
class _Link:
    """A symbolic link to create in place of a file."""

    target: str


MISTAKES = [
    # encoding and files that are not case files
    Mistake("case latin-1", ["modes", "{t}/l1.toml"], "line 1, column 5: byte 0xfc is not UTF-8",
            {"l1.toml": _latin1(P)}),
    Mistake("simulate latin-1", [S, "{t}/l1.toml"], "not UTF-8", {"l1.toml": _latin1(P)}),
    Mistake("estimate --case latin-1", [*E[:3], "{t}/l1.toml"], "not UTF-8",
            {"l1.toml": _latin1(U), **NOISE}),
    Mistake("paper --case latin-1", ["paper", "--out", "{t}/rep", "--case", "{t}/l1.toml"],
            "not UTF-8", {"l1.toml": _latin1(P)}),
    Mistake("case check latin-1", ["case", "check", "{t}/l1.toml"], "not UTF-8",
            {"l1.toml": _latin1(P)}),
    Mistake("case is binary", ["modes", "{t}/rec.toml"], "binary file", {"rec.toml": _wav()}),
    Mistake("case is huge", ["modes", "{t}/big.toml"], "too large",
            {"big.toml": "# " + "x" * 2_000_000 + "\n"}),
    Mistake("case is a folder", ["modes", "{t}"], "is a folder"),
    Mistake("case is empty", ["modes", "{t}/empty.toml"], "missing table", {"empty.toml": ""}),
    Mistake("case check missing", ["case", "check", "{t}/none.toml"], "no such file"),
    Mistake("case subcommand", ["case", "frobnicate"], "No such command"),
    # physics and sizes
    Mistake("K tiny", ["modes", "{t}/c.toml"], "load_deflection_factor = 1e-30",
            {"c.toml": _edit("7.93e9", "1e-30")}),
    Mistake("load huge", ["modes", "{t}/c.toml"], "load_y_N = -1000000000.0",
            {"c.toml": _edit("load_y_N = -400.0", "load_y_N = -1e9")}),
    Mistake("deflection above ball radius", ["modes", "{t}/c.toml"], "more than its radius",
            {"c.toml": _edit("7.93e9", "1e6").replace("-400.0", "-2e6")}),
    Mistake("mass tiny", ["modes", "{t}/c.toml"], "inner_mass_kg",
            {"c.toml": _edit("inner_mass_kg = 0.3", "inner_mass_kg = 1e-30")}),
    Mistake("support stiffness huge", ["modes", "{t}/c.toml"], "support_stiffness_y_N_per_m",
            {"c.toml": _edit("support_stiffness_y_N_per_m = 740.2e3",
                             "support_stiffness_y_N_per_m = 1e30")}),
    Mistake("contact damping huge", ["modes", "{t}/c.toml"], "contact_damping_Ns_per_m",
            {"c.toml": _edit("contact_damping_ratio = 1e-5\n", "").replace(
                "# contact_damping_Ns_per_m = 158.1", "contact_damping_Ns_per_m = 1e30")}),
    Mistake("radius and diameter", ["modes", "{t}/c.toml"], "not both",
            {"c.toml": _edit("ball_radius_mm = 3.97", "ball_radius_mm = 3.97\n"
                             "ball_diameter_mm = 7.94")}),
    Mistake("negative diameter", ["modes", "{t}/c.toml"], "ball_diameter_mm = -7.94",
            {"c.toml": _edit("ball_radius_mm = 3.97", "ball_diameter_mm = -7.94")}),
    Mistake("pitch diameter too small", ["modes", "{t}/c.toml"], "must be smaller than",
            {"c.toml": _edit("pitch_radius_mm = 19.66", "pitch_diameter_mm = 5.0")}),
    Mistake("no ball size", ["modes", "{t}/c.toml"], "ball_diameter_mm",
            {"c.toml": _edit("ball_radius_mm = 3.97\n", "")}),
    # options: range and type
    Mistake("--duration nan", [S, "{case}", "--duration", "nan"], "finite"),
    Mistake("--duration inf", [S, "{case}", "--duration", "inf"], "finite"),
    Mistake("--duration text", [S, "{case}", "--duration", "two"], "not a number"),
    Mistake("--sample-rate nan", [S, "{case}", "--sample-rate", "nan"], "--sample-rate"),
    Mistake("--sample-rate 1 aliased", [S, "{case}", "--sample-rate", "1"], "aliased"),
    Mistake("case rate aliased", [S, "{t}/c.toml"], "[simulation] sample_rate_hz 100 Hz",
            {"c.toml": _edit("sample_rate_hz = 32768", "sample_rate_hz = 100")}),
    Mistake("--duration 1e-6 empty", [S, "{case}", "--duration", "1e-6"], "gives 1 sample"),
    Mistake("record beyond the disk", [S, "{case}", "--duration", "3600", "--sample-rate",
                                       "1e7", "--out", "{t}/big.nc"], "free"),
    Mistake("--calibration nan", [*E, "--calibration", "nan"], "--calibration", NOISE),
    Mistake("--depth-um nan", [*E, "--depth-um", "nan"], "--depth-um", NOISE),
    Mistake("--center-deg inf", [*E, "--center-deg", "inf"], "--center-deg", NOISE),
    # destinations
    Mistake("--out under a file", [S, "{case}", "--out", "{t}/notes.txt/x.csv"],
            "is a file, not a folder", {"notes.txt": "mine"}, keep=("notes.txt",)),
    Mistake("--out is a folder", [S, "{case}", "--out", "{t}/dir.csv"], "is a folder",
            {"dir.csv/keep": "mine"}, keep=("dir.csv/keep",)),
    Mistake("--out read-only", [S, "{case}", "--duration", "600", "--out", "/sys/x.csv"],
            "not writable"),
    Mistake("--out a case file", [S, "{case}", "--out", "{t}/c.toml"], "suffix must be",
            {"c.toml": P}, keep=("c.toml",)),
    Mistake("--plot missing folder", [*E, "--plot", "{t}/no/x.png"], "does not exist", NOISE),
    Mistake("--plot exists", [*E, "--plot", "{t}/x.png"], "--force",
            {**NOISE, "x.png": "mine"}, keep=("x.png",)),
    Mistake("--plot read-only", [*E, "--plot", "/sys/x.png"], "not writable", NOISE),
    Mistake("sweep --out a file", ["sweep", "{t}/s.toml", "--out", "{t}/README.md"],
            "is a file, not a folder", {"s.toml": SWEEP, "README.md": "# mine"},
            keep=("README.md",)),
    Mistake("sweep foreign sweep.nc", ["sweep", "{t}/s.toml", "--out", "{t}/res"],
            "did not write", {"s.toml": SWEEP, "res/sweep.nc": "mine"},
            keep=("res/sweep.nc",)),
    Mistake("sweep foreign sweep.json", ["sweep", "{t}/s.toml", "--out", "{t}/res"],
            "did not write", {"s.toml": SWEEP, "res/sweep.json": "{}"},
            keep=("res/sweep.json",)),
    Mistake("paper --out a file", ["paper", "--out", "{t}/notes.txt"], "is a file",
            {"notes.txt": "mine"}, keep=("notes.txt",)),
    Mistake("paper --out under a file", ["paper", "--out", "{t}/notes.txt/rep"], "is a file",
            {"notes.txt": "mine"}, keep=("notes.txt",)),
    Mistake("paper --out read-only", ["paper", "--out", "/sys/rep"], "/sys"),
    # signals: truncation, type, rate, format
    Mistake("wav cut in the data", [*E[:1], "{t}/cut.wav", *E[2:]], "truncated",
            {"cut.wav": _wav()[:4000]}),
    Mistake("wav cut in the header", [*E[:1], "{t}/cut.wav", *E[2:]], "header",
            {"cut.wav": _wav()[:30]}),
    Mistake("wav rate overridden", [*E[:1], "{t}/a.wav", *E[2:], "--sample-rate", "12000"],
            "disagrees with the WAV header", {"a.wav": _wav()}),
    Mistake("npz rate overridden", [*E[:1], "{t}/a.npz", *E[2:], "--sample-rate", "1000"],
            "disagrees", {"a.npz": _npz(ay=np.ones(5000), sample_rate_hz=np.array([FS]))}),
    Mistake("npy bool", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"],
            "true/false", {"a.npy": _npy(np.ones(5000, dtype=bool))}),
    Mistake("npy text", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"], "text",
            {"a.npy": _npy(np.array(["1.0", "2.0"] * 100))}),
    Mistake("npy complex", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"],
            "complex", {"a.npy": _npy(np.ones(5000) * (1 + 1j))}),
    Mistake("npy empty", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"],
            "no samples", {"a.npy": _npy(np.zeros(0))}),
    Mistake("npy 3-D", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"], "1-D or 2-D",
            {"a.npy": _npy(np.ones((10, 10, 10)))}),
    Mistake("npz without channels", [*E[:1], "{t}/a.npz", *E[2:], "--sample-rate", "1e4"],
            "no 1-D member", {"a.npz": _npz(m=np.ones((20, 20)))}),
    Mistake("npy truncated", [*E[:1], "{t}/a.npy", *E[2:], "--sample-rate", "1e4"],
            "not a readable NumPy file", {"a.npy": _npy(np.ones(5000))[:300]}),
    Mistake("csv named .wav", [*E[:1], "{t}/a.wav", *E[2:]], "its content is a text table",
            {"a.wav": _csv("t,ax,ay")}),
    Mistake("text named .mat", [*E[:1], "{t}/a.mat", *E[2:]], "its content is a text table",
            {"a.mat": _csv("t,ax,ay")}),
    Mistake("garbage .nc", [*E[:1], "{t}/a.nc", *E[2:]], "netCDF",
            {"a.nc": bytes(range(256)) * 4}),
    Mistake("sweep.nc as a record", [*E[:1], "{t}/sweep.nc", *E[2:]], "3 records",
            {"sweep.nc": _sweep_nc()}),
    Mistake("signal is a folder", [*E[:1], "{t}", *E[2:]], "is a folder"),
    Mistake("unknown suffix", [*E[:1], "{t}/a.xyz", *E[2:]], "looks like a text table",
            {"a.xyz": _csv("t,ax,ay")}),
    Mistake("csv ragged", [*E[:1], "{t}/a.csv", *E[2:]], "data row 3 has 2 values",
            {"a.csv": "t,ax,ay\n0,1,2\n1,2,3\n2,3\n"}),
    Mistake("csv empty field", [*E[:1], "{t}/a.csv", *E[2:]], "an empty field",
            {"a.csv": "t,ax,ay\n0,1,2\n1,,3\n"}),
    Mistake("csv header unknown", [*E[:1], "{t}/a.csv", *E[2:]],
            "--channel 't=Zeit,ax=Kanal 1,ay=Kanal 2'",
            {"a.csv": _csv("Zeit;Kanal 1;Kanal 2", sep=";").replace(".", ",")}),
    Mistake("csv in volts", [*E[:1], "{t}/a.csv", *E[2:]], "give --calibration",
            {"a.csv": _csv("t [s],ax [V],ay [V]")}),
    Mistake("csv in g and --calibration", [*E[:1], "{t}/a.csv", *E[2:], "--calibration",
                                           "9.81"], "drop --calibration",
            {"a.csv": _csv("t [s],ax [g],ay [g]")}),
    Mistake("csv empty", [*E[:1], "{t}/a.csv", *E[2:]], "empty", {"a.csv": ""}),
    Mistake("csv header only", [*E[:1], "{t}/a.csv", *E[2:]], "no numeric rows",
            {"a.csv": "t,ax,ay\n"}),
    Mistake("csv time with nan", [*E[:1], "{t}/a.csv", *E[2:]], "non-finite",
            {"a.csv": _csv("t,ax,ay").replace("0.000000000e+00", "nan", 1)}),
    Mistake("--channel t= missing", [*E, "--channel", "t=zeit"], "no channel 'zeit'", NOISE),
    Mistake("--channel empty", [*E, "--channel", "ay="], "needs a column", NOISE),
    Mistake("--channel unknown key", [*E, "--channel", "z=1"], "map to 'ax' or 'ay'", NOISE),
    Mistake("time in ms, unlabelled", [*E[:1], "{t}/a.csv", *E[2:]], "'t [ms]'",
            {"a.csv": _csv("t,ax,ay", fs=FS / 1e3)}),
    Mistake("paper rate aliased", ["paper", "--quick", "--out", "{t}/rep", "--case",
                                   "{t}/c.toml"], "aliased",
            {"c.toml": _edit("sample_rate_hz = 32768", "sample_rate_hz = 1000")}),
    Mistake("paper spectra finer than the record", ["paper", "--quick", "--out", "{t}/rep",
                                                    "--case", "{t}/c.toml"],
            "[spectrum] resolution_hz = 0.5",
            {"c.toml": _edit("resolution_hz = 128.0", "resolution_hz = 0.5")}),
    Mistake("shaft speed tiny", ["modes", "{t}/c.toml"], "shaft_speed_hz",
            {"c.toml": _edit("shaft_speed_hz = 20.0", "shaft_speed_hz = 1e-30")}),
    Mistake("load practically zero", ["modes", "{t}/c.toml"], "practically unloaded",
            {"c.toml": _edit("load_y_N = -400.0", "load_y_N = -1e-300")}),
    # issue 22, cause 10: odd inputs that ended in exit code 1 (or never ended)
    Mistake("case nested 5000 deep", ["modes", "{t}/deep.toml"], "nested too deeply",
            {"deep.toml": "x = " + "[" * 5000 + "\n"}),
    Mistake("case tables nested 5000 deep", ["case", "check", "{t}/deep.toml"],
            "nested too deeply", {"deep.toml": "x = " + "{ a = " * 5000 + "\n"}),
    Mistake("sweep nested 5000 deep", ["sweep", "{t}/deep.toml", "--out", "{t}/res"],
            "nested too deeply", {"deep.toml": "x = " + "[" * 5000 + "\n"}),
    Mistake("sweep base nested 5000 deep", ["sweep", "{t}/s.toml", "--out", "{t}/res"],
            "nested too deeply", {"s.toml": SWEEP.replace("{case}", "{t}/deep.toml"),
                                  "deep.toml": "x = " + "[" * 5000 + "\n"}),
    Mistake("fleet manifest nested 5000 deep", ["fleet", "{t}/deep.toml", "--out",
                                                "{t}/res"],
            "nested too deeply", {"deep.toml": "x = " + "[" * 5000 + "\n"}),
    Mistake("case is /dev/zero", ["modes", "/dev/zero"], "/dev/zero is a character device"),
    Mistake("estimate --case /dev/zero", [*E[:3], "/dev/zero"], "/dev/zero is a character device",
            NOISE),
    Mistake("case is a link to /dev/zero", ["modes", "{t}/zero.toml"], "is a character device",
            {"zero.toml": _Link("/dev/zero")}),
    Mistake("case is a FIFO", ["modes", "{t}/fifo.toml"], "is a named pipe (FIFO)",
            {"fifo.toml": _Fifo()}),
    Mistake("sweep file is a FIFO", ["sweep", "{t}/fifo.toml", "--out", "{t}/res"],
            "is a named pipe (FIFO)", {"fifo.toml": _Fifo()}),
    Mistake("time in ms, rate overridden", [*E[:1], "{t}/a.csv", *E[2:], "--sample-rate",
                                            "1000"], "disagrees",
            {"a.csv": _csv("t [ms],ax,ay", fs=FS / 1e3)}),
]


def _materialise(tmp: Path, m: Mistake) -> tuple[Path, list[str]]:
    folder = tmp / "".join(c if c.isalnum() else "_" for c in m.name)
    folder.mkdir()
    (folder / "paper.toml").write_text(P, encoding="utf-8")
    (folder / "unknown.toml").write_text(U, encoding="utf-8")
    for name, content in m.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, _Fifo):
            os.mkfifo(path)
            continue
        if isinstance(content, _Link):
            path.symlink_to(content.target)
            continue
        content = content.replace("{case}", str(folder / "paper.toml")).replace(
            "{t}", str(folder)) if isinstance(content, str) else content
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    args = [a.format(case=folder / "paper.toml", unknown=folder / "unknown.toml", t=folder)
            for a in m.args]
    return folder, args


@pytest.fixture(scope="module")
def mistakes_run(tmp_path_factory):
    """Every mistake, each in its own `python -m spallkit` process, two at a time."""
    tmp = tmp_path_factory.mktemp("mistakes")
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    jobs = {m.name: _materialise(tmp, m) for m in MISTAKES}
    before = {m.name: {k: (jobs[m.name][0] / k).read_bytes() for k in m.keep}
              for m in MISTAKES}

    def one(name):
        folder, args = jobs[name]
        r = subprocess.run([sys.executable, "-m", "spallkit", *args], capture_output=True,
                           text=True, timeout=120, env=env, cwd=folder)
        return name, r

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = dict(pool.map(one, jobs))
    return jobs, before, results


def test_catalogue_is_large():
    n = (len(CASE_MISTAKES) + len(SWEEP_MISTAKES) + len(signal_mistakes()) + 5 + 8 + 3
         + len(MISTAKES))
    assert n > 80, n


@pytest.mark.parametrize("m", MISTAKES, ids=[m.name for m in MISTAKES])
def test_mistake_through_the_command_line(mistakes_run, m):
    if "/sys/" in " ".join(m.args) and os.access("/sys", os.W_OK) and \
            Path("/sys").is_dir() and _writable("/sys"):
        pytest.skip("/sys is writable here")
    jobs, before, results = mistakes_run
    folder, args = jobs[m.name]
    r = results[m.name]
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (args, r.returncode, r.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert m.needle in lines[0], (m.needle, lines[0])
    assert "Traceback" not in r.stderr and r.stdout == ""
    for name, content in before[m.name].items():
        assert (folder / name).read_bytes() == content  # nothing the user had is lost
    assert not list(folder.rglob("*.part"))


def _writable(folder: str) -> bool:
    import tempfile

    try:
        fd, name = tempfile.mkstemp(dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


# --- issue 22: faults found on first use ---------------------------------------------------

def test_cause_1_a_record_longer_than_the_fixed_step_limit(tmp_path, capsys, paper_text,
                                                           monkeypatch):
    """The step limit was a fixed number of steps, which an hour-long record (~7e7 steps)
    could never finish. Here the floor is lowered to ~0.5 s of the paper's case, and a 2 s
    record to netCDF must still finish: the limit grows with the duration. (An hour itself
    at 32768 Hz would be gigabytes of netCDF: too large for a test.)"""
    import importlib

    import xarray as xr

    sim = importlib.import_module("spallkit.model.dynamics.simulate")  # not the function
    monkeypatch.setattr(sim, "MIN_STEP_LIMIT", 10_000)
    case = _case(tmp_path, paper_text)
    out = tmp_path / "long.nc"
    code, _, err = run(["simulate", str(case), "--duration", "2", "--out", str(out)], capsys)
    assert code == 0, err
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time_s"] == 2 * 32768 and np.isfinite(ds.ay.values).all()


@pytest.mark.parametrize("args", [[], ["case"]])
def test_cause_8_no_subcommand_prints_the_usage_as_usage(capsys, args):
    code, out, err = run(args, capsys)
    lines = err.rstrip("\n").splitlines()
    assert code == 2 and out == ""
    assert lines[0].startswith("Usage: spallkit") and "\\n" not in err and "error:" not in err
    assert "Commands:" in lines and any(line.split()[:1] == ["check" if args else "modes"]
                                        for line in lines)


def test_help_summaries_are_whole_sentences(capsys):
    """`spallkit --help` lists each command with its first sentence, which click cuts at the
    first ". ": a citation "(Eqs. 15 to 22)" in it cut the summary there."""
    for args in (["--help"], ["case", "--help"]):
        code, out, _ = run(args, capsys)
        assert code == 0
        commands = out[out.index("Commands:"):].splitlines()[1:]
        for line in commands:
            assert not line.rstrip().endswith(("(Eq.", "(Eqs.", "...")), line


@pytest.fixture(scope="module")
def pipe_inputs(tmp_path_factory, paper_text, good_signal):
    """A healthy baseline (the linearised assembly's response to roughness) for
    ``calibrate``, a record with the paper's 20 deg defect for ``estimate``."""
    from spallkit.casefile import paper_case

    from ..calibration.test_calibration import gaussian_record

    tmp = tmp_path_factory.mktemp("pipes")
    unknown = _case(tmp, _unknown(paper_text), "unknown.toml")
    rec = gaussian_record(paper_case().with_defect(None), seed=6)
    base = tmp / "baseline.csv"
    _write_csv(base, np.arange(rec.ay.size) / FS, [rec.ax, rec.ay], "t,ax,ay")
    sig = tmp / "defect.csv"
    _write_csv(sig, np.arange(len(good_signal)) / FS, [good_signal[:, 0], good_signal[:, 1]],
               "t,ax,ay")
    return {"calibrate": [str(base), "--case", str(unknown), "--force", "--out",
                          str(tmp / "cal.toml")],
            "estimate": [str(sig), "--case", str(unknown)]}


def test_cause_7_every_console_of_the_command_line_ends_a_closed_pipe_quietly():
    """The tables piped out (calibrate, estimate) go through a wide console of their own,
    whose closed pipe ended the command with rich's exit code 1 (the race of the real pipe
    below: whether the reader has gone before the table is written)."""
    from spallkit import console

    wide = console.wide()
    assert wide is console.out or type(wide).on_broken_pipe is console._Console.on_broken_pipe


@pytest.mark.parametrize("command", ["calibrate", "estimate"])
def test_cause_7_a_reader_that_closes_the_pipe_ends_the_command_quietly(pipe_inputs, command):
    """`spallkit calibrate ... | head -1`: the reader takes the first line and goes; the
    tables printed after it (on a wide console of their own) ended with exit code 1."""
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "spallkit", command, *pipe_inputs[command]],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    first = p.stdout.readline()  # as `head -1`
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=300)
    assert first and p.returncode == 0 and err == "", (p.returncode, err[-2000:])


def test_cause_9_fleet_on_sigterm_exits_143_through_the_one_exit_policy(tmp_path):
    """fleet had an interrupt handler of its own, which said "interrupted" and exited with
    130 on SIGTERM too; every command now ends through console.run's policy."""
    import signal
    import time

    from spallkit.testing.fleet_records import MachineSpec, linear, write_fleet

    write_fleet(tmp_path / "f", [MachineSpec("pump-1", linear(12.0, 0.5)),
                                 MachineSpec("fan-2", None)],
                days=[0.0, 7.0, 14.0, 21.0, 28.0, 35.0], duration_s=0.5)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "spallkit", "fleet",
                          str(tmp_path / "f" / "fleet.csv"), "--out", str(out), "--workers",
                          "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env, start_new_session=True)
    deadline = time.monotonic() + 240
    while not any((out / "records").glob("*.json")) and time.monotonic() < deadline \
            and p.poll() is None:
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)  # as `kill PID` or a service manager: the client only
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail("fleet still running 60 s after SIGTERM")
    lines = err.strip().splitlines()
    assert p.returncode == 143 and len(lines) == 1, (p.returncode, err[-2000:])
    assert lines[0].startswith("terminated; ") and f"records are saved in {out}" in lines[0]
    assert "--resume" in lines[0] and not (out / "report.html").exists()


@pytest.mark.parametrize("command", ["sweep", "fleet"])
def test_cause_5_workers_far_beyond_the_cores_are_refused_in_one_line(tmp_path, capsys,
                                                                     paper_text, command):
    """--workers 500 on 2 cores started 500 processes, hung for minutes and printed
    thousands of lines of Dask warnings; it is refused before a cluster starts."""
    from spallkit.parallel import WORKERS_PER_CORE, _cpu_count

    case = _case(tmp_path, paper_text)
    if command == "sweep":
        src = _case(tmp_path, f'base = "{case}"\ncompute = "modes"\ncage_steps = 16\n'
                    '[axes]\n"operating.load_y_N" = [-300.0]\n', "s.toml")
    else:
        np.savez(tmp_path / "2024-03-01.npz", ay=np.zeros(64), sample_rate_hz=[FS])
        src = _case(tmp_path, "path,machine,timestamp,case\n"
                    f"2024-03-01.npz,fan,2024-03-01,{case.name}\n", "fleet.csv")
    too_many = WORKERS_PER_CORE * _cpu_count() + 1
    code, _, err = run([command, str(src), "--out", str(tmp_path / "out"), "--workers",
                        str(too_many)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"error: --workers {too_many}: at most {too_many - 1} local workers")
    assert not (tmp_path / "out").exists()  # nothing made


def test_cause_16_sweep_force_starts_over_a_sweep_it_wrote(tmp_path, capsys, paper_text):
    """A second `sweep --force` into a folder of the same sweep was refused (it wanted
    --resume); --force starts over now, and replaces another sweep's folder too."""
    import xarray as xr

    case = _case(tmp_path, paper_text)
    sweep = _case(tmp_path, f'base = "{case}"\ncompute = "modes"\ncage_steps = 16\n[axes]\n'
                  '"operating.load_y_N" = [-300.0, -600.0]\n', "s.toml")
    out = tmp_path / "res"
    args = ["sweep", str(sweep), "--out", str(out), "--scheduler", "synchronous"]
    assert run(args, capsys)[0] == 0
    chunk = next((out / "chunks").glob("chunk-*.nc"))
    before = chunk.stat().st_mtime_ns
    code, _, err = run(args, capsys)
    assert code == 2 and "--resume" in err  # without --force: refused, nothing changed
    code, _, err = run([*args, "--force"], capsys)
    assert code == 0, err
    assert chunk.stat().st_mtime_ns != before  # recomputed, not kept
    other = _case(tmp_path, sweep.read_text().replace("-600.0", "-700.0"), "other.toml")
    code, _, err = run(["sweep", str(other), "--out", str(out), "--scheduler", "synchronous",
                        "--force"], capsys)
    assert code == 0, err
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert list(ds["operating.load_y_N"].values) == [-300.0, -700.0]
    code, _, err = run(["sweep", str(sweep), "--out", str(out), "--scheduler", "synchronous",
                        "--force", "--resume"], capsys)
    assert code == 2 and "belongs to a different sweep" in err  # resume never mixes sweeps


#: runs `python -m spallkit ARGS...` with SIGINT sent to itself as the import of MODULE
#: begins: an interrupt at that exact moment of the start-up, every time
_TRIP = """
import os, runpy, signal, sys
module = sys.argv[1]
class Trip:
    fired = False
    def find_spec(self, name, path=None, target=None):
        if name == module and not Trip.fired:
            Trip.fired = True
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Trip())
sys.argv = ["spallkit", *sys.argv[2:]]
runpy.run_module("spallkit", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("module", ["rich.console", "typer", "matplotlib", "pyparsing",
                                    "matplotlib.font_manager"])
def test_cause_17_ctrl_c_while_paper_loads_its_modules(tmp_path, module):
    """Ctrl-C while the command line loads (before its exit policy was in place: a
    KeyboardInterrupt traceback), or while `paper` imports matplotlib and pyparsing: one
    line, exit 130, no traceback."""
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", _TRIP, module, "paper", "--quick", "--out",
                        str(tmp_path / "rep")], capture_output=True, text=True, env=env,
                       timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 130 and len(lines) == 1, (r.returncode, r.stderr[-3000:])
    assert lines[0].startswith("interrupted; ") and "Traceback" not in r.stderr
    assert not (tmp_path / "rep" / "report.html").exists()


# --- cause 3: a full disk ------------------------------------------------------------------

def _disk_with(monkeypatch, free_bytes):
    """Every file system reports ``free_bytes`` available (a fake ``os.statvfs``)."""
    from types import SimpleNamespace

    monkeypatch.setattr(os, "statvfs", lambda path: SimpleNamespace(
        f_bavail=free_bytes // 4096, f_frsize=4096, f_bsize=4096))


def _fleet_csv(tmp_path, case):
    for day in ("2024-03-01", "2024-03-08"):
        np.savez(tmp_path / f"{day}.npz", ay=np.random.default_rng(0).normal(size=16384),
                 sample_rate_hz=[FS])
    return _case(tmp_path, "path,machine,timestamp,case\n"
                 f"2024-03-01.npz,fan,2024-03-01,{case.name}\n"
                 f"2024-03-08.npz,fan,2024-03-08,{case.name}\n", "fleet.csv")


@pytest.mark.parametrize("command", ["sweep", "paper", "fleet"])
def test_cause_3_folder_outputs_are_checked_for_free_space_first(tmp_path, capsys, paper_text,
                                                                  monkeypatch, command):
    case = _case(tmp_path, paper_text)
    out = tmp_path / "out"
    args = {"sweep": ["sweep", str(_case(tmp_path, f'base = "{case}"\ncompute = "modes"\n'
                                         'cage_steps = 16\n[axes]\n"operating.load_y_N" = '
                                         '[-300.0, -600.0]\n', "s.toml")),
                      "--scheduler", "synchronous"],
            "paper": ["paper", "--quick"],
            "fleet": ["fleet", str(_fleet_csv(tmp_path, case)), "--scheduler",
                      "synchronous"]}[command]
    _disk_with(monkeypatch, 200_000)  # 200 kB: less than any of them needs
    code, _, err = run([*args, "--out", str(out)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ") and "needs about" in err and "197 kB free" in err
    assert not out.exists()  # refused before anything was made


def test_cause_3_a_full_disk_is_said_to_be_full(tmp_path, capsys, paper_text, monkeypatch):
    """ENOSPC while a file is written, and the "Permission denied" that netCDF's HDF5 gives
    for a full disk, are both reported as a full disk; no temporary file is left."""
    import errno

    import spallkit.io.outputs
    import spallkit.io.writers

    case = _case(tmp_path, paper_text)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(spallkit.io.writers.np, "savetxt", full)
    out = tmp_path / "sig.csv"
    code, _, err = run(["simulate", str(case), "--duration", "0.01", "--out", str(out)],
                       capsys)
    assert code == 2 and err.startswith(f"error: cannot write {out}: disk full"), err
    assert len(err.strip().splitlines()) == 1 and "Permission" not in err
    assert not out.exists() and not list(tmp_path.glob(".sig.csv*"))
    monkeypatch.undo()

    import netCDF4

    def denied(self, *a, **k):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(netCDF4.Dataset, "createVariable", denied)
    _disk_with(monkeypatch, 0)  # 20 MB at the check: then the disk filled up
    monkeypatch.setattr(spallkit.io.outputs, "check_free_space", lambda *a, **k: None)
    out = tmp_path / "sig.nc"
    code, _, err = run(["simulate", str(case), "--duration", "0.01", "--out", str(out)],
                       capsys)
    assert code == 2 and err.startswith(f"error: cannot write {out}: disk full"), err
    assert not out.exists() and not list(tmp_path.glob(".sig.nc*"))


def test_cause_3_paper_leaves_no_figures_without_their_report(tmp_path, capsys, monkeypatch):
    import errno

    import spallkit.paper.report

    def full(*a, **k):  # the disk fills up as the report is written, after the figures
        raise OSError(errno.ENOSPC, "No space left on device", "report.html")

    monkeypatch.setattr(spallkit.paper.report, "render_report", full)
    out = tmp_path / "rep"
    code, _, err = run(["paper", "--quick", "--out", str(out)], capsys)
    assert code == 2 and err.startswith("error: disk full (report.html)"), err
    assert not out.exists()  # the folder was this run's: nothing of it is left
    (out).mkdir()
    (out / "notes.txt").write_text("mine")
    code, _, err = run(["paper", "--quick", "--out", str(out), "--force"], capsys)
    assert code == 2
    assert sorted(p.name for p in out.iterdir()) == [".spallkit-paper", "notes.txt"]


def test_cause_3_fleet_leaves_no_empty_records_folder(tmp_path, capsys, paper_text,
                                                      monkeypatch):
    import errno

    import spallkit.fleet.runner

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(spallkit.fleet.runner, "write_record", full)
    manifest = _fleet_csv(tmp_path, _case(tmp_path, paper_text))
    out = tmp_path / "out"
    code, _, err = run(["fleet", str(manifest), "--out", str(out), "--scheduler",
                        "synchronous"], capsys)
    assert code == 2 and "disk full" in err, err
    assert not out.exists()


# --- cause 6: two runs writing the same output ---------------------------------------------

def test_cause_6_a_second_run_writing_the_same_file_is_refused(tmp_path, paper_text):
    """Run A claims --out when it checks it and holds it until it ends; run B, started
    meanwhile with the same --out, is refused at once instead of replacing A's file."""
    import signal
    import time

    case = _case(tmp_path, paper_text)
    out = tmp_path / "sig.csv"
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    a = subprocess.Popen([sys.executable, "-m", "spallkit", "simulate", str(case),
                          "--duration", "600", "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    lock = tmp_path / ".sig.csv.lock"
    deadline = time.monotonic() + 120
    while not lock.exists() and time.monotonic() < deadline and a.poll() is None:
        time.sleep(0.05)
    try:
        b = subprocess.run([sys.executable, "-m", "spallkit", "simulate", str(case),
                            "--duration", "0.05", "--out", str(out)], capture_output=True,
                           text=True, env=env, timeout=120)
    finally:
        a.send_signal(signal.SIGINT)
        _, a_err = a.communicate(timeout=60)
    assert b.returncode == 2 and len(b.stderr.strip().splitlines()) == 1, b.stderr
    assert f"{out} is being written by another run (process {a.pid})" in b.stderr
    assert a.returncode == 130, a_err
    assert not out.exists() and not lock.exists() and not list(tmp_path.glob(".sig.csv*"))


@pytest.mark.parametrize("there_before", [False, True])
def test_cause_6_the_final_rename_never_clobbers_a_file_made_meanwhile(tmp_path, there_before):
    """Another process (one that takes no lock) writes the destination while this run
    works: the finished output is dropped with an error, and the other file is kept."""
    from spallkit.errors import SpallkitError
    from spallkit.io.locks import release_all
    from spallkit.io.outputs import atomic_write, check_output_file

    out = tmp_path / "x.csv"
    if there_before:
        out.write_text("old\n")
    try:
        check_output_file(out, force=True)  # the run begins
        out.unlink(missing_ok=True)
        (tmp_path / "other").write_text("theirs\n")
        os.rename(tmp_path / "other", out)  # another process's output, meanwhile
        with pytest.raises(SpallkitError, match="was written by another process while"), \
                atomic_write(out) as tmp:
            tmp.write_text("ours\n")
        assert out.read_text() == "theirs\n" and not list(tmp_path.glob(".x.csv*"))
        check_output_file(out, force=True)  # unchanged since the check: replaced
        with atomic_write(out) as tmp:
            tmp.write_text("ours\n")
        assert out.read_text() == "ours\n" and not list(tmp_path.glob(".x.csv*"))
    finally:
        release_all()


@pytest.mark.parametrize("command", ["fleet", "paper", "sweep"])
def test_cause_6_a_folder_another_run_writes_is_refused(tmp_path, capsys, paper_text, command):
    """Another process holds the output folder (as a running `spallkit fleet`, `paper` or
    `sweep` does): this run is refused at once and makes nothing."""
    case = _case(tmp_path, paper_text)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from spallkit.io.locks import claim; "
         "claim(sys.argv[1]); print('held', flush=True); time.sleep(120)", str(out)],
        stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline() == "held\n"
        args = {"fleet": ["fleet", str(_fleet_csv(tmp_path, case)), "--scheduler",
                          "synchronous"],
                "paper": ["paper", "--quick"],
                "sweep": ["sweep", str(_case(tmp_path, f'base = "{case}"\ncompute = "modes"\n'
                                             '[axes]\n"operating.load_y_N" = [-300.0]\n',
                                             "s.toml")), "--scheduler", "synchronous"]}
        code, _, err = run([*args[command], "--out", str(out)], capsys)
    finally:
        holder.kill()
        holder.wait()
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"{out} is being written by another run (process {holder.pid})" in err
    assert not out.exists()

"""A catalogue of user mistakes across case files, sweep files, signals and CLI options.

Each one must end the command with exit code 2 and a single line ``error: ...`` that names
what is wrong, with no traceback, and must leave no output file behind.
"""

import sys

import numpy as np
import pytest

from spallkit import cli

FS = 32768.0


def run(args, capsys):
    argv = sys.argv
    sys.argv = ["spallkit", *args]
    try:
        cli.main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.argv = argv
    captured = capsys.readouterr()
    return code, captured.out, captured.err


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
    monkeypatch.setattr(dynamics, "simulate", functools.partial(dynamics.simulate,
                                                                max_steps=50))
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

"""Issue 13, items 1, 2 and 5: Ctrl-C, SIGTERM, killed runs and closed pipes, on real
``python -m spallkit`` processes.

An interrupt ends the command promptly with one line and exit code 130 (SIGTERM: 143),
leaves no output and no temporary file; a sweep says how to resume and its workers print
nothing; a temporary file left by a killed run is removed by the next write; a reader that
closes the pipe early ends the command quietly.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from spallkit.casefile import paper_case_text

SRC = Path(__file__).resolve().parents[2] / "src"
ENV = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.fixture
def case(tmp_path) -> Path:
    p = tmp_path / "paper.toml"
    p.write_text(paper_case_text(), encoding="utf-8")
    return p


def start(*args, cwd) -> subprocess.Popen:
    # a session of its own: killpg then reaches the process and its children, as Ctrl-C in
    # a terminal reaches the foreground process group
    return subprocess.Popen([sys.executable, "-m", "spallkit", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, cwd=cwd, start_new_session=True)


def wait_for(predicate, timeout: float, proc: subprocess.Popen) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"ended early ({proc.returncode}): {err[-1500:]}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the condition never came")


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str, float]:
    t0 = time.monotonic()
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"still running {timeout} s after the signal (it hangs)")
    return proc.returncode, out, err, time.monotonic() - t0


def test_ctrl_c_during_a_simulation(case, tmp_path):
    out = tmp_path / "sig.csv"
    p = start("simulate", case, "--duration", "600", "--out", out, cwd=tmp_path)
    time.sleep(3.0)  # imports and checks done: integrating
    os.killpg(p.pid, signal.SIGINT)
    code, stdout, stderr, took = finish(p, 10)
    assert code == 130 and took < 5, (code, took, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted"), stderr
    assert "nothing was written" in lines[0]
    assert not out.exists() and not list(tmp_path.glob(".*.part"))


def test_ctrl_c_while_the_netcdf_is_written(case, tmp_path):
    out = tmp_path / "big.nc"
    p = start("simulate", case, "--duration", "20", "--out", out, cwd=tmp_path)

    def writing() -> bool:
        return any(f.stat().st_size > 0 for f in tmp_path.glob(".big.nc.*.part"))

    wait_for(writing, 120, p)
    os.killpg(p.pid, signal.SIGINT)
    code, _, stderr, took = finish(p, 20)
    assert code == 130 and took < 10, (code, took, stderr)
    assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr
    assert not out.exists() and not list(tmp_path.glob(".*.part"))


def test_sigterm_unwinds_like_ctrl_c(case, tmp_path):
    out = tmp_path / "sig.csv"
    p = start("simulate", case, "--duration", "600", "--out", out, cwd=tmp_path)
    time.sleep(3.0)
    p.send_signal(signal.SIGTERM)
    code, _, stderr, _ = finish(p, 10)
    assert code == 143 and stderr.strip().startswith("terminated"), (code, stderr)
    assert not list(tmp_path.glob(".*.part"))


def test_ctrl_c_during_paper(tmp_path):
    p = start("paper", "--quick", "--out", tmp_path / "rep", cwd=tmp_path)
    time.sleep(4.0)
    os.killpg(p.pid, signal.SIGINT)
    code, _, stderr, took = finish(p, 15)
    assert code == 130 and len(stderr.strip().splitlines()) == 1, (code, stderr)
    assert "run the same command again" in stderr
    assert not list((tmp_path / "rep").glob(".*.part"))


def test_stale_temporaries_of_killed_runs_are_removed(case, tmp_path):
    from spallkit.io.outputs import _HOST

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = tmp_path / f".sig.csv.{_HOST}-{dead}-abc123.part"
    stale.write_bytes(b"\0" * 1000)  # what kill -9 leaves behind
    old = tmp_path / ".sig.csv.4qmp08j_.part"  # the name an earlier version gave them
    old.write_bytes(b"\0" * 1000)
    hours_ago = time.time() - 7200
    os.utime(old, (hours_ago, hours_ago))
    r = subprocess.run([sys.executable, "-m", "spallkit", "simulate", str(case), "--duration",
                        "0.05", "--out", str(tmp_path / "sig.csv")], capture_output=True,
                       text=True, env=ENV, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    assert not stale.exists() and not old.exists() and (tmp_path / "sig.csv").is_file()
    assert r.stderr.count("left by an interrupted run") == 2


def test_ctrl_c_in_a_terminal_during_a_sweep_then_resume(case, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{case}"\ncompute = "simulate"\nduration_s = 0.4\nchunk_size = 2\n'
                     '[axes]\n"defect.extent_deg" = { start = 10.0, stop = 100.0, num = 60 }\n')
    out = tmp_path / "res"
    p = start("sweep", sweep, "--out", out, "--workers", "2", cwd=tmp_path)
    wait_for(lambda: any((out / "chunks").glob("chunk-*.nc")), 120, p)
    os.killpg(p.pid, signal.SIGINT)  # the whole group: client and workers, as a terminal
    code, _, stderr, took = finish(p, 30)
    lines = stderr.strip().splitlines()
    assert code == 130 and took < 15, (code, took, stderr)
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert "chunks are saved in" in lines[0] and f"--out {out} --resume" in lines[0]
    assert not (out / "sweep.nc").exists()
    r = subprocess.run([sys.executable, "-m", "spallkit", "sweep", str(sweep), "--out", str(out),
                        "--resume", "--workers", "2"], capture_output=True, text=True, env=ENV,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0 and (out / "sweep.nc").is_file(), r.stderr


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_a_closed_pipe_ends_quietly(case, tmp_path, extra):
    p = subprocess.Popen([sys.executable, "-m", "spallkit", "modes", str(case), *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=tmp_path)
    p.stdout.close()  # the reader is gone before the first line (`| head -0`, `| true`)
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert p.returncode == 0 and err == "", (p.returncode, err)


def test_ctrl_c_inside_compiled_code_is_an_interrupt(capsys):
    """Ctrl-C while a numba kernel runs surfaces as a SystemError ("... returned a result
    with an exception set") whose cause is the KeyboardInterrupt: it exits 130 with the
    one interrupt line, not as an internal error."""
    from spallkit import console

    def kernel_interrupted(**_):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(<function kernel>) returned a result with an "
                              "exception set") from exc

    with pytest.raises(SystemExit) as stop:
        console._run(kernel_interrupted, [])
    assert stop.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error" not in err[0]


def test_an_interrupt_inside_a_finalizer_still_ends_the_command():
    """Python discards an exception raised in a weakref callback or ``__del__`` ("Exception
    ignored in ..."): a Ctrl-C whose handler happened to run there was lost, and the
    command ran on to exit 0 (seen once in ``paper`` on a loaded machine). The exit policy
    delivers it again: 130, the one line, and the command stops there."""
    program = textwrap.dedent("""
        import time, weakref
        import typer
        from spallkit import console

        app = typer.Typer()

        class Thing:
            pass

        def callback(ref):
            raise KeyboardInterrupt  # as if Ctrl-C's handler had run inside the callback

        @app.command()
        def go():
            thing = Thing()
            keep = weakref.ref(thing, callback)
            del thing
            time.sleep(0.5)
            print("ran to the end", keep)

        console.run(app)
    """)
    r = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                       env=ENV, timeout=60)
    assert r.returncode == 130, (r.returncode, r.stderr)
    assert "ran to the end" not in r.stdout
    assert r.stderr.strip().splitlines()[-1].startswith("interrupted; ")

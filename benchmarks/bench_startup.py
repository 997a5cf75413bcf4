"""Benchmark: start-up latency of the command line (issue 13, items 16 and 17).

Side by side, in one run:

1. ``spallkit --help`` end to end (a new process), against a bare ``python -c pass``;
   target <= 0.3 s.
2. ``spallkit simulate paper.toml --duration 2.1 --out x.csv`` end to end, against the same
   simulation and CSV write (a) in this process, already imported and compiled (the
   in-process baseline of the target: <= 0.5 s more), and (b) as a plain Python script in
   a new process (imports and numba's cache load included, no command line): what the
   command line itself adds.
3. What the end-to-end run spends importing: the largest modules by ``python -X
   importtime`` of the same command.
4. With ``--first-run``: ``spallkit paper --quick`` with an empty numba cache (every kernel
   compiled) against the same with the cache warm (about a minute on 2 cores).

Run from the repository root:
    python -m benchmarks.bench_startup [--repeat 5] [--first-run]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "src" / "spallkit" / "data" / "paper.toml"

SCRIPT = """
from spallkit.casefile import load_case
from spallkit.io.writers import write_csv
from spallkit.model.dynamics import simulate
case = load_case({case!r})
r = simulate(case, duration_s=2.1)
a = r.sensor_acceleration
write_csv({out!r}, {{"t": r.time_s, "ax": a[:, 0], "ay": a[:, 1]}})
"""


def _env(**extra: str) -> dict[str, str]:
    """The environment of the timed child processes: this tree's ``src`` first on
    ``PYTHONPATH``, so that a new ``python -m spallkit`` times this checkout's code and
    not whatever spallkit the interpreter has installed (a child does not inherit this
    process's ``sys.path``)."""
    env = dict(os.environ)
    src = str(ROOT / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra)
    return env


def wall(args: list[str], *, repeat: int, env: dict | None = None, cwd: str | None = None,
         before=None) -> float:
    """Median wall time of ``repeat`` runs of a command, in seconds."""
    times = []
    for _ in range(repeat):
        if before is not None:
            before()
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True, env=env or _env(), cwd=cwd)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def in_process(out: Path, *, repeat: int) -> float:
    """The simulation and CSV write of the command, in this process (warm)."""
    # the same code as the children of _env(): this tree's src, not an installed copy
    sys.path.insert(0, str(ROOT / "src"))
    from spallkit.casefile import load_case
    from spallkit.io.writers import write_csv
    from spallkit.model.dynamics import simulate

    def once() -> None:
        out.unlink(missing_ok=True)
        case = load_case(PAPER)
        r = simulate(case, duration_s=2.1)
        a = r.sensor_acceleration
        write_csv(out, {"t": r.time_s, "ax": a[:, 0], "ay": a[:, 1]})

    once()  # compile or load the kernels
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        once()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def import_costs(tmp: Path, top: int = 8) -> list[tuple[float, str]]:
    """The ``top`` largest cumulative import times (s) of the simulate command."""
    out = tmp / "imp.csv"
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "spallkit", "simulate",
                        str(PAPER), "--duration", "0.05", "--out", str(out)],
                       capture_output=True, text=True, env=_env(), check=True)
    rows = []
    for line in r.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cum_us, name = line.removeprefix("import time:").split("|", 2)
        depth = (len(name) - len(name.lstrip()) - 1) // 2
        if depth <= 1:  # top-level imports and their direct children
            rows.append((int(cum_us) / 1e6, name.strip()))
    return sorted(rows, reverse=True)[:top]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--first-run", action="store_true",
                        help="also time spallkit paper --quick with an empty numba cache")
    opts = parser.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        out = tmp / "x.csv"
        # warm the kernels' cache once, so that every timed run finds it
        subprocess.run([py, "-m", "spallkit", "simulate", str(PAPER), "--duration", "0.05",
                        "--out", str(out), "--force"], check=True, capture_output=True,
                       env=_env())
        bare = wall([py, "-c", "pass"], repeat=opts.repeat)
        helps = wall([py, "-m", "spallkit", "--help"], repeat=opts.repeat)
        print(f"spallkit --help            {helps:6.3f} s   (python -c pass: {bare:.3f} s;"
              f" +{helps - bare:.3f} s)   target <= 0.3 s: {'met' if helps <= 0.3 else 'MISSED'}")

        def clean() -> None:
            out.unlink(missing_ok=True)

        cli = wall([py, "-m", "spallkit", "simulate", str(PAPER), "--duration", "2.1",
                    "--out", str(out)], repeat=opts.repeat, before=clean)
        script = tmp / "sim.py"
        script.write_text(SCRIPT.format(case=str(PAPER), out=str(out)))
        cold = wall([py, str(script)], repeat=opts.repeat, before=clean)
        warm = in_process(out, repeat=opts.repeat)
        print(f"simulate --duration 2.1 --out x.csv, end to end  {cli:6.3f} s")
        print(f"  same as a Python script (new process)           {cold:6.3f} s   CLI adds "
              f"{cli - cold:+.3f} s")
        print(f"  same in this process (imported, compiled)       {warm:6.3f} s   CLI is "
              f"{cli - warm:+.3f} s more, {cli / warm:.1f}x   target <= +0.5 s: "
              f"{'met' if cli - warm <= 0.5 else 'MISSED'}")
        print("  largest imports of the command (cumulative):")
        for seconds, name in import_costs(tmp):
            print(f"    {seconds:6.3f} s  {name}")
        if opts.first_run:
            cache = tmp / "numba-cache"
            args = [py, "-m", "spallkit", "paper", "--quick", "--out", str(tmp / "p"),
                    "--force"]
            first = wall(args, repeat=1, env=_env(NUMBA_CACHE_DIR=str(cache)))
            again = wall(args, repeat=1, env=_env(NUMBA_CACHE_DIR=str(cache)))
            print(f"spallkit paper --quick: first run (empty numba cache) {first:6.1f} s, "
                  f"then {again:6.1f} s (compiling: {first - again:.1f} s)")


if __name__ == "__main__":
    main()

"""Benchmark: sweeps on dask.distributed (issue: sweeps at scale).

1. Throughput in points/s of ``compute = "modes"`` (360 cage angles) and ``"simulate"``
   (0.5 s signals) on a LocalCluster of 1 and 2 worker processes, measured on a warm
   cluster (workers started and their compiled kernels loaded), and the scaling efficiency
   of 2 workers over 1 (target >= 1.8x).
2. The overhead check: a 10,000-point ``modes`` sweep end to end with 2 workers, cluster
   start, validation, chunk files and ``sweep.nc`` included (target < 60 s).

Run from the repository root:
    python -m benchmarks.bench_sweep [--modes-points 2000] [--simulate-points 320]
      [--overhead-points 10000] [--overhead-cage-steps 360] [--skip-overhead]
Numbers are noisy on a shared 2-core machine: the client and the scheduler share the cores
with the workers, and so does anything else running. The overhead check therefore also
prints CPU seconds (client, workers), which do not depend on the other load.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one thread per worker process, as Dask's nanny does

from spallkit.casefile import paper_case, paper_case_text  # noqa: E402
from spallkit.model.modes import modal_analysis  # noqa: E402
from spallkit.sweep import run_sweep  # noqa: E402


def sweep_file(folder: Path, name: str, body: str) -> Path:
    path = folder / f"{name}.toml"
    path.write_text('base = "paper.toml"\n' + body, encoding="utf-8")
    return path


def modes_sweep(folder: Path, n: int, name: str = "modes", cage_steps: int = 360) -> Path:
    return sweep_file(folder, name, f'compute = "modes"\ncage_steps = {cage_steps}\n[axes]\n'
                      f'"defect.extent_deg" = {{ start = 5.0, stop = 100.0, num = {n} }}\n')


def simulate_sweep(folder: Path, n: int, duration: float, name: str = "simulate") -> Path:
    return sweep_file(folder, name, f'compute = "simulate"\nduration_s = {duration}\n[axes]\n'
                      f'"defect.extent_deg" = {{ start = 5.0, stop = 100.0, num = {n} }}\n')


def timed(path: Path, out: Path, **kw) -> float:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    ds = run_sweep(path, out_dir=out, **kw)
    wall = time.perf_counter() - t0
    failed = int(ds.attrs["n_failed"])
    if failed:
        print(f"    ({failed} of {ds.attrs['n_points']} points failed)")
    return wall


def _cpu() -> tuple[float, float]:
    """CPU seconds of this process and of its finished children (the worker processes)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--modes-points", type=int, default=2000)
    ap.add_argument("--simulate-points", type=int, default=320)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--overhead-points", type=int, default=10_000)
    ap.add_argument("--overhead-cage-steps", type=int, default=360)
    ap.add_argument("--skip-overhead", action="store_true")
    args = ap.parse_args()

    from dask.distributed import LocalCluster

    folder = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    (folder / "paper.toml").write_text(paper_case_text(), encoding="utf-8")
    case = paper_case()
    modal_analysis(case).summary()
    t0 = time.perf_counter()
    for _ in range(50):
        modal_analysis(case, cage_steps=360).summary()
    per_point = (time.perf_counter() - t0) / 50
    print(f"sweep benchmark, {os.cpu_count()} cores; one modes point (360 cage angles) "
          f"in this process: {per_point * 1e3:.2f} ms")

    m_path = modes_sweep(folder, args.modes_points)
    s_path = simulate_sweep(folder, args.simulate_points, args.duration)
    warm = modes_sweep(folder, 64, "warm", cage_steps=16)
    warm_sim = simulate_sweep(folder, 8, 0.01, "warm_sim")
    rates: dict[tuple[str, int], float] = {}
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=":0") as cluster:
            address = cluster.scheduler_address
            timed(warm, folder / "out-warm", scheduler=address)  # load kernels everywhere
            timed(warm_sim, folder / "out-warm", scheduler=address)
            wall = timed(m_path, folder / "out-m", scheduler=address)
            rates["modes", n] = args.modes_points / wall
            print(f"  modes, {n} worker(s): {args.modes_points} points in {wall:6.2f} s = "
                  f"{rates['modes', n]:7.1f} points/s")
            wall = timed(s_path, folder / "out-s", scheduler=address)
            rates["simulate", n] = args.simulate_points / wall
            print(f"  simulate {args.duration:g} s, {n} worker(s): {args.simulate_points} "
                  f"points in {wall:6.2f} s = {rates['simulate', n]:7.1f} points/s")
    for kind in ("modes", "simulate"):
        ratio = rates[kind, 2] / rates[kind, 1]
        print(f"  scaling {kind}: {ratio:.2f}x on 2 workers (efficiency {ratio / 2:.0%}; "
              f"target >= 1.8x: {'met' if ratio >= 1.8 else 'MISSED'})")

    if not args.skip_overhead:
        n, steps = args.overhead_points, args.overhead_cage_steps
        path = modes_sweep(folder, n, "overhead", cage_steps=steps)
        own0, kids0 = _cpu()
        wall = timed(path, folder / "out-overhead", workers=2)
        own1, kids1 = _cpu()
        ideal = n * per_point / 2 if steps == 360 else float("nan")
        print(f"  overhead check: {n} modes points ({steps} cage angles), 2 workers, end to "
              f"end (cluster start, validation, chunk files, sweep.nc): {wall:.1f} s = "
              f"{n / wall:.0f} points/s; compute alone {ideal:.1f} s "
              f"(target < 60 s: {'met' if wall < 60 else 'MISSED'})")
        # CPU seconds do not depend on what else runs on the machine: (client + workers) / 2
        # is the wall time an otherwise idle 2-core machine would need.
        print(f"    CPU: client + scheduler {own1 - own0:.1f} s, workers {kids1 - kids0:.1f} s "
              f"-> {((own1 - own0) + (kids1 - kids0)) / 2:.1f} s on an idle 2-core machine")
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()

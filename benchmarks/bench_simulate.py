"""Benchmark: time-domain simulation of the paper case (issue: fast nonlinear simulation).

In one run, on one core:
1. spallkit's compiled Dormand-Prince integrator, 2.1 s at 32,768 Hz (20 deg defect);
2. the baseline: ``scipy.integrate.solve_ivp(method="RK45", rtol=1e-6, atol=1e-12,
   max_step=1/fs)`` on the plain-numpy right-hand side;
3. the tight reference: ``solve_ivp(method="DOP853", rtol=1e-10)`` on the same right-hand side;
and the accuracy of 1 and 2 against 3 (RMS of the acceleration difference over the RMS of
the signal), the speed ratio, and the batch throughput for 64 cases.

Run:  python benchmarks/bench_simulate.py [--duration 2.1] [--batch-duration 0.5]
The reference takes a few minutes for 2.1 s; --duration 0.2 is a quick look.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of, pin_one_core  # noqa: E402

pin_one_core()

import numpy as np  # noqa: E402

from spallkit.casefile import paper_case  # noqa: E402
from spallkit.model.defect import SquareDefect  # noqa: E402
from spallkit.model.dynamics import simulate, simulate_batch  # noqa: E402
from spallkit.model.dynamics.reference import reference_accelerations  # noqa: E402


def rel_rms(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((a - ref) ** 2, axis=0)) / np.sqrt(np.mean(ref**2, axis=0))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=2.1)
    ap.add_argument("--batch-duration", type=float, default=0.5)
    args = ap.parse_args()
    case = paper_case()
    fs = case.simulation.sample_rate_hz
    dur = args.duration
    simulate(case, duration_s=0.01)  # warm-up (numba cache load)

    t_sk = best_of(lambda: simulate(case, duration_s=dur), repeat=5)
    res = simulate(case, duration_s=dur)
    ours = res.sensor_acceleration

    t0 = time.process_time()
    _, base, base_nfev = reference_accelerations(case, duration_s=dur, sample_rate_hz=fs,
                                                 method="RK45", rtol=1e-6, atol=1e-12,
                                                 max_step=1.0 / fs)
    t_base = time.process_time() - t0
    t0 = time.process_time()
    _, ref, ref_nfev = reference_accelerations(case, duration_s=dur, sample_rate_hz=fs)
    t_ref = time.process_time() - t0

    e_sk, e_base = rel_rms(ours, ref), rel_rms(base, ref)
    print(f"simulation benchmark: paper case, 20 deg defect, {dur} s at {fs:.0f} Hz, one core")
    print(f"  spallkit DOPRI5 (rtol {case.simulation.rtol:g}): {t_sk:8.3f} s  "
          f"{t_sk / dur * 1e3:7.1f} ms per simulated s  {res.steps} steps, "
          f"{res.rhs_evaluations} RHS  error x {e_sk[0]:.1e}, y {e_sk[1]:.1e}")
    print(f"  scipy RK45 baseline (rtol 1e-6, max_step 1/fs): {t_base:8.2f} s  "
          f"{base_nfev} RHS  error x {e_base[0]:.1e}, y {e_base[1]:.1e}")
    print(f"  scipy DOP853 reference (rtol 1e-10): {t_ref:8.2f} s  {ref_nfev} RHS")
    met = t_base / t_sk >= 500 and np.all(e_sk <= e_base)
    print(f"  speed-up over the baseline: {t_base / t_sk:7.0f}x  (target >= 500x at equal or "
          f"better accuracy: {'met' if met else 'MISSED'})")

    extents = np.linspace(5.0, 120.0, 64)
    cases = [case.with_defect(SquareDefect(math.radians(e), 50e-6, math.radians(270.0)))
             for e in extents]
    bd = args.batch_duration
    t0 = time.perf_counter()
    out = simulate_batch(cases, duration_s=bd, workers=1)
    wall = time.perf_counter() - t0
    ok = sum(r.success for r in out)
    print(f"  batch: 64 cases (extents 5-120 deg) x {bd} s on one core: {wall:.2f} s, "
          f"{64 * bd / wall:.1f} simulated s per CPU s ({ok}/64 succeeded)")


if __name__ == "__main__":
    main()

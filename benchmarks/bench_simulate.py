"""Benchmark: time-domain simulation of the paper case (issue 14: fast nonlinear simulation).

In one run, on one core, all on the paper case (20 deg square outer-race defect, no slip):
1. spallkit's compiled integrator, record of ``--duration`` s at 32,768 Hz, at the case's
   rtol, at the rtol that matches the accuracy of the former 5th-order integrator and at
   looser ones (a work-precision comparison: the speed-up that counts is the best one at
   an accuracy at least the baseline's), and the compiled right-hand side's cost per call;
2. the lean baseline a competent user would write: a vectorised numpy right-hand side for
   exactly this case (square outer-race defect, no slip, no resonator: Eqs. 7-9, 13, 14
   with the total-derivative dashpot) under ``scipy.integrate.solve_ivp(method="RK45",
   rtol=1e-6, atol=1e-12, max_step=1/fs)``, accelerations from one vectorised call at the
   output states;
3. spallkit's general plain-numpy twin under the same solve_ivp settings (``--twin``);
4. the tight reference: ``solve_ivp(method="DOP853", rtol=1e-10, atol=1e-16)`` on the lean
   right-hand side (checked equal to spallkit's twin before timing);
and the accuracy of 1-3 against 4 (RMS of the acceleration difference over the RMS of the
signal), the speed ratios, and the batch throughput for 64 cases.

Run from the repository root:
    python -m benchmarks.bench_simulate [--duration 2.1] [--batch-duration 0.5] [--twin]
The reference takes about a minute per simulated second; --duration 0.2 is a quick look.
"""

from __future__ import annotations

import argparse
import math
import time

from benchmarks._common import best_of, pin_one_core

pin_one_core()

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from spallkit.casefile import paper_case  # noqa: E402
from spallkit.model.bearing import cage_speed  # noqa: E402
from spallkit.model.defect import SquareDefect, race_radius  # noqa: E402
from spallkit.model.dynamics import (  # noqa: E402
    build_system,
    equations_of_motion,
    initial_state,
    simulate,
    simulate_batch,
)
from spallkit.model.dynamics.reference import reference_accelerations  # noqa: E402

#: all timings are this process's CPU time: the benchmark is single-threaded (pinned to one
#: core) and CPU time does not count the time other processes hold that core
CLOCK = time.process_time
TARGET = 1000.0  # issue 14, item 6: speed-up over the lean baseline at equal accuracy
#: rtol at which the 8th-order integrator matches the accuracy of the 5th-order one it
#: replaced (at rtol 5e-7: 3.1e-5 in x, 2.5e-5 in y on this case over 2.1 s)
FORMER_ACCURACY_RTOL = 1e-5
#: looser tolerances of the work-precision comparison: speed-up is compared at equal
#: accuracy, so the integrator is also run at tolerances nearer the baseline's error
#: (E. Hairer and G. Wanner, Solving ODEs II, Sec. IV.10, "work-precision diagrams")
WORK_PRECISION_RTOLS = (2e-5, 3e-5, 5e-5, 1e-4)


def rhs_ns_per_call(system, calls: int = 1_000_000) -> dict:
    """Nanoseconds per call of the compiled right-hand side over one record's states
    (``t`` sweeping 0.4 s, so the balls move through the load zone and the defect)."""
    from numba import njit

    from spallkit.model._numba import motion as mo

    @njit
    def loop_public(par, y, n, dt):
        d, q, acc = np.empty(y.size), np.empty(int(par[mo.P_NB])), 0.0
        for i in range(n):
            mo.equations_of_motion(i * dt, y, par, d, q)
            acc += d[5]
        return acc

    y = initial_state(system)
    out = {}
    loop_public(system.par, y, 10, 1e-6)
    out["equations_of_motion"] = best_of(
        lambda: loop_public(system.par, y, calls, 0.4 / calls), repeat=5, clock=CLOCK) / calls * 1e9
    if hasattr(mo, "staged_forces"):  # the parts the 8th-order integrator calls per stage
        from spallkit.model._numba.dop853_tableau import C

        @njit
        def loop_staged(par, y, mode, n, dt):
            d, q, dl, acc = np.empty(y.size), np.empty(mode.size // 2), np.empty(
                mode.size // 2), 0.0
            terms = np.empty(16 * mo.N_TERMS)
            for i in range(n // 12):
                mo.stage_terms(12 * i * dt, 12 * dt, C, 1, 13, par, terms)
                for s in range(1, 12):
                    mo.staged_forces(terms, s, y, par, mode, d, q)
                    acc += d[5]
                mo.staged_equations_of_motion(terms, 12, y, par, mode, d, q, dl)
            return acc

        mode = np.empty(2 * int(system.par[mo.P_NB]))
        mo.current_mode(0.0, y, system.par, mode)
        loop_staged(system.par, y, mode, 24, 1e-6)
        out["stage terms + staged right-hand side"] = best_of(
            lambda: loop_staged(system.par, y, mode, calls, 0.4 / calls), repeat=5,
            clock=CLOCK) / calls * 1e9
    return out


def lean_rhs(case):
    """Right-hand side of Eq. (9) for a square outer-race defect, no slip, no resonator.

    Vectorised over the balls; with ``t`` of shape ``(n,)`` and ``y`` of shape ``(8, n)``
    also over time, so ``rhs(sol.t, sol.y)`` gives all accelerations in one call.
    """
    b, a, op, d = case.bearing, case.assembly, case.operating, case.defect
    assert isinstance(d, SquareDefect) and d.race == "outer" and op.slip_percent == 0.0
    assert case.resonator is None and case.damping.rate == "total"
    system = build_system(case, duration_s=1.0)
    cd = system.contact_damping_Ns_per_m
    k_hertz, clear = b.load_deflection_factor, b.clearance_m
    w_c = cage_speed(b, op.shaft_speed_rad_s)
    offsets = case.simulation.initial_cage_angle_rad + b.ball_spacing_rad * np.arange(b.n_balls)
    half, h, rb = 0.5 * d.extent_rad, d.depth_m, b.ball_radius_m
    r_half = 0.5 * race_radius(b, "outer")
    assert r_half * half < rb  # the ball never drops through the defect's full width
    shift = math.pi - d.center_rad
    mi, mo = a.inner_mass_kg, a.outer_mass_kg
    kox, koy = a.support_stiffness_x_N_per_m, a.support_stiffness_y_N_per_m
    cox, coy = a.support_damping_x_Ns_per_m, a.support_damping_y_Ns_per_m

    def rhs(t, y):
        vec = np.ndim(t) > 0
        phi = (offsets[:, None] if vec else offsets) + w_c * t  # Eq. (3): (N_b,), (N_b, n)
        c, s = np.cos(phi), np.sin(phi)
        psi = (phi + shift) % (2.0 * math.pi) - math.pi
        x = r_half * np.maximum(half - np.abs(psi), 0.0)  # Eq. (5), ERRATA note 1
        root = np.sqrt(rb * rb - x * x)
        drop = x * x / (rb + root)
        slope = (drop < h) * (-r_half) * x / root * np.sign(psi)
        dx, dy, dvx, dvy = y[0] - y[2], y[1] - y[3], y[4] - y[6], y[5] - y[7]
        delta = dx * c + dy * s - (clear + np.minimum(drop, h))  # Eq. (7)
        dp = np.maximum(delta, 0.0)
        rate = dvx * c + dvy * s + (dy * c - dx * s - slope) * w_c  # total d(delta)/dt
        f = (k_hertz * dp * np.sqrt(dp) + cd * rate) * (delta > 0.0)  # Eqs. (8), (9)
        fx, fy = (np.sum(f * c, axis=0), np.sum(f * s, axis=0)) if vec else (f @ c, f @ s)
        out = np.empty_like(y)
        out[:4] = y[4:8]
        out[4] = (op.load_x_N - fx) / mi  # Eqs. (12) to (14)
        out[5] = (op.load_y_N - fy) / mi
        out[6] = (fx - kox * y[2] - cox * y[6]) / mo
        out[7] = (fy - koy * y[3] - coy * y[7]) / mo
        return out

    return rhs, system


def check_lean_equals_twin(case, rhs, system) -> float:
    """Largest relative difference of the lean right-hand side from spallkit's twin."""
    rng = np.random.default_rng(0)
    y0 = initial_state(system)
    worst = 0.0
    for t in np.linspace(0.0, 0.9, 300):
        y = y0 + np.concatenate([rng.normal(0, 2e-6, 4), rng.normal(0, 1e-3, 4)])
        ref = equations_of_motion(t, y, system)[0]
        worst = max(worst, float(np.abs(rhs(t, y) - ref).max() / np.abs(ref).max()))
    return worst


def lean_solve(case, rhs, system, t_out, method, rtol, atol, max_step):
    """``(accelerations (n, 2), rhs_evaluations)`` of the outer ring from solve_ivp."""
    sol = solve_ivp(rhs, (0.0, t_out[-1]), initial_state(system), method=method,
                    t_eval=t_out, rtol=rtol, atol=atol, max_step=max_step)
    if not sol.success:
        raise RuntimeError(sol.message)
    return rhs(sol.t, sol.y)[6:8].T, int(sol.nfev)


def rel_rms(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((a - ref) ** 2, axis=0)) / np.sqrt(np.mean(ref**2, axis=0))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=2.1)
    ap.add_argument("--batch-duration", type=float, default=0.5)
    ap.add_argument("--twin", action="store_true",
                    help="also time spallkit's general numpy twin under RK45 (slow)")
    args = ap.parse_args()
    case = paper_case()
    fs = case.simulation.sample_rate_hz
    dur = args.duration
    n = int(math.ceil(dur * fs - 1e-9))
    t_out = np.arange(n) / fs
    rhs, system = lean_rhs(case)
    mismatch = check_lean_equals_twin(case, rhs, system)
    assert mismatch < 1e-9, mismatch
    simulate(case, duration_s=0.01)  # warm-up (numba cache load)

    t0 = CLOCK()
    lean, lean_nfev = lean_solve(case, rhs, system, t_out, "RK45", 1e-6, 1e-12, 1.0 / fs)
    t_lean = CLOCK() - t0
    t0 = CLOCK()
    ref, ref_nfev = lean_solve(case, rhs, system, t_out, "DOP853", 1e-10, 1e-16, np.inf)
    t_ref = CLOCK() - t0
    e_lean = rel_rms(lean, ref)

    print(f"simulation benchmark: paper case, 20 deg defect, {dur} s at {fs:.0f} Hz, one core")
    print(f"  lean numpy RHS + scipy RK45 (rtol 1e-6, max_step 1/fs): {t_lean:8.2f} s  "
          f"{lean_nfev} RHS ({t_lean / lean_nfev * 1e6:.1f} us each, solver included)  "
          f"error x {e_lean[0]:.1e}, y {e_lean[1]:.1e}")
    print(f"  reference: lean RHS + scipy DOP853 (rtol 1e-10): {t_ref:8.2f} s  {ref_nfev} RHS")
    for label, value in rhs_ns_per_call(build_system(case, duration_s=dur)).items():
        print(f"  compiled {label}: {value:.0f} ns per call ({case.bearing.n_balls} balls)")
    verdicts = {}
    for rtol in (case.simulation.rtol, FORMER_ACCURACY_RTOL, *WORK_PRECISION_RTOLS):
        t_sk = best_of(lambda rtol=rtol: simulate(case, duration_s=dur, rtol=rtol), repeat=5,
                       clock=CLOCK)
        res = simulate(case, duration_s=dur, rtol=rtol)
        e_sk = rel_rms(res.sensor_acceleration, ref)
        ratio = t_lean / t_sk
        as_accurate = bool(np.all(e_sk <= e_lean))
        verdicts[rtol] = (ratio, as_accurate)
        which = ("default" if rtol == case.simulation.rtol else "former accuracy"
                 if rtol == FORMER_ACCURACY_RTOL else "work-precision")
        print(f"  spallkit, rtol {rtol:g} ({which}): {t_sk * 1e3:7.1f} ms  "
              f"{t_sk / dur * 1e3:5.1f} ms per simulated s  {res.steps} steps "
              f"({res.rejected_steps} rejected), {res.rhs_evaluations} RHS  "
              f"error x {e_sk[0]:.1e}, y {e_sk[1]:.1e}  speed-up {ratio:5.0f}x over the lean "
              f"baseline{'' if as_accurate else ' (LESS accurate than the baseline)'}")
    if args.twin:
        t0 = CLOCK()
        _, twin, twin_nfev = reference_accelerations(
            case, duration_s=dur, sample_rate_hz=fs, method="RK45", rtol=1e-6, atol=1e-12,
            max_step=1.0 / fs)
        t_twin = CLOCK() - t0
        e_twin = rel_rms(twin, ref)
        t_sk = best_of(lambda: simulate(case, duration_s=dur), repeat=3, clock=CLOCK)
        print(f"  spallkit numpy twin + scipy RK45 (same settings): {t_twin:8.2f} s  "
              f"{twin_nfev} RHS  error x {e_twin[0]:.1e}, y {e_twin[1]:.1e}  "
              f"spallkit (default rtol) is {t_twin / t_sk:.0f}x faster")
    fair = {r: v[0] for r, v in verdicts.items() if v[1]}
    best = max(fair, key=fair.get)
    default = verdicts[case.simulation.rtol][0]
    print(f"  target >= {TARGET:.0f}x at equal or better accuracy than the lean baseline: "
          f"{'met' if fair[best] >= TARGET else 'MISSED'} (work-precision: {fair[best]:.0f}x "
          f"at rtol {best:g}, the loosest tolerance still at least as accurate as the "
          f"baseline); at the default rtol {case.simulation.rtol:g}, "
          f"{'met' if default >= TARGET else 'missed'} ({default:.0f}x, and more accurate)")

    extents = np.linspace(5.0, 120.0, 64)
    cases = [case.with_defect(SquareDefect(math.radians(e), 50e-6, math.radians(270.0)))
             for e in extents]
    bd = args.batch_duration
    t0 = CLOCK()
    out = simulate_batch(cases, duration_s=bd, workers=1)
    wall = CLOCK() - t0
    ok = sum(r.success for r in out)
    print(f"  batch: 64 cases (extents 5-120 deg) x {bd} s on one core: {wall:.2f} s, "
          f"{64 * bd / wall:.1f} simulated s per CPU s ({ok}/64 succeeded)")


if __name__ == "__main__":
    main()

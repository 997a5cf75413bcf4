"""Benchmark stream of "machines": calibration, then estimation, against the truth.

Each machine's true assembly differs from the nominal case file (the paper's) by a
log-uniform factor of 0.5 to 2 in the load-deflection factor, each ring mass, the support
stiffness and the contact damping; its load by up to 20 %; its speed is 15-30 Hz. Each has a
2 s healthy baseline and ``--records`` 1 s defect records (extent 5-120 deg, depth 40-100
um, slip 1 %). Every record carries a small broadband roughness force (``[operating]
roughness_force_N``), white sensor noise at SNR 10-30 dB on the defect records, and the
truth is simulated with the other reading of the contact dashpot (``"relative"``) and a
tighter tolerance, while spallkit synthesises with its defaults.

Three ways of estimating each defect record are scored outside the degenerate zone
(mod(extent, s) within 3 deg of 0 or s):

* **calibrated**: ``spallkit calibrate`` on the baseline, then ``estimate`` with it;
* **self-calibrated**: ``estimate`` with the nominal case and no baseline (the frequency
  scale of the assembly is fitted jointly with the defect);
* **nominal, trusted**: ``estimate`` with the nominal case and self-calibration off (what
  spallkit did before calibration existed), for reference.

Two streams: ``--tune`` (seed 1) for every decision, the default evaluation stream (seed
20261213) to report. Prints the correct-branch rate, median and 95th percentile of the
extent error, the coverage of the 90 % intervals, and calibrate and estimate times.

Run from the repository root:
    python -m benchmarks.bench_calibrate [--machines 20] [--records 3] [--tune]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

from benchmarks._common import add_white_noise, estimator_settings, pin_one_core

pin_one_core()

import numpy as np  # noqa: E402

from spallkit import Signal, estimate_defect, paper_case  # noqa: E402
from spallkit.calibration.fit import calibrate  # noqa: E402
from spallkit.errors import SpallkitError  # noqa: E402
from spallkit.model.defect import SquareDefect  # noqa: E402
from spallkit.model.dynamics import simulate  # noqa: E402
from spallkit.model.params import ContactDamping, SimulationSettings  # noqa: E402

FS = 32768.0
#: RMS of the roughness force per direction, N: a small fraction of the load that makes
#: the healthy modes stand ~10-20 dB out of the sensor noise.
ROUGHNESS_N = 2.0
BASELINE_NOISE = 0.05  # white sensor noise on the baseline, fraction of its RMS


def log_uniform(rng, lo=0.5, hi=2.0) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def draw_machine(rng, nominal):
    """A machine: (nominal case at its operating point, true case)."""
    speed = rng.uniform(15.0, 30.0)
    load = rng.uniform(300.0, 600.0)
    op = replace(nominal.operating, shaft_speed_hz=speed, load_x_N=0.0, load_y_N=-load,
                 slip_percent=1.0)
    stated = replace(nominal, operating=replace(op, slip_percent=0.0)).with_defect(None)
    a = nominal.assembly
    support = log_uniform(rng)
    asm = replace(a, inner_mass_kg=a.inner_mass_kg * log_uniform(rng),
                  outer_mass_kg=a.outer_mass_kg * log_uniform(rng),
                  support_stiffness_x_N_per_m=a.support_stiffness_x_N_per_m * support,
                  support_stiffness_y_N_per_m=a.support_stiffness_y_N_per_m * support)
    bearing = replace(nominal.bearing, load_deflection_factor=(
        nominal.bearing.load_deflection_factor * log_uniform(rng)))
    true_op = replace(op, load_y_N=-load * rng.uniform(0.8, 1.2),
                      roughness_force_N=ROUGHNESS_N)
    truth = replace(stated, bearing=bearing, assembly=asm, operating=true_op,
                    damping=ContactDamping(ratio=1e-5 * log_uniform(rng), rate="relative"))
    return stated, truth


def record(truth, rng, *, seconds, snr_db, defect=None, seed=0):
    sim = SimulationSettings(duration_s=seconds, sample_rate_hz=FS, rtol=1e-7,
                             initial_cage_angle_rad=float(rng.uniform(0, 2 * math.pi)))
    case = replace(truth, operating=replace(truth.operating, seed=seed),
                   simulation=sim).with_defect(defect)
    a = simulate(case).sensor_acceleration.copy()
    add_white_noise(rng, a, snr_db)
    return Signal(FS, a[:, 0], a[:, 1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--machines", type=int, default=20)
    ap.add_argument("--records", type=int, default=3)
    ap.add_argument("--tune", action="store_true", help="use the tuning stream")
    ap.add_argument("--only", type=int, nargs="*", help="run these machine indices")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="estimator settings to change, e.g. housing_from_record=false")
    args = ap.parse_args()
    base = estimator_settings(args.set)
    stream = 1 if args.tune else 20261213
    nominal = paper_case()
    s = 360.0 / nominal.bearing.n_balls
    modes = {"calibrated": {}, "self-calibrated": {}, "nominal, trusted": {}}
    rows = {m: [] for m in modes}
    cal_times = []
    for i in (args.only or range(args.machines)):
        rng = np.random.default_rng([stream, i])
        stated, truth = draw_machine(rng, nominal)
        baseline = record(truth, rng, seconds=2.0, snr_db=20 * math.log10(
            1 / BASELINE_NOISE), seed=int(rng.integers(1 << 30)))
        t0 = time.process_time()
        try:
            cal = calibrate([baseline], stated, names=[f"machine {i} baseline"])
            calibrated, cal_note = cal.case, cal.message
        except SpallkitError as exc:
            calibrated, cal_note = None, str(exc)
        cal_times.append(time.process_time() - t0)
        print(f"machine {i}: {cal_note} ({cal_times[-1]:.1f} s)", flush=True)
        for j in range(args.records):
            extent = rng.uniform(5.0, 120.0)
            depth = rng.uniform(40.0, 100.0)
            snr = rng.uniform(10.0, 30.0)
            d = SquareDefect(math.radians(extent), depth * 1e-6, math.radians(270.0))
            rec = record(truth, rng, seconds=1.0, snr_db=snr, defect=d,
                         seed=int(rng.integers(1 << 30)))
            mod = extent % s
            degenerate = min(mod, s - mod) < 3.0
            line = [f"  {i:2d}.{j} extent {extent:6.2f}{' (degenerate)' if degenerate else ''}"]
            for mode in modes:
                case = {"calibrated": calibrated, "self-calibrated": stated,
                        "nominal, trusted": stated}[mode]
                settings = replace(base, self_calibrate=mode != "nominal, trusted")
                t1 = time.process_time()
                score = float("nan")
                if case is None:
                    est, lo, hi, cls = None, None, None, "no calibration"
                else:
                    est, lo, hi, cls, score = estimate_record(rec, case, settings)
                cpu = time.process_time() - t1
                row, text = score_record(mode, (est, lo, hi, cls, score), extent, s,
                                         degenerate, cpu)
                rows[mode].append(row)
                line.append(text)
            print(" | ".join(line), flush=True)
    print(f"\ncalibration benchmark ({'tuning' if args.tune else 'evaluation'} stream, "
          f"{len(cal_times)} machines, {args.records} records each)")
    print_summary(rows, cal_times)


def estimate_record(rec, case, settings):
    """``(extent_deg, low_deg, high_deg, size class, best score)`` of one record's estimate;
    a refused record gives Nones, the refusal's start as its class and a NaN score."""
    try:
        r = estimate_defect(rec, case, settings=settings)
    except SpallkitError as exc:
        return None, None, None, str(exc)[:40], float("nan")
    lo, hi = (None, None) if r.extent_interval_rad is None else (
        math.degrees(r.extent_interval_rad[0]), math.degrees(r.extent_interval_rad[1]))
    scored = [c.score for c in r.candidates if c.feasible]
    return r.extent_deg, lo, hi, r.size_class, min(scored) if scored else float("nan")


def score_record(mode: str, answer: tuple, extent: float, s: float, degenerate: bool,
                 cpu: float) -> tuple[tuple, str]:
    """``((ok, error, inside, degenerate, cpu, score), text)`` of one record's answer
    (:func:`estimate_record`) against its true extent, degrees; ``s`` the spacing."""
    est, lo, hi, cls, score = answer
    ok = est is not None and int(est // s) == int(extent // s)
    inside = lo is not None and lo <= extent <= hi
    err = abs(est - extent) if est is not None else float("inf")
    text = (f"{mode[:5]} {'-' if est is None else f'{est:6.2f}'}{'' if ok else '!'} "
            f"[{'' if lo is None else f'{lo:.1f}'},{'' if hi is None else f'{hi:.1f}'}] "
            f"{cls} S={score:.2f} {cpu:.1f}s")
    return (ok, err, inside, degenerate, cpu, score), text


def print_summary(rows: dict, cal_times: list[float]) -> None:
    """Calibration times, then per mode the branch accuracy, errors, interval coverage and
    estimate CPU (rows: (ok, error, inside, degenerate, cpu, score) per record)."""
    print(f"  calibrate time: median {np.median(cal_times):.1f} s, max "
          f"{max(cal_times):.1f} s CPU (target <= 30 s)")
    for mode, r in rows.items():
        a = np.array(r, dtype=float)
        valid = a[:, 3] == 0
        acc = a[valid, 0].mean()
        errs = a[valid & (a[:, 0] == 1), 1]
        print(f"  {mode}: correct branch {acc * 100:.1f} % ({int(a[valid, 0].sum())} of "
              f"{int(valid.sum())}), |error| median "
              f"{np.median(errs) if errs.size else float('nan'):.2f} deg, "
              f"p95 {np.percentile(errs, 95) if errs.size else float('nan'):.2f} deg, "
              f"90 % intervals containing the truth {a[valid, 2].mean() * 100:.1f} %, "
              f"estimate CPU median {np.median(a[:, 4]):.2f} s")


if __name__ == "__main__":
    main()

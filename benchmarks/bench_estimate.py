"""Accuracy benchmark of the extended-defect size estimator on blind simulated cases.

Draws random cases: extent 5-120 deg, depth 40-100 um, load 300-600 N (downward), shaft
speed 15-30 Hz, slip 1 %, 1 s records at 32,768 Hz (``--rate``), white noise at SNR 10-30 dB
per channel, random initial cage angle; both channels or one (``--channel``); the paper's
bearing or another (``--case``). To avoid
grading the estimator on its own simulator's quirks, the records are generated with the
other reading of the contact dashpot of Eq. (9)
(ring velocities only, ``contact_damping_rate = "relative"``) and a tighter tolerance,
while the estimator synthesises with its defaults.

Two streams: ``--tune`` (seed 1) is the only one used to calibrate
the ``tuned`` fields of ``spallkit.estimator.settings``; the default evaluation stream (seed
20261213) is never used for tuning. Prints the branch accuracy outside the degenerate zone (dphi_mod
within 3 deg of 0 or the spacing), the median and 95th percentile of the extent error, the
calibration of the confidence, and the time per estimate.

Run from the repository root:
    python -m benchmarks.bench_estimate [--cases 100] [--tune] [--rate HZ] [--channel ay]
        [--case CASE.toml] [--set self_calibrate=false ...]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

from benchmarks._common import (
    RECORD_DAMPING_RATE,
    RECORD_RTOL,
    add_white_noise,
    estimator_settings,
    pin_one_core,
)

pin_one_core()

import numpy as np  # noqa: E402

from spallkit.casefile import load_case, paper_case  # noqa: E402
from spallkit.errors import SpallkitError  # noqa: E402
from spallkit.estimator.estimate import estimate_defect  # noqa: E402
from spallkit.estimator.settings import DEFAULT_SETTINGS  # noqa: E402
from spallkit.io import Signal  # noqa: E402
from spallkit.model.defect import SquareDefect  # noqa: E402
from spallkit.model.dynamics import simulate  # noqa: E402
from spallkit.model.params import ContactDamping, SimulationSettings  # noqa: E402


def draw(rng, base, rate=32768.0):
    extent = rng.uniform(5.0, 120.0)
    depth = rng.uniform(40.0, 100.0)
    load = rng.uniform(300.0, 600.0)
    speed = rng.uniform(15.0, 30.0)
    snr = rng.uniform(10.0, 30.0)
    op = replace(base.operating, shaft_speed_hz=speed, load_x_N=0.0, load_y_N=-load,
                 slip_percent=1.0, seed=int(rng.integers(1 << 30)))
    truth = replace(base, operating=op,
                    damping=ContactDamping(ratio=1e-5, rate=RECORD_DAMPING_RATE),
                    simulation=SimulationSettings(duration_s=1.0, sample_rate_hz=rate,
                                                  rtol=RECORD_RTOL, initial_cage_angle_rad=float(
                                                      rng.uniform(0, 2 * math.pi))))
    truth = truth.with_defect(SquareDefect(math.radians(extent), depth * 1e-6,
                                           math.radians(270.0)))
    unknown = replace(base, operating=op).with_defect(None)
    return truth, unknown, extent, snr


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--tune", action="store_true", help="use the tuning stream")
    ap.add_argument("--only", type=int, nargs="*", help="run these case indices, verbosely")
    ap.add_argument("--rate", type=float, default=32768.0, help="sample rate, Hz")
    ap.add_argument("--channel", choices=["both", "ax", "ay"], default="both",
                    help="channels given to the estimator")
    ap.add_argument("--case", help="bearing, assembly and damping from this case file "
                    "(default the paper's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="estimator settings to change, e.g. self_calibrate=false "
                    "(a tuning experiment, or the estimator without self-calibration)")
    args = ap.parse_args()
    settings = estimator_settings(args.set)
    stream = 1 if args.tune else 20261213
    base = paper_case() if args.case is None else load_case(args.case)
    s = 360.0 / base.bearing.n_balls
    rows = []
    for i in (args.only or range(args.cases)):
        rng = np.random.default_rng([stream, i])  # one generator per case: reproducible
        truth, unknown, extent, snr = draw(rng, base, args.rate)
        a = simulate(truth).sensor_acceleration.copy()
        add_white_noise(rng, a, snr)
        t0 = time.process_time()
        try:
            ax = None if args.channel == "ay" else a[:, 0]
            ay = None if args.channel == "ax" else a[:, 1]
            res = estimate_defect(Signal(args.rate, ax, ay), unknown, settings=settings)
            est, conf, order = res.extent_deg, res.confidence, res.order
        except SpallkitError as exc:
            est, conf, order = None, 0.0, None
            print(f"  case {i}: {exc}")
        cpu = time.process_time() - t0
        if args.only:
            print(f"case {i}: {truth.operating}\n  {res.message}")
            for c in res.candidates:
                print(f"    {c.extent_deg:7.2f} k={c.order} {c.family:6s} score {c.score:.4f} "
                      f"p {c.probability:.3f} {c.note} {c.predicted}")
        mod = extent % s
        degenerate = min(mod, s - mod) < math.degrees(DEFAULT_SETTINGS.degenerate_rad)
        true_k = int(extent // s)
        order = None if est is None else int(est // s)
        ok = est is not None and order == true_k
        err = abs(est - extent) if est is not None else float("inf")
        rows.append((extent, est, conf or 0.0, ok, err, degenerate, cpu, snr))
        print(f"  {i:3d} extent {extent:6.2f}  est {est if est is None else round(est, 2)!s:>7}"
              f"  k {true_k}/{order}  conf {conf or 0:.2f}  snr {snr:4.1f} dB  {cpu:.2f} s"
              f"{'  degenerate' if degenerate else ''}{'' if ok else '  WRONG BRANCH'}")
    r = np.array([(e, c, o, er, d, t) for e, _, c, o, er, d, t, _ in rows], dtype=float)
    valid = r[:, 4] == 0
    acc = r[valid, 2].mean()
    errs = r[valid & (r[:, 2] == 1), 3]
    print(f"\nestimator benchmark ({'tuning' if args.tune else 'evaluation'} stream, "
          f"{len(rows)} cases, {int(valid.sum())} outside the degenerate zone, "
          f"{args.rate:g} Hz, channels: {args.channel}"
          f"{', settings changed: ' + ' '.join(args.set) if args.set else ''})")
    print(f"  correct branch k: {acc * 100:.1f} % (target >= 95 %)")
    if errs.size:
        print(f"  |extent error|, correct branch: median {np.median(errs):.3f} deg "
              f"(target <= 1), 95th percentile {np.percentile(errs, 95):.3f} deg (target <= 3)")
    all_err = r[valid, 3]
    print(f"  |extent error|, all outside the zone: median {np.median(all_err):.3f} deg, "
          f"95th percentile {np.percentile(all_err, 95):.3f} deg")
    print(f"  time per estimate: median {np.median(r[:, 5]):.2f} s, max {r[:, 5].max():.2f} s "
          f"CPU (target < 5 s)")
    print("  confidence calibration (all cases): bin, cases, mean confidence, accuracy")
    for lo, hi in ((0.0, 0.5), (0.5, 0.8), (0.8, 0.95), (0.95, 1.01)):
        m = (r[:, 1] >= lo) & (r[:, 1] < hi)
        if m.any():
            print(f"    [{lo:.2f}, {min(hi, 1):.2f}): {int(m.sum()):3d}  {r[m, 1].mean():.3f}  "
                  f"{r[m, 2].mean():.3f}")
    brier = np.mean((r[:, 1] - r[:, 2]) ** 2)
    print(f"  Brier score of the confidence: {brier:.4f}")


if __name__ == "__main__":
    main()

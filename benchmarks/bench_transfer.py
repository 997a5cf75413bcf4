"""Machines seen through a housing: the machines benchmark plus a transfer path.

The machines of ``bench_calibrate.py`` (assembly off by factors of 0.5 to 2, load by up to
20 %, 15-30 Hz, roughness, the other dashpot reading), but the accelerometer sits on a
housing: the outer-ring acceleration of both channels reaches it through 1 to 4 lightly
damped structural modes between 0.5 and 10 kHz (log-uniform; damping ratio 0.01 to 0.04;
gains log-uniform 0.3 to 3) plus a direct term of 1
(:class:`spallkit.model.transfer.TransferPath`), which the nominal case does not contain.

Each defect record is estimated two ways, scored outside the degenerate zone:

* **calibrated**: ``calibrate`` on the healthy baseline, then ``estimate`` with it;
* **self-calibrated**: ``estimate`` with the nominal case and no baseline (the housing
  fitted with the defect on the record itself, where the record asks for it:
  :mod:`spallkit.estimator.housing`).

With ``--no-transfer-path``, calibration and estimation ignore any transfer path, the one
a baseline gives and the one fitted on a record (what spallkit did before either
existed).

Two streams, apart from the machines benchmark's: ``--tune`` (seed 2) for every decision,
the default evaluation stream (seed 20261220) to report.

Run from the repository root:
    python -m benchmarks.bench_transfer [--machines 8] [--records 3] [--tune]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

from benchmarks._common import add_white_noise, draw_housing, estimator_settings, pin_one_core

pin_one_core()  # before numpy is imported

import numpy as np  # noqa: E402

from benchmarks.bench_calibrate import (  # noqa: E402
    BASELINE_NOISE,
    FS,
    draw_machine,
    estimate_record,
    print_summary,
    score_record,
)
from spallkit import Signal, paper_case  # noqa: E402
from spallkit.calibration.fit import calibrate  # noqa: E402
from spallkit.errors import SpallkitError  # noqa: E402
from spallkit.model.defect import SquareDefect  # noqa: E402
from spallkit.model.dynamics import simulate  # noqa: E402
from spallkit.model.params import SimulationSettings  # noqa: E402


def record(truth, housing, rng, *, seconds, snr_db, defect=None, seed=0):
    sim = SimulationSettings(duration_s=seconds, sample_rate_hz=FS, rtol=1e-7,
                             initial_cage_angle_rad=float(rng.uniform(0, 2 * math.pi)))
    case = replace(truth, operating=replace(truth.operating, seed=seed),
                   simulation=sim).with_defect(defect)
    a = housing.apply(simulate(case).sensor_acceleration, FS, axis=0)
    add_white_noise(rng, a, snr_db)
    return Signal(FS, a[:, 0], a[:, 1])


def strip(case):
    """The case without a transfer path (``--no-transfer-path``)."""
    return replace(case, transfer_path=None) if hasattr(case, "transfer_path") else case


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--machines", type=int, default=8)
    ap.add_argument("--records", type=int, default=3)
    ap.add_argument("--tune", action="store_true", help="use the tuning stream")
    ap.add_argument("--only", type=int, nargs="*", help="run these machine indices")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="estimator settings to change, e.g. housing_from_record=false")
    ap.add_argument("--no-transfer-path", action="store_true",
                    help="calibrate and estimate without a transfer path")
    args = ap.parse_args()
    base = estimator_settings(args.set)
    if args.no_transfer_path:  # no path at all: none from a baseline, none from a record
        base = replace(base, housing_from_record=False)
    stream = 2 if args.tune else 20261220
    nominal = paper_case()
    s = 360.0 / nominal.bearing.n_balls
    modes = ("calibrated", "self-calibrated")
    rows = {m: [] for m in modes}
    cal_times = []
    for i in (args.only or range(args.machines)):
        rng = np.random.default_rng([stream, i])
        stated, truth = draw_machine(rng, nominal)
        housing = draw_housing(rng)
        print(f"machine {i}: housing modes "
              + ", ".join(f"{f:.0f} Hz (zeta {z:.3f}, gain {g:.2f})" for f, z, g in
                          zip(housing.frequency_hz, housing.damping_ratio, housing.gain,
                              strict=True)), flush=True)
        baseline = record(truth, housing, rng, seconds=2.0, snr_db=20 * math.log10(
            1 / BASELINE_NOISE), seed=int(rng.integers(1 << 30)))
        t0 = time.process_time()
        try:
            kw = {"transfer_path": False} if args.no_transfer_path else {}
            cal = calibrate([baseline], stated, names=[f"machine {i} baseline"], **kw)
            calibrated, cal_note = cal.case, f"{cal.message}; {cal.verdict}"
        except SpallkitError as exc:
            calibrated, cal_note = None, f"refused: {exc}"
        cal_times.append(time.process_time() - t0)
        print(f"  calibration: {cal_note} ({cal_times[-1]:.1f} s)", flush=True)
        for j in range(args.records):
            extent = rng.uniform(5.0, 120.0)
            depth = rng.uniform(40.0, 100.0)
            snr = rng.uniform(10.0, 30.0)
            d = SquareDefect(math.radians(extent), depth * 1e-6, math.radians(270.0))
            rec = record(truth, housing, rng, seconds=1.0, snr_db=snr, defect=d,
                         seed=int(rng.integers(1 << 30)))
            mod = extent % s
            degenerate = min(mod, s - mod) < 3.0
            line = [f"  {i:2d}.{j} extent {extent:6.2f}{' (degenerate)' if degenerate else ''}"]
            for mode in modes:
                # a refused calibration leaves the nominal case: what a user would do next
                case = (calibrated or stated) if mode == "calibrated" else stated
                settings = base
                t1 = time.process_time()  # the path's identification included
                if args.no_transfer_path:
                    case = strip(case)
                est, lo, hi, cls, score = estimate_record(rec, case, settings)
                cpu = time.process_time() - t1
                row, text = score_record(mode, (est, lo, hi, cls, score), extent, s,
                                         degenerate, cpu)
                rows[mode].append(row)
                line.append(text)
            print(" | ".join(line), flush=True)
    print(f"\ntransfer-path benchmark ({'tuning' if args.tune else 'evaluation'} stream, "
          f"{len(cal_times)} machines, {args.records} records each"
          f"{', transfer path ignored' if args.no_transfer_path else ''})")
    print_summary(rows, cal_times)

if __name__ == "__main__":
    main()

"""Real data: the MFPT outer-race fault records (one fault, one rig), calibrated and sized.

The records are fetched once into a cache (``benchmarks/mfpt.py``; never committed:
CC BY-NC-SA). The case is ``examples/mfpt_nice.toml`` (the NICE bearing; its assembly is a
guess). For each load group (the 270 lbf group of ``baseline_1..3`` and
``OuterRaceFault_1..3`` by default, or ``--vload`` for the variable-load records):

1. ``calibrate`` on the baselines (where the group has them): either a calibration, or a
   refusal that says why;
2. ``estimate`` every fault record, with the calibrated case where there is one, else
   self-calibrated.

One fault, so the estimates must agree within 1 mm, or all must say that they cannot size
it and why. The script prints each answer and that verdict.

Run from the repository root:
    python -m benchmarks.bench_mfpt [--vload]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

from benchmarks import mfpt
from spallkit import Signal, estimate_defect, load_case
from spallkit.calibration.fit import calibrate
from spallkit.errors import SpallkitError

CASE = Path(__file__).parent.parent / "examples" / "mfpt_nice.toml"
LBF = 4.4482216152605
SIZED = ("sized", "below resolution", "near a multiple of the ball spacing")


def at_load(case, load_lbs: float, speed_hz: float):
    op = dataclasses.replace(case.operating, load_x_N=0.0, load_y_N=-load_lbs * LBF,
                             shaft_speed_hz=speed_hz)
    return dataclasses.replace(case, operating=op)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vload", action="store_true", help="the variable-load records")
    args = ap.parse_args()
    try:
        recs = mfpt.records()
    except mfpt.MfptUnavailable as exc:
        print(f"error: {exc}")
        return 2
    nominal = load_case(CASE)
    if args.vload:
        faults = [r for r in recs if r.kind == "outer" and r.variable_load]
        baselines = []
    else:
        faults = [r for r in recs if r.kind == "outer" and not r.variable_load]
        baselines = [r for r in recs if r.kind == "baseline"]
    calibrated = None
    if baselines:
        case = at_load(nominal, baselines[0].load_lbs, baselines[0].shaft_speed_hz)
        t0 = time.process_time()
        try:
            cal = calibrate([Signal(b.sample_rate_hz, None, b.signal) for b in baselines],
                            case, names=[b.name for b in baselines])
            calibrated = cal.case
            print(f"calibration: {cal.message}; {cal.verdict} "
                  f"({time.process_time() - t0:.1f} s)")
        except SpallkitError as exc:
            print(f"calibration refused: {exc} ({time.process_time() - t0:.1f} s)")
    answers = []
    for r in faults:
        case = at_load(calibrated or nominal, r.load_lbs, r.shaft_speed_hz)
        t0 = time.process_time()
        res = estimate_defect(Signal(r.sample_rate_hz, None, r.signal), case)
        cpu = time.process_time() - t0
        answers.append(res)
        print(f"{r.name} ({r.load_lbs:g} lbf, {r.sample_rate_hz:g} Hz): [{res.size_class}] "
              f"{res.message} ({cpu:.1f} s)")
    sized = [a for a in answers if a.size_class in SIZED]
    if len(sized) == len(answers) and answers:
        mm = [a.extent_mm for a in sized]
        spread = max(mm) - min(mm)
        verdict = (f"all sized; spread {spread:.2f} mm "
                   f"({'agree within 1 mm' if spread <= 1.0 else 'DISAGREE by more than 1 mm'})")
    elif not sized:
        verdict = "none sized: every record says it cannot size the fault, and why"
    else:
        verdict = (f"INCONSISTENT: {len(sized)} of {len(answers)} sized "
                   f"({', '.join(f'{a.extent_mm:.2f} mm' for a in sized)})")
    print(f"verdict: {verdict}")
    if len(answers) > 1:  # the records of one defect together (estimate --same-defect)
        from spallkit.estimator.combine import combine_estimates

        both = combine_estimates(answers, spacing_rad=nominal.bearing.ball_spacing_rad,
                                 names=[r.name for r in faults])
        iv = both.extent_interval_rad
        width = (iv[1] - iv[0]) * both.mm_per_rad if iv is not None else float("nan")
        held = all(iv is not None and iv[0] <= a.extent_rad <= iv[1] for a in sized)
        print(f"combined ({both.size_class}): {both.answer}; interval {width:.2f} mm wide "
              f"(target <= 3 mm), {'holds' if held else 'does NOT hold'} each sized answer")
    return 0 if math.isfinite(len(answers)) else 1


if __name__ == "__main__":
    sys.exit(main())

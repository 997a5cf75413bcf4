"""Real data: the MFPT fault records (one outer-race fault, one inner-race fault, one rig),
calibrated and sized.

The records are fetched once into a cache (``benchmarks/mfpt.py``; never committed:
CC BY-NC-SA); only the records a mode uses are read. The case is
``examples/mfpt_nice.toml`` (the NICE bearing; its assembly is a guess).

Outer race: for each load group (the 270 lbf group of ``baseline_1..3`` and
``OuterRaceFault_1..3`` by default, or ``--vload`` for the variable-load records):

1. ``calibrate`` on the baselines (where the group has them): either a calibration, or a
   refusal that says why;
2. ``estimate`` every fault record, with the calibrated case where there is one, else
   self-calibrated.

Inner race (``--inner``, issue #21): calibrate on ``baseline_1`` and estimate
``InnerRaceFault_vload_1``, the development record, printing the race called, the size
class, the size (deg of the raceway and mm of arc) and the 90 % interval. The six other
``InnerRaceFault_vload_*`` records are held out: ``--inner --held-out`` estimates all
seven, the final check only, never a development run. The record at 0 lbf gives the case
``--zero-load-lbs`` (default 25 lbf, the rig's lowest applied load): a case needs a load
zone, and the shaft's own weight, which the rig adds, is not published.

One fault, so the estimates must agree within 1 mm, or all must say that they cannot size
it and why. The script prints each answer and that verdict.

Run from the repository root:
    python -m benchmarks.bench_mfpt [--vload]
    python -m benchmarks.bench_mfpt --inner
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

from benchmarks import mfpt
from benchmarks._common import called_race, estimator_settings
from spallkit import Signal, estimate_defect, load_case
from spallkit.calibration.fit import calibrate
from spallkit.errors import SpallkitError

CASE = Path(__file__).parent.parent / "examples" / "mfpt_nice.toml"
LBF = 4.4482216152605
SIZED = ("sized", "below resolution", "near a multiple of the ball spacing")
#: the development records of the inner-race fault (issue #21); the others are held out
INNER_BASELINE = "baseline_1"
INNER_DEV = "InnerRaceFault_vload_1"


def at_load(case, load_lbs: float, speed_hz: float):
    op = dataclasses.replace(case.operating, load_x_N=0.0, load_y_N=-load_lbs * LBF,
                             shaft_speed_hz=speed_hz)
    return dataclasses.replace(case, operating=op)


def calibrated(baselines, nominal):
    """The case calibrated on the baselines, or None (printing the calibration or why it
    was refused)."""
    if not baselines:
        return None
    case = at_load(nominal, baselines[0].load_lbs, baselines[0].shaft_speed_hz)
    t0 = time.process_time()
    try:
        cal = calibrate([Signal(b.sample_rate_hz, None, b.signal) for b in baselines],
                        case, names=[b.name for b in baselines])
    except SpallkitError as exc:
        print(f"calibration refused: {exc} ({time.process_time() - t0:.1f} s)")
        return None
    print(f"calibration on {', '.join(b.name for b in baselines)}: {cal.message}; "
          f"{cal.verdict} ({time.process_time() - t0:.1f} s)")
    return cal.case


def verdict(answers, faults, nominal) -> None:
    """Do the answers of one fault agree (within 1 mm, or all unsized and why)?"""
    sized = [a for a in answers if a.size_class in SIZED]
    if len(sized) == len(answers) and answers:
        mm = [a.extent_mm for a in sized]
        spread = max(mm) - min(mm)
        text = (f"all sized; spread {spread:.2f} mm "
                f"({'agree within 1 mm' if spread <= 1.0 else 'DISAGREE by more than 1 mm'})")
    elif not sized:
        text = "none sized: every record says it cannot size the fault, and why"
    else:
        text = (f"INCONSISTENT: {len(sized)} of {len(answers)} sized "
                f"({', '.join(f'{a.extent_mm:.2f} mm' for a in sized)})")
    classes = sorted({str(a.size_class) for a in answers})
    print(f"verdict: {text}; size classes: {', '.join(classes)}"
          f"{'' if len(classes) <= 1 else ' (NOT one size class)'}")
    if len(answers) > 1:  # the records of one defect together (estimate --same-defect)
        from spallkit.estimator.combine import combine_estimates

        both = combine_estimates(answers, spacing_rad=nominal.bearing.ball_spacing_rad,
                                 names=[r.name for r in faults])
        iv = both.extent_interval_rad
        width = (iv[1] - iv[0]) * both.mm_per_rad if iv is not None else float("nan")
        held = all(iv is not None and iv[0] <= a.extent_rad <= iv[1] for a in sized)
        print(f"combined ({both.size_class}): {both.answer}; interval {width:.2f} mm wide "
              f"(target <= 3 mm), {'holds' if held else 'does NOT hold'} each sized answer")


def inner_answer(r, res, case, cpu: float, load_note: str) -> str:
    """One inner-race answer: the race, size class, size in deg and mm, 90 % interval."""
    race = called_race(res)
    b = case.bearing
    radius = b.inner_race_radius_m if race == "inner" else b.outer_race_radius_m
    head = (f"{r.name} ({r.load_lbs:g} lbf{load_note}, {r.sample_rate_hz:g} Hz): race "
            f"{race}, [{res.size_class}]")
    if res.extent_rad is None:
        return f"{head} not sized: {res.message} ({cpu:.1f} s)"
    mm = res.extent_rad * radius * 1e3
    size = f"{res.extent_deg:.2f} deg = {mm:.2f} mm of arc on the {race} raceway"
    if res.extent_mm is not None and abs(res.extent_mm - mm) > 1e-6:
        size += f" (the result says {res.extent_mm:.2f} mm)"
    iv = getattr(res, "extent_interval_rad", None)
    ivs = ("no interval" if iv is None else
           f"90 % interval {math.degrees(iv[0]):.2f}-{math.degrees(iv[1]):.2f} deg "
           f"({iv[0] * radius * 1e3:.2f}-{iv[1] * radius * 1e3:.2f} mm)")
    return f"{head} {size}; {ivs} ({cpu:.1f} s)\n  {res.answer or res.message}"


def main_inner(nominal, *, held_out: bool, zero_load_lbs: float, settings) -> int:
    """``--inner``: calibrate on baseline_1, estimate the inner-race record(s)."""
    names = mfpt.record_names("inner") if held_out else [INNER_DEV]
    recs = mfpt.records(names=[INNER_BASELINE, *names])
    baselines = [r for r in recs if r.kind == "baseline"]
    faults = [r for r in recs if r.kind == "inner"]
    print(f"inner race: {', '.join(r.name for r in faults)}"
          f"{' (HELD-OUT CHECK)' if held_out else ' (development record)'}")
    cal = calibrated(baselines, nominal)
    answers = []
    for r in faults:
        load, note = r.load_lbs, ""
        if load == 0.0:  # a case needs a load zone
            load, note = zero_load_lbs, f", taken as {zero_load_lbs:g} lbf"
        case = at_load(cal or nominal, load, r.shaft_speed_hz)
        t0 = time.process_time()
        res = estimate_defect(Signal(r.sample_rate_hz, None, r.signal), case,
                              settings=settings)
        cpu = time.process_time() - t0
        answers.append(res)
        print(inner_answer(r, res, case, cpu, note))
    races = {called_race(a) for a in answers}
    print(f"race called: {', '.join(sorted(map(str, races)))}"
          f"{'' if races == {'inner'} else ' (NOT inner race every time)'}")
    verdict(answers, faults, nominal)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vload", action="store_true", help="the variable-load outer-race records")
    ap.add_argument("--inner", action="store_true", help="the inner-race fault: calibrate on "
                    f"{INNER_BASELINE}, estimate {INNER_DEV} (the development record)")
    ap.add_argument("--held-out", action="store_true",
                    help="with --inner: all seven InnerRaceFault_vload records, the final "
                    "check (never for development)")
    ap.add_argument("--zero-load-lbs", type=float, default=25.0, metavar="LBF",
                    help="the load given for a record at 0 lbf (default 25)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="estimator settings to change, e.g. housing_from_record=false")
    args = ap.parse_args()
    settings = estimator_settings(args.set)
    if args.held_out and not args.inner:
        ap.error("--held-out goes with --inner")
    if not args.zero_load_lbs > 0:
        ap.error("--zero-load-lbs must be > 0: the case needs a load zone")
    nominal = load_case(CASE)
    try:
        if args.inner:
            return main_inner(nominal, held_out=args.held_out,
                              zero_load_lbs=args.zero_load_lbs, settings=settings)
        outer = mfpt.record_names("outer")
        if args.vload:
            names = [n for n in outer if "vload" in n]
        else:
            names = mfpt.record_names("baseline") + [n for n in outer if "vload" not in n]
        recs = mfpt.records(names=names)
    except mfpt.MfptUnavailable as exc:
        print(f"error: {exc}")
        return 2
    faults = [r for r in recs if r.kind == "outer"]
    baselines = [r for r in recs if r.kind == "baseline"]
    cal = calibrated(baselines, nominal)
    answers = []
    for r in faults:
        case = at_load(cal or nominal, r.load_lbs, r.shaft_speed_hz)
        t0 = time.process_time()
        res = estimate_defect(Signal(r.sample_rate_hz, None, r.signal), case,
                              settings=settings)
        cpu = time.process_time() - t0
        answers.append(res)
        print(f"{r.name} ({r.load_lbs:g} lbf, {r.sample_rate_hz:g} Hz): [{res.size_class}] "
              f"{res.message} ({cpu:.1f} s)")
    verdict(answers, faults, nominal)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark of ``spallkit.diagnose`` (which bearing part is failing, at what fault frequency)
against the lean scipy baseline (``benchmarks/diagnose_baseline.py``), in one process.

Modes:

``--stream tuning|evaluation --n N``
    Textbook records (``spallkit.testing.bearing_signals``: four bearings, 12-51.2 kHz,
    2-6 s, constant / ramping / fluctuating speed, SNR -6..6 dB, half with a tachometer;
    the case file's speed up to 2 % off). The tuning stream (seed ``TUNING_SEED``) may be
    used to tune; the evaluation stream (``EVALUATION_SEED``) never. Prints the share right
    overall and per fault, speed profile and tachometer, the healthy records flagged (false
    alarms), the fault-frequency error of the right verdicts, the median CPU time per record
    of each side and their ratio, and the confusion matrices.
``--mfpt [--dev]``
    The MFPT records (``benchmarks/mfpt.py``; NICE bearing, nominal 25 Hz): each verdict
    and fault frequency against the truth (baseline: none; OuterRaceFault: outer race at
    BPFO 81.125 Hz; InnerRaceFault: inner race at BPFI 118.875 Hz) and whether it is within
    1 %. Tuning is allowed on baseline_1, OuterRaceFault_1 and InnerRaceFault_vload_1 only;
    ``--dev`` runs the seven development records, without it all 20 (the held-out check).
``--speed``
    One 4 s record at 51.2 kHz diagnosed repeatedly: the median time of each side and the
    ratio (target: spallkit <= 0.25 s).

Until ``spallkit.diagnose`` exists, the spallkit side is skipped with a message and the
baseline runs alone. ``--json FILE`` saves the numbers.

Run from the repository root:
    python -m benchmarks.bench_diagnose --stream tuning --n 100
    python -m benchmarks.bench_diagnose --stream evaluation --n 200 --json eval.json
    python -m benchmarks.bench_diagnose --mfpt --dev
    python -m benchmarks.bench_diagnose --mfpt
    python -m benchmarks.bench_diagnose --speed
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass

from benchmarks._common import pin_one_core

pin_one_core()

import numpy as np  # noqa: E402

from benchmarks.diagnose_baseline import diagnose_baseline  # noqa: E402
from spallkit import Signal  # noqa: E402
from spallkit.errors import SpallkitError  # noqa: E402
from spallkit.testing import (  # noqa: E402
    EVALUATION_SEED,
    FAULTS,
    GEOMETRIES,
    TUNING_SEED,
    stream,
    textbook_record,
)

SEEDS = {"tuning": TUNING_SEED, "evaluation": EVALUATION_SEED}
MFPT_TUNING = ("baseline_1", "OuterRaceFault_1", "InnerRaceFault_vload_1")
MFPT_DEV = ("baseline_1", "baseline_2", "baseline_3", "OuterRaceFault_1", "OuterRaceFault_2",
            "OuterRaceFault_3", "InnerRaceFault_vload_1")
MFPT_FAULT = {"baseline": "none", "outer": "outer race", "inner": "inner race"}
MFPT_FREQ_KEY = {"outer": "BPFO", "inner": "BPFI"}
SIDES = ("spallkit", "baseline")


@dataclass(frozen=True)
class Verdict:
    fault: str  #: a fault of FAULTS, or "error"
    fault_frequency_hz: float | None
    shaft_speed_hz: float | None
    cpu_s: float
    message: str = ""


def _timed(fn) -> Verdict:
    """Run ``fn`` (returning fault, frequency, speed) and time its CPU use; an exception is
    an "error" verdict carrying its type and message (the run goes on; the exit code says)."""
    t0 = time.process_time()
    try:
        fault, freq, speed = fn()
    except Exception as exc:  # noqa: BLE001 - recorded, counted and reported
        kind = "refused" if isinstance(exc, SpallkitError) else "crashed"
        return Verdict("error", None, None, time.process_time() - t0,
                       f"{kind}: {type(exc).__name__}: {exc}")
    return Verdict(fault, freq, speed, time.process_time() - t0)


def spallkit_side():
    """The spallkit diagnoser ``(signal, geometry, nominal_hz, ppr) -> Verdict``, or None and
    the reason it is skipped."""
    try:
        from spallkit.diagnose import diagnose
    except ImportError as exc:
        return None, f"spallkit side skipped: spallkit.diagnose is not importable ({exc})"

    def run(signal, geometry, nominal_hz, ppr):
        def call():
            # the records' geometry is spallkit.model.bearing.BearingGeometry, named
            res = diagnose(signal, geometry, shaft_speed_hz=nominal_hz, pulses_per_rev=ppr)
            speed = getattr(getattr(res, "shaft_speed", None), "mean_hz", None)
            freq = res.fault_frequency_hz
            return (str(res.fault), None if freq is None else float(freq),
                    None if speed is None else float(speed))
        return _timed(call)

    return run, None


def baseline_side(signal, geometry, nominal_hz, ppr):
    """The baseline on the vertical channel (it ignores the tachometer)."""
    def call():
        res = diagnose_baseline(signal.ay, signal.sample_rate_hz, geometry.fault_orders(),
                                nominal_hz)
        return res.fault, res.fault_frequency_hz, None
    return _timed(call)


def _sides():
    run, why = spallkit_side()
    if why:
        print(why)
    return {"spallkit": run, "baseline": baseline_side}


def _pct(k, n):
    return f"{100.0 * k / n:5.1f}% ({k}/{n})" if n else "   -"


def _freq_errors(rows, side):
    """Relative fault-frequency errors (%) of the right fault verdicts."""
    return [100.0 * abs(r[side].fault_frequency_hz - r["fault_frequency_hz"])
            / r["fault_frequency_hz"]
            for r in rows if r["fault"] != "none" and r[side].fault == r["fault"]
            and r[side].fault_frequency_hz is not None]


def summarise(rows, side) -> dict:
    """The numbers of one side over the stream's rows."""
    right = [r[side].fault == r["fault"] for r in rows]
    out = {"n": len(rows), "right": int(sum(right)), "right_percent": 100.0 * np.mean(right)}
    groups = {"fault": lambda r: r["fault"], "speed_profile": lambda r: r["speed_profile"],
              "tacho": lambda r: "tacho" if r["tacho"] else "no tacho"}
    for name, key in groups.items():
        split = defaultdict(list)
        for r, ok in zip(rows, right, strict=True):
            split[key(r)].append(ok)
        out[f"right_by_{name}"] = {k: [int(sum(v)), len(v)] for k, v in sorted(split.items())}
    healthy = [r for r in rows if r["fault"] == "none"]
    out["false_alarms"] = [sum(r[side].fault not in ("none",) for r in healthy), len(healthy)]
    faulty = [r for r in rows if r["fault"] != "none"]
    out["missed"] = [sum(r[side].fault == "none" for r in faulty), len(faulty)]
    errs = _freq_errors(rows, side)
    if errs:
        out["freq_error_percent"] = {
            "n": len(errs), "median": float(np.median(errs)),
            "p95": float(np.percentile(errs, 95)), "max": float(np.max(errs)),
            "within_0.5_percent": 100.0 * float(np.mean(np.asarray(errs) <= 0.5))}
    speed = [100.0 * abs(r[side].shaft_speed_hz / r["mean_shaft_speed_hz"] - 1.0)
             for r in rows if r[side].shaft_speed_hz is not None]
    if speed:
        out["speed_error_percent"] = {"n": len(speed), "median": float(np.median(speed)),
                                      "p95": float(np.percentile(speed, 95))}
    out["cpu_s_median"] = statistics.median(r[side].cpu_s for r in rows)
    out["confusion"] = {t: dict(Counter(r[side].fault for r in rows if r["fault"] == t))
                        for t in FAULTS}
    out["errors"] = [r[side].message for r in rows if r[side].fault == "error"]
    return out


def print_summary(title, sums):
    sides = list(sums)
    print(f"\n{title}")
    width = 24
    print(f"{'':{width}s}" + "".join(f"{s:>22s}" for s in sides))

    def line(label, values):
        print(f"{label:{width}s}" + "".join(f"{v:>22s}" for v in values))

    line("right, overall", [_pct(sums[s]["right"], sums[s]["n"]) for s in sides])
    for group, label in (("fault", "fault"), ("speed_profile", "speed"), ("tacho", "")):
        keys = sums[sides[0]][f"right_by_{group}"]
        for k in keys:
            line(f"  {label + ' ' if label else ''}{k}",
                 [_pct(*sums[s][f"right_by_{group}"][k]) for s in sides])
    line("false alarms (healthy)", [_pct(*sums[s]["false_alarms"]) for s in sides])
    line("missed faults", [_pct(*sums[s]["missed"]) for s in sides])
    for key, label in (("median", "freq err median %"), ("p95", "freq err p95 %"),
                       ("max", "freq err max %"), ("within_0.5_percent", "freq within 0.5 %")):
        line(label, [f"{sums[s]['freq_error_percent'][key]:.3f}"
                     if "freq_error_percent" in sums[s] else "-" for s in sides])
    if any("speed_error_percent" in sums[s] for s in sides):
        line("speed err median/p95 %", [
            "{median:.3f} / {p95:.3f}".format(**sums[s]["speed_error_percent"])
            if "speed_error_percent" in sums[s] else "-" for s in sides])
    line("CPU s/record (median)", [f"{sums[s]['cpu_s_median']:.4f}" for s in sides])
    if len(sides) == 2:
        ratio = sums["spallkit"]["cpu_s_median"] / sums["baseline"]["cpu_s_median"]
        print(f"{'CPU ratio spallkit/base':{width}s}{ratio:>22.2f}")
    for s in sides:
        print(f"\nconfusion ({s}): rows truth, columns verdict")
        cols = list(FAULTS) + (["error"] if sums[s]["errors"] else [])
        print(f"{'':12s}" + "".join(f"{c:>11s}" for c in cols))
        for t in FAULTS:
            print(f"{t:12s}" + "".join(f"{sums[s]['confusion'][t].get(c, 0):>11d}" for c in cols))
        for msg in sums[s]["errors"][:5]:
            print(f"  error: {msg}")


def run_stream(name, n, sides):
    rows = []
    active = {k: v for k, v in sides.items() if v is not None}
    for i, rec in enumerate(stream(SEEDS[name], n)):
        tr = rec.truth
        sig = rec.to_signal()
        row = {"index": i, "fault": tr.fault, "speed_profile": tr.speed_profile,
               "tacho": rec.tacho is not None, "fault_frequency_hz": tr.fault_frequency_hz,
               "mean_shaft_speed_hz": tr.mean_shaft_speed_hz, "geometry": tr.geometry.name,
               "sample_rate_hz": rec.sample_rate_hz, "snr_db": tr.snr_db}
        for side, fn in active.items():
            row[side] = fn(sig, tr.geometry, tr.nominal_shaft_speed_hz, rec.pulses_per_rev)
        rows.append(row)
    sums = {s: summarise(rows, s) for s in active}
    print_summary(f"{name} stream (seed {SEEDS[name]}), {n} records", sums)
    return {"stream": name, "seed": SEEDS[name], "summary": sums,
            "records": [{k: (v.__dict__ if isinstance(v, Verdict) else v)
                         for k, v in r.items()} for r in rows]}


def run_mfpt(dev_only, sides):
    from benchmarks import mfpt

    recs = mfpt.records(names=list(MFPT_DEV) if dev_only else None)
    geometry = GEOMETRIES["mfpt_nice"]
    active = {k: v for k, v in sides.items() if v is not None}
    print(f"\nMFPT records ({'the 7 development records' if dev_only else 'all, held-out'}"
          "; dev = development record, tune = tuning allowed), NICE bearing, nominal speed")
    head = f"{'record':24s} {'role':9s} {'truth':18s}"
    print(head + "".join(f" {s + ' verdict':>29s} {'off %':>6s} {'ok':>3s} {'CPU s':>6s}"
                         for s in active))
    out, score = [], {s: [0, 0] for s in active}
    for r in recs:
        truth = MFPT_FAULT[r.kind]
        f_true = float(r.metadata[MFPT_FREQ_KEY[r.kind]]) if r.kind in MFPT_FREQ_KEY else None
        role = ("dev,tune" if r.name in MFPT_TUNING else "dev" if r.name in MFPT_DEV
                else "held-out")
        sig = Signal(r.sample_rate_hz, ay=r.signal)
        row = {"name": r.name, "role": role, "fault": truth, "fault_frequency_hz": f_true,
               "sample_rate_hz": r.sample_rate_hz}
        text = f"{r.name:24s} {role:9s} {truth + (f' {f_true:.2f}' if f_true else ''):18s}"
        for side, fn in active.items():
            v = fn(sig, geometry, r.shaft_speed_hz, None)
            ok = v.fault == truth and (f_true is None or (
                v.fault_frequency_hz is not None
                and abs(v.fault_frequency_hz / f_true - 1.0) <= 0.01))
            score[side][0] += ok
            score[side][1] += 1
            freq = "" if v.fault_frequency_hz is None else f" {v.fault_frequency_hz:.2f}"
            off = ("" if v.fault_frequency_hz is None or f_true is None
                   else f"{100.0 * (v.fault_frequency_hz / f_true - 1.0):+.2f}")
            text += f" {v.fault + freq:>29s} {off:>6s} {'yes' if ok else 'NO':>3s} {v.cpu_s:6.3f}"
            row[side] = v.__dict__ | {"within_1_percent_and_right": bool(ok)}
        print(text)
        out.append(row)
    for side, (k, n) in score.items():
        print(f"{side}: right (and within 1 % where faulty): {_pct(k, n)}")
    return {"mfpt": "dev" if dev_only else "all", "score": score, "records": out}


def run_speed(sides, repeat):
    rng = np.random.default_rng(SEEDS["tuning"])
    rec = textbook_record(rng, fault="outer race", sample_rate_hz=51200.0, duration_s=4.0,
                          shaft_speed_hz=30.0, geometry=GEOMETRIES["cwru_6205"], snr_db=6.0,
                          n_transients=0)
    sig, tr = rec.to_signal(), rec.truth
    active = {k: v for k, v in sides.items() if v is not None}
    out = {}
    print(f"\nspeed: one 4 s record at 51.2 kHz (outer race, constant speed, SNR 6 dB), "
          f"{repeat} runs "
          "after one warm-up, in this process (CPU and wall time)")
    for side, fn in active.items():
        first = fn(sig, tr.geometry, tr.nominal_shaft_speed_hz, None)
        cpu, wall = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            v = fn(sig, tr.geometry, tr.nominal_shaft_speed_hz, None)
            wall.append(time.perf_counter() - t0)
            cpu.append(v.cpu_s)
        out[side] = {"first_cpu_s": first.cpu_s, "cpu_s_median": statistics.median(cpu),
                     "wall_s_median": statistics.median(wall), "verdict": v.fault}
        print(f"{side:9s} median CPU {out[side]['cpu_s_median']:.4f} s, wall "
              f"{out[side]['wall_s_median']:.4f} s (first call {first.cpu_s:.3f} s), "
              f"verdict {v.fault}")
    if len(out) == 2:
        ratio = out["spallkit"]["cpu_s_median"] / out["baseline"]["cpu_s_median"]
        target = "meets" if out["spallkit"]["cpu_s_median"] <= 0.25 else "MISSES"
        print(f"ratio spallkit/baseline (CPU): {ratio:.2f}; spallkit {target} the 0.25 s target")
        out["ratio"] = ratio
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--stream", choices=sorted(SEEDS), help="textbook records")
    mode.add_argument("--mfpt", action="store_true", help="the MFPT records")
    mode.add_argument("--speed", action="store_true", help="time one 4 s record")
    ap.add_argument("--n", type=int, default=100, help="records of the stream (100)")
    ap.add_argument("--dev", action="store_true", help="--mfpt: the 7 development records")
    ap.add_argument("--repeat", type=int, default=15, help="--speed: timed runs (15)")
    ap.add_argument("--baseline-only", action="store_true", help="skip the spallkit side")
    ap.add_argument("--json", metavar="FILE", help="save the numbers")
    args = ap.parse_args(argv)
    sides = ({"spallkit": None, "baseline": baseline_side} if args.baseline_only
             else _sides())
    if args.stream:
        result = run_stream(args.stream, args.n, sides)
    elif args.mfpt:
        from benchmarks.mfpt import MfptUnavailable

        try:
            result = run_mfpt(args.dev, sides)
        except MfptUnavailable as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    else:
        result = run_speed(sides, args.repeat)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1, default=float)
        print(f"\nsaved {args.json}")
    # a crash (not a one-line refusal) is a bug: say so in the exit code
    crashed = any(isinstance(v, dict) and str(v.get("message", "")).startswith("crashed")
                  for r in result.get("records", []) for v in r.values())
    return 1 if crashed else 0


if __name__ == "__main__":
    raise SystemExit(main())

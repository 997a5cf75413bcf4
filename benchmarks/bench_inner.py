"""Accuracy benchmark of the size estimator on blind simulated inner-race spalls (issue #21).

The stream of issue #21, on the paper's bearing (``paper_case()``): extent 10-100 deg of the
inner raceway, depth 30-100 um, load 300-600 N (downward), shaft speed 15-30 Hz, 1 % slip,
a random initial defect angle (``center_rad`` uniform in [0, 2 pi): where the defect sits
at t = 0 relative to the load) and a random initial cage angle, 1 s records at 32,768 Hz
(``--duration``, ``--rate``), white noise at SNR 15-30 dB per channel (one draw per record,
relative to each channel's own level, as ``bench_estimate`` adds it), one or two channels
(drawn: half the records both, a quarter ``ax`` only, a quarter ``ay`` only). The defect
turns with the shaft (Section 2.3, ``phi_f(t) = phi_f0 + w_s t``): spallkit's own
inner-race simulation, with the other reading of the contact dashpot of Eq. (9) (ring
velocities only) and a tighter tolerance than the estimator synthesises with, as in
``bench_estimate``, so that the estimator is not graded on its own simulator's quirks.

With ``--speed-error E`` each record is simulated at ``(1 + E)`` times the case's nominal
shaft speed while the case given to the estimator keeps the nominal (issue #21: a record
2 % off the nominal must size as well as one at the nominal).

Two streams, never mixed: ``--tune`` (seed ``TUNING_SEED``) for every decision, the default
evaluation stream (seed ``EVALUATION_SEED``) to report, run once. The report: the race
called right (``race == "inner"``, or the diagnosis' fault type "inner race"); the branch
right (``|estimate - truth| < s / 2``, ``s`` the ball spacing; and, looser, the same
``k = floor(extent / s)``) outside +-3 deg of a multiple of ``s``; the median and 95th
percentile of the extent error of the "sized" answers; how often the 90 % interval holds
the truth; the size classes; the refusals and why; the median CPU time per estimate; and
issue #21's targets beside them.

``--housing`` views every record through a housing the case lacks (drawn as in
``bench_transfer``); with ``--baseline`` as well, each record's machine is first calibrated
on a 2 s healthy baseline of its own (the record's channels and housing;
:func:`inner_baseline`), and the record estimated with the calibrated case (a refused
calibration leaves the nominal case, as a user would go on).

``--outer-check`` draws the same records with an outer-race defect in the load zone
(270 deg, where ``estimate`` assumes it) instead, to confirm that the race is called
"outer" there: race accuracy only.

Run from the repository root:
    python -m benchmarks.bench_inner --tune [--cases 100] [--speed-error 0.02]
    python -m benchmarks.bench_inner --tune --only 3 7      (those records, verbosely)
    python -m benchmarks.bench_inner --tune --outer-check
    python -m benchmarks.bench_inner --tune --housing --baseline
    python -m benchmarks.bench_inner [--json rows.json]    (the evaluation stream)
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from collections import Counter
from dataclasses import replace

from benchmarks._common import (
    RECORD_DAMPING_RATE,
    RECORD_RTOL,
    add_white_noise,
    called_race,
    draw_housing,
    estimator_settings,
    pin_one_core,
)

if __name__ == "__main__":  # a benchmark run is timed on one core; an import (tests) is not
    pin_one_core()

import numpy as np  # noqa: E402

from spallkit.calibration.fit import calibrate  # noqa: E402
from spallkit.casefile import load_case, paper_case  # noqa: E402
from spallkit.errors import SpallkitError  # noqa: E402
from spallkit.estimator.estimate import estimate_defect  # noqa: E402
from spallkit.io import Signal  # noqa: E402
from spallkit.model.bearing import characteristic_frequencies  # noqa: E402
from spallkit.model.defect import SquareDefect  # noqa: E402
from spallkit.model.dynamics import simulate  # noqa: E402
from spallkit.model.params import SimulationSettings  # noqa: E402

#: the stream for every tuning decision (``--tune``)
TUNING_SEED = 2101
#: the stream the figures are reported on; never used for tuning
EVALUATION_SEED = 20261218
#: ``--housing``: the housings' generator is ``[seed, record, HOUSING_STREAM]``
HOUSING_STREAM = 20
#: ``--baseline``: the baselines' generator is ``[seed, record, BASELINE_STREAM]``
BASELINE_STREAM = 21

EXTENT_DEG = (10.0, 100.0)
DEPTH_UM = (30.0, 100.0)
LOAD_N = (300.0, 600.0)
SHAFT_SPEED_HZ = (15.0, 30.0)
SNR_DB = (15.0, 30.0)
SLIP_PERCENT = 1.0
#: the degenerate zone of issue #21: within this of a multiple of the ball spacing the entry
#: and exit events overlap and the branch is not graded
DEGENERATE_DEG = 3.0
#: where an outer-race defect of ``--outer-check`` sits: the load zone of a downward load
OUTER_CENTER_RAD = math.radians(270.0)

#: issue #21's targets (the CPU one is for ``bench_estimate``'s records, checked here too)
TARGETS = {"race_percent": 100.0, "branch_percent": 90.0, "median_error_deg": 1.0,
           "coverage_percent": 85.0, "median_cpu_s": 1.5}


def draw_channels(rng) -> str:
    """``"both"`` half the time, else ``"ax"`` or ``"ay"``: one or two channels."""
    if rng.integers(2) == 0:
        return "both"
    return ("ax", "ay")[int(rng.integers(2))]


def inner_record(rng, base, rate: float = 32768.0, duration_s: float = 1.0,
                 speed_error: float = 0.0, *, race: str = "inner", housing=None):
    """One record of the inner-race stream, simulated with spallkit's model.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws everything about the record (one generator per record keeps a stream
        reproducible record by record).
    base : Case
        Bearing, assembly and damping (the paper's in the benchmark); its operating point,
        defect and simulation settings are replaced.
    rate : float
        Sample rate, Hz.
    duration_s : float
        Record length, s.
    speed_error : float
        Relative error of the nominal speed: the record is simulated at
        ``(1 + speed_error)`` times the drawn speed, the estimator's case keeps the drawn one.
    race : {"inner", "outer"}
        ``"outer"`` puts the same defect on the outer race, in the load zone (270 deg),
        with every other draw unchanged (``--outer-check``).
    housing : TransferPath, optional
        A housing between the rings and the sensor (``--housing``), applied to both
        channels before the noise; the case does not know it.

    Returns
    -------
    signal : Signal
        The drawn channels (m/s^2), each of shape ``(round(rate * duration_s),)``.
    case : Case
        What the estimator is given: the operating point at the nominal speed, no defect.
    truth : dict
        What was simulated, in SI units with the unit in each key (angles also in degrees,
        the extent also in mm of arc on the defect's raceway).

    Examples
    --------
    >>> import numpy as np
    >>> from spallkit.casefile import paper_case
    >>> sig, case, truth = inner_record(np.random.default_rng([1, 0]), paper_case(),
    ...                                 duration_s=0.1, speed_error=0.02)
    >>> round(truth["shaft_speed_hz"] / case.operating.shaft_speed_hz, 6), truth["race"]
    (1.02, 'inner')
    """
    if race not in ("inner", "outer"):
        raise ValueError(f"race {race!r}: use 'inner' or 'outer'")
    extent_deg = rng.uniform(*EXTENT_DEG)
    depth_um = rng.uniform(*DEPTH_UM)
    load_N = rng.uniform(*LOAD_N)
    nominal_hz = rng.uniform(*SHAFT_SPEED_HZ)
    snr_db = rng.uniform(*SNR_DB)
    center_rad = rng.uniform(0.0, 2.0 * math.pi)
    cage_rad = rng.uniform(0.0, 2.0 * math.pi)
    channels = draw_channels(rng)
    seed = int(rng.integers(1 << 30))
    true_hz = nominal_hz * (1.0 + speed_error)
    op = replace(base.operating, shaft_speed_hz=nominal_hz, load_x_N=0.0, load_y_N=-load_N,
                 slip_percent=SLIP_PERCENT, seed=seed)
    placed = center_rad if race == "inner" else OUTER_CENTER_RAD
    defect = SquareDefect(math.radians(extent_deg), depth_um * 1e-6, placed, race=race)
    signal = _measured(rng, base, replace(op, shaft_speed_hz=true_hz), defect, housing,
                       rate=rate, duration_s=duration_s, cage_rad=cage_rad, snr_db=snr_db,
                       channels=channels)
    b = base.bearing
    radius = b.inner_race_radius_m if race == "inner" else b.outer_race_radius_m
    freqs = characteristic_frequencies(b, true_hz)
    truth = {"race": race, "extent_rad": defect.extent_rad, "extent_deg": extent_deg,
             "extent_mm": defect.extent_rad * radius * 1e3, "depth_m": defect.depth_m,
             "depth_um": depth_um, "load_y_N": -load_N, "shaft_speed_hz": true_hz,
             "nominal_shaft_speed_hz": nominal_hz, "speed_error": speed_error,
             "center_rad": placed, "center_deg": math.degrees(placed),
             "initial_cage_angle_rad": cage_rad, "snr_db": snr_db, "channels": channels,
             "slip_percent": SLIP_PERCENT, "seed": seed, "sample_rate_hz": rate,
             "duration_s": duration_s, "bpfi_hz": freqs.bpfi_hz, "bpfo_hz": freqs.bpfo_hz}
    return signal, replace(base, operating=op).with_defect(None), truth


def inner_baseline(rng, base, truth: dict, housing=None, *, seconds: float = 2.0):
    """A healthy baseline of the machine of one record (``--baseline``): the record's
    true speed, load, channels and housing, no defect, a small broadband roughness force
    and white sensor noise as in ``bench_calibrate`` (``ROUGHNESS_N``, ``BASELINE_NOISE``).

    ``rng`` draws the noise and the initial cage angle (a generator of the baseline's own,
    so that the records' draws stay those without it); returns a :class:`Signal`."""
    from benchmarks.bench_calibrate import BASELINE_NOISE, ROUGHNESS_N

    op = replace(base.operating, shaft_speed_hz=truth["shaft_speed_hz"], load_x_N=0.0,
                 load_y_N=truth["load_y_N"], slip_percent=SLIP_PERCENT,
                 roughness_force_N=ROUGHNESS_N, seed=int(rng.integers(1 << 30)))
    return _measured(rng, base, op, None, housing, rate=truth["sample_rate_hz"],
                     duration_s=seconds, cage_rad=float(rng.uniform(0.0, 2.0 * math.pi)),
                     snr_db=20 * math.log10(1 / BASELINE_NOISE), channels=truth["channels"])


def _measured(rng, base, op, defect, housing, *, rate: float, duration_s: float,
              cage_rad: float, snr_db: float, channels: str) -> Signal:
    """What the sensor records of ``base`` at the operating point ``op`` with ``defect``:
    spallkit's simulation with the other dashpot reading and a tighter tolerance, through
    ``housing`` (None: none), with white noise at ``snr_db`` drawn from ``rng``, on the
    ``channels`` (``"both"``, ``"ax"`` or ``"ay"``)."""
    case = replace(base, operating=op, damping=replace(base.damping, rate=RECORD_DAMPING_RATE),
                   simulation=SimulationSettings(duration_s=duration_s, sample_rate_hz=rate,
                                                 rtol=RECORD_RTOL,
                                                 initial_cage_angle_rad=cage_rad),
                   ).with_defect(defect)
    a = simulate(case).sensor_acceleration.copy()
    if housing is not None:
        a = housing.apply(a, rate, axis=0)
    add_white_noise(rng, a, snr_db)
    return Signal(rate, None if channels == "ay" else a[:, 0],
                  None if channels == "ax" else a[:, 1])


def degenerate(extent_deg: float, spacing_deg: float) -> bool:
    """Within ``DEGENERATE_DEG`` of a multiple of the ball spacing."""
    m = extent_deg % spacing_deg
    return min(m, spacing_deg - m) < DEGENERATE_DEG


def score(res, truth: dict, spacing_deg: float) -> dict:
    """One record's row: the answer against the truth (angles in deg)."""
    est = None if res is None else res.extent_deg
    iv = None if res is None else getattr(res, "extent_interval_rad", None)
    iv_deg = None if iv is None else [math.degrees(v) for v in iv]
    t = truth["extent_deg"]
    race = None if res is None else called_race(res)
    fault = {} if res is None else (res.fault or {})
    return {
        "race_called": race, "race_right": race == truth["race"],
        # the speed the estimator sized with, and where it came from (issue #21, item 5)
        "speed_used_hz": fault.get("shaft_speed_hz"), "speed_source": fault.get("speed_source"),
        "size_class": None if res is None else res.size_class,
        "extent_deg": est, "extent_mm": None if res is None else res.extent_mm,
        "extent_interval_deg": iv_deg,
        "covered": None if iv_deg is None else bool(iv_deg[0] <= t <= iv_deg[1]),
        "order": None if res is None else res.order,
        "error_deg": None if est is None else abs(est - t),
        "right_branch": est is not None and abs(est - t) < spacing_deg / 2,
        # bench_estimate's looser criterion: the same k = floor(extent / s), which forgives
        # the mirror family's error within a branch
        "same_k": est is not None and est // spacing_deg == t // spacing_deg,
        "degenerate": degenerate(t, spacing_deg),
        "refused": est is None,
    }


def message_kind(message: str) -> str:
    """A refusal message's first clause with its numbers blanked, so that like refusals
    count together (the full text of one of them is printed)."""
    blanked = re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", message)
    return re.split(r"[;(]", blanked)[0].strip()


def _pct(part: int, whole: int) -> str:
    return f"{100.0 * part / whole:5.1f} % ({part}/{whole})" if whole else "  n/a (0/0)"


def _verbose(i: int, truth: dict, res) -> None:
    print(f"record {i}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                      for k, v in truth.items()))
    if res is None:
        return
    print(f"  {res.message}\n  answer: {res.answer}\n  fault: {res.fault}")
    for c in res.candidates:
        print(f"    {c.extent_deg:7.2f} k={c.order} {c.family:6s} score {c.score:.4f} "
              f"p {c.probability:.3f} {c.note}")


def summarise(rows: list[dict], *, outer_check: bool) -> dict:
    """The figures of the report, from the rows (also saved with ``--json``)."""
    n = len(rows)
    out = {"records": n, "race_right": sum(r["race_right"] for r in rows),
           "races_called": dict(Counter(str(r["race_called"]) for r in rows)),
           "refused": sum(r["refused"] for r in rows),
           "median_cpu_s": float(np.median([r["cpu_s"] for r in rows])) if rows else None}
    if outer_check:
        return out
    graded = [r for r in rows if not r["degenerate"]]
    sized = [r["error_deg"] for r in rows if r["size_class"] == "sized"]
    with_iv = [r for r in rows if r["covered"] is not None]
    out.update({
        "graded": len(graded), "right_branch": sum(r["right_branch"] for r in graded),
        "same_k": sum(r["same_k"] for r in graded),
        "sized": len(sized),
        "median_error_deg": float(np.median(sized)) if sized else None,
        "p95_error_deg": float(np.percentile(sized, 95)) if sized else None,
        "with_interval": len(with_iv), "covered": sum(r["covered"] for r in with_iv),
        "size_classes": dict(Counter(str(r["size_class"]) for r in rows)),
    })
    return out


def report(rows: list[dict], summary: dict, *, header: str, outer_check: bool) -> None:
    n = summary["records"]
    print(f"\n{header}")
    race = "outer" if outer_check else "inner"
    races = ", ".join(f"{k}: {v}" for k, v in sorted(summary["races_called"].items()))
    print(f"  race called {race!r}:      {_pct(summary['race_right'], n)}   target "
          f"{TARGETS['race_percent']:.0f} %   (called: {races})")
    if not outer_check:
        print(f"  right branch, outside +-{DEGENERATE_DEG:g} deg of a multiple of the spacing: "
              f"{_pct(summary['right_branch'], summary['graded'])}   target >= "
              f"{TARGETS['branch_percent']:.0f} %")
        print(f"    (the same k = floor(extent / s) as the truth: "
              f"{_pct(summary['same_k'], summary['graded'])}, bench_estimate's criterion)")
        if summary["sized"]:
            print(f"  |extent error| of the {summary['sized']} 'sized': median "
                  f"{summary['median_error_deg']:.3f} deg (target <= "
                  f"{TARGETS['median_error_deg']:g}), 95th percentile "
                  f"{summary['p95_error_deg']:.3f} deg")
        else:
            print(f"  |extent error|: no 'sized' answer (target median <= "
                  f"{TARGETS['median_error_deg']:g} deg)")
        held = _pct(summary["covered"], summary["with_interval"])
        print(f"  90 % interval holds the truth: {held} of those with one "
              f"(target >= {TARGETS['coverage_percent']:.0f} %); "
              f"{n - summary['with_interval']} without an interval")
        classes = ", ".join(f"{k}: {v}" for k, v in sorted(summary["size_classes"].items()))
        print(f"  size classes: {classes}")
    if summary["median_cpu_s"] is not None:
        cpu = [r["cpu_s"] for r in rows]
        print(f"  CPU per estimate: median {summary['median_cpu_s']:.2f} s, max {max(cpu):.2f} s"
              f"   target median <= {TARGETS['median_cpu_s']:g} s")
    refusals = Counter(message_kind(r["message"]) for r in rows if r["refused"])
    print(f"  refused (no size): {summary['refused']} of {n}")
    for kind, count in refusals.most_common():
        example = next(r for r in rows if r["refused"] and message_kind(r["message"]) == kind)
        print(f"    {count:3d} x  {example['message']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--tune", action="store_true", help="the tuning stream (default: the "
                    "evaluation stream, never for tuning)")
    ap.add_argument("--only", type=int, nargs="+", metavar="I",
                    help="run these record indices, verbosely")
    ap.add_argument("--speed-error", type=float, default=0.0, metavar="E",
                    help="simulate at (1 + E) x the case's nominal speed, e.g. 0.02")
    ap.add_argument("--duration", type=float, default=1.0, help="record length, s")
    ap.add_argument("--rate", type=float, default=32768.0, help="sample rate, Hz")
    ap.add_argument("--outer-check", action="store_true",
                    help="the same records with an outer-race defect: race accuracy only")
    ap.add_argument("--housing", action="store_true",
                    help="view every record through a housing the case lacks (1 to 4 modes, "
                    "0.5-10 kHz, as in bench_transfer), drawn from a generator of its own")
    ap.add_argument("--baseline", action="store_true",
                    help="calibrate on a 2 s healthy baseline of each record's machine (its "
                    "channels and housing) and estimate with the calibrated case; a refused "
                    "calibration leaves the nominal case, as a user would go on")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="estimator settings to change (a tuning experiment)")
    ap.add_argument("--json", metavar="PATH", help="save the per-record rows and the summary")
    ap.add_argument("--case", help="bearing, assembly and damping from this case file "
                    "(default: the paper's)")
    args = ap.parse_args()
    if not -0.2 < args.speed_error < 0.2:
        raise SystemExit(f"--speed-error {args.speed_error}: give a fraction such as 0.02")
    settings = estimator_settings(args.set)
    seed = TUNING_SEED if args.tune else EVALUATION_SEED
    base = paper_case() if args.case is None else load_case(args.case)
    b = base.bearing
    spacing_deg = math.degrees(b.ball_spacing_rad)
    race = "outer" if args.outer_check else "inner"
    slowest = characteristic_frequencies(b, SHAFT_SPEED_HZ[0] * (1 + min(args.speed_error, 0)))
    print(f"inner-race stream ({'tuning' if args.tune else 'evaluation'}, seed {seed}), "
          f"{race}-race defects; {args.duration:g} s at {args.rate:g} Hz: at the slowest speed "
          f"{slowest.bpfi_hz * args.duration:.0f} inner-race passes (BPFI), "
          f"{slowest.bpfo_hz * args.duration:.0f} outer-race passes, "
          f"{slowest.shaft_hz * args.duration:.0f} shaft revolutions")
    rows = []
    for i in (args.only or range(args.cases)):
        rng = np.random.default_rng([seed, i])  # one generator per record: reproducible
        # the housing's own generator: the records' other draws stay those without it
        housing = draw_housing(np.random.default_rng([seed, i, HOUSING_STREAM])) if (
            args.housing) else None
        signal, case, truth = inner_record(rng, base, args.rate, args.duration,
                                           args.speed_error, race=race, housing=housing)
        if args.baseline:
            base_rec = inner_baseline(np.random.default_rng([seed, i, BASELINE_STREAM]),
                                      base, truth, housing)
            t_cal = time.process_time()
            try:
                cal = calibrate([base_rec], case, names=[f"record {i} baseline"])
                case, cal_note = cal.case, cal.message
            except SpallkitError as exc:
                cal_note = f"refused: {exc}"
            print(f"  {i:3d} calibration ({time.process_time() - t_cal:.1f} s): "
                  f"{cal_note[:160]}", flush=True)
        t0 = time.process_time()
        try:
            res = estimate_defect(signal, case, settings=settings)
            message = res.message
        except SpallkitError as exc:
            res, message = None, f"{type(exc).__name__}: {exc}"
        cpu = time.process_time() - t0
        if args.only:
            _verbose(i, truth, res)
        row = {"index": i, **truth, **score(res, truth, spacing_deg), "cpu_s": cpu,
               "message": message}
        rows.append(row)
        est = row["extent_deg"]
        flag = ("" if row["race_right"] else f"  RACE {row['race_called']}") + (
            "" if args.outer_check or row["right_branch"] or row["degenerate"]
            else "  WRONG BRANCH" if est is not None else "  refused")
        print(f"  {i:3d} extent {truth['extent_deg']:6.2f}  est "
              f"{'-' if est is None else f'{est:.2f}':>6}  [{row['size_class']}]  "
              f"{truth['shaft_speed_hz']:5.2f} Hz {-truth['load_y_N']:4.0f} N "
              f"{truth['depth_um']:3.0f} um  {truth['channels']:4s} snr {truth['snr_db']:4.1f} dB"
              f"  {cpu:.2f} s{'  degenerate' if row['degenerate'] else ''}{flag}")
    summary = summarise(rows, outer_check=args.outer_check)
    header = (f"inner-race benchmark ({'tuning' if args.tune else 'evaluation'} stream, "
              f"{len(rows)} records, {race}-race defects, speed error {args.speed_error:+g}"
              f"{', behind a housing' if args.housing else ''}"
              f"{', calibrated on a baseline' if args.baseline else ''}"
              f"{', settings changed: ' + ' '.join(args.set) if args.set else ''})")
    report(rows, summary, header=header, outer_check=args.outer_check)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"stream": "tuning" if args.tune else "evaluation", "seed": seed,
                       "race": race, "speed_error": args.speed_error,
                       "duration_s": args.duration, "sample_rate_hz": args.rate,
                       "settings_changed": args.set, "targets": TARGETS,
                       "summary": summary, "rows": rows}, fh, indent=1)
        print(f"  rows saved to {args.json}")


if __name__ == "__main__":
    main()

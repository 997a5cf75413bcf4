"""Synthetic fleet benchmark: trend accuracy against known growth, and fleet throughput.

Six machines, twelve 1 s recordings each over 90 days (the paper's bearing at each
machine's own speed and load; records drawn as in ``bench_estimate.py``: 1 % slip, the
"relative" contact dashpot for the truth, random initial cage angle; see
:mod:`spallkit.testing.fleet_records`):

==========  ====================================================  =====  =====  ======
machine     outer-race spall, extent in deg (day d)                noise  SNR    Hz / N
==========  ====================================================  =====  =====  ======
pump-01     10 + 0.4 d: linear, crosses the ball spacing (40 deg)  white  20 dB  20/400
pump-02     18 + d/6: linear, slow                                 pink   15 dB  15/300
fan-03      25 + 0.15 d, 0.55 deg/day from day 45: crosses 40 deg  pink   25 dB  25/500
fan-04      8 + 0.1 d, 0.5 deg/day from day 55                     white  12 dB  30/600
motor-05    none (healthy)                                         white  20 dB  20/450
motor-06    none (healthy)                                         pink   20 dB  28/350
==========  ====================================================  =====  =====  ======

The fleet is run with ``--limit-mm 16`` (38.8 deg, near the ball spacing) once per worker
count (default 1 and 2, a fresh local cluster each). Targets (issue 14): growth rates (of
the latest segment) within 15 %, the date the limit is reached within 10 days, no healthy
machine flagged, the report complete (a row and a plot per machine). Throughput is
records per CPU-minute, a CPU-minute being one worker for one minute of the computing
window (from the first task to the last result, after the workers are up and warm), and
the scaling from 1 to 2 workers is the ratio of the records per wall-minute (target
>= 1.8). On a shared machine the workers may get less than a core each (``utilisation``,
task CPU over worker wall time, falls while ``busy``, the share of the window spent in
tasks, stays near 1); the benchmark then also prints the scaling that dedicated cores would
give, from each worker's task CPU and idle time. The results of all worker counts must be
identical (timing columns aside).

The recordings go to ``DIR/fleet`` (``fleet.csv``, ``cases/``, ``data/``; reused while the
settings are the same), so ``--data-only`` makes a fleet to try ``spallkit fleet`` on
(``examples/fleet.toml`` reads it).

Run from the repository root:
    python -m benchmarks.bench_fleet [--out DIR] [--workers 1 2] [--records 12]
      [--machines pump-01 motor-05 ...] [--data-only]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import pandas as pd

from spallkit.fleet import TIMING_COLUMNS, run_fleet
from spallkit.testing.fleet_records import MachineSpec, accelerating, linear, write_fleet

LIMIT_MM = 16.0
START = datetime(2025, 1, 6, 8, 0)
MM_PER_DEG = (19.66 + 3.97) * math.pi / 180.0  # the paper bearing's outer raceway

# name -> (spec, rate of the latest segment in deg/day, change day or None)
FLEET = {
    "pump-01": (MachineSpec("pump-01", linear(10.0, 0.4), 20.0, 400.0, "white", 20.0),
                0.4, None),
    "pump-02": (MachineSpec("pump-02", linear(18.0, 1 / 6), 15.0, 300.0, "pink", 15.0),
                1 / 6, None),
    "fan-03": (MachineSpec("fan-03", accelerating(25.0, 0.15, 45.0, 0.55), 25.0, 500.0,
                           "pink", 25.0), 0.55, 45.0),
    "fan-04": (MachineSpec("fan-04", accelerating(8.0, 0.1, 55.0, 0.5), 30.0, 600.0,
                           "white", 12.0), 0.5, 55.0),
    "motor-05": (MachineSpec("motor-05", None, 20.0, 450.0, "white", 20.0), None, None),
    "motor-06": (MachineSpec("motor-06", None, 28.0, 350.0, "pink", 20.0), None, None),
}


def limit_day(spec: MachineSpec, limit_deg: float, until: float = 400.0) -> float | None:
    """The day the true extent reaches ``limit_deg`` (bisection on the known curve)."""
    if spec.extent_deg is None or spec.extent_deg(until) < limit_deg:
        return None
    lo, hi = 0.0, until
    if spec.extent_deg(lo) >= limit_deg:
        return lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spec.extent_deg(mid) < limit_deg else (lo, mid)
    return 0.5 * (lo + hi)


def make(folder: Path, names: list[str], records: int) -> Path:
    manifest = folder / "fleet.csv"
    stamp = folder / "fleet.json"
    want = {"machines": names, "records": records, "version": 1}
    if manifest.exists() and stamp.exists() and json.loads(stamp.read_text()) == want:
        return manifest  # simulated before, with the same settings
    t0 = time.perf_counter()
    write_fleet(folder, [FLEET[n][0] for n in names],
                days=list(np.linspace(0.0, 90.0, records)), start=START, duration_s=1.0)
    stamp.write_text(json.dumps(want))
    print(f"simulated {len(names) * records} recordings in {time.perf_counter() - t0:.0f} s")
    return manifest


def run(manifest: Path, out: Path, workers: int) -> dict:
    marks: list[float] = []

    def progress(state) -> None:
        marks.append(time.perf_counter())

    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    df = run_fleet(manifest, out_dir=out, workers=workers, limit_mm=LIMIT_MM,
                   progress=progress)
    total = time.perf_counter() - t0
    window = marks[-1] - marks[0]  # the first call comes once the workers are warm
    n = len(df)
    cpu = float(df["cpu_s"].sum())
    # On a shared machine the OS may give the workers less than a core each. A worker's
    # time on dedicated cores would be its tasks' CPU plus the time it waited for work
    # (the window less its tasks' wall time); the slowest worker sets the window.
    per = df.groupby("worker")[["cpu_s", "wall_s"]].sum()
    dedicated = float((per["cpu_s"] + (window - per["wall_s"]).clip(lower=0.0)).max())
    return {"workers": workers, "records": n, "wall_total_s": total, "wall_compute_s": window,
            "load_average_before": load,
            # the share of its core each worker spent in tasks: below ~0.95, the workers were
            # waiting for cores (other processes on the machine) or for work (the tail)
            "utilisation": cpu / (window * workers),
            "busy": float(per["wall_s"].sum() / (window * workers)),
            "dedicated_core_window_s": dedicated,
            "records_per_wall_minute": 60 * n / window,
            "records_per_cpu_minute": 60 * n / (window * workers),
            "task_cpu_s_median": float(df["cpu_s"].median()), "task_cpu_s_total": cpu,
            "records_per_task_cpu_minute": 60 * n / cpu, "df": df}


def wait_quiet(minutes: float, level: float = 0.3) -> None:
    deadline = time.monotonic() + 60 * minutes
    while os.getloadavg()[0] > level and time.monotonic() < deadline:
        time.sleep(5)


def grade(out: Path, names: list[str]) -> tuple[list[dict], bool]:
    machines = pd.read_parquet(out / "machines.parquet").set_index("machine")
    report = (out / "report.html").read_text(encoding="utf-8")
    rows, ok = [], True
    for name in names:
        spec, rate_deg, change = FLEET[name]
        m = machines.loc[name]
        row = {"machine": name, "status": m["status"]}
        if rate_deg is None:
            row["flagged"] = m["status"] != "healthy"
            ok &= not row["flagged"]
        else:
            truth = rate_deg * MM_PER_DEG
            got = m["growth_mm_per_day"]
            row.update(rate_true=truth, rate=got, rate_low=m["growth_mm_per_day_low"],
                       rate_high=m["growth_mm_per_day_high"],
                       rate_err=abs(got / truth - 1) if pd.notna(got) else math.inf)
            ok &= row["rate_err"] <= 0.15
            day = limit_day(spec, LIMIT_MM / MM_PER_DEG)
            first = pd.Timestamp(m["first_timestamp"])
            true_date = START + timedelta(days=day) if day is not None else None
            got_date = pd.Timestamp(m["limit_date"]) if pd.notna(m["limit_date"]) else None
            row.update(limit_true=str(true_date)[:16], limit=str(got_date)[:16],
                       limit_low=str(m["limit_date_low"])[:10],
                       limit_high=str(m["limit_date_high"])[:10])
            if true_date is not None:
                err = abs((got_date - pd.Timestamp(true_date)).total_seconds()) / 86400 \
                    if got_date is not None else math.inf
                row["limit_err_days"] = err
                ok &= err <= 10.0
            row["change_true"] = None if change is None else str(
                (first.floor("D") + pd.Timedelta(days=change)).date())
            row["change"] = m["change_points"] if pd.notna(m["change_points"]) else None
        row["in_report"] = (f"data-machine='{name}'" in report)
        ok &= row["in_report"]
        rows.append(row)
    svgs = len(re.findall(r"<svg class='trend'", report))
    ok &= svgs == len(names)
    return rows, ok


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("bench-fleet"))
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--records", type=int, default=12, help="recordings per machine")
    ap.add_argument("--machines", nargs="+", default=list(FLEET), choices=list(FLEET))
    ap.add_argument("--data-only", action="store_true", help="simulate the fleet and stop")
    ap.add_argument("--wait-quiet", type=float, default=0.0, metavar="MINUTES",
                    help="before each run, wait up to this long for a quiet machine (1-minute "
                    "load average below 0.3): scaling needs cores nobody else uses")
    args = ap.parse_args()
    manifest = make(args.out / "fleet", args.machines, args.records)
    if args.data_only:
        print(f"wrote {manifest}")
        return
    runs = []
    for w in args.workers:
        if args.wait_quiet:
            wait_quiet(args.wait_quiet)
        out = args.out / f"run-{w}w-{os.getpid()}"
        runs.append(run(manifest, out, w))
        r = runs[-1]
        print(f"{w} worker(s): {r['records']} records in {r['wall_compute_s']:.1f} s "
              f"computing ({r['wall_total_s']:.1f} s in all): {r['records_per_cpu_minute']:.1f}"
              f" records per CPU-minute; median task CPU {r['task_cpu_s_median']:.2f} s "
              f"({r['records_per_task_cpu_minute']:.1f} records per task-CPU-minute); "
              f"utilisation {r['utilisation']:.2f}, busy {r['busy']:.2f}, load average before "
              f"{r['load_average_before']:.2f}")
    base = runs[0]["df"].drop(columns=list(TIMING_COLUMNS))
    same = all(base.equals(r["df"].drop(columns=list(TIMING_COLUMNS))) for r in runs[1:])
    rows, ok = grade(args.out / f"run-{args.workers[-1]}w-{os.getpid()}", args.machines)
    pd.set_option("display.width", 200)
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    summary = {"targets_met": bool(ok), "identical_across_workers": bool(same),
               "runs": [{k: v for k, v in r.items() if k != "df"} for r in runs],
               "machines": rows, "load_average": os.getloadavg()}
    if len(runs) >= 2 and runs[0]["workers"] == 1:
        scale = runs[1]["records_per_wall_minute"] / runs[0]["records_per_wall_minute"]
        est = runs[0]["dedicated_core_window_s"] / runs[1]["dedicated_core_window_s"]
        summary.update(scaling=scale, scaling_dedicated_cores=est)
        print(f"scaling 1 -> {runs[1]['workers']} workers: {scale:.2f}x measured (target >= "
              f"1.8); {est:.2f}x on dedicated cores (estimated from each worker's task CPU "
              "and idle time: use it when the utilisation shows other load)")
    print(f"results identical across worker counts: {same}; accuracy targets met: {ok}")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    sys.exit(0 if ok and same else 1)


if __name__ == "__main__":
    main()

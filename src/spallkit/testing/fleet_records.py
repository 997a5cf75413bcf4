"""Synthetic fleets with known spall growth, for the tests, the benchmark and trying out
``spallkit fleet`` (``python benchmarks/bench_fleet.py --data-only`` writes one).

Each machine is the paper's bearing at its own operating point, with a spall on its outer
race (fixed, centred in the load zone) or its inner race (turning with the shaft, from a
random angle) whose extent follows a known function of time (or none: healthy). Each recording is
simulated as ``benchmarks/bench_estimate.py`` draws its records, so that the estimator is
not graded on its own simulator's quirks: 1 % cage slip, a random initial cage angle, the
other reading of the contact dashpot (``rate = "relative"``) and a tighter tolerance than
the estimator synthesises with; then white or coloured (pink, 1/f) noise at a given SNR.
The machines' case files hold the operating point and no defect, as a user's would.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

DEG = math.pi / 180.0


@dataclass(frozen=True)
class MachineSpec:
    """One synthetic machine: ``extent_deg(day)`` (None: healthy) on ``race``, and its
    recordings."""

    name: str
    extent_deg: Callable[[float], float] | None
    shaft_speed_hz: float = 20.0
    load_N: float = 400.0
    noise: str = "white"  # or "pink"
    snr_db: float = 20.0
    depth_um: float = 60.0
    race: str = "outer"  # or "inner"


def linear(start_deg: float, rate_deg_per_day: float) -> Callable[[float], float]:
    """``start + rate * day``."""
    return lambda day: start_deg + rate_deg_per_day * day


def accelerating(start_deg: float, rate_deg_per_day: float, from_day: float,
                 later_rate_deg_per_day: float) -> Callable[[float], float]:
    """Linear growth that speeds up at ``from_day`` (a continuous kink)."""
    return lambda day: (start_deg + rate_deg_per_day * day
                        + (later_rate_deg_per_day - rate_deg_per_day) * max(0.0, day - from_day))


def noise(kind: str, n: int, std: float, rng: np.random.Generator) -> np.ndarray:
    """White or pink (power ~ 1/f, by shaping a white spectrum) noise of a given std."""
    white = rng.normal(size=n)
    if kind == "white":
        return std * white
    if kind != "pink":
        raise ValueError(f"noise {kind!r}: 'white' or 'pink'")
    spec = np.fft.rfft(white)
    f = np.arange(spec.size, dtype=float)
    f[0] = 1.0
    coloured = np.fft.irfft(spec / np.sqrt(f), n)
    return std * (coloured - coloured.mean()) / coloured.std()


def machine_case_text(spec: MachineSpec, base_text: str | None = None) -> str:
    """The machine's case file: the paper's bearing at its operating point, no defect."""
    import tomllib

    from ..casefile import case_to_toml, paper_case_text, read_case_file

    data = tomllib.loads(base_text or paper_case_text())
    data.pop("defect", None)
    data["operating"].update(shaft_speed_hz=float(spec.shaft_speed_hz), load_x_N=0.0,
                             load_y_N=-float(spec.load_N), slip_percent=1.0)
    return case_to_toml(read_case_file(data), header=f"synthetic machine {spec.name}")


def simulate_record(case_text: str, extent_deg: float | None, *, kind: str, snr_db: float,
                    depth_um: float, duration_s: float, sample_rate_hz: float,
                    seed: Sequence[int], race: str = "outer") -> np.ndarray:
    """One recording ``(n, 2)`` (ax, ay in m/s^2) of a machine with a spall of
    ``extent_deg`` (None: no spall): on the outer race centred in the load zone, on the
    inner race at a random angle at the record's start (from ``seed``)."""
    import tomllib

    from ..casefile import parse_case
    from ..model.defect import SquareDefect
    from ..model.dynamics import simulate
    from ..model.params import ContactDamping, SimulationSettings

    rng = np.random.default_rng(list(seed))
    base = parse_case(tomllib.loads(case_text))
    op = replace(base.operating, seed=int(rng.integers(1 << 30)))
    truth = replace(base, operating=op, damping=ContactDamping(ratio=1e-5, rate="relative"),
                    simulation=SimulationSettings(
                        duration_s=duration_s, sample_rate_hz=sample_rate_hz, rtol=1e-7,
                        initial_cage_angle_rad=float(rng.uniform(0, 2 * math.pi))))
    # the inner race's angle from a stream of its own: outer-race records stay as they were
    center = 270.0 * DEG if race == "outer" else float(
        np.random.default_rng([*seed, 2]).uniform(0, 2 * math.pi))
    defect = None if extent_deg is None else SquareDefect(
        extent_deg * DEG, depth_um * 1e-6, center, race=race)
    a = simulate(truth.with_defect(defect)).sensor_acceleration.copy()
    for ch in range(2):
        a[:, ch] += noise(kind, len(a), a[:, ch].std() / 10 ** (snr_db / 20), rng)
    return a


def write_fleet(folder: str | Path, machines: Sequence[MachineSpec], *, days: Sequence[float],
                start: datetime = datetime(2025, 1, 6, 8, 0), duration_s: float = 1.0,
                sample_rate_hz: float = 32768.0, seed: int = 0) -> Path:
    """Simulate every machine's recordings into ``folder`` and write ``fleet.csv``.

    Layout: ``cases/<machine>.toml``, ``data/<machine>/<machine>_<timestamp>.npz``
    (``ax``, ``ay``, ``sample_rate_hz``) and the manifest ``fleet.csv``, whose timestamps
    are ``start + day`` plus up to an hour of jitter. Returns the manifest's path.

    Examples
    --------
    >>> import tempfile
    >>> m = MachineSpec("fan-1", None)
    >>> path = write_fleet(tempfile.mkdtemp(), [m], days=[0.0, 7.0], duration_s=0.3)
    >>> print(path.read_text().splitlines()[1])  # doctest: +ELLIPSIS
    data/fan-1/fan-1_2025-01-06T08-...npz,fan-1,2025-01-06T08:...,cases/fan-1.toml
    """
    folder = Path(folder)
    (folder / "cases").mkdir(parents=True, exist_ok=True)
    lines = ["path,machine,timestamp,case"]
    for i, spec in enumerate(machines):
        text = machine_case_text(spec)
        (folder / "cases" / f"{spec.name}.toml").write_text(text, encoding="utf-8")
        (folder / "data" / spec.name).mkdir(parents=True, exist_ok=True)
        for j, day in enumerate(days):
            rng = np.random.default_rng([seed, i, j])
            when = start + timedelta(days=float(day), minutes=float(rng.uniform(0, 60)))
            when = when.replace(microsecond=0)
            extent = None if spec.extent_deg is None else float(spec.extent_deg(day))
            a = simulate_record(text, extent, kind=spec.noise, snr_db=spec.snr_db,
                                depth_um=spec.depth_um, duration_s=duration_s,
                                sample_rate_hz=sample_rate_hz, seed=(seed, i, j, 1),
                                race=spec.race)
            rel = Path("data") / spec.name / f"{spec.name}_{when:%Y-%m-%dT%H-%M-%S}.npz"
            np.savez(folder / rel, ax=a[:, 0], ay=a[:, 1], sample_rate_hz=[sample_rate_hz])
            lines.append(f"{rel.as_posix()},{spec.name},{when.isoformat()},"
                         f"cases/{spec.name}.toml")
    manifest = folder / "fleet.csv"
    manifest.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return manifest

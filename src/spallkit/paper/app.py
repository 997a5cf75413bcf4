"""``spallkit paper``: the paper's case study (Section 4, Figures 2 to 5) as one report.

:func:`run_paper` computes everything the paper's Section 4 shows for the defect-free bearing
and square outer-race defects of 20 and 60 deg (depth and centre from the case file):

* the quasi-static load distribution (Section 3.1, Eq. 15; Fig. 2),
* the bearing stiffness (Eq. 17) and rigid-body modes (Eqs. 18 to 22) against cage angle,
  and the modelled (Eq. 5) and actual depth profiles (Fig. 3),
* the simulated housing vibration and contact forces (Eq. 9; Fig. 4), with the entry-exit
  time ``Delta t`` measured from the contact forces (Section 4.4, ERRATA note 11),
* Welch spectra of the vibration (Section 4.1, ERRATA note 12; Fig. 5),

checks the paper's qualitative claims (ERRATA, last section) against those numbers, and
writes ``report.html``, the figures (PNG and SVG), ``results.nc`` and ``summary.json``.
All computation is here; :mod:`spallkit.paper.figures` only draws and :mod:`spallkit.paper.report`
only formats.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
import xarray as xr

from ..errors import SpallkitError

#: What the paper prints (Sections 4.1, 4.2, 4.4) and what the claims are checked against.
PAPER_EXTENTS_DEG = (20.0, 60.0)
PAPER_F_CAGE_HZ = 7.98
PAPER_F_BPO_HZ = 71.8
PAPER_PERIOD_DEG = 40.0
PAPER_DELTA_T_S = 0.007
PAPER_BALLS_IN_DEFECT = {20.0: (0, 1), 60.0: (1, 2)}
#: Default defect depth and centre when the case file has no square defect (Section 4.1).
PAPER_DEPTH_M = 50e-6
PAPER_CENTER_RAD = math.radians(270.0)

#: Band of the low-frequency-event peaks (the x2, y2 rigid-body modes; Section 4.5).
PEAK_BAND_HZ = (1000.0, 5000.0)
FREE = "defect-free"
MARKER = ".spallkit-paper"
FIGURES = ("fig2", "fig3", "fig4", "fig5")
OUTPUT_FILES = ("report.html", *(f"{f}.{e}" for f in FIGURES for e in ("png", "svg")),
                "results.nc", "summary.json")

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class PaperSettings:
    """Resolution of one run: the case file's record, or a short one for ``--quick``."""

    duration_s: float
    sample_rate_hz: float
    resolution_hz: float
    window: str
    steps_per_spacing: int  # cage angles per ball spacing (the grid spans a revolution)
    quick: bool


def paper_settings(case, *, quick: bool = False) -> PaperSettings:
    """Settings of Section 4.1 from the case file (2.1 s at 32,768 Hz, 128 Hz Hann spectra);
    ``quick`` keeps the sample rate and spectra but simulates 0.3 s on a coarser cage grid
    (every file and figure is still produced)."""
    sim, spec = case.simulation, case.spectrum
    return PaperSettings(
        duration_s=min(0.3, sim.duration_s) if quick else sim.duration_s,
        sample_rate_hz=sim.sample_rate_hz, resolution_hz=spec.resolution_hz,
        window=spec.window, steps_per_spacing=20 if quick else 160, quick=quick)


def defect_label(extent_deg: float) -> str:
    """Label of a defect in the results (``"20 deg"``)."""
    return f"{extent_deg:g} deg"


class _Stages:
    """Map named stages with expected relative costs onto one 0..1 progress fraction."""

    def __init__(self, progress: Progress | None, weights: dict[str, float]) -> None:
        self._cb, total = progress, sum(weights.values())
        self._start, acc = {}, 0.0
        for name, w in weights.items():
            self._start[name] = (acc / total, w / total)
            acc += w

    def __call__(self, name: str, within: float = 0.0, text: str | None = None) -> None:
        if self._cb is not None:
            start, width = self._start[name]
            self._cb(text or name, min(1.0, start + width * min(max(within, 0.0), 1.0)))


# --------------------------------------------------------------------------- output folder

def prepare_out_dir(out_dir: Path, *, force: bool) -> None:
    """Create ``out_dir``, or accept it if empty or written by an earlier ``spallkit paper``;
    refuse a foreign non-empty folder unless ``force``. Then leave the marker file."""
    from .. import __version__
    from ..files import atomic_write

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SpallkitError(f"--out {out_dir} is a file, not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / MARKER).is_file() \
            and not force:
        raise SpallkitError(f"{out_dir} is not empty and was not written by spallkit paper; "
                            "choose another --out or pass --force to write into it")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpallkitError(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    # Written first, so that a later run recognises even an interrupted one as its own.
    with atomic_write(out_dir / MARKER) as tmp:
        tmp.write_text(json.dumps({"written_by": "spallkit paper", "version": __version__,
                                   "files": list(OUTPUT_FILES)}, indent=2) + "\n")


# --------------------------------------------------------------------------- computation

def _defects(case):
    """The paper's two square defects, with the depth, centre and race of the case's."""
    from ..model.defect import SquareDefect, TabulatedDefect

    base = case.defect
    if isinstance(base, TabulatedDefect):
        raise SpallkitError("spallkit paper needs a square defect (or none) in the case file; "
                            "this one is tabulated")
    depth = PAPER_DEPTH_M if base is None else base.depth_m
    center = PAPER_CENTER_RAD if base is None else base.center_rad
    race = "outer" if base is None else base.race
    if race != "outer":
        raise SpallkitError("spallkit paper reproduces the paper's outer-race case study; "
                            "the case file has an inner-race defect")
    return {defect_label(e): SquareDefect(extent_rad=math.radians(e), depth_m=depth,
                                          center_rad=center, race="outer")
            for e in PAPER_EXTENTS_DEG}


def fundamental_period_steps(values: np.ndarray, rtol: float = 1e-6) -> int | None:
    """Smallest cyclic shift (in grid steps) that maps ``values`` onto itself.

    ``values`` samples one full revolution; two samples agree when they differ by less than
    ``rtol`` of the range. ``None`` when the values do not vary (no period to speak of).
    """
    v = np.asarray(values, dtype=float)
    span = float(v.max() - v.min())
    if span <= 1e-9 * max(float(np.abs(v).max()), 1e-300):
        return None
    for shift in range(1, v.size + 1):
        if v.size % shift == 0 and np.max(np.abs(np.roll(v, -shift) - v)) < rtol * span:
            return shift
    return v.size


def _modal(case, defects: dict, settings: PaperSettings) -> xr.Dataset:
    """Eqs. (15) to (22) on a full revolution of the cage for the three bearings (Figs. 2, 3)."""
    from ..model.modes import modal_analysis

    n_b = case.bearing.n_balls
    phi_c = np.linspace(0.0, 2.0 * math.pi, n_b * settings.steps_per_spacing, endpoint=False)
    runs = [modal_analysis(case.with_defect(d), cage_angle_rad=phi_c).to_xarray()
            for d in (None, *defects.values())]
    keep = ["k_xx_N_per_m", "k_yy_N_per_m", "k_xy_N_per_m", "natural_frequency_hz",
            "damping_ratio", "x_fraction", "Q_N", "balls_in_defect"]
    ds = xr.concat([r[keep] for r in runs], dim="bearing")
    ds = ds.rename({"Q_N": "load_N"})
    ds["load_N"].attrs.update(long_name="quasi-static contact load Q_j (Eq. 15)")
    ds["ball_angle_rad"] = runs[0]["ball_angle_rad"]
    ds = ds.assign_coords(bearing=("bearing", [FREE, *defects]), extent_deg=(
        "bearing", [math.nan, *PAPER_EXTENTS_DEG],
        {"units": "deg", "long_name": "defect extent (NaN: defect-free)"}))
    ds["contact_damping_Ns_per_m"] = ((), runs[0].attrs["contact_damping_Ns_per_m"],
                                      {"units": "N s/m", "equation": "Eqs. (9), (20)"})
    f = ds["natural_frequency_hz"]
    for stat in ("min", "max", "mean"):
        ds[f"mode_f_{stat}_hz"] = getattr(f, stat)("cage_angle_rad", keep_attrs=True)
        ds[f"mode_f_{stat}_hz"].attrs.update(units="Hz", long_name=f"{stat} over cage angle")

    # Fig. 2: the load a ball carries as a function of its own angle, traced over the
    # revolution (every (phi_j, Q_j) pair of the grid, sorted by angle).
    ang = np.mod(ds["ball_angle_rad"].values.ravel(), 2.0 * math.pi)
    order = np.argsort(ang, kind="stable")
    ds["load_curve_angle_rad"] = ("curve_point", ang[order], {"units": "rad"})
    ds["load_curve_N"] = (("bearing", "curve_point"),
                          ds["load_N"].values.reshape(ds.sizes["bearing"], -1)[:, order],
                          {"units": "N", "long_name": "Q_j against ball angle (Eq. 15)"})
    # ... and the balls at one instant: the cage angle that puts a ball on the defect centre.
    from ..model.defect import wrap_angle

    centre = next(iter(defects.values())).center_rad
    miss = np.abs(wrap_angle(ds["ball_angle_rad"].values - centre)).min(axis=1)
    i = int(np.argmin(miss))
    ds["instant_ball_angle_rad"] = ("ball", np.mod(ds["ball_angle_rad"].values[i],
                                                   2.0 * math.pi), {"units": "rad"})
    ds["instant_load_N"] = (("bearing", "ball"), ds["load_N"].values[:, i], {"units": "N"})
    ds.attrs["instant_cage_angle_rad"] = float(phi_c[i])
    return ds


def _profiles(case, defects: dict) -> xr.Dataset:
    """Modelled (Eq. 5) and actual depth profiles across the defects (Fig. 3f)."""
    from ..model.defect import actual_square_profile, depth_profile

    d0 = next(iter(defects.values()))
    half = 0.5 * max(d.extent_rad for d in defects.values()) + math.radians(10.0)
    phi = d0.center_rad + np.linspace(-half, half, 2001)
    model = [depth_profile(d, case.bearing, phi) for d in defects.values()]
    actual = [actual_square_profile(d, phi) for d in defects.values()]
    return xr.Dataset({
        "depth_model_m": (("defect", "profile_angle_rad"), np.array(model),
                          {"units": "m", "equation": "Eq. (5), ball-centre path"}),
        "depth_actual_m": (("defect", "profile_angle_rad"), np.array(actual),
                           {"units": "m", "long_name": "raceway surface"}),
    }, coords={"profile_angle_rad": ("profile_angle_rad", phi, {"units": "rad"})})


def _simulate(case, defects: dict, settings: PaperSettings, stage: _Stages) -> tuple:
    """Eq. (9) for each defect; the static solution along the record (Section 3.1)."""
    from ..model.dynamics import simulate

    parts, info = [], {}
    for k, (name, d) in enumerate(defects.items()):
        key = f"simulate {k}"

        def tick(t_s: float, key: str = key, name: str = name) -> None:
            stage(key, t_s / settings.duration_s, f"simulating {name}")

        stage(key, 0.0, f"simulating {name}")
        res = simulate(case.with_defect(d), duration_s=settings.duration_s,
                       sample_rate_hz=settings.sample_rate_hz, progress=tick)
        stage(f"static {k}", 0.0, f"static solution {name}")
        x = res.to_xarray(static=True)
        parts.append(xr.Dataset({
            "ax_m_per_s2": x["ax"], "ay_m_per_s2": x["ay"], "Q_N": x["Q_N"],
            "Q_static_N": x["Q_static_N"].assign_attrs(
                units="N", equation="Eq. (15) at the simulated cage angle"),
            "cage_angle_time_rad": x["cage_angle_rad"],
        }))
        info[name] = {"steps": res.steps, "rejected_steps": res.rejected_steps,
                      "wall_time_s": res.wall_time_s, "sensor": x.attrs["sensor"]}
    ts = xr.concat(parts, dim="defect")
    return ts.assign_coords(defect=("defect", list(defects))), info


def _crossings(phi: np.ndarray, edge: float) -> list[tuple[int, int]]:
    """``(sample, ball)`` of every first sample at or past ``edge`` (balls move to +phi)."""
    turns = np.floor((phi - edge) / (2.0 * math.pi))
    rows, balls = np.nonzero(np.diff(turns, axis=0) > 0)
    order = np.argsort(rows, kind="stable")
    return [(int(r) + 1, int(b)) for r, b in zip(rows[order], balls[order], strict=True)]


def _event(q_in: np.ndarray, q_out: np.ndarray, i_e: int, i_x: int, back: int,
           fwd: int) -> tuple[int, int, int, int]:
    """Destressing onset, contact loss, contact regain and restressing end (sample indices).

    The entering ball's load falls from its maximum at the entry edge to its minimum (zero
    once it loses contact); the exiting ball's rises from its minimum back to a maximum at
    the exit edge. The searches start from the edge crossings and run ``back`` samples
    outside and ``fwd`` samples inside the defect.
    """
    seg = q_in[i_e:i_e + fwd]
    loss = i_e + int(np.argmin(seg))
    onset = i_e - back + int(np.argmax(q_in[i_e - back:loss + 1]))
    seg = q_out[i_x - fwd:i_x + 1]
    regain = i_x - fwd + int(seg.size - 1 - np.argmin(seg[::-1]))
    end = regain + int(np.argmax(q_out[regain:i_x + back + 1]))
    return onset, loss, regain, end


def _events(case, defects: dict, ts: xr.Dataset, settings: PaperSettings) -> xr.Dataset:
    """Every entry-exit event of each record, timed from the contact forces (Section 4.4).

    ``Delta t`` is the time from the destressing onset of the ball entering the defect to
    the end of the restressing of the ball exiting it, the two ends of the low-frequency
    event; the paper's ``mod(extent, 40 deg) / w_c`` (ERRATA note 11) is the same interval
    measured between the defect edges. It is measured on the dynamic forces (``Q_N``) and on
    the static solution along the record (``Q_static_N``).
    """
    b = case.bearing
    fs = settings.sample_rate_hz
    w_c = 2.0 * math.pi * case.operating.shaft_speed_hz * b.cage_ratio
    offsets = b.ball_spacing_rad * np.arange(b.n_balls)
    rows: dict[str, list] = {k: [] for k in (
        "event_defect_index", "event_entering_ball", "event_exiting_ball", "event_entry_time_s",
        "event_exit_time_s", "event_delta_t_s", "event_delta_t_static_s",
        "event_contact_interval_s", "event_destress_ramp_s", "event_restress_ramp_s")}
    t = ts["time_s"].values
    for k, (name, d) in enumerate(defects.items()):
        phi = ts["cage_angle_time_rad"].sel(defect=name).values[:, None] + offsets
        entries = _crossings(phi, d.center_rad - 0.5 * d.extent_rad)
        exits = _crossings(phi, d.center_rad + 0.5 * d.extent_rad)
        # search windows: a quarter ball spacing outside, at most half the extent inside
        back = max(2, int(round(0.25 * b.ball_spacing_rad / w_c * fs)))
        fwd = max(2, int(round(min(0.25 * b.ball_spacing_rad, 0.5 * d.extent_rad) / w_c * fs)))
        q = ts["Q_N"].sel(defect=name).values
        qs = ts["Q_static_N"].sel(defect=name).values
        for i_e, j in entries:
            later = [(i, jj) for i, jj in exits if i > i_e]
            if not later or i_e - back < 0:
                continue
            i_x, jx = later[0]
            if i_x + back >= t.size:
                continue
            on, loss, regain, end = _event(q[:, j], q[:, jx], i_e, i_x, back, fwd)
            on_s, _, _, end_s = _event(qs[:, j], qs[:, jx], i_e, i_x, back, fwd)
            for key, value in (
                    ("event_defect_index", k), ("event_entering_ball", j + 1),
                    ("event_exiting_ball", jx + 1), ("event_entry_time_s", t[on]),
                    ("event_exit_time_s", t[end]), ("event_delta_t_s", t[end] - t[on]),
                    ("event_delta_t_static_s", t[end_s] - t[on_s]),
                    ("event_contact_interval_s", t[regain] - t[loss]),
                    ("event_destress_ramp_s", t[loss] - t[on]),
                    ("event_restress_ramp_s", t[end] - t[regain])):
                rows[key].append(value)
    if not rows["event_entry_time_s"]:
        raise SpallkitError(f"the {settings.duration_s:g} s record holds no complete entry-exit "
                            "event; simulate a longer record")
    units = {"event_defect_index": "1", "event_entering_ball": "1", "event_exiting_ball": "1"}
    return xr.Dataset({k: ("event", np.asarray(v), {"units": units.get(k, "s")})
                       for k, v in rows.items()})


def _segments(case, defects: dict, ts: xr.Dataset, ev: xr.Dataset,
              settings: PaperSettings) -> xr.Dataset:
    """The Fig. 4 time segment of each defect: one entry and one exit event.

    The event is the first one entered by ball ``N_b`` (the paper's ``j = 9``; ERRATA note
    13), else the first complete one. The segment starts 15 % of a ball-spacing period before
    the destressing onset and ends 30 % after the restressing; both defects get the same
    length.
    """
    b = case.bearing
    fs = settings.sample_rate_hz
    w_c = 2.0 * math.pi * case.operating.shaft_speed_hz * b.cage_ratio
    t_b = b.ball_spacing_rad / w_c
    t = ts["time_s"].values
    pre, post = 0.15 * t_b, 0.30 * t_b
    picks = []
    for k in range(len(defects)):
        idx = np.nonzero(ev["event_defect_index"].values == k)[0]
        if idx.size == 0:
            raise SpallkitError(f"the {settings.duration_s:g} s record holds no complete "
                                f"entry-exit event of the {list(defects)[k]} defect")
        ok = [i for i in idx if ev["event_entry_time_s"].values[i] - pre >= t[0]
              and ev["event_exit_time_s"].values[i] + post <= t[-1]] or list(idx)
        paper = [i for i in ok if ev["event_entering_ball"].values[i] == b.n_balls]
        picks.append((paper or ok)[0])
    length = max(float(ev["event_delta_t_s"].values[i]) for i in picks) + pre + post
    n = int(round(length * fs))
    cols: dict[str, list] = {k: [] for k in (
        "seg_time_s", "seg_ax_m_per_s2", "seg_ay_m_per_s2", "seg_Q_entering_N",
        "seg_Q_exiting_N", "seg_Q_static_entering_N", "seg_Q_static_exiting_N")}
    for (name, _), i in zip(defects.items(), picks, strict=True):
        start = int(np.clip(np.searchsorted(t, ev["event_entry_time_s"].values[i] - pre),
                            0, max(t.size - n, 0)))
        sl = slice(start, start + n)
        j_in = int(ev["event_entering_ball"].values[i])
        j_out = int(ev["event_exiting_ball"].values[i])
        one = ts.sel(defect=name).isel(time_s=sl)
        cols["seg_time_s"].append(t[sl])
        cols["seg_ax_m_per_s2"].append(one["ax_m_per_s2"].values)
        cols["seg_ay_m_per_s2"].append(one["ay_m_per_s2"].values)
        cols["seg_Q_entering_N"].append(one["Q_N"].sel(ball=j_in).values)
        cols["seg_Q_exiting_N"].append(one["Q_N"].sel(ball=j_out).values)
        cols["seg_Q_static_entering_N"].append(one["Q_static_N"].sel(ball=j_in).values)
        cols["seg_Q_static_exiting_N"].append(one["Q_static_N"].sel(ball=j_out).values)
    units = {"seg_time_s": "s", "seg_ax_m_per_s2": "m/s^2", "seg_ay_m_per_s2": "m/s^2"}
    out = xr.Dataset({k: (("defect", "segment_sample"), np.array(v),
                          {"units": units.get(k, "N")}) for k, v in cols.items()})
    for key, src in (("fig4_event", None), ("fig4_entering_ball", "event_entering_ball"),
                     ("fig4_exiting_ball", "event_exiting_ball"),
                     ("fig4_entry_time_s", "event_entry_time_s"),
                     ("fig4_exit_time_s", "event_exit_time_s"),
                     ("fig4_delta_t_s", "event_delta_t_s")):
        vals = np.array(picks) if src is None else ev[src].values[picks]
        out[key] = ("defect", vals, {"units": "s" if key.endswith("_s") else "1"})
    return out


def _spectra(ts: xr.Dataset, settings: PaperSettings) -> xr.Dataset:
    """Welch spectra of the housing acceleration (Section 4.1, ERRATA note 12; Fig. 5)."""
    from ..dsp import welch_spectrum

    out = {}
    for ch in ("ax", "ay"):
        rows = []
        for name in ts["defect"].values:
            s = welch_spectrum(ts[f"{ch}_m_per_s2"].sel(defect=name).values,
                               sample_rate_hz=settings.sample_rate_hz,
                               resolution_hz=settings.resolution_hz, window=settings.window)
            rows.append(s.psd)
        out[f"psd_{ch}"] = (("defect", "frequency_hz"), np.array(rows),
                            {"units": "(m/s^2)^2/Hz",
                             "long_name": f"Welch PSD of {ch}, {settings.window} window, "
                                          f"{settings.resolution_hz:g} Hz resolution"})
    return xr.Dataset(out, coords={"frequency_hz": ("frequency_hz", s.frequency_hz,
                                                    {"units": "Hz"})})


def compute(case, settings: PaperSettings, progress: Progress | None = None) -> xr.Dataset:
    """Every number behind Figures 2 to 5, as one labelled dataset (see :func:`run_paper`)."""
    stage = _Stages(progress, {"modes": 1, "simulate 0": 3, "static 0": 3, "simulate 1": 3,
                               "static 1": 3, "analysis": 1})
    defects = _defects(case)
    stage("modes", 0.0, "load distribution and modes")
    modal = _modal(case, defects, settings)
    profiles = _profiles(case, defects)
    ts, info = _simulate(case, defects, settings, stage)
    stage("analysis", 0.0, "events and spectra")
    ev = _events(case, defects, ts, settings)
    seg = _segments(case, defects, ts, ev, settings)
    spec = _spectra(ts, settings)
    ds = xr.merge([modal, profiles, ts, ev, seg, spec], combine_attrs="override")
    ds.attrs = {}  # the parts' attributes (e.g. Newton iterations) describe the parts only
    ext = [d.extent_rad for d in defects.values()]
    ctr = [d.center_rad for d in defects.values()]
    ds = ds.assign_coords(
        defect_extent_deg=("defect", list(PAPER_EXTENTS_DEG), {"units": "deg"}),
        defect_start_rad=("defect", [c - 0.5 * e for c, e in zip(ctr, ext, strict=True)],
                          {"units": "rad", "long_name": "entry edge"}),
        defect_end_rad=("defect", [c + 0.5 * e for c, e in zip(ctr, ext, strict=True)],
                        {"units": "rad", "long_name": "exit edge"}))
    for name in ("cage_angle_rad", "profile_angle_rad"):
        ds[name].attrs["units"] = "rad"
    ds["time_s"].attrs["units"] = "s"
    ds["ball"].attrs.update(units="1", long_name="ball index j of Eq. (3)")
    ds.attrs.update(
        sample_rate_hz=settings.sample_rate_hz, duration_s=settings.duration_s,
        resolution_hz=settings.resolution_hz, window=settings.window,
        depth_m=next(iter(defects.values())).depth_m,
        center_rad=next(iter(defects.values())).center_rad,
        quick=int(settings.quick), simulation_json=json.dumps(info),
        instant_cage_angle_rad=modal.attrs["instant_cage_angle_rad"])
    stage("analysis", 1.0, "computed")
    return ds


# --------------------------------------------------------------------------- numbers, claims

def _stats(v: np.ndarray) -> dict[str, float]:
    return {"min": float(np.min(v)), "max": float(np.max(v)), "mean": float(np.mean(v))}


def summarise(case, ds: xr.Dataset) -> dict[str, Any]:
    """Headline numbers of :func:`compute` (the ``summary.json`` body, without provenance)."""
    from ..model.bearing import characteristic_frequencies

    freqs = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz)
    n_cage = ds.sizes["cage_angle_rad"]
    step_deg = 360.0 / n_cage
    bearings = {}
    for name in ds["bearing"].values:
        one = ds.sel(bearing=name)
        periods = {}
        for key in ("k_xx_N_per_m", "k_yy_N_per_m", "k_xy_N_per_m"):
            p = fundamental_period_steps(one[key].values)
            periods[key.split("_N")[0]] = None if p is None else p * step_deg
        for m in ds["mode"].values:
            p = fundamental_period_steps(one["natural_frequency_hz"].sel(mode=m).values)
            periods[f"f_{m}"] = None if p is None else p * step_deg
        nd = one["balls_in_defect"].values
        bearings[str(name)] = {
            "balls_in_defect": {"min": int(nd.min()), "max": int(nd.max())},
            **{k: _stats(one[k].values) for k in ("k_xx_N_per_m", "k_yy_N_per_m")},
            "k_xy_N_per_m": {**_stats(one["k_xy_N_per_m"].values),
                             "mean_abs": float(np.mean(np.abs(one["k_xy_N_per_m"].values))),
                             "max_abs": float(np.max(np.abs(one["k_xy_N_per_m"].values)))},
            "modes": {str(m): {
                "f_min_hz": float(one["mode_f_min_hz"].sel(mode=m)),
                "f_max_hz": float(one["mode_f_max_hz"].sel(mode=m)),
                "f_mean_hz": float(one["mode_f_mean_hz"].sel(mode=m)),
                "zeta_mean": float(one["damping_ratio"].sel(mode=m).mean()),
                "x_fraction_min": float(one["x_fraction"].sel(mode=m).min()),
                "x_fraction_max": float(one["x_fraction"].sel(mode=m).max())}
                for m in ds["mode"].values},
            "period_deg": periods,
            "max_load_N": float(one["load_N"].max()),
        }
    fs = float(ds.attrs["sample_rate_hz"])
    w_c = 2.0 * math.pi * freqs.cage_hz
    spec_f = ds["frequency_hz"].values
    band = (spec_f >= PEAK_BAND_HZ[0]) & (spec_f <= PEAK_BAND_HZ[1])
    defects = {}
    for k, name in enumerate(ds["defect"].values):
        ext = float(ds["defect_extent_deg"].values[k])
        sel = ds["event_defect_index"].values == k
        spectrum = {}
        for ch in ("ax", "ay"):
            p = ds[f"psd_{ch}"].sel(defect=name).values
            spectrum[f"peak_{ch}_hz"] = float(spec_f[band][np.argmax(p[band])])
            spectrum[f"centroid_{ch}_hz"] = float(np.sum(spec_f[band] * p[band])
                                                  / np.sum(p[band]))
        a = {ch: ds[f"{ch}_m_per_s2"].sel(defect=name).values for ch in ("ax", "ay")}
        defects[str(name)] = {
            "extent_deg": ext,
            "delta_t_s": {
                "dynamic": {**_stats(ds["event_delta_t_s"].values[sel]),
                            "median": float(np.median(ds["event_delta_t_s"].values[sel]))},
                "static": {**_stats(ds["event_delta_t_static_s"].values[sel]),
                           "median": float(np.median(ds["event_delta_t_static_s"].values[sel]))},
                "formula_s": math.radians(math.fmod(ext, PAPER_PERIOD_DEG)) / w_c,
                "paper_s": PAPER_DELTA_T_S,
                "events": int(sel.sum()),
                "sample_interval_s": 1.0 / fs,
                "contact_interval_s": float(np.median(ds["event_contact_interval_s"].values[sel])),
                "destress_ramp_s": float(np.median(ds["event_destress_ramp_s"].values[sel])),
                "restress_ramp_s": float(np.median(ds["event_restress_ramp_s"].values[sel])),
            },
            "spectrum": spectrum,
            "rms_ax_m_per_s2": float(np.sqrt(np.mean((a["ax"] - a["ax"].mean()) ** 2))),
            "rms_ay_m_per_s2": float(np.sqrt(np.mean((a["ay"] - a["ay"].mean()) ** 2))),
            "fig4": {key: (float(ds[f"fig4_{key}"].values[k]) if key.endswith("_s")
                           else int(ds[f"fig4_{key}"].values[k]))
                     for key in ("entering_ball", "exiting_ball", "entry_time_s",
                                 "exit_time_s", "delta_t_s")},
        }
        defects[str(name)]["fig4"].update(
            segment_start_s=float(ds["seg_time_s"].values[k, 0]),
            segment_end_s=float(ds["seg_time_s"].values[k, -1]))
    summary = {"f_cage_hz": freqs.cage_hz, "f_bpo_hz": freqs.bpfo_hz,
               "ball_spacing_deg": 360.0 / case.bearing.n_balls,
               "bearings": bearings, "defects": defects}
    summary["claims"] = evaluate_claims(summary)
    return summary


def evaluate_claims(s: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's qualitative claims (ERRATA, last section; and Section 4.4 on Fig. 4),
    each decided from the computed numbers ``s`` (:func:`summarise`).

    Tolerances: printed values are matched to their printed precision (``7.98`` to 0.005,
    ``0.007 s`` to 0.0005 s); "much smaller" is an order of magnitude.
    """
    b, d = s["bearings"], s["defects"]
    small, large = defect_label(PAPER_EXTENTS_DEG[0]), defect_label(PAPER_EXTENTS_DEG[1])
    claims = []

    def claim(key: str, text: str, source: str, ok: bool, evidence: str) -> None:
        claims.append({"id": key, "claim": text, "source": source, "reproduced": bool(ok),
                       "evidence": evidence})

    claim("frequencies", f"f_c = {PAPER_F_CAGE_HZ} Hz and f_bpo = N_b f_c = {PAPER_F_BPO_HZ} Hz "
          "at f_s = 20 Hz", "Sections 2.2, 4.1 (Eqs. 2, 4)",
          abs(s["f_cage_hz"] - PAPER_F_CAGE_HZ) <= 0.005
          and abs(s["f_bpo_hz"] - PAPER_F_BPO_HZ) <= 0.05,
          f"f_c = {s['f_cage_hz']:.4f} Hz, f_bpo = {s['f_bpo_hz']:.3f} Hz")

    counts = {e: (b[defect_label(e)]["balls_in_defect"]["min"],
                  b[defect_label(e)]["balls_in_defect"]["max"]) for e in PAPER_EXTENTS_DEG}
    claim("balls_in_defect", "Between none and one ball in the 20 deg defect, one or two in "
          "the 60 deg defect", "Section 4.2, Fig. 2",
          all(counts[e] == PAPER_BALLS_IN_DEFECT[e] for e in PAPER_EXTENTS_DEG),
          "; ".join(f"{defect_label(e)}: {lo} to {hi}" for e, (lo, hi) in counts.items()))

    periods = {name: b[name]["period_deg"] for name in (small, large)}
    flat = [p for per in periods.values() for p in per.values()]
    claim("period", f"Stiffness and natural frequencies vary with the cage angle, with period "
          f"{PAPER_PERIOD_DEG:g} deg", "Section 4.3, Fig. 3(a-e)",
          all(p is not None and abs(p - PAPER_PERIOD_DEG) < 1e-9 for p in flat),
          "fundamental periods of k_xx, k_yy, k_xy, f_x1, f_x2, f_y1, f_y2: "
          + "; ".join(f"{n}: " + ", ".join("const" if p is None else f"{p:g}"
                                            for p in per.values())
                      for n, per in periods.items()) + " deg")

    ratio = max(b[n]["k_xy_N_per_m"]["mean_abs"]
                / min(b[n]["k_xx_N_per_m"]["mean"], b[n]["k_yy_N_per_m"]["mean"])
                for n in (small, large))
    x_min = min(b[n]["modes"][m]["x_fraction_min"] for n in (small, large) for m in ("x1", "x2"))
    y_max = max(b[n]["modes"][m]["x_fraction_max"] for n in (small, large) for m in ("y1", "y2"))
    claim("coupling", "k_xy is much smaller than k_xx and k_yy; two modes are dominated by x "
          "motion and two by y", "Section 4.3, Fig. 3(e)",
          ratio < 0.1 and x_min > 0.5 and y_max < 0.5,
          f"mean |k_xy| / mean k <= {ratio:.3f}; x share of the x modes >= {x_min:.3f}, "
          f"of the y modes <= {y_max:.3f}")

    kxx = [b[n]["k_xx_N_per_m"]["mean"] for n in (small, large)]
    kyy = [b[n]["k_yy_N_per_m"]["mean"] for n in (small, large)]
    claim("stiffness_shift", "From 20 to 60 deg the mean k_yy goes down and the mean k_xx "
          "goes up", "Section 4.3, Fig. 3(a, c); ERRATA note 9",
          kyy[1] < kyy[0] and kxx[1] > kxx[0],
          f"mean k_xx {kxx[0] / 1e6:.2f} -> {kxx[1] / 1e6:.2f} MN/m, mean k_yy "
          f"{kyy[0] / 1e6:.2f} -> {kyy[1] / 1e6:.2f} MN/m")

    fm = {m: [b[n]["modes"][m]["f_mean_hz"] for n in (small, large)]
          for m in ("x1", "x2", "y1", "y2")}
    claim("mode_shift", "From 20 to 60 deg the mean y-mode frequencies go down and the mean "
          "x-mode frequencies go up", "Section 4.3, Fig. 3(b, d); ERRATA note 9",
          all(fm[m][1] > fm[m][0] for m in ("x1", "x2"))
          and all(fm[m][1] < fm[m][0] for m in ("y1", "y2")),
          "; ".join(f"{m}: {v[0]:.1f} -> {v[1]:.1f} Hz" for m, v in fm.items()))

    px = [d[n]["spectrum"]["peak_ax_hz"] for n in (small, large)]
    py = [d[n]["spectrum"]["peak_ay_hz"] for n in (small, large)]
    lo, hi = PEAK_BAND_HZ
    claim("spectrum_shift", "The spectra's low-frequency-event peaks shift the same way: up "
          "in x, down in y", "Section 4.5, Fig. 5",
          px[1] > px[0] and py[1] < py[0],
          f"largest PSD line in {lo / 1e3:g}-{hi / 1e3:g} kHz: x {px[0]:.0f} -> {px[1]:.0f} Hz, "
          f"y {py[0]:.0f} -> {py[1]:.0f} Hz")

    dt = [d[n]["delta_t_s"]["dynamic"]["median"] for n in (small, large)]
    ramp = min(min(d[n]["delta_t_s"]["destress_ramp_s"], d[n]["delta_t_s"]["restress_ramp_s"])
               for n in (small, large))
    claim("delta_t", f"The same Delta t = {PAPER_DELTA_T_S} s for both defects: timing alone "
          "cannot tell them apart", "Section 4.4, Fig. 4(e, f); ERRATA note 11",
          all(abs(v - PAPER_DELTA_T_S) <= 0.0005 for v in dt) and abs(dt[1] - dt[0]) < ramp,
          f"measured {dt[0] * 1e3:.2f} ms and {dt[1] * 1e3:.2f} ms (difference "
          f"{abs(dt[1] - dt[0]) * 1e6:.0f} us, shorter than the {ramp * 1e3:.2f} ms "
          "destressing ramp)" if abs(dt[1] - dt[0]) < ramp else
          f"measured {dt[0] * 1e3:.2f} ms and {dt[1] * 1e3:.2f} ms")

    r = [d[n]["rms_ax_m_per_s2"] / d[n]["rms_ay_m_per_s2"] for n in (small, large)]
    claim("amplitudes", "Horizontal vibration is weaker than vertical for 20 deg; for 60 deg "
          "the two are more similar", "Section 4.4, Fig. 4(a-d)",
          r[0] < 1.0 and abs(math.log(r[1])) < abs(math.log(r[0])),
          f"RMS a_x / a_y: {r[0]:.2f} (20 deg), {r[1]:.2f} (60 deg)")
    return claims


def case_rows(case) -> list[tuple[str, str, str, str]]:
    """Table 1 and Section 4.1 parameters as ``(group, name, value, unit)`` for display."""
    b, a, op, dmp = case.bearing, case.assembly, case.operating, case.damping
    rows = [
        ("bearing", "number of balls N_b", f"{b.n_balls}", ""),
        ("bearing", "ball radius R_b", f"{b.ball_radius_m * 1e3:g}", "mm"),
        ("bearing", "pitch radius R_p", f"{b.pitch_radius_m * 1e3:g}", "mm"),
        ("bearing", "radial clearance c", f"{b.clearance_m * 1e6:g}", "um"),
        ("bearing", "contact angle alpha_0", f"{math.degrees(b.contact_angle_rad):g}", "deg"),
        ("Hertzian contacts", "load-deflection factor K",
         f"{b.load_deflection_factor / 1e9:g}", "GN/m^1.5"),
        ("mass", "inner ring and shaft m_i", f"{a.inner_mass_kg:g}", "kg"),
        ("mass", "outer ring and support m_o", f"{a.outer_mass_kg:g}", "kg"),
        ("stiffness", "support k_ox", f"{a.support_stiffness_x_N_per_m / 1e3:g}", "kN/m"),
        ("stiffness", "support k_oy", f"{a.support_stiffness_y_N_per_m / 1e3:g}", "kN/m"),
        ("damping", "support c_ox", f"{a.support_damping_x_Ns_per_m:g}", "N s/m"),
        ("damping", "support c_oy", f"{a.support_damping_y_Ns_per_m:g}", "N s/m"),
        ("damping", "contact damping c (Eq. 9)",
         f"ratio {dmp.ratio:g} of mean k_yy" if dmp.ratio is not None
         else f"{dmp.constant_Ns_per_m:g}", "" if dmp.ratio is not None else "N s/m"),
        ("operating", "shaft speed f_s", f"{op.shaft_speed_hz:g}", "Hz"),
        ("operating", "load F_x, F_y", f"{op.load_x_N:g}, {op.load_y_N:g}", "N"),
        ("operating", "cage slip", f"{op.slip_percent:g}", "%"),
    ]
    return rows


# --------------------------------------------------------------------------- run and write

def run_paper(
    out_dir: Path,
    *,
    case_file: Path | None = None,
    quick: bool = False,
    force: bool = False,
    progress: Progress | None = None,
    estimator: Callable[[Any, xr.Dataset], dict] | None = None,
) -> dict[str, Any]:
    """Reproduce the paper's case study (Section 4, Figures 2 to 5) into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Created if missing. A non-empty folder not written by an earlier run (no
        ``.spallkit-paper`` marker) is refused unless ``force``; other files in it are
        never deleted.
    case_file : Path, optional
        Case file (TOML); default the packaged ``paper.toml``. Its bearing, assembly,
        operating point, damping, record and spectrum settings are used, with square
        outer-race defects of 20 and 60 deg of its defect's depth and centre (50 um at 270
        deg without one).
    quick : bool
        A short run for tests (0.3 s, coarse cage grid) that writes every file.
    progress : callable, optional
        ``progress(stage_label, fraction_done)``.
    estimator : callable, optional
        ``estimator(case_without_defect, signals) -> dict`` with keys such as
        ``extent_deg`` and ``confidence``; ``signals`` holds ``ax_m_per_s2``,
        ``ay_m_per_s2`` over ``time_s`` (attribute ``sample_rate_hz``). Called once per
        defect; the results fill the report's "Estimator" section.

    Returns
    -------
    dict
        The content of ``summary.json``: headline numbers, claims, provenance, timings and
        the files written.
    """
    from .. import __version__
    from ..casefile import case_hash, load_case, paper_case, paper_case_text
    from ..files import atomic_write, write_netcdf

    start = time.perf_counter()
    out_dir = Path(out_dir)
    if case_file is None:
        raw, case, source = paper_case_text().encode("utf-8"), paper_case(), \
            "paper.toml (packaged)"
    else:
        case = load_case(case_file)
        raw, source = Path(case_file).read_bytes(), str(case_file)
    settings = paper_settings(case, quick=quick)
    _defects(case)  # fail on an unsupported defect before touching the folder
    prepare_out_dir(out_dir, force=force)

    weights = {"compute": 5.0, "estimator": 0.5 if estimator else 0.0, "figures": 5.0,
               "write": 1.0}
    stage = _Stages(progress, weights)
    ds = compute(case, settings, lambda text, f: stage("compute", f, text))
    t_compute = time.perf_counter() - start
    summary = summarise(case, ds)

    estimates = None
    if estimator is not None:
        estimates = []
        for k, name in enumerate(ds["defect"].values):
            stage("estimator", k / ds.sizes["defect"], f"estimating {name}")
            sig = ds[["ax_m_per_s2", "ay_m_per_s2"]].sel(defect=name).drop_vars(
                ["defect", "defect_extent_deg", "defect_start_rad", "defect_end_rad"])
            sig.attrs = {"sample_rate_hz": settings.sample_rate_hz}
            est = dict(estimator(case.with_defect(None), sig))
            est["true_extent_deg"] = float(ds["defect_extent_deg"].sel(defect=name))
            estimates.append(est)

    from . import figures
    from .report import render_report

    draw = {"fig2": figures.plot_load_distribution, "fig3": figures.plot_stiffness_and_modes,
            "fig4": figures.plot_time_response, "fig5": figures.plot_spectra}
    pngs: dict[str, bytes] = {}
    t0 = time.perf_counter()
    for k, (name, fn) in enumerate(draw.items()):
        stage("figures", k / len(draw), f"drawing {name}")
        fig = fn(ds)
        for fmt in ("png", "svg"):
            with atomic_write(out_dir / f"{name}.{fmt}") as tmp:
                fig.savefig(tmp, format=fmt, dpi=110 if fmt == "png" else None)
        pngs[name] = (out_dir / f"{name}.png").read_bytes()
    t_figures = time.perf_counter() - t0

    stage("write", 0.2, "writing report")
    created = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    summary["provenance"] = {
        "spallkit_version": __version__, "case_file": source, "case_sha256": case_hash(raw),
        "created_utc": created, "quick": quick,
        "settings": {"duration_s": settings.duration_s,
                     "sample_rate_hz": settings.sample_rate_hz,
                     "resolution_hz": settings.resolution_hz, "window": settings.window,
                     "cage_angles_per_revolution": int(ds.sizes["cage_angle_rad"]),
                     "extents_deg": list(PAPER_EXTENTS_DEG),
                     "depth_um": float(ds.attrs["depth_m"]) * 1e6,
                     "center_deg": math.degrees(float(ds.attrs["center_rad"]))},
        "simulation": json.loads(ds.attrs["simulation_json"]),
    }
    summary["estimates"] = estimates
    summary["files"] = list(OUTPUT_FILES)
    summary["timing_s"] = {"compute": t_compute, "figures": t_figures,
                           "run": time.perf_counter() - start}
    html = render_report(summary, pngs, case_rows(case), estimates=estimates)
    with atomic_write(out_dir / "report.html") as tmp:
        tmp.write_text(html, encoding="utf-8")

    stage("write", 0.5, "writing results.nc")
    ds.attrs.update(spallkit_version=__version__, case_sha256=case_hash(raw),
                    case_file=source, case_toml=raw.decode("utf-8"), created_utc=created,
                    title="spallkit paper: case study of the seed paper, Section 4")
    write_netcdf(out_dir / "results.nc", ds)
    summary["timing_s"]["total"] = time.perf_counter() - start
    with atomic_write(out_dir / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    stage("write", 1.0, "done")
    return summary


# --------------------------------------------------------------------------- command

def paper_estimator(case, signals: xr.Dataset) -> dict:
    """Apply :func:`spallkit.estimator.estimate.estimate_defect` to a simulated record:
    the size estimate from the signal alone, with the case minus its defect."""
    from ..errors import SpallkitError
    from ..estimator.estimate import estimate_defect
    from ..estimator.recording import Signal

    sig = Signal(float(signals.attrs["sample_rate_hz"]), ax=signals["ax_m_per_s2"].values,
                 ay=signals["ay_m_per_s2"].values)
    try:
        res = estimate_defect(sig, case)
    except SpallkitError as exc:
        return {"extent_deg": float("nan"), "confidence": float("nan"), "message": str(exc)}
    out = {"extent_deg": float("nan") if res.extent_deg is None else res.extent_deg,
           "confidence": float("nan") if res.confidence is None else res.confidence,
           "branch_k": -1 if res.order is None else res.order,
           "delta_t_ms": float("nan") if res.delta_t_s is None else 1e3 * res.delta_t_s}
    ruled_out = [f"{c.extent_deg:.1f}" for c in res.candidates
                 if c.extent_deg != res.extent_deg and c.feasible][:4]
    out["ruled_out_deg"] = ", ".join(ruled_out)
    out["message"] = res.message
    return out


def paper_command(
    out: Annotated[Path, typer.Option(
        "--out", help="Folder for report.html, figures, results.nc and summary.json.")]
    = Path("spallkit-paper"),
    case_file: Annotated[Path | None, typer.Option(
        "--case", help="Case file (TOML); default: the packaged paper.toml.",
        show_default=False)] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Short run (0.3 s signals) that still writes every file.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Write into a non-empty folder that spallkit paper did not write.")]
    = False,
) -> None:
    """Reproduce the paper's case study (Figures 2 to 5) as a self-contained HTML report."""
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    err, stdout = Console(stderr=True), Console()
    bar = Progress(TextColumn("{task.description:<32}"), BarColumn(),
                   TextColumn("{task.percentage:>5.1f}%"), TimeElapsedColumn(),
                   console=err, transient=True, disable=not err.is_terminal)
    with bar:
        task = bar.add_task("spallkit paper", total=1.0)
        summary = run_paper(out, case_file=case_file, quick=quick, force=force,
                            estimator=paper_estimator,
                            progress=lambda text, f: bar.update(task, completed=f,
                                                                description=text))
    table = Table(title=escape(f"spallkit paper -> {out}"), title_justify="left")
    table.add_column("quantity")
    for name in summary["defects"]:
        table.add_column(name, justify="right")
    d = summary["defects"].values()
    table.add_row(escape("Delta t [ms] (paper 7)"),
                  *(f"{x['delta_t_s']['dynamic']['median'] * 1e3:.2f}" for x in d))
    table.add_row("balls in defect", *(
        "{min} to {max}".format(**summary["bearings"][n]["balls_in_defect"])
        for n in summary["defects"]))
    table.add_row(escape("PSD peak x [Hz]"), *(f"{x['spectrum']['peak_ax_hz']:.0f}" for x in d))
    table.add_row(escape("PSD peak y [Hz]"), *(f"{x['spectrum']['peak_ay_hz']:.0f}" for x in d))
    for m in ("x2", "y2"):
        table.add_row(escape(f"mean f_{m} [Hz]"), *(
            f"{summary['bearings'][n]['modes'][m]['f_mean_hz']:.0f}"
            for n in summary["defects"]))
    stdout.print(table)
    claims = summary["claims"]
    ok = sum(c["reproduced"] for c in claims)
    stdout.print(f"f_c = {summary['f_cage_hz']:.3f} Hz, f_bpo = {summary['f_bpo_hz']:.2f} Hz; "
                 f"claims reproduced: {ok} of {len(claims)}"
                 + "".join(f"\n  not reproduced: {c['claim']}" for c in claims
                           if not c["reproduced"])
                 + f"\nwrote {out / 'report.html'} in {summary['timing_s']['total']:.1f} s",
                 highlight=False, markup=False)


__all__ = ["PaperSettings", "compute", "evaluate_claims", "paper_command", "paper_estimator",
           "paper_settings", "prepare_out_dir", "run_paper", "summarise"]

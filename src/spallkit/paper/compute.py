"""Every number behind the paper's Figures 2 to 5, as one labelled dataset.

:func:`compute` runs the case study of Section 4 for the defect-free bearing and square
outer-race defects of 20 and 60 deg (depth and centre from the case file):

* the quasi-static load distribution (Section 3.1, Eq. 15; Fig. 2),
* the bearing stiffness (Eq. 17) and rigid-body modes (Eqs. 18 to 22) against cage angle,
  and the modelled (Eq. 5) and actual depth profiles (Fig. 3),
* the simulated housing vibration and contact forces (Eq. 9; Fig. 4), with the entry-exit
  time ``Delta t`` measured from the contact forces (Section 4.4, ERRATA note 11),
* Welch spectra of the vibration (Section 4.1, ERRATA note 12; Fig. 5).

Progress is reported through a plain callback ``progress(fraction_done, stage_label)``;
how it is shown is the caller's business.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..errors import SpallkitError
from ..model.bearing import cage_speed

#: The defects of the study: square outer-race defects of these extents (Section 4.1).
PAPER_EXTENTS_DEG = (20.0, 60.0)
#: Default defect depth and centre when the case file has no square defect (Section 4.1).
PAPER_DEPTH_M = 50e-6
PAPER_CENTER_RAD = math.radians(270.0)
#: Label of the defect-free bearing in the ``bearing`` coordinate.
FREE = "defect-free"

#: ``progress(fraction_done, stage_label)``, fraction in [0, 1], non-decreasing.
Progress = Callable[[float, str], None]


def split_progress(progress: Progress | None, weights: dict[str, float]) -> dict[str, Progress]:
    """One callback per stage, each mapping its own 0..1 onto its share of ``progress``.

    Shares are proportional to ``weights`` (expected relative costs) and follow their order.
    The callbacks are no-ops when ``progress`` is None. A stage at 1 reports exactly its
    upper end, so that the last stage ends on exactly 1.0 and fractions never go back
    between stages.

    Examples
    --------
    >>> seen = []
    >>> stage = split_progress(lambda f, text: seen.append((f, text)), {"a": 1, "b": 3})
    >>> stage["a"](1.0, "first"); stage["b"](0.5, "second"); stage["b"](1.0, "done")
    >>> seen
    [(0.25, 'first'), (0.625, 'second'), (1.0, 'done')]
    """
    total = float(sum(weights.values()))
    out: dict[str, Progress] = {}
    acc = 0.0
    for name, w in weights.items():
        lo, acc = acc / total, acc + w
        hi = acc / total

        def report(fraction: float, text: str, lo: float = lo, hi: float = hi) -> None:
            if progress is not None:
                f = min(max(fraction, 0.0), 1.0)
                progress(hi if f >= 1.0 else min(hi, lo + (hi - lo) * f), text)

        out[name] = report
    return out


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
    (every file and figure is still produced).

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> s = paper_settings(paper_case(), quick=True)
    >>> s.duration_s, s.sample_rate_hz, s.resolution_hz, s.steps_per_spacing
    (0.3, 32768.0, 128.0, 20)
    """
    sim, spec = case.simulation, case.spectrum
    return PaperSettings(
        duration_s=min(0.3, sim.duration_s) if quick else sim.duration_s,
        sample_rate_hz=sim.sample_rate_hz, resolution_hz=spec.resolution_hz,
        window=spec.window, steps_per_spacing=20 if quick else 160, quick=quick)


def defect_label(extent_deg: float) -> str:
    """Label of a defect in the results (``"20 deg"``)."""
    return f"{extent_deg:g} deg"


def study_defects(case) -> dict:
    """The paper's two square defects, with the depth, centre and race of the case's.

    Returns ``{label: SquareDefect}`` in the order of :data:`PAPER_EXTENTS_DEG`; raises
    :class:`~spallkit.errors.SpallkitError` for a tabulated or inner-race defect.
    """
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


def _simulate(case, defects: dict, settings: PaperSettings,
              progress: Progress | None) -> tuple:
    """Eq. (9) for each defect; the static solution along the record (Section 3.1)."""
    from ..model.dynamics import simulate

    # the static solution along the record costs about as much as the simulation
    stage = split_progress(progress, {f"{part} {k}": 1.0 for k in range(len(defects))
                                      for part in ("simulate", "static")})
    parts, info = [], {}
    for k, (name, d) in enumerate(defects.items()):
        sim = stage[f"simulate {k}"]

        def tick(t_s: float, sim: Progress = sim, name: str = name) -> None:
            sim(t_s / settings.duration_s, f"simulating {name}")

        sim(0.0, f"simulating {name}")
        res = simulate(case.with_defect(d), duration_s=settings.duration_s,
                       sample_rate_hz=settings.sample_rate_hz, progress=tick)
        stage[f"static {k}"](0.0, f"static solution {name}")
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
    w_c = cage_speed(b, 2.0 * math.pi * case.operating.shaft_speed_hz)  # Eq. (2)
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
    w_c = cage_speed(b, 2.0 * math.pi * case.operating.shaft_speed_hz)  # Eq. (2)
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
    from ..signal import welch_spectrum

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
    """Every number behind Figures 2 to 5, as one labelled dataset.

    Parameters
    ----------
    case : Case
        Bearing, assembly, damping and operating point; its defect (square, outer race, or
        none) sets the depth and centre of the study's defects (:func:`study_defects`).
    settings : PaperSettings
        Record length, sample rate, spectra and cage grid (:func:`paper_settings`).
    progress : callable, optional
        ``progress(fraction_done, stage_label)``; the fraction rises from 0 to exactly 1.

    Returns
    -------
    xarray.Dataset
        SI units (every numeric variable has a ``units`` attribute). Dimensions:
        ``bearing`` (3: defect-free, 20 deg, 60 deg), ``cage_angle_rad`` (``N_b *
        steps_per_spacing`` angles over a revolution), ``ball`` (``N_b``), ``mode``
        (``x1, x2, y1, y2``), ``defect`` (2), ``time_s`` (the record), ``event`` (all
        entry-exit events of both records), ``segment_sample`` (Fig. 4 segment),
        ``frequency_hz`` (Welch lines) and ``profile_angle_rad``, ``curve_point``. Main
        variables: ``load_N`` (bearing, cage angle, ball; N, Eq. 15), ``k_xx_N_per_m`` ...
        (bearing, cage angle; N/m, Eq. 17), ``natural_frequency_hz`` (bearing, cage angle,
        mode; Hz, Eq. 22), ``ax_m_per_s2``, ``ay_m_per_s2`` (defect, time; m/s^2),
        ``Q_N``, ``Q_static_N`` (defect, time, ball; N), ``event_delta_t_s`` (event; s),
        ``psd_ax``, ``psd_ay`` (defect, frequency; (m/s^2)^2/Hz).

    Raises
    ------
    SpallkitError
        For a tabulated or inner-race defect, or a record too short to hold a complete
        entry-exit event.

    Examples
    --------
    A record just long enough for a few events, on a coarse cage grid:

    >>> import dataclasses
    >>> from spallkit.casefile import paper_case
    >>> case = paper_case()
    >>> tiny = dataclasses.replace(paper_settings(case, quick=True), duration_s=0.04,
    ...                            steps_per_spacing=2)
    >>> ds = compute(case, tiny)
    >>> ds["bearing"].values.tolist(), ds.sizes["cage_angle_rad"]
    (['defect-free', '20 deg', '60 deg'], 18)
    >>> ds["ax_m_per_s2"].dims, ds["ax_m_per_s2"].attrs["units"]
    (('defect', 'time_s'), 'm/s^2')
    """
    defects = study_defects(case)
    stage = split_progress(progress, {"modes": 1.0, "simulate": 6.0 * len(defects),
                                      "analysis": 1.0})
    stage["modes"](0.0, "load distribution and modes")
    modal = _modal(case, defects, settings)
    profiles = _profiles(case, defects)
    ts, info = _simulate(case, defects, settings, stage["simulate"])
    stage["analysis"](0.0, "events and spectra")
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
    stage["analysis"](1.0, "computed")
    return ds


"""The paper's stated results, and how the computed numbers bear them out.

:func:`summarise` reduces the dataset of :func:`spallkit.paper.compute.compute` to the
headline numbers of ``summary.json``; :func:`evaluate_claims` decides each of the paper's
qualitative claims (ERRATA, last section; Section 4.4 on Fig. 4) from those numbers alone.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from ..model.bearing import characteristic_frequencies
from ..signal import Spectrum
from .compute import PAPER_EXTENTS_DEG, defect_label

#: What the paper prints (Sections 4.1, 4.2, 4.4) and what the claims are checked against.
PAPER_F_CAGE_HZ = 7.98
PAPER_F_BPO_HZ = 71.8
PAPER_PERIOD_DEG = 40.0
PAPER_DELTA_T_S = 0.007
PAPER_BALLS_IN_DEFECT = {20.0: (0, 1), 60.0: (1, 2)}

#: Band of the low-frequency-event peaks (the x2, y2 rigid-body modes; Section 4.5).
PEAK_BAND_HZ = (1000.0, 5000.0)


def fundamental_period_steps(values: np.ndarray, rtol: float = 1e-6) -> int | None:
    """Smallest cyclic shift (in grid steps) that maps ``values`` onto itself.

    ``values`` samples one full revolution; two samples agree when they differ by less than
    ``rtol`` of the range. ``None`` when the values do not vary (no period to speak of).

    Examples
    --------
    >>> x = np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False)
    >>> fundamental_period_steps(np.sin(9 * x)), fundamental_period_steps(np.ones(360))
    (40, None)
    """
    v = np.asarray(values, dtype=float)
    span = float(v.max() - v.min())
    if span <= 1e-9 * max(float(np.abs(v).max()), 1e-300):
        return None
    for shift in range(1, v.size + 1):
        if v.size % shift == 0 and np.max(np.abs(np.roll(v, -shift) - v)) < rtol * span:
            return shift
    return v.size


def _stats(v: np.ndarray) -> dict[str, float]:
    """``min``, ``max`` and ``mean`` of ``v`` as plain floats (for JSON)."""
    return {"min": float(np.min(v)), "max": float(np.max(v)), "mean": float(np.mean(v))}


def summarise(case, ds: xr.Dataset) -> dict[str, Any]:
    """Headline numbers of a :func:`~spallkit.paper.compute.compute` dataset.

    Parameters
    ----------
    case : Case
        The case the dataset was computed from (for the characteristic frequencies).
    ds : xarray.Dataset
        The result of :func:`~spallkit.paper.compute.compute`.

    Returns
    -------
    dict
        The body of ``summary.json`` without provenance, timings or files, JSON-ready:
        ``f_cage_hz``, ``f_bpo_hz`` (Hz, Eqs. 2, 4), ``ball_spacing_deg``; ``bearings``
        (per bearing label: balls in the defect, stiffness statistics in N/m, per-mode
        frequency statistics in Hz, periods over the cage angle in deg, peak load in N);
        ``defects`` (per defect label: ``delta_t_s`` statistics in s over the events,
        PSD peaks and centroids in :data:`PEAK_BAND_HZ` in Hz, RMS accelerations in
        m/s^2, the Fig. 4 event); and ``claims`` (:func:`evaluate_claims`).

    Examples
    --------
    >>> import dataclasses
    >>> from spallkit.casefile import paper_case
    >>> from spallkit.paper.compute import compute, paper_settings
    >>> case = paper_case()
    >>> tiny = dataclasses.replace(paper_settings(case, quick=True), duration_s=0.04,
    ...                            steps_per_spacing=2)
    >>> s = summarise(case, compute(case, tiny))
    >>> sorted(s)
    ['ball_spacing_deg', 'bearings', 'claims', 'defects', 'f_bpo_hz', 'f_cage_hz']
    >>> round(s["f_cage_hz"], 3), s["bearings"]["60 deg"]["balls_in_defect"]
    (7.981, {'min': 1, 'max': 2})
    """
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
    defects = {}
    for k, name in enumerate(ds["defect"].values):
        ext = float(ds["defect_extent_deg"].values[k])
        # Delta t = mod(extent, 40 deg) / w_c: Section 4.4 with ERRATA note 11
        sel = ds["event_defect_index"].values == k
        spectrum = {}
        for ch in ("ax", "ay"):
            psd = Spectrum(spec_f, ds[f"psd_{ch}"].sel(defect=name).values)
            spectrum[f"peak_{ch}_hz"] = psd.band_peak_hz(*PEAK_BAND_HZ)
            spectrum[f"centroid_{ch}_hz"] = psd.band_centroid_hz(*PEAK_BAND_HZ)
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
    each decided from the computed numbers ``s``.

    Tolerances: printed values are matched to their printed precision (``7.98`` to 0.005,
    ``0.007 s`` to 0.0005 s); "much smaller" is an order of magnitude.

    Parameters
    ----------
    s : dict
        Numbers in the layout of :func:`summarise` (SI units: Hz, N/m, s, m/s^2, deg for
        periods), with the bearings and defects labelled ``"20 deg"`` and ``"60 deg"``.
        Only the keys a claim reads need to be present.

    Returns
    -------
    list of dict
        One per claim, in a fixed order: ``id``, ``claim`` (the paper's statement),
        ``source`` (where the paper makes it), ``reproduced`` (bool) and ``evidence`` (the
        numbers that decided it, as text).

    Examples
    --------
    Numbers close to the paper's, then one contradicted:

    >>> def bearing(balls, k_xx, k_yy, f_x, f_y):
    ...     modes = {"x1": (f_x / 10, 0.9), "x2": (f_x, 0.9), "y1": (f_y / 10, 0.1),
    ...              "y2": (f_y, 0.1)}
    ...     return {"balls_in_defect": {"min": balls[0], "max": balls[1]},
    ...             "period_deg": {"k_xx": 40.0, "k_yy": 40.0},
    ...             "k_xx_N_per_m": {"mean": k_xx}, "k_yy_N_per_m": {"mean": k_yy},
    ...             "k_xy_N_per_m": {"mean_abs": 0.01 * k_yy},
    ...             "modes": {m: {"f_mean_hz": f, "x_fraction_min": x, "x_fraction_max": x}
    ...                       for m, (f, x) in modes.items()}}
    >>> def defect(peak_x, peak_y, delta_t, rms_x):
    ...     return {"spectrum": {"peak_ax_hz": peak_x, "peak_ay_hz": peak_y},
    ...             "delta_t_s": {"dynamic": {"median": delta_t}, "destress_ramp_s": 7e-4,
    ...                           "restress_ramp_s": 7e-4},
    ...             "rms_ax_m_per_s2": rms_x, "rms_ay_m_per_s2": 1.0}
    >>> s = {"f_cage_hz": 7.981, "f_bpo_hz": 71.83,
    ...      "bearings": {"20 deg": bearing((0, 1), 10e6, 12e6, 3015, 3157),
    ...                   "60 deg": bearing((1, 2), 11e6, 9e6, 3341, 2449)},
    ...      "defects": {"20 deg": defect(2816, 2816, 7.11e-3, 0.5),
    ...                  "60 deg": defect(3328, 1920, 7.08e-3, 0.8)}}
    >>> all(c["reproduced"] for c in evaluate_claims(s))
    True
    >>> s["defects"]["60 deg"]["delta_t_s"]["dynamic"]["median"] = 9e-3
    >>> [c["id"] for c in evaluate_claims(s) if not c["reproduced"]]
    ['delta_t']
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

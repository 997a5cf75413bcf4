"""The ``spallkit paper`` report: one self-contained HTML page (no network, images inline).

:func:`render_report` only formats what :mod:`spallkit.paper.compute` and
:mod:`spallkit.paper.claims` computed: the summary numbers, the claims with their verdicts,
the figures as PNG bytes and the case parameters (:func:`case_rows`).
"""

from __future__ import annotations

import base64
import html
import math
from typing import Any

from .claims import PAPER_F_BPO_HZ, PAPER_F_CAGE_HZ

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto;
       max-width: 1100px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .92em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.ok { color: #176b2c; font-weight: bold; } .bad { color: #b00020; font-weight: bold; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .92em; margin-top: .4em; }
.note { background: #f7f7f0; border-left: 4px solid #cc9; padding: .5em 1em; }
code { background: #f3f3f3; padding: 0 .2em; }
"""


def _e(value: Any) -> str:
    return html.escape(str(value))


def _table(header: list[str], rows: list[list[str]], numeric_from: int = 1) -> str:
    """HTML table; cells are already escaped; columns from ``numeric_from`` right-aligned."""
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td class=\"num\">{c}</td>" if i >= numeric_from else f"<td>{c}</td>"
                         for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _verdict(ok: bool) -> str:
    return ("<span class=\"ok\">reproduced</span>" if ok
            else "<span class=\"bad\">not reproduced</span>")


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f"<img src=\"data:image/png;base64,{data}\" alt=\"{_e(alt)}\">"


def _captions(s: dict[str, Any]) -> dict[str, tuple[str, str]]:
    """Title and caption of each figure: what it shows, and what to look for."""
    b, d = s["bearings"], s["defects"]
    names = list(d)
    small, large = names[0], names[-1]
    bd = {n: b[n]["balls_in_defect"] for n in names}
    m = {n: b[n]["modes"] for n in b}
    dt = {n: d[n]["delta_t_s"] for n in names}
    f4 = {n: d[n]["fig4"] for n in names}
    spec = {n: d[n]["spectrum"] for n in names}
    return {
        "fig2": ("Figure 2 - load distribution (Section 4.2, Eq. 15)",
                 "Quasi-static contact load of a ball against its angle as the cage turns, "
                 "for the defect-free bearing (green) and the defective bearing; the gray band "
                 "is the defect's extent, the markers are the balls at one instant (a ball on "
                 "the defect centre). <b>Look for:</b> a ball in the defect loses its load and "
                 "the neighbouring balls take it over; "
                 f"{bd[small]['min']} to {bd[small]['max']} balls are in the {small} defect, "
                 f"{bd[large]['min']} to {bd[large]['max']} in the {large} defect, whose load "
                 "distribution departs from the defect-free one everywhere (peak load "
                 f"{b[large]['max_load_N']:.0f} N against "
                 f"{b[next(iter(b))]['max_load_N']:.0f} N defect-free)."),
        "fig3": ("Figure 3 - stiffness and rigid-body modes (Section 4.3, Eqs. 17, 22, 5)",
                 "(a, c, e) Bearing stiffness k_xx, k_yy, k_xy against cage angle (three ball "
                 "spacings of the computed revolution shown); (b, d) natural frequencies of "
                 "the modes with dominant x and y motion (dotted: x1, y1, the support modes; "
                 "solid: x2, y2); (f) modelled (solid, Eq. 5: path of the ball centre) and "
                 "actual (dashed) depth profiles. <b>Look for:</b> the 40 deg period; k_xy far "
                 f"below k_xx and k_yy; from {small} to {large} the mean k_yy and y2 drop "
                 f"(y2 mean {m[small]['y2']['f_mean_hz']:.0f} to "
                 f"{m[large]['y2']['f_mean_hz']:.0f} Hz) while k_xx and x2 rise (x2 mean "
                 f"{m[small]['x2']['f_mean_hz']:.0f} to {m[large]['x2']['f_mean_hz']:.0f} Hz)."),
        "fig4": ("Figure 4 - vibration and contact forces (Section 4.4, Eqs. 8, 9)",
                 "A segment with one entry and one exit event per defect (columns): (a, b) "
                 "horizontal and (c, d) vertical housing acceleration; (e, f) dynamic contact "
                 "force of the ball entering (thick) and exiting (thick, orange) the defect "
                 "with its static solution (thin). Dotted lines: the measured destressing "
                 "onset and restressing end. <b>Look for:</b> in the "
                 f"{small} defect one ball (j = {f4[small]['entering_ball']}) makes both "
                 f"events, in the {large} defect two balls do (j = "
                 f"{f4[large]['entering_ball']} enters, j = {f4[large]['exiting_ball']} "
                 "exits); the interval is the same for both, "
                 f"{dt[small]['dynamic']['median'] * 1e3:.2f} and "
                 f"{dt[large]['dynamic']['median'] * 1e3:.2f} ms (paper 7 ms); the horizontal "
                 f"response is weaker than the vertical, less so for {large}."),
        "fig5": ("Figure 5 - vibration spectra (Section 4.5)",
                 "Welch PSD of the (a) horizontal and (b) vertical acceleration; dashed lines "
                 "at the minimum and maximum over the cage angle of the x-mode (a) and y-mode "
                 "(b) natural frequencies, in each defect's colour. <b>Look for:</b> the "
                 "low-frequency-event peak sits within the mode band and shifts up in x "
                 f"({spec[small]['peak_ax_hz']:.0f} to {spec[large]['peak_ax_hz']:.0f} Hz) and "
                 f"down in y ({spec[small]['peak_ay_hz']:.0f} to "
                 f"{spec[large]['peak_ay_hz']:.0f} Hz) as the defect grows: the third feature "
                 "that tells the two defects apart."),
    }


def _numbers(s: dict[str, Any]) -> str:
    b, d = s["bearings"], s["defects"]
    names = list(d)
    rows = [["cage frequency f_c (Eq. 2)", f"{s['f_cage_hz']:.4f} Hz",
             f"{PAPER_F_CAGE_HZ:g} Hz"],
            ["outer-race ball pass frequency f_bpo (Eq. 4)", f"{s['f_bpo_hz']:.3f} Hz",
             f"{PAPER_F_BPO_HZ:g} Hz"]]
    out = ["<h3>Frequencies</h3>", _table(["quantity", "computed", "paper"], rows)]

    rows = []
    for n in names:
        t = d[n]["delta_t_s"]
        rows.append([_e(n), f"{t['dynamic']['median'] * 1e3:.3f}",
                     f"{t['dynamic']['min'] * 1e3:.3f} to {t['dynamic']['max'] * 1e3:.3f}",
                     f"{t['static']['median'] * 1e3:.3f}", f"{t['formula_s'] * 1e3:.3f}",
                     f"{t['paper_s'] * 1e3:g}", f"{t['destress_ramp_s'] * 1e3:.3f}",
                     f"{t['contact_interval_s'] * 1e3:.3f}", f"{t['events']}"])
    out += ["<h3>Entry-exit interval &Delta;t (Section 4.4)</h3>",
            "<p>Measured on every entry-exit event of the record, from the destressing onset "
            "of the entering ball (its contact force's maximum at the entry edge) to the end "
            "of the restressing of the exiting ball (the maximum at the exit edge): on the "
            "dynamic contact forces and on the static solution along the simulated cage "
            "angle. The dynamic restressing end is the first overshoot of the exiting "
            "ball's force, which makes the dynamic interval a few samples longer than the "
            "static one. One sample is "
            f"{d[names[0]]['delta_t_s']['sample_interval_s'] * 1e6:.1f} us. The paper's "
            "value is mod(&Delta;&phi;<sub>f</sub>, 40&deg;)/&omega;<sub>c</sub>.</p>",
            _table(["defect", "&Delta;t dynamic, median [ms]", "dynamic range [ms]",
                    "&Delta;t static [ms]", "mod(&Delta;&phi;, 40&deg;)/&omega;<sub>c</sub> "
                    "[ms]", "paper [ms]", "destressing ramp [ms]",
                    "contact-loss interval [ms]", "events"], rows)]

    rows = []
    for n, v in b.items():
        row = [_e(n), f"{v['balls_in_defect']['min']} to {v['balls_in_defect']['max']}"]
        for key in ("k_xx_N_per_m", "k_yy_N_per_m"):
            st = v[key]
            row.append(f"{st['mean'] / 1e6:.2f} ({st['min'] / 1e6:.2f} to "
                       f"{st['max'] / 1e6:.2f})")
        row.append(f"{v['k_xy_N_per_m']['mean_abs'] / 1e6:.2f} "
                   f"(max {v['k_xy_N_per_m']['max_abs'] / 1e6:.2f})")
        rows.append(row)
    out += ["<h3>Stiffness over one cage revolution (Eq. 17)</h3>",
            _table(["bearing", "balls in defect", "k_xx mean (range) [MN/m]",
                    "k_yy mean (range) [MN/m]", "|k_xy| mean (max) [MN/m]"], rows)]

    rows = []
    for n, v in b.items():
        for mode, st in v["modes"].items():
            rows.append([_e(n), _e(mode), f"{st['f_min_hz']:.1f}", f"{st['f_max_hz']:.1f}",
                         f"{st['f_mean_hz']:.1f}", f"{st['zeta_mean']:.4f}"])
    out += ["<h3>Rigid-body modes (Eq. 22)</h3>",
            _table(["bearing", "mode", "f min [Hz]", "f max [Hz]", "f mean [Hz]",
                    "mean damping ratio"], rows, numeric_from=2)]

    rows = [[_e(n), f"{v['spectrum']['peak_ax_hz']:.0f}", f"{v['spectrum']['peak_ay_hz']:.0f}",
             f"{v['spectrum']['centroid_ax_hz']:.0f}", f"{v['spectrum']['centroid_ay_hz']:.0f}",
             f"{v['rms_ax_m_per_s2']:.2f}", f"{v['rms_ay_m_per_s2']:.2f}"]
            for n, v in d.items()]
    out += ["<h3>Spectra (1 to 5 kHz band) and amplitudes</h3>",
            _table(["defect", "x peak [Hz]", "y peak [Hz]", "x centroid [Hz]",
                    "y centroid [Hz]", "RMS a_x [m/s&sup2;]", "RMS a_y [m/s&sup2;]"], rows)]
    return "\n".join(out)


#: Readable headers of the estimator's results, in the order shown; other keys follow.
_ESTIMATE_LABELS = {
    "true_extent_deg": "true extent (deg)",
    "extent_deg": "estimated extent (deg)",
    "extent_interval_deg": "90 % interval (deg)",
    "confidence": "confidence",
    "size_class": "size class",
    "branch_k": "branch k (extent = mod + k &times; 40&deg;)",
    "branch_probabilities": "probability of each branch k",
    "delta_t_ms": "entry-exit interval &Delta;t (ms)",
    "ruled_out_deg": "candidates ruled out (deg)",
    "answer": "answer",
    "assembly": "assembly used",
    "sensor_noise_db": "sensor noise added (dB below the signal)",
    "message": "estimator's message",
}


def _estimate_cell(key: str, v: Any) -> str:
    if isinstance(v, float):
        return "NaN" if math.isnan(v) else f"{v:.4g}" if key != "confidence" else f"{v:.2f}"
    if isinstance(v, list | tuple) and len(v) == 2 and all(isinstance(x, float | int)
                                                            for x in v):
        return f"{v[0]:.4g} to {v[1]:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"k = {k}: {p:.2f}" for k, p in v.items()) or "-"
    if v is None:
        return "-"
    return _e(v)


def _estimates(estimates: list[dict] | None) -> str:
    head = "<h2 id=\"estimator\">Estimator</h2>"
    if estimates is None:
        return (head + "<p class=\"note\">Not run: no estimator was passed to "
                "<code>run_paper</code>. When one is, this section lists its defect-size "
                "estimate for each simulated defect against the true extent.</p>")
    keys: list[str] = [k for k in _ESTIMATE_LABELS if any(k in e for e in estimates)]
    for est in estimates:
        keys += [k for k in est if k not in keys]
    noise = next((e["sensor_noise_db"] for e in estimates if "sensor_noise_db" in e), None)
    intro = ("<p>spallkit's estimator (<code>spallkit estimate</code>) applied to each "
             "simulated record with the case file minus its defect: the size from the "
             "vibration alone, against the true extent.")
    if noise is not None:
        intro += (f" Each record is given with white sensor noise {noise:g} dB below the "
                  "signal (seeded), as an accelerometer would record it: the estimator "
                  "compares the spectra of the ring-down after each event, and on a "
                  "noise-free record those spectra have deep notches that no real sensor "
                  "shows, which it would report as a poor fit.")
    intro += "</p>"
    rows = [[_ESTIMATE_LABELS.get(k, _e(k))] + [_estimate_cell(k, e.get(k)) for e in estimates]
            for k in keys if k != "sensor_noise_db"]
    names = [f"{e.get('true_extent_deg', float('nan')):g} deg defect" for e in estimates]
    return head + intro + _table(["quantity", *names], rows, numeric_from=9)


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


def render_report(
    summary: dict[str, Any],
    figures_png: dict[str, bytes],
    case_rows: list[tuple[str, str, str, str]],
    *,
    estimates: list[dict] | None = None,
) -> str:
    """The report page as one HTML string.

    Parameters
    ----------
    summary : dict
        :func:`spallkit.paper.claims.summarise` plus ``provenance`` and ``timing_s``.
    figures_png : dict
        PNG bytes of ``fig2`` to ``fig5`` (embedded as base64 data URIs).
    case_rows : list of (group, parameter, value, unit)
        Table 1 and the operating point, already in display units (:func:`case_rows`).
    estimates : list of dict, optional
        Estimator results (keys such as ``extent_deg``, ``confidence``,
        ``true_extent_deg``); without them the "Estimator" section says it was not run.
    """
    p = summary["provenance"]
    st = p["settings"]
    claims = summary["claims"]
    n_ok = sum(c["reproduced"] for c in claims)
    parts = [
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">",
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">",
        "<title>spallkit paper: extended raceway defects, case study</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Bearing defect size estimation for extended raceway defects: case study "
        "reproduced</h1>",
        "<p>The seed paper's Section 4, recomputed by spallkit: a 9-ball deep-groove bearing "
        "under a 400 N vertical load with square outer-raceway defects of "
        + ", ".join(f"{e:g}" for e in st["extents_deg"])
        + f" deg (depth {st['depth_um']:g} um, centred at {st['center_deg']:g} deg), which "
        "differ by the ball spacing and so give the same entry-exit interval, but different "
        "rigid-body mode frequencies.</p>",
    ]
    if p["quick"]:
        parts.append("<p class=\"note\"><b>Quick run</b> (<code>--quick</code>): "
                     f"{st['duration_s']:g} s records and a coarse cage-angle grid; numbers "
                     "are indicative only.</p>")
    parts.append(f"<h2>The paper's claims ({n_ok} of {len(claims)} reproduced)</h2>")
    parts.append("<p>Each claim is decided from the computed numbers shown as evidence "
                 "(ERRATA, last section; printed values to their printed precision).</p>")
    parts.append(_table(["verdict", "claim", "paper", "evidence"],
                        [[_verdict(c["reproduced"]), _e(c["claim"]), _e(c["source"]),
                          _e(c["evidence"])] for c in claims], numeric_from=9))
    parts.append("<h2>Case parameters (Table 1, Section 4.1)</h2>")
    parts.append(_table(["group", "parameter", "value", "unit"],
                        [[_e(g), _e(n), _e(v), _e(u)] for g, n, v, u in case_rows],
                        numeric_from=2))
    parts.append(_table(
        ["analysis setting", "value"],
        [["defect extents", ", ".join(f"{e:g} deg" for e in st["extents_deg"])],
         ["defect depth, centre", f"{st['depth_um']:g} um, {st['center_deg']:g} deg"],
         ["simulated record", f"{st['duration_s']:g} s at {st['sample_rate_hz']:g} Hz"],
         ["spectra", f"Welch, {_e(st['window'])} window, {st['resolution_hz']:g} Hz "
          "resolution"],
         ["cage angles", f"{st['cage_angles_per_revolution']} per revolution"]]))
    parts.append("<h2>Figures</h2>")
    for name, (title, caption) in _captions(summary).items():
        if name in figures_png:
            parts.append(f"<figure id=\"{name}\"><h3>{_e(title)}</h3>"
                         f"{_img(figures_png[name], title)}<figcaption>{caption}</figcaption>"
                         "</figure>")
    parts.append("<h2>Numbers</h2>")
    parts.append(_numbers(summary))
    parts.append(_estimates(estimates))
    timing = summary.get("timing_s", {})
    parts.append("<h2>Provenance</h2>")
    parts.append(_table(["item", "value"], [
        ["spallkit version", _e(p["spallkit_version"])],
        ["case file", _e(p["case_file"])],
        ["case file SHA-256", f"<code>{_e(p['case_sha256'])}</code>"],
        ["created (UTC)", _e(p["created_utc"])],
        ["run time", f"{timing.get('run', float('nan')):.1f} s (computation "
         f"{timing.get('compute', float('nan')):.1f} s, figures "
         f"{timing.get('figures', float('nan')):.1f} s)"],
        ["data", "results.nc (all computed data, SI units), summary.json (these numbers)"],
    ], numeric_from=9))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


__all__ = ["case_rows", "render_report"]

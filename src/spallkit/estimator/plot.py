"""The estimator's diagnostic figure: what :func:`estimate_defect` saw and decided."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..figure_grid import PANEL, new_axes, panel_title

#: Colours of the ruled-out candidates (the chosen one is red): distinguishable, in order.
RULED_OUT = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink",
             "tab:olive", "tab:cyan", "tab:gray")


def headline(result) -> str:
    """The answer in words with its confidence, and the depth with its caveat."""
    answer = result.answer or (f"{result.extent_deg:.1f} deg" if result.extent_deg else "")
    race = getattr(result, "race", None) or "outer"
    lines = [f"{race}-race defect: {answer}; confidence {result.confidence:.2f}"]
    parts = []
    if result.order is not None:
        parts.append(f"branch k = {result.order}")
    if result.size_class:
        parts.append(f"size class: {result.size_class}")
    if result.depth_m is not None:
        parts.append(f"depth about {result.depth_m * 1e6:.0f} um (weakly determined: the "
                     "spectra change little with depth)")
    lines.append("; ".join(parts))
    return "\n".join(lines)


def estimate_plot(result, signal=None, *, axes=None, passes: int = 3) -> Figure:
    """What :func:`spallkit.estimator.estimate.estimate_defect` saw and decided.

    The headline gives the answer (size, 90 % interval, confidence) and the depth with its
    caveat. (a, b) measured mode-band PSD of each channel against the frequency range
    (over the cage angle) of the bearing mode ``x2`` (a) and ``y2`` (b) that each plausible
    candidate predicts (Fig. 3b, d): the chosen candidate red, each ruled-out one in a
    colour of its own. (c) the record over a few ball passes with the two detected event
    families: the entry (a ball destresses into the defect) and the exit (it restresses),
    the detected interval between them, and ``Delta t``, the edge-to-edge interval
    ``mod(extent, s) / w_c`` (outer race; ``/ (w_s - w_c)`` inner) that the size implies.
    ``signal`` defaults to the record's start that the result keeps (``result.excerpt``).
    """
    views = getattr(result, "views", ())
    if views and axes is None:  # the record-versus-model view below the answer
        fig = Figure(figsize=(10.0, 9.2 + 3.0 * len(views)), layout="constrained")
        rows = fig.subfigures(2, 1, height_ratios=[9.2, 3.0 * len(views)])
        grid = rows[0].subplots(3, 1, squeeze=False)
        model_view(result, axes=rows[1].subplots(len(views), 2, squeeze=False), first=3)
    else:
        fig, grid = new_axes(axes, 3, 1, (8.0, 9.2))
    if axes is None:
        fig.suptitle(headline(result), fontsize="medium", x=0.01, ha="left")
    chosen = max(result.candidates, key=lambda c: c.probability, default=None)
    for row, (mode, label) in enumerate((("x2", "horizontal"), ("y2", "vertical"))):
        ax = grid[row, 0]
        spec = result.spectra[row] if len(result.spectra) > row else None
        if spec is None:
            ax.text(0.5, 0.5, f"no {label} channel", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        f, p = spec
        ax.semilogy(f / 1e3, p, color="k", lw=1.2, label="measured PSD")
        colours = iter(RULED_OUT)
        for c in result.candidates:
            band = getattr(c.predicted, f"band_{mode}_hz")
            if band is None:
                continue
            best = c is chosen
            colour = "tab:red" if best else next(colours, "0.5")
            what = "chosen" if best else "ruled out"
            ax.axvspan(band[0] / 1e3, band[1] / 1e3, color=colour, alpha=0.3 if best else 0.15,
                       lw=0, label=f"{what}: {c.extent_deg:.1f} deg (p = {c.probability:.2f})")
            for edge in band:  # edges drawn too, so overlapping bands stay apart
                ax.axvline(edge / 1e3, color=colour, lw=0.8, alpha=0.8)
        ax.set_xlabel("frequency [kHz]")
        ax.set_ylabel(f"{label} PSD [(m/s²)²/Hz]")
        panel_title(ax, PANEL[row], f"{label} spectrum and the {mode} mode band each "
                    "candidate size predicts")
        ax.legend(fontsize="small", loc="upper right")
        if row == 0:
            ax.text(0.01, 0.03, "band: the range of the rigid-body mode frequency over the "
                    "cage angle for that size;\nthe measured peak should lie in the chosen "
                    "band and outside the others", transform=ax.transAxes, fontsize="x-small",
                    va="bottom", color="0.25")
    _events_panel(grid[2, 0], result, signal, passes)
    return fig


def model_view(result, *, axes=None, first: int = 0) -> Figure:
    """The record against the model: for the chosen candidate and the runner-up (one row
    each, ``result.views``), the measured and synthesized synchronous envelope averages
    over a ball pass (left, each normalised to its mean) and mode-band spectra (right,
    the synthesized one at the level that best matches in log terms), so that one can see
    why a branch won.

    Parameters
    ----------
    result : EstimateResult
        From ``estimate_defect(..., keep_views=True)``.
    axes : (n, 2) array of matplotlib axes, optional
    first : int
        Index of the first panel letter.
    """
    views = result.views
    fig, grid = new_axes(axes, max(1, len(views)), 2, (10.0, 3.0 * max(1, len(views))))
    tsa_m = result.timing.tsa
    for row, (cand, syn) in enumerate(views):
        what = "chosen" if row == 0 else "runner-up"
        ax = grid[row, 0]
        ph = np.arange(tsa_m.size) / tsa_m.size
        ax.plot(ph, tsa_m / max(float(np.mean(tsa_m)), 1e-300), color="k", lw=1.2,
                label="measured")
        tsa_s = syn.timing.tsa
        from .compare import tsa_shift

        _, shift = tsa_shift(tsa_m, tsa_s)
        ph_s = (np.arange(tsa_s.size) / tsa_s.size + shift) % 1.0
        order = np.argsort(ph_s)
        ax.plot(ph_s[order], (tsa_s / max(float(np.mean(tsa_s)), 1e-300))[order],
                color="tab:red" if row == 0 else "tab:blue", lw=1.0,
                label=f"model, {cand.extent_deg:.1f} deg")
        ax.set_xlabel("ball-pass phase")
        ax.set_ylabel("envelope / mean")
        panel_title(ax, PANEL[(first + 2 * row) % len(PANEL)],
                    f"{what} ({cand.extent_deg:.1f} deg, p = {cand.probability:.2f}, "
                    f"score {cand.score:.3f}): envelope over a pass")
        ax.legend(fontsize="x-small", loc="upper right")
        ax = grid[row, 1]
        for ch, colour in ((0, "0.45"), (1, "k")):
            meas = result.spectra[ch] if len(result.spectra) > ch else None
            if meas is None or syn.band_psd[ch] is None:
                continue
            f, p = meas
            model = np.interp(f, syn.band_psd[ch][0], syn.band_psd[ch][1])
            ok = (p > 0) & (model > 0)
            level = float(np.exp(np.median(np.log(p[ok] / model[ok])))) if ok.any() else 1.0
            name = ("x", "y")[ch]
            ax.semilogy(f / 1e3, p, color=colour, lw=1.0, label=f"measured {name}")
            ax.semilogy(f / 1e3, model * level, color=colour, lw=1.0, ls="--",
                        label=f"model {name}")
        ax.set_xlabel("frequency [kHz]")
        ax.set_ylabel("PSD [(m/s²)²/Hz]")
        panel_title(ax, PANEL[(first + 2 * row + 1) % len(PANEL)], f"{what}: mode-band spectra")
        ax.legend(fontsize="x-small", loc="lower center", ncol=2)
    return fig


def _events_panel(ax, result, signal, passes: int) -> None:
    if signal is None:
        fs, x = result.excerpt
    else:
        x = signal.ay if signal.ay is not None else signal.ax
        fs = signal.sample_rate_hz
    tm = result.timing
    t0 = result.analysis_start_s
    span = passes * tm.pass_period_s
    n = min(x.size, int((t0 + span) * fs))
    t = np.arange(n) / fs
    ax.plot(t * 1e3, x[:n], color="0.3", lw=0.8)
    entry = "A" if result.family == "direct" else "B"
    words = {entry: "entry (a ball destresses into the defect)",
             ("B" if entry == "A" else "A"): "exit (a ball restresses out of it)"}
    shown = {}
    for times, style, name in ((tm.times_a_s, "-", "A"), (tm.times_b_s, "--", "B")):
        marks = times[np.isfinite(times)] + t0
        shown[name] = marks = marks[marks < t0 + span]
        for k, ti in enumerate(marks):
            ax.axvline(ti * 1e3, color="tab:red" if name == entry else "tab:blue", ls=style,
                       lw=1, label=f"event {name}: {words[name]}" if k == 0 else None)
    dt_events = result.delta_t_events_s
    exit_name = "B" if entry == "A" else "A"
    if dt_events is not None and shown[entry].size:
        a = shown[entry][0]
        later = shown[exit_name][shown[exit_name] > a]
        if later.size:
            b = later[0]
            y = 0.92 * np.max(np.abs(x[:n])) if n else 1.0
            ax.annotate("", xy=(b * 1e3, y), xytext=(a * 1e3, y),
                        arrowprops={"arrowstyle": "<->", "color": "k", "lw": 0.8})
            ax.text(0.5 * (a + b) * 1e3, y, f" detected {dt_events * 1e3:.2f} ms ",
                    ha="center", va="bottom", fontsize="small", backgroundcolor="w")
    ax.set_xlim(t0 * 1e3, (t0 + span) * 1e3)
    ax.set_xlabel("time t [ms]")
    ax.set_ylabel("acceleration [m/s²]")
    dt = "" if result.delta_t_s is None else (
        f": Delta t = {result.delta_t_s * 1e3:.2f} ms edge to edge")
    panel_title(ax, PANEL[2], "record and detected events" + dt)
    if result.delta_t_s is not None:
        speed = ("cage speed" if (getattr(result, "race", None) or "outer") == "outer"
                 else "(shaft - cage speed)")
        ax.text(0.01, 0.03, f"Delta t = mod(extent, ball spacing) / {speed}: the detected "
                "interval corrected for\nwhere balls de- and restress (a little inside the "
                "defect's edges)", transform=ax.transAxes, fontsize="x-small", va="bottom",
                color="0.25", backgroundcolor="w")
    ax.legend(fontsize="small", loc="upper right", framealpha=0.9)
    if not math.isfinite(float(np.max(np.abs(x[:n])) if n else 0.0)):
        ax.set_ylim(-1, 1)

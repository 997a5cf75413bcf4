"""The estimator's diagnostic figure: what :func:`estimate_defect` saw and decided."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..figure_grid import PANEL, new_axes, panel_title


def estimate_plot(result, signal, *, axes=None, passes: int = 3) -> Figure:
    """What :func:`spallkit.estimator.estimate.estimate_defect` saw and decided.

    (a, b) measured mode-band PSD of each channel against the range of the bearing modes
    ``x2`` (a) and ``y2`` (b) that each plausible candidate predicts (Fig. 3b, d; the chosen
    candidate dark, the others light); (c) the record over a few ball passes with the two
    detected event families marked (A solid, B dashed).
    """
    fig, grid = new_axes(axes, 3, 1, (8.0, 8.5))
    for row, (mode, label) in enumerate((("x2", "horizontal"), ("y2", "vertical"))):
        ax = grid[row, 0]
        spec = result.spectra[row] if len(result.spectra) > row else None
        if spec is None:
            ax.text(0.5, 0.5, f"no {label} channel", ha="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        f, p = spec
        ax.semilogy(f / 1e3, p, color="k", lw=1.2, label="measured")
        for c in result.candidates:
            band = c.predicted.get(f"band_{mode}_hz")
            if band is None:
                continue
            best = c.extent_deg == result.extent_deg
            ax.axvspan(band[0] / 1e3, band[1] / 1e3, color="tab:red" if best else "tab:blue",
                       alpha=0.3 if best else 0.1, lw=0,
                       label=f"{c.extent_deg:.1f} deg (p = {c.probability:.2f})")
        ax.set_xlabel("frequency [kHz]")
        ax.set_ylabel(f"{label} PSD [(m/s²)²/Hz]")
        panel_title(ax, PANEL[row], f"{label} spectrum against the predicted {mode} mode bands")
        ax.legend(fontsize="small", loc="upper right")
    ax = grid[2, 0]
    x = signal.ay if signal.ay is not None else signal.ax
    fs = signal.sample_rate_hz
    tm = result.timing
    t0 = result.analysis_start_s
    span = passes * tm.pass_period_s
    n = min(x.size, int((t0 + span) * fs))
    t = np.arange(n) / fs
    ax.plot(t * 1e3, x[:n], color="0.3", lw=0.8)
    for times, style, name in ((tm.times_a_s, "-", "A"), (tm.times_b_s, "--", "B")):
        shown = times[np.isfinite(times)] + t0
        shown = shown[shown < t0 + span]
        for k, ti in enumerate(shown):
            ax.axvline(ti * 1e3, color="tab:red" if name == "A" else "tab:blue", ls=style,
                       lw=1, label=f"event {name}" if k == 0 else None)
    ax.set_xlim(t0 * 1e3, (t0 + span) * 1e3)
    ax.set_xlabel("time t [ms]")
    ax.set_ylabel("acceleration [m/s²]")
    entry = "A" if result.family == "direct" else "B"
    panel_title(ax, PANEL[2], f"detected events; entry = {entry}, "
                f"Delta t = {result.delta_t_s * 1e3:.2f} ms")
    ax.legend(fontsize="small", loc="upper right")
    return fig

"""The calibration figure: measured and model spectra, before and after the fit."""

from __future__ import annotations

import math
import textwrap

import numpy as np
from matplotlib.figure import Figure

from ..figure_grid import PANEL, new_axes, panel_title
from .fit import CalibrationResult


def calibration_plot(result: CalibrationResult, *, axes=None) -> Figure:
    """One panel per fitted mode window: the measured PSD, the nominal model's spectrum
    and the calibrated model's (each with its fitted level and floor), the identified
    mode with its 2-sigma band, and the calibrated model's mode band over a ball pass
    (Fig. 3b, d).

    Parameters
    ----------
    result : CalibrationResult
    axes : array of matplotlib axes, optional
        One per window; default a new figure.
    """
    windows = result.windows
    n = max(1, len(windows))
    fig, grid = new_axes(axes, n, 1, (8.0, 2.8 * n + 0.6))
    fig.suptitle(textwrap.fill(f"calibration: {result.message}", 110), fontsize="medium")
    measured = {(m.label, m.channel): m for m in result.measured}
    for row, (label, channel, f, p, nominal, fitted) in enumerate(windows):
        ax = grid[row, 0]
        ax.semilogy(f / 1e3, p, color="k", lw=1.0, label="measured")
        if nominal is not fitted:  # a transfer-path fit shows the calibrated model only
            ax.semilogy(f / 1e3, nominal, color="tab:blue", ls="--", lw=1.2,
                        label="nominal model")
        ax.semilogy(f / 1e3, fitted, color="tab:red", lw=1.4, label="calibrated model"
                    + (" (with the transfer path)" if label == "band" else ""))
        path = result.case.transfer_path
        if label == "band" and path is not None:
            for k, fk in enumerate(path.frequency_hz):
                ax.axvline(fk / 1e3, color="tab:green", lw=0.8, ls=":",
                           label="housing modes" if k == 0 else None)
        m = measured.get((label, channel))
        if m is not None and math.isfinite(m.frequency_hz):
            lo = (m.frequency_hz - 2 * m.frequency_std_hz) / 1e3
            hi = (m.frequency_hz + 2 * m.frequency_std_hz) / 1e3
            ax.axvspan(lo, hi, color="k", alpha=0.15, lw=0,
                       label=f"identified {label}: {m.frequency_hz:.0f} Hz, "
                       f"zeta {m.damping_ratio:.3f}")
        band = result.model_modes.get(label)
        if band is not None:
            ax.axvspan(band["f_min_hz"] / 1e3, band["f_max_hz"] / 1e3, color="tab:red",
                       alpha=0.1, lw=0, label=f"model {label} over a ball pass (Eq. 22)")
        ax.set_xlabel("frequency [kHz]")
        ax.set_ylabel(f"{channel} PSD [(m/s²)²/Hz]")
        panel_title(ax, PANEL[row % len(PANEL)], f"the whole band in channel {channel}"
                    if label == "band" else f"mode {label} in channel {channel}")
        ax.legend(fontsize="x-small", loc="lower center")
        ax.set_xlim(float(np.min(f)) / 1e3, float(np.max(f)) / 1e3)
    return fig

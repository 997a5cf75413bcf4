"""Figures 2 to 5 of the paper, drawn from the dataset of :func:`spallkit.paper.compute.compute`.

Each function takes that dataset (SI units, labelled with ``bearing`` = defect-free and the
defects, and ``defect``), optionally the axes to draw on, and returns the matplotlib
``Figure``. Nothing is computed here: values are only converted to display units (deg,
kHz, um, ms, MN/m). Figures are built on :class:`matplotlib.figure.Figure` directly, without
pyplot, so no GUI backend is involved (PNG is rendered by Agg).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from ..figure_grid import PANEL, new_axes, panel_title

FREE_COLOR = "tab:green"
DEFECT_COLORS = ("tab:blue", "tab:red", "tab:purple", "tab:brown")
SHADE = dict(color="0.5", alpha=0.25, lw=0)


def _color(ds: xr.Dataset, bearing: str) -> str:
    defects = [str(v) for v in ds["defect"].values]
    return FREE_COLOR if bearing not in defects else DEFECT_COLORS[defects.index(bearing)]


def _shade_defect(ax, start_rad: float, end_rad: float) -> None:
    """Gray band over a defect's extent in degrees, split where it straddles 0 deg."""
    a, b = math.degrees(start_rad) % 360.0, math.degrees(end_rad) % 360.0
    if a < b:
        ax.axvspan(a, b, **SHADE)
    else:
        ax.axvspan(a, 360.0, **SHADE)
        ax.axvspan(0.0, b, **SHADE)


def _extent_text(ds: xr.Dataset, name: str) -> str:
    return f"$\\Delta\\phi_f$ = {float(ds['defect_extent_deg'].sel(defect=name)):g}°"


def plot_load_distribution(ds: xr.Dataset, *, axes=None) -> Figure:
    """Fig. 2: quasi-static load ``Q_j`` (Eq. 15) against ball angle, defect-free (green)
    and defective, with the defect's extent shaded gray; one panel per defect.

    Lines trace the load a ball carries as the cage turns; markers are the balls at one
    instant (``instant_*`` variables: a ball on the defect centre).
    """
    names = [str(v) for v in ds["defect"].values]
    fig, grid = new_axes(axes, 1, len(names), (5.0 * len(names), 3.6), sharey=True)
    ang = np.degrees(ds["load_curve_angle_rad"].values)
    inst = np.degrees(ds["instant_ball_angle_rad"].values)
    free = ds["bearing"].values[0]
    for k, name in enumerate(names):
        ax = grid[0, k]
        _shade_defect(ax, float(ds["defect_start_rad"].sel(defect=name)),
                      float(ds["defect_end_rad"].sel(defect=name)))
        ax.plot(ang, ds["load_curve_N"].sel(bearing=free).values, color=FREE_COLOR, lw=1.5,
                label="defect-free")
        ax.plot(ang, ds["load_curve_N"].sel(bearing=name).values, color=_color(ds, name),
                lw=1.2, label=f"defect {_extent_text(ds, name)}")
        ax.plot(inst, ds["instant_load_N"].sel(bearing=free).values, "o", mfc="none",
                color=FREE_COLOR, ms=6)
        ax.plot(inst, ds["instant_load_N"].sel(bearing=name).values, "o",
                color=_color(ds, name), ms=4, label="balls at one instant")
        ax.set_xlim(0.0, 360.0)
        ax.set_xticks(np.arange(0.0, 361.0, 45.0))
        ax.set_xlabel(r"ball angle $\phi_j$ [deg]")
        panel_title(ax, PANEL[k], _extent_text(ds, name))
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize="small")
    grid[0, 0].set_ylabel(r"static contact load $\bar{Q}_j$ [N]")
    return fig


def _fig3_axes(axes):
    """Axes of Fig. 3 in the order a to f. Panels b and d are pairs (mode 2 above, mode 1
    below): the support modes x1, y1 lie an order of magnitude below x2, y2."""
    if axes is not None:
        flat = list(axes)
        if len(flat) != 6:
            raise ValueError("plot_stiffness_and_modes needs 6 axes (b and d may be pairs)")
        first = flat[0]
        return first.figure, flat, False
    fig = Figure(figsize=(10.0, 9.8), layout="constrained")
    gs = fig.add_gridspec(3, 2)
    flat = []
    for r in range(3):
        for c in range(2):
            if c == 1 and r < 2:
                sub = gs[r, c].subgridspec(2, 1, height_ratios=(3, 1), hspace=0.0)
                top = fig.add_subplot(sub[0])
                flat.append((top, fig.add_subplot(sub[1], sharex=top)))
            else:
                flat.append(fig.add_subplot(gs[r, c]))
    return fig, flat, True


def plot_stiffness_and_modes(ds: xr.Dataset, *, axes=None, periods: int = 3) -> Figure:
    """Fig. 3: (a, c, e) ``k_xx``, ``k_yy``, ``k_xy`` (Eq. 17) and (b, d) the natural
    frequencies of the x modes and y modes (Eq. 22) against cage angle for the defect-free
    bearing and each defect; (f) modelled (Eq. 5, solid) and actual (dashed) depth profiles.

    ``periods`` ball spacings of the cage angle are shown (the data span a revolution).
    ``axes``: six axes in the order a to f; b and d may each be a pair (mode 2, mode 1).
    """
    fig, flat, own = _fig3_axes(axes)
    phi = np.degrees(ds["cage_angle_rad"].values)
    spacing = 360.0 / ds.sizes["ball"]
    bearings = [str(v) for v in ds["bearing"].values]
    cage_axes, no_xlabel = [], []
    for ax, var, ylabel, title, letter in (
            (flat[0], "k_xx_N_per_m", r"$k_{xx}$ [MN/m]", "radial stiffness $k_{xx}$", "a"),
            (flat[2], "k_yy_N_per_m", r"$k_{yy}$ [MN/m]", "radial stiffness $k_{yy}$", "c"),
            (flat[4], "k_xy_N_per_m", r"$k_{xy}$ [MN/m]",
             "cross-coupling stiffness $k_{xy}$", "e")):
        for name in bearings:
            ax.plot(phi, ds[var].sel(bearing=name).values / 1e6, color=_color(ds, name),
                    lw=1.2, label=name)
        ax.set_ylabel(ylabel)
        panel_title(ax, letter, title)
        cage_axes.append(ax)
    for item, (m1, m2), what, letter in ((flat[1], ("x1", "x2"), "x", "b"),
                                         (flat[3], ("y1", "y2"), "y", "d")):
        split = isinstance(item, tuple | list)
        top, bottom = item if split else (item, item)
        for name in bearings:
            f = ds["natural_frequency_hz"].sel(bearing=name)
            top.plot(phi, f.sel(mode=m2).values / 1e3, color=_color(ds, name), lw=1.2)
            # mode 1 in Hz on its own axes (about 176 Hz); in kHz when sharing with mode 2
            bottom.plot(phi, f.sel(mode=m1).values / (1.0 if split else 1e3),
                        color=_color(ds, name), lw=1.2, ls="-" if split else ":")
        panel_title(top, letter, f"natural frequencies, modes with dominant {what} motion")
        cage_axes += [top, bottom] if split else [top]
        if not split:
            top.set_ylabel(rf"$\omega_{{{m1}}}$ (dotted), $\omega_{{{m2}}}$ [kHz]")
            continue
        top.set_ylabel(rf"$\omega_{{{m2}}}$ [kHz]")
        bottom.set_ylabel(rf"$\omega_{{{m1}}}$ [Hz]")
        top.tick_params(labelbottom=False)
        top.spines["bottom"].set_linestyle((0, (2, 2)))
        bottom.spines["top"].set_linestyle((0, (2, 2)))
        bottom.ticklabel_format(axis="y", useOffset=False)
        no_xlabel.append(top)
    for ax in cage_axes:
        ax.set_xlim(0.0, periods * spacing)
        ax.set_xticks(np.arange(0.0, periods * spacing + 1e-9, spacing / 2.0))
        ax.grid(alpha=0.3)
        if ax not in no_xlabel:
            ax.set_xlabel(r"cage angle $\phi_c$ [deg]")
    handles, labels = flat[0].get_legend_handles_labels()
    if own:
        fig.legend(handles, labels, loc="outside upper center", ncol=len(labels))
    else:
        flat[0].legend(fontsize="small")
    ax = flat[5]
    prof = np.degrees(ds["profile_angle_rad"].values)
    for k, name in enumerate(ds["defect"].values):
        c = DEFECT_COLORS[k]
        ax.plot(prof, ds["depth_model_m"].sel(defect=name).values * 1e6, "-", color=c, lw=1.4,
                label=f"{_extent_text(ds, str(name))}, modelled (Eq. 5)")
        ax.plot(prof, ds["depth_actual_m"].sel(defect=name).values * 1e6, "--", color=c,
                lw=1.0, label=f"{_extent_text(ds, str(name))}, actual")
    ax.invert_yaxis()
    ax.set_xlabel(r"angle $\phi$ [deg]")
    ax.set_ylabel(r"depth $d(\phi)$ [µm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=2)
    panel_title(ax, "f", "defect depth profiles")
    return fig


def plot_time_response(ds: xr.Dataset, *, axes=None) -> Figure:
    """Fig. 4: a time segment with one entry and one exit event, per defect (columns):
    (a, b) horizontal and (c, d) vertical housing acceleration (Eq. 9), (e, f) dynamic
    contact forces ``Q_j(t)`` of the entering and exiting balls (thick, Eq. 8) against their
    static solution (thin, Eq. 15). Dotted lines: measured destressing onset and
    restressing end; their distance is ``Delta t`` (Section 4.4).
    """
    names = [str(v) for v in ds["defect"].values]
    fig, grid = new_axes(axes, 3, len(names), (5.0 * len(names), 8.5))
    for k, name in enumerate(names):
        one = ds.sel(defect=name)
        t_ms = one["seg_time_s"].values * 1e3
        marks = [float(one["fig4_entry_time_s"]) * 1e3, float(one["fig4_exit_time_s"]) * 1e3]
        c = DEFECT_COLORS[k]
        for row, (var, what) in enumerate((("seg_ax_m_per_s2", "horizontal"),
                                           ("seg_ay_m_per_s2", "vertical"))):
            ax = grid[row, k]
            ax.plot(t_ms, one[var].values, color=c, lw=1.0)
            ax.set_ylabel(f"{what} acceleration [m/s²]")
            panel_title(ax, PANEL[row * len(names) + k], f"{what}, {_extent_text(ds, name)}")
        ax = grid[2, k]
        j_in, j_out = int(one["fig4_entering_ball"]), int(one["fig4_exiting_ball"])
        ax.plot(t_ms, one["seg_Q_entering_N"].values, color=c, lw=2.2,
                label=f"$Q_{{{j_in}}}(t)$, entering")
        ax.plot(t_ms, one["seg_Q_static_entering_N"].values, color="k", lw=0.8,
                label=f"$\\bar{{Q}}_{{{j_in}}}$ static")
        if j_out != j_in:
            ax.plot(t_ms, one["seg_Q_exiting_N"].values, color="tab:orange", lw=2.2,
                    label=f"$Q_{{{j_out}}}(t)$, exiting")
            ax.plot(t_ms, one["seg_Q_static_exiting_N"].values, color="0.4", lw=0.8,
                    ls="-", label=f"$\\bar{{Q}}_{{{j_out}}}$ static")
        ax.set_ylabel("contact force [N]")
        dt_ms = float(one["fig4_delta_t_s"]) * 1e3
        panel_title(ax, PANEL[2 * len(names) + k],
               f"contact forces, {_extent_text(ds, name)}, $\\Delta t$ = {dt_ms:.2f} ms")
        ax.legend(fontsize="x-small", loc="center right")
        for row in range(3):
            a = grid[row, k]
            for m in marks:
                a.axvline(m, color="0.3", ls=":", lw=1.0)
            a.set_xlim(t_ms[0], t_ms[-1])
            a.grid(alpha=0.3)
            a.set_xlabel("time $t$ [ms]")
    # common scale for the four acceleration panels, so amplitudes compare
    lim = max(max(abs(v) for v in a.get_ylim()) for a in grid[:2].flat)
    for a in grid[:2].flat:
        a.set_ylim(-lim, lim)
    return fig


def plot_spectra(ds: xr.Dataset, *, axes=None, f_max_hz: float = 6000.0) -> Figure:
    """Fig. 5: Welch PSD of the (a) horizontal and (b) vertical acceleration for each
    defect, dashed lines at the minimum and maximum natural frequency of the (a) x modes and
    (b) y modes over the cage angle (Eq. 22, Fig. 3b, d), in the defect's colour."""
    fig, grid = new_axes(axes, 1, 2, (11.0, 4.0))
    ds = ds.sel(frequency_hz=slice(0.0, f_max_hz))
    f_khz = ds["frequency_hz"].values / 1e3
    for col, (var, modes, what) in enumerate((("psd_ax", ("x1", "x2"), "horizontal"),
                                              ("psd_ay", ("y1", "y2"), "vertical"))):
        ax = grid[0, col]
        for k, name in enumerate(ds["defect"].values):
            c = DEFECT_COLORS[k]
            ax.semilogy(f_khz, ds[var].sel(defect=name).values, color=c, lw=1.3,
                        label=_extent_text(ds, str(name)))
            for m in modes:
                for stat in ("min", "max"):
                    ax.axvline(float(ds[f"mode_f_{stat}_hz"].sel(bearing=name, mode=m)) / 1e3,
                               color=c, ls="--", lw=0.8)
        ax.set_xlim(0.0, f_max_hz / 1e3)
        ax.set_xlabel("frequency [kHz]")
        ax.set_ylabel("PSD [(m/s²)²/Hz]")
        names = ", ".join(f"$\\omega_{{{m}}}$" for m in modes)
        panel_title(ax, PANEL[col], f"{what} response; dashed: min and max of {names}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize="small")
    return fig


__all__ = ["plot_load_distribution", "plot_spectra", "plot_stiffness_and_modes",
           "plot_time_response"]

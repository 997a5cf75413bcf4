"""The diagnosis's result: the verdict in words, the evidence, and the data to draw it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.bearing import BearingGeometry
from ..signal.kurtogram import Kurtogram
from ..signal.spectra import Spectrum, welch_spectrum
from ..signal.speed import SpeedProfile
from .bands import FAMILIES, PART, FaultOrders
from .evidence import FamilyEvidence, NormalisedSpectrum
from .settings import DiagnoseSettings

#: the ``fault`` values, in the order of :data:`~spallkit.diagnose.bands.FAMILIES`, and none
FAULTS = tuple(PART[f] for f in FAMILIES) + ("none",)


@dataclass(frozen=True)
class BandChoice:
    """A demodulation band and how it was chosen."""

    band_hz: tuple[float, float]
    method: str


@dataclass(frozen=True)
class EnvelopeView:
    """A squared envelope spectrum on an order axis."""

    order: np.ndarray
    power: np.ndarray
    resolution: float  # order spacing of independent bins (1 / revolutions)
    angular: bool  # computed over shaft angle (order tracked) rather than over time


@dataclass(frozen=True)
class DiagnosisResult:
    """What a record says about its bearing.

    ``fault`` is one of ``"outer race"``, ``"inner race"``, ``"ball"``, ``"cage"`` or
    ``"none"``; ``components`` holds the evidence of each family (``"BPFO"``, ``"BPFI"``,
    ``"BSF"``, ``"FTF"``) in the chosen band; a family is significant when its
    ``p_value`` is below ``false_alarm`` (every test of the diagnosis counted).
    """

    fault: str
    family: str | None
    fault_order: float | None
    fault_frequency_hz: float | None
    significant: tuple[str, ...]
    components: dict[str, FamilyEvidence]
    shaft_speed: SpeedProfile
    nominal_speed_hz: float
    band: BandChoice
    false_alarm: float
    tests: int
    message: str
    channel: str
    sample_rate_hz: float
    duration_s: float
    geometry: BearingGeometry
    orders: FaultOrders
    kurtogram: Kurtogram | None = field(repr=False, default=None)
    envelope: NormalisedSpectrum | None = field(repr=False, default=None)
    angular: bool = False
    spectrum: Spectrum | None = field(repr=False, default=None)
    untested: tuple[str, ...] = ()  # families the record is too short for, and why

    @property
    def detected(self) -> bool:
        return self.fault != "none"

    def to_dict(self) -> dict:
        """The ``--json`` contract (plain Python: floats, lists, dicts, None)."""
        sp = self.shaft_speed
        comps = {}
        for fam, e in self.components.items():
            hz = sp.mean_hz
            comps[fam] = {
                "part": e.part,
                "expected_order": e.expected_order, "expected_hz": e.expected_order * hz,
                "measured_order": e.measured_order, "measured_hz": e.measured_order * hz,
                "significant": fam in self.significant, "p_value": e.p_value,
                "false_alarm_rate": self.false_alarm, "comb_statistic": e.statistic,
                "lines_counted": e.n_lines, "sidebands_counted": e.sidebands,
                "detectable_line_db": e.detectable_db, "mean_line_level_db": e.strength_db(),
                "lines": [ln.to_dict(hz) for ln in e.lines],
            }
        return {
            "fault": self.fault,
            "fault_frequency_hz": self.fault_frequency_hz,
            "fault_order": self.fault_order,
            "shaft_speed_hz": {"mean": sp.mean_hz, "min": sp.min_hz, "max": sp.max_hz,
                               "source": sp.source, "nominal": self.nominal_speed_hz},
            "band_hz": {"low": float(self.band.band_hz[0]), "high": float(self.band.band_hz[1]),
                        "method": self.band.method},
            "order_tracked": self.angular,
            "channel": self.channel,
            "false_alarm_rate": self.false_alarm,
            "tests": self.tests,
            "significant": list(self.significant),
            "untested": list(self.untested),
            "components": comps,
            "message": self.message,
        }

    def plot(self, ax=None, *, orders: bool = True, max_order: float | None = None):
        """The squared envelope spectrum with the fault bands, harmonics and sidebands
        drawn over it and labelled; on ``ax`` or a new Figure. Returns the Axes."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(9, 4)).add_subplot()
        env = self.envelope
        scale = 1.0 if orders else self.shaft_speed.mean_hz
        top = max_order or 1.1 * max(max(ln.expected_order for ln in e.lines)
                                      for e in self.components.values())
        keep = (env.order > 0.05) & (env.order <= top)
        level = 10 * np.log10(env.power[keep] / np.median(env.floor[keep]))
        ax.plot(env.order[keep] * scale, level, color="0.3", lw=0.6)
        colors = {"BPFO": "tab:red", "BPFI": "tab:blue", "BSF": "tab:green",
                  "FTF": "tab:purple"}
        for fam, e in self.components.items():
            strong = fam in self.significant
            for ln in e.lines:
                ax.axvline(ln.expected_order * scale, color=colors[fam],
                           lw=1.2 if strong else 0.6, ls="-" if ln.sideband == 0 else ":",
                           alpha=0.9 if strong else 0.35)
                if strong and ln.sideband == 0:
                    ax.annotate(ln.label, (ln.expected_order * scale, 1), xycoords=(
                        "data", "axes fraction"), rotation=90, va="top", ha="right",
                        fontsize=7, color=colors[fam])
        ax.set_ylim(bottom=-5.0)  # the floor's noise below its median says nothing
        ax.set_xlabel("order [cycles/rev]" if orders else "frequency [Hz]")
        ax.set_ylabel("level above median [dB]")
        ax.set_title(f"squared envelope spectrum, {self.band.band_hz[0]:.0f}-"
                     f"{self.band.band_hz[1]:.0f} Hz: {self.fault}")
        return ax

    def plot_report(self, fig=None):
        """Four panels: spectrum, kurtogram, squared envelope spectrum, speed."""
        if fig is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(11, 8.5), layout="constrained")
        ax = fig.subplots(2, 2)
        s = self.spectrum
        ax[0, 0].semilogy(s.frequency_hz, s.psd, lw=0.6)
        for lim in self.band.band_hz:
            ax[0, 0].axvline(lim, color="tab:red", lw=0.8)
        ax[0, 0].set_xlabel("frequency [Hz]")
        ax[0, 0].set_ylabel("PSD [(m/s^2)^2/Hz]")
        ax[0, 0].set_title("spectrum (Welch), demodulation band in red")
        if self.kurtogram is not None:
            self.kurtogram.plot(ax[0, 1])
        self.plot(ax[1, 0])
        self.shaft_speed.plot(ax[1, 1])
        return fig


def verdict(*, geometry, orders, channel, profile, nominal_hz, band, kurtogram, view,
            spectrum, evidence, tests, settings: DiagnoseSettings, sample_rate_hz,
            duration_s, signal, untested=()) -> DiagnosisResult:
    """Name the fault from the families' evidence and say it in words."""
    alpha = settings.false_alarm
    significant = tuple(sorted((f for f in evidence if evidence[f].p_value < alpha),
                               key=lambda f: evidence[f].p_value))
    # for the report's spectrum panel: de-meaned, so scipy's per-segment detrend is not needed
    welch = welch_spectrum(signal - signal.mean(), sample_rate_hz=sample_rate_hz,
                           resolution_hz=max(sample_rate_hz / 2048, 4.0 / duration_s),
                           detrend=False)
    if significant:
        fam = significant[0]
        e = evidence[fam]
        fault, f_order = PART[fam], e.measured_order
        f_hz = f_order * profile.mean_hz
        msg = (f"{fault} fault: the {_name(fam)} series at {f_hz:.2f} Hz ({f_order:.4f} "
               f"orders of a {profile.mean_hz:.3f} Hz shaft), {e.n_lines} lines averaging "
               f"{e.strength_db():.1f} dB above the envelope floor; p = {format_p(e.p_value)} "
               f"against a false-alarm rate of {alpha:g}")
        if len(significant) > 1:
            others = ", ".join(f"{PART[f]} ({_name(f)}, p = {format_p(evidence[f].p_value)})"
                               for f in significant[1:])
            msg += f"; also significant, and weaker: {others}"
    else:
        fam, fault, f_order, f_hz = None, "none", None, None
        best = min(evidence.values(), key=lambda e: e.p_value)
        msg = (f"no bearing fault: no fault series stands above the envelope floor at a "
               f"false-alarm rate of {alpha:g} (the strongest, {_name(best.family)}, has "
               f"p = {format_p(best.p_value)}); a fault series with lines about "
               f"{min(e.detectable_db for e in evidence.values()):.1f} dB above the "
               "floor would have been detected")
    src = {"tacho": "the tachometer", "signal": "measured in the signal",
           "case": "the case file's nominal (not measured)"}[profile.source]
    msg += f". Shaft speed {profile.mean_hz:.3f} Hz, {src}"
    if profile.max_hz / profile.min_hz - 1 > settings.constant_speed_fraction:
        msg += f" ({profile.min_hz:.2f} to {profile.max_hz:.2f} Hz: order tracked)"
    msg += "."
    if untested:
        msg += " " + "; ".join(untested) + "."
    return DiagnosisResult(
        fault=fault, family=fam, fault_order=f_order, fault_frequency_hz=f_hz,
        significant=significant, components=evidence, shaft_speed=profile,
        nominal_speed_hz=float(nominal_hz), band=band, false_alarm=alpha, tests=tests,
        message=msg, channel=channel, sample_rate_hz=sample_rate_hz, duration_s=duration_s,
        untested=tuple(untested),
        geometry=geometry, orders=orders, kurtogram=kurtogram, envelope=spectrum,
        angular=view.angular, spectrum=welch)


def _name(family: str) -> str:
    return "2xBSF" if family == "BSF" else family


def format_p(p: float) -> str:
    """A p-value as the report and the messages print it."""
    return "< 1e-300" if p == 0 else f"{p:.2g}" if p >= 1e-3 or not math.isfinite(p) \
        else f"{p:.1e}"

"""The lean baseline of envelope diagnosis: what a competent analyst writes with scipy alone.

Squared-envelope analysis (R. B. Randall and J. Antoni, MSSP 25 (2011) 485, Sec. 3): pick
a band (one of a few fixed octave bands from 1 kHz up to 0.4 fs, the most impulsive by the
kurtosis of the band-passed signal: no kurtogram), band-pass it (``scipy.signal.butter`` +
``sosfiltfilt``), square the envelope (``scipy.signal.hilbert``), take its spectrum
(Hann-windowed ``rfft``), and for each fault family (BPFO, BPFI, 2 x BSF, FTF) find the
largest line within ``tolerance`` of each of the first harmonics of its nominal frequency,
against the median of the spectrum around it (the higher harmonics searched near multiples of
the first line found). The family with the largest mean line-to-floor ratio wins if that
exceeds ``threshold_db`` (cage lines with a ball family above it too: ball, as a ball's
strikes are modulated at the cage speed); else "none". No order tracking,
no pre-whitening, no use of the tachometer: the nominal speed is taken as it is.

It is the speed baseline of ``benchmarks/bench_diagnose.py`` and a reference accuracy. Its
two numbers, ``tolerance`` (3 %: the case file's speed may be 2 % off) and
``threshold_db``, were set on the tuning stream only.

    from benchmarks.diagnose_baseline import diagnose_baseline
    res = diagnose_baseline(x, fs, {"outer race": 3.245, ...}, shaft_speed_hz=25.0)
    res.fault, res.fault_frequency_hz
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.signal
import scipy.stats

FAMILIES = ("outer race", "inner race", "ball", "cage")
#: mean line-to-floor ratio (dB) over the harmonics that calls a fault (set on the tuning
#: stream: the healthy records' best family scores below it)
THRESHOLD_DB = 9.0
#: half-width of the search around each harmonic, relative (the nominal speed may be 2 % off)
TOLERANCE = 0.03
HARMONICS = 3


@dataclass(frozen=True)
class BaselineResult:
    """The baseline's verdict: ``fault`` (a family or "none"), the frequency of its first
    harmonic's line in Hz (None for "none"), the band used and each family's score (dB)."""

    fault: str
    fault_frequency_hz: float | None
    band_hz: tuple[float, float]
    scores_db: dict[str, float] = field(default_factory=dict)


def candidate_bands(sample_rate_hz: float) -> list[tuple[float, float]]:
    """Octave bands from 1 kHz, and half-octave-shifted ones, up to 0.4 fs."""
    top = 0.4 * sample_rate_hz
    bands = []
    for start in (1000.0, 1000.0 * 2 ** 0.5):
        low = start
        while 2.0 * low <= top:
            bands.append((low, 2.0 * low))
            low *= 2.0
    return bands or [(0.1 * sample_rate_hz, top)]


def _bandpass(x, fs, band):
    sos = scipy.signal.butter(4, band, btype="band", fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


def diagnose_baseline(x: np.ndarray, sample_rate_hz: float, orders: dict[str, float],
                      shaft_speed_hz: float, *, band_hz: tuple[float, float] | None = None,
                      tolerance: float = TOLERANCE, harmonics: int = HARMONICS,
                      threshold_db: float = THRESHOLD_DB) -> BaselineResult:
    """Envelope diagnosis of one acceleration channel ``x`` (n,).

    ``orders`` maps each family of :data:`FAMILIES` to its fault frequency per shaft Hz;
    ``shaft_speed_hz`` is the nominal speed; ``band_hz`` fixes the band (else the most
    impulsive of :func:`candidate_bands`).
    """
    fs = float(sample_rate_hz)
    x = np.asarray(x, dtype=float) - np.mean(x)
    if band_hz is None:
        bands = candidate_bands(fs)
        filtered = [_bandpass(x, fs, b) for b in bands]
        best = int(np.argmax([scipy.stats.kurtosis(y) for y in filtered]))
        band_hz, xf = bands[best], filtered[best]
    else:
        xf = _bandpass(x, fs, band_hz)
    env = np.abs(scipy.signal.hilbert(xf)) ** 2
    env -= env.mean()
    spec = np.abs(np.fft.rfft(env * scipy.signal.get_window("hann", env.size))) ** 2
    df = fs / env.size

    scores, lines = {}, {}
    for family in FAMILIES:
        f0 = orders[family] * shaft_speed_hz
        ratios, line = [], None
        for h in range(1, harmonics + 1):
            # the first harmonic within the tolerance of the nominal; the others within
            # 0.5 % (and 2 lines) of h times the first one found
            centre, half = (f0, tolerance * f0) if h == 1 else (h * line, 0.005 * h * line)
            half = max(half, 2.0 * df)
            lo, hi = int((centre - half) / df), int(np.ceil((centre + half) / df))
            if hi + 1 >= spec.size or lo < 1:
                break
            k = lo + int(np.argmax(spec[lo:hi + 1]))
            # the floor: the median over +-5 search half-widths (at least 20 lines) around
            wide = max(20, 5 * (hi - lo))
            floor = np.median(spec[max(1, k - wide):k + wide + 1])
            ratios.append(10.0 * np.log10(spec[k] / max(floor, 1e-300)))
            if h == 1:
                # sub-bin frequency: vertex of a parabola through the log line and neighbours
                a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
                shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
                line = (k + shift) * df
        lines[family] = line
        scores[family] = float(np.mean(ratios)) if ratios else -np.inf
    winner = max(scores, key=scores.get)
    # a ball's strikes are modulated at the cage speed, so cage lines come with a ball fault;
    # a cage fault alone shows no 2 x BSF line
    if winner == "cage" and scores["ball"] >= threshold_db:
        winner = "ball"
    if scores[winner] < threshold_db:
        return BaselineResult("none", None, tuple(band_hz), scores)
    return BaselineResult(winner, float(lines[winner]), tuple(band_hz), scores)

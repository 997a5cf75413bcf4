"""The diagnosis of one record: which part of the bearing is failing, at what speed.

The accepted procedure (Randall & Antoni, MSSP 25 (2011) 485, Sec. 5 and Fig. 26):

1. the shaft speed: from a tachometer channel, else tracked in the signal (a ridge that
   follows the shaft harmonics near the nominal speed), else the case file's nominal;
2. cepstral pre-whitening (Borghesani et al., MSSP 36 (2013) 370), which removes the
   discrete components (shaft, gear mesh) and the transfer path's colour at once, and
   works at variable speed;
3. the demodulation band by the fast kurtogram of the whitened signal (Antoni, MSSP 21
   (2007) 108), beside the whole whitened band (a record's non-periodic transients can win
   the kurtogram; both are tried, and the false-alarm rate pays for the two);
4. the squared envelope of the band (frequency-domain method) and its spectrum, over
   shaft angle where the speed varies (order tracking: angular resampling of the envelope);
5. the fault families' combs (:mod:`spallkit.diagnose.evidence`), and the verdict.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.fft

from ..errors import SignalError
from ..model.bearing import Bearing, BearingGeometry
from ..signal.cepstrum import cepstral_prewhiten
from ..signal.envelope import band_squared_envelope
from ..signal.kurtogram import fast_kurtogram
from ..signal.order import angular_resample, tacho_pulses
from ..signal.spectra import envelope_spectrum
from ..signal.speed import SpeedProfile, track_speed
from .bands import FAMILIES, family_lines, fault_orders
from .evidence import comb_evidence, normalise
from .result import BandChoice, DiagnosisResult, EnvelopeView, verdict
from .settings import DEFAULT_SETTINGS, DiagnoseSettings


def diagnose(signal, bearing: BearingGeometry | Bearing, *, shaft_speed_hz: float,
             pulses_per_rev: int | None = None, channel: str | None = None,
             families: tuple[str, ...] = FAMILIES,
             settings: DiagnoseSettings = DEFAULT_SETTINGS) -> DiagnosisResult:
    """Which part of a bearing is failing, from one vibration record.

    Parameters
    ----------
    signal : spallkit.Signal
        The record (m/s^2); its ``tacho`` channel, if present and ``pulses_per_rev`` is
        given, sets the speed.
    bearing : BearingGeometry or Bearing
        The geometry (ball count, ball and pitch diameters, contact angle).
    shaft_speed_hz : float
        The nominal shaft speed; the true one may differ by a few percent.
    pulses_per_rev : int, optional
        Tachometer pulses per shaft revolution (use the tacho channel).
    channel : {"ax", "ay"}, optional
        The channel to analyse; default ``ay`` where present, else ``ax``.
    families : tuple of str
        The families tested (default all four); leaving out ``"FTF"`` lets a record
        shorter than ten cage revolutions be diagnosed for the others.
    settings : DiagnoseSettings

    Returns
    -------
    DiagnosisResult
        ``fault`` is ``"outer race"``, ``"inner race"``, ``"ball"``, ``"cage"`` or
        ``"none"``, with the evidence of every family and the false-alarm rate.

    Raises
    ------
    SignalError
        A record too short for the lowest fault order, a sample rate below the fault
        band, non-finite or constant samples, a tachometer channel without pulses.

    Examples
    --------
    An MFPT-like rig with an outer-race fault, running 1 % below its nominal speed, the
    bearing's impacts at 0 dB SNR among shaft and gear tones:

    >>> import numpy as np
    >>> from spallkit.testing import GEOMETRIES, textbook_record
    >>> rec = textbook_record(np.random.default_rng(11), fault="outer race",
    ...                       sample_rate_hz=20000.0, duration_s=2.0, shaft_speed_hz=24.75,
    ...                       geometry=GEOMETRIES["mfpt_nice"], snr_db=0.0)
    >>> r = diagnose(rec.to_signal(), rec.truth.geometry, shaft_speed_hz=25.0)
    >>> r.fault, r.shaft_speed.source
    ('outer race', 'signal')
    >>> bool(abs(r.fault_frequency_hz / rec.truth.fault_frequency_hz - 1) < 5e-3)
    True
    """
    geometry = bearing.geometry if isinstance(bearing, Bearing) else bearing
    st = settings
    if not (math.isfinite(shaft_speed_hz) and shaft_speed_hz > 0):
        raise SignalError(f"shaft speed {shaft_speed_hz!r} Hz: give a positive speed")
    x, which = _channel(signal, channel)
    _check_record(x)
    fs = float(signal.sample_rate_hz)
    orders = fault_orders(geometry)
    duration = x.size / fs
    unknown = set(families) - set(FAMILIES)
    if unknown or not families:
        raise ValueError(f"families {sorted(unknown) or '()'}: use some of {FAMILIES}")
    families = tuple(f for f in FAMILIES if f in families)
    families, untested = _testable(x, fs, duration, orders, families, shaft_speed_hz, st)

    profile = _speed(signal, x, fs, shaft_speed_hz, pulses_per_rev, orders, st)
    measured = profile.source != "case"
    tolerance = st.slip_fraction + (0.0 if measured else st.case_speed_tolerance)
    band_top = st.nyquist_fraction * fs
    # fewer harmonics where the rate leaves no room for five (down to three)
    for harmonics in range(st.harmonics, 2, -1):
        st = replace(st, harmonics=harmonics)
        top_order = _top_order(orders, families, st) * (1 + tolerance)
        top_hz = top_order * profile.max_hz
        need_width = st.band_width_factor * top_hz
        if band_top - st.band_low_fraction * top_hz >= need_width:
            break
    else:
        raise SignalError(
            f"the sample rate {fs:.6g} Hz is too low for the fault bands: the envelope "
            f"lines reach {top_hz:.4g} Hz and need a demodulation band {need_width:.4g} Hz "
            f"wide above them, below {band_top:.4g} Hz; record at >= "
            f"{(top_hz + need_width) / st.nyquist_fraction:.4g} Hz")

    white = cepstral_prewhiten(x - x.mean())
    # bands may reach below the highest comb line: pre-whitened, the shaft and gear lines
    # there are no stronger than the noise, and a low resonance is often the one excited
    band_low = st.band_low_fraction * top_hz
    kg, kg_bands = _kurtogram(white, fs, low_hz=band_low, high_hz=band_top,
                              min_width_hz=need_width, st=st)
    bands = [BandChoice(b[:2], "fast kurtogram of the cepstrally pre-whitened signal "
                        f"(Antoni 2007): kurtosis {b[2]:.2f}, the {_nth(i)} band")
             for i, b in enumerate(kg_bands)]
    bands.append(BandChoice((band_low, band_top), "the whole band of the cepstrally "
                            "pre-whitened signal (Borghesani et al. 2013)"))
    spectrum = scipy.fft.rfft(white)
    n_models = {f: 2 if orders.sideband_spacing(f) > 0 and st.sidebands > 0 else 1
                for f in families}
    tests = len(bands) * sum(n_models.values())
    results = []
    for band in bands:
        env, env_rate = band_squared_envelope(spectrum, x.size, fs, band.band_hz,
                                              max_frequency_hz=top_hz * 1.25)
        # winsorised: a non-periodic transient's few huge samples would otherwise spread
        # over the whole envelope spectrum and bury the lines; a clipped impact train is
        # still periodic (Huber, Robust Statistics (1981), Sec. 1.2)
        env = np.minimum(env, st.envelope_clip * np.median(env))
        view = _envelope_view(env, env_rate, profile, 1.1 * top_order, st)
        spec = normalise(view.order, view.power, resolution=view.resolution,
                         window_orders=max(st.floor_window_orders,
                                           st.floor_window_bins * view.resolution))
        evidence = _band_evidence(spec, orders, families, n_models, tolerance=tolerance,
                                  mask=st.shaft_mask_bins if measured else None,
                                  tests=tests, st=st)
        results.append((band, view, spec, evidence))
    # the band whose strongest family is most significant (every band's tests counted)
    band, view, spec, evidence = min(results, key=lambda r: min(
        e.p_value for e in r[3].values()))
    return verdict(geometry=geometry, orders=orders, channel=which, profile=profile,
                   untested=untested,
                   nominal_hz=shaft_speed_hz, band=band, kurtogram=kg, view=view,
                   spectrum=spec, evidence=evidence, tests=tests, settings=st,
                   sample_rate_hz=fs, duration_s=duration, signal=x)


def _nth(i: int) -> str:
    return ("best", "second", "third", "fourth", "fifth")[i] if i < 5 else f"{i + 1}th"


def _kurtogram(white, fs, *, low_hz, high_hz, min_width_hz, st):
    """The fast kurtogram and its ``st.kurtogram_bands`` best bands ``(low, high,
    kurtosis)`` that do not overlap, each cut to ``[low_hz, high_hz]`` and at least
    ``min_width_hz`` wide there (fewer, or none, where fewer fit).

    The kurtosis of each band is the median over ``st.kurtogram_segments`` consecutive
    parts of the record: a fault's impacts recur in every part, a non-periodic transient
    (a knock, a sensor glitch) sits in one or two, and on the whole record it would win
    the kurtogram. More than one band is kept for the same reason."""
    nyq = 0.5 * fs
    n_seg = max(1, min(st.kurtogram_segments, white.size // 4096))
    part = white.size // n_seg
    deepest = int(math.log2(part)) - 7
    level = max(1, min(st.kurtogram_levels, deepest,
                       int(math.floor(math.log2(nyq / min_width_hz))) + 1))
    try:
        kgs = [fast_kurtogram(white[i * part:(i + 1) * part], fs, max_level=level)
               for i in range(n_seg)]
    except ValueError:
        return None, []
    kurt = np.median([k.kurtosis for k in kgs], axis=0)
    best = np.unravel_index(np.nanargmax(kurt), kurt.shape)
    width = nyq / round(2 ** kgs[0].levels[best[0]])
    kg = replace(kgs[0], kurtosis=kurt, band_hz=(best[1] * width, (best[1] + 1) * width),
                 center_hz=(best[1] + 0.5) * width, bandwidth_hz=width,
                 level=float(kgs[0].levels[best[0]]), max_kurtosis=float(kurt[best]))
    cells = []
    for row, lev in enumerate(kg.levels):
        nb = int(round(2 ** lev))
        width = nyq / nb
        for b in range(nb):
            lo, hi = max(b * width, low_hz), min((b + 1) * width, high_hz)
            if hi - lo >= min_width_hz:
                cells.append((float(kurt[row, b]), lo, hi))
    chosen = []
    for k, lo, hi in sorted(cells, reverse=True):
        if len(chosen) == st.kurtogram_bands:
            break
        if all(hi <= c[0] or lo >= c[1] for c in chosen):
            chosen.append((lo, hi, k))
    return kg, chosen


def _testable(x, fs, duration, orders, families, nominal_hz, st):
    """The families a record is long enough for (``st.min_revolutions`` cycles of the
    fundamental), and a note on those left out; a record too short for all is refused."""
    keep, left = [], []
    for fam in families:
        f = orders.fundamental(fam) * nominal_hz
        (keep if duration * f >= st.min_revolutions else left).append((fam, f))
    if not keep:
        fam, f = min(left, key=lambda v: v[1])
        need = st.min_revolutions / min(v[1] for v in left)
        raise SignalError(
            f"the record lasts {duration:.3g} s, too short for the lowest fault order "
            f"({fam}, {f:.3g} Hz at the nominal speed): record at least {need:.3g} s")
    note = tuple(f"{fam} not tested: the record holds {duration * f:.1f} of its cycles, "
                 f"fewer than {st.min_revolutions:g}" for fam, f in left)
    return tuple(f for f, _ in keep), note


def _band_evidence(spec, orders, families, n_models, *, tolerance, mask, tests, st
                   ) -> dict:
    """Every family's comb in one envelope spectrum, the weaker ones explained away."""

    def test(fam, exclude=None):
        harm = st.cage_harmonics if fam == "FTF" else st.harmonics
        tried = [comb_evidence(spec, orders, fam, harmonics=harm, sidebands=sb,
                               tolerance=tolerance, shaft_mask_bins=mask, tests=tests,
                               false_alarm=st.false_alarm, exclude_orders=exclude)
                 for sb in ((0, st.sidebands) if n_models[fam] == 2 else (0,))]
        return min(tried, key=lambda e: e.p_value)

    evidence = {fam: test(fam) for fam in families}
    # explaining away: each significant family is judged again without the lines that
    # the other significant ones account for (BPFI can sit near 1.5 BPFO, with its even
    # harmonics on BPFO's; a ball fault's envelope carries the cage's harmonics, its
    # modulation); a family explained whole by another is not reported on its own
    strong = [f for f, e in evidence.items() if e.p_value < st.false_alarm]
    if len(strong) > 1:
        lines = {f: _explained_orders(spec, evidence[f], orders) for f in strong}
        again = {f: test(f, np.concatenate([lines[g] for g in strong if g != f]))
                 for f in strong}
        if any(e.p_value < st.false_alarm for e in again.values()):
            evidence.update(again)
        else:  # they explain each other: the strongest alone stands
            top = min(strong, key=lambda f: evidence[f].p_value)
            evidence.update({f: e for f, e in again.items() if f != top})
    return evidence


def _explained_orders(spec, e, orders) -> np.ndarray:
    """The orders a family's fault accounts for in the envelope spectrum: its harmonics,
    their first two sidebands, and the modulation itself (the shaft's harmonics for the
    inner race, the cage's for a ball)."""
    top = spec.order[-1]
    h = e.measured_order * np.arange(1, int(top / e.measured_order) + 1)
    ds = orders.sideband_spacing(e.family) * e.ratio
    if ds <= 0:
        return h
    return np.concatenate([h, h + ds, h - ds, h + 2 * ds, h - 2 * ds,
                           ds * np.arange(1, int(top / ds) + 1)])


def _channel(signal, channel: str | None) -> tuple[np.ndarray, str]:
    if channel is None:
        channel = "ay" if signal.ay is not None else "ax"
    if channel not in ("ax", "ay"):
        raise SignalError(f"unknown channel {channel!r}: give ax or ay")
    x = signal.ay if channel == "ay" else signal.ax
    if x is None:
        raise SignalError(f"the record has no channel {channel}; it has "
                          + ", ".join(c for c in ("ax", "ay") if getattr(signal, c) is not None))
    return np.asarray(x, dtype=float), channel


def _top_order(orders, families, st: DiagnoseSettings) -> float:
    """The highest line of the families' combs, in orders."""
    return max(family_lines(orders, f, harmonics=st.cage_harmonics if f == "FTF"
                            else st.harmonics, sidebands=st.sidebands)[2].max()
               for f in families)


def _check_record(x) -> None:
    if x.size < 256:
        raise SignalError(f"the record has {x.size} samples; diagnosis needs at least 256")
    if not np.all(np.isfinite(x)):
        raise SignalError("the record holds NaN or infinite samples; remove them or export "
                          "the record again")
    scale = float(np.max(np.abs(x)))
    if scale == 0.0 or float(np.ptp(x)) <= 1e-12 * scale:
        raise SignalError("the record is constant: no vibration to diagnose")
    if scale > 1e150:
        raise SignalError(f"samples reach {scale:.3g}: not an acceleration in m/s^2; check "
                          "the unit (--calibration)")


def _speed(signal, x, fs, nominal_hz, pulses_per_rev, orders, st) -> SpeedProfile:
    """The speed profile: from the tachometer; else from the shaft's lines in the signal,
    tracked (:func:`~spallkit.signal.speed.track_speed`) or steady, whichever makes them
    the sharper once resampled by it (a track wanders where the speed is steady and the
    lines are weak); else, where neither shows a shaft line, the case's nominal."""
    if signal.tacho is not None and pulses_per_rev is not None:
        try:
            return tacho_pulses(np.asarray(signal.tacho, float), fs,
                                pulses_per_rev=int(pulses_per_rev)).speed_profile()
        except ValueError as exc:
            raise SignalError(f"tachometer channel: {exc}") from None
    duration = x.size / fs
    n = 2
    nominal = SpeedProfile(np.linspace(0.0, duration, n), np.full(n, float(nominal_hz)),
                           "case")
    if duration * nominal_hz < st.min_speed_revolutions:
        return nominal
    low, rate = _low_passed(x, fs, _SHAFT_ORDERS * 1.25 * nominal_hz)
    steady = _steady_speed(low, rate, nominal_hz, duration)
    sharp, best = _sharpness(low, rate, steady), steady
    try:
        tracked = track_speed(low, rate, nominal_hz=nominal_hz, orders=(1.0, 2.0, 3.0))
    except ValueError:
        tracked = None
    if tracked is not None:
        # a varying speed must earn its place: it must sharpen the lines clearly
        sharp_t = _sharpness(low, rate, tracked)
        if sharp_t > sharp + st.speed_choice_db:
            sharp, best = sharp_t, tracked
    if sharp < st.speed_check_db:
        return nominal
    if abs(best.mean_hz / nominal_hz - 1.0) > st.case_speed_tolerance and (
            sharp < max(st.far_speed_check_db,
                        _sharpness(low, rate, nominal) + st.far_speed_db)):
        return nominal
    return best


_SHAFT_ORDERS = 8  # the shaft's lines are looked for up to this order


def _low_passed(x, fs, top_hz):
    """``x`` band-limited to ``top_hz`` and resampled at about three times that (an ideal
    low-pass by the FFT): the shaft's lines alone, cheap to resample and search."""
    spec = scipy.fft.rfft(x - x.mean())
    cut = int(top_hz * x.size / fs)
    if not 0 < cut < spec.size // 2:
        return x - x.mean(), fs
    n = scipy.fft.next_fast_len(3 * cut)
    return scipy.fft.irfft(spec[:cut + 1], n=n) * (n / x.size), fs * n / x.size


def _steady_speed(low, rate, nominal_hz, duration) -> SpeedProfile:
    """A constant speed: the one whose first three harmonics carry the most power within
    10 % of the nominal (zero-padded spectrum, read at each candidate's harmonics)."""
    pad = 8
    p = np.abs(scipy.fft.rfft(low, n=pad * low.size)) ** 2
    df = rate / (pad * low.size)
    cand = nominal_hz * np.linspace(0.9, 1.1, 2001)
    score = sum(np.interp(k * cand / df, np.arange(p.size), p) for k in (1.0, 2.0, 3.0))
    f = float(cand[int(np.argmax(score))])
    return SpeedProfile(np.array([0.0, duration]), np.array([f, f]), "signal")


def _sharpness(low, rate, profile: SpeedProfile) -> float:
    """How far (dB) the shaft's own line and its strongest harmonic (of the next five) both
    stand above their neighbourhoods in the order spectrum of the record resampled at this
    speed (a ridge tracked through noise, or a wrong speed, smears them)."""
    spr = 2 * _SHAFT_ORDERS
    t = np.arange(low.size) / rate
    xa, _ = angular_resample(low, rate, profile.revolutions_at(t), samples_per_rev=spr)
    es = envelope_spectrum(xa, spr, padding=1)
    order, p = es.frequency_hz, es.psd
    step = order[1]
    ratios = []
    for k in range(1, _SHAFT_ORDERS - 1):
        near = np.abs(order - k)
        # each line against its own neighbourhood (coloured noise has no one floor)
        floor = np.median(p[(near > 3 * step) & (near <= 0.5)])
        ratios.append(p[near <= 1.5 * step].max() / max(floor, 1e-300))
    # the running speed itself and one more harmonic: a shaft shows several, led by its
    # own (unbalance), while other lines (a ball pass, a mesh) could be taken for some
    # harmonic of some speed
    return 10 * math.log10(min(ratios[0], sorted(ratios[1:])[-1]))


def _envelope_view(env, rate, profile: SpeedProfile, env_top_order: float,
                   st: DiagnoseSettings) -> EnvelopeView:
    """The squared envelope's spectrum on an order axis, over time or over shaft angle."""
    duration = env.size / rate
    spread = profile.max_hz / profile.min_hz - 1.0
    if spread <= st.constant_speed_fraction:
        mean = profile.mean_hz
        es = envelope_spectrum(env, rate, padding=st.zero_padding)
        return EnvelopeView(es.frequency_hz / mean, es.psd, 1.0 / (duration * mean),
                            angular=False)
    t = np.arange(env.size) / rate
    revs = profile.revolutions_at(t)
    # the resampler passes orders below 0.4 spr min/max whole (its anti-aliasing filter)
    top = env_top_order * profile.max_hz / profile.min_hz / 0.4
    spr = int(2 ** math.ceil(math.log2(max(top, 8.0))))
    ea, grid = angular_resample(env, rate, revs, samples_per_rev=spr)
    es = envelope_spectrum(ea, spr, padding=st.zero_padding)
    return EnvelopeView(es.frequency_hz, es.psd, 1.0 / (grid[-1] - grid[0]), angular=True)

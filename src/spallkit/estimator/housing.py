"""The housing's transfer path fitted with the defect, on the defective record alone.

Without a healthy baseline (:mod:`spallkit.calibration.transfer` fits the path on one),
the record is all there is. Its spectra are the outer ring's seen through the housing,
``S_meas(f) = |T(f)|^2 S_ring(f)`` (:class:`~spallkit.model.transfer.TransferPath`), and
``S_ring`` is what a candidate's synthesis predicts. So, where a self-calibrated search
without a path reproduces the record poorly, the path is fitted jointly with its best
candidates and the assembly's frequency scale (analysis by synthesis, as the scale is
fitted with each candidate), and the search is run again through the best path
(:func:`housing_for`; the caller, :func:`~spallkit.estimator.estimate.estimate_defect`,
says so in the answer).

The fit (:func:`fit_housing`) works on the mode-band Welch spectra of both channels,
where a linear filter acts as ``|T|^2`` (blurred by the analysis window:
:func:`blurred_power`), with the roughness background seen through the same path. One
``T`` serves both channels: a housing colours them alike, where a candidate's mode
frequencies move ``x`` against ``y``. It is a forward selection of lightly damped modes
(R. Pintelon and J. Schoukens, *System Identification: A Frequency Domain Approach*, 2nd
ed., Wiley-IEEE, 2012, ch. 7, on the frequency-domain fit of a structure's poles; the
model order by the drop of the residual, as in :mod:`spallkit.calibration.transfer`):
each new mode starts at the best point of a grid of frequencies, gains and assembly
scales, the best few starts are refined with all modes together (bounded quasi-Newton,
``scipy.optimize.minimize``), and a mode is kept only where it lowers the score by
``housing_min_gain`` of what is left of it. Damping ratios are bounded by
``housing_max_damping``: a structure's modes, not the heavily damped bearing modes that a
free filter could otherwise re-shape. Each candidate's fit is then checked on all its
features (mode bands and ring-downs) through the exact filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize
from scipy.special import wofz

from ..model.transfer import TransferPath
from .compare import Features, compare, compare_many
from .forward import ForwardModel
from .search import Candidate, SearchContext
from .settings import EstimatorSettings


@dataclass(frozen=True)
class HousingFit:
    """A transfer path fitted with one candidate: the path (None: no mode kept), the
    assembly's frequency scale fitted with it, and the candidate's score with the path
    and without it (at the candidate's own scale)."""

    path: TransferPath | None
    scale: float
    score: float
    score_without: float


def blurred_power(path: TransferPath, frequency_hz: np.ndarray, duration_s: float
                  ) -> np.ndarray:
    """``|T|^2`` as a spectrum of Hann-windowed segments of ``duration_s`` sees it.

    Such a spectrum is the true one convolved with the window's power kernel, whose main
    lobe is close to a Gaussian of half-width at half power 0.72 / ``duration_s`` (the
    Hann window's 3 dB bandwidth of 1.44 bins; F. J. Harris, Proc. IEEE 66 (1978) 51,
    Table 1). Near a lightly damped mode, ``H ~ -(f_k / 2) / (x - i gamma)`` with
    ``x = f - f_k`` and ``gamma = zeta f_k``, so ``|d + g H|^2`` is the direct term, a
    dispersive line ``x / (x^2 + gamma^2)`` (the cross term) and a Lorentzian (the
    peak). A Gaussian blurs the last two into the imaginary and real parts of the
    Faddeeva function (the Voigt profile and its dispersive twin;
    ``scipy.special.wofz``), so each mode's two near-resonance terms are replaced by
    their blurred forms; far from the mode the two agree, and the cross terms between
    modes are left as they are."""
    f = np.asarray(frequency_hz, dtype=float)
    p = path.power(f)
    if not math.isfinite(duration_s):
        return p
    sigma = _HANN_HALF_WIDTH / duration_s / math.sqrt(2 * math.log(2))
    d = path.direct_gain
    for fk, zk, gk in zip(path.frequency_hz, path.damping_ratio, path.gain, strict=True):
        gamma = zk * fk
        x = f - fk
        w = wofz((x + 1j * gamma) / (sigma * math.sqrt(2))) * (
            math.pi / (sigma * math.sqrt(2 * math.pi)))
        lorentz = 1 / (x * x + gamma * gamma)
        p = p + (-d * gk * fk) * (w.imag - x * lorentz) + (gk * fk / 2) ** 2 * (
            w.real / gamma - lorentz)
    return np.maximum(p, _FLOOR * d * d)


_HANN_HALF_WIDTH = 0.72  # bins: the Hann window's 3 dB half-bandwidth
_FLOOR = 1e-6  # of the direct term's power: a blurred spectrum stays positive


def seen_through(features: Features, path: TransferPath) -> Features:
    """The spectral features of the outer ring seen through ``path``: each power spectrum
    times ``|T(f)|^2``, blurred by its own analysis window (:func:`blurred_power`: the
    mode-band PSD's segments are as long as its bin spacing's inverse, the ring-down
    spectra's as ``window_s``); the timing stays, and the outer ring's own spectra are
    kept as the result's ``ring`` (what a later warp moves: ``Features.warped``)."""
    psd = [None if b is None else (b[0], b[1] * blurred_power(path, b[0], _segment_s(b[0])))
           for b in features.band_psd]
    fe = features.event_freq_hz
    power = None if fe is None else blurred_power(path, fe, features.window_s)
    entry = [None if s is None else s * power for s in features.entry_spec]
    exit_ = [None if s is None else s * power for s in features.exit_spec]
    return replace(features, band_psd=psd, entry_spec=entry, exit_spec=exit_,
                   ring=features if features.ring is None else features.ring)


def background_through(meas: Features, background: dict | None, path: TransferPath
                       ) -> dict | None:
    """The roughness background (on the measured grids) seen through ``path``, blurred
    by each grid's analysis window as :func:`seen_through` blurs a candidate's spectra."""
    if background is None:
        return None
    fe = meas.event_freq_hz
    out = {}
    for ch, (band, events) in background.items():
        fb = meas.band_psd[ch][0]
        out[ch] = (band * blurred_power(path, fb, _segment_s(fb)),
                   events if fe is None else events * blurred_power(path, fe,
                                                                    meas.window_s))
    return out


def _segment_s(frequency_hz: np.ndarray) -> float:
    """The Welch segment length of a spectrum on this grid: the inverse of its spacing."""
    return 1.0 / float(frequency_hz[1] - frequency_hz[0]) if frequency_hz.size > 1 else (
        math.inf)


def _at_bound(x: np.ndarray, settings: EstimatorSettings) -> bool:
    """Whether a mode's damping ended at a bound of ``x = [log scale, (log f, log zeta,
    log g) per mode]``: a mode that would be damped more than a structure's re-shapes
    the bearing's own band, one damped less is a line; neither is a housing mode."""
    z = np.asarray(x[1:]).reshape(-1, 3)[:, 1]
    return bool(np.any(z >= math.log(settings.housing_max_damping) - _AT_BOUND)
                or np.any(z <= math.log(settings.housing_min_damping) + _AT_BOUND))


_AT_BOUND = 0.01  # in log damping: 1 %


def _path(x: np.ndarray) -> TransferPath:
    return TransferPath.from_log_modes(x, method="fitted with the defect to the record's "
                                       "mode-band spectra (spallkit.estimator.housing)")


def fit_housing(meas: Features, features: Features, backgrounds, scale: float,
                band_hz: tuple[float, float], *, settings: EstimatorSettings,
                start: TransferPath | None = None) -> HousingFit:
    """Fit up to ``settings.housing_max_modes`` housing modes to the record, with one
    candidate, and the assembly's frequency scale with them.

    Parameters
    ----------
    meas : Features
        The record's features.
    features : Features
        The candidate's synthetic features (the nominal assembly's, without a path).
    backgrounds : callable or None
        ``scale -> background`` on the measured grids (``ForwardModel.background``), or
        None to fit without one.
    scale : float
        The frequency scale that the candidate's search without a path found.
    band_hz : (low, high)
        The analysis band, Hz; modes may lie ``housing_band_margin`` outside it.
    settings : EstimatorSettings
        ``housing_*``: the number of modes, the bounds, the start grids and the gain a
        mode must bring; ``frequency_scale_range``: the scale's bounds.
    start : TransferPath, optional
        Refine these modes (with the scale) instead of selecting modes anew: another
        candidate's housing, the start of this one's.

    Returns
    -------
    HousingFit

    Notes
    -----
    The fit is on the mode-band PSDs alone. They are Welch spectra of the whole record,
    on which a linear filter acts as ``|T|^2`` exactly (up to the window's blur); the
    ring-down spectra are windows of a few ms after each event, shorter than a lightly
    damped housing mode rings, so a product with ``|T|^2`` would misplace its modes
    (:func:`housing_for` scores them through the exact filter).

    The scale and a housing mode can trade off (both move the spectra's peaks), so each
    new mode is started from a grid of frequencies, gains and scales over the whole
    range, and all are then refined together; the background is held at the start's
    scale during a refinement (its level is free and its shape smooth).
    """
    st = settings
    # the fit is on the mode-band PSDs alone (see the notes)
    band_only = {"entry_spec": [None, None], "exit_spec": [None, None],
                 "event_freq_hz": None}  # nor the ring-down grid's blur, at each step
    meas, features = replace(meas, **band_only), replace(features, **band_only)
    # a mode just outside the band still shapes it with its skirt
    lo, hi = band_hz[0] / st.housing_band_margin, band_hz[1] * st.housing_band_margin
    r = st.frequency_scale_range
    bgs: dict = {}

    def background(a: float):
        if backgrounds is None:
            return None
        if a not in bgs:
            bgs[a] = backgrounds(a)
        return bgs[a]

    def score(x, bg) -> float:
        warped = features.warped(float(math.exp(x[0])))
        if x.size == 1:
            return compare(meas, warped, bg)[0]
        path = _path(x[1:])
        return compare(meas, seen_through(warped, path),
                       background_through(meas, bg, path))[0]

    mode_bounds = [(math.log(lo), math.log(hi)),
                   (math.log(st.housing_min_damping), math.log(st.housing_max_damping)),
                   (math.log(st.housing_min_gain_factor), math.log(st.housing_max_gain_factor))]
    x = np.array([math.log(scale)])
    bg_now = background(scale)
    without = current = score(x, bg_now)
    if start is not None:
        x0 = np.concatenate([x, np.log(np.column_stack([
            np.clip(start.frequency_hz, lo, hi), start.damping_ratio, start.gain])).ravel()])
        bounds = [(-math.log(r), math.log(r))] + mode_bounds * start.n_modes
        res = minimize(score, x0, args=(bg_now,), method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": st.housing_max_iterations})
        if res.fun < current and not _at_bound(res.x, st):
            return HousingFit(_path(res.x[1:]), float(math.exp(res.x[0])), float(res.fun),
                              without)
        return HousingFit(None, scale, current, without)
    freqs = np.geomspace(lo, hi, st.housing_start_points)
    # the first mode may move the scale far (a housing peak taken for a bearing mode):
    # it starts from the whole range; later ones from where the fit is
    scales = sorted({scale, *np.geomspace(1 / r, r, st.housing_start_scales).tolist()})
    for _ in range(st.housing_max_modes):
        starts = []  # the best start of the grid at each scale: (score, x0, background)
        for a in (scales if x.size == 1 else [float(math.exp(x[0]))]):
            bg = background(a)
            warped = features.warped(a)
            grid = [np.concatenate([[math.log(a)], x[1:], [
                math.log(f), math.log(st.housing_start_damping), math.log(g)]])
                for f in freqs for g in st.housing_start_gains]
            paths = [_path(x0[1:]) for x0 in grid]
            # one batched fit for the whole grid (compare_many's kernel)
            trials = compare_many(meas, [seen_through(warped, p) for p in paths],
                                  [background_through(meas, bg, p) for p in paths])
            values = [v for v, _ in trials]
            k = int(np.argmin(values))
            starts.append((values[k], grid[k], bg))
        # a housing peak can pass for a bearing mode at another scale: the best few
        # scales are refined, not only the best start
        starts = sorted(starts, key=lambda t: t[0])[:st.housing_refined_starts]
        best = None
        for _, x0, bg in starts:
            bounds = [(-math.log(r), math.log(r))] + mode_bounds * ((x0.size - 1) // 3)
            res = minimize(score, x0, args=(bg,), method="L-BFGS-B", bounds=bounds,
                           options={"maxiter": st.housing_max_iterations})
            if best is None or res.fun < best[0].fun:
                best = (res, bg)
        res, bg = best
        if not current - res.fun > st.housing_min_gain * current or _at_bound(res.x, st):
            break
        x, current, bg_now = res.x, float(res.fun), bg
    return HousingFit(_path(x[1:]) if x.size > 1 else None, float(math.exp(x[0])),
                      current, without)


def housed_synthesizer(model: ForwardModel, syn, path: TransferPath | None):
    """A synthesizer like ``syn`` (same rate, band, channels, windows and reference),
    of the machine of ``model`` seen through ``path``."""
    return model.through(path).synthesizer(
        sample_rate_hz=syn.fs, band=syn.band, channels=[0 if p else None for p in syn.present],
        window_s=syn.window_s, reference=syn.reference)


def housing_for(ctx: SearchContext, scored: list[Candidate]) -> TransferPath | None:
    """The housing that, fitted with one of the best candidates of a search without a
    path, explains the record best; None where none explains it clearly better.

    The modes are selected with the best candidate (:func:`fit_housing`, on the mode-band
    spectra), then refined with each of the next ``housing_candidates - 1`` from there
    (a housing peak may have pulled the first search to the wrong candidate). Each
    candidate is then synthesised again through its path (exact filtering,
    :meth:`ForwardModel.sensor`) and scored on all its features at its fitted scale; the
    lowest score wins, and is kept only where it is ``housing_min_total_gain`` below the
    best score without a path. The caller searches again through the path: the extents
    and depths that fit the record behind it are not those that fitted it without."""
    st = ctx.settings
    model, meas, syn = ctx.model, ctx.meas, ctx.syn
    ranked = sorted(scored, key=lambda c: c.score)[:st.housing_candidates]
    runs = syn.run([c.extent_rad for c in ranked], [c.depth_m for c in ranked])

    def backgrounds(a: float):
        return model.background(meas, a)

    bgs = backgrounds if st.roughness_background else None
    first = None
    best = (ranked[0].score * (1.0 - st.housing_min_total_gain), None)
    for c, r in zip(ranked, runs, strict=True):
        if r is None:  # its synthesis failed: nothing to fit with
            continue
        fit = fit_housing(meas, r[0], bgs, c.predicted.scale, syn.band, settings=st,
                          start=None if first is None else first.path)
        if first is None:
            if fit.path is None:
                return None
            first = fit
        path = fit.path if fit.path is not None else first.path
        again = housed_synthesizer(model, syn, path)
        run = again.run([c.extent_rad], [c.depth_m])[0]
        if run is None:
            continue
        miss = c.predicted.timing_deg  # the timing term of the score stays
        timing = 0.0 if miss is None else st.timing_weight_per_rad2 * math.radians(miss) ** 2
        value = compare(meas, run[0].warped(fit.scale),
                        again.model.background(meas, fit.scale)
                        if st.roughness_background else None)[0] + timing
        if value < best[0]:
            best = (value, path)
    return best[1]

"""The housing's transfer path fitted with a candidate defect, on the defective record alone.

Without a healthy baseline (:mod:`spallkit.calibration.transfer` fits the path on one),
the record's spectra are all there is. They are the outer ring's spectra seen through the
housing, ``S_meas(f) = |T(f)|^2 S_ring(f)`` (:class:`~spallkit.model.transfer.TransferPath`),
and ``S_ring`` is what a candidate's synthesis predicts. So the path is fitted as a
nuisance of the candidate, jointly with it (analysis by synthesis, like the assembly's
frequency scale of the self-calibration): the synthesised mode-band and ring-down
spectra of each channel, and the roughness background, are multiplied by ``|T|^2`` and
scored against the record's (:func:`~spallkit.estimator.compare.compare`). One ``T``
serves every feature and both channels: a housing colours them all alike, where a
candidate's mode frequencies move the entry's spectra against the exit's and ``x``
against ``y``, which a common filter cannot mimic.

The fit is a forward selection of lightly damped modes (R. Pintelon and J. Schoukens,
*System Identification: A Frequency Domain Approach*, 2nd ed., Wiley-IEEE, 2012, ch. 7, on
the frequency-domain fit of a structure's poles; model order by the drop of the
residual, as in :mod:`spallkit.calibration.transfer`): each new mode starts at the
frequency of the band that lowers the score most, all modes are then refined together
(bounded quasi-Newton, ``scipy.optimize.minimize``), and a mode is kept only if it lowers
the score by ``housing_min_gain`` of what is left of it. Damping ratios are bounded by
``housing_max_damping``: a structure's modes, not the heavily damped bearing modes that a
free filter could otherwise re-shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from ..model.transfer import TransferPath
from .compare import Features, compare, compare_many, measure_record
from .forward import ForwardModel
from .settings import EstimatorSettings
from .stage1 import Stage1Result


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

    Such a spectrum is the true one convolved with the window's power kernel, whose
    half-width at half power is 0.72 / ``duration_s`` (the Hann window's 3 dB bandwidth of
    1.44 bins; F. J. Harris, Proc. IEEE 66 (1978) 51, Table 1). A lightly damped mode's
    peak is as wide as its half-power half-width ``zeta f``, so the blur widens it to
    ``sqrt((zeta f)^2 + (0.72 / D)^2)`` at the same area (``g^2 / zeta`` kept): exact for
    the area, close for the shape where the rest of the spectrum is smooth on the scale of
    the window, as the bearing's heavily damped modes are."""
    f = np.asarray(path.frequency_hz)
    z = np.asarray(path.damping_ratio)
    z_eff = np.minimum(np.hypot(z, _HANN_HALF_WIDTH / (duration_s * f)), _MAX_DAMPING)
    g_eff = np.asarray(path.gain) * np.sqrt(z_eff / z)
    return TransferPath(tuple(f), tuple(z_eff), tuple(g_eff), path.direct_gain).power(
        frequency_hz)


_HANN_HALF_WIDTH = 0.72  # bins: the Hann window's 3 dB half-bandwidth
_MAX_DAMPING = 0.9  # beyond, a blurred "mode" is no peak at all


def seen_through(features: Features, path: TransferPath) -> Features:
    """The spectral features of the outer ring seen through ``path``: each power spectrum
    times ``|T(f)|^2``, blurred by its own analysis window (:func:`blurred_power`: the
    mode-band PSD's segments are as long as its bin spacing's inverse, the ring-down
    spectra's as ``window_s``); the timing stays."""
    def band(b):
        f, p = b
        return f, p * blurred_power(path, f, 1.0 / float(f[1] - f[0]) if f.size > 1
                                    else math.inf)

    psd = [None if b is None else band(b) for b in features.band_psd]
    fe = features.event_freq_hz
    ring = None if fe is None else blurred_power(path, fe, features.window_s)
    entry = [None if s is None else s * ring for s in features.entry_spec]
    exit_ = [None if s is None else s * ring for s in features.exit_spec]
    return replace(features, band_psd=psd, entry_spec=entry, exit_spec=exit_)


def background_through(meas: Features, background: dict | None, path: TransferPath
                       ) -> dict | None:
    """The roughness background (on the measured grids) seen through ``path``."""
    if background is None:
        return None
    fe = meas.event_freq_hz
    return {ch: (band * path.power(meas.band_psd[ch][0]),
                 events if fe is None else events * path.power(fe))
            for ch, (band, events) in background.items()}


def _path(x: np.ndarray) -> TransferPath:
    m = np.exp(np.asarray(x).reshape(-1, 3))
    m = m[np.argsort(m[:, 0])]
    return TransferPath(tuple(map(float, m[:, 0])), tuple(map(float, m[:, 1])),
                        tuple(map(float, m[:, 2])),
                        method="fitted with the defect to the record's mode-band and "
                        "ring-down spectra (spallkit.estimator.housing)")


def fit_housing(meas: Features, features: Features, backgrounds, scale: float,
                band_hz: tuple[float, float], *, settings: EstimatorSettings) -> HousingFit:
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

    Returns
    -------
    HousingFit

    Notes
    -----
    The scale and a housing mode can trade off (both move the spectra's peaks), so each
    new mode is started from a grid of frequencies, gains and scales over the whole
    range, and all are then refined together; the background is held at the start's
    scale during a refinement (its level is free and its shape smooth).
    """
    st = settings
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
    freqs = np.geomspace(lo, hi, st.housing_start_points)
    # the first mode may move the scale far (a housing peak taken for a bearing mode):
    # it starts from the whole range; later ones from where the fit is
    scales = sorted({scale, *np.geomspace(1 / r, r, st.housing_start_scales).tolist()})
    for _ in range(st.housing_max_modes):
        best = (math.inf, None, None)
        for a in (scales if x.size == 1 else [float(math.exp(x[0]))]):
            bg = background(a)
            warped = features.warped(a)
            starts = [np.concatenate([[math.log(a)], x[1:], [
                math.log(f), math.log(st.housing_start_damping), math.log(g)]])
                for f in freqs for g in st.housing_start_gains]
            paths = [_path(x0[1:]) for x0 in starts]
            # one batched fit for the whole grid (compare_many's kernel)
            trials = compare_many(meas, [seen_through(warped, p) for p in paths],
                                  [background_through(meas, bg, p) for p in paths])
            k = int(np.argmin([v for v, _ in trials]))
            if trials[k][0] < best[0]:
                best = (trials[k][0], starts[k], bg)
        _, x0, bg = best
        bounds = [(-math.log(r), math.log(r))] + mode_bounds * ((x0.size - 1) // 3)
        res = minimize(score, x0, args=(bg,), method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": st.housing_max_iterations})
        if not current - res.fun > st.housing_min_gain * current:
            break
        x, current, bg_now = res.x, float(res.fun), bg
    return HousingFit(_path(x[1:]) if x.size > 1 else None, float(math.exp(x[0])),
                      current, without)


def housing_from_record(model: ForwardModel, stage1: Stage1Result, candidates
                        ) -> HousingFit | None:
    """The housing fitted with each of the ``settings.housing_candidates`` best-scoring
    feasible ``candidates`` (of a first search without a path); the fit that explains the
    record best, or None where no candidate could be synthesised."""
    st = model.settings
    ranked = sorted((c for c in candidates if c.feasible and math.isfinite(c.score)),
                    key=lambda c: c.score)[:st.housing_candidates]
    if not ranked:
        return None
    meas = measure_record(stage1, settings=st)
    syn = model.synthesizer(sample_rate_hz=stage1.sample_rate_hz, band=stage1.band_hz,
                            channels=stage1.channels, window_s=meas.window_s,
                            reference=meas)
    def backgrounds(a: float):
        return model.background(meas, a)

    best = None
    runs = syn.run([c.extent_rad for c in ranked], [c.depth_m for c in ranked])
    for c, r in zip(ranked, runs, strict=True):
        if r is None:
            continue
        fit = fit_housing(meas, r[0], backgrounds if st.roughness_background else None,
                          c.predicted.scale, stage1.band_hz,
                          settings=st)
        if best is None or fit.score < best.score:
            best = fit
    return best

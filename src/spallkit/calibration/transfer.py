"""The transfer path from the outer ring to the accelerometer, identified from the machine's
own healthy records, jointly with the assembly.

A healthy record's spectrum is the model's outer-ring spectrum under roughness seen through
the housing (:class:`~spallkit.model.transfer.TransferPath`), plus the sensor's floor:

    S_meas(f) = a |T(f)|^2 S_model(f; s) + b,

with ``S_model`` the linearised assembly's response to roughness
(:func:`spallkit.model.response.roughness_response_psd`), ``s`` the assembly's log scale
factors (:mod:`spallkit.calibration.parameters`), and ``a, b >= 0`` free per channel
(non-negative least squares). The housing modes (frequency, damping ratio, gain) and ``s``
are fitted together by maximum a posteriori least squares on the log Welch spectra over
the whole band (``scipy.optimize.least_squares``; the same statistics as
:mod:`spallkit.calibration.fit`): an output-only, frequency-domain estimate of the poles of
the structure (R. Pintelon and J. Schoukens, *System Identification: A Frequency Domain
Approach*, 2nd ed., Wiley-IEEE, 2012, ch. 7; A. Brandt, *Noise and Vibration Analysis*,
Wiley, 2011, Sec. 16.5 on the modal parameters of a spectrum's peaks).

Modes are added one at a time (forward selection), each started at the strongest peak
the current fit leaves unexplained, and kept only if it lowers the weighted squared
residual by ``transfer_min_improvement`` times the fit's reduced chi-square (a likelihood-ratio
test with the model error of the Birge ratio) and is lightly damped (a structure's mode,
not the heavily damped bearing modes it could mimic). The housing's modes are shared by
both channels, which is what tells them apart from the assembly's (``x`` modes in ``ax``,
``y`` in ``ay``); a single channel leaves the two confounded, which the verdict says.
Uncertainties come from the Gauss-Newton covariance, inflated by the Birge ratio, with the
records' lines counted as independent ones by their residuals' correlation time
(:func:`~spallkit.calibration.quality.correlation_time`).

A baseline seen through a housing determines only a few combinations of the assembly
(those that move the bearing modes' frequencies and damping); fitted over the whole band,
the model's own misfit would bend the others far from the truth. Where a path is kept,
the assembly's directions that the records inform less than the prior are held at the
prior, with its spread (``TransferFit.held``; ``settings.transfer_hold_*``). A mode that
the fits with the assembly leave damped beyond ``transfer_max_fitted_damping_ratio`` is too
broad for a housing's: it shapes a slope of the assembly's misfit, so it is left out and
the rest fitted again (``TransferFit.left_out``; the verdict says so).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares

from ..estimator.recording import Signal
from ..model.params import Case
from ..model.response import RoughnessResponse
from ..model.transfer import TransferPath
from ..signal import welch_spectrum
from ._levels_kernel import through_path
from .parameters import FitPlan, apply_factors
from .quality import correlation_time
from .settings import DEFAULT_SETTINGS, CalibrationSettings


@dataclass(frozen=True)
class TransferFit:
    """A joint fit of the assembly and the housing: what :func:`fit_transfer_path` found."""

    path: TransferPath | None  # None: no housing mode is supported by the records
    log_factors: np.ndarray  # the assembly's fitted log scale factors, (n_free,)
    log_factors_std: np.ndarray  # their posterior standard deviations
    jac_data: np.ndarray  # data rows of the Jacobian in the log factors (for the verdict)
    chi2: float
    n_data: int
    chi2_without: float  # the same fit without any housing mode
    note: str  # why the path was or was not used, in words
    #: per channel: (channel name, frequency_hz, measured, fitted model), for the plot
    spectra: tuple = ()
    #: the assembly's directions held at the prior, rows of unit vectors in the
    #: prior-whitened log factors ``(log_factors - mean) / sigma``: ``(n_held, n_free)``
    held: np.ndarray | None = None
    #: ``(frequency_hz, damping_ratio)`` of the modes left out as too broad for a housing
    #: mode once fitted with the assembly (``transfer_max_fitted_damping_ratio``)
    left_out: tuple = ()


def record_spectra(records: Sequence[Signal], band_hz: tuple[float, float], *,
                   settings: CalibrationSettings = DEFAULT_SETTINGS) -> list:
    """``[(record index, channel, frequency_hz, psd, averages)]`` of every present channel,
    Welch spectra in ``band_hz`` below the Nyquist margin."""
    st = settings
    out = []
    for r, rec in enumerate(records):
        fs = rec.sample_rate_hz
        for ch, x in enumerate(rec.channels):
            if x is None:
                continue
            x = np.asarray(x, dtype=float)
            # 0.1 % coarser: the rounding of the segment length must not cost an average
            res = max(st.transfer_resolution_hz,
                      fs * (st.transfer_min_averages + 1) / (2 * x.size) * 1.001)
            sp = welch_spectrum(x - x.mean(), sample_rate_hz=fs, resolution_hz=res,
                                detrend=False)
            nperseg = max(8, int(round(fs / res)))
            averages = max(1, 2 * x.size // nperseg - 1)
            hi = min(band_hz[1], st.nyquist_fraction * fs)
            keep = (sp.frequency_hz >= band_hz[0]) & (sp.frequency_hz <= hi) & (sp.psd > 0)
            if keep.sum() >= st.transfer_min_lines:
                out.append((r, ch, sp.frequency_hz[keep], sp.psd[keep], averages))
    return out


def fit_transfer_path(records: Sequence[Signal], case: Case, plan: FitPlan,
                      defects: Sequence, band_hz: tuple[float, float],
                      names: Sequence[str], *, retry: bool = True,
                      settings: CalibrationSettings = DEFAULT_SETTINGS) -> TransferFit:
    """Fit the assembly's free log factors and up to ``settings.transfer_max_modes``
    housing modes to the records' spectra (see the module docstring).

    Parameters
    ----------
    records : sequence of Signal
    case : Case
        The nominal machine (without a defect).
    plan : FitPlan
        Which assembly parameters are free, with their priors.
    defects : sequence of Defect or None
        The defect each record shows (None: healthy).
    band_hz : (low, high)
        The fit's band, Hz.
    names : sequence of str
        The records' names, for the path's provenance.
    retry : bool
        Where the fit stays poor, try again from the prior's assembly, housing first.
    settings : CalibrationSettings, optional
        The thresholds (``transfer_*``, the Nyquist margin, the fit's bounds and steps).

    Returns
    -------
    TransferFit
    """
    st = settings
    spectra = record_spectra(records, band_hz, settings=st)
    mu = np.array([p.mean for p, f in zip(plan.priors, plan.free, strict=True) if f])
    sig = np.array([p.sigma for p, f in zip(plan.priors, plan.free, strict=True) if f])
    n_s = mu.size
    n_data = int(sum(f.size for _, _, f, _, _ in spectra))
    if not spectra:
        return TransferFit(None, mu, sig, np.zeros((0, n_s)), math.nan, 0, math.nan,
                           "no record holds enough spectrum to identify a transfer path")
    logs = [np.log(p) for _, _, _, p, _ in spectra]
    weights = [math.sqrt(n) for *_, n in spectra]
    used = sorted({r for r, *_ in spectra})
    cache: dict = {}

    def assembly_psd(s_vec) -> list:
        """The model's outer-ring spectra of each (record, channel), cached: the housing's
        parameters change far more often in a fit than the assembly's."""
        key = tuple(np.round(s_vec, 12))
        if key not in cache:
            if len(cache) > 64:
                cache.clear()
            c = apply_factors(case, plan, s_vec)
            psd = {}  # one response per distinct defect (healthy records share one)
            for d in {id(defects[r]): defects[r] for r in used}.values():
                resp = RoughnessResponse(c.with_defect(d), cage_steps=st.transfer_cage_steps,
                                         damped_balls=st.damped_balls)
                f_d = np.unique(np.concatenate([f for q, _, f, _, _ in spectra
                                                if defects[q] is d]))
                psd[id(d)] = (f_d, resp.psd(f_d))
            cache[key] = [psd[id(defects[r])][1][np.searchsorted(psd[id(defects[r])][0], f),
                                                 ch]
                          for r, ch, f, _, _ in spectra]
        return cache[key]

    omegas = [2 * np.pi * f for _, _, f, _, _ in spectra]
    inverse = [1.0 / p for _, _, _, p, _ in spectra]  # the weights of the levels' fit

    def models(x):
        """The model spectrum of every (record, channel): the assembly's through the path
        of ``x``'s housing modes, with its levels fitted (:func:`through_path`)."""
        modes = np.exp(x[n_s:].reshape(-1, 3))
        modes = np.ascontiguousarray(modes[np.argsort(modes[:, 0])])
        return [through_path(w, s, q, modes) for w, s, q
                in zip(omegas, assembly_psd(x[:n_s]), inverse, strict=True)]

    def spectrum_residuals(x):
        return [(lp - np.log(m)) * w for lp, m, w in zip(logs, models(x), weights,
                                                          strict=True)]

    def data_residual(x):
        return np.concatenate(spectrum_residuals(x))

    # the data's weight in the posterior: 1 while the fit runs, then one over the
    # residuals' correlation time for the covariance of a kept path and the cut of what it
    # holds (below)
    data_weight = [1.0]

    held = [np.zeros((0, n_s))]  # whitened assembly directions held at the prior

    def residual(x, fixed=None):
        full = x if fixed is None else np.concatenate([fixed, x])
        z = (full[:n_s] - mu) / sig
        return np.concatenate([data_residual(full) * data_weight[0], z,
                               st.transfer_hold_weight * (held[0] @ z)])

    def jacobian(x, fixed=None):
        """Forward differences (steps of ``settings.log_factor_step`` in the logs)."""
        r0 = residual(x, fixed)
        out = np.empty((r0.size, x.size))
        h = st.log_factor_step
        for k in range(x.size):
            xk = x.copy()
            xk[k] += h
            out[:, k] = (residual(xk, fixed) - r0) / h
        return out

    def solve(x0, lower, upper, *, fixed=None, max_nfev=None):
        n_modes = (x0.size - (0 if fixed is not None else n_s)) // 3
        # the solver's scales of a mode's log frequency, damping and gain: a peak's
        # frequency is far better determined than its width and height
        scale = np.tile([0.01, 0.5, 0.5], n_modes)
        if fixed is None:
            scale = np.concatenate([sig, scale])
        return least_squares(residual, np.clip(x0, lower, upper), jac=jacobian,
                             bounds=(lower, upper), x_scale=scale, args=(fixed,),
                             max_nfev=max_nfev)

    lo_s, hi_s = mu - st.prior_bound_sigmas * sig, mu + st.prior_bound_sigmas * sig
    f_lo = min(f[0] for _, _, f, _, _ in spectra)
    f_hi = max(f[-1] for _, _, f, _, _ in spectra)
    sol = solve(mu.copy(), lo_s, hi_s, max_nfev=st.transfer_max_assembly_nfev) if n_s else None
    x = sol.x if sol is not None else mu.copy()
    chi2 = float(np.sum(data_residual(x) ** 2))
    chi2_without, x_without = chi2, x.copy()
    def greedy(x):
        """Housing modes added one at a time from the assembly ``x`` (see the module
        docstring): ``(x, chi2, note)``."""
        chi2 = float(np.sum(data_residual(x) ** 2))
        kept: list[float] = []
        excluded: list[float] = []
        note = ""
        for _ in range(st.transfer_max_tries):
            if len(kept) >= st.transfer_max_modes:
                break
            f0, z0, g0 = _next_peak(spectra, logs, models(x), kept + excluded, st)
            if f0 is None:
                break
            around = st.transfer_mode_frequency_factor
            zeta_b, gain_b = st.transfer_damping_ratio_bounds, st.transfer_gain_bounds
            lo_m = [math.log(f0 / around), math.log(zeta_b[0]), math.log(gain_b[0])]
            hi_m = [math.log(f0 * around), math.log(zeta_b[1]), math.log(gain_b[1])]
            prev_modes = x[n_s:]
            lower = np.concatenate([_mode_bounds(prev_modes, 0, st), lo_m])
            upper = np.concatenate([_mode_bounds(prev_modes, 1, st), hi_m])
            # the housing's modes with the assembly held (cheap), then decide
            trial = solve(np.concatenate([prev_modes, [math.log(f0), math.log(z0),
                                                       math.log(g0)]]),
                          lower, upper, fixed=x[:n_s],
                          max_nfev=st.transfer_max_trial_nfev_per_parameter * lower.size)
            x_new = np.concatenate([x[:n_s], trial.x])
            chi2_new = float(np.sum(data_residual(x_new) ** 2))
            red = max(1.0, chi2_new / max(1, n_data - x_new.size))
            zeta = math.exp(x_new[-2])
            if (chi2 - chi2_new) / red < st.transfer_min_improvement:
                note = (f"a mode near {f0:.0f} Hz would not explain the records "
                        "significantly better")
                excluded.append(f0)
                continue
            if zeta > st.transfer_max_damping_ratio:
                note = (f"the peak at {math.exp(x_new[-3]):.0f} Hz is damped like a bearing "
                        f"mode (zeta {zeta:.3f}), not a housing mode")
                excluded.append(f0)
                continue
            if n_s:  # then the assembly and the housing together (the assembly may
                # have taken a housing peak for one of its modes: the new mode frees it)
                lower = np.concatenate([lo_s, _mode_bounds(x_new[n_s:], 0, st)])
                upper = np.concatenate([hi_s, _mode_bounds(x_new[n_s:], 1, st)])
                x_new = solve(x_new, lower, upper, max_nfev=st.transfer_max_joint_nfev).x
            f_new = math.exp(x_new[-3])
            margin = st.transfer_edge_margin_fraction
            if not f_lo * (1 + margin) < f_new < f_hi * (1 - margin):
                note = (f"the peak at {f_new:.0f} Hz lies at the edge of the band "
                        f"{f_lo:.0f}-{f_hi:.0f} Hz, where a resonance cannot be told "
                        "from a slope")
                excluded.append(f0)
                continue
            kept.append(math.exp(x_new[-3]))
            x = x_new
            chi2 = float(np.sum(data_residual(x) ** 2))
        return x, chi2, note

    def hold_undetermined(x):
        """The fit again with the assembly's directions that the records cannot resolve
        held at the prior (truncated SVD: P. C. Hansen, *Rank-Deficient and Discrete
        Ill-Posed Problems*, SIAM, 1998, ch. 3). In prior-whitened log factors, a
        direction of singular value ``s`` of the (correlation-weighted) Jacobian is
        informed by the records ``s^2`` times as much as by the prior; below
        ``settings.transfer_hold_information`` it is not one of the records' well
        determined directions (the "well-determined parameters" of D. J. C. MacKay,
        "Bayesian interpolation", Neural Comput. 4, 1992), and the model's own misfit can
        bend it far more than its information allows: a whole-band fit behind a housing
        moved the load-deflection factor and the masses by factors of 2 to 4.6 on the
        tuning stream (the truth fitting its baseline as well) and biased the estimates
        by 2 to 3 deg."""
        jz = jacobian(x)[:n_data, :n_s] * sig
        _, sv, vt = np.linalg.svd(jz, full_matrices=False)
        # the information as the covariance below counts it (Birge-inflated)
        birge = max(1.0, float(np.sum(data_residual(x) ** 2)) / max(1, n_data - x.size))
        held[0] = vt[sv ** 2 / birge < st.transfer_hold_information]
        if not held[0].size:
            return x
        z = (x[:n_s] - mu) / sig
        z = z - held[0].T @ (held[0] @ z)
        lower = np.concatenate([lo_s, _mode_bounds(x[n_s:], 0, st)])
        upper = np.concatenate([hi_s, _mode_bounds(x[n_s:], 1, st)])
        weight, data_weight[0] = data_weight[0], 1.0  # the MAP as the fit's own, above
        try:
            return solve(np.concatenate([mu + sig * z, x[n_s:]]), lower, upper,
                         max_nfev=st.transfer_max_joint_nfev).x
        finally:
            data_weight[0] = weight

    def broad(x) -> np.ndarray:
        """Which modes of ``x`` are damped beyond ``transfer_max_fitted_damping_ratio``."""
        return np.exp(x[n_s:].reshape(-1, 3)[:, 1]) > st.transfer_max_fitted_damping_ratio

    def without_broad(x):
        """The fit again without the modes that the fits left damped beyond
        ``settings.transfer_max_fitted_damping_ratio`` (a hump that broad, of half-power
        width ``2 zeta f``, shapes a slope of the assembly's misfit rather than a
        resonance of the housing, and a mode kept for it would be written to the case
        file), until none is left; and their ``(frequency_hz, damping_ratio)``. Where
        every mode goes, the fit is the assembly's alone."""
        out = []
        while x.size > n_s and (b := broad(x)).any():
            modes = x[n_s:].reshape(-1, 3)
            out += [(math.exp(m[0]), math.exp(m[1])) for m in modes[b]]
            rest = modes[~b].ravel()
            if not rest.size:
                return x_without.copy(), tuple(out)
            lower = np.concatenate([lo_s, _mode_bounds(rest, 0, st)])
            upper = np.concatenate([hi_s, _mode_bounds(rest, 1, st)])
            x = solve(np.concatenate([x[:n_s], rest]), lower, upper,
                      max_nfev=st.transfer_max_joint_nfev).x
        return x, tuple(out)

    x, chi2, note = greedy(x)
    if retry and chi2 / max(1, n_data - x.size) > st.transfer_retry_reduced_chi2 and n_s:
        # the assembly alone may have taken the housing's peaks for its modes: start
        # again from the prior, the housing first; keep the better (BIC)
        x2, chi2_2, note2 = greedy(mu.copy())
        if chi2_2 + math.log(n_data) * x2.size < chi2 + math.log(n_data) * x.size:
            x, chi2, note = x2, chi2_2, note2
    x, left_out = without_broad(x)
    if left_out:
        chi2 = float(np.sum(data_residual(x) ** 2))
        if x.size == n_s:
            note = "every mode found was too broad for a housing mode"
    keep = x.size > n_s and not chi2_without < st.transfer_min_chi2_gain * chi2
    if keep:
        # neighbouring lines' residuals are correlated (the window's leakage, and the
        # model's error, smooth in frequency): weighed as independent, they would claim
        # more than they hold, so the covariance counts independent lines
        # (quality.correlation_time)
        data_weight[0] = 1.0 / math.sqrt(correlation_time(spectrum_residuals(x)))
        # (a fit poorer than settings.poor_fit_rms is refused by calibrate: no hold)
        if (n_s and st.transfer_hold_undetermined
                and chi2 <= st.poor_fit_rms ** 2 * max(1, n_data)):
            x_held = hold_undetermined(x)
            chi2_held = float(np.sum(data_residual(x_held) ** 2))
            if (chi2_without < st.transfer_min_chi2_gain * chi2_held
                    or broad(x_held).any()):  # the housing would not pay, or a mode
                held[0] = np.zeros((0, n_s))  # turns broad: unheld
            else:
                x, chi2 = x_held, chi2_held
    # the posterior covariance (Gauss-Newton, Birge-inflated), for the path and the assembly
    jac = jacobian(x)
    j_data = jac[:n_data]
    if held[0].size:  # what the records cannot resolve keeps the prior's spread
        wz = j_data[:, :n_s] * sig
        j_data[:, :n_s] = (wz - (wz @ held[0].T) @ held[0]) / sig
    birge = max(1.0, chi2 / max(1, n_data - x.size))
    prior = np.zeros(x.size)
    prior[:n_s] = 1.0 / sig ** 2
    cov = np.linalg.pinv(j_data.T @ j_data / birge + np.diag(prior))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    final = models(x)
    shown = tuple((("ax", "ay")[ch], f, p, m) for (_, ch, f, p, _), m
                  in zip(spectra, final, strict=True))
    if x.size > n_s and not keep:
        note = (f"the housing modes found lower the residual by a factor of only "
                f"{math.sqrt(chi2_without / chi2):.2f} (at least "
                f"{math.sqrt(st.transfer_min_chi2_gain):.2f} is asked for a transfer path)")
        x, chi2 = x_without, chi2_without
    if x.size == n_s:
        return TransferFit(None, x[:n_s], std[:n_s], j_data[:, :n_s], chi2, n_data,
                           chi2_without, note or "no housing mode stands out of the model's "
                           "spectrum", shown, left_out=left_out)
    path = TransferPath.from_log_modes(x[n_s:])
    m_std = std[n_s:].reshape(-1, 3)[np.argsort(np.exp(x[n_s:].reshape(-1, 3)[:, 0]))]
    path = TransferPath(
        path.frequency_hz, path.damping_ratio, path.gain, 1.0,
        tuple(float(f * s) for f, s in zip(path.frequency_hz, m_std[:, 0], strict=True)),
        tuple(float(z * s) for z, s in zip(path.damping_ratio, m_std[:, 1], strict=True)),
        tuple(float(g * s) for g, s in zip(path.gain, m_std[:, 2], strict=True)),
        method=("joint MAP fit of the housing modes and the assembly to the log Welch "
                "spectra of healthy records (spallkit.calibration.transfer)"),
        records=tuple(names[r] for r in used))
    return TransferFit(path, x[:n_s], std[:n_s], j_data[:, :n_s], chi2, n_data,
                       chi2_without, note, shown, held[0], left_out)


def _mode_bounds(modes: np.ndarray, which: int, settings: CalibrationSettings) -> np.ndarray:
    """Bounds of already-kept modes: their frequency within
    ``settings.transfer_mode_frequency_factor``, the rest as for a new one."""
    around = math.log(settings.transfer_mode_frequency_factor)
    zeta_b, gain_b = settings.transfer_damping_ratio_bounds, settings.transfer_gain_bounds
    out = []
    for f_log, _, _ in modes.reshape(-1, 3):
        if which == 0:
            out += [f_log - around, math.log(zeta_b[0]), math.log(gain_b[0])]
        else:
            out += [f_log + around, math.log(zeta_b[1]), math.log(gain_b[1])]
    return np.array(out)


def _next_peak(spectra, logs, models, excluded, settings: CalibrationSettings):
    """Where the current fit leaves the strongest excess, averaged over the channels (a
    housing mode shows in all): ``(frequency_hz, damping ratio, gain)`` to start a mode
    at, or Nones. Frequencies within ``settings.transfer_exclude_log_distance`` (in log)
    of ``excluded`` are skipped."""
    st = settings
    f_grid = np.geomspace(max(min(f[0] for _, _, f, _, _ in spectra), 1.0),
                          max(f[-1] for _, _, f, _, _ in spectra), st.transfer_peak_grid_points)
    excess = np.zeros(f_grid.size)
    count = np.zeros(f_grid.size)
    for (_, _, f, _, _), lp, m in zip(spectra, logs, models, strict=True):
        r = uniform_filter1d(lp - np.log(m), st.transfer_smooth_bins, mode="nearest")
        inside = (f_grid >= f[0]) & (f_grid <= f[-1])
        excess[inside] += np.interp(f_grid[inside], f, r)
        count[inside] += 1
    excess = np.where(count > 0, excess / np.maximum(count, 1), -np.inf)
    for f_k in excluded:
        excess[np.abs(np.log(f_grid / f_k)) < st.transfer_exclude_log_distance] = -np.inf
    i = int(np.argmax(excess))
    if not np.isfinite(excess[i]) or excess[i] <= st.transfer_min_log_excess:
        return None, None, None
    z0 = st.transfer_start_damping_ratio
    g0 = float(np.clip(2 * z0 * math.sqrt(max(math.expm1(excess[i]), 1e-6)),
                       *st.transfer_gain_bounds))
    return float(f_grid[i]), z0, g0


def _through_path_numpy(omega: np.ndarray, s: np.ndarray, inv_p: np.ndarray,
                        modes: np.ndarray) -> np.ndarray:
    """The numpy twin of :func:`spallkit.calibration._levels_kernel.through_path` (the
    same algorithm, for its tests): ``max(a |T|^2 s + b, 1e-300)`` with the levels
    ``(a, b) >= 0`` fitted to the spectrum ``p = 1 / inv_p``."""
    w2 = omega * omega
    hr, hi = np.ones_like(omega), np.zeros_like(omega)
    for f, z, g in modes:
        wk = 2 * math.pi * f
        re, im = wk * wk - w2, 2 * z * wk * omega
        c = g * wk * wk / (re * re + im * im)
        hr, hi = hr + c * re, hi - c * im
    u = (hr * hr + hi * hi) * s
    a, b = u * inv_p, inv_p
    suu, suv, svv, su, sv = a @ a, a @ b, b @ b, a.sum(), b.sum()
    det = suu * svv - suv * suv
    lev = ((svv * su - suv * sv) / det, (suu * sv - suv * su) / det) \
        if det > 1e-12 * suu * svv else (-1.0, -1.0)
    if min(lev) < 0:
        a1 = max(su / suu, 0.0) if suu > 0 else 0.0
        b1 = max(sv / svv, 0.0) if svv > 0 else 0.0
        lev = (a1, 0.0) if a1 * a1 * suu - 2 * a1 * su <= b1 * b1 * svv - 2 * b1 * sv \
            else (0.0, b1)
    return np.maximum(lev[0] * u + lev[1], 1e-300)

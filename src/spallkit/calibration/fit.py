"""Fit the assembly of a case to the modes that a machine's records show.

Bayesian model updating (J. L. Beck and L. S. Katafygiotis, "Updating models and their
uncertainties. I: Bayesian statistical framework", J. Eng. Mech. 124, 1998; the
sensitivity-based, regularised form of M. I. Friswell and J. E. Mottershead, *Finite
Element Model Updating in Structural Dynamics*, Kluwer, 1995, ch. 6): the free parameters'
log scale factors ``s`` get the maximum a posteriori estimate of

    sum_data ((log S_meas - log S_model(s)) / sigma)^2 + sum_params ((s - mu) / sigma_p)^2,

where ``S_model`` is the linearised assembly's spectrum under roughness
(:func:`spallkit.model.response.roughness_response_psd`), scaled and lifted by a free level
and white floor in each mode window (non-negative least squares), and ``sigma`` is the
scatter of a Welch log PSD (:mod:`spallkit.calibration.identify`). It is solved in two
stages with ``scipy.optimize.least_squares``: first the identified mode frequencies and
damping ratios against the model's Eq. (22) (smooth, gives the start), then the spectra.

The posterior covariance is the inverse of the Gauss-Newton Hessian, with the data term
inflated by the reduced chi-square where the model does not fit to within the noise (the
Birge ratio), so that a poor fit widens the uncertainties instead of hiding. A parameter
is *determined by the records* when its posterior standard deviation is well below its
prior's; masses and stiffnesses trade off (the modes fix ratios such as ``k / m``, not
their common scale), which the verdict states.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares, nnls

from ..errors import CalibrationError
from ..io import Signal
from ..model.defect import Defect
from ..model.modes import MODE_LABELS, eigen_modes
from ..model.params import Calibration, Case
from ..model.response import linearised_system, roughness_response_psd
from .identify import IdentifiedMode, ModeIdentification, identify_modes
from .parameters import apply_factors, plan_fit
from .quality import poor_fit_words
from .settings import DEFAULT_SETTINGS, CalibrationSettings
from .transfer import fit_transfer_path


@dataclass(frozen=True)
class ParameterEstimate:
    """One parameter after calibration, in its case-file unit."""

    key: str
    table: str
    unit: str
    nominal: float
    value: float
    std: float  # standard uncertainty (0 where fixed)
    fitted: bool
    verdict: str  # "determined", "partly determined", "not determined (prior)", "fixed"

    def to_dict(self) -> dict:
        return {"key": self.key, "table": self.table, "unit": self.unit,
                "nominal": self.nominal, "value": self.value, "std": self.std,
                "fitted": self.fitted, "verdict": self.verdict}


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found: the calibrated case and how sure it is."""

    success: bool
    message: str
    case: Case
    parameters: tuple[ParameterEstimate, ...]
    measured: tuple[IdentifiedMode, ...]
    model_modes: dict  # label -> {"frequency_hz", "damping_ratio"} of the calibrated model
    nominal_modes: dict
    residual_rms: float  # RMS of the weighted log-spectral residual (1: at the noise)
    verdict: str
    records: tuple[str, ...] = ()
    created_utc: str = ""
    identifications: tuple[ModeIdentification, ...] = field(default=(), repr=False)
    #: per window: (label, channel, frequency_hz, measured, nominal model, fitted model)
    windows: tuple = field(default=(), repr=False)

    def uncertainty(self) -> dict[str, float]:
        """Standard uncertainty of each fitted parameter, case-file key -> value."""
        return {p.key: p.std for p in self.parameters if p.fitted}

    def to_dict(self) -> dict:
        return {"success": self.success, "message": self.message,
                "parameters": [p.to_dict() for p in self.parameters],
                "measured_modes": [m.to_dict() for m in self.measured],
                "model_modes": self.model_modes, "nominal_modes": self.nominal_modes,
                "residual_rms": self.residual_rms, "identifiability": self.verdict,
                "records": list(self.records), "created_utc": self.created_utc,
                "transfer_path": None if self.case.transfer_path is None
                else self.case.transfer_path.to_dict()}




def mean_modes(case: Case, cage_steps: int | None = None, *,
               settings: CalibrationSettings = DEFAULT_SETTINGS) -> dict:
    """Mean over a ball pass of each mode's frequency and damping ratio (Eq. 22, with the
    dashpots of ``settings.damped_balls``), and its frequency range:
    ``label -> {"frequency_hz", "damping_ratio", "f_min_hz", "f_max_hz"}``. ``cage_steps``:
    the cage angles over the pass (default ``settings.stage1_cage_steps``)."""
    if cage_steps is None:
        cage_steps = settings.stage1_cage_steps
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, cage_steps, endpoint=False)
    omega, zeta, _ = eigen_modes(*linearised_system(case, phi,
                                                    damped_balls=settings.damped_balls))
    f = omega / (2 * math.pi)
    return {m: {"frequency_hz": float(f[:, i].mean()), "damping_ratio": float(zeta[:, i].mean()),
                "f_min_hz": float(f[:, i].min()), "f_max_hz": float(f[:, i].max())}
            for i, m in enumerate(MODE_LABELS)}


def search_bands(case: Case, sample_rate_hz: float, *,
                 settings: CalibrationSettings = DEFAULT_SETTINGS
                 ) -> dict[str, tuple[float, float]]:
    """Where each mode is sought: the nominal model's range, widened by
    ``settings.search_factor`` and ended at the Nyquist margin."""
    st = settings
    out = {}
    for label, m in mean_modes(case, settings=st).items():
        lo = m["f_min_hz"] / st.search_factor
        hi = min(m["f_max_hz"] * st.search_factor, st.nyquist_fraction * sample_rate_hz)
        if hi > st.min_band_ratio * lo:
            out[label] = (lo, hi)
    return out


def _window(mode: IdentifiedMode, spectrum, settings: CalibrationSettings
            ) -> tuple[np.ndarray, np.ndarray, int]:
    f, p, n_avg = spectrum
    half = settings.window_bandwidths * max(mode.damping_ratio,
                                            settings.window_min_damping_ratio)
    keep = (f >= mode.frequency_hz / (1 + half)) & (f <= mode.frequency_hz * (1 + half)) \
        & (p > 0)
    return f[keep], p[keep], n_avg


def _scaled(measured: np.ndarray, model: np.ndarray) -> np.ndarray:
    """``a model + b`` with ``a, b >= 0`` closest to ``measured`` in relative terms."""
    w = 1.0 / measured
    design = np.column_stack([model * w, w])
    coef, _ = nnls(design, np.ones_like(measured))
    return np.maximum(design @ coef / w, 1e-300)


def calibrate(records: Sequence[Signal], case: Case, *, fixed: Sequence[str] = (),
              priors: Mapping[str, Sequence[float]] | None = None,
              names: Sequence[str] | None = None,
              defects: Sequence[Defect | None] | None = None,
              transfer_path: bool | None = None,
              settings: CalibrationSettings = DEFAULT_SETTINGS) -> CalibrationResult:
    """Calibrate the assembly of ``case`` on records of the machine.

    Parameters
    ----------
    records : sequence of Signal
        Housing acceleration records at the case's operating point; a healthy baseline is
        best (a fault shifts the modes it excites).
    case : Case
        The nominal machine; its defect is ignored.
    fixed : sequence of str
        Case-file keys of parameters that are known (e.g. ``"inner_mass_kg"``).
    priors : mapping, optional
        Case-file key -> ``[low, high]``, a 90 % range; ``load_N`` makes the load a
        fitted parameter.
    names : sequence of str, optional
        Names of the records for the provenance.
    defects : sequence of Defect or None, optional
        The defect each record shows, where it has one (:func:`size_faults`): its modes
        are then fitted with the load distribution that defect gives, not the healthy one.
    transfer_path : bool or None, optional
        Identify the housing between the outer ring and the sensor
        (:mod:`spallkit.calibration.transfer`) jointly with the assembly: None (default)
        decides from the records and uses it only where they show housing modes; False
        never (the assembly's modes alone, as fitted in mode windows).
    settings : CalibrationSettings, optional
        The calibration's thresholds (:mod:`spallkit.calibration.settings`).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    CalibrationError
        When no record shows a rigid-body mode, or the settings are inconsistent.
    """
    # a transfer path the case may already have is identified anew, or dropped
    case = replace(case.with_defect(None), transfer_path=None)
    st = settings
    plan = plan_fit(case, fixed=fixed, priors=priors, settings=st)
    names = tuple(names) if names is not None else tuple(f"record {i + 1}"
                                                         for i in range(len(records)))
    defects = list(defects) if defects is not None else [None] * len(records)
    idents, windows, owner = [], [], []
    for r, rec in enumerate(records):
        ident = identify_modes(rec.channels, rec.sample_rate_hz,
                               search_bands(case, rec.sample_rate_hz, settings=st),
                               settings=st)
        idents.append(ident)
        for m in ident.visible:
            f, p, n_avg = _window(m, ident.spectra[(m.label, m.channel)], st)
            if f.size >= st.window_min_bins:
                windows.append((m, f, p, n_avg))
                owner.append(r)
    free = plan.free_parameters
    mu = np.array([p.mean for p, f in zip(plan.priors, plan.free, strict=True) if f])
    sig = np.array([p.sigma for p, f in zip(plan.priors, plan.free, strict=True) if f])
    nominal_modes = mean_modes(case, settings=st)
    tp_note = ""
    healthy = [i for i, d in enumerate(defects) if d is None]
    if transfer_path is not False and not healthy:
        tp_note = ("; no transfer path: it is identified from healthy records, and every "
                   "record shows a fault")
    elif transfer_path is not False:
        # a fault's impacts are not roughness: the housing is fitted on healthy records
        fit = fit_transfer_path([records[i] for i in healthy], case, plan,
                                [None] * len(healthy), transfer_band(case, settings=st),
                                [names[i] for i in healthy], settings=st)
        rms = math.sqrt(fit.chi2 / max(1, fit.n_data))
        if fit.path is not None and rms <= st.poor_fit_rms:
            return _transfer_result(case, plan, fit, sig, names, records, idents,
                                    nominal_modes, st)
        if fit.path is not None:  # a poor fit would make the estimates worse, not better
            tp_note = (f"; no transfer path: even with {fit.path.n_modes} housing mode(s) "
                       f"the model's spectrum stays {rms:.1f} times the spectral noise from "
                       "the records' (the records cannot support a calibration of the "
                       f"assembly behind a housing){_left_out_words(fit, st)}")
        else:
            tp_note = f"; no transfer path: {fit.note}{_left_out_words(fit, st)}"

    visible = [(m, r) for m, r in zip((w[0] for w in windows), owner, strict=True)]
    if not windows:
        first = {}
        for m in (m for i in idents for m in i.modes):
            first.setdefault(m.label, m.note)  # one reason per mode: the first record's
        why = "; ".join(f"{label}: {note}" for label, note in first.items())
        raise CalibrationError("no rigid-body mode is visible in the records (" + why
                               + ")" + tp_note + "; record the machine running, with the "
                               "sensor on the bearing housing, for at least 1 s")
    # stage one: identified modes against the mean modes of Eq. (22)
    records_used = sorted(set(owner))

    def stage1(s):
        c = apply_factors(case, plan, s)
        mm = {i: mean_modes(c.with_defect(defects[i]), settings=st) for i in records_used}
        r = []
        for m, i in visible:
            s_f = max(m.frequency_std_hz / m.frequency_hz, st.stage1_log_frequency_sigma)
            s_z = max(m.damping_ratio_std / m.damping_ratio, st.stage1_log_damping_sigma)
            r.append(math.log(m.frequency_hz / mm[i][m.label]["frequency_hz"]) / s_f)
            r.append(math.log(m.damping_ratio / mm[i][m.label]["damping_ratio"]) / s_z)
        return np.concatenate([r, (s - mu) / sig])

    lower, upper = mu - st.prior_bound_sigmas * sig, mu + st.prior_bound_sigmas * sig
    if free:
        start = least_squares(stage1, mu, bounds=(lower, upper), x_scale=sig,
                              diff_step=st.log_factor_step).x
    else:
        start = mu

    chans = [0 if m.channel == "ax" else 1 for m, _, _, _ in windows]
    weights = [math.sqrt(n_avg) for _, _, _, n_avg in windows]
    n_data = int(sum(f.size for _, f, _, _ in windows))
    # one spectrum evaluation per record, on the frequencies of all of its windows
    per_record = {i: [w for w, o in enumerate(owner) if o == i] for i in records_used}

    def model_windows(s):
        c = apply_factors(case, plan, s)
        out = [None] * len(windows)
        for i, idx in per_record.items():
            f_all = np.concatenate([windows[w][1] for w in idx])
            psd = roughness_response_psd(c.with_defect(defects[i]), f_all,
                                         damped_balls=st.damped_balls)
            cut = 0
            for w in idx:
                n = windows[w][1].size
                out[w] = _scaled(windows[w][2], psd[cut:cut + n, chans[w]])
                cut += n
        return out

    def data_residual(s):
        return np.concatenate([(np.log(p) - np.log(m)) * w for (_, _, p, _), m, w
                               in zip(windows, model_windows(s), weights, strict=True)])

    def stage2(s):
        return np.concatenate([data_residual(s), (s - mu) / sig])

    if free:
        sol = least_squares(stage2, np.clip(start, lower, upper), bounds=(lower, upper),
                            x_scale=sig, diff_step=st.log_factor_step)
        s_hat, jac = sol.x, sol.jac
        r_data = data_residual(s_hat)
        chi2 = float(np.sum(r_data ** 2))
        birge = max(1.0, chi2 / max(1, n_data - len(free)))
        j_data = jac[:n_data]
        info = j_data.T @ j_data / birge + np.diag(1.0 / sig ** 2)
        cov = np.linalg.inv(info)
        post = np.sqrt(np.diag(cov))
    else:
        s_hat, post = start, np.array([])
        r_data = data_residual(s_hat)
        chi2 = float(np.sum(r_data ** 2))
        j_data = np.zeros((n_data, 0))
    estimates = _estimates(plan, case, s_hat, post, sig, st)
    verdict = _verdict(estimates, j_data, sig, plan) + poor_fit_words(
        math.sqrt(chi2 / max(1, n_data)), tp_note, settings=st)
    created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    log_std = tuple((e.key, math.log1p((e.std / e.value) ** 2) ** 0.5 if e.value else 0.0)
                    for e in estimates if e.fitted)
    calibrated = replace(apply_factors(case, plan, s_hat), calibration=Calibration(
        True, log_std, names, created, float(math.sqrt(chi2 / max(1, n_data)))))
    fitted_modes = mean_modes(calibrated, settings=st)
    nominal_windows = model_windows(np.zeros_like(s_hat)) if free else model_windows(s_hat)
    final_windows = model_windows(s_hat)
    shown = tuple((m.label, m.channel, f, p, nom_w, fin_w) for (m, f, p, _), nom_w, fin_w
                  in zip(windows, nominal_windows, final_windows, strict=True))
    rms = math.sqrt(chi2 / max(1, n_data))
    if rms > st.refused_fit_rms:
        raise CalibrationError(
            f"the records cannot support a calibration: the best fit of the model's "
            f"spectrum stays {rms:.1f} times the spectral noise from the records' (at most "
            f"{st.refused_fit_rms:g} is accepted){tp_note}; likely reasons: "
            + poor_fit_words(rms, tp_note, settings=st).split("likely reasons: ", 1)[1]
            + "; estimate without a calibration (self-calibrated), or record a baseline "
            "with sensor noise at the case's operating point")
    labels = sorted({m.label for m, _ in visible})
    message = (f"calibrated on {', '.join(labels)} of {len(records)} record(s); residual "
               f"{rms:.2f} of the spectral noise{tp_note}")
    faulty = [names[i] for i in records_used if defects[i] is not None]
    if faulty:
        message += (f"; {', '.join(faulty)} show an outer-race fault: their modes were "
                    "fitted with the defect each was sized to (a healthy baseline is "
                    "better)")
    return CalibrationResult(
        success=True, message=message, case=calibrated, parameters=tuple(estimates),
        measured=tuple(m for i in idents for m in i.modes), model_modes=fitted_modes,
        nominal_modes=nominal_modes, residual_rms=rms, verdict=verdict, records=names,
        created_utc=created,
        identifications=tuple(idents), windows=shown)


def transfer_band(case: Case, *, settings: CalibrationSettings = DEFAULT_SETTINGS
                  ) -> tuple[float, float]:
    """The band of the transfer-path fit: around the nominal bearing modes, wide enough
    for what the estimator analyses (:mod:`spallkit.calibration.transfer`)."""
    mm = mean_modes(case, settings=settings)
    lo = min(mm["x2"]["f_min_hz"], mm["y2"]["f_min_hz"])
    hi = max(mm["x2"]["f_max_hz"], mm["y2"]["f_max_hz"])
    return settings.transfer_band_low_factor * lo, settings.transfer_band_high_factor * hi


def _estimates(plan, case, s_hat, post, sig, settings: CalibrationSettings
               ) -> list[ParameterEstimate]:
    """Each parameter's value, uncertainty and verdict from the fitted log factors."""
    estimates, k = [], 0
    for p, nom, is_free in zip(plan.parameters, plan.nominal, plan.free, strict=True):
        if is_free:
            value = nom * math.exp(s_hat[k])
            ratio = post[k] / sig[k]
            verdict = ("determined" if ratio < settings.determined_ratio else
                       "partly determined" if ratio < settings.partly_determined_ratio
                       else "not determined (prior)")
            std = value * math.sqrt(math.exp(post[k] ** 2) - 1.0)  # log-normal
            estimates.append(ParameterEstimate(p.key, p.table, p.unit, nom, value, std,
                                               True, verdict))
            k += 1
        else:
            estimates.append(ParameterEstimate(p.key, p.table, p.unit, nom, p.get(case),
                                               0.0, False, "fixed"))
    return estimates


def _left_out_words(fit, settings: CalibrationSettings) -> str:
    """The housing modes the fit left out (``TransferFit.left_out``), in words."""
    if not fit.left_out:
        return ""
    return (f"; left out of the path (damped beyond "
            f"{settings.transfer_max_fitted_damping_ratio:g}, too broad for a housing mode: "
            "taken for the model's misfit): " + ", ".join(
                f"{f:.0f} Hz (zeta {z:.3f})" for f, z in sorted(fit.left_out)))


def _transfer_result(case, plan, fit, sig, names, records, idents, nominal_modes,
                     settings: CalibrationSettings) -> CalibrationResult:
    """The calibration of a joint fit of the assembly and the housing."""
    s_hat, post = fit.log_factors, fit.log_factors_std
    estimates = _estimates(plan, case, s_hat, post, sig, settings)
    verdict = _verdict(estimates, fit.jac_data, sig, plan)
    n_held = 0 if fit.held is None else fit.held.shape[0]
    if n_held:
        verdict += (f"; {n_held} combination(s) of the assembly's parameters that the "
                    "records inform less than the prior are held at the prior (fitted "
                    "behind a housing, the model's own misfit would bend them)")
    verdict += _left_out_words(fit, settings)
    verdict += poor_fit_words(math.sqrt(fit.chi2 / max(1, fit.n_data)), "",
                              settings=settings)
    created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    log_std = tuple((e.key, math.log1p((e.std / e.value) ** 2) ** 0.5 if e.value else 0.0)
                    for e in estimates if e.fitted)
    rms = math.sqrt(fit.chi2 / max(1, fit.n_data))
    path = fit.path
    calibrated = replace(apply_factors(case, plan, s_hat), transfer_path=path,
                         calibration=Calibration(True, log_std, names, created, rms))
    modes = ", ".join(f"{f:.0f} +- {sf:.0f} Hz (zeta {z:.3f})" for f, sf, z in
                      zip(path.frequency_hz, path.frequency_hz_std, path.damping_ratio,
                          strict=True))
    message = (f"calibrated with a transfer path on the whole band of {len(records)} "
               f"record(s): {path.n_modes} housing mode(s) the model lacks, at {modes}; "
               f"residual {rms:.2f} of the spectral noise (without the housing "
               f"{math.sqrt(fit.chi2_without / max(1, fit.n_data)):.2f})")
    if all(sum(x is not None for x in r.channels) < 2 for r in records):
        verdict += ("; one channel only: the housing's modes and the assembly's are told "
                    "apart by their damping alone, so both are less certain")
    shown = tuple(("band", ch, f, p, m, m) for ch, f, p, m in fit.spectra)
    return CalibrationResult(
        success=True, message=message, case=calibrated, parameters=tuple(estimates),
        measured=tuple(m for i in idents for m in i.modes),
        model_modes=mean_modes(calibrated, settings=settings),
        nominal_modes=nominal_modes, residual_rms=rms, verdict=verdict, records=names,
        created_utc=created, identifications=tuple(idents), windows=shown)


def _verdict(estimates, j_data: np.ndarray, sig: np.ndarray, plan) -> str:
    """The identifiability verdict in words."""
    fitted = [e for e in estimates if e.fitted]
    if not fitted:
        return "every parameter is fixed: nothing was fitted"
    det = [e.key for e in fitted if e.verdict == "determined"]
    part = [e.key for e in fitted if e.verdict == "partly determined"]
    prior = [e.key for e in fitted if e.verdict.startswith("not determined")]
    words = []
    if det:
        words.append("determined by the records: " + ", ".join(det))
    if part:
        words.append("partly determined: " + ", ".join(part))
    if prior:
        words.append("not determined by the records (they keep their prior): "
                     + ", ".join(prior))
    # the common scale of masses and stiffnesses (and damping, and K^(3/2)) leaves every
    # frequency and damping ratio unchanged: is it informed at all (a fixed mass sets it)?
    weights, pinned = plan.common_scale()
    scale = np.array(weights)
    if scale.any() and not pinned:
        u = scale / np.linalg.norm(scale)
        along = float(np.linalg.norm(j_data @ (u * sig))) if j_data.size else 0.0
        if along < 1.0:  # one prior sigma along it moves the data by less than the noise
            words.append("masses and stiffnesses trade off: the records fix their ratios "
                         "(the mode frequencies), not their common scale")
    return "; ".join(words)


def size_faults(records: Sequence[Signal], case: Case) -> tuple[list, list[str]]:
    """The defect each record shows: ``None`` for a healthy record, else the square defect
    that the (self-calibrated) estimator sizes it to, and a note per record.

    A fault's events ring at the modes of the defective bearing (Fig. 3), so a faulty
    record calibrates the healthy model only with its defect accounted for: the defect and
    the assembly are then fitted in turn (defect with the assembly's frequency scale free,
    then the assembly with the defect fixed)."""
    from ..estimator.estimate import estimate_defect
    from ..estimator.verdict import NOT_SIZED
    from ..model.defect import SquareDefect

    defects, notes = [], []
    for rec in records:
        res = estimate_defect(rec, case)
        if res.extent_rad is None or res.size_class == NOT_SIZED:
            defects.append(None)
            notes.append("healthy" if not res.fault.get("detected") else res.answer)
            continue
        center = case.operating.load_angle_rad
        defects.append(SquareDefect(res.extent_rad, res.depth_m, center))
        notes.append(f"outer-race fault sized to {res.extent_deg:.1f} deg")
    return defects, notes

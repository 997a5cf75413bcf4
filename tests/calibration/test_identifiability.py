"""What the records can and cannot tell a calibration: the residuals' correlation time
(calibration.quality), the common scale of masses and stiffnesses (FitPlan), and the
assembly directions a fit behind a housing holds at the prior (calibration.transfer)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal as ss

from spallkit import Signal, paper_case
from spallkit.calibration.fit import transfer_band
from spallkit.calibration.parameters import apply_factors, plan_fit
from spallkit.calibration.quality import correlation_time
from spallkit.calibration.settings import DEFAULT_SETTINGS
from spallkit.calibration.transfer import fit_transfer_path
from spallkit.model.dynamics import simulate
from spallkit.model.modes import modal_analysis
from spallkit.model.params import SimulationSettings
from spallkit.model.transfer import TransferPath


def test_correlation_time_of_white_noise_and_of_an_ar1_process():
    """White noise: tau = 1. An AR(1) process x_n = phi x_(n-1) + e_n has
    rho_k = phi^k, so tau = 1 + 2 sum phi^k = (1 + phi) / (1 - phi) (9 for phi = 0.8).
    The estimate's relative standard error is about sqrt(2 (2M + 1) / n) for a window of
    M lags (Sokal's rule): ~10 % here, so 25 % is three of them."""
    rng = np.random.default_rng(11)
    assert correlation_time([rng.standard_normal(20000)]) == pytest.approx(1.0, abs=0.15)
    phi = 0.8
    ar = ss.lfilter([1.0], [1.0, -phi], rng.standard_normal(20000))
    assert correlation_time([ar]) == pytest.approx((1 + phi) / (1 - phi), rel=0.25)
    # several spectra: the average weighed by length; too short ones are skipped
    both = correlation_time([ar, rng.standard_normal(20000), np.ones(3)])
    assert both == pytest.approx((correlation_time([ar]) + 1.0) / 2, rel=0.1)
    assert correlation_time([]) == 1.0 and correlation_time([np.zeros(50)]) == 1.0


def test_common_scale_leaves_every_frequency_and_is_pinned_by_a_fixed_mass():
    """Moving the free log factors along the common scale leaves every mode where it was
    (k / m and c / sqrt(k m) unchanged; at a given load the contact stiffness goes as
    K^(2/3), Eqs. 8 and 17)."""
    case = paper_case().with_defect(None)
    plan = plan_fit(case)
    weights, pinned = plan.common_scale()
    assert not pinned and len(weights) == len(plan.free_parameters)
    lam = math.log(1.7)
    before = modal_analysis(case, cage_steps=8)
    after = modal_analysis(apply_factors(case, plan, lam * np.array(weights)), cage_steps=8)
    # exact up to rounding (the paper's bearing has no clearance, which would add a length)
    np.testing.assert_allclose(after.natural_frequency_hz, before.natural_frequency_hz,
                               rtol=1e-10)
    np.testing.assert_allclose(after.damping_ratio, before.damping_ratio, rtol=1e-10)
    _, pinned = plan_fit(case, fixed=["outer_mass_kg"]).common_scale()
    assert pinned


def test_a_fit_behind_a_housing_holds_what_the_records_do_not_determine():
    """Behind a housing, the joint fit keeps the assembly's directions that the records
    inform less than the prior at the prior, exactly (to the hold's weight), with their
    prior spread, and the fit of the spectra does not get worse for it."""
    stated = paper_case().with_defect(None)
    a = stated.assembly
    truth = replace(stated, assembly=replace(a, outer_mass_kg=1.6 * a.outer_mass_kg),
                    bearing=replace(stated.bearing, load_deflection_factor=(
                        0.6 * stated.bearing.load_deflection_factor)),
                    operating=replace(stated.operating, roughness_force_N=2.0),
                    simulation=SimulationSettings(duration_s=2.0, sample_rate_hz=32768.0,
                                                  rtol=1e-6))
    acc = TransferPath((1200.0, 6000.0), (0.02, 0.015), (1.5, 1.0)).apply(
        simulate(truth).sensor_acceleration, 32768.0, axis=0)
    acc = acc + np.random.default_rng(5).normal(size=acc.shape) * 0.05 * acc.std(axis=0)
    rec = Signal(32768.0, acc[:, 0], acc[:, 1])
    plan = plan_fit(stated)
    mu = np.array([p.mean for p, f in zip(plan.priors, plan.free, strict=True) if f])
    sig = np.array([p.sigma for p, f in zip(plan.priors, plan.free, strict=True) if f])
    band = transfer_band(stated)

    def fit(**changes):
        return fit_transfer_path([rec], stated, plan, [None], band, ["b"],
                                 settings=replace(DEFAULT_SETTINGS, **changes))

    held, free = fit(), fit(transfer_hold_undetermined=False)
    assert held.path is not None and free.path is not None
    assert free.held is not None and free.held.size == 0
    n_held = held.held.shape[0]
    assert 1 <= n_held < mu.size  # some directions are held, not all
    # the held directions are those the records inform less than the prior (the unheld
    # fit's data Jacobian, in prior-whitened factors, at the same point), not others:
    # the best-informed direction is kept free, and the common scale of masses and
    # stiffnesses, which no spectrum sees, is held
    jz = free.jac_data * sig
    assert np.all(np.sum((jz @ held.held.T) ** 2, axis=0) < 2.0)
    top = np.linalg.svd(jz, full_matrices=False)[2][0]
    assert np.linalg.norm(held.held @ top) < 0.1
    scale = np.array(plan.common_scale()[0]) / sig
    assert np.linalg.norm(held.held @ scale) > 0.9 * np.linalg.norm(scale)
    z = (held.log_factors - mu) / sig
    np.testing.assert_allclose(held.held @ z, 0.0, atol=1e-2)  # at the prior
    np.testing.assert_allclose(held.held @ held.held.T, np.eye(n_held), atol=1e-9)
    # held directions keep the prior's spread: a parameter that lies (almost) wholly in
    # them keeps its prior sigma
    inside = np.sum(held.held ** 2, axis=0)
    assert np.any(inside > 0.95)
    np.testing.assert_allclose(held.log_factors_std[inside > 0.95], sig[inside > 0.95],
                               rtol=0.03)
    # the records do not tell the held directions apart: holding costs no fit
    assert held.chi2 <= 1.05 * free.chi2

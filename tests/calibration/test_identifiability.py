"""What the records can and cannot tell a calibration: the residuals' correlation time
(calibration.quality), the common scale of masses and stiffnesses (FitPlan), and the
assembly directions a fit behind a housing holds at the prior (calibration.transfer)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as ss

from spallkit import paper_case
from spallkit.calibration.parameters import plan_fit
from spallkit.calibration.quality import correlation_time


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
    from spallkit.calibration.parameters import apply_factors
    from spallkit.model.modes import modal_analysis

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

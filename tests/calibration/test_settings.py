"""The calibration's settings reach the code they name (a changed threshold changes the
answer), and the defaults are the numbers the calibration was tuned with."""

import dataclasses

import numpy as np
import pytest

from spallkit.calibration.identify import identify_modes
from spallkit.calibration.parameters import Z90, plan_fit
from spallkit.calibration.quality import poor_fit_words
from spallkit.calibration.settings import DEFAULT_SETTINGS, CalibrationSettings
from spallkit.casefile import paper_case


def test_settings_are_frozen_and_replaceable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_SETTINGS.poor_fit_rms = 1.0
    assert dataclasses.replace(DEFAULT_SETTINGS, poor_fit_rms=2.0).poor_fit_rms == 2.0


def test_the_poor_fit_threshold_is_the_settings_one():
    assert poor_fit_words(2.5, "") == ""  # below the default of 3
    words = poor_fit_words(2.5, "", settings=CalibrationSettings(poor_fit_rms=2.0))
    assert "the fit is poor" in words and "(above 2)" in words


def test_identification_takes_its_visibility_threshold_from_the_settings():
    import scipy.signal as ss

    fs, rng = 8192.0, np.random.default_rng(0)
    w = 2 * np.pi * 600.0  # a 600 Hz mode, zeta 0.02, under white force (as in identify)
    system = ss.lti([-w * w, 0, 0], [1, 2 * 0.02 * w, w * w])
    _, y, _ = ss.lsim(system, rng.normal(size=32768), np.arange(32768) / fs)
    band = {"x2": (300.0, 1500.0)}
    (seen,) = identify_modes([y, None], fs, band).modes
    strict = CalibrationSettings(identify_min_improvement=10 * seen.improvement)
    (unseen,) = identify_modes([y, None], fs, band, settings=strict).modes
    assert seen.visible and not unseen.visible
    assert unseen.note == "no resonance stands out of the floor"
    assert unseen.frequency_hz == seen.frequency_hz  # the same fit, judged otherwise


def test_the_default_prior_is_a_factor_of_two_at_90_percent():
    plan = plan_fit(paper_case())
    assert plan.priors[0].sigma == pytest.approx(np.log(2.0) / Z90, rel=0, abs=0)
    wide = plan_fit(paper_case(), settings=CalibrationSettings(prior_factor=4.0))
    assert wide.priors[0].sigma == pytest.approx(2 * plan.priors[0].sigma)

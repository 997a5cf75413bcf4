"""From candidates to an answer: intervals, branch probabilities and size classes."""

import math

import numpy as np
import pytest
from scipy.stats import norm

from spallkit.estimator.settings import DEFAULT_SETTINGS
from spallkit.estimator.verdict import (
    BELOW_RESOLUTION,
    BRANCH_UNCERTAIN,
    NEAR_MULTIPLE,
    NOT_SIZED,
    SIZED,
    judge,
    mixture_interval,
    posterior,
)

S = math.radians(40.0)
ARC = 0.0236  # m per rad of the paper's outer raceway
DEG = math.pi / 180


def test_mixture_interval_of_one_normal_is_its_central_interval():
    lo, hi = mixture_interval(np.array([2.0]), np.array([0.5]), np.array([1.0]), 0.8)
    assert lo == pytest.approx(2.0 - 0.5 * norm.ppf(0.9), abs=1e-3)
    assert hi == pytest.approx(2.0 + 0.5 * norm.ppf(0.9), abs=1e-3)


def test_mixture_interval_of_two_branches_spans_both():
    lo, hi = mixture_interval(np.array([0.0, 10.0]), np.array([0.1, 0.1]),
                              np.array([0.5, 0.5]), 0.9)
    assert lo < 0.0 and hi > 10.0


def test_posterior_is_the_profile_likelihood_of_the_scores():
    p = posterior(np.array([0.01, 0.04, 0.04]))
    assert p.sum() == pytest.approx(1.0)
    assert p[0] / p[1] == pytest.approx(4.0 ** 4)  # (S1 / S0)^(n/2), n = 8


def test_a_clear_answer_is_sized_with_an_interval_that_grows_with_calibration():
    v = judge(np.array([60 * DEG, 100 * DEG]), np.array([0.99, 0.01]), spacing_rad=S,
              timing_std_rad=0.1 * DEG, calibration_std_rad=0.0, events_merged=False,
              arc_m_per_rad=ARC, best_extent_rad=60 * DEG)
    assert v.size_class == SIZED and v.branch_probabilities[1] == pytest.approx(0.99)
    lo, hi = v.interval_rad
    # one candidate with 99 %: width ~ 2 z_0.95 hypot(timing, own floor) (z of 0.9 / 0.99)
    own = math.hypot(0.1 * DEG, DEFAULT_SETTINGS.extent_floor_std_rad)
    assert lo < 60 * DEG < hi
    assert hi - lo == pytest.approx(2 * norm.ppf(1 - 0.05 / 0.99) * own, rel=0.05)
    wider = judge(np.array([60 * DEG, 100 * DEG]), np.array([0.99, 0.01]), spacing_rad=S,
                  timing_std_rad=0.1 * DEG, calibration_std_rad=1.0 * DEG,
                  events_merged=False, arc_m_per_rad=ARC, best_extent_rad=60 * DEG)
    assert wider.interval_rad[1] - wider.interval_rad[0] > hi - lo
    assert "90 % interval" in v.words and "mm" in v.words


def test_merged_events_near_zero_give_an_upper_bound():
    v = judge(np.array([5 * DEG]), np.array([1.0]), spacing_rad=S, timing_std_rad=None,
              calibration_std_rad=0.0, events_merged=True, arc_m_per_rad=ARC,
              best_extent_rad=5 * DEG)
    assert v.size_class == BELOW_RESOLUTION
    assert v.bound_rad[0] == 0.0 and v.bound_rad[1] > 5 * DEG
    assert "at most" in v.words


def test_merged_events_near_a_multiple_give_a_bound_around_it():
    v = judge(np.array([39 * DEG, 41 * DEG]), np.array([0.5, 0.5]), spacing_rad=S,
              timing_std_rad=None, calibration_std_rad=0.0, events_merged=True,
              arc_m_per_rad=ARC, best_extent_rad=41 * DEG)
    assert v.size_class == NEAR_MULTIPLE
    assert v.bound_rad[0] < 40 * DEG < v.bound_rad[1]


def test_a_split_posterior_says_it_cannot_size():
    v = judge(np.array([25 * DEG, 65 * DEG]), np.array([0.55, 0.45]), spacing_rad=S,
              timing_std_rad=0.1 * DEG, calibration_std_rad=0.0, events_merged=False,
              arc_m_per_rad=ARC, best_extent_rad=25 * DEG)
    assert v.size_class == BRANCH_UNCERTAIN and v.words.startswith("cannot size it")
    assert v.interval_rad[0] < 25 * DEG and v.interval_rad[1] > 65 * DEG


def test_a_poor_fit_is_not_sized():
    v = judge(np.array([25 * DEG]), np.array([1.0]), spacing_rad=S, timing_std_rad=0.1 * DEG,
              calibration_std_rad=0.0, events_merged=False, arc_m_per_rad=ARC,
              best_extent_rad=25 * DEG, poor_fit=True)
    assert v.size_class == NOT_SIZED and "calibrate" in v.words


def test_overlapping_events_are_never_a_plain_size():
    # entry and exit overlap near 80 deg: a bound around the multiple, not "sized"
    v = judge(np.array([79.5 * DEG]), np.array([1.0]), spacing_rad=S, timing_std_rad=0.1 * DEG,
              calibration_std_rad=0.0, events_merged=False, arc_m_per_rad=ARC,
              best_extent_rad=79.5 * DEG, overlap=True)
    assert v.size_class == NEAR_MULTIPLE and v.bound_rad[0] < 80 * DEG < v.bound_rad[1]
    short = judge(np.array([60 * DEG]), np.array([1.0]), spacing_rad=S,
                  timing_std_rad=0.1 * DEG, calibration_std_rad=0.0, events_merged=False,
                  arc_m_per_rad=ARC, best_extent_rad=60 * DEG,
                  caveat="the record is too short to trust the branch")
    assert short.size_class == BRANCH_UNCERTAIN and "too short" in short.words

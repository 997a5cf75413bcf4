"""From scored candidates to an honest answer: posterior, interval and size class.

The posterior over the candidates is the profile likelihood of their scores (a score is a
mean squared log-spectral residual, a variance estimate, so its likelihood goes as
``S^(-n/2)``). Each candidate then stands for a normal distribution of the extent around
it, whose standard deviation adds in quadrature:

* the timing's standard error (Stage 1's median over the passes), where the timing is used;
* the calibration's share: the de-/restressing offsets at both edges depend on the
  load-deflection factor and the load (:meth:`ForwardModel.offset_std_rad`);
* the estimator's own error within the right branch (``extent_floor_std_rad``, set on the
  tuning stream).

The interval is the central ``interval_level`` interval of that mixture (quantiles of its
distribution function), so that a doubt between branches widens it instead of being hidden
behind one number. Where the entry and exit events cannot be separated, the answer is a
bound, not a size: "below resolution" near zero, "near a multiple of the ball spacing" at
``k s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from .settings import DEFAULT_SETTINGS, EstimatorSettings

SIZED = "sized"
BRANCH_UNCERTAIN = "branch uncertain"
NOT_SIZED = "not sized"
BELOW_RESOLUTION = "below resolution"
NEAR_MULTIPLE = "near a multiple of the ball spacing"


def posterior(scores: np.ndarray, *, settings: EstimatorSettings = DEFAULT_SETTINGS
              ) -> np.ndarray:
    """Posterior over candidates from their scores: the profile likelihood
    ``S^(-n/2)`` with ``n = effective_points``, normalised (flat prior).

    Examples
    --------
    >>> p = posterior(np.array([0.01, 0.02]))
    >>> round(float(p[0]), 3)  # 2^4 : 1
    0.941
    """
    logl = -0.5 * settings.effective_points * np.log(np.maximum(scores, 1e-12))
    w = np.exp(logl - logl.max())
    return w / w.sum()


def mixture_interval(centers: np.ndarray, stds: np.ndarray, weights: np.ndarray,
                     level: float) -> tuple[float, float]:
    """Central ``level`` interval of a mixture of normal distributions.

    Examples
    --------
    >>> lo, hi = mixture_interval(np.array([0.0]), np.array([1.0]), np.array([1.0]), 0.9)
    >>> round(lo, 3), round(hi, 3)
    (-1.645, 1.645)
    """
    w = np.asarray(weights, float) / np.sum(weights)
    lo_all = float(np.min(centers - 8 * stds))
    hi_all = float(np.max(centers + 8 * stds))
    x = np.linspace(lo_all, hi_all, 20001)
    cdf = np.sum(w[:, None] * ndtr((x[None, :] - centers[:, None]) / stds[:, None]), axis=0)
    tail = 0.5 * (1.0 - level)
    return float(np.interp(tail, cdf, x)), float(np.interp(1.0 - tail, cdf, x))


@dataclass(frozen=True)
class Verdict:
    """The answer's uncertainty: interval (rad), branch probabilities and size class."""

    interval_rad: tuple[float, float]
    branch_probabilities: dict
    size_class: str
    bound_rad: tuple[float, float] | None  # the bound of a bound-only answer
    words: str  # the answer in words, for the text line and the figure headline
    #: standard deviation of the extent around each candidate (the mixture's), rad
    std_rad: float = float("nan")


def near_a_multiple(extent_rad: float, spacing_rad: float, *,
                    settings: EstimatorSettings = DEFAULT_SETTINGS) -> bool:
    """Whether an extent lies within ``degenerate_rad`` of a multiple of the ball spacing,
    where entry and exit overlap and the timing cannot tell the branches apart."""
    m = extent_rad % spacing_rad
    return min(m, spacing_rad - m) < settings.degenerate_rad


def judge(extents_rad: np.ndarray, probabilities: np.ndarray, *, spacing_rad: float,
          timing_std_rad: float | None, calibration_std_rad: float, events_merged: bool,
          arc_m_per_rad: float, best_extent_rad: float, poor_fit: bool = False,
          depth_coupled: bool = False, overlap: bool = False, caveat: str = "",
          model_std_rad: float = 0.0, other_std_rad: np.ndarray | None = None,
          settings: EstimatorSettings = DEFAULT_SETTINGS) -> Verdict:
    """Interval, branch probabilities and size class of an estimate.

    ``timing_std_rad`` is None where the timing is not used (merged events); then the
    within-branch spread is ``close_extent_std_rad``. ``poor_fit``: no candidate
    reproduces the record, so no size is given ("not sized"). ``depth_coupled``: balls
    can reach the defect floor and the depth was searched, which widens the spread.
    ``overlap``: entry and exit overlap (a size near a multiple of the spacing), so the
    timing does not separate the branches there; ``caveat``: another reason not to trust
    the posterior, in words ("" for none: e.g. too few passes, or a calibration the
    record contradicts). Neither gives a "sized" answer. ``model_std_rad``: a
    further spread of the model's own, in quadrature (the race's and its transfer path's,
    :meth:`~spallkit.estimator.forward.ForwardModel.model_std_rad`, and a housing fitted
    on the record's, ``housing_model_std_rad``). ``other_std_rad``: per candidate, the
    spread of candidates that another model scored (finite; NaN for this model's own),
    for a posterior over the candidates of two models (a calibration the record does not
    confirm, and the same assembly with its frequencies free).
    """
    st, s = settings, spacing_rad
    own = st.close_extent_std_rad if timing_std_rad is None else math.hypot(
        timing_std_rad if math.isfinite(timing_std_rad) else st.close_extent_std_rad,
        st.extent_floor_std_rad)
    if depth_coupled:
        own = math.hypot(own, st.floor_contact_std_rad)
    std = math.hypot(math.hypot(own, calibration_std_rad), model_std_rad)
    e = np.asarray(extents_rad, float)
    p = np.asarray(probabilities, float)
    stds = np.full(e.size, std)
    if other_std_rad is not None:
        other = np.asarray(other_std_rad, float)
        stds = np.where(np.isfinite(other), other, stds)
    lo, hi = mixture_interval(e, stds, p, st.interval_level)
    lo = max(lo, 0.0)
    branches: dict[int, float] = {}
    for ei, pi in zip(e, p, strict=True):
        k = int(ei // s)
        branches[k] = branches.get(k, 0.0) + float(pi)
    branches = dict(sorted(branches.items()))
    best_k = int(best_extent_rad // s)
    deg = math.degrees

    def mm(x):
        return x * arc_m_per_rad * 1e3

    alternatives = ", ".join(f"k = {k}: {q:.2f}" for k, q in branches.items() if q > 0.02)
    if poor_fit:
        size_class, bound = NOT_SIZED, (lo, hi)
        words = ("cannot size it: no candidate defect reproduces the record; calibrate the "
                 "model on a healthy baseline of the same machine")
    elif (events_merged or overlap) and hi < 0.5 * s:
        size_class, bound = BELOW_RESOLUTION, (0.0, hi)
        words = (f"a defect below the resolution of entry-exit timing: at most "
                 f"{deg(hi):.1f} deg ({mm(hi):.2f} mm), entry and exit events merge")
    elif (events_merged or overlap) and round(lo / s) == round(hi / s) \
            and round(hi / s) >= 1 and abs(hi - lo) < s:
        k = int(round(hi / s))
        size_class, bound = NEAR_MULTIPLE, (lo, hi)
        words = (f"a defect near {k} ball spacings ({deg(k * s):.0f} deg): between "
                 f"{deg(lo):.1f} and {deg(hi):.1f} deg ({mm(lo):.2f} to {mm(hi):.2f} mm); "
                 "entry and exit events merge there")
    elif branches.get(best_k, 0.0) >= st.sized_probability and not (overlap or caveat):
        size_class, bound = SIZED, None
        words = (f"{deg(best_extent_rad):.1f} deg ({mm(best_extent_rad):.2f} mm), "
                 f"90 % interval {deg(lo):.1f} to {deg(hi):.1f} deg "
                 f"({mm(lo):.2f} to {mm(hi):.2f} mm)")
    else:
        size_class, bound = BRANCH_UNCERTAIN, (lo, hi)
        why = ("entry and exit events cannot be separated in this record" if events_merged
               else "entry and exit overlap near a multiple of the ball spacing" if overlap
               else caveat if caveat
               else "the mode frequencies do not single out one branch")
        words = (f"cannot size it: {why}, so the size is known only to a multiple of the "
                 f"ball spacing ({deg(s):.0f} deg; branches {alternatives}); 90 % interval "
                 f"{deg(lo):.1f} to {deg(hi):.1f} deg ({mm(lo):.2f} to {mm(hi):.2f} mm), "
                 f"most likely {deg(best_extent_rad):.1f} deg")
    return Verdict((lo, hi), branches, size_class, bound, words, std)

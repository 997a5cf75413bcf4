"""Records of one defect, together: one answer from several single-record estimates.

Each record's estimate (:func:`~spallkit.estimator.estimate.estimate_defect`) is a
posterior over its candidates, each standing for a normal distribution of the extent
around it (:mod:`~spallkit.estimator.verdict`): a likelihood of the extent ``L_i(e)``
under a flat prior. Records of the same defect multiply their likelihoods, but only if
their errors are independent and as stated; the model's own error is common to them all,
so ten records must not claim ten times the certainty. The product is therefore tempered
(a power posterior, ``prod_i L_i(e)^(1/kappa)``) by the Birge ratio of the records' point
answers, the reduced chi-square of their scatter about the weighted mean given their
stated spreads (R. T. Birge, Phys. Rev. 40, 1932, 207; the same inflation of a fit's
covariance as :mod:`spallkit.calibration.fit`): ``kappa = max(1, chi2 / (N - 1))``. Where
the records agree within what each states, the product stands; where they scatter more,
every record's certainty is divided by that much (for normal likelihoods, each variance is
multiplied by ``kappa``), the branches' probabilities included. The estimator's own
error within a branch (``extent_floor_std_rad``, the model's) is common to every record: it
is taken out of each record's spread and added once to the product, so that no number of
records makes the interval narrower than the model allows.

Records that answer "not sized" (no candidate reproduces them) carry no size and are left
out, as are records without a detected fault; the answer says so. A record whose model is
in doubt (``model_caveat``: a calibration the record contradicts) is combined, but the
doubt is common to the machine's records, so the combination is never "sized" then.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.special import logsumexp

from .result import EstimateResult
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .verdict import BRANCH_UNCERTAIN, NOT_SIZED, SIZED, near_a_multiple

#: Resolution of the common extent grid, rad (0.02 deg).
GRID_STEP_RAD = math.radians(0.02)
#: Of a 90 % interval: half-width / z.
_Z90 = 1.6448536269514722


@dataclass(frozen=True)
class CombinedEstimate:
    """One answer for records of one defect (:func:`combine_estimates`), SI units."""

    success: bool
    answer: str
    size_class: str
    extent_rad: float | None
    extent_interval_rad: tuple[float, float] | None
    branch_probabilities: dict
    tempering: float  # kappa, the Birge ratio of the records' answers (>= 1)
    used: tuple[int, ...]  # indices of the records combined
    records: tuple[EstimateResult, ...] = field(repr=False, default=())
    names: tuple[str, ...] = ()
    mm_per_rad: float = float("nan")
    method: str = ("likelihoods of the records multiplied, tempered by the Birge ratio of "
                   "their answers (spallkit.estimator.combine)")

    @property
    def extent_deg(self) -> float | None:
        return None if self.extent_rad is None else math.degrees(self.extent_rad)

    @property
    def extent_mm(self) -> float | None:
        return None if self.extent_rad is None else self.extent_rad * self.mm_per_rad

    def to_dict(self) -> dict:
        iv = self.extent_interval_rad
        return {
            "success": self.success, "answer": self.answer, "size_class": self.size_class,
            "extent_deg": self.extent_deg, "extent_mm": self.extent_mm,
            "extent_interval_deg": None if iv is None else [math.degrees(v) for v in iv],
            "extent_interval_mm": None if iv is None else [v * self.mm_per_rad for v in iv],
            "branch_probabilities": {str(k): v for k, v in self.branch_probabilities.items()},
            "tempering": self.tempering, "method": self.method,
            "records": [{"name": n, "used": i in self.used, **r.to_dict()}
                        for i, (n, r) in enumerate(zip(self.names, self.records,
                                                       strict=True))],
        }


def _log_likelihood(res: EstimateResult, grid: np.ndarray, common_rad: float
                    ) -> np.ndarray:
    """``log L_i`` of one record on ``grid`` (rad): its candidates' normal mixture, with
    the spread that is the record's own (its stated spread less the common part)."""
    c = [x for x in res.candidates if x.feasible and x.probability > 0]
    e = np.array([x.extent_rad for x in c])
    p = np.array([x.probability for x in c])
    p = p / p.sum()
    std = _own(res.extent_std_rad, common_rad)
    z = (grid[None, :] - e[:, None]) / std
    return logsumexp(-0.5 * z ** 2 + np.log(p)[:, None], axis=0) - math.log(
        std * math.sqrt(2 * math.pi))


def combine_estimates(results: Sequence[EstimateResult], *, spacing_rad: float,
                      names: Sequence[str] | None = None,
                      settings: EstimatorSettings = DEFAULT_SETTINGS) -> CombinedEstimate:
    """One answer for records of one defect (see the module docstring).

    Parameters
    ----------
    results : sequence of EstimateResult
        The single-record estimates, each unchanged.
    spacing_rad : float
        The bearing's ball spacing (the branches are ``floor(extent / spacing)``).
    names : sequence of str, optional
        The records' names.

    Returns
    -------
    CombinedEstimate

    Examples
    --------
    >>> from spallkit.estimator.search import Candidate
    >>> def one(deg):  # a record sure of its branch, 1 deg spread
    ...     c = Candidate(math.radians(deg), 0, "direct", score=0.1, probability=1.0)
    ...     return EstimateResult(True, "", {"detected": True}, extent_rad=c.extent_rad,
    ...                           candidates=(c,), size_class="sized", mm_per_rad=30.0,
    ...                           extent_std_rad=math.radians(1.0))
    >>> both = combine_estimates([one(20.0), one(20.4)], spacing_rad=math.radians(40))
    >>> round(both.extent_deg, 1), both.size_class, round(both.tempering, 2)
    (20.2, 'sized', 1.0)
    """
    names = tuple(names) if names is not None else tuple(f"record {i + 1}"
                                                         for i in range(len(results)))
    mm = next((r.mm_per_rad for r in results if math.isfinite(r.mm_per_rad)), math.nan)
    used = tuple(i for i, r in enumerate(results)
                 if r.extent_rad is not None and r.size_class != NOT_SIZED
                 and r.extent_std_rad is not None and any(c.feasible for c in r.candidates))
    left = [names[i] for i in range(len(results)) if i not in used]
    why = f"; left out (no fault, or not sized): {', '.join(left)}" if left else ""
    if not used:
        return CombinedEstimate(True, "no record gives a size to combine" + why, NOT_SIZED,
                                None, None, {}, 1.0, (), tuple(results), names, mm)
    races = sorted({getattr(results[i], "race", None) or "outer" for i in used})
    if len(races) > 1:  # an outer- and an inner-race spall are two defects, not one
        each = ", ".join(f"{names[i]}: {getattr(results[i], 'race', None) or 'outer'}"
                         for i in used)
        return CombinedEstimate(True, "the records show defects on different races "
                                f"({each}): they are not one defect, so they are not "
                                "combined" + why, NOT_SIZED, None, None, {}, 1.0, (),
                                tuple(results), names, mm)
    top = max(max(c.extent_rad for c in results[i].candidates if c.feasible) for i in used)
    grid = np.arange(0.0, top + 6 * max(results[i].extent_std_rad for i in used),
                     GRID_STEP_RAD)
    # the model's own error is common to the records too: the inner race's, and its
    # timing through the case's transfer path (EstimateResult.model_std_rad)
    own = max(getattr(results[i], "model_std_rad", 0.0) for i in used)
    if races == ["inner"]:
        own = max(own, settings.inner_model_std_rad)
    common = math.hypot(settings.extent_floor_std_rad, own)
    logs = np.array([_log_likelihood(results[i], grid, common) for i in used])
    # the Birge ratio of the records' answers about their weighted mean
    best = np.array([results[i].extent_rad for i in used])
    sd = np.array([_own(_answer_std(results[i]), common) for i in used])
    w = 1.0 / sd ** 2
    mean = float(np.sum(w * best) / np.sum(w))
    chi2 = float(np.sum(w * (best - mean) ** 2))
    kappa = max(1.0, chi2 / (len(used) - 1)) if len(used) > 1 else 1.0
    total = logs.sum(axis=0) / kappa
    post = np.exp(total - total.max())
    # the model's own error is common to the records: it does not average out, so it is
    # added once, to the product (a convolution with its normal)
    half = int(math.ceil(5 * common / GRID_STEP_RAD))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * GRID_STEP_RAD / common) ** 2)
    post = np.convolve(np.pad(post, half), kernel, mode="valid")
    post /= post.sum()
    cdf = np.cumsum(post)
    tail = 0.5 * (1.0 - settings.interval_level)
    lo = float(np.interp(tail, cdf, grid))
    hi = float(np.interp(1.0 - tail, cdf, grid))
    e_best = float(grid[int(np.argmax(post))])
    k = np.floor(grid / spacing_rad).astype(int)
    branches = {int(b): float(post[k == b].sum()) for b in np.unique(k)
                if post[k == b].sum() > 1e-4}
    k_best = int(e_best // spacing_rad)
    deg = math.degrees

    def mm_(x):
        return x * mm

    merged = any(results[i].size_class not in (SIZED, BRANCH_UNCERTAIN) for i in used)
    # a doubt about the model itself (a calibration a record contradicts) is common to the
    # records: however many agree, it stays, so the combination is not sized either
    doubt = next((results[i].model_caveat for i in used if results[i].model_caveat), "")
    # as for one record: a size near a multiple of the spacing, where entry and exit
    # overlap, does not single out its branch, however many records agree on it
    near = near_a_multiple(e_best, spacing_rad, settings=settings)
    how = (f"{len(used)} records combined"
           + (f", their certainty divided by {kappa:.2f} (they scatter more than each "
              "states)" if kappa > 1 else "") + why)
    if branches.get(k_best, 0.0) >= settings.sized_probability and not (merged or near
                                                                          or doubt):
        size_class = SIZED
        words = (f"{deg(e_best):.1f} deg ({mm_(e_best):.2f} mm), 90 % interval "
                 f"{deg(lo):.1f} to {deg(hi):.1f} deg ({mm_(lo):.2f} to {mm_(hi):.2f} mm); "
                 + how)
    else:
        size_class = BRANCH_UNCERTAIN
        alternatives = ", ".join(f"k = {b}: {q:.2f}" for b, q in branches.items() if q > 0.02)
        reason = ("entry and exit merge in some records" if merged
                  else "entry and exit overlap near a multiple of the ball spacing" if near
                  else f"for some records {doubt}" if doubt
                  else "the records together do not single out one branch")
        words = (f"cannot size it: {reason} (branches {alternatives}); 90 % interval "
                 f"{deg(lo):.1f} to {deg(hi):.1f} deg ({mm_(lo):.2f} to {mm_(hi):.2f} mm), "
                 f"most likely {deg(e_best):.1f} deg; " + how)
    return CombinedEstimate(True, words, size_class, e_best, (lo, hi), branches, kappa,
                            used, tuple(results), names, mm)


def combine_normals(values: np.ndarray, stds: np.ndarray, common: float
                    ) -> tuple[float, float, float]:
    """The same combination for answers summarised as normals (``values`` with standard
    deviations ``stds``, any unit, ``common`` the model's share of each): ``(value, std,
    kappa)``, the tempered product of the records' own parts with the common part added
    once. What :mod:`spallkit.fleet` uses across a machine's consecutive records.

    Examples
    --------
    >>> v, s, k = combine_normals(np.array([5.0, 5.0]), np.array([0.5, 0.5]), 0.3)
    >>> round(v, 3), round(s, 3), k  # own 0.4 each: 0.4 / sqrt(2), and 0.3 once
    (5.0, 0.412, 1.0)
    """
    own = np.array([_own(float(x), common) for x in stds])
    w = 1.0 / own ** 2
    mean = float(np.sum(w * values) / np.sum(w))
    chi2 = float(np.sum(w * (values - mean) ** 2))
    kappa = max(1.0, chi2 / (values.size - 1)) if values.size > 1 else 1.0
    return mean, math.sqrt(kappa / np.sum(w) + common ** 2), kappa


def _own(std: float, common: float) -> float:
    """The part of a spread ``std`` that is a record's own, not the ``common`` model
    error (at least a quarter of it)."""
    return math.sqrt(max(std ** 2 - common ** 2, (0.25 * std) ** 2))


def _answer_std(res: EstimateResult) -> float:
    """A record's stated spread of its answer: its 90 % interval's half-width over z, and
    at least the within-candidate spread."""
    if res.extent_interval_rad is None:
        return res.extent_std_rad
    lo, hi = res.extent_interval_rad
    return max(0.5 * (hi - lo) / _Z90, res.extent_std_rad)

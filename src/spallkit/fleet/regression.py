"""Robust weighted regression of defect size against time, with change points.

The model of one machine's sizes ``y_i`` (mm) at times ``t_i`` (days) is a continuous
piecewise-linear curve, a line with ``m`` hinges (segmented regression; Muggeo 2003,
*Statistics in Medicine* 22, 3055-3071)::

    y(t) = a + b t + sum_j c_j max(0, t - tau_j),    m = 0, 1 or 2

**Weights.** Each size comes with the estimator's 90 % interval ``[lo, hi]``; its width
gives a standard error ``sigma_i = (hi - lo) / (2 z_0.95)``. Dividing each row of the
regression by ``sigma_i`` (whitening, as weighted least squares does) makes the errors
of equal scale, so that a record with a wide interval counts for less (Carroll and
Ruppert 1988, *Transformation and Weighting in Regression*, ch. 2).

**Robustness.** The whitened rows are fitted by Huber's M-estimator (Huber 1964, *Ann.
Math. Statist.* 35, 73-101; Huber 1981, *Robust Statistics*, ch. 7), with Huber's proposal
2 for the scale: statsmodels ``RLM`` with ``HuberT`` and ``HuberScale``. A record sized on
the wrong branch (a whole ball spacing off, near a multiple of the spacing) is then down-
weighted instead of bending the trend. Huber's loss is convex, so the fit has one optimum
whatever its start. The scale is estimated, not taken as 1: the intervals include a
calibration share that is common to all the records of a machine and cancels in a slope, so
the scatter about the trend may well be smaller than the intervals say (then the growth
interval is narrower). scipy's Theil-Sen and Siegel estimators take no weights, which is
why they are not used.

**Intervals.** The covariance is Huber's H1 sandwich estimate (statsmodels' default); the
90 % intervals use Student's t with ``n - p`` degrees of freedom, the usual small-sample
allowance (Huber 1981, sec. 7.6). They are conditional on the chosen change points.

**Change points.** Hinges are added one at a time (at most two), each at the time, among
the records' times and the midpoints between them, with at least
``MIN_SEGMENT`` records on each side, that fits best. One is kept when it
makes growth faster (``c_j > 0``) and lowers the Schwarz criterion (BIC) by at least
``BIC_MARGIN``. The criterion is the robust one of Machado (1993, *Econometric Theory* 9,
478-493): twice the Huber objective ``sum rho(r_i / s)`` in place of the Gaussian deviance,
with the scale ``s`` of the larger model, plus ``k ln n`` (a hinge costs two parameters:
its place and its slope change). Huber's ``rho`` is minus the log density of his least
favourable distribution, so this is a deviance (Huber 1964).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: the estimator's intervals are central 90 % intervals
Z90 = float(stats.norm.ppf(0.95))
#: fewest sized records for a trend (a line and a scale, and two degrees of freedom left)
MIN_POINTS = 4
#: fewest records on each side of a change point
MIN_SEGMENT = 3
#: most change points per machine
MAX_CHANGE_POINTS = 2
#: a change point must lower the robust BIC by this much: 6 is "strong" evidence on the
#: scale of Kass and Raftery (1995, J. Am. Stat. Assoc. 90, 773-795); a smaller margin
#: finds kinks in straight trends too often (tests/fleet/test_fleet_trend.py measures it)
BIC_MARGIN = 6.0
#: smallest standard error of one size, mm: keeps a zero-width interval from taking all
#: the weight
SIGMA_FLOOR_MM = 1e-3


@dataclass(frozen=True)
class SegmentedFit:
    """A fitted size-time curve: parameters ``(a, b, c_1, ...)`` in mm and mm/day."""

    params: np.ndarray
    cov: np.ndarray
    hinges_days: tuple[float, ...]
    scale: float  # robust scale of the whitened residuals (1: the intervals are honest)
    df: int  # residual degrees of freedom
    weights: np.ndarray  # Huber's weight of each record (1: fully used)

    def design(self, t_days: np.ndarray) -> np.ndarray:
        return design(np.asarray(t_days, float), self.hinges_days)

    def mean(self, t_days) -> tuple[np.ndarray, np.ndarray]:
        """Fitted size (mm) at ``t_days`` and its standard error."""
        x = self.design(np.atleast_1d(t_days))
        se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", x, self.cov, x), 0.0))
        return x @ self.params, se

    @property
    def quantile(self) -> float:
        """Student's t for a central 90 % interval."""
        return float(stats.t.ppf(0.95, self.df)) if self.df > 0 else math.inf

    def rate(self, segment: int = -1) -> tuple[float, float]:
        """Growth rate (mm/day) of a segment (default the latest) and its standard error."""
        n = len(self.hinges_days)
        k = n + 1 + segment if segment < 0 else segment
        g = np.zeros(self.params.size)
        g[1] = 1.0
        g[2:2 + k] = 1.0
        return float(g @ self.params), float(math.sqrt(max(g @ self.cov @ g, 0.0)))

    def rate_interval(self, segment: int = -1) -> tuple[float, float, float]:
        """Growth rate and its 90 % interval, mm/day."""
        r, se = self.rate(segment)
        q = self.quantile
        return r, r - q * se, r + q * se


def design(t: np.ndarray, hinges: tuple[float, ...]) -> np.ndarray:
    """Columns ``1, t, max(0, t - tau_1), ...``."""
    cols = [np.ones_like(t), t] + [np.maximum(t - h, 0.0) for h in hinges]
    return np.column_stack(cols)


def sigma_from_interval(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Standard error of a size from its central 90 % interval.

    Examples
    --------
    >>> [round(float(v), 3) for v in sigma_from_interval(np.array([4.0]), np.array([5.0]))]
    [0.304]
    """
    return np.maximum((np.asarray(high) - np.asarray(low)) / (2.0 * Z90), SIGMA_FLOOR_MM)


@dataclass(frozen=True)
class _Fit:
    """What the search needs of one fit (whitened residuals, Huber weights)."""

    params: np.ndarray
    cov: np.ndarray
    scale: float
    df_resid: float
    weights: np.ndarray
    resid: np.ndarray


def _rlm(t: np.ndarray, y: np.ndarray, sigma: np.ndarray, hinges: tuple[float, ...]) -> _Fit:
    import statsmodels.api as sm

    w = 1.0 / sigma
    x = design(t, hinges) * w[:, None]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # an exact fit has zero scale: handled below
        try:
            r = sm.RLM(y * w, x, M=sm.robust.norms.HuberT()).fit(
                scale_est=sm.robust.scale.HuberScale(), cov="H1", maxiter=100)
            if r.scale > 0 and np.all(np.isfinite(r.params)):
                return _Fit(np.asarray(r.params), np.asarray(r.cov_params()), float(r.scale),
                            float(r.df_resid), np.asarray(r.weights), np.asarray(r.resid))
        except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
            pass
        # The sizes lie exactly on the curve (no scatter to be robust against): least
        # squares gives the same curve, with a tiny scale instead of a division by zero.
        r = sm.WLS(y * w, x).fit()
    scale = max(float(np.sqrt(max(r.scale, 0.0))), 1e-9)
    return _Fit(np.asarray(r.params), np.asarray(r.cov_params()) if r.scale > 0 else
                np.zeros((x.shape[1],) * 2), scale, float(r.df_resid), np.ones(y.size),
                np.asarray(r.resid))


def _objective(result: _Fit, scale: float) -> float:
    """``sum rho(r_i / s)`` of a fit, at a given scale (Huber's rho, t = 1.345)."""
    import statsmodels.api as sm

    return float(np.sum(sm.robust.norms.HuberT().rho(result.resid / scale)))


def _candidates(t: np.ndarray, taken: tuple[float, ...]) -> list[float]:
    times = np.unique(t)
    grid = np.unique(np.concatenate([times, 0.5 * (times[1:] + times[:-1])]))
    bounds = np.sort(np.array([t.min() - 1.0, *taken, t.max() + 1.0]))
    out = []
    for tau in grid:
        lo, hi = bounds[np.searchsorted(bounds, tau) - 1], bounds[np.searchsorted(bounds, tau)]
        inside = (t > lo) & (t < hi)  # the segment tau would split
        if (np.count_nonzero(inside & (t < tau)) >= MIN_SEGMENT
                and np.count_nonzero(inside & (t > tau)) >= MIN_SEGMENT
                and tau not in taken):
            out.append(float(tau))
    return out


def _refine(t, y, s, hinges, tau, scale, grid):
    """The hinge's place between its neighbours on the grid (Brent's bounded search of the
    Huber objective at the fixed scale): the grid alone would put it on a record's time
    or half-way between two, and the slope after it would pay for that."""
    from scipy.optimize import minimize_scalar

    grid = np.sort(grid)
    i = int(np.searchsorted(grid, tau))
    lo = grid[i - 1] if i > 0 else tau
    hi = grid[i + 1] if i + 1 < grid.size else tau
    if not hi > lo:
        return tau, _rlm(t, y, s, tuple(sorted((*hinges, tau))))

    def cost(x: float) -> float:
        return _objective(_rlm(t, y, s, tuple(sorted((*hinges, x)))), scale)

    found = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-3 * (hi - lo)})
    best = float(found.x) if found.fun < cost(tau) else tau
    return best, _rlm(t, y, s, tuple(sorted((*hinges, best))))


def fit_segmented(t_days, size_mm, sigma_mm, *, max_change_points: int = MAX_CHANGE_POINTS
                  ) -> SegmentedFit:
    """Fit the size-time curve of one machine (see the module docstring).

    Parameters
    ----------
    t_days : array_like
        Times of the records, days from any origin.
    size_mm : array_like
        Sizes (mm).
    sigma_mm : array_like
        Their standard errors (mm), e.g. :func:`sigma_from_interval`.
    max_change_points : int, optional
        At most this many hinges (0: a straight line).

    Returns
    -------
    SegmentedFit

    Examples
    --------
    Growth at 0.05 mm/day, then 0.15 mm/day from day 50, with one gross outlier:

    >>> t = np.arange(0.0, 91.0, 7.5)
    >>> y = 2.0 + 0.05 * t + 0.10 * np.maximum(t - 50.0, 0.0)
    >>> y = y + np.tile([0.03, -0.03], 7)[:t.size]
    >>> y[4] += 16.5  # one record a ball spacing off
    >>> fit = fit_segmented(t, y, np.full(t.size, 0.1))
    >>> [round(h) for h in fit.hinges_days], round(fit.rate()[0], 3)
    ([50], 0.151)
    """
    t = np.asarray(t_days, float)
    y = np.asarray(size_mm, float)
    s = np.asarray(sigma_mm, float)
    if t.size < MIN_POINTS:
        raise ValueError(f"a trend needs at least {MIN_POINTS} sized records, got {t.size}")
    hinges: tuple[float, ...] = ()
    current = _rlm(t, y, s, hinges)
    for _ in range(max_change_points):
        if t.size - (len(hinges) + 3) < 2:  # keep two degrees of freedom
            break
        trials = [(tau, _rlm(t, y, s, tuple(sorted((*hinges, tau)))))
                  for tau in _candidates(t, hinges)]
        if not trials:
            break
        scale = min(r.scale for _, r in trials)  # the scale of the larger model
        if not scale > 0:
            break
        tau, best = min(trials, key=lambda tr: _objective(tr[1], scale))
        new = tuple(sorted((*hinges, tau)))
        slope_change = best.params[2 + new.index(tau)]
        gain = 2.0 * (_objective(current, scale) - _objective(best, scale)) - 2.0 * math.log(
            t.size)
        if slope_change <= 0.0 or gain < BIC_MARGIN:
            break
        tau, current = _refine(t, y, s, hinges, tau, scale, [tr[0] for tr in trials])
        hinges = tuple(sorted((*hinges, tau)))
    return SegmentedFit(params=current.params, cov=current.cov, hinges_days=hinges,
                        scale=current.scale, df=int(round(current.df_resid)),
                        weights=current.weights)


def first_crossing(t_grid: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """The first time on ``t_grid`` at which ``values`` reaches ``level`` (linear
    interpolation between grid points); None if it never does.

    Examples
    --------
    >>> first_crossing(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0]), 1.5)
    1.5
    """
    above = np.flatnonzero(values >= level)
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t_grid[0])
    t0, t1, v0, v1 = t_grid[i - 1], t_grid[i], values[i - 1], values[i]
    return float(t0 + (level - v0) / (v1 - v0) * (t1 - t0))


def limit_crossing(fit: SegmentedFit, limit_mm: float, start_days: float, end_days: float,
                   steps: int = 4001) -> tuple[float | None, float | None, float | None]:
    """When the fitted size reaches ``limit_mm``: ``(estimate, low, high)`` in days.

    The interval is the inverse-prediction (Fieller) interval: the times at which the
    limit lies inside the 90 % confidence band of the fitted curve (Fieller 1954, *J. R.
    Stat. Soc. B* 16, 175-185; Draper and Smith 1998, *Applied Regression Analysis*, sec.
    3.2). It is found on a grid rather than by solving Fieller's quadratic so that the same
    code serves a curve with hinges. ``low`` is where the band's upper edge reaches
    the limit, ``high`` where its lower edge does; each is None when it does not happen
    between ``start_days`` and ``end_days`` (the horizon).

    Examples
    --------
    >>> t = np.arange(0.0, 60.0, 6.0)
    >>> fit = fit_segmented(t, 2.0 + 0.1 * t + np.tile([0.05, -0.05], 5), np.full(10, 0.1))
    >>> [round(d, 1) for d in limit_crossing(fit, 10.0, 0.0, 120.0)]  # truth: day 80
    [80.3, 79.2, 81.3]
    """
    grid = np.linspace(start_days, end_days, steps)
    mean, se = fit.mean(grid)
    q = fit.quantile
    if not math.isfinite(q):
        return first_crossing(grid, mean, limit_mm), None, None
    return (first_crossing(grid, mean, limit_mm), first_crossing(grid, mean + q * se, limit_mm),
            first_crossing(grid, mean - q * se, limit_mm))

"""Fault evidence in a squared envelope spectrum: harmonic combs with a stated false-alarm
rate.

A family (BPFO, BPFI, 2xBSF, FTF) is present when its lines together stand above the
envelope spectrum's floor by more than noise reaches. The spectrum is divided by its
running median, so that each bin of a noise-only envelope is an exponential variable of
mean 1 (a periodogram bin of a Gaussian-like envelope is chi-squared with two degrees of
freedom; Randall & Antoni, MSSP 25 (2011) 485, Sec. 3.4, for the squared envelope, and
S. M. Kay, *Fundamentals of Statistical Signal Processing II: Detection Theory* (1998),
Sec. 9.4, for the periodogram detector). The comb statistic is the sum of the normalised
bins at a family's ``L`` lines but the largest: one strong line that is no fault (mains
interference, a line of another machine) then cannot make a comb, and "a single line is not
a fault signature". Under noise it is the sum of the ``L - 1`` smallest of ``L`` unit
exponentials, which by Renyi's representation of exponential order statistics (H. A.
David and H. N. Nagaraja, *Order Statistics*, 3rd ed. (2003), Sec. 2.5) is a weighted sum
of independent exponentials: a hypoexponential variable, whose tail is a matrix
exponential of its phase-type generator. The statistic is scanned over the speed ratio
``r`` (the true fault order is the geometric one times ``r``: slip, and the speed error
where the speed is the case file's), and the smallest tail probability found is multiplied
by the number of independent positions scanned (Bonferroni), so the false-alarm rate
stated is an upper bound. Shaft harmonics are discrete components, not bearing faults:
where the speed is measured, lines that fall on them are left out.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.ndimage

from ..signal.averaging import parabolic_vertex
from .bands import PART, FaultOrders, family_lines, line_label

_LN2 = math.log(2.0)


@dataclass(frozen=True)
class Line:
    """One line of a family as found: where it was expected, where it is, how strong."""

    label: str
    harmonic: int
    sideband: int
    expected_order: float  # at the comb's best speed ratio
    order: float  # the spectrum's peak near it (sub-bin)
    level_db: float  # above the local floor (the running median)
    masked: bool  # on a shaft harmonic: left out of the statistic

    def to_dict(self, shaft_speed_hz: float) -> dict:
        return {"label": self.label, "harmonic": self.harmonic, "sideband": self.sideband,
                "order": self.order, "frequency_hz": self.order * shaft_speed_hz,
                "level_db": self.level_db, "counted": not self.masked}


@dataclass(frozen=True)
class FamilyEvidence:
    """The evidence for one fault family in one envelope spectrum."""

    family: str
    expected_order: float  # the geometric fundamental
    measured_order: float  # the fundamental at the best speed ratio, refined on the lines
    ratio: float  # measured / expected
    statistic: float  # the comb sum at the best ratio (its strongest line left out)
    n_lines: int  # lines counted there
    trials: float  # distinct bin sets scanned (Bonferroni factor, before the tests')
    p_value: float  # tail probability at the best ratio times ``trials`` (capped at 1)
    detectable_db: float  # the level of each line of a comb that would just be significant
    lines: tuple[Line, ...]
    sidebands: bool  # the comb counted sidebands

    @property
    def part(self) -> str:
        return PART[self.family]

    def strength_db(self) -> float:
        """Mean level of the counted lines above the floor (for "which is stronger")."""
        levels = [ln.level_db for ln in self.lines if not ln.masked]
        return float(np.mean(levels)) if levels else float("-inf")


@dataclass(frozen=True)
class NormalisedSpectrum:
    """An envelope spectrum on an order axis, divided by its floor."""

    order: np.ndarray  # (n,) orders of the shaft speed, uniform from 0
    power: np.ndarray  # (n,) the spectrum
    floor: np.ndarray  # (n,) its running median
    step: float  # order spacing of the bins
    resolution: float  # 1 / revolutions: the spacing of independent bins

    @property
    def normalised(self) -> np.ndarray:
        """Power over the floor's mean (an exponential of mean 1 where there is noise)."""
        return self.power * _LN2 / self.floor


def normalise(order: np.ndarray, power: np.ndarray, *, resolution: float,
              window_orders: float) -> NormalisedSpectrum:
    """Divide an envelope spectrum by its running median over ``window_orders``.

    ``resolution`` is the order spacing of independent bins (one over the revolutions in
    the record; finer bins come from zero padding).
    """
    step = float(order[1] - order[0])
    width = max(int(round(window_orders / step)) | 1, 9)
    floor = scipy.ndimage.median_filter(power, size=width, mode="nearest")
    tiny = max(float(np.max(power)) * 1e-30, 1e-300)
    return NormalisedSpectrum(order, power, np.maximum(floor, tiny), step, resolution)


def comb_evidence(spec: NormalisedSpectrum, orders: FaultOrders, family: str, *,
                  harmonics: int, sidebands: int, tolerance: float, shaft_mask_bins: float
                  | None, tests: int, false_alarm: float,
                  exclude_orders: np.ndarray | None = None, exclude_bins: float = 1.5
                  ) -> FamilyEvidence:
    """Scan one family's comb over speed ratios ``1 +- tolerance``.

    Parameters
    ----------
    spec : NormalisedSpectrum
    orders : FaultOrders
    family : str
        ``"BPFO"``, ``"BPFI"``, ``"BSF"`` (the 2xBSF series) or ``"FTF"``.
    harmonics, sidebands : int
    tolerance : float
        Largest relative difference between the geometric and the true fault order.
    shaft_mask_bins : float or None
        Lines within this many bins of a whole order are left out (None: none are).
    tests : int
        How many such tests the diagnosis makes in all: the p-value is multiplied by it
        (Bonferroni), and ``false_alarm / tests`` is this one's share.
    false_alarm : float
    exclude_orders : ndarray, optional
        Lines within ``exclude_bins`` of these orders are left out too (the lines of a
        stronger family, explained by it).

    Returns
    -------
    FamilyEvidence
    """
    h, s, m = family_lines(orders, family, harmonics=harmonics, sidebands=sidebands)
    pn = spec.normalised
    top = m.max() * (1 + tolerance)
    if top >= spec.order[-1]:
        raise ValueError(f"the envelope spectrum reaches order {spec.order[-1]:.3g}, below "
                         f"the {family} comb's top line at {top:.3g}")
    # ratios close enough that the top line moves by at most half a bin between them
    n_r = int(math.ceil(2 * tolerance * m.max() / (0.5 * spec.step))) + 1
    r = np.linspace(1 - tolerance, 1 + tolerance, n_r)
    pos = r[:, None] * m[None, :] / spec.step  # (n_r, L) in bins
    idx = np.rint(pos).astype(int)
    if shaft_mask_bins is not None:
        whole = np.rint(r[:, None] * m[None, :])
        masked = np.abs(r[:, None] * m[None, :] - whole) < shaft_mask_bins * spec.step
        masked &= whole >= 1
    else:
        masked = np.zeros(idx.shape, bool)
    if exclude_orders is not None and len(exclude_orders):
        near = np.abs(pos[..., None] - np.asarray(exclude_orders)[None, None, :] / spec.step)
        masked |= (near < exclude_bins).any(axis=-1)
    counted = ~masked
    contrib = np.where(counted, pn[idx], 0.0)
    stat = contrib.sum(axis=1) - contrib.max(axis=1)  # all lines but the strongest
    n_lines = counted.sum(axis=1)
    # the most significant ratio: for each number of lines counted, the largest statistic
    logp, best = 0.0, int(np.argmax(stat))
    for n in np.unique(n_lines[n_lines >= 2]):
        rows = np.flatnonzero(n_lines == n)
        i = int(rows[np.argmax(stat[rows])])
        lp = log_trimmed_tail(float(stat[i]), int(n))
        if lp < logp:
            logp, best = lp, i
    # Bonferroni over the distinct sets of bins the scan visits (neighbours of a
    # zero-padded spectrum are correlated, so this over-counts: the bound stays an upper one)
    trials = float(len(np.unique(np.where(counted, idx, -1), axis=0)))
    p = min(1.0, math.exp(logp) * trials * tests)
    lines = _lines(spec, family, h, s, m * r[best], masked[best])
    ratio = _refine(lines, m * r[best], float(r[best]), pn, spec)
    n_best = int(n_lines[best])
    # the level of each of the lines of a comb that would just reach this test's share
    share = false_alarm / (tests * trials)
    detectable = 10 * math.log10(trimmed_threshold(share, max(n_best, 2))
                                 / (max(n_best, 2) - 1) / _LN2)
    return FamilyEvidence(family, orders.fundamental(family),
                          orders.fundamental(family) * ratio, ratio, float(stat[best]),
                          n_best, float(trials), p, detectable, lines,
                          bool(sidebands and orders.sideband_spacing(family) > 0))


def _lines(spec, family, h, s, expected, masked) -> tuple[Line, ...]:
    out = []
    for hi, si, e, mk in zip(h, s, expected, masked, strict=True):
        i = int(np.rint(e / spec.step))
        j = i - 1 + int(np.argmax(spec.power[i - 1:i + 2]))  # the peak beside it
        level = 10 * math.log10(spec.power[j] / spec.floor[j])
        at = j * spec.step
        if 0 < j < spec.power.size - 1:
            y = np.log(np.maximum(spec.power[j - 1:j + 2], 1e-300))
            xv, curv = parabolic_vertex((-1.0, 0.0, 1.0), y)
            if curv < 0 and abs(xv) <= 1:
                at = (j + xv) * spec.step
        out.append(Line(line_label(family, int(hi), int(si)), int(hi), int(si), float(e),
                        float(at), float(level), bool(mk)))
    return tuple(out)


def _refine(lines, expected, ratio, pn, spec) -> float:
    """The speed ratio from the counted lines that stand clear of the floor: the weighted
    least-squares fit of their positions to ``ratio`` times their geometric orders."""
    num = den = 0.0
    base = expected / ratio
    for ln, m in zip(lines, base, strict=True):
        w = 10 ** (ln.level_db / 10)
        if ln.masked or ln.level_db < 6.0 or abs(ln.order - ln.expected_order) > 1.5 * spec.step:
            continue
        num += w * ln.order * m
        den += w * m * m
    return num / den if den > 0 else ratio


_TAIL_STEP = 0.02  # grid of the tables below, in units of the floor's mean
_TAIL_TOP = 200.0  # beyond it the tail is its exact exponential asymptote


def _generator(n_lines: int) -> tuple[np.ndarray, np.ndarray]:
    """Phase-type generator and rates of the sum of the ``n - 1`` smallest of ``n`` unit
    exponentials: the ``i``-th Renyi spacing ``Z_i / (n - i + 1)``, counted ``n - i``
    times, is an exponential of rate ``(n - i + 1) / (n - i)``, passed through in turn."""
    n = n_lines
    rates = np.array([(n - i + 1) / (n - i) for i in range(1, n)])
    return np.diag(-rates) + np.diag(rates[:-1], 1), rates


@lru_cache(maxsize=64)
def _log_tail_table(n_lines: int) -> np.ndarray:
    """``log P(S > s)`` on the grid ``s = 0, _TAIL_STEP, ..., _TAIL_TOP``: the matrix
    exponential of one step, applied step after step (exp(G (s + h)) = exp(G h) exp(G s)),
    with the slowest decay factored out so that nothing underflows."""
    g, rates = _generator(n_lines)
    slow = float(rates.min())
    step = scipy.linalg.expm((g + slow * np.eye(g.shape[0])) * _TAIL_STEP)
    n = int(round(_TAIL_TOP / _TAIL_STEP)) + 1
    walk = _tail_walk_numpy
    if "numba" in sys.modules:  # loaded already (estimate, fleet): the compiled twin;
        # the diagnosis alone does not import numba for it (0.4 s of start-up)
        from ._tail_kernel import tail_walk as walk
    out = walk(np.ascontiguousarray(step), n, slow, _TAIL_STEP)
    out.setflags(write=False)
    return out


def _tail_walk_numpy(step, n_steps, slow, h):
    """The walk of :func:`_log_tail_table`: ``n_steps`` small matrix-vector products
    (~50 ms a table in Python; its compiled twin,
    :func:`spallkit.diagnose._tail_kernel.tail_walk`, gives the same numbers)."""
    v = np.ones(step.shape[0])
    out = np.empty(n_steps)
    log_scale = 0.0
    for k in range(n_steps):
        out[k] = math.log(max(v[0], 1e-300)) + log_scale - slow * k * h
        v = step @ v
        if v[0] < 1e-100:  # keep the vector in range; its scale goes to the log
            log_scale += math.log(v[0])
            v = v / v[0]
    return out


def log_trimmed_tail(s, n_lines: int):
    """``log P(S > s)`` for ``S`` the sum of the ``n_lines - 1`` smallest of ``n_lines``
    independent unit exponentials (scalar or array ``s``).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> z = np.sort(rng.exponential(size=(200000, 5)), axis=1)[:, :4].sum(axis=1)
    >>> round(float(np.mean(z > 6.0)), 3), round(math.exp(log_trimmed_tail(6.0, 5)), 3)
    (0.025, 0.025)
    """
    s_arr = np.maximum(np.asarray(s, dtype=float), 0.0)
    if n_lines < 2:
        out = np.zeros_like(s_arr)
    else:
        table = _log_tail_table(int(n_lines))
        grid_top = (table.size - 1) * _TAIL_STEP
        _, rates = _generator(int(n_lines))
        inside = np.interp(s_arr, np.arange(table.size) * _TAIL_STEP, table)
        # past the grid: the slowest exponential alone (the others have died out)
        out = np.where(s_arr > grid_top, table[-1] - rates.min() * (s_arr - grid_top),
                       inside)
    return float(out) if np.ndim(s) == 0 else out


def trimmed_threshold(probability: float, n_lines: int) -> float:
    """The ``s`` with ``P(S > s) = probability`` (:func:`log_trimmed_tail`)."""
    target = math.log(probability)
    table = _log_tail_table(int(n_lines))
    if target >= table[-1]:
        return float(np.interp(-target, -table, np.arange(table.size) * _TAIL_STEP))
    _, rates = _generator(int(n_lines))
    return (table.size - 1) * _TAIL_STEP + (table[-1] - target) / float(rates.min())

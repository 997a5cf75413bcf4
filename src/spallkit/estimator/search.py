"""Stage 2 of the estimator: the search over candidate defects (analysis by synthesis).

The strategies of :func:`spallkit.estimator.estimate.estimate_defect`, each on a
:class:`~spallkit.estimator.synthesis.Synthesizer` and the measured features (``meas`` and its
mirrored assignment ``meas_mirror``): proposals from the measured timing and their
refinement (:func:`propose`, :func:`refine`), the close-event scan (:func:`scan_close`,
:func:`fine_scan`), depth as a nuisance parameter (:func:`search_depth`) and the final
polish (:func:`polish`). Angles in degrees, depths in metres unless named ``_um``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from ..errors import NoEquilibriumError
from ..model.contact import hertz_deflection
from ..model.defect import SquareDefect
from ..model.modes import modal_analysis
from ..model.params import Case
from ..model.quasistatic import load_distribution
from .synthesis import band_peak, compare, tsa_distance

#: Shallowest defect the depth search considers. Shallower floors let a large defect mimic
#: a smaller one (its balls rest on the floor), and spalls are rarely that shallow.
MIN_DEPTH_M = 30e-6
#: Largest move of one timing-refinement round, deg.
MAX_MOVE_DEG = 5.0
#: Weight (per deg^2) of the entry-exit timing residual added to a candidate's spectral
#: score where Stage 1's timing is trusted: the spectra alone are flat within ~2 deg for
#: some defects, while the timing pins the size to a fraction of a degree; 1 deg of
#: mismatch adds 0.05, the score of a 22 % RMS log-spectral misfit.
TIMING_WEIGHT = 0.05
#: Depth levels (geometric, from ``MIN_DEPTH_M`` to the floor depth) at which a proposal
#: whose balls can reach the defect floor is refined.
DEPTH_LEVELS = 4
#: Final search: how many candidates, half-width of the line scan in extent (deg), its
#: step and the compass search's first extent step (deg), the log-depth step that goes
#: with it, and most iterations.
POLISH_KEEP = 3
POLISH_SCAN_DEG = 2.0
POLISH_STEP_DEG = 0.25
POLISH_LOG_DEPTH = 0.15
POLISH_ITERATIONS = 14
#: Detected events closer than this (deg of cage travel, mod s): their envelope peaks
#: merge, so they are timed by matching whole synchronous averages instead.
CLOSE_DEG = 5.0
#: Second synchronous-average peak below this fraction of the first (above the floor):
#: the second event is lost (merged or in noise), so the timing is not trusted.
WEAK_SEPARATION = 0.1
#: ... and then the true ``mod(extent, s)`` is searched up to this far from 0 or s (the
#: events are seen inside the edges, by up to ~7 deg where balls over a large defect
#: destress gradually, so a 5 deg gap can hide ~12 deg).
CLOSE_WINDOW_DEG = 13.0


@dataclass(frozen=True)
class Candidate:
    """One hypothesis: a square defect of ``extent_deg``; ``order`` is the branch
    ``k = floor(extent / s)``, ``family`` which detected event is taken as the entry."""

    extent_deg: float
    order: int
    family: str  # "direct": the earlier event is the entry; "mirror": the later one
    score: float = float("nan")
    probability: float = 0.0
    feasible: bool = True
    note: str = ""
    depth_um: float = float("nan")
    predicted: dict = field(default_factory=dict)
    measured: dict = field(default_factory=dict)
    #: the proposal this hypothesis grew from (branch and family before refinement)
    group: tuple = field(default=(), compare=False, repr=False)

    def to_dict(self) -> dict:
        return {"extent_deg": self.extent_deg, "order": self.order, "family": self.family,
                "depth_um": self.depth_um,
                "score": None if math.isnan(self.score) else self.score,
                "probability": self.probability, "feasible": self.feasible, "note": self.note,
                "predicted": self.predicted, "measured": self.measured}


def _deep_depth(case: Case) -> float:
    """A depth at which balls fully destress: ten Hertz deflections of the most loaded ball."""
    f = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    return 10.0 * float(hertz_deflection(5.0 * f / case.bearing.n_balls,
                                         case.bearing.load_deflection_factor))


@lru_cache(maxsize=4096)  # candidates are probed repeatedly (feasibility, floor depth)
def _static(case: Case, extent_rad: float, depth_m: float, center_rad: float):
    """Quasi-static solution (Eq. 15) for a candidate at 24 cage angles, or None when no
    equilibrium exists."""
    d = SquareDefect(extent_rad, depth_m, center_rad)
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, 24, endpoint=False)
    try:
        return load_distribution(case.bearing, load_x_N=case.operating.load_x_N,
                                 load_y_N=case.operating.load_y_N, cage_angle_rad=phi,
                                 defect=d)
    except NoEquilibriumError:
        return None


def _feasible(case: Case, extent_rad: float, depth_m: float, center_rad: float) -> str:
    if not 0.0 < extent_rad < 2 * math.pi:
        return "outside (0, 360) deg"
    if _static(case, extent_rad, depth_m, center_rad) is None:
        return "the balls outside such a defect cannot carry the load"
    return ""


def _floor_depth(case: Case, extent_deg: float, center_deg: float) -> float:
    """Depth below which balls over the defect touch its floor (quasi-static, Eq. 15):
    the largest deformation such a ball would have on an intact raceway."""
    s = _static(case, math.radians(extent_deg), 1e-3, math.radians(center_deg))
    if s is None:  # only the floor can carry such a defect: it always matters
        return 1e-3
    over = s.defect_depth_m >= 1e-3 * (1 - 1e-9)
    would = s.deformation_m + s.defect_depth_m
    return float(would[over].max()) if over.any() else 0.0


def _deep(case: Case, extent_deg: float, center_deg: float) -> float:
    """A depth at which balls fully destress (the default assumption)."""
    return max(_deep_depth(case), 1.3 * _floor_depth(case, extent_deg, center_deg))


def propose(case, families, s_deg, center, fixed_depth, max_order) -> list[Candidate]:
    """Initial candidates ``g_f s + k s``, shifted by the de-/restressing offsets: a ball
    de-/restresses about ``u`` inside each edge, ``u`` from Eq. (5) at its Hertz
    deflection."""
    f_load = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    d_ref = float(hertz_deflection(4.37 * f_load / case.bearing.n_balls,
                                   case.bearing.load_deflection_factor))
    u_loss = math.degrees(2 * math.sqrt(2 * case.bearing.ball_radius_m * d_ref)
                          / case.bearing.outer_race_radius_m)
    k_max = max_order if max_order is not None else int(math.ceil(300.0 / s_deg))
    out = []
    for fam, gf in families.items():
        for k in range(k_max + 1):
            e0 = gf * s_deg + k * s_deg + 2 * u_loss
            if e0 >= 359.0:
                break
            depth = fixed_depth if fixed_depth is not None else 1e-3
            note = _feasible(case, math.radians(e0), depth, math.radians(center))
            if not note and fixed_depth is None:
                depth = _deep(case, e0, center)
            group = (fam, k)
            out.append(Candidate(extent_deg=e0, order=int(e0 // s_deg), family=fam,
                                 depth_um=depth * 1e6, feasible=not note, note=note,
                                 group=group))
            if note:
                break  # larger ones cannot be carried either
            floor = _floor_depth(case, e0, center) if fixed_depth is None else 0.0
            # balls over the defect can reach its floor: the depth shapes the events (and
            # the detected timing), so each depth level is refined on its own
            for d in np.geomspace(MIN_DEPTH_M, floor, DEPTH_LEVELS + 1)[:-1] \
                    if floor > MIN_DEPTH_M else ():
                if not _feasible(case, math.radians(e0), float(d), math.radians(center)):
                    out.append(Candidate(extent_deg=e0, order=int(e0 // s_deg), family=fam,
                                         depth_um=float(d) * 1e6, group=group))
    return out


def refine(syn, cands, families, s_deg, case, center, *, rounds):
    """Move each candidate so that its synthetic entry-exit gap equals the measured one
    (branch and family stay): this also calibrates out the detector's offset."""
    dropped = []
    for _ in range(rounds):
        if not cands:
            break
        results = syn.run([c.extent_deg for c in cands], [c.depth_um * 1e-6 for c in cands])
        moved = []
        for c, r in zip(cands, results, strict=True):
            if r is None:
                dropped.append(replace(c, feasible=False, note="simulation failed"))
                continue
            # the offset between events and edges is a few degrees; a much larger step means
            # the synthetic events were mistimed (peak picking took another sub-peak), so
            # the candidate stays; moves are clipped, and kept inside the proposal's branch
            raw = (families[c.family] - r[1]) * s_deg
            step = 0.0 if abs(raw) > 2 * MAX_MOVE_DEG else float(
                np.clip(raw, -MAX_MOVE_DEG, MAX_MOVE_DEG))
            k = c.group[1] if c.group else c.order
            e_new = float(np.clip(c.extent_deg + step, k * s_deg + 0.25,
                                  (k + 1) * s_deg - 0.25))
            note = _feasible(case, math.radians(e_new), c.depth_um * 1e-6,
                             math.radians(center))
            c = replace(c, extent_deg=e_new, order=int(e_new // s_deg), feasible=not note,
                        note=note)
            (moved if c.feasible else dropped).append(c)
        cands = moved
    return cands, dropped


def score_all(syn, cands, meas, meas_mirror) -> list[Candidate]:
    """Scored candidates; those whose simulation failed are left out."""
    return [c for c in _score_each(syn, cands, meas, meas_mirror) if c is not None]


def _score_each(syn, cands, meas, meas_mirror) -> list[Candidate | None]:
    """Each candidate scored against the record (None where its simulation failed)."""
    if not cands:
        return []
    def peaks(f) -> dict:
        return {f"peak_{n}_hz": band_peak(f.band_psd[i])
                for i, n in ((0, "ax"), (1, "ay")) if f.band_psd[i] is not None}

    results = syn.run([c.extent_deg for c in cands], [c.depth_um * 1e-6 for c in cands])
    measured = peaks(meas)
    s_deg = 360.0 / syn.base.bearing.n_balls
    out = []
    for c, r in zip(cands, results, strict=True):
        if r is None:
            out.append(None)
            continue
        features, gap = r
        target = meas if c.family == "direct" else meas_mirror
        score, parts = compare(meas if syn.reference is not None else target, features)
        if target.gap_target is not None:  # Stage 1's timing, where it can be trusted
            miss = (target.gap_target - gap) * s_deg
            parts["timing_deg"] = miss
            score += TIMING_WEIGHT * miss ** 2
        pred = peaks(features) | {k: round(v, 5) for k, v in parts.items()}
        out.append(replace(c, score=score, predicted=pred, measured=measured))
    return out


def scan_close(syn, tsa, g, s_deg, case, center, fixed_depth, max_order) -> list[Candidate]:
    """Candidates when entry and exit lie within ``CLOSE_DEG`` of each other (mod s): scan
    ``mod(extent, s)`` on both sides of 0 in every branch, match each synthetic synchronous
    envelope average to the measured one (:func:`~spallkit.estimator.synthesis.tsa_distance`), and
    keep the best of each branch and side, refined by a parabola through its neighbours.
    Where balls can reach the defect floor, each depth level is a group of its own."""
    mods = np.arange(0.75, CLOSE_WINDOW_DEG + 1.0, 1.5)
    k_max = max_order if max_order is not None else int(math.ceil(300.0 / s_deg))
    grid: dict[tuple, list[tuple[float, float]]] = {}
    for k in range(k_max + 1):
        for side, ms in (("low", mods), ("high", s_deg - mods[::-1])):
            extents = [k * s_deg + m for m in ms if k * s_deg + m > 0.5]
            if not extents:
                continue
            mid = extents[len(extents) // 2]
            if fixed_depth is not None:
                levels = [fixed_depth]
            else:
                floor = _floor_depth(case, mid, center)
                levels = [_deep(case, mid, center)] + (list(np.geomspace(
                    MIN_DEPTH_M, floor, DEPTH_LEVELS + 1)[:-1]) if floor > MIN_DEPTH_M
                    else [])
            for d in levels:
                pts = [(e, float(d)) for e in extents
                       if not _feasible(case, math.radians(e), float(d), math.radians(center))]
                if pts:
                    grid[(k, side, float(d))] = pts
    flat = [(key, e, d) for key, pts in grid.items() for e, d in pts]
    tsas = syn.tsa([e for _, e, _ in flat], [d for _, _, d in flat])
    dist: dict[tuple, list[tuple[float, float]]] = {}
    for (key, e, _), t in zip(flat, tsas, strict=True):
        if t is not None:
            dist.setdefault(key, []).append((e, tsa_distance(tsa, t)))
    coarse = []
    for key, pts in dist.items():
        pts.sort()
        i = int(np.argmin([d for _, d in pts]))
        e_best = pts[i][0]
        if 0 < i < len(pts) - 1:  # parabolic vertex through the neighbours
            (x0, y0), (x1, y1), (x2, y2) = pts[i - 1], pts[i], pts[i + 1]
            den = (y0 - 2 * y1 + y2)
            if den > 0:
                e_best = float(np.clip(x1 + 0.5 * (x1 - x0) * (y0 - y2) / den, x0, x2))
        mod = e_best % s_deg
        family = "direct" if abs(mod - g * s_deg) <= abs(mod - (1 - g) * s_deg) else "mirror"
        d = key[2]
        note = _feasible(case, math.radians(e_best), d, math.radians(center))
        coarse.append(Candidate(extent_deg=e_best, order=int(e_best // s_deg), family=family,
                                depth_um=d * 1e6, feasible=not note, note=note, group=key,
                                predicted={"tsa_distance": round(pts[i][1], 5)}))
    return coarse


def fine_scan(syn, cands, meas, meas_mirror, case, center, s_deg, *, keep: int = 8,
               step: float = 0.5) -> list[Candidate]:
    """Close events interfere: the ring-down of one overlaps the next, so the spectra change
    within a fraction of a degree. For the ``keep`` branches and sides that the coarse
    synchronous-average match ranks best, scan the whole close window in ``step`` degrees
    with the full spectral score (the coarse match ranks groups well but places the size
    within a group poorly, single channels worst), then a quarter step around the best;
    the best of each, scored."""
    cands = sorted([c for c in cands if c.feasible],
                   key=lambda c: c.predicted.get("tsa_distance", 1.0))[:keep]
    mods = np.arange(0.5, CLOSE_WINDOW_DEG + 1e-9, step)
    trials, owner = [], []
    for n, c in enumerate(cands):
        low = (c.extent_deg % s_deg) < 0.5 * s_deg
        for m in (mods if low else s_deg - mods):
            e = c.order * s_deg + m
            if not _feasible(case, math.radians(e), c.depth_um * 1e-6, math.radians(center)):
                trials.append(replace(c, extent_deg=float(e)))
                owner.append(n)
    if not trials:
        return score_all(syn, cands, meas, meas_mirror)
    best: dict[int, Candidate] = {}

    def evaluate(items, owners):
        for n, r in zip(owners, _score_each(syn, items, meas, meas_mirror), strict=True):
            if r is not None and (n not in best or r.score < best[n].score):
                best[n] = r

    evaluate(trials, owner)
    # the minimum is a fraction of a degree wide: look again at a quarter of the step
    fine, fine_owner = [], []
    for n, t in best.items():
        for o in (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75):
            e = t.extent_deg + o * step
            if e > 0.5 and not _feasible(case, math.radians(e), t.depth_um * 1e-6,
                                         math.radians(center)):
                fine.append(replace(t, extent_deg=float(e), order=int(e // s_deg)))
                fine_owner.append(n)
    if fine:
        evaluate(fine, fine_owner)
    return list(best.values())


def search_depth(syn, scored, case, center, meas, meas_mirror):
    """Depth as a nuisance parameter. Where balls over the defect can reach its floor at
    plausible depths, the floor carries load and the modes depend on the depth: try a
    geometric grid from ``MIN_DEPTH_M`` up to the floor depth, then two parabolic steps in log-depth
    around the best, and keep the best depth of each candidate."""
    tried: dict[int, list[Candidate]] = {}
    grid = []
    for i, c in enumerate(scored):
        floor = _floor_depth(case, c.extent_deg, center)
        if floor <= MIN_DEPTH_M:
            continue
        tried[i] = [c]
        grid += [(i, replace(c, depth_um=float(d * 1e6)))
                 for d in np.geomspace(MIN_DEPTH_M, floor, 6)[:-1]]

    def evaluate(items):
        ok = [(i, t) for i, t in items if not _feasible(
            case, math.radians(t.extent_deg), t.depth_um * 1e-6, math.radians(center))]
        for (i, _), r in zip(ok, _score_each(syn, [t for _, t in ok], meas, meas_mirror),
                             strict=True):
            if r is not None:
                tried[i].append(r)

    evaluate(grid)
    for _ in range(2):
        steps = []
        for i, pts in tried.items():
            pts.sort(key=lambda t: t.depth_um)
            k = int(np.argmin([t.score for t in pts]))
            if 0 < k < len(pts) - 1:
                x = np.log([pts[k - 1].depth_um, pts[k].depth_um, pts[k + 1].depth_um])
                y = np.array([pts[k - 1].score, pts[k].score, pts[k + 1].score])
                den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
                a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / den
                b = (x[2] ** 2 * (y[0] - y[1]) + x[1] ** 2 * (y[2] - y[0])
                     + x[0] ** 2 * (y[1] - y[2])) / den
                if a > 0:
                    xv = float(np.clip(-b / (2 * a), x[0], x[2]))
                    if min(abs(xv - x[0]), abs(xv - x[1]), abs(xv - x[2])) > 1e-3:
                        steps.append((i, replace(pts[k], depth_um=float(np.exp(xv)))))
        if not steps:
            break
        evaluate(steps)
    best = list(scored)
    for i, pts in tried.items():
        best[i] = min(pts, key=lambda t: t.score)
    return best


def best_of_groups(scored: list[Candidate], *, key=lambda c: c.group) -> list[Candidate]:
    """The best-scoring depth level of each proposal (``key`` names the proposal)."""
    best: dict[tuple, Candidate] = {}
    for c in scored:
        if key(c) not in best or c.score < best[key(c)].score:
            best[key(c)] = c
    return list(best.values())


def polish(syn, cands, meas, meas_mirror, case, center, s_deg, *, free_depth: bool,
            keep: int = POLISH_KEEP) -> list[Candidate]:
    """Line scan (``POLISH_SCAN_DEG`` either side) then compass search of the score around
    the ``keep`` best candidates, in extent and, where balls can reach the defect floor, in
    log-depth. Timing matching leaves ~1 deg of detector bias where events are soft (balls
    on the floor), while the score's minimum is a few tenths of a degree wide; branch and
    family stay as they are."""
    order = sorted(range(len(cands)), key=lambda i: cands[i].score)[:keep]
    state = {i: cands[i] for i in order}
    free = {i: free_depth and _floor_depth(case, cands[i].extent_deg, center) > MIN_DEPTH_M
            for i in order}
    # the score has local minima a degree apart (event-timing flips): a line scan first
    scan = [(i, replace(state[i], extent_deg=float(state[i].extent_deg + o)))
            for i in order for o in np.arange(-POLISH_SCAN_DEG, POLISH_SCAN_DEG + 1e-9,
                                              POLISH_STEP_DEG) if abs(o) > 1e-9]
    scan = [(i, t) for i, t in scan if t.order * s_deg < t.extent_deg < (t.order + 1) * s_deg
            and not _feasible(case, math.radians(t.extent_deg), t.depth_um * 1e-6,
                              math.radians(center))]
    for (i, _), r in zip(scan, _score_each(syn, [t for _, t in scan], meas, meas_mirror),
                         strict=True):
        if r is not None and r.score < state[i].score:
            state[i] = r
    step = {i: POLISH_STEP_DEG for i in order}
    for _ in range(POLISH_ITERATIONS):
        trials = []
        for i, c in state.items():
            if step[i] < POLISH_STEP_DEG / 8:
                continue
            lo, hi = c.order * s_deg, (c.order + 1) * s_deg
            moves = [(step[i], 1.0), (-step[i], 1.0)]
            if free[i]:
                f = math.exp(POLISH_LOG_DEPTH * step[i] / POLISH_STEP_DEG)
                moves += [(0.0, f), (0.0, 1.0 / f)]
            for de, fd in moves:
                e, d = c.extent_deg + de, c.depth_um * 1e-6 * fd
                if lo < e < hi and d >= MIN_DEPTH_M and not _feasible(
                        case, math.radians(e), d, math.radians(center)):
                    trials.append((i, replace(c, extent_deg=float(e), depth_um=d * 1e6)))
        if not trials:
            break
        results = _score_each(syn, [t for _, t in trials], meas, meas_mirror)
        improved = set()
        for (i, _), r in zip(trials, results, strict=True):
            if r is not None and r.score < state[i].score:
                state[i] = r
                improved.add(i)
        for i in state:
            if i not in improved:
                step[i] *= 0.5
    return [state.get(i, c) for i, c in enumerate(cands)]


def mode_bands(case: Case, extent_deg: float, depth_m: float, center_deg: float) -> dict:
    """Range of the bearing modes x2 and y2 over a ball pass for a candidate (Fig. 3b, d)."""
    d = SquareDefect(math.radians(extent_deg), depth_m, math.radians(center_deg))
    f = modal_analysis(case.with_defect(d), cage_steps=72)
    return {f"band_{m}_hz": [float(f.frequency_hz(m).min()), float(f.frequency_hz(m).max())]
            for m in ("x2", "y2")}

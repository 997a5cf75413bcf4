"""Stage 2 of the estimator: the search over candidate defects (analysis by synthesis).

Every strategy works on a :class:`SearchContext`: the forward model of the machine, the
synthesizer of records like the measured one, and the measured features under both
assignments of the detected events (``meas``: the earlier event is the entry; its mirror:
the later one). The strategies:

* :func:`propose` and :func:`refine`: candidates from the measured timing, moved until
  their synthetic entry-exit gap matches the measured one (which also removes the
  detector's bias: events are seen a little inside the geometric edges);
* :func:`scan_close` and :func:`fine_scan`: where the two events merge, every branch is
  scanned by matching synchronous averages, then by the full spectral score;
* :func:`search_depth`: depth as a nuisance parameter where balls can reach the floor;
* :func:`polish`: a line scan and a compass search of the best few in extent and log-depth.

Angles in radians of cage travel, depths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..signal import parabolic_vertex
from .compare import Features, compare, compare_scaled, tsa_distance
from .forward import ForwardModel, Synthesizer
from .settings import EstimatorSettings


@dataclass(frozen=True)
class Prediction:
    """What a candidate's synthesis predicts of the record, and the parts of its score;
    unset quantities are None (``to_dict()`` leaves them out). A candidate's ``measured``
    holds the record's own values of the same quantities (its band peaks)."""

    #: mode-band PSD maximum of each channel, Hz
    peak_ax_hz: float | None = None
    peak_ay_hz: float | None = None
    #: log-spectral distances of the score's parts (:func:`~spallkit.estimator.compare.compare`)
    psd_x: float | None = None
    psd_y: float | None = None
    events_x: float | None = None
    events_y: float | None = None
    #: the assembly's frequency scale that self-calibration fitted with the candidate
    frequency_scale: float | None = None
    #: timing residual, deg of extent (Stage 1's gap against the synthetic one)
    timing_deg: float | None = None
    #: distance of the synchronous averages (the scan of merged events)
    tsa_distance: float | None = None
    #: range (Hz) of the bearing modes x2, y2 over a ball pass (Fig. 3b, d)
    band_x2_hz: list | None = None
    band_y2_hz: list | None = None

    @property
    def scale(self) -> float:
        """The frequency scale, 1 where none was fitted."""
        return 1.0 if self.frequency_scale is None else self.frequency_scale

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not None}


#: the note of a weighed candidate that the search with the frequencies free scored (the
#: others were scored with the calibrated case), in the table and the JSON
FREE_SEARCH = "scored with the calibrated assembly's frequencies free"


@dataclass(frozen=True)
class Candidate:
    """One hypothesis: a square defect of ``extent_rad`` and ``depth_m``.

    ``order`` is the branch ``k = floor(extent / s)``, ``family`` which detected event is
    taken as the entry (``"direct"``: the earlier one; ``"mirror"``: the later one).
    """

    extent_rad: float
    order: int
    family: str
    score: float = float("nan")
    probability: float = 0.0
    feasible: bool = True
    note: str = ""
    depth_m: float = float("nan")
    predicted: Prediction = field(default_factory=Prediction)
    measured: Prediction = field(default_factory=Prediction)
    #: the proposal this hypothesis grew from (branch and family before refinement)
    group: tuple = field(default=(), compare=False, repr=False)

    @property
    def extent_deg(self) -> float:
        """The extent in degrees, for display."""
        return math.degrees(self.extent_rad)

    @property
    def depth_um(self) -> float:
        """The depth in micrometres, for display."""
        return self.depth_m * 1e6

    def to_dict(self) -> dict:
        return {"extent_deg": self.extent_deg, "order": self.order, "family": self.family,
                "depth_um": self.depth_um,
                "score": None if math.isnan(self.score) else self.score,
                "probability": self.probability, "feasible": self.feasible, "note": self.note,
                "predicted": self.predicted.to_dict(), "measured": self.measured.to_dict()}


@dataclass
class SearchContext:
    """What every search strategy needs, carried once instead of in argument lists."""

    model: ForwardModel
    syn: Synthesizer
    meas: Features
    meas_mirror: Features
    fixed_depth_m: float | None = None
    max_order: int | None = None
    #: self-calibration: frequency scale factors tried for each candidate (None: off)
    frequency_scales: np.ndarray | None = None
    #: the roughness backgrounds at ``frequency_scales`` (the same for every candidate)
    _grid_backgrounds: list | None = field(default=None, init=False, repr=False)

    @property
    def settings(self) -> EstimatorSettings:
        return self.model.settings

    @property
    def s(self) -> float:
        """Ball spacing, rad."""
        return self.model.spacing_rad

    def k_max(self) -> int:
        if self.max_order is not None:
            return self.max_order
        return int(math.ceil(self.settings.branch_span_rad / self.s))

    def infeasible(self, extent_rad: float, depth_m: float) -> str:
        return self.model.infeasible(extent_rad, depth_m)

    def depth_levels(self, extent_rad: float, n_levels: int) -> list[float]:
        """Geometric depth levels from ``min_depth_m`` up to (not including) the floor
        depth, where balls over the defect can reach its floor; none otherwise."""
        floor = self.model.floor_depth(extent_rad)
        lo = self.settings.min_depth_m
        if floor <= lo:
            return []
        return [float(d) for d in np.geomspace(lo, floor, n_levels + 1)[:-1]]

    def score_each(self, cands: list[Candidate]) -> list[Candidate | None]:
        """Each candidate scored against the record (None where its simulation failed)."""
        if not cands:
            return []
        results = self.syn.run([c.extent_rad for c in cands], [c.depth_m for c in cands])
        measured = Prediction(**self.meas.band_peaks())
        out = []
        for c, r in zip(cands, results, strict=True):
            if r is None:
                out.append(None)
                continue
            features, gap = r
            target = self.meas if c.family == "direct" else self.meas_mirror
            against = self.meas if self.syn.reference is not None else target
            if self.frequency_scales is None:
                score, parts = compare(against, features, self.background(1.0))
            else:  # the grid holds scale 1 too
                scale, score, parts = self._best_scale(against, features)
                parts["frequency_scale"] = scale
            if target.gap_target is not None:  # Stage 1's timing, where it can be trusted
                miss = (target.gap_target - gap) * self.s
                parts["timing_deg"] = math.degrees(miss)
                score += self.settings.timing_weight_per_rad2 * miss ** 2
            pred = Prediction(**features.band_peaks(),
                              **{k: round(v, 5) for k, v in parts.items()})
            out.append(replace(c, score=score, predicted=pred, measured=measured))
        return out

    def _best_scale(self, against: Features, features: Features):
        """Self-calibration: the frequency scale of the assembly that best explains the
        record with this candidate, on the grid of ``frequency_scales`` refined by a
        parabola through the best and its neighbours (in log scale)."""
        grid = self.frequency_scales
        if self._grid_backgrounds is None:
            self._grid_backgrounds = [self.background(float(a)) for a in grid]
        trials = compare_scaled(against, features, grid, self._grid_backgrounds)
        scores = np.array([s for s, _ in trials])
        i = int(np.argmin(scores))
        if 0 < i < grid.size - 1:
            xv, curvature = parabolic_vertex(np.log(grid[i - 1:i + 2]), scores[i - 1:i + 2])
            if curvature > 0:
                a = float(np.exp(xv))
                s, parts = compare(against, features.warped(a), self.background(a))
                if s < scores[i]:
                    return a, s, parts
        return float(grid[i]), float(scores[i]), trials[i][1]

    def background(self, scale: float) -> dict | None:
        """The roughness background of the machine at an assembly scale, or None where the
        settings leave it out."""
        if not self.settings.roughness_background:
            return None
        return self.model.background(self.meas, scale)

    def score_all(self, cands: list[Candidate]) -> list[Candidate]:
        """Scored candidates; those whose simulation failed are left out."""
        return [c for c in self.score_each(cands) if c is not None]


def propose(ctx: SearchContext, families: dict[str, float]) -> list[Candidate]:
    """Initial candidates ``g_f s + k s`` of each family ``f`` (gap fraction ``g_f``),
    widened by the de-/restressing offset at both edges
    (:meth:`~spallkit.estimator.forward.ForwardModel.destress_offset_rad`). Where balls can
    reach the defect floor, each depth level is a candidate of its own (the depth shapes
    the events and the detected timing)."""
    st, s, model = ctx.settings, ctx.s, ctx.model
    u = model.destress_offset_rad()
    fixed = ctx.fixed_depth_m
    out = []
    for fam, gf in families.items():
        for k in range(ctx.k_max() + 1):
            e0 = gf * s + k * s + 2 * u
            if e0 >= st.max_extent_rad:
                break
            depth = fixed if fixed is not None else st.probe_depth_m
            note = model.infeasible(e0, depth)
            if not note and fixed is None:
                depth = model.deep_depth(e0)
            group = (fam, k)
            out.append(Candidate(extent_rad=e0, order=int(e0 // s), family=fam,
                                 depth_m=depth, feasible=not note, note=note, group=group))
            if note:
                break  # larger ones cannot be carried either
            for d in ctx.depth_levels(e0, st.depth_levels) if fixed is None else ():
                if not model.infeasible(e0, d):
                    out.append(Candidate(extent_rad=e0, order=int(e0 // s), family=fam,
                                         depth_m=d, group=group))
    return out


def refine(ctx: SearchContext, cands: list[Candidate], families: dict[str, float]
           ) -> tuple[list[Candidate], list[Candidate]]:
    """Move each candidate so that its synthetic entry-exit gap equals the measured one,
    branch and family kept. Returns ``(kept, dropped)``."""
    st, s = ctx.settings, ctx.s
    dropped = []
    for _ in range(st.refine_rounds):
        if not cands:
            break
        results = ctx.syn.run([c.extent_rad for c in cands], [c.depth_m for c in cands])
        moved = []
        for c, r in zip(cands, results, strict=True):
            if r is None:
                dropped.append(replace(c, feasible=False, note="simulation failed"))
                continue
            # the offset between events and edges is a few degrees; a much larger step means
            # the synthetic events were mistimed (another sub-peak), so the candidate stays
            raw = (families[c.family] - r[1]) * s
            step = 0.0 if abs(raw) > 2 * st.max_move_rad else float(
                np.clip(raw, -st.max_move_rad, st.max_move_rad))
            k = c.group[1] if c.group else c.order
            e_new = float(np.clip(c.extent_rad + step, k * s + st.branch_margin_rad,
                                  (k + 1) * s - st.branch_margin_rad))
            note = ctx.infeasible(e_new, c.depth_m)
            c = replace(c, extent_rad=e_new, order=int(e_new // s), feasible=not note,
                        note=note)
            (moved if c.feasible else dropped).append(c)
        cands = moved
    return cands, dropped


def scan_close(ctx: SearchContext, tsa: np.ndarray, g: float) -> list[Candidate]:
    """Candidates when entry and exit lie within ``close_rad`` of each other (mod s).

    Scan ``mod(extent, s)`` on both sides of 0 in every branch, match each synthetic
    synchronous envelope average to the measured ``tsa``
    (:func:`~spallkit.estimator.compare.tsa_distance`), and keep the best of each branch
    and side, refined by a parabola through its neighbours. Where balls can reach the
    defect floor, each depth level is a group of its own. ``g`` is the measured gap
    fraction, which names the family of each result."""
    st, s, model = ctx.settings, ctx.s, ctx.model
    mods = np.arange(st.close_coarse_start_rad,
                     st.close_window_rad + 0.5 * st.close_coarse_step_rad,
                     st.close_coarse_step_rad)
    grid: dict[tuple, list[tuple[float, float]]] = {}
    for k in range(ctx.k_max() + 1):
        for side, ms in (("low", mods), ("high", s - mods[::-1])):
            extents = [k * s + m for m in ms if k * s + m > st.min_extent_rad]
            if not extents:
                continue
            mid = extents[len(extents) // 2]
            if ctx.fixed_depth_m is not None:
                levels = [ctx.fixed_depth_m]
            else:
                levels = [model.deep_depth(mid)] + ctx.depth_levels(mid, st.depth_levels)
            for d in levels:
                pts = [(e, float(d)) for e in extents if not model.infeasible(e, float(d))]
                if pts:
                    grid[(k, side, float(d))] = pts
    flat = [(key, e, d) for key, pts in grid.items() for e, d in pts]
    tsas = ctx.syn.tsa([e for _, e, _ in flat], [d for _, _, d in flat])
    dist: dict[tuple, list[tuple[float, float]]] = {}
    for (key, e, _), t in zip(flat, tsas, strict=True):
        if t is not None:
            dist.setdefault(key, []).append((e, tsa_distance(tsa, t, blur=st.tsa_blur)))
    coarse = []
    for key, pts in dist.items():
        pts.sort()
        i = int(np.argmin([d for _, d in pts]))
        e_best = pts[i][0]
        if 0 < i < len(pts) - 1:
            (x0, y0), (x1, y1), (x2, y2) = pts[i - 1], pts[i], pts[i + 1]
            xv, curvature = parabolic_vertex((x0, x1, x2), (y0, y1, y2))
            if curvature > 0:
                e_best = float(np.clip(xv, x0, x2))
        mod = e_best % s
        family = "direct" if abs(mod - g * s) <= abs(mod - (1 - g) * s) else "mirror"
        d = key[2]
        note = model.infeasible(e_best, d)
        coarse.append(Candidate(extent_rad=e_best, order=int(e_best // s), family=family,
                                depth_m=d, feasible=not note, note=note, group=key,
                                predicted=Prediction(tsa_distance=round(pts[i][1], 5))))
    return coarse


def fine_scan(ctx: SearchContext, cands: list[Candidate]) -> list[Candidate]:
    """Close events interfere: the ring-down of one overlaps the next, so the spectra
    change within a fraction of a degree. For the ``fine_keep`` branches and sides that the
    coarse synchronous-average match ranks best, scan the whole close window in
    ``fine_step_rad`` with the full spectral score (the coarse match ranks groups well but
    places the size within a group poorly, single channels worst), then at quarter steps
    around the best; the best of each, scored."""
    st, s = ctx.settings, ctx.s
    step = st.fine_step_rad
    cands = sorted([c for c in cands if c.feasible],
                   key=lambda c: (1.0 if c.predicted.tsa_distance is None
                                  else c.predicted.tsa_distance))[:st.fine_keep]
    mods = np.arange(st.min_extent_rad, st.close_window_rad + 1e-3 * step, step)
    trials, owner = [], []
    for n, c in enumerate(cands):
        low = (c.extent_rad % s) < 0.5 * s
        for m in (mods if low else s - mods):
            e = c.order * s + m
            if not ctx.infeasible(e, c.depth_m):
                trials.append(replace(c, extent_rad=float(e)))
                owner.append(n)
    if not trials:
        return ctx.score_all(cands)
    best: dict[int, Candidate] = {}

    def evaluate(items, owners):
        for n, r in zip(owners, ctx.score_each(items), strict=True):
            if r is not None and (n not in best or r.score < best[n].score):
                best[n] = r

    evaluate(trials, owner)
    # the minimum is a fraction of a degree wide: look again at a quarter of the step
    fine, fine_owner = [], []
    for n, t in best.items():
        for o in (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75):
            e = t.extent_rad + o * step
            if e > st.min_extent_rad and not ctx.infeasible(e, t.depth_m):
                fine.append(replace(t, extent_rad=float(e), order=int(e // s)))
                fine_owner.append(n)
    if fine:
        evaluate(fine, fine_owner)
    return list(best.values())


def search_depth(ctx: SearchContext, scored: list[Candidate]) -> list[Candidate]:
    """Depth as a nuisance parameter. Where balls over the defect can reach its floor at
    plausible depths, the floor carries load and the modes depend on the depth: try a
    geometric grid from ``min_depth_m`` up to the floor depth, then parabolic steps in
    log-depth around the best, and keep the best depth of each candidate."""
    st = ctx.settings
    tried: dict[int, list[Candidate]] = {}
    grid = []
    for i, c in enumerate(scored):
        levels = ctx.depth_levels(c.extent_rad, st.depth_grid_levels)
        if not levels:
            continue
        tried[i] = [c]
        grid += [(i, replace(c, depth_m=d)) for d in levels]

    def evaluate(items):
        ok = [(i, t) for i, t in items if not ctx.infeasible(t.extent_rad, t.depth_m)]
        for (i, _), r in zip(ok, ctx.score_each([t for _, t in ok]), strict=True):
            if r is not None:
                tried[i].append(r)

    evaluate(grid)
    for _ in range(st.depth_parabola_steps):
        steps = []
        for i, pts in tried.items():
            pts.sort(key=lambda t: t.depth_m)
            k = int(np.argmin([t.score for t in pts]))
            if 0 < k < len(pts) - 1:
                x = np.log([pts[k - 1].depth_m, pts[k].depth_m, pts[k + 1].depth_m])
                y = [pts[k - 1].score, pts[k].score, pts[k + 1].score]
                xv, curvature = parabolic_vertex(x, y)
                if curvature > 0:
                    xv = float(np.clip(xv, x[0], x[2]))
                    if np.min(np.abs(xv - x)) > 1e-3:
                        steps.append((i, replace(pts[k], depth_m=float(np.exp(xv)))))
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


def polish(ctx: SearchContext, cands: list[Candidate], *, free_depth: bool) -> list[Candidate]:
    """Line scan (``polish_scan_rad`` either side) then compass search of the score around
    the ``polish_keep`` best candidates, in extent and, where balls can reach the defect
    floor, in log-depth. Timing matching leaves ~1 deg of detector bias where events are
    soft (balls on the floor), while the score's minimum is a few tenths of a degree wide;
    branch and family stay as they are."""
    st, s = ctx.settings, ctx.s
    base_step = st.polish_step_rad
    order = sorted(range(len(cands)), key=lambda i: cands[i].score)[:st.polish_keep]
    state = {i: cands[i] for i in order}
    free = {i: free_depth and ctx.model.floor_depth(cands[i].extent_rad) > st.min_depth_m
            for i in order}
    # the score has local minima a degree apart (event-timing flips): a line scan first
    offsets = [o for o in np.arange(-st.polish_scan_rad, st.polish_scan_rad
                                    + 1e-3 * base_step, base_step)
               if abs(o) > 1e-3 * base_step]
    scan = [(i, replace(state[i], extent_rad=float(state[i].extent_rad + o)))
            for i in order for o in offsets]
    scan = [(i, t) for i, t in scan if t.order * s < t.extent_rad < (t.order + 1) * s
            and not ctx.infeasible(t.extent_rad, t.depth_m)]
    for (i, _), r in zip(scan, ctx.score_each([t for _, t in scan]), strict=True):
        if r is not None and r.score < state[i].score:
            state[i] = r
    step = {i: base_step for i in order}
    for _ in range(st.polish_iterations):
        trials = []
        for i, c in state.items():
            if step[i] < base_step / 8:
                continue
            lo, hi = c.order * s, (c.order + 1) * s
            moves = [(step[i], 1.0), (-step[i], 1.0)]
            if free[i]:
                f = math.exp(st.polish_log_depth * step[i] / base_step)
                moves += [(0.0, f), (0.0, 1.0 / f)]
            for de, fd in moves:
                e, d = c.extent_rad + de, c.depth_m * fd
                if lo < e < hi and d >= st.min_depth_m and not ctx.infeasible(e, d):
                    trials.append((i, replace(c, extent_rad=float(e), depth_m=d)))
        if not trials:
            break
        results = ctx.score_each([t for _, t in trials])
        improved = set()
        for (i, _), r in zip(trials, results, strict=True):
            if r is not None and r.score < state[i].score:
                state[i] = r
                improved.add(i)
        for i in state:
            if i not in improved:
                step[i] *= 0.5
    return [state.get(i, c) for i, c in enumerate(cands)]

"""The search strategies of Stage 2 on landscapes whose minimum is known.

The synthesizer is replaced by a stand-in whose synthetic gap, or score, is a known
function of the candidate, so each strategy is checked on its own, without simulation.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from spallkit import paper_case
from spallkit.estimator.forward import ForwardModel
from spallkit.estimator.search import (
    Candidate,
    SearchContext,
    best_of_groups,
    polish,
    propose,
    refine,
)

DEG = math.pi / 180


class GapSynth:
    """Synthetic records whose entry-exit gap is ``(extent - offset) mod s`` (in passes):
    the detector sees the events ``offset / 2`` inside each edge."""

    reference = None

    def __init__(self, s, offset):
        self.s, self.offset, self.calls = s, offset, 0

    def run(self, extents, depths):
        self.calls += 1
        return [(None, ((e - self.offset) % self.s) / self.s) for e in extents]


class BowlContext(SearchContext):
    """A context whose score is a bowl in extent (and log-depth) around a known minimum."""

    def __init__(self, model, e_star, d_star=None):
        super().__init__(model=model, syn=None, meas=None, meas_mirror=None)
        self.e_star, self.d_star, self.evaluations = e_star, d_star, 0

    def score_each(self, cands):
        self.evaluations += len(cands)
        out = []
        for c in cands:
            score = 1e-3 + ((c.extent_rad - self.e_star) / DEG) ** 2
            if self.d_star is not None:
                score += math.log(c.depth_m / self.d_star) ** 2
            out.append(replace(c, score=score))
        return out


@pytest.fixture(scope="module")
def model():
    return ForwardModel(paper_case())


def test_refine_moves_each_candidate_to_the_measured_gap(model):
    s = model.spacing_rad
    offset = 3.0 * DEG  # events 1.5 deg inside each edge
    ctx = SearchContext(model=model, syn=GapSynth(s, offset), meas=None, meas_mirror=None)
    g = 0.5  # measured gap: the truth is 0.5 s + k s + offset in each branch
    families = {"direct": g}
    start = [Candidate(extent_rad=(k + g) * s + 1.0 * DEG, order=k, family="direct",
                       depth_m=1e-4, group=("direct", k)) for k in (0, 1)]
    kept, dropped = refine(ctx, start, families)
    assert not dropped
    for c, k in zip(kept, (0, 1), strict=True):
        assert c.extent_rad == pytest.approx((k + g) * s + offset, abs=1e-9)
        assert c.order == k  # the branch is kept


def test_refine_ignores_a_mistimed_synthetic_gap(model):
    # A step of more than twice max_move means the synthetic events were mistimed.
    s = model.spacing_rad
    ctx = SearchContext(model=model, syn=GapSynth(s, 0.0), meas=None, meas_mirror=None)
    c0 = Candidate(extent_rad=0.2 * s, order=0, family="direct", depth_m=1e-4,
                   group=("direct", 0))
    (c,), _ = refine(ctx, [c0], {"direct": 0.2 + 2.5 * ctx.settings.max_move_rad / s})
    assert c.extent_rad == pytest.approx(c0.extent_rad)


def test_propose_gives_both_families_in_every_branch_the_bearing_carries(model):
    ctx = SearchContext(model=model, syn=None, meas=None, meas_mirror=None)
    s, u = model.spacing_rad, model.destress_offset_rad()
    cands = propose(ctx, {"direct": 0.3, "mirror": 0.7})
    for fam, g in (("direct", 0.3), ("mirror", 0.7)):
        first = [c for c in cands if c.family == fam and c.group == (fam, 0)][0]
        assert first.extent_rad == pytest.approx(g * s + 2 * u)
        feasible = [c for c in cands if c.family == fam and c.feasible]
        assert len({c.group for c in feasible}) >= 3  # the paper bearing carries k = 0..2
    # the largest proposals are those the bearing cannot carry, with the reason
    assert any(not c.feasible and "carry" in c.note for c in cands)


def test_polish_finds_the_bottom_of_a_bowl_within_its_final_step(model):
    s = model.spacing_rad
    e_star = 1.37 * s  # inside branch 1
    ctx = BowlContext(model, e_star)
    start = Candidate(extent_rad=e_star - 1.3 * DEG, order=1, family="direct", depth_m=1e-4)
    (c,) = polish(ctx, ctx.score_each([start]), free_depth=False)
    # the compass search halves 0.25 deg down to 1/16 of it
    assert abs(c.extent_rad - e_star) <= ctx.settings.polish_step_rad / 8 + 1e-12
    assert c.order == 1


def test_polish_stays_in_its_branch(model):
    s = model.spacing_rad
    ctx = BowlContext(model, 2.05 * s)  # the bowl's bottom is in branch 2
    start = Candidate(extent_rad=1.97 * s, order=1, family="direct", depth_m=1e-4)
    (c,) = polish(ctx, ctx.score_each([start]), free_depth=False)
    assert c.order == 1 and c.extent_rad < 2 * s


def test_best_of_groups_keeps_the_best_of_each_proposal():
    a = [Candidate(extent_rad=e, order=0, family="direct", score=sc, group=g)
         for e, sc, g in ((0.1, 0.5, ("d", 0)), (0.11, 0.2, ("d", 0)), (0.5, 0.9, ("d", 1)))]
    best = best_of_groups(a)
    assert sorted(c.score for c in best) == [0.2, 0.9]


def test_candidates_are_si_and_convert_only_for_display():
    c = Candidate(extent_rad=math.radians(60.0), order=1, family="direct", depth_m=50e-6)
    d = c.to_dict()
    assert d["extent_deg"] == pytest.approx(60.0) and d["depth_um"] == pytest.approx(50.0)
    assert np.isnan(c.score) and d["score"] is None


def _scipy_log_distance(measured, model, background=None):
    """The definition: Lawson-Hanson NNLS (scipy) of the relative residuals."""
    from scipy.optimize import nnls

    w = 1.0 / measured
    cols = [model * w, w] + ([] if background is None else [background * w])
    design = np.column_stack(cols)
    coef, _ = nnls(design, np.ones_like(measured))
    return float(np.mean(np.log(measured / np.maximum(design @ coef / w, 1e-300)) ** 2))


def test_batched_log_distances_equal_scipy_nnls():
    """Spectra like the estimator's: resonances over a floor, with each fitted column
    sometimes useless (its coefficient then sits on the bound), in batches."""
    from spallkit.estimator._nnls import log_distances_numpy
    from spallkit.estimator.compare import log_distance, log_distances

    rng = np.random.default_rng(7)
    f = np.linspace(1000.0, 6000.0, 240)

    def peak(f0, zeta):
        r = f / f0
        return 1.0 / ((1 - r ** 2) ** 2 + (2 * zeta * r) ** 2)

    for trial in range(40):
        meas = (peak(rng.uniform(2000, 4000), 0.02) * rng.uniform(0.5, 2)
                + rng.uniform(0, 5) * rng.random() + rng.exponential(0.2, f.size))
        models = np.array([peak(rng.uniform(2000, 4000), rng.uniform(0.005, 0.05))
                           for _ in range(6)])
        bgs = np.array([peak(3000.0, 0.1) * (trial % 3 != 0) + 1e-12 for _ in range(6)])
        got = log_distances(meas, models, bgs)
        want = [_scipy_log_distance(meas, m, b) for m, b in zip(models, bgs, strict=True)]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        # the numpy twin of the compiled kernel: the same numbers
        np.testing.assert_allclose(log_distances_numpy(meas, models, bgs), got, rtol=1e-12,
                                   atol=1e-15)
        # two columns (no background), and the single-problem form
        want2 = _scipy_log_distance(meas, models[0])
        assert log_distance(meas, models[0]) == pytest.approx(want2, rel=1e-9, abs=1e-12)
    # a model that explains nothing but its level: the floor alone fits a flat record
    flat = np.full(f.size, 3.0)
    assert log_distance(flat, peak(3000.0, 0.01)) == pytest.approx(
        _scipy_log_distance(flat, peak(3000.0, 0.01)), rel=1e-9, abs=1e-15)


def test_log_distances_check_what_the_kernel_cannot():
    from spallkit.estimator.compare import log_distance, log_distances

    m = np.linspace(1.0, 2.0, 50)
    with pytest.raises(ValueError, match="do not match"):
        log_distance(m, m[:40])  # the compiled kernel would read past the array
    with pytest.raises(ValueError, match="do not match"):
        log_distances(m, np.stack([m, m]), m[None])  # one background for two models
    broken = m.copy()
    broken[3] = np.nan
    assert np.isinf(log_distances(m, np.stack([m, broken]))).tolist() == [False, True]


def test_the_scaled_comparison_equals_comparing_each_warped_candidate():
    # Self-calibration scores a candidate at every scale of its grid with compare_scaled;
    # it must give what compare_many of the warped features gives, to rounding.
    from spallkit.estimator.compare import Features, compare_many, compare_scaled

    rng = np.random.default_rng(7)
    fb, fe = np.linspace(2000.0, 6000.0, 32), np.linspace(2000.0, 6000.0, 20)

    def features(shift):
        def spec(f):
            return np.exp(-((f - 3500.0 - shift) / 600.0) ** 2) + 0.05 * rng.random(f.size)
        return Features(timing=None, band_psd=[(fb, spec(fb)), (fb, spec(fb))],
                        entry_spec=[spec(fe), None], exit_spec=[spec(fe), None],
                        window_s=1e-3, event_freq_hz=fe)

    meas, syn = features(0.0), features(300.0)
    # a candidate seen through a transfer path: its ring's own spectra warp it
    housed = replace(syn, ring=features(250.0))
    scales = np.geomspace(0.5, 2.0, 13)
    bgs = [{0: (0.1 + rng.random(32), 0.1 + rng.random(20)),
            1: (0.1 + rng.random(32), 0.1 + rng.random(20))} for _ in scales]
    for backgrounds, cand in ((bgs, syn), ([None] * scales.size, syn), (bgs, housed)):
        got = compare_scaled(meas, cand, scales, backgrounds)
        want = compare_many(meas, [cand.warped(float(a)) for a in scales], backgrounds)
        for (s_got, p_got), (s_want, p_want) in zip(got, want, strict=True):
            assert p_got.keys() == p_want.keys() == {"psd_x", "psd_y", "events_x"}
            assert s_got == pytest.approx(s_want, rel=1e-12, abs=1e-15)
            for part, v in p_want.items():
                assert p_got[part] == pytest.approx(v, rel=1e-12, abs=1e-15), part
    with pytest.raises(ValueError, match="13 scales"):
        compare_scaled(meas, syn, scales, [None])

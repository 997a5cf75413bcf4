"""The comb detector's false-alarm rate and power on spectra with known statistics."""

import math

import numpy as np
import pytest

from spallkit.diagnose import BearingGeometry, fault_orders
from spallkit.diagnose.evidence import comb_evidence, normalise

IN = 0.0254
ORDERS = fault_orders(BearingGeometry(8, 0.235 * IN, 1.245 * IN))
STEP = 0.005  # 200 revolutions (each bin independent)


def _noise(rng, n=8000):
    order = np.arange(n) * STEP
    # a noise periodogram: exponential bins on a smooth, sloping floor
    floor = 1e-3 * (1 + 4 * np.exp(-order / 5))
    return order, floor * rng.exponential(size=n)


def _test(spec, fam, **kw):
    args = dict(harmonics=5, sidebands=0, tolerance=0.02, shaft_mask_bins=None, tests=1,
                false_alarm=1e-2)
    args.update(kw)
    return comb_evidence(spec, ORDERS, fam, **args)


def test_false_alarm_rate_is_an_upper_bound():
    # 400 noise-only spectra: the fraction called significant at alpha stays below alpha
    # plus three binomial standard errors (Bonferroni makes it conservative)
    rng = np.random.default_rng(7)
    alpha, n = 0.05, 400
    hits = 0
    for _ in range(n):
        order, power = _noise(rng)
        spec = normalise(order, power, resolution=STEP, window_orders=1.0)
        hits += _test(spec, "BPFO").p_value < alpha
    assert hits / n <= alpha + 3 * np.sqrt(alpha * (1 - alpha) / n)


def test_planted_comb_is_found_at_its_order():
    rng = np.random.default_rng(3)
    order, power = _noise(rng)
    true = ORDERS.bpfi * 1.011  # 1.1 % slip
    for h in range(1, 6):
        i = int(round(h * true / STEP))
        power[i] += 0.03  # each line ~15 dB above the floor
    spec = normalise(order, power, resolution=STEP, window_orders=1.0)
    e = _test(spec, "BPFI")
    assert e.p_value < 1e-10
    assert e.measured_order == pytest.approx(true, rel=2e-3)  # within a bin at the top
    assert _test(spec, "BPFO").p_value > 1e-3  # another family stays quiet
    assert all(ln.level_db > 10 for ln in e.lines)


def test_shaft_harmonics_are_left_out_where_the_speed_is_measured():
    rng = np.random.default_rng(5)
    order, power = _noise(rng)
    for k in range(1, 30):  # strong shaft harmonics, as discrete components give
        power[int(round(k / STEP))] += 1.0
    spec = normalise(order, power, resolution=STEP, window_orders=1.0)
    # a comb whose lines can all sit on whole orders (FTF x 5 / 2 = 1 for this bearing?)
    e_masked = _test(spec, "BPFO", shaft_mask_bins=1.5, tolerance=0.1)
    e_open = _test(spec, "BPFO", tolerance=0.1)
    assert e_open.p_value <= e_masked.p_value


def test_detectable_level_matches_the_threshold():
    rng = np.random.default_rng(11)
    order, power = _noise(rng)
    spec = normalise(order, power, resolution=STEP, window_orders=1.0)
    e = _test(spec, "BPFO")
    # lines 3 dB above the detectable level are found, 3 dB below are not (on average)
    found = []
    for offset_db in (-3.0, 3.0):
        p = power.copy()
        for h in range(1, 6):
            i = int(round(h * ORDERS.bpfo / STEP))
            p[i] = spec.floor[i] * 10 ** ((e.detectable_db + offset_db) / 10)
        found.append(_test(normalise(order, p, resolution=STEP, window_orders=1.0),
                           "BPFO").p_value < 1e-2)
    assert found == [False, True]


@pytest.mark.parametrize("n_lines", [2, 3, 8, 25, 120])
def test_tail_walk_kernel_matches_its_numpy_twin(n_lines):
    """The compiled walk of the trimmed sum's tail table gives the numbers of the plain
    numpy loop (the same BLAS product each step: equal to rounding, 1e-13 asked), and the
    table is the tail itself: against ``exp(G s)`` computed afresh at a few ``s`` (the
    phase-type tail, to 1e-9 in the log), P(S > 0) = 1, and for two lines, S the smaller
    of two unit exponentials, P(S > s) = exp(-2 s)."""
    import scipy.linalg

    from spallkit.diagnose import evidence as ev
    from spallkit.diagnose._tail_kernel import tail_walk

    g, rates = ev._generator(n_lines)
    slow = float(rates.min())
    step = np.ascontiguousarray(scipy.linalg.expm((g + slow * np.eye(g.shape[0])) * 0.02))
    fast = tail_walk(step, 2001, slow, 0.02)
    plain = ev._tail_walk_numpy(step, 2001, slow, 0.02)
    assert np.allclose(fast, plain, rtol=1e-13, atol=1e-13)
    table = ev._log_tail_table(n_lines)
    assert table[0] == pytest.approx(0.0, abs=1e-15)
    for s in (1.0, 5.0, 20.0):
        direct = math.log(scipy.linalg.expm(g * s).sum(axis=1)[0])
        assert table[int(round(s / 0.02))] == pytest.approx(direct, abs=1e-9)
    if n_lines == 2:
        s = np.arange(table.size) * 0.02
        assert np.allclose(table, -2.0 * s, rtol=1e-12, atol=1e-12)


def test_the_diagnosis_alone_imports_no_numba():
    """A tail table built in a process without numba uses the numpy walk and does not
    import numba (the diagnosis's start-up stays free of it)."""
    import subprocess
    import sys

    code = ("import sys; from spallkit.diagnose import evidence as e; "
            "e._log_tail_table(7); print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"

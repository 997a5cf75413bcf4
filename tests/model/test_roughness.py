"""Surface-roughness excitation of the time-domain simulator (spallkit.model.roughness)."""

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal

from spallkit.casefile import paper_case_text, parse_case
from spallkit.errors import CaseFileError
from spallkit.model._numba import motion as mo
from spallkit.model.dynamics import (
    build_system,
    compiled_equations_of_motion,
    equations_of_motion,
    initial_state,
    simulate,
    simulate_batch,
)
from spallkit.model.params import OperatingPoint
from spallkit.model.response import roughness_response_psd
from spallkit.model.roughness import force_psd, roughness_force
from spallkit.signal import welch_spectrum

from ..conftest import square

FS = 32768.0
# vy_inner at the last sample and the sum of vy_outer of the paper case over 0.05 s
PINNED = (-0.0055868651920939665, 0.05520226834821048)  # H211b step control


def rough(case, force_N=1.0, **kw):
    return replace(case, operating=replace(case.operating, roughness_force_N=force_N, **kw))


@pytest.mark.parametrize("defect", ["healthy", "paper", "inner-slip"])
def test_kernel_matches_numpy_twin_with_roughness(paper, defect):
    case = {"healthy": paper.with_defect(None), "paper": paper,
            "inner-slip": replace(paper.with_defect(square(30.0, race="inner")),
                                  operating=replace(paper.operating, slip_percent=1.5))}[defect]
    system = build_system(rough(case, 5.0), duration_s=0.5)
    y0 = initial_state(system)
    rng = np.random.default_rng(2)
    for t in np.concatenate(([0.0], rng.uniform(0.0, 0.5, 300), [0.5])):
        y = y0.copy()
        y[:4] += rng.normal(0, 2e-6, 4)
        y[4:8] += rng.normal(0, 1e-3, 4)
        dydt, q = compiled_equations_of_motion(t, y, system)
        ref, q_ref = equations_of_motion(t, y, system)
        scale = np.abs(ref).max()
        assert np.allclose(dydt, ref, rtol=1e-9, atol=1e-9 * scale), (t, dydt - ref)
        assert np.allclose(q, q_ref, rtol=1e-9, atol=1e-9)


def test_compiled_force_is_the_spline(paper):
    # The force alone, isolated as the difference of the inner-ring acceleration with and
    # without it: +F / m_i on the inner ring, -F / m_o on the outer (internal force).
    case = rough(paper.with_defect(None), 3.0)
    system = build_system(case, duration_s=0.2)
    par_off = system.par.copy()
    par_off[mo.P_ROUGH] = 0.0
    off = replace(system, par=par_off)
    y = initial_state(system)
    t = np.linspace(0.0, 0.2, 2001)
    got = np.array([compiled_equations_of_motion(s, y, system)[0]
                    - compiled_equations_of_motion(s, y, off)[0] for s in t])
    f = system.roughness.force_N(t)
    a = case.assembly
    # 1e-10 N: the knot coordinate t / dt ~ 1e4 carries ~1e-12 of rounding
    assert np.allclose(got[:, 4:6] * a.inner_mass_kg, f, rtol=0, atol=1e-10)
    assert np.allclose(got[:, 6:8] * a.outer_mass_kg, -f, rtol=0, atol=1e-10)


def test_force_has_the_requested_rms_and_spectrum():
    f = roughness_force(2.5, 2e4, duration_s=2.0, seed=7)
    t = np.arange(int(2.0 * 2 * 65536)) / (2 * 65536.0)
    x = f.force_N(t)
    # 80,000 independent samples per direction: the RMS estimate scatters by ~0.3 %
    assert np.allclose(np.sqrt(np.mean(x**2, axis=0)), 2.5, rtol=0.015)
    assert abs(np.corrcoef(x.T)[0, 1]) < 0.02  # x and y independent
    fr, p = scipy.signal.welch(x, fs=2 * 65536.0, nperseg=1024, axis=0)
    band = (fr > 500) & (fr < 25e3)  # above, the spectrum falls to where leakage dominates
    ratio = p[band] / force_psd(fr[band], 2.5, 2e4)[:, None]
    # 511 Hann segments: ~5 % scatter per bin; the band average to ~0.5 %
    assert np.all(abs(ratio - 1.0) < 0.3) and abs(ratio.mean() - 1.0) < 0.03
    flat = force_psd(np.array([0.0, 0.7 * 2e4]), 1.0, 2e4)
    assert flat[1] / flat[0] > 0.95  # flat to 5 % up to 0.7 of the bandwidth


def test_reproducible_from_the_seed_and_independent_of_slip(paper):
    case = rough(paper, 1.0, slip_percent=1.0, seed=5)
    a = simulate(case, duration_s=0.03)
    b = simulate(case, duration_s=0.03)
    assert np.array_equal(a.acceleration, b.acceleration)
    c = simulate(rough(paper, 1.0, slip_percent=1.0, seed=6), duration_s=0.03)
    assert not np.array_equal(a.acceleration, c.acceleration)
    # separate streams: switching the roughness on leaves the slip as it was, and the
    # roughness does not depend on the slip
    s_on = build_system(case, duration_s=0.1)
    s_off = build_system(rough(paper, 0.0, slip_percent=1.0, seed=5), duration_s=0.1)
    s_noslip = build_system(rough(paper, 1.0, seed=5), duration_s=0.1)
    assert np.array_equal(s_on.slip.speed_rad_s, s_off.slip.speed_rad_s)
    assert np.array_equal(s_on.roughness.coefficient_N, s_noslip.roughness.coefficient_N)
    # a shorter record is forced as the start of a longer one
    long = build_system(case, duration_s=0.3).roughness
    t = np.linspace(0.0, 0.1, 501)
    assert np.allclose(long.force_N(t), s_on.roughness.force_N(t), rtol=0, atol=1e-9)


def test_off_by_default_and_unchanged(paper):
    assert OperatingPoint(20.0, 0.0, -400.0).roughness_force_N == 0.0
    assert paper.operating.roughness_force_N == 0.0
    system = build_system(paper, duration_s=0.05)
    assert system.roughness is None and system.par[mo.P_ROUGH] == 0.0
    assert system.par.size == mo.offsets(system.par)[-1]  # no coefficients packed
    res = simulate(paper, duration_s=0.05)
    # Pinned records (the integrator of spallkit.model._numba.dop853): with the roughness
    # off they equalled, bit for bit, those of the integrator before roughness existed
    # (commit 440ee9d, 5th order, since replaced); change them only with the integrator.
    assert math.isclose(res.state[-1, 5], PINNED[0], rel_tol=1e-9)
    assert math.isclose(np.sum(res.state[:, 7]), PINNED[1], rel_tol=1e-9)


def test_batch_equals_single_runs(paper):
    cases = [rough(paper.with_defect(square(e)), 2.0, seed=s)
             for e, s in ((20.0, 1), (60.0, 2), (40.0, 3))]
    singles = [simulate(c, duration_s=0.02) for c in cases]
    batch = simulate_batch(cases, duration_s=0.02, workers=2)
    for s, b in zip(singles, batch, strict=True):
        assert b.success and np.array_equal(s.acceleration, b.acceleration)


def test_case_file_keys(paper_dict):
    data = tomllib.loads(paper_case_text())
    data["operating"].update(roughness_force_N=1.5, roughness_bandwidth_hz=15000.0)
    op = parse_case(data).operating
    assert (op.roughness_force_N, op.roughness_bandwidth_hz) == (1.5, 15000.0)
    assert parse_case(paper_dict).operating.roughness_bandwidth_hz == 20000.0
    for key, bad in (("roughness_force_N", -1.0), ("roughness_force_N", 1e5),
                     ("roughness_bandwidth_hz", 0.0), ("roughness_force_N", math.nan)):
        data = tomllib.loads(paper_case_text())
        data["operating"][key] = bad
        with pytest.raises(CaseFileError, match=rf"\[operating\] {key}") as err:
            parse_case(data)
        assert "\n" not in str(err.value)


def test_max_step_spans_at_most_one_knot(paper):
    system = build_system(rough(paper, 1.0, roughness_bandwidth_hz=1e5), duration_s=0.01)
    assert system.max_step_s() <= system.roughness.knot_interval_s


# --- the healthy bearing's spectrum: the linearised prediction of Sections 3.3-3.4 -------

DURATION = 1.5  # s: 383 Welch segments of 256 samples


@pytest.fixture(scope="module")
def healthy_record(paper):
    case = rough(paper.with_defect(None), 1.0)
    res = simulate(case, duration_s=DURATION)
    return case, res


def _expected_welch(case, f_bins, damped_balls):
    """The prediction as the Welch estimator sees it: the model PSD (unit response times the
    force spectrum) smoothed by the 256-sample Hann window's spectral kernel. At 128 Hz
    resolution that kernel (main lobe +-256 Hz) is as wide as the bearing modes' half-power
    band (2 zeta f ~ 400 Hz), so the raw estimate is visibly flattened at the peaks."""
    w = scipy.signal.get_window("hann", 256)
    nu = np.arange(-2048.0, 2048.0 + 1.0, 4.0)
    kernel = np.abs(np.exp(-2j * np.pi * np.outer(nu, np.arange(256)) / FS) @ w) ** 2
    kernel /= kernel.sum()
    f = (f_bins[:, None] + nu[None, :]).ravel()
    s = roughness_response_psd(case, f, damped_balls=damped_balls) * force_psd(
        f, case.operating.roughness_force_N, case.operating.roughness_bandwidth_hz)[:, None]
    return np.einsum("bk,k->b", s[:, 0].reshape(f_bins.size, -1), kernel), \
        np.einsum("bk,k->b", s[:, 1].reshape(f_bins.size, -1), kernel)


def test_healthy_spectrum_peaks_at_the_bearing_modes(healthy_record):
    case, res = healthy_record
    f = np.arange(1000.0, 6000.0, 8.0)
    pred = roughness_response_psd(case, f)  # Eq. (20) as printed (all balls damped)
    for j in (0, 1):
        a = res.sensor_acceleration[:, j]
        peak = welch_spectrum(a, sample_rate_hz=FS).band_peak_hz(1000.0, 6000.0)
        expected = f[np.argmax(pred[:, j])]
        assert abs(peak / expected - 1.0) < 0.1, (j, peak, expected)


def test_healthy_spectrum_matches_the_linearised_response(healthy_record):
    # 1 N of roughness against 400 N of load moves the rings by ~1e-3 of the static contact
    # deflection, so the response is linear and its spectrum is that of Eq. (18) linearised,
    # with the dashpots of the loaded balls (the simulator's, ERRATA note 6).
    # Tolerance: a Welch estimate from K = 383 Hann segments at 50 % overlap scatters by
    # sqrt(1.06 / K) = 5.3 % per bin (chi-square with 2K / 1.06 degrees of freedom), so 20 %
    # per bin is ~4 sigma; over the 24 bins of 2-5 kHz the mean scatters by ~1.5 %, so 6 %.
    # A 2 % shift of a mode frequency moves the flanks by >20 %; Eq. (20)'s all-ball damping
    # halves the contact damping and is off by a factor > 2 at the peaks.
    case, res = healthy_record
    a = res.sensor_acceleration
    rel = np.hypot(res.state[:, 0] - res.state[:, 2], res.state[:, 1] - res.state[:, 3])
    assert np.std(rel) / np.mean(rel) < 5e-3  # with the quasi-static change over a ball pass
    spectra = [welch_spectrum(a[:, j], sample_rate_hz=FS) for j in (0, 1)]
    f = spectra[0].frequency_hz
    band = (f >= 2000.0) & (f <= 5000.0)
    for damped, ok in (("loaded", True), ("all", False)):
        expected = _expected_welch(case, f[band], damped)
        for j in (0, 1):
            ratio = spectra[j].psd[band] / expected[j]
            if ok:
                assert np.all(abs(ratio - 1.0) < 0.2), (j, np.round(ratio, 3))
                assert abs(ratio.mean() - 1.0) < 0.06, (j, ratio.mean())
            else:
                assert ratio.max() > 2.0, (j, np.round(ratio, 3))


def test_accuracy_with_roughness_against_a_tight_integration(paper):
    # The step controller must resolve the force's 20 kHz band: at the default tolerance the
    # record stays within the 1e-3 relative RMS of issue 3 of one integrated at rtol 1e-10.
    case = rough(paper, 2.0)
    ours = simulate(case, duration_s=0.1).sensor_acceleration
    ref = simulate(case, duration_s=0.1, rtol=1e-10).sensor_acceleration
    rel = np.sqrt(np.mean((ours - ref) ** 2, axis=0) / np.mean(ref**2, axis=0))
    assert np.all(rel < 1e-3), rel


@pytest.mark.parametrize("defect", [None, 20.0, 60.0])
@pytest.mark.parametrize("damped_balls", ["all", "loaded"])
def test_modal_response_equals_the_direct_solve(paper, defect, damped_balls):
    """The diagonalised state-space form of RoughnessResponse against the dynamic stiffness
    solved at every frequency (K - w^2 M + i w C)^-1, the definition of Eq. (18)."""
    from spallkit.model.response import _FORCES, RoughnessResponse, linearised_system

    case = paper.with_defect(None if defect is None else square(defect))
    f = np.linspace(50.0, 12000.0, 397)
    resp = RoughnessResponse(case, damped_balls=damped_balls)
    assert resp._modal
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, 12, endpoint=False)
    m, k, c = linearised_system(case, phi, damped_balls=damped_balls)
    w = 2 * np.pi * f
    z = k[:, None] - (w ** 2)[None, :, None, None] * m + 1j * w[None, :, None, None] * c[:, None]
    disp = np.linalg.solve(z, np.broadcast_to(_FORCES, z.shape[:-2] + _FORCES.shape))
    direct = np.mean(np.sum(np.abs((w ** 2)[None, :, None, None] * disp[..., 2:, :]) ** 2,
                            axis=-1), axis=0)
    np.testing.assert_allclose(resp.psd(f), direct, rtol=1e-9)
    resp._modal = False  # the fallback path is the same solve
    np.testing.assert_allclose(resp.psd(f), direct, rtol=1e-12)

"""Linearised model and rigid-body modes, Eqs. (18) to (22); the paper's Section 4.3."""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from spallkit.model.bearing import Bearing
from spallkit.model.modes import (
    eigen_modes,
    linearised_damping,
    linearised_stiffness,
    mass_matrix,
    modal_analysis,
)

from ..conftest import square


@pytest.fixture(scope="module")
def analyses(paper):
    return {e: modal_analysis(paper.with_defect(None if e is None else square(e))).to_xarray()
            for e in (None, 20.0, 60.0)}


def test_state_space_equals_printed_eq21(paper, analyses):
    # Eq. (21) in generalized form. As printed, [[0, -K], [-M, 0]] v = -lambda B v reduces to
    # (lambda^2 M + lambda C - K) b = 0 (a sign slip; its eigenvalues are real). The intended
    # first-order form of Eq. (18) is [[0, -K], [M, 0]] v = lambda [[M, C], [0, M]] v.
    ds = analyses[60.0]
    m = mass_matrix(paper.assembly)
    i = 7
    kb = np.array([[ds.k_xx_N_per_m[i], ds.k_xy_N_per_m[i]],
                   [ds.k_xy_N_per_m[i], ds.k_yy_N_per_m[i]]])
    cb = np.array([[ds.c_xx_Ns_per_m[i], ds.c_xy_Ns_per_m[i]],
                   [ds.c_xy_Ns_per_m[i], ds.c_yy_Ns_per_m[i]]])
    k = linearised_stiffness(kb, paper.assembly)
    c = linearised_damping(cb, paper.assembly)
    z = np.zeros((4, 4))
    lam = scipy.linalg.eigvals(np.block([[z, -k], [m, z]]), np.block([[m, c], [z, m]]))
    f_ref = np.sort(np.abs(lam[lam.imag > 0])) / (2 * math.pi)
    zeta_ref = np.abs(lam[lam.imag > 0].real) / np.abs(lam[lam.imag > 0])
    f = ds.natural_frequency_hz.values[i]
    assert np.sort(f) == pytest.approx(f_ref, rel=1e-10)
    assert np.sort(ds.damping_ratio.values[i]) == pytest.approx(np.sort(zeta_ref), rel=1e-8)


def test_rigid_bearing_single_mass_limit(paper):
    # With a (nearly) rigid bearing both rings move together on the support:
    # omega = sqrt(k_o / (m_i + m_o)).
    b = replace(paper.bearing, load_deflection_factor=7.93e9 * 1e8)
    ds = modal_analysis(paper.with_defect(None).__class__(
        bearing=b, assembly=paper.assembly, operating=paper.operating, damping=paper.damping),
        cage_steps=8).to_xarray()
    expected = math.sqrt(paper.assembly.support_stiffness_y_N_per_m / 0.6) / (2 * math.pi)
    for label in ("x1", "y1"):
        f = ds.natural_frequency_hz.sel(mode=label).values
        assert f == pytest.approx(expected, rel=1e-4)  # error ~ k_o / k_b ~ 1e-6


def test_undamped_limit_matches_symmetric_eigenproblem(paper):
    kb = np.array([[[5e7, 2e6], [2e6, 7e7]]])
    k = linearised_stiffness(kb, paper.assembly)
    m = mass_matrix(paper.assembly)
    omega, zeta, _ = eigen_modes(m, k, np.zeros_like(k))
    ref = np.sqrt(scipy.linalg.eigh(k[0], m, eigvals_only=True))
    assert np.sort(omega[0]) == pytest.approx(ref, rel=1e-10)
    assert np.all(zeta < 1e-7)


def test_period_is_one_ball_spacing(paper):
    for extent in (20.0, 60.0):
        phi = np.linspace(0, 2 * math.pi / 9, 20, endpoint=False)
        a = modal_analysis(paper.with_defect(square(extent)), cage_angle_rad=phi).to_xarray()
        b = modal_analysis(paper.with_defect(square(extent)),
                           cage_angle_rad=phi + 2 * math.pi / 9).to_xarray()
        assert np.allclose(a.k_yy_N_per_m, b.k_yy_N_per_m, rtol=1e-9)
        assert np.allclose(a.natural_frequency_hz, b.natural_frequency_hz, rtol=1e-9)
        # ... and the variation is real, not constant
        assert float(a.k_yy_N_per_m.max() - a.k_yy_N_per_m.min()) > 0.05 * float(
            a.k_yy_N_per_m.mean())


def test_cross_coupling_is_small(analyses):
    # Section 4.3: |k_xy| much smaller than k_xx and k_yy (here at most ~30 % of the
    # smallest direct stiffness and ~10 % on average; Fig. 3e shows the same order).
    for e in (20.0, 60.0):
        ds = analyses[e]
        kxy = np.abs(ds.k_xy_N_per_m.values)
        direct = np.minimum(ds.k_xx_N_per_m.values, ds.k_yy_N_per_m.values)
        assert kxy.max() < 0.35 * direct.min()
        assert kxy.mean() < 0.1 * direct.mean()


def test_two_modes_are_x_dominated_and_two_y(analyses):
    for ds in analyses.values():
        xf = ds.x_fraction
        assert float(xf.sel(mode=["x1", "x2"]).min()) > 0.5
        assert float(xf.sel(mode=["y1", "y2"]).max()) < 0.5
        f = ds.natural_frequency_hz
        assert np.all(f.sel(mode="x1") < f.sel(mode="x2"))
        assert np.all(f.sel(mode="y1") < f.sel(mode="y2"))


def test_paper_trends_from_20_to_60_degrees(analyses):
    # Section 4.3 with ERRATA note 9: at 60 deg mean k_yy and the y modes are lower, mean
    # k_xx and the x modes higher, than at 20 deg.
    a, b = analyses[20.0], analyses[60.0]
    assert float(b.k_yy_N_per_m.mean()) < float(a.k_yy_N_per_m.mean())
    assert float(b.k_xx_N_per_m.mean()) > float(a.k_xx_N_per_m.mean())
    fa = a.natural_frequency_hz.mean("cage_angle_rad")
    fb = b.natural_frequency_hz.mean("cage_angle_rad")
    for label in ("x1", "x2"):
        assert float(fb.sel(mode=label)) > float(fa.sel(mode=label))
    for label in ("y1", "y2"):
        assert float(fb.sel(mode=label)) < float(fa.sel(mode=label))


def test_frequencies_real_positive_and_damping_sane(analyses):
    for ds in analyses.values():
        assert np.all(np.isfinite(ds.natural_frequency_hz)) and np.all(ds.natural_frequency_hz > 0)
        assert np.all((ds.damping_ratio > 0) & (ds.damping_ratio < 1))


def test_dataset_is_labelled_with_units(analyses):
    ds = analyses[20.0]
    assert list(ds.mode.values) == ["x1", "x2", "y1", "y2"]
    for name in ("k_xx_N_per_m", "natural_frequency_hz", "Q_N", "cage_angle_rad"):
        assert "units" in ds[name].attrs


def test_bearing_geometry_checks():
    with pytest.raises(ValueError):
        Bearing(9, 20e-3, 19.66e-3, 0.0, 0.0, 7.93e9)


def test_result_accessors_agree_with_the_dataset(paper):
    res = modal_analysis(paper, cage_steps=24)
    ds = res.to_xarray()
    for label in ("x1", "x2", "y1", "y2"):
        assert np.array_equal(res.frequency_hz(label),
                              ds.natural_frequency_hz.sel(mode=label).values)
        assert np.array_equal(res.damping_ratio_of(label), ds.damping_ratio.sel(mode=label).values)
    assert np.array_equal(res.frequency_hz(["x2", "y2"]),
                          ds.natural_frequency_hz.sel(mode=["x2", "y2"]).values)
    assert np.array_equal(res.k_yy_N_per_m, ds.k_yy_N_per_m.values)
    assert np.array_equal(res.cage_angle_rad, ds.cage_angle_rad.values)
    summary = res.summary()
    assert summary["modes"]["y1"]["f_mean_hz"] == float(ds.natural_frequency_hz.sel(
        mode="y1").values.mean())
    assert summary["k_xx_N_per_m"]["max"] == float(ds.k_xx_N_per_m.values.max())
    with pytest.raises(KeyError, match="x1, x2, y1, y2"):
        res.frequency_hz("z1")

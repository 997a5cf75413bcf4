"""The housing fitted with the defect on the defective record alone (estimator.housing)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from spallkit.estimator.compare import Features, compare
from spallkit.estimator.estimate import estimate_defect
from spallkit.estimator.housing import blurred_power, fit_housing, seen_through
from spallkit.estimator.settings import DEFAULT_SETTINGS
from spallkit.io import Signal
from spallkit.model.dynamics import simulate
from spallkit.model.transfer import TransferPath

from ..conftest import square

FS = 32768.0


def _hann_blur(path, f, duration_s):
    """|T|^2 convolved with the power kernel of a Hann window of ``duration_s``, by
    brute force on a fine grid: the reference for :func:`blurred_power`."""
    df = 0.5
    grid = np.arange(f[0] - 3000.0, f[-1] + 3000.0, df)
    n = int(round(duration_s * 2**16))  # the window at 65.5 kHz, zero-padded to 1 Hz / 2
    w = np.hanning(n)
    nfft = int(round(2**16 / df))
    k = np.abs(np.fft.fft(w, nfft)) ** 2
    k = np.fft.fftshift(k)
    nu = (np.arange(nfft) - nfft // 2) * df
    keep = np.abs(nu) < 3000.0
    k, nu = k[keep], nu[keep]
    k /= k.sum()
    full = np.convolve(path.power(grid), k, mode="same")
    return np.interp(f, grid, full)


@pytest.mark.parametrize("duration_s", [1 / 128.0, 2e-3])
def test_blurred_power_is_the_windowed_spectrum_of_a_mode(duration_s):
    """blurred_power against |T|^2 convolved with the Hann window's power kernel, for a
    mode narrower than the window's resolution (half-width 20 Hz against 92 and 360 Hz):
    the peak's area within 1 % (it is kept exactly) and its height within 10 % (the
    kernel's main lobe taken for a Gaussian of its 3 dB width), and over the band the
    median error 5 % (the kernel's side lobes, which the Gaussian lacks, raise the far
    tails)."""
    path = TransferPath((2000.0,), (0.01,), (1.0,))
    f = np.arange(1000.0, 3000.0, 1.0)
    ref = _hann_blur(path, f, duration_s)
    ours = blurred_power(path, f, duration_s)
    assert abs(np.sum(ours - 1) / np.sum(ref - 1) - 1) < 0.01
    assert abs(ours.max() / ref.max() - 1) < 0.10
    assert np.median(np.abs(np.log(ours / ref))) < 0.05
    # a long window sees the mode as it is
    assert np.allclose(blurred_power(path, f, 10.0), path.power(f), rtol=1e-2)
    assert np.array_equal(blurred_power(path, f, math.inf), path.power(f))


def _features(scale_to=1.0):
    """Smooth spectra of two channels (a broad bearing-like peak each), on the grids of
    the estimator's features: 128 Hz bins in the band, 2 ms ring-down windows."""
    fb = np.arange(800.0, 7000.0, 128.0)
    fe = np.arange(800.0, 7000.0, 125.0)

    def peak(f, f0, z):
        r = f / f0
        return 1.0 / ((1 - r * r) ** 2 + (2 * z * r) ** 2)

    band = [(fb, peak(fb, 3000.0, 0.12)), (fb, peak(fb, 3200.0, 0.12))]
    entry = [peak(fe, 2900.0, 0.12), peak(fe, 3100.0, 0.12)]
    exit_ = [peak(fe, 3050.0, 0.12), peak(fe, 3300.0, 0.12)]
    feats = Features(timing=None, band_psd=band, entry_spec=entry, exit_spec=exit_,
                     window_s=2e-3, event_freq_hz=fe)
    return feats.warped(scale_to)


def test_a_warp_moves_the_assembly_and_leaves_the_housing_in_place():
    """Features seen through a sharp housing mode (half-width 20 Hz in 128 Hz bins and
    2 ms windows) and warped to another assembly scale are those of the warped ring seen
    through the same housing: the ring's part alone is moved (its own spectra, kept in
    ``ring``). Reading the housed spectra at ``f / scale`` and restoring the path with
    the sharp ``|T(f)|^2 / |T(f / scale)|^2`` instead cuts a notch and raises a spike of
    more than a factor of ten at the mode (shown here as the reason for the design)."""
    path = TransferPath((2000.0,), (0.01,), (2.0,))
    ring = _features()
    housed = seen_through(ring, path)
    assert housed.ring is ring  # the ring's own spectra, kept for a warp
    assert housed.warped(1.0).band_psd[0][1] == pytest.approx(housed.band_psd[0][1],
                                                              rel=1e-12)
    for scale in (0.8, 1.25):
        got, want = housed.warped(scale), seen_through(ring.warped(scale), path)
        assert got.ring is None
        for g, w in zip([b[1] for b in got.band_psd] + got.entry_spec + got.exit_spec,
                        [b[1] for b in want.band_psd] + want.entry_spec + want.exit_spec,
                        strict=True):
            assert g == pytest.approx(w, rel=1e-9)
        fb, pb = housed.band_psd[0]
        sharp = np.interp(fb / scale, fb, pb) * path.power(fb) / path.power(fb / scale)
        assert np.max(np.abs(np.log(sharp / want.band_psd[0][1]))) > math.log(10.0)


@pytest.mark.parametrize("race", ["outer", "inner"])
def test_a_synthesis_through_a_path_keeps_the_rings_spectra(paper, race):
    """The synthesizer of a case with a transfer path gives each candidate the outer
    ring's spectra at the same events, band-passed (and, for the outer race's steady
    pass, tiled) as the sensor's were; without a path, none. A path that is a pure gain
    of 2 makes every sensor spectrum, mode band and ring-downs of both events, exactly
    4 times the ring's; a mode shows in the mode band, and mirroring swaps the ring's
    events with the sensor's."""
    from spallkit.estimator.forward import ForwardModel

    model = ForwardModel(paper.with_defect(None), race=race)
    band = model.analysis_band(FS)
    gain = TransferPath((), (), (), 2.0)
    mode = TransferPath((3000.0,), (0.02,), (1.5,))
    for path in (None, gain, mode):
        m = model if path is None else model.through(path)
        syn = m.synthesizer(sample_rate_hz=FS, band=band,
                            channels=[np.zeros(8192), np.zeros(8192)], window_s=2e-3)
        feats, _ = syn.run([math.radians(20.0)], [1e-4])[0]
        assert (feats.ring is not None) is (path is not None)
        if path is None:
            continue
        ring = feats.ring
        assert ring.timing is feats.timing and ring.ring is None
        if path is gain:
            for ch in (0, 1):
                assert feats.band_psd[ch][1] == pytest.approx(4 * ring.band_psd[ch][1],
                                                              rel=1e-9)
                for own, its in ((feats.entry_spec, ring.entry_spec),
                                 (feats.exit_spec, ring.exit_spec)):
                    assert own[ch] == pytest.approx(4 * its[ch], rel=1e-9)
            flip = feats.mirrored()
            assert flip.ring.entry_spec[1] is ring.exit_spec[1]
        else:
            f = feats.band_psd[1][0]
            ratio = feats.band_psd[1][1] / ring.band_psd[1][1]
            # the Welch bins see |T|^2 blurred: away from the mode, |T|^2 itself
            far = np.abs(f - 3000.0) > 600.0
            assert np.median(np.abs(np.log(ratio[far] / mode.power(f[far])))) < 0.1


def test_a_warp_keeps_a_spectrum_where_the_ring_has_none():
    """``warp_spectrum`` multiplies by ``S_ring(f / a) / S_ring(f)``; where the ring's
    spectrum is zero there is nothing of it to move, so the factor is 1 (finite)."""
    from spallkit.estimator.compare import warp_spectrum

    f = np.linspace(1000.0, 2000.0, 11)
    ring = np.where(f < 1500.0, 0.0, 1.0 + f / 1000.0)
    power = 3.0 * (1.0 + f / 1000.0)
    for scale in (1.1, np.array([0.9, 1.1])):
        out = warp_spectrum(f, power, ring, scale)
        assert np.all(np.isfinite(out))
        rows = np.atleast_2d(out)
        assert np.array_equal(rows[:, f < 1500.0], np.broadcast_to(
            power[f < 1500.0], rows[:, f < 1500.0].shape))


def test_fit_recovers_a_housing_and_the_assembly_scale():
    """A record made of a candidate's spectra at another assembly scale, seen through a
    two-mode housing: the fit finds both modes (frequency within 1 %, damping within
    25 %: they are narrower than the bins), the scale within 1 %, and explains the
    record (score below 1 % of the start's)."""
    true = TransferPath((1500.0, 4200.0), (0.02, 0.03), (1.5, 0.8))
    meas = seen_through(_features(1.1), true)
    fit = fit_housing(meas, _features(), None, 1.0, (1000.0, 6500.0),
                      settings=DEFAULT_SETTINGS)
    assert fit.path is not None and fit.path.n_modes >= 2
    assert fit.score < 0.01 * fit.score_without
    assert abs(fit.scale / 1.1 - 1) < 0.01
    for f0, z0 in zip(true.frequency_hz, true.damping_ratio, strict=True):
        k = int(np.argmin(np.abs(np.array(fit.path.frequency_hz) - f0)))
        assert abs(fit.path.frequency_hz[k] / f0 - 1) < 0.01
        assert abs(fit.path.damping_ratio[k] / z0 - 1) < 0.25


def test_no_housing_no_mode():
    """Without a housing the candidate explains the record: no mode is kept."""
    fit = fit_housing(_features(), _features(), None, 1.0, (1000.0, 6500.0),
                      settings=DEFAULT_SETTINGS)
    assert fit.path is None and fit.score == fit.score_without == pytest.approx(0.0,
                                                                                 abs=1e-9)


def test_start_refines_another_candidates_housing():
    true = TransferPath((1500.0,), (0.02,), (1.5,))
    meas = seen_through(_features(), true)
    near = TransferPath((1560.0,), (0.03,), (1.0,))
    fit = fit_housing(meas, _features(), None, 1.0, (1000.0, 6500.0),
                      settings=DEFAULT_SETTINGS, start=near)
    assert fit.path.n_modes == 1 and abs(fit.path.frequency_hz[0] / 1500.0 - 1) < 0.01
    assert fit.score < compare(meas, seen_through(_features(), near))[0]


def _housed_record(paper, extent_deg, housing, *, seed=3, snr_db=20.0):
    op = replace(paper.operating, slip_percent=1.0, seed=seed)
    a = simulate(replace(paper, operating=op).with_defect(square(extent_deg)),
                 duration_s=1.0).sensor_acceleration.copy()
    a = housing.apply(a, FS, axis=0)
    rng = np.random.default_rng(seed)
    for ch in range(2):
        a[:, ch] += rng.normal(0.0, a[:, ch].std() / math.sqrt(10 ** (snr_db / 10)), len(a))
    return Signal(FS, a[:, 0], a[:, 1])


def test_a_record_behind_a_housing_without_a_baseline(paper):
    """The paper's machine behind a housing mode inside the mode band, no baseline: the
    search without a path reproduces the record poorly, so the housing is fitted with
    the defect; the answer says so (in words, in ``housing`` and in the JSON), finds the
    housing mode within 3 %, and its interval holds the true extent. Without the fit
    (housing_from_record off) the best score is more than twice as bad."""
    housing = TransferPath((1800.0,), (0.02,), (1.0,))
    rec = _housed_record(paper, 20.0, housing)
    case = paper.with_defect(None)
    res = estimate_defect(rec, case, keep_views=True)
    assert "a housing fitted with the defect" in res.message
    assert res.housing is not None and res.to_dict()["housing"]["frequency_hz"]
    assert res.views  # the record-versus-model view, through the fitted housing
    said = res.assembly.split("a housing fitted with the defect, ")[1]
    f_said = [float(t.split(" Hz")[0]) for t in said.split("mode(s) at ")[1].split(", ")
              if " Hz" in t]
    assert min(abs(f / 1800.0 - 1) for f in f_said) < 0.03
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo <= 20.0 <= hi
    best = min(c.score for c in res.candidates if c.feasible)
    off = estimate_defect(rec, case, settings=replace(DEFAULT_SETTINGS,
                                                      housing_from_record=False))
    assert best < 0.5 * min(c.score for c in off.candidates if c.feasible)


def test_cli_fits_the_housing_unless_told_not_to(paper, tmp_path):
    """``spallkit estimate`` on a record behind a housing, no baseline: the JSON's
    ``housing`` holds the fitted path; with ``--no-housing-fit`` it is null and the
    answer is the one without the fit."""
    import json

    from typer.testing import CliRunner

    from spallkit.cli import app

    rec = _housed_record(paper, 20.0, TransferPath((1800.0,), (0.02,), (1.0,)))
    t = np.arange(rec.ax.size) / FS
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, rec.ax, rec.ay]), delimiter=",",
               header="t,ax,ay", comments="")
    from pathlib import Path

    case = Path(__file__).resolve().parents[2] / "examples" / "unknown_defect.toml"
    runner = CliRunner()
    fitted = runner.invoke(app, ["estimate", str(path), "--case", str(case), "--json"])
    assert fitted.exit_code == 0, fitted.output
    assert json.loads(fitted.stdout)["housing"]["frequency_hz"]
    plain = runner.invoke(app, ["estimate", str(path), "--case", str(case), "--json",
                                "--no-housing-fit"])
    assert plain.exit_code == 0, plain.output
    assert json.loads(plain.stdout)["housing"] is None

"""Fault frequencies and bands against published values."""

import math

import numpy as np
import pytest

from spallkit.diagnose import BearingGeometry, fault_bands, fault_orders
from spallkit.model.bearing import characteristic_frequencies

IN = 0.0254
MFPT = BearingGeometry(8, 0.235 * IN, 1.245 * IN, 0.0)
CWRU = BearingGeometry(9, 0.3126 * IN, 1.537 * IN, 0.0)  # 6205-2RS JEM SKF, drive end


def test_mfpt_published_fault_frequencies():
    # MFPT data set: BPFO 81.125 Hz and BPFI 118.875 Hz at 25 Hz, published to 3 decimals
    f = fault_orders(MFPT)
    assert f.bpfo * 25 == pytest.approx(81.125, abs=1e-3)
    assert f.bpfi * 25 == pytest.approx(118.875, abs=1e-3)
    assert f.bpfo + f.bpfi == pytest.approx(8.0)  # N_b (FTF + (1 - FTF)): exact identity


def test_cwru_published_fault_frequencies():
    # CWRU bearing data centre, 6205-2RS at 1797 rpm: BPFO 107.4 Hz, BPFI 162.2 Hz (their
    # table gives multiples of the running speed 3.5848 and 5.4152)
    f = fault_orders(CWRU)
    assert f.bpfo * 1797 / 60 == pytest.approx(107.4, abs=0.05)
    assert f.bpfi * 1797 / 60 == pytest.approx(162.2, abs=0.05)
    assert f.bpfo == pytest.approx(3.5848, abs=5e-5)
    assert f.bpfi == pytest.approx(5.4152, abs=5e-5)
    assert f.ftf == pytest.approx(0.39828, abs=5e-5)
    assert 2 * f.bsf == pytest.approx(4.7135, abs=1e-4)  # their "BSF" is twice the spin


def test_orders_scale_to_hertz_like_the_model():
    ch = characteristic_frequencies(CWRU, 29.95)
    f = fault_orders(CWRU)
    assert f.bpfo * 29.95 == pytest.approx(ch.bpfo_hz, rel=1e-14)
    assert f.ftf * 29.95 == pytest.approx(ch.cage_hz, rel=1e-14)
    # a contact angle lowers the cage's share of (1 - d cos a / D) / 2
    tilted = BearingGeometry(9, 0.3126 * IN, 1.537 * IN, math.radians(15))
    assert fault_orders(tilted).ftf > f.ftf


def test_bands_labels_sidebands_and_widths():
    b = fault_bands(MFPT, 25.0, harmonics=3, sidebands=2, width_fraction=0.01)
    inner = [i for i, fam in enumerate(b.family) if fam == "BPFI"]
    assert len(inner) == 3 * 5
    assert b.label[inner[0]] == "1xBPFI-2fs" and b.label[inner[2]] == "1xBPFI"
    assert b.frequency_hz[inner[1]] == pytest.approx(118.875 - 25, abs=1e-3)
    ball = [i for i, fam in enumerate(b.family) if fam == "BSF"]
    f = fault_orders(MFPT)
    assert b.order[ball[2]] == pytest.approx(2 * f.bsf)  # 1x2xBSF
    assert b.order[ball[3]] == pytest.approx(2 * f.bsf + f.ftf)  # + FTF sideband
    outer = [i for i, fam in enumerate(b.family) if fam == "BPFO"]
    assert len(outer) == 3  # no sidebands on the stationary race
    w = b.high_hz - b.low_hz
    np.testing.assert_allclose(w[outer], 2 * 0.01 * np.arange(1, 4) * f.bpfo * 25)
    rows = b.to_dict()
    assert rows[0]["family"] == "BPFO" and rows[0]["harmonic"] == 1


@pytest.mark.parametrize("kwargs", [dict(harmonics=0), dict(sidebands=-1),
                                    dict(width_fraction=0.6), dict(families=("XYZ",))])
def test_bands_refuse_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        fault_bands(MFPT, 25.0, **kwargs)


def test_geometry_refuses_impossible_bearings():
    with pytest.raises(ValueError, match="n_balls"):
        BearingGeometry(2, 0.01, 0.05)
    with pytest.raises(ValueError, match="ball_diameter_m"):
        BearingGeometry(8, 0.06, 0.05)

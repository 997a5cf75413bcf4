"""One Nyquist margin (issue 22): every analysis band ends at the same fraction of the
sample rate, :data:`spallkit.sampling.NYQUIST_FRACTION`, and the one use that needs
another (a band-pass's top edge) derives it from that one."""

import numpy as np

from spallkit.calibration.identify import identify_modes
from spallkit.calibration.settings import CalibrationSettings
from spallkit.diagnose.settings import DiagnoseSettings
from spallkit.estimator.settings import EstimatorSettings
from spallkit.sampling import NYQUIST_FRACTION
from spallkit.signal.filters import FILTER_EDGE_FRACTION


def test_every_settings_object_ends_its_bands_at_the_one_margin():
    assert CalibrationSettings().nyquist_fraction == NYQUIST_FRACTION
    assert EstimatorSettings().band_nyquist_fraction == NYQUIST_FRACTION
    assert DiagnoseSettings().nyquist_fraction == NYQUIST_FRACTION


def test_the_filter_edge_lies_halfway_from_the_margin_to_nyquist():
    # 95 % of Nyquist, exactly the number it was before it was derived from the margin
    assert FILTER_EDGE_FRACTION == 0.95 * 0.5
    assert NYQUIST_FRACTION < FILTER_EDGE_FRACTION < 0.5


def test_a_search_band_past_the_margin_is_ended_there():
    fs = 8192.0
    x = np.random.default_rng(0).normal(size=16384)
    (mode,) = identify_modes([x, None], fs, {"x2": (1000.0, 0.5 * fs)}).modes
    assert mode.band_hz == (1000.0, NYQUIST_FRACTION * fs)

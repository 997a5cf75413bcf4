"""The report renders in a real browser: headless Chromium opens report.html from a quick
run, every image loads, and the screenshot (kept as test-artifacts/report.png) is not blank.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from .test_paper import quick_run

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="/usr/bin/chromium is missing (Debian package 'chromium'; .ci/run installs it)")

# Written into a copy of the report: counts the images that decoded, after the load event.
_CHECK = ("<script>window.addEventListener('load', function () {"
          "var im = document.images, n = 0;"
          "for (var i = 0; i < im.length; i++) { if (im[i].complete && im[i].naturalWidth > 0)"
          " n++; }"
          "var d = document.createElement('div'); d.id = 'img-check';"
          "d.textContent = 'loaded ' + n + ' of ' + im.length; document.body.appendChild(d);"
          "});</script>")


def _chromium(*args: str) -> subprocess.CompletedProcess:
    profile = tempfile.mkdtemp(prefix="spallkit-chromium-")
    try:
        return subprocess.run(
            [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={profile}", "--hide-scrollbars", *args],
            capture_output=True, text=True, timeout=120)
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def screenshot(url: str, name: str, window: str) -> np.ndarray:
    """The page at ``url`` in a ``window`` ("W,H") as RGB (kept as test-artifacts/NAME),
    checked to exist and to be more than 2 % ink."""
    from matplotlib.image import imread

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / name
    shot.unlink(missing_ok=True)
    r = _chromium(f"--window-size={window}", f"--screenshot={shot}", url)
    assert shot.is_file(), f"no screenshot (exit {r.returncode}): {r.stderr[-2000:]}"
    rgb = imread(shot)[..., :3]
    ink = np.any(rgb < 0.9, axis=-1)
    assert ink.mean() > 0.02, f"only {ink.mean():.2%} of the page is not white"
    return rgb


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    return quick_run(tmp_path_factory)[0] / "report.html"


def test_every_image_loads(report, tmp_path):
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"),
                     encoding="utf-8")
    r = _chromium("--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    found = re.search(r'id="img-check">loaded (\d+) of (\d+)<', r.stdout)
    assert found, f"no result in the DOM dump (exit {r.returncode}): {r.stderr[-2000:]}"
    loaded, total = map(int, found.groups())
    assert total == 4 and loaded == total


def test_screenshot_is_not_blank(report):
    rgb = screenshot(report.as_uri(), "report.png", "1200,4000")
    assert rgb.shape[0] >= 4000 and rgb.shape[1] >= 1200
    assert np.ptp(rgb) > 0.5, "the screenshot is uniform"
    # the figures are there: rows far down the page carry colour (plot lines), not just text
    saturated = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.3
    assert saturated[1500:].mean() > 1e-3

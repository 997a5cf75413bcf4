"""The diagnose report renders in a real browser: headless Chromium opens it, its figure is
drawn, and the screenshot (kept as test-artifacts/diagnose-report.png) is not blank."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from spallkit.casefile import load_geometry
from spallkit.diagnose import diagnose
from spallkit.diagnose.report import write_report
from spallkit.io import read_signal

from ..paper.test_report_browser import _CHECK, ARTIFACTS, CHROMIUM, _chromium

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="/usr/bin/chromium is missing (Debian package 'chromium'; .ci/run installs it)")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    geometry, nominal = load_geometry(ROOT / "examples" / "mfpt_nice.toml")
    signal = read_signal(ROOT / "examples" / "inner_race_fault.wav")
    path = tmp_path_factory.mktemp("diagnose") / "report.html"
    write_report(path, diagnose(signal, geometry, shaft_speed_hz=nominal), source="example")
    return path


def test_the_page_loads_whole(report, tmp_path):
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"),
                     encoding="utf-8")
    r = _chromium("--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    assert re.search(r'id="img-check">loaded 0 of 0<', r.stdout), r.stderr[-2000:]
    assert "inner race" in r.stdout and "<svg" in r.stdout
    assert r.stdout.count("<tr") >= 5  # the evidence table: a header and four families


@pytest.mark.parametrize("width", [1280, 800])
def test_screenshot_is_not_blank(report, width):
    from matplotlib.image import imread

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / f"diagnose-report-{width}.png"
    shot.unlink(missing_ok=True)
    r = _chromium(f"--window-size={width},2400", f"--screenshot={shot}", report.as_uri())
    assert shot.is_file(), f"no screenshot (exit {r.returncode}): {r.stderr[-2000:]}"
    rgb = imread(shot)[..., :3]
    assert rgb.shape[1] >= width
    ink = np.any(rgb < 0.9, axis=-1)
    assert ink.mean() > 0.02, f"only {ink.mean():.2%} of the page is not white"
    saturated = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.3  # the plots' colours
    assert saturated[600:].mean() > 1e-3

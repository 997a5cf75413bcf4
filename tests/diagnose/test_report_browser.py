"""The diagnose report renders in a real browser: headless Chromium opens it, its figure is
drawn, and the screenshot (kept as test-artifacts/diagnose-report.png) is not blank."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from spallkit.casefile import load_geometry
from spallkit.diagnose import diagnose
from spallkit.diagnose.report import write_report
from spallkit.io import read_signal

from ..paper.test_report_browser import _CHECK, CHROMIUM, _chromium, screenshot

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
    rgb = screenshot(report.as_uri(), f"diagnose-report-{width}.png", f"{width},2400")
    assert rgb.shape[1] >= width
    saturated = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.3  # the plots' colours
    assert saturated[600:].mean() > 1e-3

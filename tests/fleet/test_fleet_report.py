"""report.html in a real browser: headless Chromium renders one row per machine, most
urgent first, each with its trend plot, offline (the screenshot is kept as
test-artifacts/fleet-report.png)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spallkit.fleet.report import write_report
from spallkit.fleet.trend import machine_trends

from ..paper.test_report_browser import ARTIFACTS, CHROMIUM, _chromium

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="/usr/bin/chromium is missing (Debian package 'chromium'; .ci/run installs it)")

# Written into a copy of the report: what the browser laid out, after the load event.
_CHECK = ("<script>window.addEventListener('load', function () {"
          "var rows = document.querySelectorAll('#machines tbody tr'), out = [];"
          "for (var i = 0; i < rows.length; i++) { var svg = rows[i].querySelector('svg');"
          "var box = svg ? svg.getBoundingClientRect() : {width: 0, height: 0};"
          "out.push(rows[i].dataset.machine + ':' + rows[i].dataset.status + ':' +"
          "Math.round(box.width) + 'x' + Math.round(box.height) + ':' +"
          "(svg ? svg.querySelectorAll('circle').length : -1)); }"
          "var d = document.createElement('div'); d.id = 'layout';"
          "d.textContent = out.join('|'); document.body.appendChild(d);"
          "});</script>")


def _machine(name: str, sizes, detected=True, start="2025-01-06") -> pd.DataFrame:
    sizes = np.asarray(sizes, float)
    return pd.DataFrame({
        "machine": name, "time": pd.date_range(start, periods=len(sizes), freq="8D"),
        "status": "ok", "message": "", "fault_detected": detected, "size_class": "sized",
        "extent_mm": sizes, "extent_mm_low": sizes - 0.4, "extent_mm_high": sizes + 0.4,
        "upper_bound_mm": np.nan})


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    days = 8.0 * np.arange(12)
    wiggle = np.tile([0.1, -0.1], 6)
    results = pd.concat([
        _machine("pump <1>", 4.0 + 0.04 * days + wiggle),  # the name is escaped
        _machine("fan-2", 3.0 + 0.05 * days + 0.2 * np.maximum(days - 50, 0) + wiggle),
        _machine("motor-3", [np.nan] * 12, detected=False),
        _machine("press-4", 8.0 + wiggle),
        _machine("mill-5", [np.nan] * 10 + [2.0, 2.2], detected=[False] * 10 + [True] * 2),
    ], ignore_index=True)
    trends = machine_trends(results, limit_mm=12.0)
    path = tmp_path_factory.mktemp("fleet-report") / "report.html"
    write_report(path, trends, results=results, limit_mm=12.0, source=Path("fleet.csv"))
    return path


def test_report_is_self_contained(report):
    text = report.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*['"]?(https?:|//)""", text)
    assert "<script" not in text and "pump &lt;1&gt;" in text


def test_rows_sorted_by_urgency_each_with_its_plot(report, tmp_path):
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"),
                     encoding="utf-8")
    r = _chromium("--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    found = re.search(r'id="layout">([^<]*)<', r.stdout)
    assert found, f"no result in the DOM dump (exit {r.returncode}): {r.stderr[-2000:]}"
    rows = [row.split(":") for row in found.group(1).replace("&lt;", "<")
            .replace("&gt;", ">").split("|")]
    assert [(m, s) for m, s, _, _ in rows] == [
        ("fan-2", "limit reached"), ("pump <1>", "growing"), ("mill-5", "watch"),
        ("press-4", "not growing"), ("motor-3", "healthy")]
    assert all(size == "240x72" for _, _, size, _ in rows)
    assert [int(n) for *_, n in rows] == [12, 12, 2, 12, 0]  # one dot per sized record


def test_screenshot_is_not_blank(report):
    from matplotlib.image import imread

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "fleet-report.png"
    shot.unlink(missing_ok=True)
    r = _chromium("--window-size=1400,900", f"--screenshot={shot}", report.as_uri())
    assert shot.is_file(), f"no screenshot (exit {r.returncode}): {r.stderr[-2000:]}"
    rgb = imread(shot)[..., :3]
    ink = np.any(rgb < 0.9, axis=-1)
    assert ink.mean() > 0.02, f"only {ink.mean():.2%} of the page is not white"
    saturated = (rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.3  # status badges, trend lines
    assert saturated.mean() > 2e-3


# Written into a copy of the report: the width of each machine's notes cell, as laid out.
_NOTES = ("<script>window.addEventListener('load', function () {"
          "var cells = document.querySelectorAll('#machines tbody td.msg'), out = [];"
          "for (var i = 0; i < cells.length; i++) {"
          "out.push(Math.round(cells[i].getBoundingClientRect().width)); }"
          "var t = document.getElementById('machines').getBoundingClientRect();"
          "var d = document.createElement('div'); d.id = 'notes';"
          "d.textContent = out.join('|') + ';' + Math.round(t.right) + ';' +"
          "window.innerWidth; document.body.appendChild(d);"
          "});</script>")


@pytest.mark.parametrize("width", [1280, 800])
def test_notes_keep_a_readable_width(report, tmp_path, width):
    """Issue 22: at 1280 px the notes column was squeezed to one word a line; it keeps
    18 em of its 12 px text (216 px) at 1280 and 800 px wide windows, and at 1280 px the
    whole table fits the window."""
    probe = tmp_path / "probe.html"
    text = report.read_text(encoding="utf-8")
    long = "a long note: " + "the spall grows faster since its change point " * 3
    probe.write_text(text.replace("<td class='msg'>", f"<td class='msg'>{long}", 1)
                     .replace("</body>", _NOTES + "</body>"), encoding="utf-8")
    r = _chromium(f"--window-size={width},900", "--virtual-time-budget=10000", "--dump-dom",
                  probe.as_uri())
    found = re.search(r'id="notes">([^<]*)<', r.stdout)
    assert found, f"no result in the DOM dump (exit {r.returncode}): {r.stderr[-2000:]}"
    notes, right, inner = found.group(1).split(";")
    widths = [int(w) for w in notes.split("|")]
    assert len(widths) == 5 and min(widths) >= 216, widths
    if width >= 1280:
        assert int(right) <= int(inner), (right, inner)

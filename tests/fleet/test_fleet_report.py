"""report.html in a real browser: headless Chromium renders one row per machine (and race),
most urgent first, each with its trend plot, offline, and sorts the overview by the column
whose header is clicked (the screenshot is kept as test-artifacts/fleet-report.png)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spallkit.fleet.report import write_report
from spallkit.fleet.trend import machine_trends

from ..paper.test_report_browser import CHROMIUM, _chromium, screenshot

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


def _machine(name: str, sizes, detected=True, start="2025-01-06", race=None) -> pd.DataFrame:
    sizes = np.asarray(sizes, float)
    df = pd.DataFrame({
        "machine": name, "time": pd.date_range(start, periods=len(sizes), freq="8D"),
        "status": "ok", "message": "", "fault_detected": detected, "size_class": "sized",
        "extent_mm": sizes, "extent_mm_low": sizes - 0.4, "extent_mm_high": sizes + 0.4,
        "upper_bound_mm": np.nan})
    if race is not None:
        df["race"], df["fault_type"] = race, f"{race} race"
    return df


@pytest.fixture(scope="module")
def fleet() -> tuple[pd.DataFrame, list]:
    """The results of the report's machines, and their trends (limit 12 mm)."""
    days = 8.0 * np.arange(12)
    wiggle = np.tile([0.1, -0.1], 6)
    results = pd.concat([
        _machine("pump <1>", 4.0 + 0.04 * days + wiggle),  # the name is escaped
        _machine("fan-2", 3.0 + 0.05 * days + 0.2 * np.maximum(days - 50, 0) + wiggle),
        _machine("motor-3", [np.nan] * 12, detected=False),
        _machine("press-4", 8.0 + wiggle),
        _machine("mill-5", [np.nan] * 10 + [2.0, 2.2], detected=[False] * 10 + [True] * 2),
        # a spall on each race of one machine: two rows, each race trended on its own
        _machine("drill-6", 4.0 + 0.06 * days + wiggle, race="outer"),
        _machine("drill-6", 2.0 + 0.02 * days + wiggle, start="2025-01-10", race="inner"),
    ], ignore_index=True)
    return results, machine_trends(results, limit_mm=12.0)


@pytest.fixture(scope="module")
def report(fleet, tmp_path_factory) -> Path:
    results, trends = fleet
    path = tmp_path_factory.mktemp("fleet-report") / "report.html"
    write_report(path, trends, results=results, limit_mm=12.0, source=Path("fleet.csv"))
    return path


def test_report_is_self_contained(report):
    text = report.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*['"]?(https?:|//)""", text)
    assert re.findall(r"<script[^>]*>", text) == ["<script>"]  # one, inline
    assert "pump &lt;1&gt;" in text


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
        ("fan-2", "limit reached"), ("drill-6", "growing"), ("pump <1>", "growing"),
        ("drill-6", "growing"), ("mill-5", "watch"), ("press-4", "not growing"),
        ("motor-3", "healthy")]
    assert all(size == "240x72" for _, _, size, _ in rows)
    assert [int(n) for *_, n in rows] == [12, 12, 12, 12, 2, 12, 0]  # a dot per sized record


def test_screenshot_is_not_blank(report):
    rgb = screenshot(report.as_uri(), "fleet-report.png", "1400,900")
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
    assert len(widths) == 7 and min(widths) >= 216, widths
    if width >= 1280:
        assert int(right) <= int(inner), (right, inner)


# Written into a copy of the report: after the load event, clicks each header of CLICKS
# where a user would (its button's centre, scrolled into view: the very element there is
# clicked, so a header covered or squeezed out of reach fails), and records the rows'
# order (machine/race) and the header's aria-sort after each click.
_SORT_PROBE = ("<script>window.addEventListener('load', function () {"
               "var clicks = CLICKS, out = [];"
               "var heads = document.querySelectorAll('#machines thead th');"
               "clicks.forEach(function (i) {"
               "var b = heads[i].querySelector('button'); b.scrollIntoView();"
               "var r = b.getBoundingClientRect();"
               "var at = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);"
               "if (at === b || b.contains(at)) { at.click(); }"
               "var rows = document.querySelectorAll('#machines tbody tr'), order = [];"
               "for (var k = 0; k < rows.length; k++) { order.push(rows[k].dataset.machine"
               " + '/' + rows[k].dataset.race + '/' + rows[k].querySelectorAll('svg').length); }"
               "out.push(heads[i].getAttribute('aria-sort') + '=' + order.join(',')); });"
               "var d = document.createElement('div'); d.id = 'sorted';"
               "d.textContent = out.join('|'); document.body.appendChild(d);"
               "});</script>")


def _expected(trends, key, descending: bool) -> list[str]:
    """The order the page promises: by ``key`` (None: no key), missing keys last either
    way, ties in the order of urgency."""
    rows = [(t.row["urgency"], key(t), f"{t.machine}/{t.race}/1") for t in trends]
    have = sorted((r for r in rows if r[1] is not None),
                  key=lambda r: (r[1], r[0]) if not descending else (r[1], -r[0]),
                  reverse=descending)
    return [r[2] for r in have] + [r[2] for r in sorted(r for r in rows if r[1] is None)]


@pytest.mark.parametrize("width", [1280, 800])
def test_overview_sorts_by_the_clicked_header(fleet, report, tmp_path, width):
    """Issue 22: a sortable overview. Clicking a header sorts the rows by its column
    (again: the other way), with missing values last and ties by urgency; "#" restores
    the order of urgency; each row keeps its plot."""
    from spallkit.fleet.trend import URGENCY

    page = report.read_text(encoding="utf-8")
    heads = re.findall(r"<th(?: [^>]*)?>(?:<button[^>]*>)?([^<]*)", page)
    assert len(heads) == 10, heads
    col = {h: i for i, h in enumerate(heads)}
    clicks = [col["growth, mm/day (90 %)"], col["growth, mm/day (90 %)"], col["machine"],
              col["status, fault"], col["latest size, mm (90 %)"],
              col["days to limit"], col["#"]]
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", _SORT_PROBE.replace("CLICKS", str(clicks))
                                  + "</body>"), encoding="utf-8")
    r = _chromium(f"--window-size={width},900", "--virtual-time-budget=10000", "--dump-dom",
                  probe.as_uri())
    found = re.search(r'id="sorted">([^<]*)<', r.stdout)
    assert found, f"no result in the DOM dump (exit {r.returncode}): {r.stderr[-2000:]}"
    got = [step.split("=", 1) for step in found.group(1).replace("&lt;", "<")
           .replace("&gt;", ">").split("|")]
    trends = fleet[1]

    def num(name):
        return lambda t: t.row[name]

    def latest(t):
        v = t.row["latest_extent_mm"]
        return v if v is not None else t.row["latest_upper_bound_mm"]

    want = [("ascending", _expected(trends, num("growth_mm_per_day"), False)),
            ("descending", _expected(trends, num("growth_mm_per_day"), True)),
            ("ascending", _expected(trends, lambda t: t.machine, False)),
            ("ascending", _expected(trends, lambda t: URGENCY.index(t.row["status"]), False)),
            ("ascending", _expected(trends, latest, False)),
            ("ascending", _expected(trends, num("days_to_limit"), False)),
            ("ascending", _expected(trends, lambda t: t.row["urgency"], False))]
    assert [(a, o.split(",")) for a, o in got] == want
    # the clicks changed the order: the check above is not of an unsorted table
    assert want[0][1] != want[-1][1] and want[0][1] != want[1][1]

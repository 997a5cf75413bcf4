"""``report.html``: the fleet at a glance, one row per machine (and race), most urgent first.

Self-contained and offline: inline CSS, a few lines of inline script that sort the
overview by the column whose header is clicked (:data:`_SORT`; without script the page
reads the same, in order of urgency), and each machine's trend plot an inline SVG. The
plots are written here as a few SVG elements rather than by matplotlib: a matplotlib SVG
is ~30 kB and ~50 ms per machine, which for a plant of a thousand machines makes a
30 MB page that takes a minute to write; these are ~2 kB each. The page depends on
nothing but the machine trends, so the same results give the same page.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..io.outputs import atomic_write
from .trend import (
    GROWING,
    HEALTHY,
    LIMIT_REACHED,
    MIN_HORIZON_DAYS,
    NO_DATA,
    NOT_GROWING,
    URGENCY,
    WATCH,
    MachineTrend,
)

W, H, PAD = 240, 72, 4  # plot size and inner margin, px
AXIS = 12  # px below the data for the scale's labels, so that no label covers a point
DETAIL_W, DETAIL_H = 640, 220  # the larger trend of a machine's detail view, px
_COLOURS = {LIMIT_REACHED: "#b2182b", GROWING: "#e66101", WATCH: "#d8a100",
            NOT_GROWING: "#4d7fa8", NO_DATA: "#777777", HEALTHY: "#1a9641"}

_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 24px; color: #222; }
h1 { font-size: 22px; margin: 0 0 4px; }
p.meta { color: #555; margin: 0 0 12px; }
table { border-collapse: collapse; width: 100%; }
th, td { border-bottom: 1px solid #ddd; padding: 6px 8px; text-align: left;
         vertical-align: middle; }
th { background: #f3f3f3; position: sticky; top: 0; }
td.num { text-align: right; white-space: nowrap; font-variant-numeric: tabular-nums; }
span.status { color: #fff; border-radius: 4px; padding: 2px 6px; white-space: nowrap; }
td.msg { color: #444; font-size: 12px; min-width: 18em; max-width: 32em; }
h2 { font-size: 18px; margin: 24px 0 8px; }
details.machine { border-bottom: 1px solid #ddd; padding: 6px 0; }
details summary { cursor: pointer; color: #235; }
td.machine a { color: inherit; }
details svg { display: block; margin: 6px 0; }
ol.records { margin: 4px 0; padding-left: 20px; }
.legend { font-size: 12px; color: #555; margin: 8px 0 16px; }
.legend span { margin-right: 14px; }
th button { font: inherit; font-weight: bold; color: inherit; background: none; border: 0;
            padding: 0; cursor: pointer; text-align: left; }
th[aria-sort=ascending] button::after { content: " \\25B2"; font-size: 10px; }
th[aria-sort=descending] button::after { content: " \\25BC"; font-size: 10px; }
"""

#: Sorts ``#machines`` by a header's column on a click on it (again: the other way). A
#: cell's key is its ``data-sort`` (numbers for the numeric columns, the urgency rank of
#: its status for the status), else its text; empty keys go last either way, and ties keep
#: the order of urgency. Written here (30 lines) rather than taken from a library: the
#: page must work offline and load nothing.
_SORT = """
(function () {
  var table = document.getElementById('machines'), body = table.tBodies[0];
  var heads = table.tHead.rows[0].cells;
  function key(row, i) {
    var c = row.cells[i];
    return c.hasAttribute('data-sort') ? c.getAttribute('data-sort') : c.textContent.trim();
  }
  function sort(i, num, dir) {
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a, i), y = key(b, i);
      var d = (x === '') - (y === '');
      if (!d && x !== '') { d = dir * (num ? parseFloat(x) - parseFloat(y) : x.localeCompare(y)); }
      return d || a.getAttribute('data-urgency') - b.getAttribute('data-urgency');
    });
    rows.forEach(function (r) { body.appendChild(r); });
    for (var j = 0; j < heads.length; j++) { heads[j].removeAttribute('aria-sort'); }
    heads[i].setAttribute('aria-sort', dir > 0 ? 'ascending' : 'descending');
  }
  Array.prototype.forEach.call(heads, function (th, i) {
    var button = th.querySelector('button');
    if (!button) { return; }
    button.addEventListener('click', function () {
      var dir = th.getAttribute('aria-sort') === 'ascending' ? -1 : 1;
      sort(i, th.getAttribute('data-type') === 'num', dir);
    });
  });
})();
"""
#: the overview's columns: header, and how it sorts ("num", "text", or None: it does not)
_COLUMNS = (("#", "num"), ("machine", "text"), ("status, fault", "num"),
            ("latest size, mm (90 %)", "num"), ("growth, mm/day (90 %)", "num"),
            ("limit date (90 %)", "text"), ("days to limit", "num"), ("records", "num"),
            ("trend", None), ("notes", "text"))


def write_report(path: Path, trends: list[MachineTrend], *, results: pd.DataFrame,
                 limit_mm: float | None, source: Path) -> None:
    """Write ``report.html`` (atomically) for ``trends`` (most urgent first)."""
    with atomic_write(path) as tmp:
        tmp.write_text(render(trends, results=results, limit_mm=limit_mm, source=source),
                       encoding="utf-8")


def render(trends: list[MachineTrend], *, results: pd.DataFrame, limit_mm: float | None,
           source: Path) -> str:
    """The page as a string."""
    from .. import __version__

    counts = {s: sum(t.row["status"] == s for t in trends) for s in URGENCY}
    as_of = pd.to_datetime(results["time"]).max() if len(results) else None
    failed = int((results["status"] != "ok").sum()) if len(results) else 0
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    limit = f"limit {limit_mm:g} mm" if limit_mm is not None else "no limit given (--limit-mm)"
    machines = len({t.machine for t in trends})
    per_race = "" if machines == len(trends) else (
        f" ({len(trends)} rows: a machine with a spall on each race has a row for each)")
    head = (f"<h1>Fleet report: {machines} machines</h1>"
            f"<p class='meta'>{html.escape(summary)}{per_race}. {len(results)} recordings "
            f"({failed} failed) from {html.escape(str(source))}; newest "
            f"{html.escape(str(as_of)[:19]) if as_of is not None else '-'}; "
            f"{html.escape(limit)}; spallkit {html.escape(__version__)}.</p>")
    legend = ("<div class='legend'><span>&#9679; size with its 90 % interval</span>"
              "<span>&#9660; upper bound (below resolution)</span>"
              "<span style='color:#e66101'>&#9472; trend and 90 % band</span>"
              "<span style='color:#b2182b'>- - limit</span>"
              "<span>| change point</span></div>")
    rows = "\n".join(_row(t, limit_mm) for t in trends)
    table = ("<table id='machines'><thead><tr>" + "".join(_head(c, kind)
                                                        for c, kind in _COLUMNS)
             + f"</tr></thead><tbody>\n{rows}\n</tbody></table>")
    details = ("<h2>Machines in detail</h2>"
               + "\n".join(_detail(t, limit_mm) for t in trends))
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            "<title>spallkit fleet report</title>"
            f"<style>{_CSS}</style></head><body>{head}{legend}{table}{details}"
            f"<script>{_SORT}</script></body></html>\n")


def _head(label: str, kind: str | None) -> str:
    """A header of the overview: a button that sorts by its column, where it sorts."""
    text = html.escape(label)
    if kind is None:
        return f"<th>{text}</th>"
    now = " aria-sort='ascending'" if label == "#" else ""  # the rows come by urgency
    return (f"<th data-type='{kind}'{now}><button type='button' title='sort by {text}'>"
            f"{text}</button></th>")


def _key(v) -> str:
    """A numeric sort key (``data-sort``): "" for a missing value."""
    return "" if v is None or pd.isna(v) or not math.isfinite(float(v)) else repr(float(v))


def _text(v) -> str:
    """A table cell as text: "" for a missing value (None, NaN, pandas' NA)."""
    return "" if v is None or (not isinstance(v, str) and pd.isna(v)) else str(v)


def _num(v, fmt: str) -> str:
    return "" if v is None or pd.isna(v) or (
        isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _row(t: MachineTrend, limit_mm: float | None) -> str:
    r = t.row
    colour = _COLOURS[r["status"]]
    size = _num(r["latest_extent_mm"], "{:.2f}")
    if size:  # the interval on a line of its own: the overview fits a 1280 px window
        size += f"<br><small>{_num(r['latest_extent_mm_low'], '{:.2f}')} to " \
                f"{_num(r['latest_extent_mm_high'], '{:.2f}')}</small>"
    elif r["latest_upper_bound_mm"] is not None:
        size = f"&le; {r['latest_upper_bound_mm']:.2f}"
    if r["latest_size_class"] and r["latest_size_class"] != "sized":
        size += f"<br><small>{html.escape(r['latest_size_class'])}</small>"
    growth = _num(r["growth_mm_per_day"], "{:.3f}")
    if growth and r["growth_mm_per_day_low"] is not None:
        growth += (f"<br><small>{r['growth_mm_per_day_low']:.3f} to "
                   f"{_num(r['growth_mm_per_day_high'], '{:.3f}')}</small>")
    date = (r["limit_date"] or "")[:10]
    if r["limit_date"] or r["limit_date_low"]:
        date += (f"<br><small>{(r['limit_date_low'] or '?')[:10]} to "
                 f"{(r['limit_date_high'] or 'later')[:10]}</small>")
    days = _num(r["days_to_limit"], "{:.0f}")
    records = f"{r['n_records']}" + (f" ({r['n_failed']} failed)" if r["n_failed"] else "")
    fault = f"<br><small>{html.escape(_fault(t))}</small>" if _fault(t) else ""
    latest = r["latest_extent_mm"] if r["latest_extent_mm"] is not None else r[
        "latest_upper_bound_mm"]
    cells = [f"<td class='num'>{r['urgency']}</td>",
             f"<td class='machine'><a href='#machine-{r['urgency']}'>"
             f"{html.escape(t.machine)}</a></td>",
             f"<td data-sort='{URGENCY.index(r['status'])}'><span class='status' "
             f"style='background:{colour}'>{html.escape(r['status'])}</span>{fault}</td>",
             f"<td class='num' data-sort='{_key(latest)}'>{size}</td>",
             f"<td class='num' data-sort='{_key(r['growth_mm_per_day'])}'>{growth}</td>",
             f"<td class='num' data-sort='{html.escape(r['limit_date'] or '')}'>{date}</td>",
             f"<td class='num' data-sort='{_key(r['days_to_limit'])}'>{days}</td>",
             f"<td class='num' data-sort='{r['n_records']}'>{records}</td>",
             f"<td>{plot(t, limit_mm)}</td>",
             f"<td class='msg'>{html.escape(r['message'] or '')}</td>"]
    return (f"<tr data-machine='{html.escape(t.machine, quote=True)}' "
            f"data-race='{html.escape(t.race)}' data-urgency='{r['urgency']}' "
            f"data-status='{html.escape(r['status'])}'>" + "".join(cells) + "</tr>")


def _fault(t: MachineTrend) -> str:
    """What the row is about: the race of its spall, else the latest fault named."""
    if t.race:
        return f"{t.race}-race spall"
    kind = t.row.get("latest_fault_type")
    return "" if not kind or kind == "none" else f"{kind} fault"


def _title(t: MachineTrend) -> str:
    """The machine's name, with its spall's race where it has one."""
    return f"{t.machine} ({t.race} race)" if t.race else t.machine


def _detail(t: MachineTrend, limit_mm: float | None) -> str:
    """A machine's detail view, folded, below the overview (its name there links to it):
    its trend drawn large, then each of its records."""
    g = t.records
    rows = []
    for rec in g.itertuples(index=False):
        rec = rec._asdict()
        size = _num(rec.get("extent_mm"), "{:.2f}")
        if size and _num(rec.get("extent_mm_low"), "{:.2f}"):
            size += (f" ({_num(rec['extent_mm_low'], '{:.2f}')} to "
                     f"{_num(rec.get('extent_mm_high'), '{:.2f}')})")
        elif _num(rec.get("upper_bound_mm"), "{:.2f}"):
            size = f"&le; {rec['upper_bound_mm']:.2f}"
        size = f"{size} mm" if size else "no size"
        kind = _text(rec.get("fault_type"))
        words = [f"{pd.Timestamp(rec['time']):%Y-%m-%d %H:%M}", html.escape(_text(rec["status"])),
                 html.escape(f"{kind} fault") if kind and kind != "none" else "",
                 size, html.escape(_text(rec.get("size_class"))),
                 html.escape(_text(rec.get("message")))]
        rows.append("<li>" + " &middot; ".join(w for w in words if w) + "</li>")
    # a list, not a table: the overview's rows stay the only rows of #machines
    r = t.row
    return (f"<details class='machine' id='machine-{r['urgency']}'><summary>"
            f"{r['urgency']}. {html.escape(_title(t))}: {html.escape(r['status'])}, "
            f"{len(g)} records</summary>"
            f"{plot(t, limit_mm, width=DETAIL_W, height=DETAIL_H, css='detail')}"
            f"<ol class='records'>{''.join(rows)}</ol></details>")


def plot(t: MachineTrend, limit_mm: float | None, *, width: int = W, height: int = H,
         css: str = "trend") -> str:
    """An SVG (``width`` x ``height`` px) of one machine's sizes, bounds, trend and limit;
    the scale's labels below the data."""
    g = t.records
    days = t.days(g["time"]) if len(g) else np.zeros(0)
    x_hi = float(days.max()) if days.size else 1.0
    ahead = t.row.get("limit_date") or t.row.get("limit_date_low")
    if ahead is not None and t.row["status"] != LIMIT_REACHED:  # show the way to the limit
        span = float(days[t.used].max() - days[t.used].min()) if t.used.any() else 0.0
        x_hi += max(span, MIN_HORIZON_DAYS) * 0.5
    x_hi = max(x_hi, 1.0)
    used = t.used
    bound = g["upper_bound_mm"].notna().to_numpy() & ~used if "upper_bound_mm" in g else \
        np.zeros(len(g), bool)
    ys = [0.0]
    if used.any():  # the sizes, not their intervals: a branch-uncertain record's interval
        ys += list(g.loc[used, "extent_mm"].astype(float))  # may span the whole bearing
    if bound.any():
        ys += list(g.loc[bound, "upper_bound_mm"].astype(float))
    if limit_mm is not None and t.fit is not None:
        ys.append(limit_mm)
    if t.fit is not None:
        ys.append(float(t.fit.mean(np.array([x_hi]))[0][0]))
    y_hi = max(max(ys) * 1.1, 1.0)

    w, h = width, height
    bottom = h - PAD - AXIS  # the data's lowest pixel row: the labels go below it

    def px(d):
        return PAD + (w - 2 * PAD) * np.asarray(d, float) / x_hi

    def py(v):
        return bottom - (bottom - PAD) * np.asarray(v, float) / y_hi

    parts = [f"<rect x='0' y='0' width='{w}' height='{h}' fill='#fafafa' stroke='#ddd'/>"]
    if t.fit is not None:
        grid = np.linspace(0.0, x_hi, 80)
        mean, se = t.fit.mean(grid)
        q = t.fit.quantile if math.isfinite(t.fit.quantile) else 0.0
        lo, hi = np.clip(mean - q * se, 0, y_hi), np.clip(mean + q * se, 0, y_hi)
        band = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px(grid), py(hi), strict=True))
        band += " " + " ".join(f"{a:.1f},{b:.1f}" for a, b in
                               zip(px(grid[::-1]), py(lo[::-1]), strict=True))
        parts.append(f"<polygon points='{band}' fill='#e66101' fill-opacity='0.18'/>")
        line = " ".join(f"{a:.1f},{b:.1f}" for a, b in
                        zip(px(grid), py(np.clip(mean, 0, y_hi)), strict=True))
        parts.append(f"<polyline points='{line}' fill='none' stroke='#e66101' "
                     "stroke-width='1.5'/>")
        for hinge in t.fit.hinges_days:
            parts.append(f"<line x1='{px(hinge):.1f}' x2='{px(hinge):.1f}' y1='{PAD}' "
                         f"y2='{bottom}' stroke='#555' stroke-dasharray='1,2'/>")
    if limit_mm is not None and t.fit is not None:
        parts.append(f"<line x1='{PAD}' x2='{w - PAD}' y1='{py(limit_mm):.1f}' "
                     f"y2='{py(limit_mm):.1f}' stroke='#b2182b' stroke-dasharray='4,3'/>")
    for d, lo, hi, y in (g.loc[used, ["extent_mm_low", "extent_mm_high", "extent_mm"]]
                         .astype(float).assign(d=days[used])[["d", "extent_mm_low",
                                                              "extent_mm_high", "extent_mm"]]
                         .itertuples(index=False, name=None)):
        lo, hi = min(max(lo, 0.0), y_hi), min(max(hi, 0.0), y_hi)
        parts.append(f"<line x1='{px(d):.1f}' x2='{px(d):.1f}' y1='{py(lo):.1f}' "
                     f"y2='{py(hi):.1f}' stroke='#333'/>"
                     f"<circle cx='{px(d):.1f}' cy='{py(y):.1f}' r='2' fill='#333'/>")
    for d, b in zip(days[bound], g.loc[bound, "upper_bound_mm"].astype(float), strict=True):
        x, y = px(d), py(b)
        parts.append(f"<polygon points='{x - 3:.1f},{y - 3:.1f} {x + 3:.1f},{y - 3:.1f} "
                     f"{x:.1f},{y + 2:.1f}' fill='#555'/>")
    others = ~used & ~bound
    for d in days[others]:  # no size: a tick on the axis (healthy, failed or unsized)
        parts.append(f"<line x1='{px(d):.1f}' x2='{px(d):.1f}' y1='{bottom}' "
                     f"y2='{bottom - 5}' stroke='#1a9641'/>")
    if len(g):  # scale, below the data: the first date, the top of the size axis, the last
        first, end = g["time"].iloc[0], t.date(x_hi)
        y = h - PAD - 1
        parts.append(f"<line x1='{PAD}' x2='{w - PAD}' y1='{bottom}' y2='{bottom}' "
                     "stroke='#ccc'/>"
                     f"<text x='{PAD + 2}' y='{y}' font-size='9' fill='#666'>"
                     f"{first:%Y-%m-%d}</text>"
                     f"<text x='{w / 2:.0f}' y='{y}' font-size='9' fill='#666' "
                     f"text-anchor='middle'>0 to {y_hi:.3g} mm</text>"
                     f"<text x='{w - PAD - 2}' y='{y}' font-size='9' fill='#666' "
                     f"text-anchor='end'>{end:%Y-%m-%d}</text>")
    title = html.escape(f"{_title(t)}: {t.row['status']}")
    return (f"<svg class='{css}' xmlns='http://www.w3.org/2000/svg' width='{w}' "
            f"height='{h}' viewBox='0 0 {w} {h}' role='img'><title>{title}</title>"
            f"{''.join(parts)}</svg>")

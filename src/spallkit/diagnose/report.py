"""``spallkit diagnose --report``: one self-contained HTML page (works offline).

The spectrum, the kurtogram with the chosen band, the squared envelope spectrum with the
fault bands drawn over it, the speed profile (inline SVG, drawn by matplotlib), the verdict
in words, and a table of the evidence.
"""

from __future__ import annotations

import html
import io
from pathlib import Path

from .result import DiagnosisResult, format_p

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1180px;
       color: #222; padding: 0 12px; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 22px 0 6px; }
p.meta { color: #555; margin: 0 0 12px; }
p.verdict { font-size: 16px; padding: 10px 14px; border-radius: 6px; background: #f4f4f4;
            border-left: 6px solid #888; }
p.verdict.fault { border-left-color: #b2182b; } p.verdict.none { border-left-color: #1a9641; }
table { border-collapse: collapse; width: 100%; margin: 6px 0 12px; }
th, td { border-bottom: 1px solid #ddd; padding: 5px 8px; text-align: left; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.sig td { font-weight: 600; }
figure { margin: 8px 0; } figure svg { width: 100%; height: auto; }
figcaption { color: #555; font-size: 13px; }
"""


def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    text = buf.getvalue()
    return text[text.index("<svg"):]


def render(result: DiagnosisResult, *, source: str) -> str:
    """The page as a string."""
    from .. import __version__

    d = result.to_dict()
    sp = d["shaft_speed_hz"]
    fig = result.plot_report()
    rows = []
    for fam, c in d["components"].items():
        sig = " class='sig'" if c["significant"] else ""
        rows.append(
            f"<tr{sig}><td>{fam}</td><td>{html.escape(c['part'])}</td>"
            f"<td class='num'>{c['expected_hz']:.2f}</td>"
            f"<td class='num'>{c['measured_hz']:.2f}</td>"
            f"<td class='num'>{c['lines_counted']}</td>"
            f"<td class='num'>{c['mean_line_level_db']:.1f}</td>"
            f"<td class='num'>{format_p(c['p_value'])}</td>"
            f"<td class='num'>{c['detectable_line_db']:.1f}</td>"
            f"<td>{'yes' if c['significant'] else 'no'}</td></tr>")
    lines = []
    for c in d["components"].values():
        for ln in c["lines"]:
            lines.append(f"<tr><td>{html.escape(ln['label'])}</td>"
                         f"<td class='num'>{ln['frequency_hz']:.2f}</td>"
                         f"<td class='num'>{ln['order']:.4f}</td>"
                         f"<td class='num'>{ln['level_db']:.1f}</td>"
                         f"<td>{'yes' if ln['counted'] else 'no (shaft harmonic)'}</td></tr>")
    cls = "none" if result.fault == "none" else "fault"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>spallkit diagnose: {html.escape(result.fault)}</title><style>{_CSS}</style></head>
<body>
<h1>Bearing diagnosis: {html.escape(result.fault)}</h1>
<p class="meta">{html.escape(source)}: channel {html.escape(result.channel)},
{result.duration_s:.3g} s at {result.sample_rate_hz:.6g} Hz; spallkit
{html.escape(__version__)}.</p>
<p class="verdict {cls}">{html.escape(result.message)}</p>
<h2>Evidence</h2>
<p>Shaft speed {sp['mean']:.3f} Hz (min {sp['min']:.3f}, max {sp['max']:.3f}; source:
{html.escape(sp['source'])}; nominal {sp['nominal']:.3f} Hz). Demodulation band
{d['band_hz']['low']:.0f} to {d['band_hz']['high']:.0f} Hz: {html.escape(d['band_hz']['method'])}.
A family is significant when its p-value is below the false-alarm rate
{result.false_alarm:g}, every one of the {result.tests} tests counted (Bonferroni).</p>
<table><tr><th>family</th><th>part</th><th>expected Hz</th><th>measured Hz</th>
<th>lines</th><th>mean level dB</th><th>p-value</th><th>detectable dB</th>
<th>significant</th></tr>
{''.join(rows)}</table>
<h2>Figures</h2>
<figure>{_svg(fig)}<figcaption>Top left: the spectrum, with the demodulation band in red.
Top right: the fast kurtogram of the pre-whitened signal, the chosen band outlined. Bottom
left: the squared envelope spectrum in orders of the shaft speed, with each family's
harmonics (solid) and sidebands (dotted) drawn over it; significant families are drawn
strong and labelled. Bottom right: the shaft speed over the record.</figcaption></figure>
<h2>Lines</h2>
<table><tr><th>line</th><th>Hz</th><th>order</th><th>level dB</th><th>counted</th></tr>
{''.join(lines)}</table>
</body></html>
"""


def write_report(path: Path, result: DiagnosisResult, *, source: str) -> None:
    """Write the page atomically."""
    from ..io.outputs import atomic_write

    text = render(result, source=source)
    with atomic_write(path) as tmp:
        tmp.write_text(text, encoding="utf-8")

"""Issue 13, items 15, 16 and 20: the README stands alone (no ../shared, every path and
module it names exists, both run times stated) and the estimate figure tells the answer."""

from __future__ import annotations

import importlib
import math
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_points_only_inside_the_repository():
    assert "../shared" not in README and "shared/" not in README
    assert (ROOT / "docs" / "ERRATA.md").is_file() and "docs/ERRATA.md" in README
    for path in set(re.findall(r"`((?:src|examples|benchmarks|docs|tests)/[\w./-]+)`",
                               README)):
        assert (ROOT / path).exists(), path


def test_readme_module_names_exist():
    for name in sorted(set(re.findall(r"`(spallkit(?:\.\w+)+)`", README))):
        importlib.import_module(name)


def test_readme_states_first_run_and_later_run_times():
    assert "very first run" in README and "numba compiles" in README
    assert re.search(r"every later run takes\s+about \d+ s", README)


@pytest.fixture(scope="module")
def estimate():
    from spallkit.casefile import paper_case
    from spallkit.estimator.estimate import estimate_defect
    from spallkit.io import Signal
    from spallkit.model.defect import SquareDefect
    from spallkit.model.dynamics import simulate

    case = paper_case()
    rec = simulate(case.with_defect(SquareDefect(math.radians(30.0), 50e-6,
                                                 math.radians(270.0))), duration_s=0.5)
    a = rec.sensor_acceleration
    a = a + 0.03 * a.std(axis=0) * np.random.default_rng(3).standard_normal(a.shape)
    sig = Signal(32768.0, a[:, 0], a[:, 1])
    return estimate_defect(sig, case.with_defect(None)), sig


def test_estimate_figure_headline_legend_and_intervals(estimate):
    from matplotlib.colors import to_rgba

    from spallkit.estimator.plot import estimate_plot

    result, sig = estimate
    fig = estimate_plot(result, sig)
    head = fig._suptitle.get_text()
    assert result.answer in head and f"confidence {result.confidence:.2f}" in head
    assert "depth about" in head and "weakly determined" in head
    ax_a, _, ax_c = fig.axes[:3]
    labels = [t.get_text() for t in ax_a.get_legend().get_texts()]
    assert any(t.startswith("chosen: ") for t in labels)
    ruled = [p for p in ax_a.patches if "ruled out" in (p.get_label() or "")]
    assert len(ruled) >= 2  # and each in a colour of its own
    colours = {to_rgba(p.get_facecolor())[:3] for p in ruled}
    assert len(colours) == len(ruled)
    texts = " ".join(t.get_text() for t in ax_a.texts)
    assert "band" in texts and "cage angle" in texts  # the bands explained in the figure
    title = ax_c.get_title(loc="left")
    assert f"Delta t = {result.delta_t_s * 1e3:.2f} ms edge to edge" in title
    legend = " ".join(t.get_text() for t in ax_c.get_legend().get_texts())
    assert "entry" in legend and "exit" in legend
    notes = " ".join(t.get_text() for t in ax_c.texts)
    assert f"detected {result.delta_t_events_s * 1e3:.2f} ms" in notes

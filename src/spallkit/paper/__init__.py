"""The paper's case study (Section 4, Figures 2 to 5) as one report.

:func:`run_paper` writes the report into a folder. The parts, each usable alone:
:mod:`~spallkit.paper.compute` (every number behind the figures, one labelled dataset),
:mod:`~spallkit.paper.claims` (the paper's stated results and how the numbers bear them
out), :mod:`~spallkit.paper.figures` (Figs. 2 to 5, drawn from the dataset only),
:mod:`~spallkit.paper.report` (the HTML page) and :mod:`~spallkit.paper.run` (the output
folder and the estimator hook).
"""

from .run import run_paper

__all__ = ["run_paper"]

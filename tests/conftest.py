"""Shared fixtures. The paper case is the one shipped in the package (identical to
``../shared/cases/paper.toml``, checked in test_casefile)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from spallkit.casefile import paper_case, paper_case_text
from spallkit.model.defect import SquareDefect

DEG = math.pi / 180.0


@pytest.fixture(scope="session")
def paper():
    """The paper's case (Section 4.1, Table 1) with its 20 deg defect."""
    return paper_case()


@pytest.fixture(scope="session")
def paper_dict():
    return tomllib.loads(paper_case_text())


@pytest.fixture(scope="session")
def paper_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cases") / "paper.toml"
    path.write_text(paper_case_text(), encoding="utf-8")
    return path


def square(extent_deg: float, depth_um: float = 50.0, center_deg: float = 270.0,
           race: str = "outer") -> SquareDefect:
    return SquareDefect(extent_rad=extent_deg * DEG, depth_m=depth_um * 1e-6,
                        center_rad=center_deg * DEG, race=race)

"""``spallkit case template`` and ``spallkit case check``."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from ..console import emit as _emit
from ..console import print_case as _print_case
from ._app import (
    CaseArg,
    case_app,
)


@case_app.command("template")
def case_template_command() -> None:
    """Print an annotated case file of the paper's case.

    Every key is explained.

    Save it with `spallkit case template > mine.toml`, edit it, then check it with
    `spallkit case check mine.toml`.
    """
    from ..casetools import case_template

    _emit(case_template())


@case_app.command("check")
def case_check(
    case_file: CaseArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Validate a case file and print what it implies.

    f_c, BPFO, BPFI, BSF, the static load distribution, the defect and the rigid-body modes.
    """
    from ..casefile import load_case
    from ..casetools import case_report

    report = case_report(load_case(case_file))
    if as_json:
        _emit(json.dumps(report, indent=2) + "\n")
        return
    _print_case(case_file, report)

"""Running the ``spallkit`` command line inside a test, and the case files tests share."""

from __future__ import annotations

import sys


def run_cli(args, capsys) -> tuple[int, str, str]:
    """``(exit code, stdout, stderr)`` of ``spallkit ARGS`` run in this process."""
    from spallkit import cli

    argv = sys.argv
    sys.argv = ["spallkit", *map(str, args)]
    try:
        cli.main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.argv = argv
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def run_cli_err(args, capsys) -> tuple[int, str]:
    """``(exit code, stderr)`` of ``spallkit ARGS``."""
    code, _, err = run_cli(args, capsys)
    return code, err


def unknown_case(folder):
    """The paper's case file without its ``[defect]``: what ``estimate`` takes."""
    from spallkit.casefile import paper_case_text

    text = paper_case_text()
    text = text[: text.index("\n[defect]\n")] + text[text.index("\n[simulation]\n"):]
    p = folder / "unknown.toml"
    p.write_text(text, encoding="utf-8")
    return p

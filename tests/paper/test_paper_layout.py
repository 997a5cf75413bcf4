"""The paper package keeps its layout: one responsibility per module, terminal output only in
the command, no module reaching into another's private names."""

from __future__ import annotations

import ast
from pathlib import Path

import spallkit.paper

PACKAGE = Path(spallkit.paper.__file__).parent
MODULES = sorted(PACKAGE.glob("*.py"))


def _imports(path: Path) -> list[tuple[str, str]]:
    """``(module, name)`` of every ``from module import name`` in ``path``, and
    ``(module, "")`` of every ``import module``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            module = "." * node.level + (node.module or "")
            out += [(module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names]
    return out


def _is_private(module: str, name: str) -> bool:
    parts = [p for p in module.lstrip(".").split(".") if p] + ([name] if name else [])
    return any(p.startswith("_") and not (p.startswith("__") and p.endswith("__"))
               for p in parts)


def test_private_check():
    assert _is_private("..model._numba", "kernels") and _is_private(".compute", "_modal")
    assert not _is_private("..", "__version__") and not _is_private("__future__", "annotations")


def test_no_private_names_across_modules():
    for path in MODULES:
        private = [f"{m}.{n}" for m, n in _imports(path) if _is_private(m, n)]
        assert private == [], f"{path.name} imports {private}"


def test_no_terminal_output_in_the_paper_package():
    # the command, with its progress bar and table, lives in spallkit.cli
    for path in MODULES:
        ui = [m for m, _ in _imports(path) if m.split(".")[0] in ("rich", "typer")]
        assert ui == [], f"{path.name} imports {ui}"


def test_modules_stay_small():
    for path in MODULES:
        n = len(path.read_text(encoding="utf-8").splitlines())
        assert n <= 500, f"{path.name} has {n} lines"

"""The package's import graph: no import circles, no import from a lower layer to a higher
one, and no module over 500 lines unless it is listed here with the one idea it holds.

Every import counts, at the top of a module or inside a function (a lazy import is still a
dependency). The layers, from the bottom up: the ground (errors, messages), then
the model, the signal layer and the files in and out (io), then the diagnosis, then
the estimator and the calibration, then case files, then the applications and the CLI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "spallkit"

#: layer of each top-level module or package (a higher number may import a lower one)
LAYERS = {
    "errors": 0, "validation": 0, "figure_grid": 0, "sampling": 0, "__init__": 0, "data": 0,
    "model": 1, "signal": 1, "io": 1,
    "diagnose": 2,
    "estimator": 3, "calibration": 3,
    "casefile": 4, "casetools": 4, "calibrated_case": 4, "parallel": 4,
    # test data: its fleets are written as case files; nothing in the library imports it
    "testing": 5,
    "paper": 5, "sweep": 5, "fleet": 5, "console": 5, "cli": 6, "__main__": 7,
}

#: modules allowed past 500 lines, each with the one idea it holds
LONG = {
    "model/dynamics/simulate.py": "the time integration's driver: chunks, restarts, output",
    "testing/bearing_signals.py": "one generator of textbook records and its streams",
    "casefile.py": "the case-file schema, one pydantic table per TOML table",
    "fleet/manifest.py": "the fleet manifest: its formats, globs and checks",
    "estimator/forward.py": "the estimator's one door to the physics, its synthesizers too",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(["spallkit", *parts])] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # a name that is a submodule is a dependency on it, any other on the module
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t.startswith("spallkit") and t != name:
                found.add(t)
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: _imports(name, path, known) for name, path in mods.items()}


def _layer(name: str) -> int:
    top = name.split(".")[1] if "." in name else "__init__"
    return LAYERS[top]


def test_every_module_has_a_layer(graph):
    missing = {n.split(".")[1] for n in graph if "." in n} - set(LAYERS)
    assert not missing, f"give these a layer in LAYERS: {sorted(missing)}"


def test_imports_point_down(graph):
    up = [(a, b) for a, deps in graph.items() for b in deps
          if b != "spallkit" and _layer(b) > _layer(a)]
    assert not up, "imports from a lower layer to a higher one: " + ", ".join(
        f"{a} -> {b}" for a, b in sorted(up))


def test_no_import_circles(graph):
    # Tarjan's strongly connected components over modules (a package's __init__ is its
    # face: an import of the package is not counted as a dependency on all it holds)
    edges = {a: {b for b in deps if b != "spallkit"} for a, deps in graph.items()}
    index, low, stack, on, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_modules_stay_small():
    long = {str(p.relative_to(SRC)): n for p in SRC.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 500}
    unlisted = {p: n for p, n in long.items() if p not in LONG}
    assert not unlisted, f"modules over 500 lines without one idea listed: {unlisted}"
    stale = set(LONG) - set(long)
    assert not stale, f"LONG lists modules that are now short: {sorted(stale)}"

"""TOML out: case files written back, calibrated case files, templates.

The standard library reads TOML (``tomllib``) but does not write it; case files need only
tables of scalars and lists with one level of sub-tables, which this writes (no
dependency for a dozen lines).
"""

from __future__ import annotations

from typing import Any


def toml_text(data: dict[str, Any], *, header: str = "") -> str:
    """TOML for a dictionary of tables of scalars, lists and one level of sub-tables;
    ``header`` becomes leading ``#`` comment lines.

    Examples
    --------
    >>> print(toml_text({"calibration": {"fixed": ["inner_mass_kg"],
    ...                                  "priors": {"load_N": [300.0, 500.0]}}}))
    [calibration]
    fixed = ["inner_mass_kg"]
    <BLANKLINE>
    [calibration.priors]
    load_N = [300.0, 500.0]
    <BLANKLINE>
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    for table, value in data.items():
        lines.append(f"[{table}]")
        subs = {k: v for k, v in value.items() if isinstance(v, dict)}
        for key, item in value.items():
            if key not in subs:
                lines.append(f"{key} = {toml_value(item)}")
        lines.append("")
        for key, sub in subs.items():
            if sub:
                lines.append(f"[{table}.{key}]")
                lines.extend(f"{k} = {toml_value(v)}" for k, v in sub.items())
                lines.append("")
    return "\n".join(lines)


def toml_value(item: Any) -> str:
    if isinstance(item, bool):
        return "true" if item else "false"
    if isinstance(item, str):
        return '"' + item.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(item, float):
        return repr(item)
    if isinstance(item, list):
        return "[" + ", ".join(toml_value(v) for v in item) + "]"
    return str(item)

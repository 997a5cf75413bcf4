"""One-line messages for the pydantic validation errors of spallkit's input files.

Case files and sweep files are checked by pydantic models. :func:`describe_error` turns the
most telling item of a :class:`pydantic.ValidationError` into one line that names the place,
the value and what is allowed, in the terms of the file rather than of pydantic:

- an unknown key or table, with the closest known name ("did you mean") and the allowed ones;
- a missing key or table;
- a bad value, with the allowed range read from the field's ``annotated_types`` bounds
  (``Gt``, ``Ge``, ``Lt``, ``Le``);
- a failed check of a whole table (a model validator), as its own message.

The place is found by walking the error's location through the schema (nested models,
dictionaries, lists, tagged unions), so one walker serves every file format; a
:class:`Wording` says how a format names its places. Every message is one line: line breaks
in user input (a key name, a value) are escaped.

Examples
--------
>>> from typing import Annotated
>>> from annotated_types import Gt, Lt
>>> from pydantic import BaseModel, ConfigDict, ValidationError
>>> class Motor(BaseModel):
...     model_config = ConfigDict(extra="forbid")
...     speed_hz: Annotated[float, Gt(0), Lt(500)]
>>> class Rig(BaseModel):
...     model_config = ConfigDict(extra="forbid")
...     motor: Motor
>>> def check(data):
...     try:
...         Rig.model_validate(data)
...     except ValidationError as exc:
...         print(describe_error(exc, model=Rig, source="rig.toml"))
>>> check({"motor": {"speed_hz": 900.0}})
rig.toml: [motor] speed_hz = 900.0: input should be less than 500; allowed range (0, 500)
>>> check({"motor": {"speed_Hz": 50.0}})
rig.toml: [motor] unknown key 'speed_Hz'; did you mean 'speed_hz'?; allowed keys: speed_hz
>>> check({"motr": {}})
rig.toml: unknown table [motr]; did you mean [motor]?; allowed tables: [motor]
"""

import collections.abc
import difflib
import json
import re
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Union

from annotated_types import Ge, GroupedMetadata, Gt, Le, Lt
from pydantic import BaseModel, Tag, ValidationError
from pydantic.fields import FieldInfo

__all__ = ["Wording", "describe_error", "one_line", "toml_place"]

# Everything str.splitlines() breaks at; escaped, a message stays one line.
_LINE_BREAKS = str.maketrans({c: repr(c)[1:-1] for c in
                              "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"})
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def one_line(text: str) -> str:
    r"""``text`` with its line breaks escaped, e.g. ``"a\nb"`` -> ``"a\\nb"``.

    >>> print(one_line("unknown key 'a\nb'"))
    unknown key 'a\nb'
    """
    return text.translate(_LINE_BREAKS)


def toml_place(tables: tuple[str, ...], key: str | None) -> str:
    """Name a place the TOML way: ``[bearing] n_balls``, ``[bearing]``, or ``n_balls`` at the top.

    >>> toml_place(("defect",), "extent_deg"), toml_place(("a", "b c"), None)
    ('[defect] extent_deg', '[a."b c"]')
    """
    head = f"[{_dotted(tables)}]" if tables else ""
    return " ".join(p for p in (head, key) if p)


def _nothing(model: type[BaseModel]) -> str:
    return ""


@dataclass(frozen=True)
class Wording:
    """How one file format words the places in its messages; the defaults are TOML's.

    Attributes
    ----------
    place : callable
        ``place(tables, key)`` names a place: ``tables`` are the keys from the top of the file
        down to the table holding ``key`` (``key`` is None when the place is that table).
        Returns ``""`` for the top of the file.
    separator : str
        Between a table's place and a statement about it: ``"[bearing] missing key 'n_balls'"``
        with ``" "``, ``"axis 'x': missing key 'stop'"`` with ``": "``.
    suggest : str
        Format of the "did you mean" hint after an unknown name (``{}``: the known name).
    note : callable
        ``note(model)``: words added after the allowed names when a table of type ``model``
        has an unknown key (e.g. a reminder that units are part of the key names).
    """

    place: Callable[[tuple[str, ...], str | None], str] = toml_place
    separator: str = " "
    suggest: str = "; did you mean {}?"
    note: Callable[[type[BaseModel]], str] = _nothing


def describe_error(error: ValidationError, *, model: type[BaseModel], source: str,
                   wording: Wording = Wording()) -> str:
    """One line ``"<source>: <what is wrong>"`` for the most telling item of ``error``.

    Parameters
    ----------
    error : pydantic.ValidationError
        Raised by ``model.model_validate``.
    model : type of pydantic.BaseModel
        The model that was validated; its fields give names, constraints and suggestions.
    source : str
        What was validated, for the start of the line (usually the file's path).
    wording : Wording, optional
        How the file format names its places (default: TOML tables and keys).

    Returns
    -------
    str
        One line (no line breaks), e.g. ``"case.toml: [defect] extent_deg = 400.0: input
        should be less than 360; allowed range (0, 360)"``.
    """
    items = error.errors()
    # A misspelt key shows up as unknown *and* as missing: the unknown one explains both.
    item = next((e for e in items if e["type"] == "extra_forbidden"), items[0])
    return one_line(f"{source}: {_describe(item, model, wording)}")


# --- where in the schema an error is -----------------------------------------------------

@dataclass(frozen=True)
class _Spot:
    path: tuple[str, ...]  # keys from the top (list indices and union tags left out)
    annotation: Any  # what is expected there, Annotated and Optional removed
    metadata: tuple[Any, ...]  # its constraints
    table: type[BaseModel] | None  # the model the last key was looked up in
    unknown: str | None = None  # a key that ``table`` does not have


def _locate(model: type[BaseModel], loc: Sequence[int | str]) -> _Spot:
    annotation: Any = model
    metadata: list[Any] = []
    table: type[BaseModel] | None = None
    path: list[str] = []
    for step in loc:
        core, _ = _strip(annotation)
        if _is_union(core):
            # pydantic names the member of a union it tried: a tag or a model's name picks
            # that model; a plain member (e.g. "int") keeps the place
            member = _branches(core).get(str(step))
            if member is not None:
                annotation, metadata = member, []
            continue
        if _is_model(core):
            table = core
            info = _field(table, str(step))
            if info is None:
                return _Spot(tuple(path), table, (), table, unknown=str(step))
            path.append(str(step))
            annotation, metadata = info.annotation, list(info.metadata)
            continue
        origin, args = typing.get_origin(core), typing.get_args(core)
        if origin in (dict, collections.abc.Mapping):
            path.append(str(step))
            annotation, metadata, table = (args[1] if args else Any), [], None
        elif isinstance(step, int) and origin in (list, tuple, set, frozenset,
                                                  collections.abc.Sequence):
            fixed = origin is tuple and Ellipsis not in args and step < len(args)
            annotation, metadata = (args[step] if fixed else args[0] if args else Any), []
        # any other step is pydantic's own, inside a value (e.g. "function-after[...]")
    core, more = _strip(annotation)
    return _Spot(tuple(path), core, tuple(metadata + more), table)


def _strip(annotation: Any) -> tuple[Any, list[Any]]:
    """Remove ``Annotated`` and ``Optional`` layers; return the type and their metadata."""
    metadata: list[Any] = []
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation, *more = typing.get_args(annotation)
            metadata += more
            continue
        if origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(args) == 1:
                annotation = args[0]
                continue
        return annotation, metadata


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (Union, types.UnionType)


def _branches(core: Any) -> dict[str, type[BaseModel]]:
    """The models a place may hold, by name and by tag; empty for a plain value."""
    if _is_model(core):
        return {core.__name__: core}
    found: dict[str, type[BaseModel]] = {}
    if _is_union(core):
        for arg in typing.get_args(core):
            member, metadata = _strip(arg)
            if _is_model(member):
                found[member.__name__] = member
                found.update({m.tag: member for m in metadata if isinstance(m, Tag)})
    return found


def _is_table(annotation: Any) -> bool:
    core, _ = _strip(annotation)
    return bool(_branches(core)) or typing.get_origin(core) in (dict, collections.abc.Mapping)


def _field(model: type[BaseModel], key: str) -> FieldInfo | None:
    for name, info in model.model_fields.items():
        if key == (info.alias or name):
            return info
    return None


def _dotted(keys: tuple[str, ...]) -> str:
    return ".".join(k if _BARE_KEY.fullmatch(k) else json.dumps(k) for k in keys)


# --- the message -------------------------------------------------------------------------

def _describe(item: Any, model: type[BaseModel], wording: Wording) -> str:
    spot = _locate(model, item["loc"])
    kind = item["type"]
    msg = item["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if spot.unknown is not None and spot.table is not None:
        text = _unknown(spot.table, spot.path, spot.unknown, item.get("input"), wording)
        return _statement(wording, spot.path, text)
    if kind == "missing" and spot.path:
        tables, name = spot.path[:-1], spot.path[-1]
        what = f"table [{_dotted(spot.path)}]" if _is_table(spot.annotation) else f"key '{name}'"
        return _statement(wording, tables, f"missing {what}")
    is_table = _is_table(spot.annotation)
    if kind in ("value_error", "assertion_error") and is_table:
        return _statement(wording, spot.path, msg)  # a check of the whole table
    if kind in ("model_type", "model_attributes_type", "dict_type") and is_table:
        msg = "Input should be a table"
    text = msg[:1].lower() + msg[1:] + _allowed_range(spot.metadata)
    place = wording.place(spot.path[:-1], spot.path[-1]) if spot.path else ""
    return f"{place} = {item.get('input')!r}: {text}" if place else text


def _statement(wording: Wording, tables: tuple[str, ...], text: str) -> str:
    where = wording.place(tables, None)
    return f"{where}{wording.separator}{text}" if where else text


def _unknown(model: type[BaseModel], path: tuple[str, ...], unknown: str, value: Any,
             wording: Wording) -> str:
    """``unknown key 'x'; did you mean 'y'?; allowed keys: ...`` for a key of ``model``."""
    known = {info.alias or name: _is_table(info.annotation)
             for name, info in model.model_fields.items()}

    def quoted(name: str, table: bool) -> str:
        return f"[{_dotted((*path, name))}]" if table else f"'{name}'"

    table = isinstance(value, dict)
    close = difflib.get_close_matches(unknown, list(known), n=1, cutoff=0.6)
    hint = wording.suggest.format(quoted(close[0], known[close[0]])) if close else ""
    noun = "tables" if known and all(known.values()) else "keys"
    names = ", ".join(quoted(n, t) if t else n for n, t in known.items())
    return (f"unknown {'table' if table else 'key'} {quoted(unknown, table)}{hint}; "
            f"allowed {noun}: {names}{wording.note(model)}")


def _allowed_range(metadata: Sequence[Any]) -> str:
    """``"; allowed range (0, 360)"`` from Gt/Ge/Lt/Le bounds; ``""`` if there are none."""
    text = range_text(metadata)
    return f"; allowed range {text}" if text else ""


def range_text(metadata: Sequence[Any], fmt=str) -> str:
    """``"(0, 360]"`` from a field's ``annotated_types`` Gt/Ge/Lt/Le bounds (nested
    metadata included), each bound written by ``fmt``; ``""`` if there are none.

    Examples
    --------
    >>> from annotated_types import Ge, Lt
    >>> range_text([Ge(0), Lt(360)])
    '[0, 360)'
    """
    lo = hi = None
    lo_open = hi_open = True
    for m in _flat(metadata):
        if isinstance(m, Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, Ge):
            lo, lo_open = m.ge, False
        elif isinstance(m, Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, Le):
            hi, hi_open = m.le, False
    if lo is None and hi is None:
        return ""
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return f"{left}{'-inf' if lo is None else fmt(lo)}, {'inf' if hi is None else fmt(hi)}{right}"


def _flat(metadata: Sequence[Any]) -> list[Any]:
    out: list[Any] = []
    for m in metadata:
        if isinstance(m, FieldInfo):
            out += _flat(m.metadata)
        elif isinstance(m, GroupedMetadata):  # e.g. annotated_types.Interval
            out += _flat(list(m))
        else:
            out.append(m)
    return out

"""Sweep files: TOML in, a validated :class:`SweepSpec` and its expanded point list out.

A sweep file names a base case file, what to compute per point and the axes::

    base = "paper.toml"            # relative to the sweep file
    compute = "modes"              # or "simulate"
    [axes]
    "defect.extent_deg" = { start = 10.0, stop = 100.0, num = 10 }
    "operating.load_y_N" = [-300.0, -600.0]

Everything is checked before any work starts: the sweep keys, the axes, and every point,
by building its case with :func:`spallkit.casefile.parse_case` so that the case file's own
range checks apply. Each mistake is one :class:`SweepError` line naming the key.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import tomllib
import types
import typing
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from annotated_types import Ge, Gt, Le
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from ..casefile import CaseFile, case_hash, parse_case
from ..errors import CaseFileError, SpallkitError

#: Bump when the chunk layout or the variables change, so old outputs are not resumed.
FORMAT_VERSION = 1
#: Default points per Dask task: large enough that scheduling overhead (~1 ms per task) and
#: the chunk's netCDF write stay small next to the work (modes ~5 ms, simulate ~25+ ms).
CHUNK_CAP = {"modes": 100, "simulate": 8}
#: Points per sweep: the point table and the combined dataset are held in memory.
MAX_POINTS = 10_000_000
#: Aim for at least this many chunks, so small sweeps still spread over the workers.
MIN_CHUNKS = 32


class SweepError(SpallkitError, ValueError):
    """A sweep file or sweep output folder is invalid."""


Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GridAxis(_Model):
    """``num`` evenly spaced values from ``start`` to ``stop`` inclusive."""

    start: Finite
    stop: Finite
    num: int

    @field_validator("num")
    @classmethod
    def _num(cls, v: int) -> int:
        if v < 1:
            raise ValueError(f"num = {v} makes an empty axis; give num >= 1")
        if v > 10_000_000:
            raise ValueError(f"num = {v} is too many points; allowed up to 10000000")
        return v

    def values(self, key: str) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.num)


class ListAxis(_Model):
    """Explicit values, written as a TOML array."""

    values_: list[Finite] = Field(alias="values")

    @model_validator(mode="before")
    @classmethod
    def _from_list(cls, data: Any) -> Any:
        if isinstance(data, list):
            return {"values": data}
        if isinstance(data, dict):
            return data
        raise ValueError(
            f"an axis is a list of values, a table {{ start, stop, num }} or a random draw "
            f"{{ random = \"uniform\", low, high, num, seed }}, not {data!r}")

    @field_validator("values_")
    @classmethod
    def _nonempty(cls, v: list[float]) -> list[float]:
        if not v:
            raise ValueError("the list is empty; give at least one value")
        return v

    def values(self, key: str) -> np.ndarray:
        return np.asarray(self.values_, dtype=float)


class RandomAxis(_Model):
    """``num`` seeded random draws: ``uniform`` or ``loguniform`` on ``[low, high)``, or
    ``normal`` with ``mean`` and ``std``."""

    random: Literal["uniform", "loguniform", "normal"]
    num: int
    seed: Annotated[int, Ge(0)] = 0
    low: Finite | None = None
    high: Finite | None = None
    mean: Finite | None = None
    std: Finite | None = None

    @field_validator("num")
    @classmethod
    def _num(cls, v: int) -> int:
        return GridAxis._num(v)

    @model_validator(mode="after")
    def _params(self) -> RandomAxis:
        if self.random == "normal":
            if self.mean is None or self.std is None:
                raise ValueError('random = "normal" needs mean and std')
            if self.low is not None or self.high is not None:
                raise ValueError('random = "normal" takes mean and std, not low and high')
            if self.std <= 0:
                raise ValueError(f"std = {self.std} must be > 0")
            return self
        if self.low is None or self.high is None:
            raise ValueError(f'random = "{self.random}" needs low and high')
        if self.mean is not None or self.std is not None:
            raise ValueError(f'random = "{self.random}" takes low and high, not mean and std')
        if not self.low < self.high:
            raise ValueError(f"low = {self.low} must be smaller than high = {self.high}")
        if self.random == "loguniform" and self.low <= 0:
            raise ValueError(f'low = {self.low} must be > 0 for random = "loguniform"')
        return self

    def values(self, key: str) -> np.ndarray:
        # One stream per (seed, axis key): two axes with the same seed are still independent.
        rng = np.random.default_rng(
            np.random.SeedSequence(self.seed, spawn_key=(zlib.crc32(key.encode()),)))
        if self.random == "uniform":
            return rng.uniform(self.low, self.high, self.num)
        if self.random == "loguniform":
            return np.exp(rng.uniform(math.log(self.low), math.log(self.high), self.num))
        return rng.normal(self.mean, self.std, self.num)


def _axis_kind(value: Any) -> str:
    if isinstance(value, BaseModel):  # serialising
        return {GridAxis: "grid", ListAxis: "list", RandomAxis: "random"}[type(value)]
    if isinstance(value, dict):
        return "random" if "random" in value else "list" if "values" in value else "grid"
    return "list"


Axis = Annotated[
    Union[Annotated[GridAxis, Tag("grid")], Annotated[ListAxis, Tag("list")],  # noqa: UP007
          Annotated[RandomAxis, Tag("random")]],
    Discriminator(_axis_kind),
]


def _numeric_type(annotation: Any) -> type | None:
    """``float`` or ``int`` for a (possibly optional, annotated) numeric field, else None."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _numeric_type(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        found = {_numeric_type(a) for a in typing.get_args(annotation) if a is not type(None)}
        return found.pop() if len(found) == 1 else None
    return annotation if annotation in (float, int) else None


def _table_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg
    return None


def numeric_case_keys() -> dict[str, type]:
    """Every case key that can be an axis, ``"table.key"`` -> ``float`` or ``int``."""
    keys: dict[str, type] = {}
    for table, info in CaseFile.model_fields.items():
        model = _table_model(info.annotation)
        if model is None:
            continue
        for name, field in model.model_fields.items():
            kind = _numeric_type(field.annotation)
            if kind is not None:
                keys[f"{table}.{name}"] = kind
    return keys


class SweepSpec(_Model):
    """A validated sweep file. Build it with :func:`load_sweep` (resolves ``base`` relative
    to the sweep file) or directly, with ``base`` relative to the working directory."""

    base: Path
    compute: Literal["modes", "simulate"] = "modes"
    axes: dict[str, Axis]
    cage_steps: Annotated[int, Ge(8), Le(100_000)] | None = None
    duration_s: Annotated[float, Gt(0), Le(3600), Field(allow_inf_nan=False)] | None = None
    sample_rate_hz: Annotated[float, Gt(0), Le(10e6), Field(allow_inf_nan=False)] | None = None
    chunk_size: Annotated[int, Ge(1), Le(1_000_000)] | None = None
    store_signals: bool = False

    _source: str = PrivateAttr(default="sweep")
    _text: str | None = PrivateAttr(default=None)
    _plan: SweepPlan | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self) -> SweepSpec:
        if not self.axes:
            raise ValueError('[axes] is empty; give at least one axis, e.g. '
                             '"defect.extent_deg" = { start = 10.0, stop = 100.0, num = 10 }')
        known = numeric_case_keys()
        for key in self.axes:
            if key not in known:
                close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.6)
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise ValueError(f"axis '{key}' is not a numeric case key; {hint}allowed: "
                                 + ", ".join(known))
        randoms = {k: a.num for k, a in self.axes.items() if isinstance(a, RandomAxis)}
        if len(set(randoms.values())) > 1:
            raise ValueError("random axes are drawn together and need the same num; got "
                             + ", ".join(f"{k}: {n}" for k, n in randoms.items()))
        if self.compute == "modes":
            for key in ("duration_s", "sample_rate_hz"):
                if getattr(self, key) is not None:
                    raise ValueError(f'{key} applies to compute = "simulate", not "modes"')
            if self.store_signals:
                raise ValueError('store_signals applies to compute = "simulate", not "modes"')
        else:
            if self.cage_steps is not None:
                raise ValueError('cage_steps applies to compute = "modes", not "simulate"')
            for key in ("duration_s", "sample_rate_hz"):
                axis = f"simulation.{key}"
                if axis in self.axes and getattr(self, key) is not None:
                    raise ValueError(f"{key} is set and '{axis}' is an axis; keep one")
                if axis in self.axes and self.store_signals:
                    raise ValueError(f"store_signals needs one time grid for all points; "
                                     f"'{axis}' cannot be an axis with it")
        return self

    @property
    def source(self) -> str:
        return self._source

    def canonical(self) -> dict[str, Any]:
        """What determines the results (everything but where the base file lives)."""
        data = self.model_dump(mode="json", exclude={"base"}, by_alias=True)
        data["axis_order"] = list(self.axes)
        if self.compute == "modes" and self.cage_steps is None:
            data["cage_steps"] = 360  # the default, spelled out or not, is one sweep
        return data


@dataclass(frozen=True)
class SweepPlan:
    """A sweep expanded into points, validated, with its chunk layout and hashes."""

    spec: SweepSpec
    base_data: dict[str, Any]
    base_text: str
    keys: tuple[str, ...]
    kinds: tuple[type, ...]
    axis_values: dict[str, np.ndarray]
    random: bool  # True: dims ("point",); False: dims are the axis keys
    points: np.ndarray  # (n_points, n_axes) float64
    chunk_size: int
    spec_sha256: str
    case_sha256: str
    n_samples: int  # samples per signal when store_signals, else 0

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_chunks(self) -> int:
        return -(-self.n_points // self.chunk_size)

    @property
    def shape(self) -> tuple[int, ...]:
        if self.random:
            return (self.n_points,)
        return tuple(v.size for v in self.axis_values.values())

    @property
    def dims(self) -> tuple[str, ...]:
        return ("point",) if self.random else self.keys

    def chunk_bounds(self, index: int) -> tuple[int, int]:
        start = index * self.chunk_size
        return start, min(self.n_points, start + self.chunk_size)

    def point_dict(self, values: np.ndarray) -> dict[str, Any]:
        return point_dict(self.base_data, self.keys, self.kinds, values)


def point_dict(base: dict[str, Any], keys: tuple[str, ...], kinds: tuple[type, ...],
               values: np.ndarray) -> dict[str, Any]:
    """The base case-file dictionary with the axis keys set (copies only what changes)."""
    data = dict(base)
    for key, kind, value in zip(keys, kinds, values, strict=True):
        table, name = key.split(".", 1)
        section = dict(data.get(table) or {})
        section[name] = int(value) if kind is int else float(value)
        data[table] = section
    return data


def _describe(error: dict[str, Any], source: str) -> str:
    loc = [str(p) for p in error["loc"]]
    if loc[:1] == ["axes"] and len(loc) >= 3 and loc[2] in ("grid", "list", "random"):
        del loc[2]  # the union tag of the axis kind
    kind = error["type"]
    msg = error["msg"].removeprefix("Value error, ")
    if loc[:1] == ["axes"] and len(loc) >= 2:
        where = f"axis '{loc[1]}'"
        rest = loc[2:]
    else:
        where, rest = "", loc
    field = rest[0] if rest else ""
    if kind == "extra_forbidden":
        if where:
            allowed = "start, stop, num; or a list; or random, low, high, mean, std, num, seed"
            return f"{source}: {where}: unknown key '{rest[-1]}'; an axis takes {allowed}"
        names = [f.alias or n for n, f in SweepSpec.model_fields.items()]
        close = difflib.get_close_matches(field, names, n=1, cutoff=0.6)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return (f"{source}: unknown key '{field}'{hint}; allowed keys: {', '.join(names)} "
                "(axes go in the [axes] table)")
    if kind == "missing":
        return f"{source}: {where + ': ' if where else ''}missing key '{field}'"
    if kind == "value_error" and not field:
        return f"{source}: {where + ': ' if where else ''}{msg}"
    label = " ".join(p for p in (where, field) if p)
    value = error.get("input")
    text = msg[0].lower() + msg[1:]
    return f"{source}: {label} = {value!r}: {text}"


def _one_line(text: str) -> str:
    return " ".join(text.split())


def parse_sweep(data: dict[str, Any], *, source: str = "sweep",
                base_dir: Path | None = None) -> SweepSpec:
    """Validate a sweep dictionary (as read from TOML); ``base`` is taken relative to
    ``base_dir`` when given."""
    data = dict(data)
    if base_dir is not None and isinstance(data.get("base"), str):
        data["base"] = str(base_dir / data["base"])
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(_one_line(_describe(exc.errors()[0], source))) from None
    spec._source = source
    plan_sweep(spec)  # every point, before any work starts
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and fully validate a sweep file (every point's case is built once)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: cannot read it as a text file ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(_one_line(f"{path}: not valid TOML ({exc})")) from None
    spec = parse_sweep(data, source=str(path), base_dir=path.parent)
    spec._text = text
    return spec


def _default_chunk_size(compute: str, n_points: int) -> int:
    return max(1, min(CHUNK_CAP[compute], -(-n_points // MIN_CHUNKS)))


def _check_point(base: dict[str, Any], keys: tuple[str, ...], kinds: tuple[type, ...],
                 row: np.ndarray, index: int, src: str) -> None:
    """Build one point's case; on failure name the axis the case file complains about."""
    try:
        parse_case(point_dict(base, keys, kinds, row), source="\0")
    except CaseFileError as exc:
        reason = _one_line(str(exc).removeprefix("\0: "))
        for key, kind, value in zip(keys, kinds, row, strict=True):
            table, name = key.split(".", 1)
            if f"[{table}] {name} " in reason + " ":
                raise SweepError(f"{src}: axis '{key}' = {_fmt(kind, value)}: {reason}"
                                 ) from None
        label = ", ".join(f"{k} = {_fmt(t, v)}" for k, t, v in zip(keys, kinds, row,
                                                                      strict=True))
        raise SweepError(f"{src}: point {index} ({label}): {reason}") from None


def plan_sweep(spec: SweepSpec) -> SweepPlan:
    """Expand the axes into points and validate each point's case (cached on ``spec``)."""
    if spec._plan is not None:
        return spec._plan
    src = spec.source
    try:
        raw = Path(spec.base).read_bytes()
        base_text = raw.decode("utf-8")
        base_data = tomllib.loads(base_text)
    except FileNotFoundError:
        raise SweepError(f"{src}: base = '{spec.base}': no such case file (the path is "
                         "relative to the sweep file)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"{src}: base = '{spec.base}': cannot read it ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(_one_line(f"{src}: base = '{spec.base}': not valid TOML ({exc})")
                         ) from None
    known = numeric_case_keys()
    keys = tuple(spec.axes)
    kinds = tuple(known[k] for k in keys)
    axis_values: dict[str, np.ndarray] = {}
    for key, kind in zip(keys, kinds, strict=True):
        axis = spec.axes[key]
        values = axis.values(key)
        if kind is int:
            if isinstance(axis, RandomAxis):
                raise SweepError(f"{src}: axis '{key}' takes whole numbers; give a list or "
                                 "start, stop, num instead of a random draw")
            bad = values[values != np.round(values)]
            if bad.size:
                raise SweepError(f"{src}: axis '{key}' = {float(bad[0])!r}: '{key}' takes "
                                 "whole numbers")
        if not isinstance(axis, RandomAxis) and np.unique(values).size != values.size:
            raise SweepError(f"{src}: axis '{key}' repeats a value; grid values must differ")
        axis_values[key] = values
    is_random = any(isinstance(a, RandomAxis) for a in spec.axes.values())
    grid_keys = [k for k in keys if not isinstance(spec.axes[k], RandomAxis)]
    rand_keys = [k for k in keys if isinstance(spec.axes[k], RandomAxis)]
    total = math.prod(axis_values[k].size for k in grid_keys)
    total *= axis_values[rand_keys[0]].size if rand_keys else 1
    if total > MAX_POINTS:
        raise SweepError(f"{src}: the axes make {total} points; allowed up to {MAX_POINTS} "
                         "per sweep (split it into several sweeps)")
    # Grid axes crossed (first axis slowest), random axes drawn together and varying fastest.
    mesh = np.meshgrid(*(axis_values[k] for k in grid_keys), indexing="ij")
    n_grid = mesh[0].size if mesh else 1
    n_rand = axis_values[rand_keys[0]].size if rand_keys else 1
    columns = {k: np.repeat(m.ravel(), n_rand) for k, m in zip(grid_keys, mesh, strict=True)}
    columns.update({k: np.tile(axis_values[k], n_grid) for k in rand_keys})
    points = np.column_stack([columns[k] for k in keys]).astype(float)
    for i, row in enumerate(points):
        _check_point(base_data, keys, kinds, row, i, src)
    chunk = spec.chunk_size or _default_chunk_size(spec.compute, points.shape[0])
    n_samples = 0
    if spec.store_signals:
        case = parse_case(point_dict(base_data, keys, kinds, points[0]))
        duration = spec.duration_s or case.simulation.duration_s
        fs = spec.sample_rate_hz or case.simulation.sample_rate_hz
        n_samples = int(math.ceil(duration * fs - 1e-9))  # as spallkit.model.dynamics.simulate
    canonical = spec.canonical()
    canonical.update(chunk_size=chunk, format=FORMAT_VERSION)
    digest = hashlib.sha256(json.dumps(canonical, sort_keys=True).encode())
    digest.update(np.ascontiguousarray(points).tobytes())  # the points as drawn here
    plan = SweepPlan(spec=spec, base_data=base_data, base_text=base_text, keys=keys,
                     kinds=kinds, axis_values=axis_values, random=is_random, points=points,
                     chunk_size=chunk, spec_sha256=digest.hexdigest(),
                     case_sha256=case_hash(raw), n_samples=n_samples)
    spec._plan = plan
    return plan


def _fmt(kind: type, value: float) -> str:
    return str(int(value)) if kind is int else repr(float(value))

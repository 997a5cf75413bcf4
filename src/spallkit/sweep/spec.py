"""The sweep file format: its keys, its axes and the checks that need no base case.

A sweep file names a base case file, what to compute per point and the axes::

    base = "paper.toml"            # relative to the sweep file
    compute = "modes"              # or "simulate"
    [axes]
    "defect.extent_deg" = { start = 10.0, stop = 100.0, num = 10 }
    "operating.load_y_N" = [-300.0, -600.0]

:func:`validate_spec` checks the keys and the axes against :class:`SweepSpec`; each mistake
is one :class:`SweepError` line naming the key. The checks of every point against the base
case are in :mod:`spallkit.sweep.plan` (:func:`~spallkit.sweep.plan.load_sweep`).
"""

from __future__ import annotations

import difflib
import math
import types
import typing
import zlib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from annotated_types import Ge, Gt, Le
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from ..casefile import CaseFile
from ..errors import SpallkitError
from ..validation import Wording, describe_error


class SweepError(SpallkitError, ValueError):
    """A sweep file or sweep output folder is invalid."""


Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_num(v: int) -> int:
    if v < 1:
        raise ValueError(f"num = {v} makes an empty axis; give num >= 1")
    if v > 10_000_000:
        raise ValueError(f"num = {v} is too many points; allowed up to 10000000")
    return v


class GridAxis(_Model):
    """``num`` evenly spaced values from ``start`` to ``stop`` inclusive."""

    start: Finite
    stop: Finite
    num: int

    @field_validator("num")
    @classmethod
    def _num(cls, v: int) -> int:
        return _check_num(v)

    def values(self, key: str) -> np.ndarray:
        """The axis values, shape ``(num,)``, in the case key's units."""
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
        """The axis values, shape ``(n,)``, in the case key's units."""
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
        return _check_num(v)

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
        """The draws, shape ``(num,)``, for the axis ``key`` (which enters the stream)."""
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
    """The content of a sweep file, checked against the format (not yet against the base case).

    Built by :func:`validate_spec` (``base`` relative to a folder) or directly (``base``
    relative to the working directory); :func:`~spallkit.sweep.load_sweep` reads a file and
    also checks every point.

    Attributes
    ----------
    base : Path
        The base case file.
    compute : {"modes", "simulate"}
        ``spallkit modes`` statistics per point, or a simulation's spectral features.
    axes : dict
        ``"table.key"`` of a numeric case key -> :class:`GridAxis`, :class:`ListAxis` or
        :class:`RandomAxis`, in the file's order.
    cage_steps : int, optional
        Modes: cage angles per cage period (default
        :data:`spallkit.model.modes.DEFAULT_CAGE_STEPS`).
    duration_s, sample_rate_hz : float, optional
        Simulate: signal length in s and sample rate in Hz (default: the base case's).
    chunk_size : int, optional
        Points per Dask task (default: automatic).
    store_signals : bool
        Simulate: keep the sensor accelerations ``ax``, ``ay`` of every point.
    """

    base: Path
    compute: Literal["modes", "simulate"] = "modes"
    axes: dict[str, Axis]
    cage_steps: Annotated[int, Ge(8), Le(100_000)] | None = None
    duration_s: Annotated[float, Gt(0), Le(3600), Field(allow_inf_nan=False)] | None = None
    sample_rate_hz: Annotated[float, Gt(0), Le(10e6), Field(allow_inf_nan=False)] | None = None
    chunk_size: Annotated[int, Ge(1), Le(1_000_000)] | None = None
    store_signals: bool = False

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
    def modes_cage_steps(self) -> int:
        """Cage angles per period for ``compute = "modes"``: ``cage_steps`` or the default."""
        # imported on use: model.modes loads numba, and importing this package should not
        from ..model.modes import DEFAULT_CAGE_STEPS

        return DEFAULT_CAGE_STEPS if self.cage_steps is None else self.cage_steps

    def canonical(self) -> dict[str, Any]:
        """What determines the results (everything but where the base file lives)."""
        data = self.model_dump(mode="json", exclude={"base"}, by_alias=True)
        data["axis_order"] = list(self.axes)
        if self.compute == "modes":
            data["cage_steps"] = self.modes_cage_steps  # the default, spelled out or not
        return data


# --- messages ------------------------------------------------------------------------------

def _place(tables: tuple[str, ...], key: str | None) -> str:
    """``axis 'defect.extent_deg' num`` inside an axis, the bare key name elsewhere."""
    parts = (*tables, key) if key is not None else tables
    if parts[:1] == ("axes",) and len(parts) > 1:
        return " ".join((f"axis '{parts[1]}'", *parts[2:]))
    return ".".join(parts)


_AXIS_KINDS = {GridAxis: "a grid { start, stop, num }", ListAxis: "a list of values",
               RandomAxis: "a random draw { random, low, high, mean, std, num, seed }"}


def _note(model: type[BaseModel]) -> str:
    if model is SweepSpec:  # the likeliest slip: an axis written above the [axes] header
        return "; axes go in the [axes] table"
    if model in _AXIS_KINDS:
        return "; or make the axis " + " or ".join(
            v for k, v in _AXIS_KINDS.items() if k is not model)
    return ""


_WORDING = Wording(place=_place, separator=": ", suggest=" (did you mean {}?)", note=_note)


def validate_spec(data: dict[str, Any], *, source: str = "sweep",
                  base_dir: Path | None = None) -> SweepSpec:
    """Check a sweep dictionary (as read from TOML) against the sweep file format.

    Parameters
    ----------
    data : dict
        The sweep file's content.
    source : str
        Names the sweep at the start of an error message (its path, usually).
    base_dir : Path, optional
        ``base`` is taken relative to this folder (the sweep file's); default: as given.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepError
        One line naming the key and what is allowed. The points are not checked here (see
        :func:`spallkit.sweep.plan.plan_sweep`).
    """
    data = dict(data)
    if base_dir is not None and isinstance(data.get("base"), str):
        data["base"] = str(base_dir / data["base"])
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(describe_error(exc, model=SweepSpec, source=source,
                                        wording=_WORDING)) from None



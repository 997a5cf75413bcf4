"""Case files: TOML in, validated SI parameter objects out.

The format is defined by ``paper.toml`` (shipped in ``spallkit/data``): tables
``[bearing]``, ``[assembly]``, ``[operating]`` (required) and ``[damping]``, ``[defect]``,
``[simulation]``, ``[spectrum]`` (optional). Units are part of every key name; this module
is the only place where millimetres, micrometres and degrees are converted to SI.

Every mistake is reported as one :class:`~spallkit.errors.CaseFileError` line naming the
table, the key, the value and what is allowed.

Defaults: an omitted key takes the default of the SI dataclass field it converts to (e.g.
``[simulation] rtol`` that of :class:`~spallkit.model.params.SimulationSettings`), converted to
the key's unit; the defaults written here are only those the SI objects do not have
(``clearance_um``, ``contact_angle_deg``, a load component, the defect centre).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import CaseFileError
from .io.toml import toml_text
from .model.bearing import Bearing, BearingGeometry
from .model.contact import reference_deflection
from .model.defect import Defect, SquareDefect, TabulatedDefect
from .model.params import (
    Assembly,
    Calibration,
    Case,
    ContactDamping,
    OperatingPoint,
    Resonator,
    SimulationSettings,
    SpectrumSettings,
)
from .model.transfer import TransferPath
from .validation import Wording, describe_error

MM, UM, DEG = 1e-3, 1e-6, math.pi / 180.0
#: Smallest load magnitude: below it a bearing is unloaded (even a shaft's weight is more).
MIN_LOAD_N = 0.01


def _si_default(cls: type, name: str, unit: float = 1.0) -> Any:
    """Default of the SI dataclass field ``cls.name``, expressed in a case-file unit (SI value
    divided by ``unit``, e.g. ``DEG`` for a key in degrees)."""
    value = {f.name: f.default for f in dataclasses.fields(cls)}[name]
    if value is dataclasses.MISSING:
        raise TypeError(f"{cls.__name__}.{name} has no default")
    return value / unit if unit != 1.0 else value


Finite = Field(allow_inf_nan=False)


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class BearingTable(_Table):
    n_balls: Annotated[int, Ge(3), Le(100)]
    # a ball and the pitch circle by radius or by diameter (catalogues give diameters)
    ball_radius_mm: Annotated[float, Gt(0), Lt(1000), Finite] | None = None
    ball_diameter_mm: Annotated[float, Gt(0), Lt(2000), Finite] | None = None
    pitch_radius_mm: Annotated[float, Gt(0), Lt(10000), Finite] | None = None
    pitch_diameter_mm: Annotated[float, Gt(0), Lt(20000), Finite] | None = None
    clearance_um: Annotated[float, Gt(-1000), Lt(1000), Field(allow_inf_nan=False)] = 0.0
    contact_angle_deg: Annotated[float, Ge(0), Lt(90), Field(allow_inf_nan=False)] = 0.0
    # steel ball bearings: ~1e8 (large, soft) to ~1e11 N/m^1.5 (small); the paper's 7.93e9
    load_deflection_factor: Annotated[float, Ge(1e6), Le(1e13), Finite]

    def _pair(self, radius: str, diameter: str) -> tuple[str, float]:
        """``(key given, radius in mm)`` of a radius/diameter pair: exactly one is given."""
        r, d = getattr(self, radius), getattr(self, diameter)
        if r is not None and d is not None:
            raise ValueError(f"give {radius} or {diameter}, not both")
        if r is None and d is None:
            raise ValueError(f"missing key '{radius}' (or '{diameter}')")
        return (radius, r) if r is not None else (diameter, 0.5 * d)

    ball_mm = property(lambda self: self._pair("ball_radius_mm", "ball_diameter_mm")[1])
    pitch_mm = property(lambda self: self._pair("pitch_radius_mm", "pitch_diameter_mm")[1])

    @model_validator(mode="after")
    def _geometry(self) -> BearingTable:
        ball_key, r_b = self._pair("ball_radius_mm", "ball_diameter_mm")
        pitch_key, r_p = self._pair("pitch_radius_mm", "pitch_diameter_mm")
        given_b, given_p = getattr(self, ball_key), getattr(self, pitch_key)
        if r_b >= r_p:
            raise ValueError(f"{ball_key} = {given_b} must be smaller than {pitch_key} = "
                             f"{given_p}")
        # Balls of radius R_b on a pitch circle R_p overlap unless R_b <= R_p sin(pi / N_b).
        limit = r_p * math.sin(math.pi / self.n_balls) * (2.0 if "diam" in ball_key else 1.0)
        if given_b > limit * (1 + 1e-12):
            raise ValueError(
                f"{ball_key} = {given_b}: {self.n_balls} balls overlap on a pitch radius of "
                f"{r_p:.6g} mm; allowed range (0, {limit:.4g}]")
        return self

    def to_si(self) -> Bearing:
        return Bearing(
            n_balls=self.n_balls,
            ball_radius_m=self.ball_mm * MM,
            pitch_radius_m=self.pitch_mm * MM,
            clearance_m=self.clearance_um * UM,
            contact_angle_rad=self.contact_angle_deg * DEG,
            load_deflection_factor=self.load_deflection_factor,
        )


# Physical bounds, wide enough for any rolling-element bearing on a test rig or a machine;
# outside them the model's time and length scales make no sense (a 1e-30 kg ring).
Mass = Annotated[float, Ge(1e-3), Le(1e5), Finite]
SupportStiffness = Annotated[float, Ge(1e2), Le(1e12), Finite]
SupportDamping = Annotated[float, Ge(0), Le(1e7), Finite]
Load = Annotated[float, Ge(-1e7), Le(1e7), Finite]


class AssemblyTable(_Table):
    inner_mass_kg: Mass
    outer_mass_kg: Mass
    support_stiffness_x_N_per_m: SupportStiffness
    support_stiffness_y_N_per_m: SupportStiffness
    support_damping_x_Ns_per_m: SupportDamping
    support_damping_y_Ns_per_m: SupportDamping

    def to_si(self) -> Assembly:
        return Assembly(**self.model_dump())


class DampingTable(_Table):
    contact_damping_ratio: Annotated[float, Ge(0), Le(1), Field(allow_inf_nan=False)] | None = None
    contact_damping_Ns_per_m: Annotated[float, Ge(0), Le(1e7), Finite] | None = None
    contact_damping_rate: Literal["total", "relative"] = _si_default(ContactDamping, "rate")

    @model_validator(mode="after")
    def _one(self) -> DampingTable:
        if self.contact_damping_ratio is not None and self.contact_damping_Ns_per_m is not None:
            raise ValueError("give contact_damping_ratio or contact_damping_Ns_per_m, not both")
        return self

    def to_si(self) -> ContactDamping:
        rate = self.contact_damping_rate
        if self.contact_damping_Ns_per_m is not None:
            return ContactDamping(ratio=None, constant_Ns_per_m=self.contact_damping_Ns_per_m,
                                  rate=rate)
        if self.contact_damping_ratio is None:
            return ContactDamping(rate=rate)
        return ContactDamping(ratio=self.contact_damping_ratio, rate=rate)


class OperatingTable(_Table):
    shaft_speed_hz: Annotated[float, Ge(0.01), Le(2000), Finite]  # 0.6 rpm to 120,000 rpm
    load_x_N: Load = 0.0
    load_y_N: Load = 0.0
    slip_percent: Annotated[float, Ge(0), Le(10), Field(allow_inf_nan=False)] = _si_default(
        OperatingPoint, "slip_percent")
    seed: Annotated[int, Ge(0)] = _si_default(OperatingPoint, "seed")
    # RMS of the random roughness force between the rings, per direction, and its band
    roughness_force_N: Annotated[float, Ge(0), Lt(1e4), Finite] = _si_default(
        OperatingPoint, "roughness_force_N")
    roughness_bandwidth_hz: Annotated[float, Gt(0), Le(2e5), Finite] = _si_default(
        OperatingPoint, "roughness_bandwidth_hz")

    @model_validator(mode="after")
    def _loaded(self) -> OperatingTable:
        if self.load_x_N == 0.0 and self.load_y_N == 0.0:
            raise ValueError(
                "load_x_N and load_y_N are both 0: an unloaded bearing has no load zone; "
                "give a radial load, e.g. load_y_N = -400.0")
        if math.hypot(self.load_x_N, self.load_y_N) < MIN_LOAD_N:
            raise ValueError(
                f"load_x_N = {self.load_x_N}, load_y_N = {self.load_y_N}: a load below "
                f"{MIN_LOAD_N} N leaves the bearing practically unloaded (no load zone); "
                "give a radial load, e.g. load_y_N = -400.0")
        return self

    def to_si(self) -> OperatingPoint:
        return OperatingPoint(**self.model_dump())


class DefectTable(_Table):
    race: Literal["outer", "inner"] = _si_default(SquareDefect, "race")
    shape: Literal["square", "tabulated"] = "square"
    extent_deg: Annotated[float, Ge(0.01), Lt(360), Finite] | None = None
    depth_um: Annotated[float, Ge(0.01), Lt(10000), Finite] | None = None  # 10 nm: roughness
    center_deg: Annotated[float, Ge(-360), Le(360), Field(allow_inf_nan=False)] = 270.0
    profile_angle_deg: list[Annotated[float, Ge(-180), Le(180), Finite]] | None = None
    profile_depth_um: list[Annotated[float, Ge(0), Lt(10000), Finite]] | None = None

    @model_validator(mode="after")
    def _shape(self) -> DefectTable:
        if self.shape == "square":
            for key in ("extent_deg", "depth_um"):
                if getattr(self, key) is None:
                    raise ValueError(f"a square defect needs {key}")
            for key in ("profile_angle_deg", "profile_depth_um"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key} belongs to shape = \"tabulated\", not \"square\"")
        else:
            a, d = self.profile_angle_deg, self.profile_depth_um
            if a is None or d is None:
                raise ValueError("a tabulated defect needs profile_angle_deg and profile_depth_um")
            if len(a) != len(d) or len(a) < 2:
                raise ValueError("profile_angle_deg and profile_depth_um need equal lengths >= 2")
            if any(b <= c for c, b in zip(a, a[1:], strict=False)):
                raise ValueError("profile_angle_deg must be strictly increasing")
            if max(d) <= 0.0:
                raise ValueError("profile_depth_um must be > 0 somewhere")
            for key in ("extent_deg", "depth_um"):
                if getattr(self, key) is not None:
                    raise ValueError(
                        f"{key} is implied by the table for shape = \"tabulated\"; remove it")
        return self

    def to_si(self) -> Defect:
        if self.shape == "square":
            return SquareDefect(extent_rad=self.extent_deg * DEG, depth_m=self.depth_um * UM,
                                center_rad=self.center_deg * DEG, race=self.race)
        return TabulatedDefect(
            offset_rad=tuple(a * DEG for a in self.profile_angle_deg),
            depth_m=tuple(d * UM for d in self.profile_depth_um),
            center_rad=self.center_deg * DEG, race=self.race)


class SimulationTable(_Table):
    duration_s: Annotated[float, Gt(0), Le(3600), Field(allow_inf_nan=False)] = _si_default(
        SimulationSettings, "duration_s")
    sample_rate_hz: Annotated[float, Gt(0), Le(10e6), Field(allow_inf_nan=False)] = _si_default(
        SimulationSettings, "sample_rate_hz")
    rtol: Annotated[float, Ge(1e-13), Le(1e-2)] = _si_default(SimulationSettings, "rtol")
    initial_cage_angle_deg: Annotated[float, Ge(-360), Le(360), Finite] = _si_default(
        SimulationSettings, "initial_cage_angle_rad", DEG)

    def to_si(self) -> SimulationSettings:
        return SimulationSettings(duration_s=self.duration_s, sample_rate_hz=self.sample_rate_hz,
                                  rtol=self.rtol,
                                  initial_cage_angle_rad=self.initial_cage_angle_deg * DEG)


class ResonatorTable(_Table):
    enabled: bool = True
    mass_kg: Annotated[float, Ge(1e-4), Le(100), Finite] = _si_default(Resonator, "mass_kg")
    frequency_hz: Annotated[float, Ge(1.0), Le(1e6), Finite] = _si_default(
        Resonator, "frequency_hz")
    damping_ratio: Annotated[float, Gt(0), Lt(1), Finite] = _si_default(
        Resonator, "damping_ratio")

    def to_si(self) -> Resonator | None:
        if not self.enabled:
            return None
        return Resonator(mass_kg=self.mass_kg, frequency_hz=self.frequency_hz,
                         damping_ratio=self.damping_ratio)


class SpectrumTable(_Table):
    window: Literal["hann", "hamming", "blackman", "boxcar", "flattop"] = _si_default(
        SpectrumSettings, "window")
    resolution_hz: Annotated[float, Ge(0.01), Le(1e5), Finite] = _si_default(
        SpectrumSettings, "resolution_hz")

    def to_si(self) -> SpectrumSettings:
        return SpectrumSettings(**self.model_dump())


class CalibrationTable(_Table):
    """``[calibration]``: what is known before calibrating, and what a calibration found.

    Before: ``fixed`` lists parameters that are known, ``[calibration.priors]`` gives a
    90 % range ``[low, high]`` for others (``load_N`` makes the load unknown). After
    ``spallkit calibrate``: ``calibrated = true``, the ``records`` it used, when, the fit's
    ``residual_rms`` (1 = at the spectral noise), the ``fitted`` parameters and their
    standard ``[calibration.uncertainty]`` in the unit of each key.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)

    fixed: list[str] = []
    priors: dict[str, list[Annotated[float, Finite]]] = {}
    calibrated: bool = False
    records: list[str] = []
    created_utc: str = ""
    residual_rms: Annotated[float, Ge(0)] | None = None
    fitted: list[str] = []
    uncertainty: dict[str, Annotated[float, Ge(0), Finite]] = {}

    @model_validator(mode="after")
    def _keys(self) -> CalibrationTable:
        from .calibration.parameters import CALIBRATABLE

        for where, keys in (("fixed", self.fixed), ("priors", self.priors),
                            ("fitted", self.fitted), ("uncertainty", self.uncertainty)):
            for key in keys:
                if key not in CALIBRATABLE:
                    raise ValueError(f"{where}: '{key}' is not a calibratable parameter; "
                                     f"those are: {', '.join(CALIBRATABLE)}")
        for key, rng in self.priors.items():
            if len(rng) != 2 or not 0 < rng[0] < rng[1]:
                raise ValueError(f"priors: {key} = {rng}: give a 90 % range [low, high] "
                                 "with 0 < low < high (for load_N, the load magnitude in N)")
        return self

    def to_si(self, case: Case) -> Calibration | None:
        if not self.calibrated:
            return None
        from .calibration.parameters import parameters_of

        values = {p.key: p.get(case) for p in parameters_of(case)}
        log_std = tuple((k, math.log1p((u / values[k]) ** 2) ** 0.5)
                        for k, u in self.uncertainty.items() if values.get(k))
        return Calibration(True, log_std, tuple(self.records), self.created_utc,
                           float("nan") if self.residual_rms is None else self.residual_rms)


class TransferPathTable(_Table):
    """``[transfer_path]``: the housing between the outer ring and the accelerometer, as
    ``spallkit calibrate`` identifies it (:mod:`spallkit.model.transfer`): one entry per
    structural mode, with standard uncertainties and how it was found."""

    frequency_hz: list[Annotated[float, Gt(0), Le(1e6), Finite]] = []
    damping_ratio: list[Annotated[float, Gt(0), Lt(1), Finite]] = []
    gain: list[Annotated[float, Finite]] = []
    direct_gain: Annotated[float, Finite] = 1.0
    frequency_hz_std: list[Annotated[float, Ge(0)]] = []
    damping_ratio_std: list[Annotated[float, Ge(0)]] = []
    gain_std: list[Annotated[float, Ge(0)]] = []
    method: str = ""
    records: list[str] = []

    def to_si(self) -> TransferPath:
        return TransferPath(tuple(self.frequency_hz), tuple(self.damping_ratio),
                            tuple(self.gain), self.direct_gain, tuple(self.frequency_hz_std),
                            tuple(self.damping_ratio_std), tuple(self.gain_std), self.method,
                            tuple(self.records))


class CaseFile(_Table):
    """The whole case file; table names as in ``paper.toml``."""

    bearing: BearingTable
    assembly: AssemblyTable
    operating: OperatingTable
    damping: DampingTable = DampingTable()
    defect: DefectTable | None = None
    simulation: SimulationTable = SimulationTable()
    spectrum: SpectrumTable = SpectrumTable()
    resonator: ResonatorTable | None = None
    calibration: CalibrationTable = CalibrationTable()
    transfer_path: TransferPathTable | None = None

    @model_validator(mode="after")
    def _elastic(self) -> CaseFile:
        # Hertz contact (Eq. 8) holds for deflections far below the ball radius; a load
        # that would push the most loaded ball in by more than its radius (a tiny K, a huge
        # load) has no equilibrium worth computing: its modes come out at 0 Hz.
        b, op = self.bearing, self.operating
        load = math.hypot(op.load_x_N, op.load_y_N)
        # a preload (negative clearance) presses every ball in by that much more
        delta = reference_deflection(load, b.n_balls, b.load_deflection_factor) + max(
            -b.clearance_um * UM, 0.0)
        if delta > b.ball_mm * MM:
            raise ValueError(
                f"[operating] a load of {load:.4g} N with [bearing] load_deflection_factor = "
                f"{b.load_deflection_factor:.4g} N/m^1.5 deflects the most loaded ball by "
                f"about {_length(delta)}, more than its radius of {b.ball_mm:.4g} mm: no "
                "elastic equilibrium; check the load and the load-deflection factor "
                "(steel ball bearings: ~1e8 to 1e11 N/m^1.5)")
        return self

    def to_case(self) -> Case:
        case = Case(
            bearing=self.bearing.to_si(),
            assembly=self.assembly.to_si(),
            operating=self.operating.to_si(),
            damping=self.damping.to_si(),
            defect=None if self.defect is None else self.defect.to_si(),
            simulation=self.simulation.to_si(),
            spectrum=self.spectrum.to_si(),
            resonator=None if self.resonator is None else self.resonator.to_si(),
            transfer_path=None if self.transfer_path is None else self.transfer_path.to_si(),
        )
        return replace(case, calibration=self.calibration.to_si(case))


def _length(metres: float) -> str:
    return f"{metres * 1e3:.4g} mm" if metres < 1.0 else f"{metres:.4g} m"


# Units are part of every key name (ball_radius_mm), the likeliest cause of an unknown key.
_WORDING = Wording(note=lambda model: "" if model is CaseFile else
                   " (units are part of the key names)")


def parse_case(data: dict[str, Any], *, source: str = "case") -> Case:
    """Validate a case-file dictionary (as read from TOML) into a :class:`Case`."""
    return read_case_file(data, source=source).to_case()


def read_case_file(data: dict[str, Any], *, source: str = "case") -> CaseFile:
    try:
        return CaseFile.model_validate(data)
    except ValidationError as exc:
        raise CaseFileError(describe_error(exc, model=CaseFile, source=source,
                                           wording=_WORDING)) from None
    except ValueError as exc:  # raised by a parameter object's own checks
        raise CaseFileError(f"{source}: {exc}") from None


def read_case_text(path: str | Path) -> str:
    """The text of a case file (UTF-8, with or without a byte-order mark, or UTF-16 with
    one); one :class:`CaseFileError` line for a missing, binary, huge or non-UTF-8 file."""
    from .io.textfiles import read_text

    return read_text(path, what="case file", error=CaseFileError, example="paper.toml")


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    from .io.textfiles import parse_toml

    return parse_toml(read_case_text(path), path, error=CaseFileError)


def load_case(path: str | Path) -> Case:
    """Read and validate a case file into SI parameter objects.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML case file in the format of ``paper.toml``: units in the key names
        (``ball_radius_mm``, ``extent_deg``, ``depth_um``, ...).

    Returns
    -------
    Case
        Everything in SI units (m, rad, kg, N, s); omitted optional keys take the SI
        objects' defaults.

    Raises
    ------
    CaseFileError
        One line naming the file, the table, the key, the value and what is allowed, for
        a missing or unreadable file, invalid TOML or an invalid value.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "case.toml"
    >>> _ = path.write_text(paper_case_text().replace("extent_deg = 20.0", "extent_deg = 60.0"))
    >>> case = load_case(path)
    >>> round(case.defect.extent_rad, 4), f"{case.defect.depth_m:.3g}"  # 60 deg, 50 um, in SI
    (1.0472, '5e-05')
    >>> case.simulation.rtol  # not in the file: the SimulationSettings default
    5e-07
    """
    return parse_case(load_toml(path), source=str(path))


class _GeometryBearing(BearingTable):
    """``[bearing]`` where only the geometry matters (diagnosis): stiffness optional."""

    load_deflection_factor: Annotated[float, Ge(1e6), Le(1e13), Finite] | None = None


class _SpeedOperating(_Table):
    """``[operating]`` where only the nominal speed matters (diagnosis)."""

    model_config = ConfigDict(extra="ignore", frozen=True, strict=True)
    shaft_speed_hz: Annotated[float, Ge(0.01), Le(2000), Finite]


class _GeometryCase(BaseModel):
    """A case file read for its geometry and speed; other tables are not needed."""

    model_config = ConfigDict(extra="ignore", frozen=True, strict=True)
    bearing: _GeometryBearing
    operating: _SpeedOperating


def load_geometry(path: str | Path) -> tuple[BearingGeometry, float]:
    r"""``(geometry, nominal shaft speed in Hz)`` from a case file that needs only
    ``[bearing]`` (``n_balls``, ball and pitch radii or diameters, ``contact_angle_deg``)
    and ``[operating] shaft_speed_hz``; any other table may be there too.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "mfpt.toml"
    >>> _ = path.write_text("[bearing]\nn_balls = 8\nball_diameter_mm = 5.969\n"
    ...                     "pitch_diameter_mm = 31.623\n[operating]\nshaft_speed_hz = 25.0\n")
    >>> g, f = load_geometry(path)
    >>> g.n_balls, round(g.ball_diameter_m * 1e3, 3), f
    (8, 5.969, 25.0)
    """
    data = load_toml(path)
    try:
        case = _GeometryCase.model_validate(data)
    except ValidationError as exc:
        raise CaseFileError(describe_error(exc, model=_GeometryCase, source=str(path),
                                           wording=_WORDING)) from None
    b = case.bearing
    return (BearingGeometry(b.n_balls, 2.0 * b.ball_mm * MM, 2.0 * b.pitch_mm * MM,
                            b.contact_angle_deg * DEG), case.operating.shaft_speed_hz)


def paper_case_text() -> str:
    """The paper's case study (Section 4.1, Table 1), as shipped with spallkit."""
    return resources.files("spallkit").joinpath("data/paper.toml").read_text(encoding="utf-8")


def paper_case() -> Case:
    """The paper's case study (Section 4.1, Table 1) in SI units: ``paper.toml`` parsed.

    A 9-ball deep-groove bearing at 20 Hz shaft speed under 400 N downward (``F_y < 0``,
    ERRATA note 5) with a 20 deg wide, 50 um deep square outer-race defect at 270 deg.

    Returns
    -------
    Case

    Examples
    --------
    >>> case = paper_case()
    >>> case.bearing.n_balls, case.operating.load_y_N, f"{case.bearing.ball_radius_m:.4g} m"
    (9, -400.0, '0.00397 m')
    >>> round(math.degrees(case.defect.extent_rad), 6), round(math.degrees(case.defect.center_rad))
    (20.0, 270)
    """
    return parse_case(tomllib.loads(paper_case_text()), source="paper.toml")


def case_hash(text_or_data: str | bytes) -> str:
    """SHA-256 of a case file's bytes, for provenance."""
    data = text_or_data.encode() if isinstance(text_or_data, str) else text_or_data
    return hashlib.sha256(data).hexdigest()


def case_to_toml(case_file: CaseFile, *, header: str = "") -> str:
    """Write a validated case file back as TOML (the inverse of :func:`read_case_file`).

    Tables left at their defaults are omitted when empty (an unused ``[calibration]``);
    ``header`` becomes leading ``#`` comment lines (provenance)."""
    return toml_text(case_file.model_dump(exclude_none=True, exclude_defaults=False,
                                          exclude={"calibration"}
                                          if case_file.calibration == CalibrationTable()
                                          else None), header=header)

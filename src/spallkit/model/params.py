"""SI parameter objects, grouped by lifetime (frozen dataclasses).

``Bearing`` (geometry, :mod:`spallkit.model.bearing`) and ``Assembly`` are built once per machine;
``OperatingPoint`` changes per measurement; a defect (:mod:`spallkit.model.defect`) is what is
estimated. ``Case`` bundles them. Case files (:mod:`spallkit.casefile`) are converted into
these objects at the edge; nothing inside spallkit sees millimetres or degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from .bearing import Bearing
from .defect import Defect
from .transfer import TransferPath


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (ok and math.isfinite(value)):
        raise ValueError(f"{name} = {value!r} must be {'>= 0' if allow_zero else '> 0'}")


@dataclass(frozen=True)
class Assembly:
    """Ring masses and support of Eqs. (13) and (14)."""

    inner_mass_kg: float
    outer_mass_kg: float
    support_stiffness_x_N_per_m: float
    support_stiffness_y_N_per_m: float
    support_damping_x_Ns_per_m: float
    support_damping_y_Ns_per_m: float

    def __post_init__(self) -> None:
        _positive("inner_mass_kg", self.inner_mass_kg)
        _positive("outer_mass_kg", self.outer_mass_kg)
        _positive("support_stiffness_x_N_per_m", self.support_stiffness_x_N_per_m)
        _positive("support_stiffness_y_N_per_m", self.support_stiffness_y_N_per_m)
        _positive("support_damping_x_Ns_per_m", self.support_damping_x_Ns_per_m, allow_zero=True)
        _positive("support_damping_y_Ns_per_m", self.support_damping_y_Ns_per_m, allow_zero=True)


@dataclass(frozen=True)
class ContactDamping:
    """Viscous contact damping ``c`` of Eqs. (9) and (20) (ERRATA notes 3 and 7).

    Give either ``constant_Ns_per_m`` or ``ratio``: the defect-free ``c_yy`` (N s/m) as a
    fraction of the defect-free mean ``k_yy`` (N/m); see
    :func:`spallkit.model.stiffness.contact_damping_constant`.

    ``rate`` says which ``d(delta_j)/dt`` the dashpot of Eq. (9) sees: ``"total"`` (default)
    is the time derivative of Eq. (7), including the ball's travel over the defect profile
    and the rotation of ``phi_j``; ``"relative"`` keeps only the ring velocities,
    ``(dx_i - dx_o) cos phi_j + (dy_i - dy_o) sin phi_j``.
    """

    ratio: float | None = 1e-5
    constant_Ns_per_m: float | None = None
    rate: str = "total"

    def __post_init__(self) -> None:
        if (self.ratio is None) == (self.constant_Ns_per_m is None):
            raise ValueError("give exactly one of ratio and constant_Ns_per_m")
        if self.ratio is not None:
            _positive("ratio", self.ratio, allow_zero=True)
        if self.constant_Ns_per_m is not None:
            _positive("constant_Ns_per_m", self.constant_Ns_per_m, allow_zero=True)
        if self.rate not in ("total", "relative"):
            raise ValueError("rate must be 'total' or 'relative'")


@dataclass(frozen=True)
class OperatingPoint:
    """Shaft speed, static load of Eq. (1) on the inner ring, cage slip and roughness.

    ``roughness_force_N`` is the RMS, per direction, of the random force that surface
    roughness exerts between the rings, white up to ``roughness_bandwidth_hz``
    (:mod:`spallkit.model.roughness`); 0 leaves it out. ``seed`` draws both the slip and,
    from a separate stream, the roughness.
    """

    shaft_speed_hz: float
    load_x_N: float
    load_y_N: float
    slip_percent: float = 0.0
    seed: int = 0
    roughness_force_N: float = 0.0
    roughness_bandwidth_hz: float = 20000.0

    def __post_init__(self) -> None:
        _positive("shaft_speed_hz", self.shaft_speed_hz)
        _positive("slip_percent", self.slip_percent, allow_zero=True)
        _positive("roughness_force_N", self.roughness_force_N, allow_zero=True)
        _positive("roughness_bandwidth_hz", self.roughness_bandwidth_hz)
        if math.hypot(self.load_x_N, self.load_y_N) == 0.0:
            raise ValueError("the radial load is zero: there is no load zone")

    @property
    def shaft_speed_rad_s(self) -> float:
        return 2.0 * math.pi * self.shaft_speed_hz

    @property
    def load_angle_rad(self) -> float:
        """Direction of the load, the centre of the load zone (270 deg for a downward load)."""
        return math.atan2(self.load_y_N, self.load_x_N) % (2.0 * math.pi)


@dataclass(frozen=True)
class SimulationSettings:
    """Time integration of Eq. (9): record length, output rate and integrator tolerance.

    ``initial_cage_angle_rad`` is ``phi_c(0)``; the initial state is the quasi-static
    solution at that angle (Section 4.1).
    """

    duration_s: float = 2.1
    sample_rate_hz: float = 32768.0
    rtol: float = 5e-7
    initial_cage_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        _positive("duration_s", self.duration_s)
        _positive("sample_rate_hz", self.sample_rate_hz)
        if not 1e-13 <= self.rtol <= 1e-2:
            raise ValueError(f"rtol = {self.rtol!r} must lie in [1e-13, 1e-2]")


@dataclass(frozen=True)
class Resonator:
    """Optional lightly damped high-frequency resonator on the outer ring (ERRATA note 15).

    A mass ``m_r`` tied to the outer ring in x and y by a spring and dashpot tuned to
    ``frequency_hz`` and ``damping_ratio``. It stands for the housing's high-frequency
    bearing resonance of refs. 5 and 6; when present, the accelerometer sits on it.
    """

    mass_kg: float = 0.05
    frequency_hz: float = 13000.0
    damping_ratio: float = 0.02

    def __post_init__(self) -> None:
        _positive("mass_kg", self.mass_kg)
        _positive("frequency_hz", self.frequency_hz)
        _positive("damping_ratio", self.damping_ratio)

    @property
    def stiffness_N_per_m(self) -> float:
        return self.mass_kg * (2.0 * math.pi * self.frequency_hz) ** 2

    @property
    def damping_Ns_per_m(self) -> float:
        return 2.0 * self.damping_ratio * self.mass_kg * 2.0 * math.pi * self.frequency_hz


@dataclass(frozen=True)
class SpectrumSettings:
    """Averaged (Welch) spectra: Hann segments of ``fs / resolution`` samples (ERRATA note 12)."""

    window: str = "hann"
    resolution_hz: float = 128.0

    def __post_init__(self) -> None:
        _positive("resolution_hz", self.resolution_hz)


@dataclass(frozen=True)
class Calibration:
    """How well the assembly of a case is known: the outcome of calibrating it on records
    of the machine (:mod:`spallkit.calibration`), or ``None`` on a :class:`Case` whose
    values are nominal.

    ``log_std`` maps a calibrated parameter's case-file key (e.g. ``"outer_mass_kg"``) to
    the standard deviation of its natural log: the relative standard uncertainty.
    """

    calibrated: bool = True
    log_std: tuple[tuple[str, float], ...] = ()
    records: tuple[str, ...] = ()
    created_utc: str = ""
    residual_rms: float = float("nan")

    def log_std_of(self, key: str, default: float) -> float:
        """The relative uncertainty of ``key``; ``default`` where it was not fitted."""
        return dict(self.log_std).get(key, default)


@dataclass(frozen=True)
class Case:
    """Everything one analysis needs, in SI units."""

    bearing: Bearing
    assembly: Assembly
    operating: OperatingPoint
    damping: ContactDamping = field(default_factory=ContactDamping)
    defect: Defect | None = None
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    spectrum: SpectrumSettings = field(default_factory=SpectrumSettings)
    resonator: Resonator | None = None
    calibration: Calibration | None = None
    #: outer ring to accelerometer (:mod:`spallkit.model.transfer`); the estimator's
    #: synthesis passes every candidate through it; None: the sensor sees the outer ring
    transfer_path: TransferPath | None = None

    def with_defect(self, defect: Defect | None) -> Case:
        return replace(self, defect=defect)

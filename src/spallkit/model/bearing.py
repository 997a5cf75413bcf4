"""Bearing macro-geometry and kinematics (paper Section 2.2, Eqs. 2 to 4).

All quantities are SI: metres, radians, hertz. Angles are measured counter-clockwise
from the +x (horizontal) axis; +y is up, so a downward load puts the load zone at 270 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Bearing:
    """Geometry of a radially loaded deep-groove ball bearing (built once per case).

    Parameters
    ----------
    n_balls : int
        Number of balls, ``N_b``.
    ball_radius_m, pitch_radius_m : float
        ``R_b`` and ``R_p`` in metres.
    clearance_m : float
        Radial clearance ``c`` of Eqs. (5) and (7), in metres (negative for preload).
    contact_angle_rad : float
        Unloaded contact angle ``alpha_0`` (only enters the kinematics, Eq. 2).
    load_deflection_factor : float
        ``K`` of Eq. (8), in N/m^1.5.
    """

    n_balls: int
    ball_radius_m: float
    pitch_radius_m: float
    clearance_m: float
    contact_angle_rad: float
    load_deflection_factor: float

    def __post_init__(self) -> None:
        if self.n_balls < 3:
            raise ValueError(f"n_balls = {self.n_balls}: a radial bearing needs at least 3 balls")
        if not 0.0 < self.ball_radius_m < self.pitch_radius_m:
            raise ValueError("ball_radius_m must lie in (0, pitch_radius_m)")
        if self.load_deflection_factor <= 0.0:
            raise ValueError("load_deflection_factor must be > 0 N/m^1.5")
        if not 0.0 <= self.contact_angle_rad < math.pi / 2:
            raise ValueError("contact_angle_rad must lie in [0, pi/2)")

    @property
    def ball_spacing_rad(self) -> float:
        """Angular spacing of the balls, ``2 pi / N_b``."""
        return 2.0 * math.pi / self.n_balls

    @property
    def outer_race_radius_m(self) -> float:
        """``R_o = R_p + R_b + c/2`` (text below Eq. 5)."""
        return self.pitch_radius_m + self.ball_radius_m + 0.5 * self.clearance_m

    @property
    def inner_race_radius_m(self) -> float:
        """``R_i = R_p - R_b - c/2``, the inner-race counterpart of ``R_o``."""
        return self.pitch_radius_m - self.ball_radius_m - 0.5 * self.clearance_m

    @property
    def cage_ratio(self) -> float:
        """``w_c / w_s = (1 - R_b cos(alpha) / R_p) / 2`` (Eq. 2)."""
        return cage_ratio(self.ball_radius_m, self.pitch_radius_m, self.contact_angle_rad)

    @property
    def geometry(self) -> BearingGeometry:
        """The kinematic geometry alone (what fault frequencies need)."""
        return BearingGeometry(self.n_balls, 2.0 * self.ball_radius_m,
                               2.0 * self.pitch_radius_m, self.contact_angle_rad)


def cage_ratio(ball_radius_m: float, pitch_radius_m: float, contact_angle_rad: float) -> float:
    """``w_c / w_s = (1 - R_b cos(alpha) / R_p) / 2`` (Eq. 2), the cage's share of the shaft
    speed with the outer ring fixed."""
    return 0.5 * (1.0 - ball_radius_m * math.cos(contact_angle_rad) / pitch_radius_m)


@dataclass(frozen=True)
class BearingGeometry:
    """The kinematic geometry of a rolling-element bearing, as catalogues give it.

    All that its defect frequencies depend on (Eq. 2 and the classical ball-pass and
    ball-spin relations): no clearance, stiffness or load. Diameters, as in a catalogue.

    Parameters
    ----------
    n_balls : int
        Number of rolling elements.
    ball_diameter_m, pitch_diameter_m : float
        Ball (roller) diameter ``d`` and pitch diameter ``D``, in metres.
    contact_angle_rad : float
        Contact angle, in [0, pi/2).

    Examples
    --------
    >>> mfpt = BearingGeometry(8, 0.235 * 0.0254, 1.245 * 0.0254, 0.0)  # the MFPT rig
    >>> f = characteristic_frequencies(mfpt, 25.0)  # published: 81.125 and 118.875 Hz
    >>> round(f.bpfo_hz, 2), round(f.bpfi_hz, 2)
    (81.12, 118.88)
    """

    n_balls: int
    ball_diameter_m: float
    pitch_diameter_m: float
    contact_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.n_balls, int | np.integer) and self.n_balls >= 3):
            raise ValueError(f"n_balls = {self.n_balls!r}: a bearing has at least 3 balls")
        if not 0.0 < self.ball_diameter_m < self.pitch_diameter_m:
            raise ValueError(f"ball_diameter_m = {self.ball_diameter_m!r} must lie in (0, "
                             f"pitch_diameter_m = {self.pitch_diameter_m!r})")
        if not 0.0 <= self.contact_angle_rad < math.pi / 2:
            raise ValueError(f"contact_angle_rad = {self.contact_angle_rad!r} must lie in "
                             "[0, pi/2)")

    @property
    def ball_radius_m(self) -> float:
        return 0.5 * self.ball_diameter_m

    @property
    def pitch_radius_m(self) -> float:
        return 0.5 * self.pitch_diameter_m

    @property
    def cage_ratio(self) -> float:
        """``w_c / w_s`` (Eq. 2)."""
        return cage_ratio(self.ball_radius_m, self.pitch_radius_m, self.contact_angle_rad)


@dataclass(frozen=True)
class CharacteristicFrequencies:
    """Defect frequencies of a bearing at one shaft speed, all in Hz."""

    shaft_hz: float
    cage_hz: float
    bpfo_hz: float
    bpfi_hz: float
    ball_spin_hz: float

    def as_dict(self) -> dict[str, float]:
        return {
            "f_shaft_hz": self.shaft_hz,
            "f_cage_hz": self.cage_hz,
            "f_bpo_hz": self.bpfo_hz,
            "f_bpi_hz": self.bpfi_hz,
            "f_ball_spin_hz": self.ball_spin_hz,
        }


def cage_speed(bearing: Bearing, shaft_speed_rad_s: float) -> float:
    """Nominal cage speed ``w_c`` in rad/s (Eq. 2)."""
    return bearing.cage_ratio * shaft_speed_rad_s


def characteristic_frequencies(
    bearing: Bearing | BearingGeometry, shaft_speed_hz: float
) -> CharacteristicFrequencies:
    """Shaft, cage (Eq. 2), ball-pass outer (Eq. 4), ball-pass inner and ball-spin frequencies.

    The ball-spin frequency is the ball's rotation rate about its own axis,
    ``(R_p / 2 R_b) f_s (1 - (R_b cos(alpha) / R_p)^2)`` (the classical "BSF"; a defect on
    the ball strikes the races at twice this rate).
    """
    f_c = bearing.cage_ratio * shaft_speed_hz
    r = bearing.ball_radius_m * math.cos(bearing.contact_angle_rad) / bearing.pitch_radius_m
    return CharacteristicFrequencies(
        shaft_hz=shaft_speed_hz,
        cage_hz=f_c,
        bpfo_hz=bearing.n_balls * f_c,
        bpfi_hz=bearing.n_balls * (shaft_speed_hz - f_c),
        ball_spin_hz=bearing.pitch_radius_m / (2.0 * bearing.ball_radius_m)
        * shaft_speed_hz * (1.0 - r * r),
    )


# Cage angles per period of the stiffness variation (for the paper's outer-race defect the
# period is one ball spacing, 40 deg, so a step of 1/9 deg). The modal analysis
# (spallkit.model.modes) and the contact-damping average (spallkit.model.stiffness) use it.
DEFAULT_CAGE_STEPS = 360


def ball_angles(bearing: Bearing, cage_angle_rad: np.ndarray | float) -> np.ndarray:
    """Angular positions ``phi_j`` of all balls (Eq. 3), shape ``(..., N_b)``.

    Ball ``j = 1`` sits at the cage angle; index ``j - 1`` along the last axis.
    """
    phi_c = np.asarray(cage_angle_rad, dtype=float)
    offsets = bearing.ball_spacing_rad * np.arange(bearing.n_balls)
    return phi_c[..., None] + offsets


@dataclass(frozen=True)
class SlipModel:
    """Seeded random fluctuation of the cage speed (Section 2.2; ERRATA note 14).

    The cage speed is piecewise linear in time between knots spaced one nominal ball-pass
    period apart; the speed at each knot is ``w_c (1 + sigma xi_k)`` with ``xi_k`` standard
    normal and ``sigma = slip_percent / 100``. The cage angle, its integral, is then smooth
    (C1), so the integrator sees no jump in position, and successive ball passes are no
    longer exactly periodic. The same seed gives the same fluctuation on every machine
    (``numpy.random.default_rng``, PCG64).
    """

    knot_interval_s: float
    speed_rad_s: np.ndarray  # (n_knots,) cage speed at each knot
    angle_rad: np.ndarray  # (n_knots,) cage angle at each knot (start at phi_c(0))

    def _segment(self, t):
        """Knot index, time into the segment, and the speeds at its two ends."""
        t = np.asarray(t, dtype=float)
        k = np.clip((t // self.knot_interval_s).astype(int), 0, self.speed_rad_s.size - 2)
        return k, t - k * self.knot_interval_s, self.speed_rad_s[k], self.speed_rad_s[k + 1]

    def cage_angle(self, t: np.ndarray | float) -> np.ndarray:
        """Cage angle ``phi_c(t)`` in rad."""
        k, tau, w0, w1 = self._segment(t)
        return self.angle_rad[k] + w0 * tau + 0.5 * (w1 - w0) / self.knot_interval_s * tau**2

    def cage_speed(self, t: np.ndarray | float) -> np.ndarray:
        """Instantaneous cage speed ``d phi_c / dt`` in rad/s."""
        _, tau, w0, w1 = self._segment(t)
        return w0 + (w1 - w0) * tau / self.knot_interval_s


def slip_model(
    bearing: Bearing,
    *,
    shaft_speed_hz: float,
    duration_s: float,
    slip_percent: float,
    seed: int,
    initial_cage_angle_rad: float = 0.0,
) -> SlipModel:
    """Build the cage-speed fluctuation for a record of ``duration_s`` seconds.

    With ``slip_percent = 0`` the speed is constant and the cage angle is exactly
    ``w_c t + phi_c(0)``.
    """
    w_c = cage_speed(bearing, 2.0 * math.pi * shaft_speed_hz)
    interval = bearing.ball_spacing_rad / w_c  # one nominal ball pass
    n_knots = int(math.ceil(duration_s / interval)) + 2
    rng = np.random.default_rng(seed)
    xi = rng.standard_normal(n_knots)
    speed = w_c * (1.0 + 0.01 * slip_percent * xi)
    increments = 0.5 * (speed[:-1] + speed[1:]) * interval
    angle = initial_cage_angle_rad + np.concatenate(([0.0], np.cumsum(increments)))
    return SlipModel(knot_interval_s=interval, speed_rad_s=speed, angle_rad=angle)

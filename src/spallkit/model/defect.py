"""Defect depth profiles (paper Section 2.3, Eq. 5 with ERRATA notes 1 and 2).

A defect is described relative to its centre ``phi_f``. For an outer-race defect the centre
is fixed; an inner-race defect rotates with the shaft, ``phi_f(t) = phi_f(0) + w_s t``,
which at cage angle ``phi_c`` (with ``phi_c = w_c t``) is ``phi_f(0) + phi_c w_s / w_c``.
All functions are vectorised over ball angles and return depths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .bearing import Bearing

Race = Literal["outer", "inner"]
TWO_PI = 2.0 * math.pi


def wrap_angle(phi: np.ndarray | float) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)`` (defects may straddle 0 deg, ERRATA note 2)."""
    return np.mod(np.asarray(phi, dtype=float) + math.pi, TWO_PI) - math.pi


@dataclass(frozen=True)
class SquareDefect:
    """Square-shaped raceway defect of Eq. (5): extent ``dphi_f``, depth ``h``, centre ``phi_f``."""

    extent_rad: float
    depth_m: float
    center_rad: float
    race: Race = "outer"

    def __post_init__(self) -> None:
        if not 0.0 < self.extent_rad < TWO_PI:
            raise ValueError("extent_rad must lie in (0, 2 pi)")
        if not self.depth_m > 0.0:
            raise ValueError("depth_m must be > 0")
        if self.race not in ("outer", "inner"):
            raise ValueError("race must be 'outer' or 'inner'")

    @property
    def max_depth_m(self) -> float:
        return self.depth_m


@dataclass(frozen=True)
class TabulatedDefect:
    """Arbitrary depth profile: depth ``depth_m[i]`` at ``offset_rad[i]`` from the centre.

    The ball-centre path is interpolated linearly between the points and is zero outside
    them, so the table describes the path of the ball centre directly (as Eq. 5 does for the
    square defect), e.g. a measured or waviness-modulated spall.
    """

    offset_rad: tuple[float, ...]
    depth_m: tuple[float, ...]
    center_rad: float
    race: Race = "outer"
    _offsets: np.ndarray = field(init=False, repr=False, compare=False)
    _depths: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        offs = np.asarray(self.offset_rad, dtype=float)
        deps = np.asarray(self.depth_m, dtype=float)
        if offs.ndim != 1 or offs.size < 2 or offs.shape != deps.shape:
            raise ValueError("offset_rad and depth_m must be 1-D of equal length >= 2")
        if np.any(np.diff(offs) <= 0.0):
            raise ValueError("offset_rad must be strictly increasing")
        if offs[-1] - offs[0] >= TWO_PI:
            raise ValueError("the tabulated profile must span less than 2 pi")
        if np.any(deps < 0.0) or not np.any(deps > 0.0):
            raise ValueError("depth_m must be >= 0 and somewhere > 0")
        object.__setattr__(self, "_offsets", offs)
        object.__setattr__(self, "_depths", deps)

    @property
    def extent_rad(self) -> float:
        return float(self._offsets[-1] - self._offsets[0])

    @property
    def max_depth_m(self) -> float:
        return float(self._depths.max())


Defect = SquareDefect | TabulatedDefect


def race_radius(bearing: Bearing, race: Race) -> float:
    """Radius of the raceway that carries the defect (``R_o`` for the outer race)."""
    return bearing.outer_race_radius_m if race == "outer" else bearing.inner_race_radius_m


def defect_center(defect: Defect, bearing: Bearing, cage_angle_rad: np.ndarray | float):
    """Defect centre ``phi_f`` at a cage angle (Section 2.3: inner-race defects rotate)."""
    phi_c = np.asarray(cage_angle_rad, dtype=float)
    if defect.race == "outer":
        return np.full_like(phi_c, defect.center_rad)
    return defect.center_rad + phi_c / bearing.cage_ratio


def square_profile(
    psi: np.ndarray,
    *,
    extent_rad: float,
    depth_m: float,
    race_radius_m: float,
    ball_radius_m: float,
) -> np.ndarray:
    """Eq. (5) as a function of ``psi = wrap(phi - phi_f)``.

    With ``u`` the angle from the nearer defect edge, the ball centre drops by
    ``R_b - sqrt(R_b^2 - (R u / 2)^2)`` (ERRATA note 1), capped at ``h``; where the square
    root's argument is negative the drop is ``h``. The form
    ``x^2 / (R_b + sqrt(R_b^2 - x^2))`` is used to avoid cancellation near the edge.
    """
    psi = np.asarray(psi, dtype=float)
    out = np.zeros(psi.shape)
    inside = np.abs(psi) < 0.5 * extent_rad  # only a few balls are over the defect
    u = 0.5 * extent_rad - np.abs(psi[inside])
    x2 = (0.5 * race_radius_m * u) ** 2
    arg = ball_radius_m * ball_radius_m - x2
    drop = np.full(u.shape, depth_m)
    ramp = arg > 0.0
    drop[ramp] = x2[ramp] / (ball_radius_m + np.sqrt(arg[ramp]))
    out[inside] = np.minimum(depth_m, drop)
    return out


def relative_angle(defect: Defect, bearing: Bearing, ball_angle_rad, cage_angle_rad):
    """``psi = wrap(phi - phi_f)``: ball angles relative to the defect centre (Section 2.3)."""
    phi = np.asarray(ball_angle_rad, dtype=float)
    center = defect_center(defect, bearing, cage_angle_rad)
    return wrap_angle(phi - (np.expand_dims(center, -1) if np.ndim(center) else center))


def depth_profile(
    defect: Defect | None,
    bearing: Bearing,
    ball_angle_rad: np.ndarray | float,
    cage_angle_rad: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Depth ``d(phi)`` in metres at ball angles ``phi`` (Eq. 5), zero without a defect.

    ``cage_angle_rad`` only matters for inner-race defects and must broadcast against
    ``ball_angle_rad`` after a trailing axis is added (shape ``(...)`` against ``(..., N)``).
    """
    if defect is None:
        return np.zeros_like(np.asarray(ball_angle_rad, dtype=float))
    psi = relative_angle(defect, bearing, ball_angle_rad, cage_angle_rad)
    if isinstance(defect, SquareDefect):
        return square_profile(
            psi,
            extent_rad=defect.extent_rad,
            depth_m=defect.depth_m,
            race_radius_m=race_radius(bearing, defect.race),
            ball_radius_m=bearing.ball_radius_m,
        )
    return np.interp(psi, defect._offsets, defect._depths, left=0.0, right=0.0)


def depth_slope(
    defect: Defect | None,
    bearing: Bearing,
    ball_angle_rad: np.ndarray | float,
    cage_angle_rad: np.ndarray | float = 0.0,
) -> np.ndarray:
    """``d d(phi) / d phi`` in m/rad, the slope of Eq. (5) (zero on the floor and outside).

    The dashpot of Eq. (9) sees ``d(delta_j)/dt``, which contains
    ``-d'(phi_j - phi_f) (dphi_j/dt - dphi_f/dt)``.
    """
    if defect is None:
        return np.zeros_like(np.asarray(ball_angle_rad, dtype=float))
    psi = relative_angle(defect, bearing, ball_angle_rad, cage_angle_rad)
    if isinstance(defect, TabulatedDefect):
        offs, deps = defect._offsets, defect._depths
        seg = np.clip(np.searchsorted(offs, psi, side="right") - 1, 0, offs.size - 2)
        slope = (deps[seg + 1] - deps[seg]) / (offs[seg + 1] - offs[seg])
        return np.where((psi > offs[0]) & (psi < offs[-1]), slope, 0.0)
    r_half = 0.5 * race_radius(bearing, defect.race)
    u = 0.5 * defect.extent_rad - np.abs(psi)
    x = r_half * u
    arg = bearing.ball_radius_m**2 - x * x
    depth = square_profile(psi, extent_rad=defect.extent_rad, depth_m=defect.depth_m,
                           race_radius_m=2 * r_half, ball_radius_m=bearing.ball_radius_m)
    on_ramp = (u > 0.0) & (arg > 0.0) & (depth < defect.depth_m)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = -x / np.sqrt(np.where(on_ramp, arg, 1.0)) * r_half * np.sign(psi)
    return np.where(on_ramp, slope, 0.0)


def actual_square_profile(defect: SquareDefect, ball_angle_rad: np.ndarray | float) -> np.ndarray:
    """The raceway surface itself: depth ``h`` inside the extent, 0 outside (Fig. 3f, dashed)."""
    psi = wrap_angle(np.asarray(ball_angle_rad, dtype=float) - defect.center_rad)
    return np.where(np.abs(psi) < 0.5 * defect.extent_rad, defect.depth_m, 0.0)

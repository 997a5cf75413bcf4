"""Units of recorded channels: the factors to SI, and how a conversion is said.

Only units a file states are converted; a unit is never guessed from the magnitude of the
samples (a record in g and one in m/s^2 differ by a factor any healthy machine can show).

Examples
--------
>>> accel_factor("g"), accel_factor("mm/s^2"), accel_factor("V")
(9.80665, 0.001, nan)
>>> conversion("g", 9.80665)
'g -> m/s^2 x 9.80665'
"""

from __future__ import annotations

import math

G = 9.80665  # m/s^2 per g (standard gravity, CGPM 1901)

#: Acceleration units as files write them -> factor to m/s^2.
ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "ms^-2": 1.0, "ms-2": 1.0,
               "m s^-2": 1.0, "m s-2": 1.0, "m/s/s": 1.0, "mm/s^2": 1e-3, "mm/s2": 1e-3,
               "mm/s²": 1e-3, "g": G, "mg": 1e-3 * G, "in/s^2": 0.0254, "in/s2": 0.0254}
#: Time units -> factor to s.
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}


def accel_factor(unit: str) -> float:
    """The factor from ``unit`` to m/s^2, or NaN for a unit that is no acceleration (V,
    counts: ``--calibration`` converts those)."""
    u = unit.strip().lower()
    return ACCEL_UNITS.get(u, ACCEL_UNITS.get(u.replace(" ", ""), math.nan))


def conversion(unit: str | None, factor: float, *, calibrated: bool = False) -> str:
    """How a channel was converted to m/s^2, in words for the provenance."""
    if calibrated:
        return f"{unit or 'file units'} -> m/s^2 x {factor:.10g} (--calibration)"
    if unit is None:
        return "no unit stated: read as m/s^2"
    if factor == 1.0:
        return "m/s^2"
    return f"{unit} -> m/s^2 x {factor:.10g}"

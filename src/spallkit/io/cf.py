"""CF names and units of spallkit's variables, from the units in their names.

Every spallkit key carries its unit in its name (``k_xx_N_per_m``, ``peak_ax_hz``):
:data:`SUFFIX_UNITS` is the one table of those suffixes, from which :func:`units_of` gives a
variable's ``units`` and :func:`long_name_of` a readable ``long_name`` without them.
:func:`cf_attributes` puts both conventions of CF-1.10 on a dataset.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # xarray costs ~0.25 s to import; only datasets need it
    import xarray as xr

#: The unit suffixes of spallkit's names and their units (CF/UDUNITS spelling), a longer
#: suffix before any shorter one it ends with (``_N_per_m`` before ``_m``).
SUFFIX_UNITS = (
    ("_Ns_per_m", "N s/m"), ("_N_per_m", "N/m"), ("_m_per_s2", "m/s^2"), ("_m_per_s", "m/s"),
    ("_hz", "Hz"), ("_Hz", "Hz"), ("_deg", "degree"), ("_rad", "rad"), ("_um", "um"),
    ("_mm", "mm"), ("_kg", "kg"), ("_percent", "%"), ("_N", "N"), ("_s", "s"), ("_m", "m"),
    ("_1", "1"),
)
#: names without a unit suffix that are numbers without dimension
_DIMENSIONLESS = ("zeta", "balls_in_defect", "ratio", "n_balls", "seed", "rtol", "steps",
                  "enabled")
# a unit suffix anywhere in a name, ended by ``_`` or the name's end (``k_N_per_m_mean``)
_UNIT_SUFFIX = re.compile("_(" + "|".join(re.escape(s[1:]) for s, _ in SUFFIX_UNITS)
                          + ")(?=_|$)")


def units_of(name: str) -> str | None:
    """Units of a case key or statistic from its name, or None if the name states none.

    >>> units_of("k_xx_N_per_m_mean"), units_of("extent_deg"), units_of("zeta_x")
    ('N/m', 'degree', None)
    >>> units_of("damping_ratio"), units_of("bearing.load_deflection_factor")
    ('1', 'N/m^1.5')
    """
    if name.endswith("load_deflection_factor"):
        return "N/m^1.5"
    base = name
    for stat in ("_min", "_max", "_mean"):
        base = base.removesuffix(stat)
    for suffix, units in SUFFIX_UNITS:
        if base.endswith(suffix):
            return units
    if base.endswith(_DIMENSIONLESS):
        return "1"
    return None


# --- CF conventions ------------------------------------------------------------------------

_RING = {"inner": "inner ring", "outer": "outer ring", "resonator": "resonator"}
_DIRECTION = {"x": "horizontal", "y": "vertical"}
_KNOWN = {
    "ax": "housing acceleration, horizontal (sensor)",
    "ay": "housing acceleration, vertical (sensor)",
    "time_s": "time",
    "ball": "ball index j",
    "cage_angle_rad": "cage angle",
    "Q_N": "contact load of ball j (dynamic)",
    "Q_static_N": "contact load of ball j (quasi-static)",
    "F_x_N": "horizontal contact force of ball j (dynamic)",
    "F_y_N": "vertical contact force of ball j (dynamic)",
    "F_x_static_N": "horizontal contact force of ball j (quasi-static)",
    "F_y_static_N": "vertical contact force of ball j (quasi-static)",
    "status": "point status",
    "message": "why a point failed",
}
_STATE = re.compile(r"^(v|a)?([xy])_(inner|outer|resonator)_")


def long_name_of(name: str) -> str:
    """A readable ``long_name`` for a spallkit variable name.

    >>> long_name_of("vy_outer_m_per_s"), long_name_of("k_yy_N_per_m_mean")
    ('outer ring vertical velocity', 'k yy mean')
    """
    if name in _KNOWN:
        return _KNOWN[name]
    m = _STATE.match(name)
    if m:
        what = {None: "displacement", "v": "velocity", "a": "acceleration"}[m[1]]
        return f"{_RING[m[3]]} {_DIRECTION[m[2]]} {what}"
    words = _UNIT_SUFFIX.sub("", name).replace(".", " ").replace("_", " ").strip()
    return words or name


def cf_attributes(ds: xr.Dataset) -> xr.Dataset:
    """A copy of ``ds`` with CF attributes: ``long_name`` on every variable that lacks one,
    ``standard_name``/``axis`` on time and ``Conventions`` (CF-1.10)."""
    ds = ds.copy()
    for name in [*ds.data_vars, *ds.coords]:
        attrs = ds[name].attrs
        if not attrs.get("long_name"):
            attrs["long_name"] = long_name_of(str(name))
        if ds[name].dtype.kind in "iu" and "units" not in attrs:
            attrs["units"] = "1"  # an index or a count (CF: dimensionless)
        if name == "time_s":
            attrs.setdefault("standard_name", "time")
            attrs.setdefault("axis", "T")
            attrs.setdefault("units", "s")
    ds.attrs.setdefault("Conventions", "CF-1.10")
    return ds

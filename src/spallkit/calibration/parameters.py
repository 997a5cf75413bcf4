"""The assembly parameters that calibration can fit, and what is known about them.

Each parameter is named by its case-file key (its table and key, units in the name) and is
fitted as a log scale factor of its nominal value: the uncertainty of a machine's masses,
stiffnesses and damping is relative ("within a factor of two"), and every one of them must
stay positive. The prior of a factor ``s = ln(value / nominal)`` is normal, by default with
90 % of its mass within a factor of two; a case file can narrow or widen it with a range
(``[calibration.priors] key = [low, high]``, a 90 % range) or fix the parameter
(``[calibration] fixed = [key, ...]``). The load is fixed unless it is given a prior
(``load_N``, the magnitude of the radial load; its direction stays).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from ..errors import CalibrationError
from ..model.params import Case
from .settings import DEFAULT_SETTINGS, CalibrationSettings

#: Case-file keys of the calibratable parameters (the contact damping under the name the
#: case gives it: a ratio or a constant).
CALIBRATABLE = ("load_deflection_factor", "inner_mass_kg", "outer_mass_kg",
                "support_stiffness_x_N_per_m", "support_stiffness_y_N_per_m",
                "support_damping_x_Ns_per_m", "support_damping_y_Ns_per_m",
                "contact_damping_ratio", "contact_damping_Ns_per_m", "load_N")

#: z of a two-sided 90 % normal interval: a "90 % range" spans +-1.645 sigma.
Z90 = 1.6448536269514722


@dataclass(frozen=True)
class Parameter:
    """A calibratable parameter: its case-file key, unit and access to a :class:`Case`."""

    key: str  # case-file key without its table, e.g. "outer_mass_kg"
    table: str  # case-file table, e.g. "assembly"
    unit: str
    get: Callable[[Case], float]
    put: Callable[[Case, float], Case]
    fitted_by_default: bool = True

    @property
    def name(self) -> str:
        return f"{self.table}.{self.key}"


def _assembly(key: str) -> tuple[Callable, Callable]:
    return (lambda c: getattr(c.assembly, key),
            lambda c, v: replace(c, assembly=replace(c.assembly, **{key: v})))


def _load_get(c: Case) -> float:
    return math.hypot(c.operating.load_x_N, c.operating.load_y_N)


def _load_put(c: Case, v: float) -> Case:
    f = v / _load_get(c)
    op = replace(c.operating, load_x_N=c.operating.load_x_N * f,
                 load_y_N=c.operating.load_y_N * f)
    return replace(c, operating=op)


def _damping_param(case: Case) -> Parameter:
    """The contact damping as the case gives it: a ratio or a constant (Eq. 20)."""
    if case.damping.ratio is not None:
        return Parameter("contact_damping_ratio", "damping", "1",
                         lambda c: c.damping.ratio,
                         lambda c, v: replace(c, damping=replace(c.damping, ratio=v)))
    return Parameter("contact_damping_Ns_per_m", "damping", "N s/m",
                     lambda c: c.damping.constant_Ns_per_m,
                     lambda c, v: replace(c, damping=replace(c.damping, constant_Ns_per_m=v)))


def parameters_of(case: Case) -> tuple[Parameter, ...]:
    """Every calibratable parameter of a case, in a fixed order."""
    out = [Parameter("load_deflection_factor", "bearing", "N/m^1.5",
                     lambda c: c.bearing.load_deflection_factor,
                     lambda c, v: replace(c, bearing=replace(c.bearing,
                                                             load_deflection_factor=v)))]
    for key, unit in (("inner_mass_kg", "kg"), ("outer_mass_kg", "kg"),
                      ("support_stiffness_x_N_per_m", "N/m"),
                      ("support_stiffness_y_N_per_m", "N/m"),
                      ("support_damping_x_Ns_per_m", "N s/m"),
                      ("support_damping_y_Ns_per_m", "N s/m")):
        out.append(Parameter(key, "assembly", unit, *_assembly(key)))
    out.append(_damping_param(case))
    out.append(Parameter("load_N", "operating", "N", _load_get, _load_put,
                         fitted_by_default=False))
    return tuple(out)


@dataclass(frozen=True)
class Prior:
    """Normal prior of a parameter's log scale factor ``ln(value / nominal)``."""

    mean: float
    sigma: float

    @classmethod
    def default(cls, settings: CalibrationSettings = DEFAULT_SETTINGS) -> Prior:
        """90 % within ``settings.prior_factor`` of the nominal value."""
        return cls(0.0, math.log(settings.prior_factor) / Z90)

    @classmethod
    def from_range(cls, key: str, nominal: float, low: float, high: float) -> Prior:
        """The prior whose 90 % range is ``[low, high]`` (same unit as the key)."""
        if not (0 < low < high and math.isfinite(high)):
            raise CalibrationError(f"[calibration.priors] {key} = [{low}, {high}]: give a "
                                   "positive range [low, high] with low < high")
        lo, hi = math.log(low / nominal), math.log(high / nominal)
        return cls(0.5 * (lo + hi), (hi - lo) / (2 * Z90))


@dataclass(frozen=True)
class FitPlan:
    """Which parameters are fitted, with their priors, and which are held fixed."""

    parameters: tuple[Parameter, ...]
    free: tuple[bool, ...]
    priors: tuple[Prior, ...]
    nominal: tuple[float, ...]

    @property
    def free_parameters(self) -> list[Parameter]:
        return [p for p, f in zip(self.parameters, self.free, strict=True) if f]

    def common_scale(self) -> tuple[list[float], bool]:
        """The direction of the free log factors along which every mode frequency and
        damping ratio stays as it is, and whether a fixed parameter pins it.

        Every mass, stiffness and dashpot times ``lambda``, the load-deflection factor
        times ``lambda^(3/2)`` (at a given load, a Hertzian contact's stiffness goes as
        ``K^(2/3)``: Eqs. 8 and 17), and the contact damping ratio and the load unchanged,
        leave every ``k / m`` and ``c / sqrt(k m)`` as they are (exactly without a radial
        clearance, which adds a length of its own): records fix the ratios, not this
        common scale.
        ``(weights, pinned)``: the log factor of each free parameter moves by
        ``weight * ln(lambda)``; ``pinned`` where a fixed mass or stiffness (a weighed
        ring, say) sets the scale.
        """
        def weight(p: Parameter) -> float:
            return (1.5 if p.key == "load_deflection_factor" else
                    0.0 if p.key in ("load_N", "contact_damping_ratio") else 1.0)

        # a fixed dashpot would pin it only through the damping ratios, which records
        # barely inform: only a fixed mass or stiffness counts
        pinned = any(weight(p) and nom and "damping" not in p.key for p, nom, f in
                     zip(self.parameters, self.nominal, self.free, strict=True) if not f)
        return [weight(p) for p in self.free_parameters], pinned


def plan_fit(case: Case, *, fixed: Sequence[str] = (),
             priors: Mapping[str, Sequence[float]] | None = None,
             settings: CalibrationSettings = DEFAULT_SETTINGS) -> FitPlan:
    """What to fit: every parameter except the ``fixed`` ones and the load, which is fitted
    only when it has a prior. Keys are case-file keys (``outer_mass_kg``, ``load_N``);
    unknown keys are refused with the list of the known ones."""
    params = parameters_of(case)
    names = {p.key: p for p in params}
    priors = dict(priors or {})
    for key in [*fixed, *priors]:
        if key not in names:
            raise CalibrationError(f"[calibration] unknown parameter '{key}'; calibratable: "
                                   + ", ".join(names))
    both = set(fixed) & set(priors)
    if both:
        raise CalibrationError(f"[calibration] {', '.join(sorted(both))}: either fixed or "
                               "given a prior, not both")
    free, pri, nominal = [], [], []
    for p in params:
        value = p.get(case)
        nominal.append(value)
        if p.key in priors:
            rng = priors[p.key]
            if len(rng) != 2:
                raise CalibrationError(f"[calibration.priors] {p.key}: give [low, high]")
            pri.append(Prior.from_range(p.key, value, float(rng[0]), float(rng[1])))
            free.append(True)
        else:
            pri.append(Prior.default(settings))
            free.append(p.fitted_by_default and p.key not in fixed and value > 0)
    return FitPlan(params, tuple(free), tuple(pri), tuple(nominal))


def apply_factors(case: Case, plan: FitPlan, log_factors: Sequence[float]) -> Case:
    """The case with each free parameter at ``nominal * exp(factor)``."""
    out = case
    for p, nom, s in zip(plan.free_parameters,
                         [n for n, f in zip(plan.nominal, plan.free, strict=True) if f],
                         log_factors, strict=True):
        out = p.put(out, nom * math.exp(float(s)))
    return out

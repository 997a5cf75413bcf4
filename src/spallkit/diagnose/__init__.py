"""Which part of a bearing is failing, at what speed: fault frequencies, bands, evidence
and the verdict, on the bearing-free :mod:`spallkit.signal` layer.

- :func:`diagnose` runs the whole procedure on one record (:mod:`.procedure`);
- :func:`fault_bands` and :func:`fault_orders` give the defect frequencies (:mod:`.bands`);
- :class:`DiagnosisResult` holds the verdict, the evidence and what its plots need.

``spallkit.diagnose`` is both this package and, called, its :func:`diagnose`:
``spallkit.diagnose(signal, geometry, shaft_speed_hz=25.0)``, however it was imported.
"""

import sys
import types

from ..model.bearing import BearingGeometry
from .bands import FAMILIES, PART, FaultBands, FaultOrders, fault_bands, fault_orders
from .evidence import FamilyEvidence, Line
from .procedure import diagnose
from .result import FAULTS, DiagnosisResult
from .settings import DEFAULT_SETTINGS, DiagnoseSettings

__all__ = [
    "DEFAULT_SETTINGS", "FAMILIES", "FAULTS", "PART", "BearingGeometry", "DiagnoseSettings",
    "DiagnosisResult", "FamilyEvidence", "FaultBands", "FaultOrders", "Line", "diagnose",
    "fault_bands", "fault_orders",
]


class _CallablePackage(types.ModuleType):
    """The package, callable as :func:`diagnose` (``spallkit.diagnose`` names both: the
    import system binds the package to that attribute whenever it is first imported)."""

    def __call__(self, *args, **kwargs) -> DiagnosisResult:
        return diagnose(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage

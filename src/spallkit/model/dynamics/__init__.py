"""Nonlinear time-domain simulation of the defective bearing (paper Section 2.5, Eqs. 9-14).

:func:`simulate` integrates one case; :func:`simulate_batch` integrates many (different
extents, loads or speeds) in one call. The compiled right-hand side and integrator live in
:mod:`spallkit.model._numba.kernels`; :mod:`spallkit.model.dynamics.equations` is their
plain-numpy twin.
"""

from .simulate import SimulationResult, simulate, simulate_batch
from .system import DynamicSystem, build_system

__all__ = ["DynamicSystem", "SimulationResult", "build_system", "simulate", "simulate_batch"]

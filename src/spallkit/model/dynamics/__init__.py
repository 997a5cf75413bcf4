"""Nonlinear time-domain simulation of the defective bearing (paper Section 2.5, Eqs. 9-14).

:func:`simulate` integrates one case; :func:`simulate_batch` integrates many (different
extents, loads or speeds) in one call; :func:`simulate_segments` delivers one long record
in pieces, for writing it to a file as it is computed. :func:`build_system` packs a case
for the compiled kernels and :func:`initial_state` gives the quasi-static start.

The right-hand side of Eq. (9) exists twice: :func:`equations_of_motion` (plain numpy,
straight from the paper) and :func:`compiled_equations_of_motion` (the numba kernel of
:mod:`spallkit.model._numba.motion`); the tests hold them equal. :func:`integrate_dop853`
is the compiled Dormand-Prince 8(5,3) integrator with event location that :func:`simulate`
uses (:mod:`spallkit.model._numba.dop853`), for callers that drive the integrator
directly; it reports one of the ``STATUS_*`` codes.
"""

from .._numba.dop853 import (
    STATUS_DIVERGED,
    STATUS_MAX_STEPS,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_STEP_UNDERFLOW,
    integrate_dop853,
)
from .equations import compiled_equations_of_motion, equations_of_motion
from .simulate import SimulationResult, simulate, simulate_batch, simulate_segments
from .system import DynamicSystem, build_system, initial_state

__all__ = [
    "STATUS_DIVERGED",
    "STATUS_MAX_STEPS",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_STEP_UNDERFLOW",
    "DynamicSystem",
    "SimulationResult",
    "build_system",
    "compiled_equations_of_motion",
    "equations_of_motion",
    "initial_state",
    "integrate_dop853",
    "simulate",
    "simulate_batch",
    "simulate_segments",
]

"""Reference integration with ``scipy.integrate.solve_ivp`` on the plain-numpy equations.

Slow by design (an interpreted right-hand side, ~20 us per call): it exists to validate the
compiled integrator and to serve as the benchmarks' baseline.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..params import Case
from .equations import equations_of_motion
from .system import build_system, initial_state


def reference_accelerations(
    case: Case,
    *,
    duration_s: float,
    sample_rate_hz: float,
    method: str = "DOP853",
    rtol: float = 1e-10,
    atol: float = 1e-16,
    max_step: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Return ``(t, sensor_acceleration (n, 2), rhs_evaluations)`` from ``solve_ivp``."""
    system = build_system(case, duration_s=duration_s)
    y0 = initial_state(system)
    n = int(np.ceil(duration_s * sample_rate_hz - 1e-9))
    t_out = np.arange(n) / sample_rate_hz

    def rhs(t, y):
        return equations_of_motion(t, y, system)[0]

    sol = solve_ivp(rhs, (0.0, t_out[-1]), y0, method=method, t_eval=t_out, rtol=rtol,
                    atol=atol, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    half = system.n_state // 2
    cols = [half + 4, half + 5] if case.resonator is not None else [half + 2, half + 3]
    acc = np.array([rhs(t, y)[cols] for t, y in zip(sol.t, sol.y.T, strict=True)])
    return sol.t, acc, int(sol.nfev)

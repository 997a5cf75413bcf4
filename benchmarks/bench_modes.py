"""Benchmark: load distribution, K_b and rigid-body modes at 360 cage angles (issue: core model).

spallkit's vectorised path (compiled Newton, stacked eigenvalues) against a plain baseline
that calls ``scipy.optimize.fsolve`` and ``scipy.linalg.eig`` once per cage angle, in the
same run and on one core. Prints both times, their ratio and the largest difference in the
mode frequencies.

Run from the repository root:
    python -m benchmarks.bench_modes
"""

from __future__ import annotations

import argparse
import math

from benchmarks._common import best_of, pin_one_core

pin_one_core()

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
import scipy.optimize  # noqa: E402

from spallkit.casefile import paper_case  # noqa: E402
from spallkit.model.bearing import ball_angles  # noqa: E402
from spallkit.model.defect import SquareDefect, depth_profile  # noqa: E402
from spallkit.model.modes import (  # noqa: E402
    linearised_damping,
    linearised_stiffness,
    mass_matrix,
    modal_analysis,
)
from spallkit.model.stiffness import contact_damping_constant  # noqa: E402


def baseline(case, phi_c, c_contact):
    """Per-angle fsolve + eig: what a straightforward implementation does."""
    b, op = case.bearing, case.operating
    K = b.load_deflection_factor
    m = mass_matrix(case.assembly)
    freqs = np.empty((phi_c.size, 4))
    guess = np.array([0.0, -1e-5])
    for i, pc in enumerate(phi_c):
        phi = ball_angles(b, pc)
        gap = b.clearance_m + depth_profile(case.defect, b, phi, pc)
        c, s = np.cos(phi), np.sin(phi)

        def residual(q, c=c, s=s, gap=gap):
            d = np.maximum(q[0] * c + q[1] * s - gap, 0.0)
            Q = K * d**1.5
            return [np.sum(Q * c) - op.load_x_N, np.sum(Q * s) - op.load_y_N]

        q = scipy.optimize.fsolve(residual, guess, xtol=1e-13)
        guess = q
        k = 1.5 * K * np.sqrt(np.maximum(q[0] * c + q[1] * s - gap, 0.0))
        kb = np.array([[np.sum(k * c * c), np.sum(k * c * s)], [np.sum(k * c * s),
                                                                np.sum(k * s * s)]])
        cb = c_contact * np.array([[np.sum(c * c), np.sum(c * s)], [np.sum(c * s),
                                                                    np.sum(s * s)]])
        kk = linearised_stiffness(kb[None], case.assembly)[0]
        cc = linearised_damping(cb[None], case.assembly)[0]
        z = np.zeros((4, 4))
        lam = scipy.linalg.eig(np.block([[z, -kk], [m, z]]), np.block([[m, cc], [z, m]]),
                               right=False)
        freqs[i] = np.sort(np.abs(lam[lam.imag > 0]))[:4] / (2 * math.pi)
    return freqs


def main() -> None:
    # no options; --help says what the benchmark does instead of running it
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    case = paper_case()
    case60 = case.with_defect(SquareDefect(math.radians(60.0), 50e-6, math.radians(270.0)))
    phi_c = np.linspace(0.0, 2 * math.pi / 9, 360, endpoint=False)
    print("modes benchmark: paper case, 360 cage angles, one core")
    for label, c in (("20 deg", case), ("60 deg", case60)):
        modal_analysis(c, cage_angle_rad=phi_c)  # warm-up: numba compile/cache load
        t_fast = best_of(lambda c=c: modal_analysis(c, cage_angle_rad=phi_c), repeat=30)
        c_contact = contact_damping_constant(c.bearing, c.damping, load_x_N=0.0,
                                             load_y_N=-400.0)
        t_base = best_of(lambda c=c, cc=c_contact: baseline(c, phi_c, cc), repeat=3)
        fast = np.sort(modal_analysis(c, cage_angle_rad=phi_c).natural_frequency_hz, 1)
        err = np.max(np.abs(fast - baseline(c, phi_c, c_contact)) / fast)
        print(f"  {label}: spallkit {t_fast * 1e3:7.2f} ms   fsolve+eig loop "
              f"{t_base * 1e3:8.1f} ms   ratio {t_base / t_fast:6.1f}x   "
              f"max rel. frequency difference {err:.1e}   target < 5 ms: "
              f"{'met' if t_fast < 5e-3 else 'MISSED'}")


if __name__ == "__main__":
    main()

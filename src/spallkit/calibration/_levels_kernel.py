"""The compiled model spectrum of the transfer-path fit
(:func:`spallkit.calibration.transfer.fit_transfer_path`), beside its numpy twin
``transfer._through_path_numpy`` (tested equal to 1e-12).

The fit evaluates ``a |T(f)|^2 S(f) + b`` tens of thousands of times (every column of every
forward-difference Jacobian): in numpy a call is ~20 array passes and a call to
``scipy.optimize.nnls``, ~0.3 ms for two channels; here it is one pass over the lines.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def through_path(omega, s, inv_p, modes):
    """``max(a |T|^2 s + b, 1e-300)`` with ``(a, b) >= 0`` the non-negative least-squares
    levels of ``sum((a |T|^2 s + b) / p - 1)^2`` (``inv_p = 1 / p``).

    ``omega`` (rad/s) and ``s``, ``inv_p`` are ``(n,)``; ``modes`` is ``(k, 3)`` rows of
    (frequency_hz, damping ratio, gain), summed in the given order onto a direct term of 1
    (:class:`spallkit.model.transfer.TransferPath`). With two unknowns the non-negative
    least squares is solved exactly: the unconstrained normal equations where both levels
    come out non-negative, else the better of the two one-level fits (the optimum of a
    convex quadratic on the quadrant lies on a face where it is not inside; Lawson and
    Hanson, *Solving Least Squares Problems*, 1974, ch. 23).
    """
    n = omega.size
    u = np.empty(n)
    for i in range(n):
        w = omega[i]
        hr = 1.0
        hi = 0.0
        for k in range(modes.shape[0]):
            wk = 2 * math.pi * modes[k, 0]
            re = wk * wk - w * w
            im = 2 * modes[k, 1] * wk * w
            c = modes[k, 2] * wk * wk / (re * re + im * im)
            hr += c * re
            hi -= c * im
        u[i] = (hr * hr + hi * hi) * s[i]
    suu = 0.0
    suv = 0.0
    svv = 0.0
    su = 0.0
    sv = 0.0
    for i in range(n):
        a = u[i] * inv_p[i]
        b = inv_p[i]
        suu += a * a
        suv += a * b
        svv += b * b
        su += a
        sv += b
    det = suu * svv - suv * suv
    lev_a = -1.0
    lev_b = -1.0
    if det > 1e-12 * suu * svv:
        lev_a = (svv * su - suv * sv) / det
        lev_b = (suu * sv - suv * su) / det
    if lev_a < 0 or lev_b < 0:
        a1 = max(su / suu, 0.0) if suu > 0 else 0.0
        b1 = max(sv / svv, 0.0) if svv > 0 else 0.0
        # the residuals sum((level x - 1)^2) of the two faces, less their common n
        if a1 * a1 * suu - 2 * a1 * su <= b1 * b1 * svv - 2 * b1 * sv:
            lev_a, lev_b = a1, 0.0
        else:
            lev_a, lev_b = 0.0, b1
    out = np.empty(n)
    for i in range(n):
        out[i] = max(lev_a * u[i] + lev_b, 1e-300)
    return out

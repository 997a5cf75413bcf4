"""Averages over a cycle and peaks of sampled sequences: synchronous averaging against a
tracked cycle count, circular smoothing, and the sub-sample vertex of three samples."""

from __future__ import annotations

import numpy as np


def synchronous_average(x: np.ndarray, cycles: np.ndarray, bins: int) -> np.ndarray:
    """Mean of ``x`` against cycle phase (angular resampling by binning).

    ``cycles`` is the tracked cycle count at each sample (fractional); the result has
    ``bins`` values over one cycle, phase 0 to 1."""
    frac = np.mod(cycles, 1.0)
    idx = np.minimum((frac * bins).astype(int), bins - 1)
    total = np.bincount(idx, weights=x, minlength=bins)
    count = np.bincount(idx, minlength=bins)
    return total / np.maximum(count, 1)



def circular_smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Hann-weighted moving average of a periodic sequence over ``width`` samples."""
    if width <= 1:
        return x
    k = np.hanning(width + 2)[1:-1]
    k /= k.sum()
    pad = np.concatenate([x[-width:], x, x[:width]])
    return np.convolve(pad, k, mode="same")[width:-width]



def parabolic_vertex(x, y) -> tuple[float, float]:
    """Vertex of the parabola through three points: ``(x_vertex, curvature)``.

    ``curvature`` is the second derivative: negative at a maximum, positive at a minimum;
    callers refuse the vertex when it has the wrong sign (or is zero, when ``x_vertex`` is
    NaN). The points need not be evenly spaced (Lagrange form).

    Examples
    --------
    >>> parabolic_vertex([0.0, 1.0, 2.0], [1.0, 0.0, 1.0])
    (1.0, 2.0)
    >>> xv, c = parabolic_vertex([-1.0, 0.0, 1.0], [0.0, 1.0, 0.5])  # a peak
    >>> round(xv, 4), c < 0
    (0.1667, True)
    """
    x0, x1, x2 = (float(v) for v in x)
    y0, y1, y2 = (float(v) for v in y)
    d01, d02, d12 = x0 - x1, x0 - x2, x1 - x2
    a = (y0 / (d01 * d02) - y1 / (d01 * d12) + y2 / (d02 * d12))
    b = (-y0 * (x1 + x2) / (d01 * d02) + y1 * (x0 + x2) / (d01 * d12)
         - y2 * (x0 + x1) / (d02 * d12))
    if a == 0.0:
        return float("nan"), 0.0
    return -b / (2.0 * a), 2.0 * a



def circular_peak(y: np.ndarray, i: int) -> float:
    """Sub-sample position of a maximum at index ``i`` of a periodic sequence, from the
    parabola through it and its neighbours (``i`` itself where they are not concave)."""
    n = y.size
    xv, curv = parabolic_vertex((-1.0, 0.0, 1.0), (y[(i - 1) % n], y[i], y[(i + 1) % n]))
    return i + xv if curv < 0 else float(i)

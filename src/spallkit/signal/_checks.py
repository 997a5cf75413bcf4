"""The signal layer's checks of its inputs at the boundary: one wording for every function."""

from __future__ import annotations

import numpy as np


def finite_samples(x: np.ndarray) -> None:
    """Refuse samples that are NaN or infinite (ValueError)."""
    if not np.all(np.isfinite(x)):
        raise ValueError("the signal holds NaN or infinite samples: drop or fill them first")


def one_signal(x, name: str) -> np.ndarray:
    """``x`` as a 1-D float array of finite samples, or a ValueError naming ``name``."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{name} takes a 1-D signal, got shape {x.shape}")
    finite_samples(x)
    return x

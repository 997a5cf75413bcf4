"""The compiled model spectrum of the transfer-path fit against its numpy twin, the
model's own ``TransferPath.power`` and scipy's non-negative least squares."""

import numpy as np
import pytest
from scipy.optimize import nnls

from spallkit.calibration._levels_kernel import through_path
from spallkit.calibration.transfer import _through_path_numpy
from spallkit.model.transfer import TransferPath


def _problem(rng, n_modes, kind):
    n = int(rng.integers(16, 1500))
    f = np.sort(rng.uniform(100.0, 12000.0, n))
    modes = np.column_stack([rng.uniform(500.0, 10000.0, n_modes),
                             rng.uniform(0.002, 0.2, n_modes),
                             rng.uniform(0.01, 100.0, n_modes)])
    modes = modes[np.argsort(modes[:, 0])]
    s = np.exp(rng.normal(0.0, 3.0, n))
    noise = np.exp(rng.normal(0.0, 0.5, n))
    path = TransferPath(*(tuple(modes[:, j]) for j in range(3))).power(f)
    if kind == "both":  # both levels inside the quadrant
        p = noise * (2.0 * path * s + 1e-3 * np.median(path * s))
    elif kind == "no floor":  # the floor's level at its bound 0
        p = noise * path * s * np.linspace(1.0, 0.1, n)
    else:  # unrelated to the model: its level at 0, the floor alone
        p = noise * (path * s)[::-1]
    return f, s, p, modes, path


@pytest.mark.parametrize("kind", ["both", "no floor", "floor only"])
@pytest.mark.parametrize("n_modes", [0, 1, 4])
def test_kernel_matches_its_twin_the_model_and_scipy_nnls(kind, n_modes):
    rng = np.random.default_rng([n_modes, len(kind)])
    for _ in range(20):
        f, s, p, modes, path = _problem(rng, n_modes, kind)
        omega = 2 * np.pi * f
        compiled = through_path(omega, s, 1.0 / p, modes)
        twin = _through_path_numpy(omega, s, 1.0 / p, modes)
        # the reference: the model's path and scipy's NNLS on the same weighted design
        w = 1.0 / p
        design = np.column_stack([s * path * w, w])
        coef, _ = nnls(design, np.ones_like(p))
        reference = np.maximum(design @ coef / w, 1e-300)
        # sums of ~1000 terms in another order, and a closed-form 2x2 solve: 1e-12
        np.testing.assert_allclose(compiled, twin, rtol=1e-12)
        np.testing.assert_allclose(compiled, reference, rtol=1e-10)


def test_floor_only_case_puts_the_model_level_at_zero():
    rng = np.random.default_rng(7)
    f, s, p, modes, _ = _problem(rng, 2, "floor only")
    out = through_path(2 * np.pi * f, s, 1.0 / p, modes)
    # a constant: the floor b alone, the least-squares level of 1 / p against 1
    b = np.sum(1.0 / p) / np.sum(1.0 / p ** 2)
    np.testing.assert_allclose(out, b, rtol=1e-12)


def _levels_fit(omega, s, p):
    return through_path(omega, s, 1.0 / p, np.zeros((0, 3)))


def test_boundary_cases_are_the_exact_nonnegative_optimum():
    """Deterministic faces of the quadrant: a spectrum growing faster than the model (the
    floor's level at 0, as scipy's NNLS also says), a model of zeros (the floor alone) and
    a flat model (both columns collinear: one constant)."""
    f = np.linspace(500.0, 8000.0, 400)
    omega = 2 * np.pi * f
    s = np.exp(np.linspace(0.0, 6.0, f.size))
    p = s ** 1.2  # the unconstrained floor would be negative
    w = 1.0 / p
    coef, _ = nnls(np.column_stack([s * w, w]), np.ones_like(p))
    assert coef[1] == 0.0 and coef[0] > 0
    a = np.sum(s / p) / np.sum((s / p) ** 2)
    np.testing.assert_allclose(_levels_fit(omega, s, p), a * s, rtol=1e-12)
    b = np.sum(1.0 / p) / np.sum(1.0 / p ** 2)  # the floor's least-squares level
    np.testing.assert_allclose(_levels_fit(omega, np.zeros_like(s), p), b, rtol=1e-12)
    np.testing.assert_allclose(_levels_fit(omega, np.full_like(s, 3.0), p), b, rtol=1e-9)

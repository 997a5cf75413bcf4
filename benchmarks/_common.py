"""Helpers shared by the benchmark scripts: one-core setup and robust timing."""

from __future__ import annotations

import os
import statistics
import time


def pin_one_core() -> None:
    """Make numpy/BLAS/numba use one thread, so ratios are per core. Call before importing
    numpy (the scripts do)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass


def best_of(fn, *, repeat: int, number: int = 1, clock=time.perf_counter) -> float:
    """Median time of ``repeat`` runs of ``number`` calls, per call, in seconds.

    The median is used rather than the minimum so that one lucky run on a noisy machine
    does not flatter the result. ``clock`` is wall time by default; ``time.process_time``
    (this process's CPU time) is steadier for single-threaded work on a shared machine.
    """
    times = []
    for _ in range(repeat):
        t0 = clock()
        for _ in range(number):
            fn()
        times.append((clock() - t0) / number)
    return statistics.median(times)


# The estimator benchmarks' records are simulated with the other reading of the contact
# dashpot of Eq. (9) (ring velocities only) and a tighter tolerance than the estimator's
# own synthesis, so that the estimator is not graded on its own simulator's quirks.
RECORD_DAMPING_RATE = "relative"
RECORD_RTOL = 1e-7


def add_white_noise(rng, a, snr_db: float) -> None:
    """Add white noise to each column of ``a`` (shape ``(n, channels)``, in place) at
    ``snr_db`` below that column's standard deviation."""
    for ch in range(a.shape[1]):
        a[:, ch] += rng.normal(0.0, a[:, ch].std() / 10 ** (snr_db / 20), len(a))


def estimator_settings(assignments: list[str]):
    """``spallkit.estimator.settings.DEFAULT_SETTINGS`` with ``field=value`` changes
    (values parsed as Python literals; ``true``/``false`` as booleans), for ``--set``."""
    import ast
    from dataclasses import replace

    from spallkit.estimator.settings import DEFAULT_SETTINGS

    changes = {}
    for item in assignments:
        name, _, text = item.partition("=")
        if not hasattr(DEFAULT_SETTINGS, name):
            raise SystemExit(f"--set {item}: EstimatorSettings has no field {name!r}")
        low = text.strip().lower()
        changes[name] = {"true": True, "false": False}.get(low) if low in (
            "true", "false") else ast.literal_eval(text)
    return replace(DEFAULT_SETTINGS, **changes)


def called_race(res) -> str | None:
    """The race an estimate names: ``res.race`` where the estimator states it, else its
    diagnosis' fault type (``"inner race"`` -> ``"inner"``, ``"outer race"`` -> ``"outer"``;
    "ball", "cage", "none" as they are), else None."""
    race = getattr(res, "race", None)
    if race is not None:
        return race
    kind = (res.fault or {}).get("type")
    return {"outer race": "outer", "inner race": "inner"}.get(kind, kind)


def draw_housing(rng):
    """A housing the case lacks: 1 to 4 modes, 0.5-10 kHz (log-uniform), damping ratio
    0.01-0.04, gains 0.3-3 (log-uniform), direct term 1 (``bench_transfer`` and
    ``bench_inner --housing``)."""
    import math

    import numpy as np

    from spallkit.model.transfer import TransferPath

    n = int(rng.integers(1, 5))
    f = np.sort(np.exp(rng.uniform(math.log(500.0), math.log(10000.0), n)))
    z = rng.uniform(0.01, 0.04, n)
    g = np.exp(rng.uniform(math.log(0.3), math.log(3.0), n))
    return TransferPath(tuple(map(float, f)), tuple(map(float, z)), tuple(map(float, g)))

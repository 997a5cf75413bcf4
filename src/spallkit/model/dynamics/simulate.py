"""Time integration of Eq. (9): one entry point for one case, one for a batch."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ...errors import SimulationError, SpallkitError
from .._numba import dop853 as dp
from ..bearing import ball_angles
from ..contact import reference_deflection
from ..params import Case
from ..quasistatic import load_distribution
from .system import DynamicSystem, build_system, initial_state

if TYPE_CHECKING:  # xarray costs a quarter of a second: imported where used
    import xarray as xr

#: simulated time (s) between restarts of the compiled integrator: the granularity of
#: progress reports and interrupts
CHUNK_S = 0.05

#: the default step limit allows this many steps per simulated second (about ten times
#: what the paper's case takes, ~2e4 a second) and never fewer than :data:`MIN_STEP_LIMIT`:
#: a guard against an integrator that creeps, which must not end a long record that is fine
STEP_LIMIT_PER_S = 200_000
MIN_STEP_LIMIT = 20_000_000


def step_limit(system: DynamicSystem, duration_s: float, max_steps: int | None = None) -> int:
    """The step limit of a record of ``duration_s`` seconds, checked before integrating.

    ``max_steps = None`` gives the default, which grows with the record:
    ``STEP_LIMIT_PER_S`` steps per simulated second, and at least ten times the fewest
    steps the step bound allows (``duration_s / system.max_step_s()``), and at least
    ``MIN_STEP_LIMIT``. A given ``max_steps`` below that fewest number cannot finish the
    record and is refused at once, not after integrating up to it.

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> system = build_system(paper_case(), duration_s=3600.0)
    >>> step_limit(system, 3600.0) >= 3600 * STEP_LIMIT_PER_S
    True
    """
    fewest = math.ceil(duration_s / system.max_step_s())
    if max_steps is None:
        return max(MIN_STEP_LIMIT, math.ceil(duration_s * STEP_LIMIT_PER_S), 10 * fewest)
    if max_steps < fewest:
        raise SimulationError(f"max_steps = {max_steps} cannot cover {duration_s:g} s: the "
                              f"step bound ({system.max_step_s():.3g} s) needs at least "
                              f"{fewest} steps; raise max_steps or leave it at its default")
    return int(max_steps)

_CAUSES = {
    dp.STATUS_NONFINITE: "the state became non-finite (NaN or inf)",
    dp.STATUS_STEP_UNDERFLOW: "the step size fell below the floating-point resolution of t",
    dp.STATUS_MAX_STEPS: "the step limit was reached (the system is too stiff or diverging)",
    dp.STATUS_DIVERGED: "the rings moved apart by more than a ball radius (diverged)",
}


@dataclass(frozen=True)
class SimulationResult:
    """Raw arrays of one integration (``n`` output samples); see :meth:`to_xarray`."""

    system: DynamicSystem | None  # None when the case could not even be set up
    time_s: np.ndarray  # (n,)
    state: np.ndarray  # (n, 8 or 12) positions then velocities, layout of Eq. (10)
    acceleration: np.ndarray  # (n, 4 or 6)
    contact_force_N: np.ndarray  # (n, N_b) Q_j of Eq. (8)
    steps: int
    rejected_steps: int
    rhs_evaluations: int
    success: bool
    message: str
    wall_time_s: float
    sample_rate_hz: float = float("nan")  # of the output samples, Hz

    @property
    def sensor_acceleration(self) -> np.ndarray:
        """``(n, 2)`` housing accelerometer ``[ax, ay]``: the resonator if present, else the
        outer ring."""
        cols = [4, 5] if self.system.case.resonator is not None else [2, 3]
        return self.acceleration[:, cols]

    def to_xarray(self, *, static: bool = True) -> xr.Dataset:
        """Labelled dataset over ``time_s`` (and ``ball``), each variable with its units;
        with ``static`` (and success) also the quasi-static ``Q_j`` at each sample (Eq. 15)."""
        return _to_dataset(self, static=static)


def _tolerances(system: DynamicSystem, rtol: float) -> np.ndarray:
    """Absolute tolerances scaled to the physics: ``rtol`` times 1e-3 of the Hertz deflection
    of the most loaded ball for positions, and that times the bearing mode's angular
    frequency for velocities. The resonator's motion is measured relative to the outer
    ring (the integrator's error norm does so, it is what the sensor reads): it carries
    the same accelerations at its own frequency ``w_r``, so its displacement and velocity
    tolerances are the rings' times ``(w_ref / w_r)^2`` and ``w_ref / w_r``."""
    case = system.case
    f = math.hypot(case.operating.load_x_N, case.operating.load_y_N)
    d_ref = reference_deflection(f, case.bearing.n_balls, case.bearing.load_deflection_factor)
    k_ref = 1.5 * f / max(d_ref, 1e-12)
    m = case.assembly
    w_ref = math.sqrt(k_ref * (1.0 / m.inner_mass_kg + 1.0 / m.outer_mass_kg))
    pos = rtol * 1e-3 * d_ref
    # state layout of Eq. (10): ring positions, ring velocities, then the resonator's
    # positions and velocities
    atol = np.full(system.n_state, pos * w_ref)
    atol[0:4] = pos
    if case.resonator is not None:
        w_r = 2.0 * math.pi * case.resonator.frequency_hz
        atol[8:10] = pos * (w_ref / w_r) ** 2
        atol[10:12] = pos * w_ref * (w_ref / w_r)
    return atol


@dataclass
class _Progress:
    """Counters of an integration in chunks, and how it ended."""

    steps: int = 0
    rejected: int = 0
    nfev: int = 0
    status: int = dp.STATUS_OK
    t_status: float = 0.0
    last_state: np.ndarray | None = None


def _chunks(system: DynamicSystem, n: int, fs: float, rtol: float, max_steps: int,
            chunk_s: float, counters: _Progress, start: int = 0):
    """The integration of ``n`` samples at ``fs``, in chunks of about ``chunk_s``.

    Yields ``(i, t, state, acceleration, contact_force)`` for samples ``i, i + 1, ...`` of
    the record from sample ``start`` on. Each chunk restarts the integrator at the previous
    chunk's last sample with its step size and ball modes, so the samples do not depend on
    how the caller gathers the chunks (one array, or segments streamed to a file), nor on
    ``start``: samples before it are integrated over without output (no dense output
    there), with the same restarts. Stops early where the integration fails
    (``counters.status``)."""
    nb, ns = system.case.bearing.n_balls, system.n_state
    y0 = initial_state(system)
    atol = _tolerances(system, rtol)
    h, h_max = 1e-6, system.max_step_s()
    per_chunk = max(2, int(round(chunk_s * fs))) if n > 1 else n
    mode = np.full(2 * nb, -1.0)  # contact states and defect pieces, carried across chunks
    out_y = np.empty((per_chunk + 1, ns))
    out_acc = np.empty((per_chunk + 1, ns // 2))
    out_q = np.empty((per_chunk + 1, nb))
    counters.t_status = (n - 1) / fs
    i = 0
    y = y0
    while i < n:
        j = min(n, i + per_chunk)
        lo = max(i - 1, 0)  # chunks overlap by one sample: the restart point
        keep = max(i, start)  # the first sample this chunk yields
        if keep == i:
            t_out = np.arange(lo, j) / fs
            first = i - lo  # the overlap sample was yielded with the previous chunk
        else:  # the restart point, then the samples from keep (only the chunk's last one
            # where it yields none: the next restart point)
            t_out = np.concatenate(([lo / fs], np.arange(min(keep, j - 1), j) / fs))
            first = 1
        m = t_out.size
        stats = dp.integrate_dop853(system.par, y, y0, t_out, rtol, atol, h, h_max,
                                    max_steps - counters.steps, mode, out_y[:m], out_acc[:m],
                                    out_q[:m])
        counters.steps += int(stats[0])
        counters.rejected += int(stats[1])
        counters.nfev += int(stats[2])
        h = stats[5]
        if int(stats[3]) != dp.STATUS_OK:
            counters.status, counters.t_status = int(stats[3]), float(stats[4])
            done = max(first, min(m, int(np.searchsorted(t_out, counters.t_status))))
            if done > first and keep < j:
                yield (keep, t_out[first:done], out_y[first:done], out_acc[first:done],
                       out_q[first:done])
            counters.last_state = out_y[max(done - 1, 0), :4].copy()
            return
        if keep < j:
            yield keep, t_out[first:m], out_y[first:m], out_acc[first:m], out_q[first:m]
        y = out_y[m - 1].copy()
        counters.last_state = y[:4].copy()
        i = j


def _settings(case: Case, duration_s, sample_rate_hz, rtol) -> tuple[float, float, float, int]:
    """``(duration, rate, rtol, samples)``: the arguments, or the case's settings where
    they are None, checked. Output samples are ``t_k = k / rate < duration`` (the rounding
    guard keeps a duration of a whole number of samples from gaining one)."""
    sim = case.simulation
    duration = sim.duration_s if duration_s is None else float(duration_s)
    fs = sim.sample_rate_hz if sample_rate_hz is None else float(sample_rate_hz)
    tol = sim.rtol if rtol is None else float(rtol)
    if not (duration > 0 and fs > 0 and 1e-13 <= tol <= 1e-2):
        raise SimulationError("duration_s and sample_rate_hz must be > 0 and rtol in "
                              "[1e-13, 1e-2]")
    n = int(math.ceil(duration * fs - 1e-9))
    if n < 1:
        raise SimulationError(f"duration_s {duration:g} s at {fs:g} Hz gives no sample; "
                              f"give at least {1.0 / fs:.3g} s")
    return duration, fs, tol, n


def _message(counters: _Progress, t0: float, t1: float) -> tuple[bool, str]:
    if counters.status == dp.STATUS_OK:
        return True, f"integrated {t1 - t0:.6g} s in {counters.steps} steps"
    state = ("initial" if counters.last_state is None
             else ", ".join(f"{v:.3e}" for v in counters.last_state))
    return False, (f"simulation failed at t = {counters.t_status:.6g} s: "
                   f"{_CAUSES[counters.status]}; ring positions [x_i, y_i, x_o, y_o] = "
                   f"[{state}] m; check the stiffness, masses and load in the case file")


def _run(system: DynamicSystem, n: int, fs: float, rtol: float, max_steps: int,
         progress: Callable[[float], None] | None, chunk_s: float,
         start: int = 0) -> SimulationResult:
    t0 = time.perf_counter()
    nb, ns = system.case.bearing.n_balls, system.n_state
    t_out = np.arange(start, n) / fs
    kept = n - start
    out_y = np.empty((kept, ns))
    out_acc = np.empty((kept, ns // 2))
    out_q = np.empty((kept, nb))
    counters = _Progress()
    b = 0
    for i, t, y, acc, q in _chunks(system, n, fs, rtol, max_steps, chunk_s, counters,
                                   start):
        a, b = i - start, i - start + t.size
        out_y[a:b], out_acc[a:b], out_q[a:b] = y, acc, q
        if progress is not None:
            progress(float(t[-1]))
    for out in (out_y, out_acc, out_q):  # NaN where a failed integration did not reach
        out[b:] = np.nan
    ok, message = _message(counters, 0.0, (n - 1) / fs)
    return SimulationResult(system=system, time_s=t_out, state=out_y, acceleration=out_acc,
                            contact_force_N=out_q, steps=counters.steps,
                            rejected_steps=counters.rejected, rhs_evaluations=counters.nfev,
                            success=ok, message=message,
                            wall_time_s=time.perf_counter() - t0, sample_rate_hz=fs)


def simulate(
    case: Case,
    *,
    duration_s: float | None = None,
    sample_rate_hz: float | None = None,
    rtol: float | None = None,
    max_steps: int | None = None,
    progress: Callable[[float], None] | None = None,
    raise_on_failure: bool = True,
    start_s: float = 0.0,
) -> SimulationResult:
    """Integrate the nonlinear equations of motion (Eqs. 9 to 14) of one case.

    The record starts from the quasi-static solution at ``phi_c(0)``, at rest
    (:func:`~spallkit.model.dynamics.initial_state`, Section 4.1), and is integrated by the
    compiled adaptive Dormand-Prince 8(5,3) method with dense output, which steps exactly
    onto every contact change and defect edge (:mod:`spallkit.model._numba.dop853`). With
    ``case.operating.roughness_force_N > 0`` the rings are also pushed apart by the random
    roughness force of :mod:`spallkit.model.roughness`, drawn from ``case.operating.seed``.

    Parameters
    ----------
    case : Case
        Bearing, assembly, operating point, optional defect and resonator.
    duration_s, sample_rate_hz, rtol : float, optional
        Override ``case.simulation``: record length in s, output rate in Hz, relative
        tolerance in ``[1e-13, 1e-2]``. Output samples are at ``t_k = k / sample_rate_hz``,
        ``0 <= t_k < duration_s`` (dense output, not steps).
    max_steps : int, optional
        Limit on the integrator's steps over the whole record; default: one that grows
        with the record (:func:`step_limit`).
    progress : callable, optional
        Called with the simulated time reached (s), about every 50 ms of simulated time.
    raise_on_failure : bool
        Raise :class:`~spallkit.errors.SimulationError` (default) or return the partial
        result with ``success = False`` and a ``message``.
    start_s : float
        Keep only the samples at ``t_k >= start_s`` (``start_s`` from 0 up to the last
        sample's time ``(n - 1) / sample_rate_hz``): the
        integration still starts at ``t = 0``, and the samples are bit-identical to those
        of the whole record, but the part before is integrated without output, which costs
        less (a settling time that will be thrown away).

    Returns
    -------
    SimulationResult
        ``n = ceil(duration_s * sample_rate_hz)`` samples (with ``start_s``, those from
        it on, ``time_s`` from the start of the record): ``time_s (n,)`` in s, ``state
        (n, 8)`` in m and m/s (``(n, 12)`` with the resonator), ``acceleration (n, 4)``
        (``(n, 6)``) in m/s^2, ``contact_force_N (n, N_b)`` (``Q_j``, Eq. 8), and
        ``sensor_acceleration (n, 2)``; ``.to_xarray()`` gives the labelled dataset.

    Raises
    ------
    SimulationError
        For out-of-range settings, and when the integration fails and
        ``raise_on_failure`` is true.
    NoEquilibriumError
        When there is no quasi-static starting state (a defect too large for the load).

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> res = simulate(paper_case(), duration_s=0.05)  # 20 deg outer-race defect
    >>> res.success, res.sensor_acceleration.shape  # [ax, ay] at 32768 Hz
    (True, (1639, 2))
    >>> ds = res.to_xarray()
    >>> ds.ay.dims, ds.ay.attrs["units"], ds.Q_N.dims
    (('time_s',), 'm/s^2', ('time_s', 'ball'))
    """
    duration, fs, tol, n = _settings(case, duration_s, sample_rate_hz, rtol)
    start = int(math.ceil(start_s * fs - 1e-9))
    if not 0 <= start < n:
        raise SimulationError(f"start_s {start_s:g} s must lie between 0 and the last "
                              f"sample's time, {(n - 1) / fs:g} s")
    system = build_system(case, duration_s=duration)
    max_steps = step_limit(system, duration, max_steps)
    result = _run(system, n, fs, tol, max_steps, progress, chunk_s=CHUNK_S, start=start)
    if raise_on_failure and not result.success:
        raise SimulationError(result.message)
    return result


def simulate_segments(
    case: Case,
    *,
    segment_samples: int,
    duration_s: float | None = None,
    sample_rate_hz: float | None = None,
    rtol: float | None = None,
    max_steps: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> Iterator[SimulationResult]:
    """:func:`simulate`, delivered in consecutive pieces of ``segment_samples`` samples
    (the last one shorter), so that a record too long for memory can be written to a file
    as it is computed. The pieces joined are bit-identical to :func:`simulate`'s record.

    Each piece is a :class:`SimulationResult` of its own samples (``time_s`` from the
    start of the record) with the integrator's counts so far, and the message of the whole
    record as it stands. Where the integration fails, the pieces already complete are
    yielded (the last ones with ``success = False``), the samples of an incomplete piece are
    dropped, and :class:`~spallkit.errors.SimulationError` is raised with the cause.

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> pieces = list(simulate_segments(paper_case(), duration_s=0.05, segment_samples=1000))
    >>> [p.time_s.size for p in pieces], pieces[-1].success
    ([1000, 639], True)
    """
    if segment_samples < 1:
        raise SimulationError(f"segment_samples = {segment_samples} must be >= 1")
    duration, fs, tol, n = _settings(case, duration_s, sample_rate_hz, rtol)
    system = build_system(case, duration_s=duration)
    max_steps = step_limit(system, duration, max_steps)
    nb, ns = case.bearing.n_balls, system.n_state
    counters = _Progress()
    start = time.perf_counter()
    filled = 0
    size = min(segment_samples, n)

    def new_buffers():
        return (np.empty(size), np.empty((size, ns)), np.empty((size, ns // 2)),
                np.empty((size, nb)))

    def piece(upto: int) -> SimulationResult:
        # the buffers themselves go out (a fresh set is made for the next piece): no copy
        ok, message = _message(counters, 0.0, (n - 1) / fs)
        t_buf, y_buf, a_buf, q_buf = buf
        return SimulationResult(system=system, time_s=t_buf[:upto], state=y_buf[:upto],
                                acceleration=a_buf[:upto], contact_force_N=q_buf[:upto],
                                steps=counters.steps, rejected_steps=counters.rejected,
                                rhs_evaluations=counters.nfev, success=ok, message=message,
                                wall_time_s=time.perf_counter() - start, sample_rate_hz=fs)

    buf = new_buffers()
    for _, t, y, acc, q in _chunks(system, n, fs, tol, max_steps, CHUNK_S, counters):
        k = 0
        while k < t.size:
            take = min(t.size - k, size - filled)
            for dst, src in zip(buf, (t, y, acc, q), strict=True):
                dst[filled:filled + take] = src[k:k + take]
            filled += take
            k += take
            if filled == size:
                yield piece(size)
                buf = new_buffers()
                filled = 0
        if progress is not None:
            progress(float(t[-1]))
    if counters.status != dp.STATUS_OK:
        raise SimulationError(_message(counters, 0.0, (n - 1) / fs)[1])
    if filled:
        yield piece(filled)


def simulate_batch(
    cases: Sequence[Case],
    *,
    duration_s: float | None = None,
    sample_rate_hz: float | None = None,
    rtol: float | None = None,
    workers: int = 1,
    max_steps: int | None = None,
    start_s: float = 0.0,
) -> list[SimulationResult]:
    """Integrate many cases (different extents, loads, speeds...) in one call.

    The compiled integrator releases the GIL, so ``workers > 1`` runs cases on that many
    threads of this process. Failures do not raise: each result carries ``success`` and
    ``message`` (diffrax style), so one bad case does not sink a sweep.

    Parameters
    ----------
    cases : sequence of Case
    duration_s, sample_rate_hz, rtol : float, optional
        As in :func:`simulate`, applied to every case (default: each case's own settings).
    workers : int
        Threads to run cases on.
    max_steps : int, optional
        Step limit per case (default: :func:`step_limit` of each).
    start_s : float
        As in :func:`simulate`: keep the samples from this time on.

    Returns
    -------
    list of SimulationResult
        In the order of ``cases``; each bit-identical to :func:`simulate` of that case. A
        case that could not be set up (e.g. no quasi-static equilibrium) has
        ``success = False``, empty arrays and ``system = None``.

    Examples
    --------
    >>> import math
    >>> from spallkit.casefile import paper_case
    >>> from spallkit.model.defect import SquareDefect
    >>> base = paper_case()
    >>> cases = [base.with_defect(SquareDefect(math.radians(e), 50e-6, math.radians(270.0)))
    ...          for e in (20.0, 60.0, 330.0)]
    >>> results = simulate_batch(cases, duration_s=0.02, workers=2)
    >>> [r.success for r in results]  # 330 deg leaves too few balls to carry the load
    [True, True, False]
    >>> results[2].message[:29]
    'no quasi-static equilibrium a'
    """
    def one(case: Case) -> SimulationResult:
        try:
            return simulate(case, duration_s=duration_s, sample_rate_hz=sample_rate_hz,
                            rtol=rtol, max_steps=max_steps, raise_on_failure=False,
                            start_s=start_s)
        except SpallkitError as exc:  # e.g. no initial equilibrium: report, do not raise
            return _failed(case, str(exc))

    if workers <= 1 or len(cases) < 2:
        return [one(c) for c in cases]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, cases))


def _failed(case: Case, message: str) -> SimulationResult:
    empty = np.empty((0, 8))
    return SimulationResult(system=None, time_s=np.empty(0), state=empty,
                            acceleration=np.empty((0, 4)),
                            contact_force_N=np.empty((0, case.bearing.n_balls)), steps=0,
                            rejected_steps=0, rhs_evaluations=0, success=False,
                            message=message, wall_time_s=0.0)


def _to_dataset(res: SimulationResult, *, static: bool) -> xr.Dataset:
    import xarray as xr

    case = res.system.case
    b = case.bearing
    t = res.time_s
    phi_c = res.system.slip.cage_angle(t)
    phi = ball_angles(b, phi_c)
    q = res.contact_force_N
    names = ["x_inner_m", "y_inner_m", "x_outer_m", "y_outer_m"]
    accel = ["ax_inner_m_per_s2", "ay_inner_m_per_s2", "ax_outer_m_per_s2", "ay_outer_m_per_s2"]
    if case.resonator is not None:
        names += ["x_resonator_m", "y_resonator_m"]
        accel += ["ax_resonator_m_per_s2", "ay_resonator_m_per_s2"]
    half = len(names)
    tt, tb = ("time_s",), ("time_s", "ball")
    v: dict[str, tuple] = {}
    for i, name in enumerate(names):
        v[name] = (tt, res.state[:, i], {"units": "m"})
        v["v" + name.replace("_m", "_m_per_s", 1)] = (tt, res.state[:, half + i],
                                                       {"units": "m/s"})
        v[accel[i]] = (tt, res.acceleration[:, i], {"units": "m/s^2"})
    sensor = res.sensor_acceleration
    v["ax"] = (tt, sensor[:, 0], {"units": "m/s^2", "long_name": "housing acceleration, x"})
    v["ay"] = (tt, sensor[:, 1], {"units": "m/s^2", "long_name": "housing acceleration, y"})
    v["cage_angle_rad"] = (tt, phi_c, {"units": "rad", "equation": "Eq. (3), with slip"})
    v["Q_N"] = (tb, q, {"units": "N", "equation": "Eq. (8), dynamic"})
    v["F_x_N"] = (tb, q * np.cos(phi), {"units": "N", "equation": "Eq. (15), dynamic"})
    v["F_y_N"] = (tb, q * np.sin(phi), {"units": "N", "equation": "Eq. (15), dynamic"})
    if static and res.success:
        op = case.operating
        w_s = op.shaft_speed_rad_s
        if case.defect is not None and case.defect.race == "inner":
            # the defect position follows time, not the slipping cage: solve per sample
            defect_angle = w_s * t * b.cage_ratio
            sol = _static_inner(case, phi_c, defect_angle)
        else:
            sol = load_distribution(b, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                                    cage_angle_rad=phi_c, defect=case.defect)
        v["Q_static_N"] = (tb, sol.load_N, {"units": "N", "equation": "Eq. (15), static"})
        v["F_x_static_N"] = (tb, sol.force_x_N, {"units": "N"})
        v["F_y_static_N"] = (tb, sol.force_y_N, {"units": "N"})
    attrs = {
        "steps": res.steps,
        "rejected_steps": res.rejected_steps,
        "rhs_evaluations": res.rhs_evaluations,
        "success": int(res.success),
        "message": res.message,
        "wall_time_s": res.wall_time_s,
        "contact_damping_Ns_per_m": res.system.contact_damping_Ns_per_m,
        "sample_rate_hz": res.sample_rate_hz,
        "sensor": "resonator" if case.resonator is not None else "outer ring",
    }
    return xr.Dataset(v, coords={"time_s": ("time_s", t, {"units": "s"}),
                                 "ball": ("ball", np.arange(1, b.n_balls + 1))}, attrs=attrs)


def _static_inner(case: Case, phi_c: np.ndarray, defect_angle: np.ndarray):
    """Static solution for a rotating inner-race defect at each sample (slow path)."""
    from ..quasistatic import LoadDistribution

    op, b = case.operating, case.bearing
    parts = []
    for pc, da in zip(phi_c, defect_angle, strict=True):
        d = replace(case.defect, center_rad=case.defect.center_rad + da / b.cage_ratio
                    - pc / b.cage_ratio)
        parts.append(load_distribution(b, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                                       cage_angle_rad=[pc], defect=d))
    return LoadDistribution(
        cage_angle_rad=phi_c, ball_angle_rad=np.concatenate([p.ball_angle_rad for p in parts]),
        delta_x_m=np.concatenate([p.delta_x_m for p in parts]),
        delta_y_m=np.concatenate([p.delta_y_m for p in parts]),
        defect_depth_m=np.concatenate([p.defect_depth_m for p in parts]),
        deformation_m=np.concatenate([p.deformation_m for p in parts]),
        load_N=np.concatenate([p.load_N for p in parts]), iterations=0)

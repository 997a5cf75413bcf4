"""Equations of motion (Eqs. 9 to 14) and the Dormand-Prince integrator."""

import math
from dataclasses import replace

import numpy as np
import pytest

from spallkit.errors import SimulationError
from spallkit.model.defect import TabulatedDefect
from spallkit.model.dynamics import (
    STATUS_OK,
    build_system,
    compiled_equations_of_motion,
    equations_of_motion,
    initial_state,
    integrate_dop853,
    simulate,
    simulate_batch,
)
from spallkit.model.params import ContactDamping, OperatingPoint, Resonator

from ..conftest import square


def _variants(paper):
    table = TabulatedDefect(offset_rad=(-0.2, -0.15, 0.1, 0.2), depth_m=(0, 40e-6, 30e-6, 0),
                            center_rad=4.6)
    slip = replace(paper.operating, slip_percent=1.5, seed=4)
    return {
        "paper": paper,
        "60deg-slip": replace(paper.with_defect(square(60.0)), operating=slip),
        "inner": paper.with_defect(square(30.0, race="inner")),
        "table": paper.with_defect(table),
        "relative-rate": replace(paper, damping=ContactDamping(ratio=1e-5, rate="relative")),
        "resonator": replace(paper, resonator=Resonator()),
        "free": paper.with_defect(None),
    }


@pytest.mark.parametrize("name", ["paper", "60deg-slip", "inner", "table", "relative-rate",
                                  "resonator", "free"])
def test_kernel_matches_numpy_twin(paper, name):
    case = _variants(paper)[name]
    system = build_system(case, duration_s=0.5)
    y0 = initial_state(system)
    rng = np.random.default_rng(1)
    n = system.n_state
    for t in np.linspace(0.0, 0.45, 400):
        y = y0.copy()
        y[:4] += rng.normal(0, 2e-6, 4)
        y[n // 2:n // 2 + 4] += rng.normal(0, 1e-3, 4)
        if n == 12:
            y[8:10] += rng.normal(0, 1e-7, 2)
        dydt, q = compiled_equations_of_motion(t, y, system)
        ref, q_ref = equations_of_motion(t, y, system)
        scale = np.abs(ref).max()
        assert np.allclose(dydt, ref, rtol=1e-9, atol=1e-9 * scale), (t, dydt - ref)
        assert np.allclose(q, q_ref, rtol=1e-9, atol=1e-9)


def test_integrator_outputs_are_the_right_hand_side_at_its_states(paper):
    # The integrator writes accelerations and Q_j from the right-hand side at each output
    # state. It compiles that right-hand side into itself, and numba does not invalidate a
    # cached function when a function it calls changes in another file: this catches an
    # integrator cached against an older motion.py. Tolerance: its outputs take their
    # sines and cosines turned from the step's start (within an ulp or two), which moves
    # each ball's force by ~1e-15 of the largest, and the net acceleration, a difference
    # of such forces, by as much in absolute terms; a stale kernel differs at 1e-6 or more.
    table = _variants(paper)["table"]
    for case in (paper, table, replace(paper, resonator=Resonator())):
        res = simulate(case, duration_s=0.01)
        half = res.system.n_state // 2
        lighter = min(case.assembly.inner_mass_kg, case.assembly.outer_mass_kg)
        for k in (0, res.time_s.size // 2, res.time_s.size - 1):
            dydt, q = compiled_equations_of_motion(res.time_s[k], res.state[k], res.system)
            assert np.allclose(dydt[half:], res.acceleration[k], rtol=0,
                               atol=1e-12 * q.max() / lighter)
            assert np.allclose(q, res.contact_force_N[k], rtol=0, atol=1e-12 * q.max())


@pytest.mark.parametrize("extent_deg", [40.0, 80.0])
def test_balls_on_both_edges_at_once_switch_together(paper, extent_deg):
    # An extent of a whole number of ball spacings (40 deg for 9 balls) puts one ball on
    # each edge at the same instant: the first one's event ends the step with the other a
    # rounding error from its own edge, on either side. Both must switch there, or the
    # integration holds a ball on the wrong profile piece for a step (it did, by 1 % of the
    # force). Every output is then the physical right-hand side at its state, within the
    # rounding of the outputs' sines and cosines (see the test above).
    from spallkit.model.defect import SquareDefect

    case = paper.with_defect(SquareDefect(math.radians(extent_deg), 50e-6,
                                          math.radians(270.0)))
    res = simulate(case, duration_s=0.3)
    worst = 0.0
    for k in range(res.time_s.size):
        _, q = compiled_equations_of_motion(res.time_s[k], res.state[k], res.system)
        worst = max(worst, float(np.abs(q - res.contact_force_N[k]).max() / q.max()))
    assert worst < 1e-12, worst


def test_initial_state_is_static_equilibrium(paper):
    # With the dashpot on ring velocities only, the quasi-static state is an exact rest point.
    case = replace(paper, damping=ContactDamping(ratio=1e-5, rate="relative"))
    system = build_system(case, duration_s=0.1)
    dydt, _ = equations_of_motion(0.0, initial_state(system), system)
    assert np.abs(dydt[4:8]).max() < 1e-6  # m/s^2, against ~1e3 from any one ball
    # With the total rate, the balls' travel through the load zone loads the dashpot:
    # at most c w_c delta_max per ball.
    system = build_system(paper, duration_s=0.1)
    dydt, q = equations_of_motion(0.0, initial_state(system), system)
    delta_max = (q.max() / paper.bearing.load_deflection_factor) ** (2 / 3)
    w_c = 2 * math.pi * 7.98
    bound = system.contact_damping_Ns_per_m * w_c * delta_max * 9 / 0.3
    assert 0 < np.abs(dydt[4:8]).max() < bound


def _free_oscillator(paper, *, h, t_end):
    """Fixed steps of ``h`` on a case whose outer ring and supports are two independent
    linear damped oscillators with an exact solution (the inner ring floats freely under a
    negligible load): ``(computed, exact)`` outer-ring positions at the output times."""
    b = replace(paper.bearing, clearance_m=1e-3)
    case = replace(paper.with_defect(None), bearing=b, damping=ContactDamping(None, 0.0),
                   operating=OperatingPoint(20.0, 0.0, -1e-9))
    system = build_system(case, duration_s=t_end)
    y0 = np.zeros(8)
    y0[2], y0[3], y0[7] = 1e-6, -2e-6, 3e-3
    t_out = np.arange(0.0, t_end + h / 2, h)
    out_y = np.empty((t_out.size, 8))
    stats = integrate_dop853(system.par, y0, y0, t_out, 1e-2, np.full(8, 1e10), h, h,
                             10**7, np.full(18, -1.0), out_y, np.empty((t_out.size, 4)),
                             np.empty((t_out.size, 9)))
    assert stats[3] == STATUS_OK
    a = case.assembly
    exact = []
    for x0, v0, k, c in ((y0[2], y0[6], a.support_stiffness_x_N_per_m,
                          a.support_damping_x_Ns_per_m),
                         (y0[3], y0[7], a.support_stiffness_y_N_per_m,
                          a.support_damping_y_Ns_per_m)):
        wn = math.sqrt(k / a.outer_mass_kg)
        z = c / (2 * math.sqrt(k * a.outer_mass_kg))
        wd = wn * math.sqrt(1 - z * z)
        t = t_out
        exact.append(np.exp(-z * wn * t) * (x0 * np.cos(wd * t)
                                            + (v0 + z * wn * x0) / wd * np.sin(wd * t)))
    return out_y[:, 2:4], np.stack(exact, axis=1)


def test_convergence_order_is_eight(paper):
    # Dormand-Prince 8(5,3) advances the 8th-order solution: halving a fixed step must cut
    # the global error by 2^8 (accepting 2^7 for pre-asymptotic effects).
    errs = []
    for h in (1.6e-3, 8e-4, 4e-4):
        y, exact = _free_oscillator(paper, h=h, t_end=0.0448)
        errs.append(np.abs(y[-1] - exact[-1]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 7.0), orders
    assert np.all(orders < 9.5), orders


def test_seed_gives_bit_identical_output(paper):
    case = replace(paper, operating=replace(paper.operating, slip_percent=1.0, seed=11))
    a = simulate(case, duration_s=0.05)
    b = simulate(case, duration_s=0.05)
    c = simulate(replace(case, operating=replace(case.operating, seed=12)), duration_s=0.05)
    assert np.array_equal(a.acceleration, b.acceleration)
    assert not np.array_equal(a.acceleration, c.acceleration)


def test_batch_equals_single_runs(paper):
    cases = [paper.with_defect(square(e)) for e in (20.0, 45.0, 60.0)]
    singles = [simulate(c, duration_s=0.03) for c in cases]
    for workers in (1, 2):
        batch = simulate_batch(cases, duration_s=0.03, workers=workers)
        for s, b in zip(singles, batch, strict=True):
            assert b.success and np.array_equal(s.acceleration, b.acceleration)


def test_failure_names_time_and_cause(paper):
    # An absurd support stiffness makes the problem too stiff for the step limit.
    asm = replace(paper.assembly, support_stiffness_y_N_per_m=1e22)
    case = replace(paper, assembly=asm)
    with pytest.raises(SimulationError, match=r"failed at t = [0-9.e+-]+ s: .*step"):
        simulate(case, duration_s=0.01, max_steps=2000)
    res = simulate_batch([case], duration_s=0.01, max_steps=2000)[0]
    assert not res.success and "failed at t" in res.message


def test_dataset_labels_and_static_solution(paper):
    ds = simulate(paper.with_defect(square(60.0)), duration_s=0.02).to_xarray()
    for name in ("ax", "ay", "ax_outer_m_per_s2", "y_inner_m", "vy_outer_m_per_s", "Q_N",
                 "F_x_N", "F_y_N", "Q_static_N", "cage_angle_rad"):
        assert name in ds and "units" in ds[name].attrs
    assert ds.Q_N.dims == ("time_s", "ball")
    assert ds.attrs["success"] == 1 and ds.attrs["steps"] > 0
    # the dynamic contact forces fluctuate around the static solution (Fig. 4e, f)
    total_dyn = ds.F_y_N.sum("ball")
    total_static = ds.F_y_static_N.sum("ball")
    assert float(abs(total_static + 400.0).max()) < 1e-6
    assert float(abs(total_dyn - total_static).mean()) < 40.0


def test_spectral_peaks_move_as_in_section_4_5(paper):
    # Fig. 5: from 20 to 60 deg the 1-5 kHz peak rises in x and falls in y. 0.5 s gives
    # 127 averaged 256-sample segments, plenty for a stable peak at 128 Hz resolution.
    from spallkit.signal import welch_spectrum

    peaks = {}
    for extent in (20.0, 60.0):
        a = simulate(paper.with_defect(square(extent)), duration_s=0.5).sensor_acceleration
        sx = welch_spectrum(a[:, 0], sample_rate_hz=32768.0)
        sy = welch_spectrum(a[:, 1], sample_rate_hz=32768.0)
        peaks[extent] = (sx.band_peak_hz(1000, 5000), sy.band_peak_hz(1000, 5000))
    assert peaks[60.0][0] > peaks[20.0][0]
    assert peaks[60.0][1] < peaks[20.0][1]


@pytest.mark.slow
@pytest.mark.parametrize("extent", [20.0, 60.0])
def test_accelerations_match_tight_scipy_reference(paper, extent):
    # Issue 3: against solve_ivp(DOP853, rtol=1e-10) on the numpy twin, the RMS of the
    # difference must stay within 1e-3 of the RMS of the signal over 0.2 s.
    from spallkit.model.dynamics.reference import reference_accelerations

    case = paper.with_defect(square(extent))
    ours = simulate(case, duration_s=0.2).sensor_acceleration
    _, ref, _ = reference_accelerations(case, duration_s=0.2, sample_rate_hz=32768.0)
    rel = np.sqrt(np.mean((ours - ref) ** 2, axis=0)) / np.sqrt(np.mean(ref**2, axis=0))
    assert np.all(rel < 1e-3), rel


# --- the 8th-order integrator with event location (spallkit.model._numba.dop853) ----------

def _random_states(system, rng, count):
    y0 = initial_state(system)
    n = system.n_state
    for _ in range(count):
        y = y0.copy()
        y[:4] += rng.normal(0, 2e-6, 4)
        y[n // 2:n // 2 + 4] += rng.normal(0, 1e-3, 4)
        yield y


@pytest.mark.parametrize("name", ["paper", "60deg-slip", "inner", "table", "resonator", "free"])
def test_held_right_hand_side_with_the_states_own_modes_is_the_right_hand_side(paper, name):
    # The integrator evaluates Eq. (9) with each ball's contact state and defect piece held
    # fixed over a step; held at the state's own, it must be the physics exactly, and the
    # staged form (time terms for a whole step at once) must agree to rounding.
    from spallkit.model._numba import motion as mo
    from spallkit.model._numba.dop853_tableau import C

    system = build_system(_variants(paper)[name], duration_s=0.5)
    par, nb, n = system.par, paper.bearing.n_balls, system.n_state
    rng = np.random.default_rng(3)
    mode, d = np.empty(2 * nb), np.empty(nb)
    terms = np.empty(16 * mo.N_TERMS)
    for y in _random_states(system, rng, 200):
        t = rng.uniform(0.0, 0.45)
        ref, q_ref = np.empty(n), np.empty(nb)
        mo.equations_of_motion(t, y, par, ref, q_ref)
        mo.current_mode(t, y, par, mode)
        got, q = np.empty(n), np.empty(nb)
        mo.frozen_equations_of_motion(t, y, par, mode, got, q, d)
        assert np.array_equal(got, ref) and np.array_equal(q, q_ref)
        h = rng.uniform(1e-6, 2e-4)
        mo.stage_terms(t - 0.3 * h, h, C, 0, 16, par, terms)  # stage 6 sits at t - 0.05 h
        mo.current_mode(terms[6 * mo.N_TERMS], y, par, mode)
        mo.equations_of_motion(terms[6 * mo.N_TERMS], y, par, ref, q_ref)
        mo.staged_equations_of_motion(terms, 6, y, par, mode, got, q, d)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        fast = np.empty(n)
        mo.staged_forces(terms, 6, y, par, mode, fast, q)
        assert np.array_equal(fast, got)


def test_held_contact_continues_smoothly_through_contact_loss(paper):
    # Eq. (9) jumps where a ball leaves contact (its dashpot switches off, ERRATA note 6);
    # held in contact, the right-hand side must continue continuously past delta = 0.
    from spallkit.model._numba import motion as mo

    system = build_system(paper.with_defect(None), duration_s=0.1)
    par, nb = system.par, paper.bearing.n_balls
    y = initial_state(system)
    mode, d, q = np.empty(2 * nb), np.empty(nb), np.empty(nb)
    mo.current_mode(0.0, y, par, mode)
    mo.frozen_equations_of_motion(0.0, y, par, mode, np.empty(8), q, d)
    loaded = np.flatnonzero(mode[:nb] > 0)
    j = loaded[np.argmin(d[loaded])]  # the loaded ball nearest to losing contact
    phi = paper.bearing.ball_spacing_rad * j
    y[4], y[5] = 1e-2 * math.cos(phi), 1e-2 * math.sin(phi)  # its dashpot carries 1.6 N
    out = {}
    for target in (1e-12, -1e-12):  # delta_j just above and just below zero
        yy = y.copy()
        yy[0] -= (d[j] - target) * math.cos(phi)
        yy[1] -= (d[j] - target) * math.sin(phi)
        held, free, dd = np.empty(8), np.empty(8), np.empty(nb)
        mo.frozen_equations_of_motion(0.0, yy, par, mode, held, q, dd)
        assert math.isclose(dd[j], target, rel_tol=1e-3)
        mo.equations_of_motion(0.0, yy, par, free, q)
        out[target] = held, free
    held_jump = np.abs(out[1e-12][0] - out[-1e-12][0]).max()
    free_jump = np.abs(out[1e-12][1] - out[-1e-12][1]).max()
    # held: only the smooth change over the 2e-12 m moved (stiffness ~1e8 N/m)
    assert free_jump > 1.0 and held_jump < 1e-2, (free_jump, held_jump)


@pytest.mark.parametrize("name", ["paper", "60deg-slip", "inner", "table", "relative-rate",
                                  "resonator", "free"])
def test_records_converge_with_the_tolerance(paper, name):
    # At the default tolerance a record stays within 2e-4 (relative RMS) of one integrated
    # at rtol 1e-11: the events (contact changes, defect edges) are located, not stepped over.
    # (The 5th-order integrator without events reached 4e-4 on the defect-free case, whose
    # signal is small, and 2e-4 on the resonator case.)
    case = _variants(paper)[name]
    ours = simulate(case, duration_s=0.04)
    tight = simulate(case, duration_s=0.04, rtol=1e-11)
    a, b = ours.sensor_acceleration, tight.sensor_acceleration
    rel = np.sqrt(np.mean((a - b) ** 2, axis=0) / np.mean(b**2, axis=0))
    assert np.all(rel < 2e-4), rel


def test_resonator_motion_is_resolved_at_any_tolerance(paper):
    # The sensor reads the resonator relative to the outer ring, a motion ~1e-6 of the
    # rings': the error norm measures it so, with tolerances scaled to its frequency, and
    # down to the rounding of the positions it is a difference of (rtol 1e-13 must not
    # collapse the step).
    case = replace(paper, resonator=Resonator())
    runs = {r: simulate(case, duration_s=0.02, rtol=r) for r in (5e-7, 1e-9, 1e-13)}
    ref = runs[1e-13].sensor_acceleration
    rel = {r: np.sqrt(np.mean((res.sensor_acceleration - ref) ** 2, axis=0)
                      / np.mean(ref**2, axis=0)).max() for r, res in runs.items()}
    assert rel[5e-7] < 1e-5 and rel[1e-9] < 1e-7, rel
    assert runs[1e-13].steps < 20 * runs[5e-7].steps, [r.steps for r in runs.values()]


@pytest.mark.parametrize("resonator", [False, True])
def test_segments_join_to_the_whole_record(paper, resonator):
    """simulate_segments restarts nothing of its own: its pieces, joined, are simulate()'s
    record bit for bit, whatever their size (a piece boundary inside, at or beside the
    integrator's own chunk boundaries)."""
    from dataclasses import replace as _replace

    from spallkit.model.dynamics import simulate_segments
    from spallkit.model.params import Resonator

    case = paper if not resonator else _replace(
        paper, resonator=Resonator(mass_kg=0.01, frequency_hz=9000.0, damping_ratio=0.02))
    whole = simulate(case, duration_s=0.12)
    for size in (1, 1638, 1639, 1640, 2500, whole.time_s.size, 10 ** 6):
        pieces = list(simulate_segments(case, duration_s=0.12, segment_samples=size))
        assert all(p.time_s.size == size for p in pieces[:-1])
        for field in ("time_s", "state", "acceleration", "contact_force_N"):
            joined = np.concatenate([getattr(p, field) for p in pieces])
            assert np.array_equal(joined, getattr(whole, field)), (size, field)
        last = pieces[-1]
        assert (last.steps, last.rejected_steps, last.rhs_evaluations, last.message) == (
            whole.steps, whole.rejected_steps, whole.rhs_evaluations, whole.message)


@pytest.mark.parametrize("resonator", [False, True])
def test_a_late_start_keeps_the_samples_of_the_whole_record(paper, resonator):
    """start_s integrates the settling part without output, with the same restarts: the
    samples kept are the whole record's bit for bit, for a start inside the first chunk,
    at and beside a chunk boundary (1639 samples at 32768 Hz) and several chunks in."""
    from spallkit.errors import SimulationError
    from spallkit.model.params import Resonator

    case = paper if not resonator else replace(
        paper, resonator=Resonator(mass_kg=0.01, frequency_hz=9000.0, damping_ratio=0.02))
    whole = simulate(case, duration_s=0.12)
    fs = case.simulation.sample_rate_hz
    for k in (1, 700, 1638, 1639, 1640, 3500, whole.time_s.size - 1):
        late = simulate(case, duration_s=0.12, start_s=k / fs)
        for field in ("time_s", "state", "acceleration", "contact_force_N"):
            assert np.array_equal(getattr(late, field), getattr(whole, field)[k:]), (k, field)
        assert late.steps == whole.steps and late.success
        # no output before the start (the start point itself is one: k = 1 saves none)
        assert late.rhs_evaluations <= whole.rhs_evaluations - (k > 1) * k
    with pytest.raises(SimulationError, match="start_s"):
        simulate(case, duration_s=0.12, start_s=0.12)
    # a failure before the start: no samples, and the whole record's time and cause (the
    # ring positions it quotes are those of the last output, here the last restart)
    # (500 steps: above the fewest the step bound allows, ~450, far below the ~2400 needed)
    failed = simulate(case, duration_s=0.12, start_s=0.1, max_steps=500,
                      raise_on_failure=False)
    assert not failed.success and np.isnan(failed.state).all()
    cause = simulate(case, duration_s=0.12, max_steps=500, raise_on_failure=False).message
    assert failed.message.split("; ring")[0] == cause.split("; ring")[0]
    # a failure after the start: the whole record's samples up to it, NaN beyond
    k, limit = 1000, simulate(case, duration_s=0.12).steps // 2  # fails half way
    whole = simulate(case, duration_s=0.12, max_steps=limit, raise_on_failure=False)
    late = simulate(case, duration_s=0.12, max_steps=limit, raise_on_failure=False,
                    start_s=k / fs)
    assert not whole.success and not late.success and late.message == whole.message
    reached = np.isfinite(whole.state[:, 0])
    assert 0 < reached[k:].sum() < late.time_s.size  # the failure lies after the start
    assert np.array_equal(late.state, whole.state[k:], equal_nan=True)


def test_step_limit_grows_with_the_record(paper):
    """Issue 22, cause 1: the default step limit was a fixed 2e7 steps, which the paper's
    case (~2e4 steps a second) used up at ~985 s, so any longer record failed. It grows with
    the duration now, with room to spare over the steps a record really takes; a limit that
    cannot cover the record is refused before integrating."""
    from spallkit.model.dynamics.simulate import STEP_LIMIT_PER_S, step_limit

    res = simulate(paper, duration_s=0.5)
    per_s = res.steps / 0.5
    assert 1e4 < per_s < STEP_LIMIT_PER_S / 5  # the paper's case: ~2e4 steps a second
    for hours in (0.5, 1.0, 10.0):
        d = 3600.0 * hours
        system = build_system(paper, duration_s=d)
        assert step_limit(system, d) >= 5 * per_s * d
        assert step_limit(system, d) >= 10 * d / system.max_step_s()
    reached = []
    with pytest.raises(SimulationError, match="max_steps = 100 cannot cover 10 s"):
        simulate(paper, duration_s=10.0, max_steps=100, progress=reached.append)
    assert reached == []  # refused before integrating, not after 100 steps


def test_segments_raise_where_the_integration_fails(paper):
    from spallkit.errors import SimulationError
    from spallkit.model.dynamics import simulate_segments

    got = []
    with pytest.raises(SimulationError, match="step limit"):
        for p in simulate_segments(paper, duration_s=0.1, segment_samples=500, max_steps=1000):
            got.append(p)
    assert got and all(p.time_s.size == 500 for p in got)

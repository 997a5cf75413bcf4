"""Property-based tests (hypothesis) and bounded fuzzing of the readers.

The fuzz runs are bounded by example counts and a deadline, so CI time stays fixed.
"""

import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from spallkit.casefile import case_to_toml, read_case_file
from spallkit.errors import SpallkitError
from spallkit.io import read_signal
from spallkit.model.bearing import Bearing
from spallkit.model.defect import SquareDefect, depth_profile
from spallkit.model.modes import eigen_modes, linearised_damping, linearised_stiffness, mass_matrix
from spallkit.model.params import Assembly
from spallkit.model.quasistatic import load_distribution
from spallkit.model.stiffness import bearing_damping, bearing_stiffness

# derandomize: CI runs the same examples every time (a failure found elsewhere is added
# with @example, not left to chance)
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def bearings(draw):
    n = draw(st.integers(6, 20))
    rp = draw(st.floats(10e-3, 80e-3))
    rb = draw(st.floats(0.2, 0.9)) * rp * math.sin(math.pi / n)
    clearance = draw(st.sampled_from([0.0, 2e-6, 10e-6, -1e-6]))
    k = draw(st.floats(1e9, 2e10))
    return Bearing(n, rb, rp, clearance, 0.0, k)


loads = st.tuples(st.floats(-2000, 2000), st.floats(-2000, -50))


@SETTINGS
@given(b=bearings(), f=loads, extent=st.none() | st.floats(2.0, 60.0))
# found by a random run: warm-started, the line search stalled a hair short of the tolerance
@example(b=Bearing(14, 0.006953779186134825, 0.0625, -1e-06, 0.0, 11282082432.0),
         f=(29.5, -56.0), extent=28.0)
def test_quasi_static_balances_the_load(b, f, extent):
    fx, fy = f
    d = None if extent is None else SquareDefect(math.radians(extent), 50e-6,
                                                 math.atan2(fy, fx))
    phi = np.linspace(0, b.ball_spacing_rad, 16, endpoint=False)
    s = load_distribution(b, load_x_N=fx, load_y_N=fy, cage_angle_rad=phi, defect=d)
    scale = math.hypot(fx, fy)
    assert np.all(np.abs(s.force_x_N.sum(1) - fx) <= 1e-9 * scale)
    assert np.all(np.abs(s.force_y_N.sum(1) - fy) <= 1e-9 * scale)
    kb = bearing_stiffness(s, b.load_deflection_factor)
    assert np.array_equal(kb, np.swapaxes(kb, 1, 2))
    assert np.all(np.linalg.eigvalsh(kb) >= -1e-9 * np.abs(kb).max())
    # rigid-body modes of the linearised model (Eqs. 19, 21, 22): real and positive
    asm = Assembly(0.3, 0.5, 7e5, 9e5, 40.0, 60.0)
    cb = bearing_damping(s.ball_angle_rad, 100.0)
    omega, zeta, _ = eigen_modes(mass_matrix(asm), linearised_stiffness(kb, asm),
                                 linearised_damping(cb, asm))
    assert np.all(np.isfinite(omega)) and np.all(omega > 0) and np.all(zeta >= 0)


@SETTINGS
@given(extent=st.floats(0.5, 359.0), depth=st.floats(1e-6, 500e-6),
       center=st.floats(-360.0, 360.0), phi=st.lists(st.floats(-10.0, 10.0), min_size=1,
                                                     max_size=50))
def test_defect_profile_bounds(extent, depth, center, phi):
    b = Bearing(9, 3.97e-3, 19.66e-3, 0.0, 0.0, 7.93e9)
    d = SquareDefect(math.radians(extent), depth, math.radians(center))
    phi = np.array(phi)
    z = depth_profile(d, b, phi)
    assert np.all((z >= 0) & (z <= depth))
    rel = np.abs((phi - math.radians(center) + math.pi) % (2 * math.pi) - math.pi)
    assert np.all(z[rel >= 0.5 * math.radians(extent) + 1e-12] == 0.0)


finite = st.floats(allow_nan=False, allow_infinity=False)


@SETTINGS
@given(n=st.integers(3, 30), rb=st.floats(0.5, 5.0), rp=st.floats(6.0, 60.0),
       extent=st.floats(0.1, 359.9), depth=st.floats(0.1, 500.0), load=st.floats(-1e4, -1.0),
       speed=st.floats(0.1, 500.0))
def test_case_file_round_trip(paper_dict, n, rb, rp, extent, depth, load, speed):
    d = {k: dict(v) for k, v in paper_dict.items()}
    d["bearing"].update(n_balls=n, ball_radius_mm=rb, pitch_radius_mm=rp)
    d["defect"].update(extent_deg=extent, depth_um=depth)
    d["operating"].update(load_y_N=load, shaft_speed_hz=speed)
    try:
        cf = read_case_file(d)
    except SpallkitError:
        return  # e.g. balls that overlap: a clean rejection is a valid outcome
    assert read_case_file(tomllib.loads(case_to_toml(cf))) == cf


toml_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | finite | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner,
                                                                max_size=4),
    max_leaves=12)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(data=st.dictionaries(st.sampled_from(
    ["bearing", "assembly", "operating", "damping", "defect", "simulation", "spectrum",
     "resonator", "other"]), toml_values, max_size=8))
def test_fuzz_case_reader(paper_dict, data):
    # Random structures mixed into a valid case: only a clean error or a valid result.
    d = {k: dict(v) for k, v in paper_dict.items()}
    for k, v in data.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k].update(v)
        else:
            d[k] = v
    try:
        read_case_file(d)
    except SpallkitError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(alphabet="0123456789.,-+eE \tnaift#\n", max_size=300))
# found by a random run: a time column and nothing else
@example(text="t\n0")
def test_fuzz_csv_reader(tmp_path, text):
    p = tmp_path / "fuzz.csv"
    p.write_text(text)
    try:
        s = read_signal(p, sample_rate_hz=1000.0)
    except SpallkitError as exc:
        assert "\n" not in str(exc)
    else:
        assert s.n_samples >= 1

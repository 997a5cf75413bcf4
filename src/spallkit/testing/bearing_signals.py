"""Textbook rolling-element bearing vibration records, for tests and benchmarks.

The model is the impulse-response model of P. D. McFadden and J. D. Smith, J. Sound Vib.
96 (1984) 69, as summarised by R. B. Randall and J. Antoni, MSSP 25 (2011) 485, Secs. 2-3:
a local fault strikes once per pass of its characteristic order; each strike rings the
structure's resonances (decaying sinusoids); the strikes are amplitude-modulated by the
load zone (inner race at shaft speed, a ball at cage speed); and the spacing of the strikes
jitters by a percent or so because the rolling elements slip (J. Antoni and R. B. Randall,
J. Vib. Acoust. 125 (2003) 282, "cyclostationary" slip model). On top come the machine's
deterministic tones (shaft harmonics, a gear mesh with sidebands at shaft speed), a few
non-periodic transients, white and pink noise, a speed profile (constant, ramp or
fluctuating) and an optional TTL tachometer channel.

The strikes are placed at equal increments of the integrated shaft angle, so the fault
ORDER stays fixed when the speed varies; every random quantity is drawn by the caller's
``numpy.random.Generator`` from the ranges stated at its parameter, and the record's
:class:`RecordTruth` says what was drawn.

Kinematics: the fault orders come from :func:`spallkit.model.bearing.characteristic_frequencies`
(paper Eqs. 2 and 4; the ball-spin frequency as stated there). SI units throughout.

Examples
--------
>>> import numpy as np
>>> rec = textbook_record(np.random.default_rng(1), fault="outer race",
...                       sample_rate_hz=20000.0, duration_s=1.0, shaft_speed_hz=25.0,
...                       geometry=GEOMETRIES["mfpt_nice"])
>>> rec.accel_m_per_s2.shape, round(rec.truth.fault_order, 3)
((20000,), 3.245)
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np
import scipy.interpolate
import scipy.signal

from ..errors import SpallkitError
from ..model.bearing import BearingGeometry as _ModelGeometry
from ..model.bearing import characteristic_frequencies

FAULTS = ("outer race", "inner race", "ball", "cage", "none")
SPEED_PROFILES = ("constant", "ramp", "fluctuating")
#: seeds of the benchmark's two streams: the tuning stream may be used to tune, the
#: evaluation stream never (they differ, so no record is shared)
TUNING_SEED = 20261218
EVALUATION_SEED = 77123
INCH_M = 0.0254
TTL_HIGH_V = 5.0


class RecordSpecError(SpallkitError, ValueError):
    """A synthetic record's settings are impossible (one line: what and how to fix it)."""


@dataclass(frozen=True)
class BearingGeometry(_ModelGeometry):
    """A bearing's kinematic geometry (:class:`spallkit.model.bearing.BearingGeometry`)
    with a name, for the records' truth.

    Parameters
    ----------
    n_balls : int
    ball_diameter_m, pitch_diameter_m : float
    contact_angle_rad : float
    name : str
    """

    name: str = ""

    def fault_orders(self) -> dict[str, float]:
        """Fault frequency per shaft frequency (an order) for each fault but "none":
        BPFO, BPFI, twice the ball-spin frequency (a ball defect strikes both races once
        per spin), and the cage frequency FTF (paper Eqs. 2 and 4)."""
        f = characteristic_frequencies(self, 1.0)
        return {"outer race": f.bpfo_hz, "inner race": f.bpfi_hz,
                "ball": 2.0 * f.ball_spin_hz, "cage": f.cage_hz}

    def to_dict(self) -> dict:
        return asdict(self)


GEOMETRIES = {
    # MFPT data set's NICE bearing
    "mfpt_nice": BearingGeometry(8, 0.235 * INCH_M, 1.245 * INCH_M, 0.0, "mfpt_nice"),
    # Case Western Reserve University bearing data: drive end 6205-2RS, fan end 6203-2RS
    "cwru_6205": BearingGeometry(9, 0.3126 * INCH_M, 1.537 * INCH_M, 0.0, "cwru_6205"),
    "cwru_6203": BearingGeometry(8, 0.2656 * INCH_M, 1.122 * INCH_M, 0.0, "cwru_6203"),
    # an illustrative angular-contact bearing (not a catalogue part), so that a contact
    # angle enters the kinematics
    "angular_15deg": BearingGeometry(15, 7.938e-3, 46.5e-3, math.radians(15.0), "angular_15deg"),
}


@dataclass(frozen=True)
class Resonance:
    """One structural resonance the strikes ring: ``a exp(-zeta w t) sin(w sqrt(1-zeta^2) t)``
    with ``w = 2 pi frequency_hz`` and ``a = relative_amplitude`` (1 for the first)."""

    frequency_hz: float
    damping_ratio: float
    relative_amplitude: float


@dataclass(frozen=True)
class RecordTruth:
    """What a :class:`TextbookRecord` holds: the answer a diagnosis should give, and the
    draws that made it.

    ``fault_order``, ``fault_frequency_hz`` and ``snr_db`` are None for a healthy record
    (fault "none"); its noise level is set as for a fault record of ``noise_reference_snr_db``.
    ``fault_frequency_hz`` is ``fault_order * mean_shaft_speed_hz``. ``impact_times_s`` are
    the strike times (empty for a healthy record).
    """

    fault: str
    fault_order: float | None
    mean_shaft_speed_hz: float
    nominal_shaft_speed_hz: float
    fault_frequency_hz: float | None
    speed_profile: str
    speed_variant: str  #: "constant", "ramp", "sinusoidal" or "random walk"
    speed_change_percent: float  #: ramp: end minus start; fluctuating: peak deviation
    snr_db: float | None
    noise_reference_snr_db: float
    machine_to_bearing_db: float
    pink_noise_fraction: float
    slip_percent: float
    resonances: tuple[Resonance, ...]
    gear_mesh_order: int
    n_transients: int
    missing_pulses: tuple[int, ...]
    geometry: BearingGeometry
    impact_times_s: np.ndarray = field(repr=False, compare=False)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["resonances"] = [asdict(r) for r in self.resonances]
        d["geometry"] = self.geometry.to_dict()
        d["missing_pulses"] = list(self.missing_pulses)
        d["impact_times_s"] = self.impact_times_s.tolist()
        return d


@dataclass(frozen=True, eq=False)  # arrays: compare records by their fields' values
class TextbookRecord:
    """One synthetic vibration record and its truth.

    ``accel_m_per_s2`` (n,) is the housing acceleration; ``tacho`` (n,) the TTL tachometer
    in volts (``pulses_per_rev`` pulses per shaft revolution) or None. ``parts`` (if asked
    for) holds the additive components present (of ``"bearing"``, ``"machine"``,
    ``"transients"`` and ``"noise"``), each (n,) in m/s^2, that sum to ``accel_m_per_s2``.
    """

    sample_rate_hz: float
    accel_m_per_s2: np.ndarray = field(repr=False)
    tacho: np.ndarray | None = field(repr=False)
    pulses_per_rev: int | None
    truth: RecordTruth
    parts: dict[str, np.ndarray] | None = field(default=None, repr=False)

    @property
    def duration_s(self) -> float:
        return self.accel_m_per_s2.size / self.sample_rate_hz

    def to_signal(self):
        """The record as a :class:`spallkit.Signal` (the vertical channel ``ay``)."""
        from .. import Signal  # the Signal lives above this package's imports

        return Signal(self.sample_rate_hz, ay=self.accel_m_per_s2, tacho=self.tacho)

    def to_dict(self) -> dict:
        """The settings and truth (not the samples)."""
        return {"sample_rate_hz": self.sample_rate_hz, "n_samples": self.accel_m_per_s2.size,
                "pulses_per_rev": self.pulses_per_rev, "truth": self.truth.to_dict()}


def _draw(rng, value, low, high):
    """``value`` if given, else uniform in ``[low, high]``."""
    return float(rng.uniform(low, high)) if value is None else float(value)


def _speed(rng, kind, mean_hz, t, change_percent):
    """Instantaneous shaft speed (n,) in Hz, its variant name and its change in percent.

    ramp: linear, ``change_percent`` end minus start (drawn as +-10..25 %);
    fluctuating: a sinusoid (period 0.5-2 s) or a smooth random walk (cubic spline through
    normal increments every 0.2 s), de-meaned, peak deviation ``change_percent`` (5-10 %).
    """
    duration = t[-1] if t[-1] > 0 else 1.0
    if kind == "constant":
        return np.full(t.size, mean_hz), "constant", 0.0
    if kind == "ramp":
        c = (float(rng.choice([-1.0, 1.0])) * rng.uniform(10.0, 25.0)
             if change_percent is None else float(change_percent))
        return mean_hz * (1.0 + 0.01 * c * (t / duration - 0.5)), "ramp", c
    c = _draw(rng, change_percent, 5.0, 10.0)
    if rng.random() < 0.5:
        period = rng.uniform(0.5, 2.0)
        dev = np.sin(2.0 * np.pi * t / period + rng.uniform(0, 2 * np.pi))
        variant = "sinusoidal"
    else:
        knots = np.arange(0.0, duration + 0.4, 0.2)
        walk = np.cumsum(rng.standard_normal(knots.size))
        dev = scipy.interpolate.CubicSpline(knots, walk)(t)
        variant = "random walk"
    dev = dev - dev.mean()
    dev = dev / max(float(np.max(np.abs(dev))), 1e-12)
    return mean_hz * (1.0 + 0.01 * c * dev), variant, c


def _ring(times_s, amplitudes, fs, n, resonances):
    """Sum over strikes of their resonances' decaying sinusoids, sampled exactly (n,).

    A strike at ``t_k`` contributes ``Im(a_k exp(p (t - t_k)))`` for ``t >= t_k``, with
    ``p = -zeta w + i w sqrt(1 - zeta^2)``. Writing the first sample after ``t_k`` as
    ``m_k`` and ``d_k = m_k / fs - t_k``, that is ``Im(a_k exp(p d_k) z^(m - m_k))``,
    ``z = exp(p / fs)``: the output of the one-pole complex recursion ``y_m = z y_(m-1) + c_m``
    driven by ``c = sum_k a_k exp(p d_k) delta(m - m_k)`` (scipy.signal.lfilter). So the
    strikes keep their sub-sample times at O(n) cost, however many overlap.
    """
    first = np.ceil(np.asarray(times_s) * fs).astype(np.int64)
    keep = (first >= 0) & (first < n)
    first, times_s, amplitudes = first[keep], np.asarray(times_s)[keep], amplitudes[keep]
    delay = first / fs - times_s
    out = np.zeros(n)
    for r in resonances:
        w = 2.0 * np.pi * r.frequency_hz
        p = complex(-r.damping_ratio * w, w * math.sqrt(1.0 - r.damping_ratio ** 2))
        drive = r.relative_amplitude * amplitudes * np.exp(p * delay)
        c = (np.bincount(first, weights=drive.real, minlength=n)
             + 1j * np.bincount(first, weights=drive.imag, minlength=n))
        out += scipy.signal.lfilter([1.0], [1.0, -np.exp(p / fs)], c).imag
    return out


def _load_zone(angle_rad, extent, floor):
    """Load carried at ``angle_rad`` from the load line, relative to its maximum:
    ``(1 - (1 - cos angle) / (2 extent))^(3/2)`` inside the zone, 0 outside (the Stribeck
    load distribution of a ball bearing that McFadden & Smith 1984 use), raised to
    ``floor`` so a strike outside the zone is weak but not always absent."""
    q = np.clip(1.0 - (1.0 - np.cos(angle_rad)) / (2.0 * extent), 0.0, None) ** 1.5
    return floor + (1.0 - floor) * q


def _strikes(rng, theta, t, order, slip_percent):
    """Strike times (s): equal increments ``2 pi / order`` of the shaft angle ``theta``
    (rad, (n,), increasing), each increment jittered by ``slip_percent`` (standard
    deviation, Antoni & Randall 2003), from a random phase; and the shaft angle at each."""
    step = 2.0 * np.pi / order
    count = int(theta[-1] / step) + 2
    steps = step * (1.0 + 0.01 * slip_percent * rng.standard_normal(count))
    angles = rng.uniform(0.0, step) + np.concatenate(([0.0], np.cumsum(steps[:-1])))
    angles = angles[angles < theta[-1]]
    return np.interp(angles, theta, t), angles


def _tones(rng, theta, fs, speed_max_hz, gear_order):
    """Shaft harmonics 1x-5x (amplitudes U(0.2, 1)/h) and a gear mesh at ``gear_order``
    (amplitude U(1, 3), its second harmonic U(0.1, 0.5)), each with sidebands at +-1 and
    +-2 shaft orders (U(0.1, 0.5) of its carrier); random phases; tones above 0.45 fs
    dropped."""
    coefficients = np.zeros(2 * gear_order + 3, dtype=complex)
    tones = [(h, rng.uniform(0.2, 1.0) / h) for h in range(1, 6)]
    for harmonic, level in ((1, rng.uniform(1.0, 3.0)), (2, rng.uniform(0.1, 0.5))):
        tones += [(harmonic * gear_order + d, level * (1.0 if d == 0 else rng.uniform(0.1, 0.5)))
                  for d in (0, -1, 1, -2, 2)]
    for order, amplitude in tones:
        if order * speed_max_hz < 0.45 * fs:
            coefficients[order] += amplitude * np.exp(1j * rng.uniform(0.0, 2.0 * np.pi))
    # all tones are integer orders, so the sum is a 2 pi-periodic function of the shaft
    # angle: tabulated over one revolution by an inverse FFT and interpolated (grid of
    # 2^15 points: the error at order 76 is below 1e-5 of the tone)
    size = 1 << 15
    table = np.fft.irfft(coefficients, size) * (0.5 * size)
    grid = np.arange(size) * (2.0 * np.pi / size)
    return np.interp(theta, grid, table, period=2.0 * np.pi)


def _bump(time_s, resonance, fs, n):
    """One decaying sinusoid (:class:`Resonance`, peak amplitude its ``relative_amplitude``)
    from ``time_s``, evaluated where it is above 1e-6 of its start."""
    w = 2.0 * np.pi * resonance.frequency_hz
    decay = resonance.damping_ratio * w
    first = int(math.ceil(time_s * fs))
    last = min(n, first + int(math.log(1e6) / decay * fs) + 1)
    out = np.zeros(n)
    tau = np.arange(first, last) / fs - time_s
    out[first:last] = (resonance.relative_amplitude * np.exp(-decay * tau)
                       * np.sin(w * math.sqrt(1.0 - resonance.damping_ratio ** 2) * tau))
    return out


def _noise(rng, n, fs, pink_fraction):
    """Unit-power noise (n,): white plus pink (``1/f`` power, shaped by FFT above 1 Hz) with
    ``pink_fraction`` of the power pink."""
    white = rng.standard_normal(n)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1.0 / fs)
    spec /= np.sqrt(np.maximum(f, 1.0))
    spec[0] = 0.0
    pink = np.fft.irfft(spec, n)
    pink /= np.sqrt(np.mean(pink ** 2))
    return math.sqrt(1.0 - pink_fraction) * white + math.sqrt(pink_fraction) * pink


def _tacho(rng, theta, ppr, missing):
    """TTL pulses (n,) in volts, high for the first half of each of ``ppr`` pulses per
    revolution of ``theta`` (random phase), with ``missing`` random pulses left out and
    20 mV of noise; and the missing pulses' indices."""
    u = theta * ppr / (2.0 * np.pi) + rng.uniform(0.0, 1.0)
    index = np.floor(u).astype(np.int64)
    high = (u - index) < 0.5
    gone = ()
    if missing:
        candidates = np.arange(index[0] + 1, index[-1])
        if candidates.size < missing:
            raise RecordSpecError(f"missing_pulses = {missing}: the record has only "
                                  f"{candidates.size} whole pulses; ask for fewer")
        gone = tuple(int(i) for i in np.sort(rng.choice(candidates, missing, replace=False)))
        high &= ~np.isin(index, gone)
    return TTL_HIGH_V * high + 0.02 * rng.standard_normal(theta.size), gone


def textbook_record(
    rng: np.random.Generator,
    *,
    fault: str,
    sample_rate_hz: float,
    duration_s: float,
    shaft_speed_hz: float,
    geometry: BearingGeometry,
    speed_profile: str = "constant",
    snr_db: float | None = None,
    speed_change_percent: float | None = None,
    slip_percent: float | None = None,
    resonances: Sequence[Resonance] | None = None,
    machine_to_bearing_db: float | None = None,
    gear_mesh_order: int | None = None,
    n_transients: int | None = None,
    pink_noise_fraction: float | None = None,
    nominal_error_percent: float | None = None,
    pulses_per_rev: int | None = None,
    missing_pulses: int = 0,
    bearing_rms_m_per_s2: float | None = None,
    components: Sequence[str] = ("bearing", "machine", "transients", "noise"),
    keep_parts: bool = False,
) -> TextbookRecord:
    """One textbook bearing vibration record; every setting left None is drawn by ``rng``.

    Parameters
    ----------
    rng : numpy.random.Generator
    fault : {"outer race", "inner race", "ball", "cage", "none"}
        Strikes at BPFO, BPFI, twice the ball spin or FTF (orders from
        :meth:`BearingGeometry.fault_orders`); inner-race strikes are load-zone modulated at
        shaft speed, ball strikes at cage speed; "none": everything but the strikes.
    sample_rate_hz, duration_s : float
    shaft_speed_hz : float
        The true mean shaft speed (the record's mean, up to the sinusoid's partial period).
    geometry : BearingGeometry
    speed_profile : {"constant", "ramp", "fluctuating"}
    snr_db : float, default drawn in [-6, 6]
        Bearing signal power over noise power (``inf``: no noise).
    speed_change_percent : float, default drawn
        Ramp: end minus start speed, +-(10 to 25) %; fluctuating: peak deviation, 5 to 10 %.
    slip_percent : float, default drawn in [0.5, 1.5]
        Standard deviation of each strike spacing.
    resonances : sequence of Resonance, default 1 or 2 drawn
        Frequencies log-uniform in [1 kHz, 0.4 fs], damping ratios in [0.02, 0.08], the
        second's relative amplitude in [0.3, 1].
    machine_to_bearing_db : float, default drawn in [5, 30]
        Power of the shaft and gear tones over the bearing signal's.
    gear_mesh_order : int, default drawn in 23..37
    n_transients : int, default drawn in 0..3
        Random bumps (a decaying sinusoid at 0.5 kHz to 0.4 fs, damping 2-10 %, peak 1 to 5
        strike amplitudes, at a uniform time).
    pink_noise_fraction : float, default drawn in [0, 1]
    nominal_error_percent : float, default drawn in [-2, 2]
        The case file's (nominal) speed is ``shaft_speed_hz * (1 + this / 100)``.
    pulses_per_rev : int or None
        A tachometer channel with this many TTL pulses per revolution, or none.
    missing_pulses : int
        Tachometer pulses left out.
    bearing_rms_m_per_s2 : float, default log-uniform in [0.3, 30]
        RMS of the bearing signal (for "none", of the one the noise level refers to).
    components : sequence of str
        Which of "bearing", "machine", "transients", "noise" to add (all by default).
    keep_parts : bool
        Keep each component in :attr:`TextbookRecord.parts`.

    Returns
    -------
    TextbookRecord
    """
    if fault not in FAULTS:
        raise RecordSpecError(f"fault {fault!r}: use one of {', '.join(FAULTS)}")
    if speed_profile not in SPEED_PROFILES:
        raise RecordSpecError(f"speed_profile {speed_profile!r}: use one of "
                              f"{', '.join(SPEED_PROFILES)}")
    unknown = set(components) - {"bearing", "machine", "transients", "noise"}
    if unknown:
        raise RecordSpecError(f"components {sorted(unknown)}: use bearing, machine, "
                              "transients or noise")
    fs = float(sample_rate_hz)
    n = int(round(duration_s * fs))
    if n < 16 or shaft_speed_hz <= 0 or fs < 2500.0:
        raise RecordSpecError("a record needs > 16 samples, a positive shaft speed and a "
                              "sample rate of at least 2.5 kHz (resonances start at 1 kHz)")
    t = np.arange(n) / fs
    speed, variant, change = _speed(rng, speed_profile, float(shaft_speed_hz), t,
                                    speed_change_percent)
    theta = 2.0 * np.pi * np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]))
                                          / fs))
    mean_hz = float(theta[-1] / (2.0 * np.pi * t[-1]))
    if pulses_per_rev is not None and pulses_per_rev * speed.max() > fs / 8.0:
        raise RecordSpecError(f"{pulses_per_rev} pulses per revolution at up to "
                              f"{speed.max():.1f} Hz exceed fs/8 = {fs / 8:.0f} pulses/s; "
                              "use fewer pulses or a higher sample rate")

    snr = _draw(rng, snr_db, -6.0, 6.0)
    slip = _draw(rng, slip_percent, 0.5, 1.5)
    if resonances is None:
        count = int(rng.integers(1, 3))
        resonances = tuple(Resonance(float(np.exp(rng.uniform(np.log(1e3), np.log(0.4 * fs)))),
                                     float(rng.uniform(0.02, 0.08)),
                                     1.0 if i == 0 else float(rng.uniform(0.3, 1.0)))
                           for i in range(count))
    resonances = tuple(resonances)
    machine_db = _draw(rng, machine_to_bearing_db, 5.0, 30.0)
    gear = int(rng.integers(23, 38)) if gear_mesh_order is None else int(gear_mesh_order)
    n_bumps = int(rng.integers(0, 4)) if n_transients is None else int(n_transients)
    pink = _draw(rng, pink_noise_fraction, 0.0, 1.0)
    nominal_hz = mean_hz * (1.0 + 0.01 * _draw(rng, nominal_error_percent, -2.0, 2.0))
    level = (float(np.exp(rng.uniform(np.log(0.3), np.log(30.0))))
             if bearing_rms_m_per_s2 is None else float(bearing_rms_m_per_s2))

    # the strikes; a healthy record keeps an outer-race train only to set the levels
    orders = geometry.fault_orders()
    order = orders["outer race" if fault == "none" else fault]
    times, angles = _strikes(rng, theta, t, order, slip)
    amps = np.exp(rng.uniform(0.05, 0.2) * rng.standard_normal(times.size))
    if fault in ("inner race", "ball"):
        extent, floor = rng.uniform(0.25, 0.5), rng.uniform(0.0, 0.1)
        # the defect's angle from the load line: the shaft angle (inner race) or the
        # cage angle (a ball rides in the cage), from a random start
        carrier = angles if fault == "inner race" else orders["cage"] * angles
        amps *= _load_zone(carrier + rng.uniform(0.0, 2.0 * np.pi), extent, floor)
    bearing = _ring(times, amps, fs, n, resonances)
    bearing_rms = float(np.sqrt(np.mean(bearing ** 2)))
    if bearing_rms == 0.0:
        raise RecordSpecError("no strike falls in the record; make it longer")
    scale = level / bearing_rms
    bearing *= scale

    machine = _tones(rng, theta, fs, float(speed.max()), gear)
    machine *= level * 10.0 ** (machine_db / 20.0) / np.sqrt(np.mean(machine ** 2))
    bump_times = rng.uniform(0.0, t[-1], n_bumps)
    bumps = np.zeros(n)
    for bt in bump_times:
        r = Resonance(float(np.exp(rng.uniform(np.log(500.0), np.log(0.4 * fs)))),
                      float(rng.uniform(0.02, 0.1)), float(scale * rng.uniform(1.0, 5.0)))
        bumps += _bump(float(bt), r, fs, n)
    noise = _noise(rng, n, fs, pink)
    if math.isinf(snr):
        noise[:] = 0.0
    else:
        noise *= level * 10.0 ** (-snr / 20.0) / np.sqrt(np.mean(noise ** 2))
    tacho, gone = (None, ())
    if pulses_per_rev is not None:
        tacho, gone = _tacho(rng, theta, int(pulses_per_rev), int(missing_pulses))

    if fault == "none":
        bearing[:] = 0.0
        times = np.zeros(0)
    every = {"bearing": bearing, "machine": machine, "transients": bumps, "noise": noise}
    parts = {name: every[name] for name in components}
    accel = np.zeros(n)
    for part in parts.values():
        accel += part
    truth = RecordTruth(
        fault=fault, fault_order=None if fault == "none" else float(order),
        mean_shaft_speed_hz=mean_hz, nominal_shaft_speed_hz=float(nominal_hz),
        fault_frequency_hz=None if fault == "none" else float(order * mean_hz),
        speed_profile=speed_profile, speed_variant=variant, speed_change_percent=float(change),
        snr_db=None if fault == "none" else snr, noise_reference_snr_db=snr,
        machine_to_bearing_db=machine_db, pink_noise_fraction=pink, slip_percent=slip,
        resonances=resonances, gear_mesh_order=gear, n_transients=n_bumps,
        missing_pulses=gone, geometry=geometry, impact_times_s=times)
    return TextbookRecord(fs, accel, tacho, None if tacho is None else int(pulses_per_rev),
                          truth, parts if keep_parts else None)


@dataclass(frozen=True)
class StreamRanges:
    """What a :func:`stream` draws its records from (each record draws every other setting
    of :func:`textbook_record` from that function's stated ranges).

    Faults, speed profiles, geometries and sample rates are drawn uniformly from their
    tuples; a record has a tachometer with probability ``tacho_probability`` (pulses per
    revolution uniform in ``pulses_per_rev``, lowered to fit fs/8), and then
    ``missing_pulses_probability`` of 1 to 3 missing pulses.
    """

    faults: tuple[str, ...] = FAULTS
    speed_profiles: tuple[str, ...] = SPEED_PROFILES
    geometries: tuple[str, ...] = tuple(GEOMETRIES)
    sample_rates_hz: tuple[float, ...] = (12000.0, 20000.0, 25600.0, 48000.0, 51200.0)
    duration_s: tuple[float, float] = (2.0, 6.0)
    shaft_speed_hz: tuple[float, float] = (10.0, 50.0)
    snr_db: tuple[float, float] = (-6.0, 6.0)
    tacho_probability: float = 0.5
    pulses_per_rev: tuple[int, int] = (1, 60)
    missing_pulses_probability: float = 0.2

    def __post_init__(self) -> None:
        for name, allowed in (("faults", FAULTS), ("speed_profiles", SPEED_PROFILES),
                              ("geometries", tuple(GEOMETRIES))):
            bad = set(getattr(self, name)) - set(allowed)
            if bad or not getattr(self, name):
                raise RecordSpecError(f"{name} {sorted(bad) or '()'}: choose from "
                                      f"{', '.join(allowed)}")

    def draw(self, rng: np.random.Generator) -> TextbookRecord:
        """One record with settings drawn from these ranges."""
        fs = float(rng.choice(self.sample_rates_hz))
        speed = float(rng.uniform(*self.shaft_speed_hz))
        kwargs = dict(
            fault=str(rng.choice(self.faults)), sample_rate_hz=fs,
            duration_s=float(rng.uniform(*self.duration_s)), shaft_speed_hz=speed,
            geometry=GEOMETRIES[str(rng.choice(self.geometries))],
            speed_profile=str(rng.choice(self.speed_profiles)),
            snr_db=float(rng.uniform(*self.snr_db)))
        if rng.random() < self.tacho_probability:
            # the fastest a ramp or fluctuation reaches is 1.125 x the mean
            fit = max(1, int(fs / 8.0 / (1.13 * speed)))
            kwargs["pulses_per_rev"] = min(int(rng.integers(self.pulses_per_rev[0],
                                                            self.pulses_per_rev[1] + 1)), fit)
            if rng.random() < self.missing_pulses_probability:
                kwargs["missing_pulses"] = int(rng.integers(1, 4))
        return textbook_record(rng, **kwargs)


class RecordStream(Sequence):
    """``n`` reproducible records: record ``i`` is drawn by
    ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` from :class:`StreamRanges`, made when
    indexed (a stream of 100 long records would not fit in memory at once)."""

    def __init__(self, seed: int, n: int, ranges: StreamRanges):
        self.seed, self.n, self.ranges = int(seed), int(n), ranges

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self.n))]
        if not -self.n <= i < self.n:
            raise IndexError(f"record {i} of a stream of {self.n}")
        i %= self.n
        return self.ranges.draw(np.random.default_rng(
            np.random.SeedSequence(self.seed, spawn_key=(i,))))

    def __iter__(self) -> Iterator[TextbookRecord]:
        return (self[i] for i in range(self.n))


def stream(seed: int, n: int, **ranges) -> RecordStream:
    """``n`` varied textbook records, the same for the same ``seed`` and ``ranges``.

    Parameters
    ----------
    seed : int
        E.g. :data:`TUNING_SEED` or :data:`EVALUATION_SEED`.
    n : int
    **ranges
        Fields of :class:`StreamRanges` to change, e.g. ``faults=("outer race", "none")``.

    Examples
    --------
    >>> s = stream(TUNING_SEED, 3, duration_s=(1.0, 1.0), sample_rates_hz=(12000.0,))
    >>> len(s), s[0].accel_m_per_s2.shape
    (3, (12000,))
    """
    unknown = set(ranges) - {f.name for f in fields(StreamRanges)}
    if unknown:
        raise RecordSpecError(f"stream: no range named {sorted(unknown)}; use fields of "
                              "StreamRanges")
    if n < 0:
        raise RecordSpecError(f"stream: n = {n} records; give n >= 0")
    return RecordStream(seed, n, replace(StreamRanges(), **ranges))

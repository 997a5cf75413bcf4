"""The estimator's single door to the physics of :mod:`spallkit.model`.

Everything the inverse problem asks of the paper's model goes through a
:class:`ForwardModel` of the machine (the case without its defect) and the race whose
defect is sized (outer: fixed, Section 2.3; inner: turning with the shaft,
``phi_f(t) = phi_f0 + w_s t``):

* the characteristic frequencies (Section 2.2) and the defect-free bearing modes ``x2, y2``
  (Section 3.4, Eq. 22), hence the analysis band;
* the mode-band level the defect-free machine gives (the healthy/faulty check);
* whether the bearing can carry a candidate defect, the depth at which balls over it reach
  its floor, and the de-/restressing offset of a ball at an edge (quasi-static, Eq. 15;
  profile of Eq. 5);
* the mode bands of a candidate over a ball pass (Fig. 3b, d);
* synthetic records of candidates (:class:`Synthesizer` for the outer race,
  :class:`InnerSynthesizer` for the inner; the batch simulator of Section 2.5).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.fft

from ..errors import NoEquilibriumError
from ..model.bearing import characteristic_frequencies
from ..model.contact import reference_deflection
from ..model.defect import SquareDefect, TabulatedDefect, race_radius, square_profile
from ..model.dynamics import simulate_batch
from ..model.modes import modal_analysis
from ..model.params import Case
from ..model.quasistatic import load_distribution
from ..model.response import RoughnessResponse
from ..signal import combined_envelope
from .compare import Features, measure
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .stage1 import EventTiming, tiled_envelope, time_events

_HEALTHY_CACHE: dict = {}
_MODE_RANGE_CACHE: dict = {}


class ForwardModel:
    """The machine of a case file, as the estimator needs it (see the module docstring).

    Parameters
    ----------
    case : Case
        Bearing, assembly, damping and operating point; its defect is ignored.
    race : {"outer", "inner"}
        The race whose defect is sized.
    center_rad : float, optional
        Centre of the candidate defects (outer race); default the centre of the load zone,
        which lies in the direction of the load on the inner ring (270 deg for a downward
        load). An inner-race defect passes through every angle; its quasi-static checks
        put it at the load zone's centre, where it is struck hardest.
    settings : EstimatorSettings, optional
    """

    def __init__(self, case: Case, *, race: str = "outer", center_rad: float | None = None,
                 settings: EstimatorSettings = DEFAULT_SETTINGS) -> None:
        if race not in ("outer", "inner"):
            raise ValueError(f"race {race!r}: use 'outer' or 'inner'")
        self.case = case.with_defect(None)
        self.race = race
        self.settings = settings
        self.center_rad = (case.operating.load_angle_rad if center_rad is None
                           else float(center_rad))
        self.frequencies = characteristic_frequencies(case.bearing, case.operating.shaft_speed_hz)
        #: the ball-pass frequency of the race (Section 2.2): the passes are timed at it
        self.fault_frequency_hz = (self.frequencies.bpfo_hz if race == "outer"
                                   else self.frequencies.bpfi_hz)
        self.spacing_rad = case.bearing.ball_spacing_rad
        self.race_radius_m = race_radius(case.bearing, race)
        self._static_cache: dict = {}
        self._background_cache: dict = {}
        self._response: RoughnessResponse | None = None

    def through(self, path) -> ForwardModel:
        """This model seen through the transfer path ``path`` (None: the ring itself)."""
        return ForwardModel(replace(self.case, transfer_path=path), race=self.race,
                            center_rad=self.center_rad, settings=self.settings)

    # --- frequencies and bands ----------------------------------------------------------
    def bearing_mode_range(self) -> tuple[float, float]:
        """Lowest and highest frequency (Hz) of the defect-free bearing modes ``x2, y2``
        over a ball pass (Section 3.4)."""
        c = self.case
        key = (c.bearing, c.assembly, c.operating, c.damping, self.settings.band_cage_steps)
        if key not in _MODE_RANGE_CACHE:
            f = modal_analysis(c, cage_steps=self.settings.band_cage_steps
                               ).frequency_hz(["x2", "y2"])
            _MODE_RANGE_CACHE[key] = (float(f.min()), float(f.max()))
        return _MODE_RANGE_CACHE[key]

    def analysis_band(self, sample_rate_hz: float) -> tuple[float, float]:
        """Analysis band around the bearing modes: ``band_low_factor`` of their lowest to
        ``band_high_factor`` of their highest frequency, below Nyquist and above the
        defect's own low envelope lines."""
        st = self.settings
        f_min, f_max = self.bearing_mode_range()
        return (max(st.band_low_factor * f_min, st.band_min_pass_harmonics
                    * self.fault_frequency_hz),
                min(st.band_high_factor * f_max, st.band_nyquist_fraction * sample_rate_hz))

    def required_band_top(self) -> float:
        """Highest frequency a record must resolve: the highest bearing mode with a margin
        (a defect lowers the y modes; the x modes rise a little)."""
        return self.settings.required_band_margin * self.bearing_mode_range()[1]

    def healthy_band_rms(self, sample_rate_hz: float, band, present: tuple[bool, bool]
                         ) -> float:
        """Mode-band RMS (m/s^2) that the defect-free model predicts in the channels the
        record has (``present``), for the healthy/faulty decision."""
        c, st = self.case, self.settings
        key = (c.bearing, c.assembly, c.operating, c.damping, sample_rate_hz, band, present,
               st.settle_s, st.healthy_duration_s)
        if key not in _HEALTHY_CACHE:
            steady = replace(c, operating=replace(c.operating, slip_percent=0.0))
            res = simulate_batch([steady], duration_s=st.settle_s + st.healthy_duration_s,
                                 sample_rate_hz=sample_rate_hz)[0]
            # the outer ring's level, without a transfer path: an identified path's
            # common level is arbitrary (normalised to a direct gain of 1), and the fault
            # check must not depend on it
            a = res.sensor_acceleration[int(st.settle_s * sample_rate_hz):]
            filt, _ = combined_envelope([a[:, i] if present[i] else None for i in range(2)],
                                        sample_rate_hz, band)
            _HEALTHY_CACHE[key] = max(float(np.std(f)) for f in filt if f is not None)
        return _HEALTHY_CACHE[key]

    def sensor(self, acceleration: np.ndarray, sample_rate_hz: float, *,
               periodic: bool = False) -> np.ndarray:
        """The outer ring's acceleration ``(n, 2)`` as the accelerometer sees it: through
        the case's transfer path (:class:`~spallkit.model.transfer.TransferPath`), if it
        has one; the same array otherwise. ``periodic``: one period of a steady state."""
        path = self.case.transfer_path
        if path is None:
            return acceleration
        return path.apply(acceleration, sample_rate_hz, periodic=periodic, axis=0)

    def tracking_width(self) -> float | None:
        """Half-width of the pass-tracking band, a fraction of the pass frequency: the
        default for the outer race; inside the shaft-rate sidebands for the inner."""
        if self.race == "outer":
            return None
        st = self.settings
        return min(st.tracking_width, st.sideband_tracking_fraction
                   * self.frequencies.shaft_hz / self.fault_frequency_hz)

    # --- what the bearing can carry -----------------------------------------------------
    def defect(self, extent_rad: float, depth_m: float) -> SquareDefect:
        """The square defect (Eq. 5) of a candidate, at the candidate centre (for the
        inner race, its centre at t = 0: it turns with the shaft)."""
        return SquareDefect(extent_rad, depth_m, self.center_rad, race=self.race)

    def loaded_defect(self, extent_rad: float, depth_m: float):
        """The candidate held at the centre of the load zone while the balls pass it: the
        outer race's own defect; for the inner race, its profile (Eq. 5 on the inner
        raceway's radius) on a fixed centre, the worst position for carrying the load and
        the one whose modes the strong events ring at."""
        if self.race == "outer":
            return self.defect(extent_rad, depth_m)
        b = self.case.bearing
        half = 0.5 * extent_rad
        # the profile's ramps are ~a ball radius long over the whole extent; 801 points
        # put several on each ramp for the extents sized (down to half a degree)
        psi = np.linspace(-half, half, 801)
        depth = square_profile(psi, extent_rad=extent_rad, depth_m=depth_m,
                               race_radius_m=self.race_radius_m, ball_radius_m=b.ball_radius_m)
        depth[[0, -1]] = 0.0
        return TabulatedDefect(tuple(psi), tuple(depth), self.case.operating.load_angle_rad)

    def _static(self, extent_rad: float, depth_m: float):
        """Quasi-static solution (Eq. 15) at ``probe_cage_steps`` cage angles over a ball
        spacing, or None when no equilibrium exists; cached (candidates are probed again
        and again)."""
        key = (extent_rad, depth_m)
        if key not in self._static_cache:
            op = self.case.operating
            phi = np.linspace(0.0, self.spacing_rad, self.settings.probe_cage_steps,
                              endpoint=False)
            try:
                self._static_cache[key] = load_distribution(
                    self.case.bearing, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                    cage_angle_rad=phi, defect=self.loaded_defect(extent_rad, depth_m))
            except NoEquilibriumError:
                self._static_cache[key] = None
        return self._static_cache[key]

    def infeasible(self, extent_rad: float, depth_m: float) -> str:
        """Why the bearing cannot carry this candidate, or ``""`` when it can."""
        if not 0.0 < extent_rad < 2 * math.pi:
            return "outside (0, 360) deg"
        if self._static(extent_rad, depth_m) is None:
            return "the balls outside such a defect cannot carry the load"
        return ""

    def floor_depth(self, extent_rad: float) -> float:
        """Depth (m) below which balls over the defect touch its floor (Eq. 15): the
        largest deformation such a ball would have on an intact raceway."""
        probe = self.settings.probe_depth_m
        s = self._static(extent_rad, probe)
        if s is None:  # only the floor can carry such a defect: it always matters
            return probe
        over = s.defect_depth_m >= probe * (1 - 1e-9)
        would = s.deformation_m + s.defect_depth_m
        return float(would[over].max()) if over.any() else 0.0

    def deep_depth(self, extent_rad: float) -> float:
        """A depth (m) at which balls fully destress (the default assumption): a few Hertz
        deflections of the most loaded ball, and deeper than the floor depth."""
        st, op, b = self.settings, self.case.operating, self.case.bearing
        load = math.hypot(op.load_x_N, op.load_y_N)
        deep = st.deep_deflections * reference_deflection(load, b.n_balls,
                                                          b.load_deflection_factor)
        return max(deep, st.floor_margin * self.floor_depth(extent_rad))

    def destress_offset_rad(self) -> float:
        """How far inside an edge a ball de- or restresses, rad of cage travel: where the
        profile of Eq. (5) (a ball of radius ``r`` entering a step) has sunk by the Hertz
        deflection of the most loaded ball."""
        st, op, b = self.settings, self.case.operating, self.case.bearing
        d_ref = reference_deflection(math.hypot(op.load_x_N, op.load_y_N), b.n_balls,
                                     b.load_deflection_factor, stribeck=st.offset_stribeck)
        return 2 * math.sqrt(2 * b.ball_radius_m * d_ref) / self.race_radius_m

    def background(self, meas: Features, scale: float = 1.0) -> dict:
        """Shapes of the machine's stationary response to roughness
        (:class:`~spallkit.model.response.RoughnessResponse`, dashpots on loaded balls)
        on the measured grids: ``channel -> (band PSD shape, ring-down shape)``. With
        ``scale``, that of an assembly whose frequencies are ``scale`` times these."""
        out = {}
        for ch in (0, 1):
            if meas.band_psd[ch] is None:
                continue
            f_band = meas.band_psd[ch][0]
            f_ev = meas.event_freq_hz if meas.event_freq_hz is not None else f_band[:0]
            f = np.concatenate([f_band, f_ev]) / scale
            key = (ch, scale, f.size, float(f[0]) if f.size else 0.0)
            if key not in self._background_cache:
                if self._response is None:
                    self._response = RoughnessResponse(self.case, damped_balls="loaded")
                psd = self._response.psd(np.maximum(f, 1.0))[:, ch]
                if self.case.transfer_path is not None:  # seen through the housing
                    psd = psd * self.case.transfer_path.power(f * scale)
                self._background_cache[key] = (psd[:f_band.size], psd[f_band.size:])
            out[ch] = self._background_cache[key]
        return out

    @property
    def inner_through_path(self) -> bool:
        """An inner-race model seen through the case's transfer path: its timed events
        carry the housing's ring-down (:meth:`timing_caveat`, :meth:`model_std_rad`)."""
        return self.race == "inner" and self.case.transfer_path is not None

    def timing_caveat(self) -> str:
        """Why the record's timed events may not be the defect's own, in words, or "":
        an inner-race defect seen through the case's transfer path
        (``settings.inner_through_path_unsized``)."""
        if self.inner_through_path and self.settings.inner_through_path_unsized:
            return ("an inner-race defect seen through the housing's transfer path, whose "
                    "ring-down can move the timed entry and exit")
        return ""

    def model_std_rad(self) -> float:
        """The model's own error of an extent, rad: the inner race's
        (``inner_model_std_rad``), and its timing through the case's transfer path
        (``inner_path_model_std_rad``), in quadrature; none on the outer race. (A path
        fitted on the record itself, :mod:`spallkit.estimator.housing`, is also the case's
        here; the caller adds its own ``housing_model_std_rad``. The inner race takes no
        such path by default: ``housing_races``.)"""
        if self.race != "inner":
            return 0.0
        path = self.settings.inner_path_model_std_rad if self.inner_through_path else 0.0
        return math.hypot(self.settings.inner_model_std_rad, path)

    def offset_std_rad(self) -> float:
        """Standard uncertainty of the de-/restressing offsets' share (``2 u``) of an
        estimated extent, from the uncertainty of the load-deflection factor and the load:
        ``u`` goes as ``(F / K)^(1/3)`` (Eqs. 5 and 8), so its relative uncertainty is a
        third of theirs combined."""
        st, cal = self.settings, self.case.calibration
        if cal is None or not cal.calibrated:
            s_k, s_f = st.uncalibrated_log_std, 0.0
        else:
            s_k, s_f = cal.log_std_of("load_deflection_factor", 0.0), cal.log_std_of(
                "load_N", 0.0)
        return 2 * self.destress_offset_rad() * math.hypot(s_k, s_f) / 3.0

    def assembly_description(self) -> str:
        """Which assembly the estimate used, in words."""
        cal = self.case.calibration
        if cal is None:
            return "nominal assembly from the case file (not calibrated)"
        if not cal.calibrated:
            return "assembly not calibrated"
        on = ", ".join(cal.records) if cal.records else "records of the machine"
        return f"assembly calibrated on {on}" + (f" ({cal.created_utc})" if cal.created_utc
                                                  else "")

    def mode_bands(self, extent_rad: float, depth_m: float) -> dict:
        """Range (Hz) of the bearing modes x2 and y2 over a ball pass for a candidate
        (Fig. 3b, d), with the defect in the load zone."""
        res = modal_analysis(self.case.with_defect(self.loaded_defect(extent_rad, depth_m)),
                             cage_steps=self.settings.shown_cage_steps)
        return {f"band_{m}_hz": [float(res.frequency_hz(m).min()),
                                 float(res.frequency_hz(m).max())]
                for m in ("x2", "y2")}

    def arc_length_m(self, extent_rad: float) -> float:
        """Length of an arc of the defective raceway, m."""
        return extent_rad * self.race_radius_m

    def synthesizer(self, *, sample_rate_hz: float, band, channels, window_s: float,
                    reference: Features | None = None, memo: dict | None = None):
        """A :class:`Synthesizer` (outer race) or :class:`InnerSynthesizer` of records
        like the given one (``memo``: another's, of the same physics and record)."""
        kind = Synthesizer if self.race == "outer" else InnerSynthesizer
        return kind(self, sample_rate_hz=sample_rate_hz, band=band, channels=channels,
                    window_s=window_s, reference=reference, memo=memo)


def _entry_is_a(tm: EventTiming, phase_entry_s: float, pass_period_s: float) -> bool:
    """In a synthetic record (no slip, ball 1 at 0 at t = 0), is event family A the entry?
    The entry is the event that follows a ball's arrival at the entry edge most closely."""
    def lag(times):
        t = times[np.isfinite(times)]
        if t.size == 0:  # no event timed (they merged): no evidence either way
            return math.inf
        return float(np.median(np.mod(t - phase_entry_s, pass_period_s)))
    return lag(tm.times_a_s) <= lag(tm.times_b_s)


class Synthesizer:
    """Simulates candidate defects like the record: same sample rate, channels and band; no
    slip (its features are averages, which slip does not move).

    Without slip the steady response is periodic in the ball pass (ball ``j + 1`` takes
    the place of ball ``j``), so each candidate is integrated for ``settle_s`` (without
    output) plus one pass at ``M`` samples per pass (``M = round(fs / f_bpo)``), and its
    features are those of that pass repeated without end: filtered, enveloped and tracked
    as a periodic steady state, then tiled into a ``tile_s`` record
    (:func:`~spallkit.estimator.stage1.tiled_envelope`). This costs a tenth of simulating
    the whole record and gives the same features (tested), without filter edges. The
    tiled record is analysed as if sampled at ``fs``: a frequency scale error of at most
    ``1 / (2 M)`` (0.1 % at 32 kHz), well inside the resolution.
    """

    def __init__(self, model: ForwardModel, *, sample_rate_hz: float, band, channels,
                 window_s: float, reference: Features | None = None,
                 memo: dict | None = None) -> None:
        st = model.settings
        self.model = model
        self.base = replace(model.case, operating=replace(model.case.operating,
                                                          slip_percent=0.0))
        self.settings = st
        self.fs, self.band = sample_rate_hz, band
        self.present = [x is not None for x in channels]
        self.window_s = window_s
        #: the measured features: ring-down spectra are then read at its event phases
        #: (aligned mode, see :func:`~spallkit.estimator.compare.measure`)
        self.reference = reference
        #: :meth:`run`'s results by (extent, depth): a search asks for some candidates
        #: again, and a second search of the same physics may share them
        self.memo = {} if memo is None else memo
        self.runs = 0
        self._setup()

    def _setup(self) -> None:
        """The race's own set-up: one steady ball pass, tiled."""
        st, sample_rate_hz = self.settings, self.fs
        self.f_bpo = self.model.frequencies.bpfo_hz
        self.f_cage = self.model.frequencies.cage_hz
        self.samples_per_pass = max(8, int(round(sample_rate_hz / self.f_bpo)))
        # the tiled records are read at fs: their pass rate is then fs / M, not f_bpo
        self.f_pass_read = sample_rate_hz / self.samples_per_pass
        self.settle_passes = int(math.ceil(st.settle_s * self.f_bpo))
        self.n_tile = 1 << int(round(math.log2(st.tile_s * sample_rate_hz)))

    def records(self, extents_rad, depths_m) -> list:
        """The record's channels over each candidate's steady pass (``M`` samples), or None
        where the simulation failed; the features are those of the pass tiled into
        ``n_tile`` samples. Sample 0 is at a whole number of passes after t = 0."""
        return [None if r is None else r[0] for r in self._records(extents_rad, depths_m)]

    def _records(self, extents_rad, depths_m) -> list:
        """:meth:`records`, each as ``(sensor channels, outer-ring channels or None)``:
        the second where the case has a transfer path (what a frequency warp moves,
        :meth:`Features.warped <spallkit.estimator.compare.Features.warped>`)."""
        cases = [self.base.with_defect(self.model.defect(e, d))
                 for e, d in zip(extents_rad, depths_m, strict=True)]
        self.runs += len(cases)
        m, q = self.samples_per_pass, self.settle_passes
        fs_sim = m * self.f_bpo
        # the settling passes are integrated without output
        res = simulate_batch(cases, duration_s=(q + 1) / self.f_bpo + 0.5 / fs_sim,
                             sample_rate_hz=fs_sim, rtol=self.settings.synth_rtol,
                             start_s=q * m / fs_sim)
        out = []
        for r in res:
            if not r.success:
                out.append(None)
                continue
            # the steady pass is periodic: the transfer path filters it exactly by a
            # circular convolution, read at the rate the tiled record is analysed at
            out.append(self._channels(r.sensor_acceleration[:m], periodic=True))
        return out

    def _channels(self, ring: np.ndarray, *, periodic: bool = False) -> tuple:
        """``(sensor channels, outer-ring channels or None)`` of a simulated ``(n, 2)``
        outer-ring acceleration: the present channels, through the case's path."""
        def pick(a):
            return [a[:, i].copy() if self.present[i] else None for i in range(2)]

        seen = self.model.sensor(ring, self.fs, periodic=periodic)
        return pick(seen), (None if seen is ring else pick(ring))

    def tsa(self, extents_rad, depths_m) -> list:
        """Synchronous envelope averages of the candidates (``None`` on failure)."""
        out = []
        for chans in self.records(extents_rad, depths_m):
            if chans is None:
                out.append(None)
                continue
            _, _, env, cycles = tiled_envelope(chans, self.fs, self.band, self.n_tile,
                                               settings=self.settings)
            out.append(time_events(env, self.fs, self.f_pass_read, cycles=cycles,
                                   settings=self.settings).tsa)
        return out

    def run(self, extents_rad, depths_m) -> list:
        """``[(features, entry-exit gap fraction) or None]`` for each candidate: features
        with the entry first, or in aligned mode in the reference's order. Candidates
        synthesized before (``memo``) are not simulated again: a synthesis depends on the
        candidate alone, so the answers are the same."""
        keys = [(float(e), float(d)) for e, d in zip(extents_rad, depths_m, strict=True)]
        new = list(dict.fromkeys(k for k in keys if k not in self.memo))
        if new:
            for k, r in zip(new, self._run([e for e, _ in new], [d for _, d in new]),
                            strict=True):
                self.memo[k] = r
        return [self.memo[k] for k in keys]

    def _run(self, extents_rad, depths_m) -> list:
        records = self._records(extents_rad, depths_m)
        out = []
        spacing = self.model.spacing_rad
        reach = self.settings.event_reach_rad / spacing
        for e, rec in zip(extents_rad, records, strict=True):
            if rec is None:
                out.append(None)
                continue
            syn, t_edge, period = self._measure(e, rec, (e / spacing, reach))
            entry_first = _entry_is_a(syn.timing, t_edge, period)
            if not entry_first and self.reference is None:
                syn = syn.mirrored()
            gap = syn.timing.gap_fraction if entry_first else 1 - syn.timing.gap_fraction
            out.append((syn, gap))
        return out

    def _measure(self, extent_rad: float, rec, geometry):
        """``(features, entry time, pass period)`` of a candidate's steady pass, tiled
        (``rec``: a pair of :meth:`_records`)."""
        # a ball reaches the entry edge when w_c t = phi_f - extent / 2 (mod s), here in
        # the read time scale
        edge = (self.model.center_rad - 0.5 * extent_rad) % self.model.spacing_rad
        t_edge = edge / (2 * math.pi * self.f_cage) * self.f_bpo / self.f_pass_read
        syn = measure(rec[0], self.fs, self.band, self.f_pass_read, window_s=self.window_s,
                      align_to=self.reference, edges=(t_edge, *geometry), tile=self.n_tile,
                      ring=rec[1], settings=self.settings)
        return syn, t_edge, 1.0 / self.f_pass_read


class InnerSynthesizer(Synthesizer):
    """Simulates candidate inner-race defects like the record: same sample rate, channels
    and band, no slip.

    The defect turns with the shaft (Section 2.3), so the response repeats over a shaft
    revolution (the load zone) and, within it, over a pass of the balls over the defect;
    the two periods are incommensurate, so there is no short periodic steady state to
    tile. Each candidate is integrated for ``settle_s`` without output and then for
    ``inner_revolutions`` whole revolutions, starting with the defect opposite the load
    (no strong event at the record's edges, where the filters start), and its features are
    those of that record, measured as the recorded one is, but for its passes, which come
    exactly at the inner race's ball-pass frequency (no slip) and are counted, not
    tracked; they are timed only where the defect is loaded
    (:func:`~spallkit.estimator.stage1.time_events`).
    """

    def _setup(self) -> None:
        """The race's own set-up: whole shaft revolutions, not tiled."""
        st, model = self.settings, self.model
        self.f_pass = model.fault_frequency_hz
        self.f_shaft = model.frequencies.shaft_hz
        self.width = model.tracking_width()
        # a length the FFTs of the envelope and the tracking take quickly (5-smooth)
        self.record_s = scipy.fft.next_fast_len(
            int(math.ceil(st.inner_revolutions / self.f_shaft * self.fs)), real=True
        ) / self.fs
        # the defect's centre at t = 0 that puts it opposite the load when the kept record
        # starts, after settle_s
        self.center0_rad = (model.case.operating.load_angle_rad + math.pi
                            - 2 * math.pi * self.f_shaft * st.settle_s)

    def _records(self, extents_rad, depths_m) -> list:
        """The record's channels over each candidate's ``inner_revolutions`` (None where
        the simulation failed), with the outer ring's as in :meth:`Synthesizer._records`."""
        cases = [self.base.with_defect(SquareDefect(e, d, self.center0_rad, race="inner"))
                 for e, d in zip(extents_rad, depths_m, strict=True)]
        self.runs += len(cases)
        st = self.settings
        res = simulate_batch(cases, duration_s=st.settle_s + self.record_s,
                             sample_rate_hz=self.fs, rtol=st.synth_rtol, start_s=st.settle_s)
        out = []
        for r in res:
            if not r.success:
                out.append(None)
                continue
            out.append(self._channels(r.sensor_acceleration))
        return out

    def tsa(self, extents_rad, depths_m) -> list:
        """Synchronous envelope averages of the candidates (``None`` on failure)."""
        st = self.settings
        out = []
        for chans in self.records(extents_rad, depths_m):
            if chans is None:
                out.append(None)
                continue
            _, env = combined_envelope(chans, self.fs, self.band)
            cycles = np.arange(env.size) * (self.f_pass / self.fs)  # no slip: counted
            out.append(time_events(env, self.fs, self.f_pass, cycles=cycles,
                                   loaded_only=True, settings=st).tsa)
        return out

    def _entry_time_s(self, extent_rad: float) -> float:
        """When a ball reaches the entry edge, mod a pass, in the kept record's time.

        Ball ``j`` sits at ``j s + w_c t`` and the defect's centre at ``phi_f0 + w_s t``
        (Section 2.3): the balls move backwards over the defect at ``w_s - w_c`` and enter
        it at its leading edge, ``+extent / 2`` from the centre."""
        s = self.model.spacing_rad
        w_rel = 2 * math.pi * (self.f_shaft - self.model.frequencies.cage_hz)
        t_edge = ((-self.center0_rad - 0.5 * extent_rad) % s) / w_rel
        return (t_edge - self.settings.settle_s) % (1.0 / self.f_pass)

    def _measure(self, extent_rad: float, rec, geometry):
        """``(features, entry time, pass period)`` of a candidate's record."""
        t_edge = self._entry_time_s(extent_rad)
        syn = measure(rec[0], self.fs, self.band, self.f_pass, window_s=self.window_s,
                      align_to=self.reference, edges=(t_edge, *geometry),
                      tracking_width=self.width, loaded_only=True, steady=True,
                      ring=rec[1], settings=self.settings)
        return syn, t_edge, 1.0 / self.f_pass

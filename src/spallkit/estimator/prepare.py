"""Stage 1 on a measured record: what the diagnosis and the envelope analysis find in it.

The record is checked, decimated to the mode band and its start-up transient skipped; the
fault is named by :func:`spallkit.diagnose.diagnose`, and an outer-race fault is
confirmed in the rigid-body mode band (its level well above what the defect-free model
predicts) and its events are timed with :mod:`spallkit.estimator.stage1`'s tools. This
module sits above :mod:`spallkit.estimator.forward`, which it asks for the mode band and
the healthy level; :mod:`~spallkit.estimator.stage1` itself knows no machine.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal as ss

from ..errors import SignalError
from ..io import Signal
from ..signal import combined_envelope
from .forward import ForwardModel
from .recording import check_signal
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .stage1 import FaultCheck, Stage1Result, fault_check, settled_start, time_events, track_passes


def _diagnosis(signal: Signal, model: ForwardModel):
    """What :func:`spallkit.diagnose.diagnose` finds in the record (outer race, inner race,
    ball or none; the cage needs longer records than sizing does), or None where the record
    cannot be diagnosed (then the mode band's own line test decides)."""
    from ..diagnose import diagnose

    case = model.case
    try:
        return diagnose(signal, case.bearing, shaft_speed_hz=case.operating.shaft_speed_hz,
                        families=("BPFO", "BPFI", "BSF"))
    except SignalError:
        return None


def run_stage1(signal: Signal, model: ForwardModel, *,
               settings: EstimatorSettings = DEFAULT_SETTINGS) -> Stage1Result:
    """Prepare a record and apply envelope analysis to it (see the module docstring).

    Parameters
    ----------
    signal : Signal
        The record, one or both channels.
    model : ForwardModel
        The machine (:class:`spallkit.estimator.forward.ForwardModel`).

    Returns
    -------
    Stage1Result
        With ``timing`` where an outer-race fault was detected.

    Raises
    ------
    SignalError
        For records unfit for analysis (checked before any work).
    """
    st = settings
    fs = signal.sample_rate_hz
    freqs = model.frequencies
    check_signal(signal, f_bpo_hz=freqs.bpfo_hz, band_top_hz=model.required_band_top(),
                 min_passes=st.min_passes)
    band = model.analysis_band(fs)
    raw = [None if x is None else np.asarray(x, dtype=float) for x in signal.channels]
    q = int(fs // (st.analysis_oversampling * band[1]))
    if q >= 2:  # all analysis is in the mode band: a faster rate only costs time
        raw = [None if x is None else ss.decimate(x, q, ftype="fir", zero_phase=True)
               for x in raw]
        fs /= q
        band = model.analysis_band(fs)
    skip = settled_start(raw, fs, band, freqs.bpfo_hz, settings=st)
    channels = [None if x is None else x[skip:] for x in raw]
    filtered, env = combined_envelope(channels, fs, band)
    fc = fault_check(env, fs, f_bpo_hz=freqs.bpfo_hz, f_bpi_hz=freqs.bpfi_hz, settings=st)
    diagnosis = _diagnosis(signal, model)
    kind = None if diagnosis is None else diagnosis.fault
    if diagnosis is not None and diagnosis.fault != "none":
        # the fault is named by the diagnosis (every family, the whole record); the mode
        # band's own line gives the frequency the passes are tracked at
        found = diagnosis.fault == "outer race"
        fc = FaultCheck(found, fc.frequency_hz, fc.prominence_db, fc.bpfi_prominence_db,
                        fc.message if found else
                        "no outer-race fault to size: " + diagnosis.message)
    elif diagnosis is not None:
        # the diagnosis found no family in its own bands; the rigid-body mode band, which
        # the model knows and the diagnosis does not, may still show the outer race
        if fc.detected:
            kind = "outer race"
        else:
            fc = FaultCheck(False, fc.frequency_hz, fc.prominence_db, fc.bpfi_prominence_db,
                            diagnosis.message)
    info = {"detected": fc.detected, "frequency_hz": fc.frequency_hz,
            "expected_hz": freqs.bpfo_hz, "prominence_db": fc.prominence_db,
            "bpfi_prominence_db": fc.bpfi_prominence_db,
            "type": kind,
            "diagnosis": None if diagnosis is None else diagnosis.message}
    healthy = model.healthy_band_rms(fs, band, tuple(x is not None for x in channels))
    level = max(float(np.std(f)) for f in filtered if f is not None)
    info["band_rms_m_per_s2"] = level
    info["healthy_band_rms_m_per_s2"] = healthy
    if fc.detected and level < st.healthy_margin * healthy:
        margin_db = 20 * math.log10(st.healthy_margin)
        fc = FaultCheck(False, fc.frequency_hz, fc.prominence_db, fc.bpfi_prominence_db, (
            f"no outer-race fault: the mode-band level {level:.3g} m/s^2 is not "
            f"{margin_db:.0f} dB above what the defect-free model predicts "
            f"({healthy:.3g} m/s^2)"))
        info["detected"] = False
        info["type"] = "none"  # the line series is the defect-free bearing's own
    result = Stage1Result(sample_rate_hz=fs, band_hz=band, skip_s=skip / fs,
                          channels=channels, filtered=filtered, envelope=env, fault=fc,
                          fault_info=info)
    if not fc.detected:
        return result
    cycles = track_passes(env, fs, fc.frequency_hz, settings=st)
    timing = time_events(env, fs, fc.frequency_hz, cycles=cycles, settings=st)
    return Stage1Result(**{**result.__dict__, "cycles": cycles, "timing": timing})

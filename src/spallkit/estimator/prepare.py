"""Stage 1 on a measured record: what the diagnosis and the envelope analysis find in it.

The record is checked, and :func:`spallkit.diagnose.diagnose` names the fault and measures
the shaft speed (:func:`diagnose_record`); the race to size follows from it and from the
case file's hint (:func:`race_to_size`), and the speed to size at from its measurement
(:func:`sizing_speed`). :func:`run_stage1` then decimates the record to the mode band,
skips its start-up transient, confirms the race's fault in the rigid-body mode band (its
level well above what the defect-free model predicts) and times its events with
:mod:`spallkit.estimator.stage1`'s tools. This module sits above
:mod:`spallkit.estimator.forward`, which it asks for the mode band and the healthy level;
:mod:`~spallkit.estimator.stage1` itself knows no machine.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.signal as ss

from ..errors import SignalError
from ..io import Signal
from ..model.params import Case
from ..signal import combined_envelope
from .forward import ForwardModel
from .recording import check_signal
from .settings import DEFAULT_SETTINGS, EstimatorSettings
from .stage1 import (
    FaultCheck,
    FaultEvidence,
    Stage1Result,
    fault_check,
    settled_start,
    time_events,
    track_passes,
)

#: the diagnosis' fault names of the races that are sized
RACES = {"outer race": "outer", "inner race": "inner"}
#: faults that are reported but not sized
UNSIZED = {"ball": "ball fault", "cage": "cage fault"}


def check_record(signal: Signal, model: ForwardModel, *,
                 settings: EstimatorSettings = DEFAULT_SETTINGS) -> None:
    """Refuse a record unfit for sizing, before any work: it must hold ``min_passes``
    outer-race ball passes (the slower of the two races') and resolve the mode band."""
    check_signal(signal, f_pass_hz=model.frequencies.bpfo_hz,
                 band_top_hz=model.required_band_top(), min_passes=settings.min_passes)


def diagnose_record(signal: Signal, case: Case):
    """What :func:`spallkit.diagnose.diagnose` finds in the record (outer race, inner race,
    ball or none, and the shaft speed; the cage needs longer records than sizing does), or
    None where the record cannot be diagnosed (then the mode band's own line test
    decides)."""
    from ..diagnose import diagnose

    try:
        return diagnose(signal, case.bearing, shaft_speed_hz=case.operating.shaft_speed_hz,
                        families=("BPFO", "BPFI", "BSF"))
    except SignalError:
        return None


def race_to_size(diagnosis, hint: str | None) -> tuple[str | None, str]:
    """``(race, why)``: the race whose defect is to be sized, from the diagnosis and the
    case file's ``[defect] race`` (a hint), or None with the reason in words.

    * An outer- or inner-race fault is sized on its race, unless the hint names the other
      race: then the record contradicts the case file and is refused, the evidence quoted.
    * A ball or cage fault is reported and never sized as a race defect.
    * Where the diagnosis finds no fault (or cannot run), the hint's race (default the
      outer) is tried: the rigid-body mode band, which the diagnosis does not know, may
      still show it.
    """
    if diagnosis is None or diagnosis.fault == "none":
        return hint or "outer", ""
    if diagnosis.fault in UNSIZED:
        return None, f"{UNSIZED[diagnosis.fault]}: its size is not estimated ({diagnosis.message})"
    race = RACES[diagnosis.fault]
    if hint is not None and hint != race:
        return None, (f"the record contradicts the case file's [defect] race = \"{hint}\": "
                      f"{diagnosis.message}; remove [defect] from the case file to size the "
                      "race the record shows")
    return race, ""


def sizing_speed(diagnosis, nominal_hz: float, *,
                 settings: EstimatorSettings = DEFAULT_SETTINGS) -> tuple[float, str]:
    """``(shaft speed in Hz, its source)``: the diagnosis' measured mean speed (from the
    tachometer or the shaft lines, :func:`spallkit.signal.track_speed`) where it differs
    from the nominal by more than ``speed_update_fraction``; the nominal otherwise.

    Where no speed was measured (a machine without shaft lines), a race fault's own line
    gives it: its frequency is a fixed order of the shaft speed (Section 2.2), so a line
    further than ``fault_line_speed_fraction`` from where the nominal speed puts it
    (further than slip moves it) says the shaft runs that much faster or slower (source
    ``"fault line"``)."""
    if diagnosis is None:
        return float(nominal_hz), "case"
    if diagnosis.shaft_speed.source == "case":
        family = {"outer race": "BPFO", "inner race": "BPFI"}.get(diagnosis.fault)
        if family is None or diagnosis.fault_frequency_hz is None:
            return float(nominal_hz), "case"
        from_line = diagnosis.fault_frequency_hz / diagnosis.orders.fundamental(family)
        if abs(from_line / nominal_hz - 1.0) <= settings.fault_line_speed_fraction:
            return float(nominal_hz), "case"
        return float(from_line), "fault line"
    measured = diagnosis.shaft_speed.mean_hz
    if abs(measured / nominal_hz - 1.0) <= settings.speed_update_fraction:
        return float(nominal_hz), diagnosis.shaft_speed.source
    return float(measured), diagnosis.shaft_speed.source


def run_stage1(signal: Signal, model: ForwardModel, *, diagnosis=None,
               speed_source: str | None = None,
               settings: EstimatorSettings = DEFAULT_SETTINGS) -> Stage1Result:
    """Prepare a record and apply envelope analysis to it for the model's race (see the
    module docstring).

    Parameters
    ----------
    signal : Signal
        The record, one or both channels.
    model : ForwardModel
        The machine and the race sized (:class:`spallkit.estimator.forward.ForwardModel`).
    diagnosis : DiagnosisResult, optional
        The record's diagnosis (:func:`diagnose_record`); made here unless given.
    speed_source : str, optional
        Where the model's speed came from (:func:`sizing_speed`); default the
        diagnosis' speed's source.

    Returns
    -------
    Stage1Result
        With ``timing`` where a fault of the model's race was detected.

    Raises
    ------
    SignalError
        For records unfit for analysis (checked before any work).
    """
    st = settings
    fs = signal.sample_rate_hz
    freqs = model.frequencies
    check_record(signal, model, settings=st)
    if diagnosis is None:
        diagnosis = diagnose_record(signal, model.case)
    if speed_source is None:
        speed_source = "case" if diagnosis is None else diagnosis.shaft_speed.source
    outer = model.race == "outer"
    f_fault = model.fault_frequency_hz
    f_other = freqs.bpfi_hz if outer else freqs.bpfo_hz
    band = model.analysis_band(fs)
    raw = [None if x is None else np.asarray(x, dtype=float) for x in signal.channels]
    q = int(fs // (st.analysis_oversampling * band[1]))
    if q >= 2:  # all analysis is in the mode band: a faster rate only costs time
        raw = [None if x is None else ss.decimate(x, q, ftype="fir", zero_phase=True)
               for x in raw]
        fs /= q
        band = model.analysis_band(fs)
    # an inner-race fault's level swings with the load zone, once a shaft revolution
    skip = settled_start(raw, fs, band, f_fault if outer else freqs.shaft_hz, settings=st)
    channels = [None if x is None else x[skip:] for x in raw]
    filtered, env = combined_envelope(channels, fs, band)
    fc = fault_check(env, fs, fault_hz=f_fault, other_hz=f_other, race=model.race,
                     settings=st)
    kind = None if diagnosis is None else diagnosis.fault
    name = "outer-race" if outer else "inner-race"
    if diagnosis is not None and diagnosis.fault != "none":
        # the fault is named by the diagnosis (every family, the whole record); the mode
        # band's own line gives the frequency the passes are tracked at
        found = RACES.get(diagnosis.fault) == model.race
        fc = replace(fc, detected=found, message=fc.message if found else
                     f"no {name} fault to size: " + diagnosis.message)
    elif diagnosis is not None:
        # the diagnosis found no family in its own bands; the rigid-body mode band, which
        # the model knows and the diagnosis does not, may still show the race's fault
        if fc.detected:
            kind = "outer race" if outer else "inner race"
        else:
            fc = replace(fc, message=diagnosis.message)
    healthy = model.healthy_band_rms(fs, band, tuple(x is not None for x in channels))
    level = max(float(np.std(f)) for f in filtered if f is not None)
    if fc.detected and level < st.healthy_margin * healthy:
        margin_db = 20 * math.log10(st.healthy_margin)
        fc = FaultCheck(False, fc.frequency_hz, fc.prominence_db, fc.other_prominence_db, (
            f"no {name} fault: the mode-band level {level:.3g} m/s^2 is not "
            f"{margin_db:.0f} dB above what the defect-free model predicts "
            f"({healthy:.3g} m/s^2)"))
        kind = "none"  # the line series is the defect-free bearing's own
    info = FaultEvidence(
        detected=fc.detected, type=kind, race=model.race if fc.detected else None,
        frequency_hz=fc.frequency_hz, expected_hz=f_fault, shaft_speed_hz=freqs.shaft_hz,
        speed_source=speed_source, prominence_db=fc.prominence_db,
        other_race_prominence_db=fc.other_prominence_db,
        diagnosis=None if diagnosis is None else diagnosis.message,
        band_rms_m_per_s2=level, healthy_band_rms_m_per_s2=healthy)
    result = Stage1Result(sample_rate_hz=fs, band_hz=band, skip_s=skip / fs,
                          channels=channels, filtered=filtered, envelope=env, fault=fc,
                          fault_info=info)
    if not fc.detected:
        return result
    cycles = track_passes(env, fs, fc.frequency_hz, width=model.tracking_width(), settings=st)
    timing = time_events(env, fs, fc.frequency_hz, cycles=cycles, loaded_only=not outer,
                         settings=st)
    return Stage1Result(**{**result.__dict__, "cycles": cycles, "timing": timing})

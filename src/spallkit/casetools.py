"""Working with case files: an annotated template, a check that prints what a case implies,
and the sanity checks of a record before it is simulated.

* :func:`case_template` is the text of ``spallkit case template``: every key of every table
  with its meaning, allowed range and default; the paper's values where it has them, the
  other keys commented out.
* :func:`case_report` is what ``spallkit case check FILE`` prints: the characteristic
  frequencies (f_c, BPFO, BPFI, BSF), the static load distribution, the defect and the
  rigid-body modes.
* :func:`check_record` refuses a simulation whose record would be empty, aliased or too
  large for the machine's memory (:mod:`spallkit.io.memory`), before it runs;
  :func:`record_bytes` is the memory a record of the case needs.
"""

from __future__ import annotations

import math
import tomllib
import typing
from typing import Any

from .casefile import CaseFile, paper_case_text
from .errors import SpallkitError
from .io.memory import available_bytes, piece_samples
from .validation import range_text

#: What each key means (units are in the key names).
DOCS: dict[str, str] = {
    "bearing": "the bearing's geometry and Hertz contacts (the paper's Table 1)",
    "bearing.n_balls": "number of balls N_b",
    "bearing.ball_radius_mm": "ball radius R_b; or ball_diameter_mm, not both",
    "bearing.ball_diameter_mm": "ball diameter 2 R_b, as catalogues give it; or "
                                "ball_radius_mm",
    "bearing.pitch_radius_mm": "pitch radius R_p (axis to ball centres); or "
                               "pitch_diameter_mm, not both",
    "bearing.pitch_diameter_mm": "pitch diameter 2 R_p, as catalogues give it; or "
                                 "pitch_radius_mm",
    "bearing.clearance_um": "radial clearance c (negative: preload)",
    "bearing.contact_angle_deg": "unloaded contact angle alpha_0 (enters the kinematics only)",
    "bearing.load_deflection_factor": "K of Q = K delta^1.5 in N/m^1.5 (steel ball bearings "
                                      "~1e8 to 1e11)",
    "assembly": "ring masses and the support of the outer ring (Eqs. 13, 14)",
    "assembly.inner_mass_kg": "inner ring + shaft, m_i",
    "assembly.outer_mass_kg": "outer ring + support structure, m_o",
    "assembly.support_stiffness_x_N_per_m": "support stiffness k_ox",
    "assembly.support_stiffness_y_N_per_m": "support stiffness k_oy",
    "assembly.support_damping_x_Ns_per_m": "support damping c_ox",
    "assembly.support_damping_y_Ns_per_m": "support damping c_oy",
    "damping": "contact damping of Eq. (9)",
    "damping.contact_damping_ratio": "defect-free c_yy / mean k_yy; or "
                                     "contact_damping_Ns_per_m, not both",
    "damping.contact_damping_Ns_per_m": "the contact damping constant c itself",
    "damping.contact_damping_rate": "\"total\": d(delta)/dt of Eq. (7) with the travel over "
                                    "the defect; \"relative\": ring velocities only",
    "operating": "the operating point",
    "operating.shaft_speed_hz": "shaft speed f_s",
    "operating.load_x_N": "static load on the inner ring, horizontal",
    "operating.load_y_N": "static load on the inner ring, vertical (negative: downward)",
    "operating.slip_percent": "random cage-speed fluctuation, percent of nominal",
    "operating.seed": "seed of the slip's random draw",
    "defect": "the defect (leave the table out for a bearing whose defect is to be "
              "estimated)",
    "defect.race": "\"outer\" or \"inner\"",
    "defect.shape": "\"square\" (extent_deg, depth_um) or \"tabulated\" "
                    "(profile_angle_deg, profile_depth_um)",
    "defect.extent_deg": "circumferential extent Delta phi_f",
    "defect.depth_um": "depth h",
    "defect.center_deg": "centre phi_f (270: the bottom, the load zone of a downward load)",
    "defect.profile_angle_deg": "tabulated profile: angles from the centre, increasing",
    "defect.profile_depth_um": "tabulated profile: the depth at each of those angles",
    "simulation": "the simulated record",
    "simulation.duration_s": "record length",
    "simulation.sample_rate_hz": "output rate: at least twice the highest rigid-body mode",
    "simulation.rtol": "relative tolerance of the integrator",
    "simulation.initial_cage_angle_deg": "cage angle at t = 0",
    "spectrum": "averaged (Welch) spectra",
    "spectrum.window": "window of the Welch segments",
    "spectrum.resolution_hz": "frequency resolution (segments of fs / resolution samples)",
    "resonator": "optional high-frequency resonator on the outer ring, where the "
                 "accelerometer then sits (off without this table)",
    "resonator.enabled": "false keeps the table but switches the resonator off",
    "resonator.mass_kg": "resonator mass",
    "resonator.frequency_hz": "its natural frequency",
    "resonator.damping_ratio": "its damping ratio",
    "transfer_path": "the housing between the outer ring and the accelerometer: "
                     "structural modes the estimator's synthesis passes every candidate "
                     "through (written by spallkit calibrate; off without this table)",
    "transfer_path.frequency_hz": "natural frequency of each housing mode",
    "transfer_path.damping_ratio": "damping ratio of each mode",
    "transfer_path.gain": "modal gain g of each mode in T = d + sum g w^2 / (w^2 - W^2 + "
                          "2 i zeta w W)",
    "transfer_path.direct_gain": "direct term d (1: the common level is free)",
    "transfer_path.frequency_hz_std": "standard uncertainty of each frequency",
    "transfer_path.damping_ratio_std": "standard uncertainty of each damping ratio",
    "transfer_path.gain_std": "standard uncertainty of each gain",
    "transfer_path.method": "how it was identified (provenance)",
    "transfer_path.records": "the records it was identified from",
}

#: Tables left out of the template (written by commands, not by hand).
_NOT_IN_TEMPLATE = ("calibration",)


def _bounds(info) -> str:
    """``"range (0, 360)"`` from a field's annotated_types metadata, or ``""``."""
    metadata = list(info.metadata)
    for arg in typing.get_args(info.annotation):  # Optional[Annotated[...]]
        if typing.get_origin(arg) is typing.Annotated:
            metadata += list(arg.__metadata__)
    text = range_text(metadata, fmt=lambda v: f"{v:g}")
    return f"range {text}" if text else ""


def _value(item: Any) -> str:
    from .io.toml import toml_value

    return toml_value(item)


def case_template() -> str:
    """An annotated case file: the paper's case (Section 4.1), every key explained.

    Examples
    --------
    >>> text = case_template()
    >>> "ball_diameter_mm" in text and "load_deflection_factor = 7.93e9" in text
    True
    >>> from spallkit.casefile import parse_case
    >>> parse_case(tomllib.loads(text)).bearing.n_balls  # it is a valid case file
    9
    """
    paper = tomllib.loads(paper_case_text())
    raw_lines = {line.split("=")[0].strip(): line.split("#")[0].split("=", 1)[1].strip()
                 for line in paper_case_text().splitlines()
                 if "=" in line and not line.lstrip().startswith("#")}
    out = ["# spallkit case file (TOML). Units are part of every key name; a table or key",
           "# left out takes its default. Values: the paper's case study (Section 4.1).",
           "# Check a case with: spallkit case check FILE", ""]
    for table, field in CaseFile.model_fields.items():
        if table in _NOT_IN_TEMPLATE:
            continue
        model = _model_of(field.annotation)
        present = table in paper
        out.append(f"# {DOCS.get(table, table)}")
        out.append(f"[{table}]" if present else f"# [{table}]")
        for key, info in model.model_fields.items():
            doc = DOCS.get(f"{table}.{key}", "")
            rng = _bounds(info)
            note = "; ".join(p for p in (doc, rng) if p)
            if present and key in paper[table]:
                line = f"{key} = {raw_lines.get(key, _value(paper[table][key]))}"
            else:
                default = _alternative(paper, table, key)
                if default is None:
                    default = None if info.is_required() else info.default
                line = f"# {key} = {_value(default)}" if default not in (None, [], {}) \
                    else f"# {key} ="
                if not present:
                    line = "# " + line.removeprefix("# ")
            out.append(f"{line:<40} # {note}" if note else line)
        out.append("")
    out.append("# [calibration] is written by spallkit calibrate (see the README).")
    return "\n".join(out) + "\n"


def _model_of(annotation):
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if args else annotation


def _alternative(paper: dict, table: str, key: str):
    """The diameter that matches the paper's radius (and so on), for commented-out keys."""
    pairs = {"ball_diameter_mm": "ball_radius_mm", "pitch_diameter_mm": "pitch_radius_mm"}
    if table == "bearing" and key in pairs and pairs[key] in paper.get("bearing", {}):
        return round(2.0 * paper["bearing"][pairs[key]], 6)
    if table == "damping" and key == "contact_damping_Ns_per_m":
        return 158.1
    return None


# --- what a case implies ---------------------------------------------------------------------

def highest_mode_hz(case) -> tuple[str, float]:
    """``(name, Hz)`` of the highest natural frequency of the case's modes (over a coarse
    cage grid), the resonator's if it has one; the defect-free bearing's where the defect
    has no equilibrium at some cage angle."""
    from .errors import NoEquilibriumError
    from .model.modes import modal_analysis

    try:
        summary = modal_analysis(case, cage_steps=36).summary()
    except NoEquilibriumError:
        summary = modal_analysis(case.with_defect(None), cage_steps=36).summary()
    name, f = max(((n, m["f_max_hz"]) for n, m in summary["modes"].items()),
                  key=lambda p: p[1])
    if case.resonator is not None and case.resonator.frequency_hz > f:
        return "resonator", case.resonator.frequency_hz
    return name, f


def record_bytes(case, n_samples: int, *, netcdf: bool) -> float:
    """Memory a simulation of ``n_samples`` needs, in bytes: the integrator's state,
    accelerations and contact forces, plus the labelled dataset for a netCDF output."""
    n_state = 12 if case.resonator is not None else 8
    nb = case.bearing.n_balls
    per_sample = n_state + n_state // 2 + nb  # what the integrator keeps
    per_sample += (6 * nb + 2 * n_state + 4) if netcdf else 6  # dataset or CSV columns
    return 8.0 * per_sample * n_samples * 1.2  # and the temporaries of the writers


def segment_samples(case, n_samples: int, *, netcdf: bool) -> int:
    """Samples per piece of a record streamed to disk, within the memory budget of
    :func:`spallkit.io.memory.piece_samples`."""
    return piece_samples(record_bytes(case, 1, netcdf=netcdf), n_samples)


def check_record(case, duration_s: float, sample_rate_hz: float, *, duration_from: str,
                 rate_from: str, netcdf: bool = False, streamed: bool = False) -> int:
    """Refuse a record that would be empty, aliased or (unless it is ``streamed`` to disk
    in pieces) too large for memory; return its number of samples.

    ``duration_from`` and ``rate_from`` name where the values came from
    (``"--duration"``, ``"[simulation] sample_rate_hz"``) for the message.
    """
    n = int(math.ceil(duration_s * sample_rate_hz - 1e-9))
    if n < 2:
        raise SpallkitError(f"{duration_from} {duration_s:g} s at {sample_rate_hz:g} Hz gives "
                            f"{max(n, 0)} sample{'s' if n != 1 else ''}; give at least "
                            f"{2.0 / sample_rate_hz:.3g} s (a record needs 2 samples)")
    name, f_top = highest_mode_hz(case)
    if sample_rate_hz < 2.0 * f_top:
        raise SpallkitError(
            f"{rate_from} {sample_rate_hz:g} Hz is below twice the highest mode ({name} up "
            f"to {f_top:.0f} Hz): the record would be aliased; give at least "
            f"{2.0 * f_top:.0f} Hz (the paper uses 32768)")
    need = record_bytes(case, n, netcdf=netcdf)
    free = None if streamed else available_bytes()
    if free is not None and need > free:
        fit = duration_s * free / need
        raise SpallkitError(
            f"{duration_s:g} s at {sample_rate_hz:g} Hz ({n} samples) needs about "
            f"{need / 2**30:.3g} GiB of memory and {free / 2**30:.3g} GiB are available; "
            f"simulate at most ~{fit:.3g} s at a time, or a lower rate")
    return n


def case_report(case) -> dict[str, Any]:
    """What ``spallkit case check`` prints: derived quantities of a valid case, in SI
    units with the unit in every key."""
    from .model.bearing import characteristic_frequencies
    from .model.contact import reference_deflection
    from .model.quasistatic import load_distribution

    b, op = case.bearing, case.operating
    freq = characteristic_frequencies(b, op.shaft_speed_hz)
    load = math.hypot(op.load_x_N, op.load_y_N)
    free = load_distribution(b, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                             cage_angle_rad=[0.0])
    q = free.load_N[0]
    deflection = free.deformation_m[0]
    report: dict[str, Any] = {
        "n_balls": b.n_balls,
        "ball_diameter_m": 2.0 * b.ball_radius_m,
        "pitch_diameter_m": 2.0 * b.pitch_radius_m,
        "load_N": load,
        "load_direction_deg": math.degrees(op.load_angle_rad),
        "frequencies_hz": {"shaft": freq.shaft_hz, "cage (FTF)": freq.cage_hz,
                           "BPFO": freq.bpfo_hz, "BPFI": freq.bpfi_hz,
                           "BSF (ball spin)": freq.ball_spin_hz},
        "static_load": {
            "ball_angle_deg": [math.degrees(a) % 360.0 for a in free.ball_angle_rad[0]],
            "load_N": [float(v) for v in q],
            "deflection_m": [float(max(v, 0.0)) for v in deflection],
            "max_load_N": float(q.max()),
            "stribeck_max_load_N": 4.37 * load / b.n_balls,
            "max_deflection_m": float(deflection.max()),
            "max_deflection_of_ball_radius": float(deflection.max() / b.ball_radius_m),
            "loaded_balls": int((q > 0).sum()),
            "reference_deflection_m": reference_deflection(load, b.n_balls,
                                                           b.load_deflection_factor),
        },
    }
    d = case.defect
    if d is not None:
        report["defect"] = {"race": d.race, "extent_deg": math.degrees(d.extent_rad),
                            "extent_mm": d.extent_rad * (b.outer_race_radius_m if d.race
                                                         == "outer" else
                                                         b.inner_race_radius_m) * 1e3,
                            "depth_um": d.max_depth_m * 1e6,
                            "center_deg": math.degrees(d.center_rad)}
    from .model.modes import modal_analysis

    summary = modal_analysis(case, cage_steps=72).summary()
    report["balls_in_defect"] = summary["balls_in_defect"]
    report["modes_hz"] = {k: [m["f_min_hz"], m["f_max_hz"]] for k, m in
                          summary["modes"].items()}
    sim = case.simulation
    report["simulation"] = {"duration_s": sim.duration_s, "sample_rate_hz": sim.sample_rate_hz,
                            "samples": int(math.ceil(sim.duration_s * sim.sample_rate_hz
                                                     - 1e-9)),
                            "nyquist_ok": sim.sample_rate_hz >= 2.0 * max(
                                hi for _, hi in report["modes_hz"].values())}
    return report

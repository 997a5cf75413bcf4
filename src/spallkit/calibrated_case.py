"""The calibrated case file: the same format as the nominal one, with the fitted values,
their standard uncertainties, and the provenance in a comment and in ``[calibration]``."""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

from .calibration.fit import CalibrationResult
from .casefile import read_case_file
from .io.toml import toml_text


def calibrated_case_text(source: dict[str, Any], result: CalibrationResult, *,
                         source_name: str, version: str) -> str:
    """TOML of the nominal case file ``source`` (as read) with the calibration applied.

    Fitted values replace the nominal ones in their tables (the load's magnitude scales
    both load components); ``[calibration]`` keeps what the user said (``fixed``,
    ``priors``) and records the outcome (``calibrated``, ``records``, ``created_utc``,
    ``residual_rms``, ``fitted``, ``[calibration.uncertainty]``). The text is validated
    as a case file before it is returned.
    """
    data = copy.deepcopy(source)
    fitted = [p for p in result.parameters if p.fitted]
    for p in fitted:
        table = data.setdefault(p.table, {})
        if p.key == "load_N":
            f = p.value / p.nominal
            for key in ("load_x_N", "load_y_N"):
                if key in table:
                    table[key] = table[key] * f
        else:
            table[p.key] = float(f"{p.value:.6g}")
    cal = dict(data.get("calibration", {}))
    cal.update({"calibrated": True, "records": list(result.records),
                "created_utc": result.created_utc,
                "residual_rms": round(result.residual_rms, 4),
                "fitted": [p.key for p in fitted],
                "uncertainty": {p.key: _sig(p.std) for p in fitted}})
    data["calibration"] = cal
    path = result.case.transfer_path
    if path is not None:
        data["transfer_path"] = {
            "frequency_hz": [_sig(f, 6) for f in path.frequency_hz],
            "frequency_hz_std": [_sig(f) for f in path.frequency_hz_std],
            "damping_ratio": [_sig(z, 6) for z in path.damping_ratio],
            "damping_ratio_std": [_sig(z) for z in path.damping_ratio_std],
            "gain": [_sig(g, 6) for g in path.gain],
            "gain_std": [_sig(g) for g in path.gain_std],
            "direct_gain": path.direct_gain, "method": path.method,
            "records": list(path.records)}
    else:
        data.pop("transfer_path", None)  # a new calibration replaces an old path
    lines = [f"Calibrated by spallkit {version} on {result.created_utc} from {source_name}",
             f"with the records: {', '.join(result.records)}.",
             result.message[0].upper() + result.message[1:] + ".",
             "Identifiability: " + result.verdict + ".",
             "Nominal values of the fitted parameters: "
             + ", ".join(f"{p.key} = {p.nominal:.6g}" for p in fitted) + "."]
    header = "\n".join(_wrap(line) for line in lines)
    text = toml_text(data, header=header)
    read_case_file(tomllib.loads(text), source="calibrated case")  # it must load again
    return text


def _sig(x: float, digits: int = 4) -> float:
    """``digits`` significant digits (four: an uncertainty is not known better)."""
    return float(f"{x:.{digits}g}") if math.isfinite(x) else x


def _wrap(line: str, width: int = 96) -> str:
    words, out, cur = line.split(), [], ""
    for w in words:
        if cur and len(cur) + 1 + len(w) > width:
            out.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    out.append(cur)
    return "\n".join(out)

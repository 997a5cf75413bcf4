"""Case files: the format of the packaged paper.toml, conversion to SI, and rejection of
impossible input with one line that names the key and the allowed range."""

import copy
import math
import tomllib
from pathlib import Path

import pytest

from spallkit.casefile import (
    case_to_toml,
    load_case,
    paper_case_text,
    parse_case,
    read_case_file,
)
from spallkit.errors import CaseFileError
from spallkit.model.defect import SquareDefect, TabulatedDefect

SHARED = Path(__file__).resolve().parents[2] / "shared" / "cases" / "paper.toml"


@pytest.mark.skipif(not SHARED.exists(), reason="shared/ is not beside this checkout")
def test_shipped_case_is_the_shared_one():
    assert paper_case_text() == SHARED.read_text(encoding="utf-8")
    load_case(SHARED)


def test_paper_case_in_si(paper):
    b = paper.bearing
    assert b.n_balls == 9 and b.ball_radius_m == pytest.approx(3.97e-3)
    assert b.pitch_radius_m == pytest.approx(19.66e-3) and b.clearance_m == 0.0
    assert paper.assembly.support_stiffness_x_N_per_m == 740.2e3
    assert paper.operating.load_y_N == -400.0
    assert isinstance(paper.defect, SquareDefect)
    assert paper.defect.extent_rad == pytest.approx(math.radians(20.0))
    assert paper.defect.depth_m == pytest.approx(50e-6)
    assert paper.defect.center_rad == pytest.approx(math.radians(270.0))
    assert paper.simulation.sample_rate_hz == 32768 and paper.spectrum.resolution_hz == 128.0
    assert paper.damping.ratio == 1e-5


def test_case_without_defect_means_unknown(paper_dict):
    d = copy.deepcopy(paper_dict)
    del d["defect"]
    assert parse_case(d).defect is None


def test_tabulated_defect(paper_dict):
    d = copy.deepcopy(paper_dict)
    d["defect"] = {"shape": "tabulated", "center_deg": 270.0,
                   "profile_angle_deg": [-10.0, -8.0, 8.0, 10.0],
                   "profile_depth_um": [0.0, 40.0, 40.0, 0.0]}
    defect = parse_case(d).defect
    assert isinstance(defect, TabulatedDefect)
    assert defect.extent_rad == pytest.approx(math.radians(20.0))


def test_round_trip(paper_dict):
    cf = read_case_file(paper_dict)
    again = read_case_file(tomllib.loads(case_to_toml(cf)))
    assert again == cf


def test_omitted_keys_take_the_si_objects_defaults(paper_dict):
    from spallkit.model.params import (
        ContactDamping,
        OperatingPoint,
        Resonator,
        SimulationSettings,
        SpectrumSettings,
    )

    d = copy.deepcopy(paper_dict)
    for table in ("simulation", "spectrum", "damping"):
        del d[table]
    for key in ("slip_percent", "seed"):
        del d["operating"][key]
    del d["defect"]["race"]
    d["resonator"] = {}
    case = parse_case(d)
    assert case.simulation == SimulationSettings()
    assert case.spectrum == SpectrumSettings()
    assert case.damping == ContactDamping()
    assert case.resonator == Resonator()
    assert case.operating == OperatingPoint(20.0, 0.0, -400.0)
    assert case.defect.race == "outer"


def _set(table, key, value):
    def edit(d):
        d[table][key] = value
    return edit


def _drop(table, key=None):
    def edit(d):
        if key is None:
            del d[table]
        else:
            del d[table][key]
    return edit


BAD = [
    (_set("bearing", "ball_radius_mm", 19.66), r"\[bearing\] ball_radius_mm = 19.66 must be "
                                                r"smaller than pitch_radius_mm"),
    (_set("bearing", "ball_radius_mm", 9.0), r"ball_radius_mm = 9.0: 9 balls overlap.*allowed"),
    (_set("assembly", "inner_mass_kg", -0.3), r"\[assembly\] inner_mass_kg = -0.3: .*greater "
                                              r"than or equal to 0.001; allowed range "
                                              r"\[0.001, 100000.0\]"),
    (_set("defect", "extent_deg", 360.0), r"\[defect\] extent_deg = 360.0: .*allowed range "
                                          r"\[0.01, 360\)"),
    (_set("defect", "extent_deg", 0.0), r"extent_deg = 0.0: .*\[0.01, 360\)"),
    (_set("defect", "depth_um", 0.0), r"\[defect\] depth_um = 0.0: .*greater than or equal "
                                      r"to 0.01"),
    (_set("operating", "shaft_speed_hz", 1e-30), r"shaft_speed_hz = 1e-30: .*\[0.01, 2000\]"),
    (_set("operating", "load_y_N", -1e-300), r"practically unloaded"),
    (lambda d: d["bearing"].update(clearance_um=-900.0, ball_radius_mm=0.5),
     r"more than its radius"),  # a preload of 0.9 mm on a 0.5 mm ball
    (_set("bearing", "n_balls", 0), r"\[bearing\] n_balls = 0: .*allowed range \[3, 100\]"),
    (_set("bearing", "n_balls", 9.5), r"n_balls = 9.5: .*valid integer"),
    (_set("bearing", "ball_radius_mm", "3.97"), r"ball_radius_mm = '3.97': .*valid number"),
    (_set("bearing", "ball_radius_m", 0.00397), r"unknown key 'ball_radius_m'; did you mean "
                                                r"'ball_radius_mm'"),
    (_set("operating", "load_y_N", 0.0), r"both 0: an unloaded bearing has no load zone"),
    (_set("operating", "shaft_speed_hz", -20.0), r"shaft_speed_hz = -20.0"),
    (_set("operating", "slip_percent", 50.0), r"slip_percent = 50.0: .*\[0, 10\]"),
    (_set("defect", "race", "cage"), r"race = 'cage': .*'outer' or 'inner'"),
    (_set("defect", "shape", "round"), r"shape = 'round'"),
    (_set("spectrum", "window", "kaiser"), r"window = 'kaiser'"),
    (_set("simulation", "sample_rate_hz", 0), r"sample_rate_hz = 0: .*greater than 0"),
    (_set("damping", "contact_damping_Ns_per_m", 158.1), r"not both"),
    (_drop("bearing"), r"missing table \[bearing\]"),
    (_drop("bearing", "n_balls"), r"\[bearing\] missing key 'n_balls'"),
    (_drop("defect", "depth_um"), r"square defect needs depth_um"),
    (lambda d: d.__setitem__("bearings", {}), r"unknown table \[bearings\]"),
    (_set("operating", "seed", -1), r"seed = -1"),
    (_set("bearing", "load_deflection_factor", float("inf")), r"finite number"),
]


@pytest.mark.parametrize("edit,message", BAD)
def test_bad_case_rejected_with_one_line(paper_dict, edit, message):
    d = copy.deepcopy(paper_dict)
    edit(d)
    with pytest.raises(CaseFileError, match=message) as info:
        parse_case(d, source="bad.toml")
    text = str(info.value)
    assert text.startswith("bad.toml: ") and "\n" not in text


def test_file_errors(tmp_path):
    with pytest.raises(CaseFileError, match="no such file"):
        load_case(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[bearing\nn_balls = 9")
    with pytest.raises(CaseFileError, match="not valid TOML"):
        load_case(bad)

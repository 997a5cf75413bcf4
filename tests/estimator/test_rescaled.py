"""A calibrated case the defect record contradicts is searched again with its
frequencies free (estimator.estimate, ``recalibrate_poor_fit``)."""

from dataclasses import replace

import numpy as np

from spallkit.estimator.estimate import estimate_defect
from spallkit.estimator.settings import DEFAULT_SETTINGS
from spallkit.model.params import Calibration
from spallkit.model.transfer import TransferPath

from .test_housing import _housed_record


def _best(res):
    return min(c.score for c in res.candidates if c.feasible)


def _plain_record(paper):
    """The paper's 20 deg defect seen on the ring itself (no housing)."""
    return _housed_record(paper, 20.0, TransferPath((), (), ()))


def _calibrated(paper, mass_factor=1.0):
    """The paper's case marked calibrated, with both masses times ``mass_factor``."""
    asm = replace(paper.assembly, inner_mass_kg=paper.assembly.inner_mass_kg * mass_factor,
                  outer_mass_kg=paper.assembly.outer_mass_kg * mass_factor)
    return replace(paper.with_defect(None), assembly=asm, calibration=Calibration(
        log_std=(("load_deflection_factor", 0.05),), records=("baseline.csv",)))


def test_a_calibration_the_record_contradicts_is_not_trusted(paper):
    """The paper's machine, estimated with a case "calibrated" with both masses a factor
    of two too light (every mode sqrt(2) too high, the state a baseline recorded before
    a repair would leave): no candidate of the calibrated assembly reproduces the record,
    so its frequencies are fitted again with the defect. The answer says so, is not
    called calibrated, carries the caveat's confidence cap, and its interval holds the
    true 20 deg; with the calibration trusted (recalibrate_poor_fit off) the best score
    is more than twice as bad."""
    rec = _plain_record(paper)
    wrong = _calibrated(paper, 0.5)
    res = estimate_defect(rec, wrong)
    assert "the calibrated case did not reproduce this record" in res.message
    assert "assembly calibrated on baseline.csv" in res.assembly
    assert not res.calibrated and res.ambiguous
    assert res.confidence <= DEFAULT_SETTINGS.caveat_confidence
    assert res.size_class != "sized" and "does not describe this record" in res.answer
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo <= 20.0 <= hi
    trusted = estimate_defect(rec, wrong, settings=replace(DEFAULT_SETTINGS,
                                                           recalibrate_poor_fit=False))
    assert trusted.calibrated and "did not reproduce" not in trusted.message
    assert _best(res) < 0.5 * _best(trusted)


def test_without_self_calibration_the_calibration_stands(paper):
    """With self-calibration off nothing can be rescaled: the contradicted calibration
    gives its own answer (searched once: no loop), as with the fallback off."""
    rec = _plain_record(paper)
    wrong = _calibrated(paper, 0.5)
    fixed = estimate_defect(rec, wrong, settings=replace(DEFAULT_SETTINGS,
                                                         self_calibrate=False))
    assert fixed.calibrated and "did not reproduce" not in fixed.message


def test_a_calibration_the_record_confirms_is_kept(paper):
    """The right assembly, calibrated: the record is reproduced, nothing is searched
    again, and the answer is the one with the fallback off."""
    rec = _plain_record(paper)
    right = _calibrated(paper)
    res = estimate_defect(rec, right)
    off = estimate_defect(rec, right, settings=replace(DEFAULT_SETTINGS,
                                                       recalibrate_poor_fit=False))
    assert res.calibrated and "did not reproduce" not in res.message
    assert res.extent_rad == off.extent_rad and res.extent_interval_rad == off.extent_interval_rad


def test_cli_refits_a_contradicted_calibration_unless_trusted(paper, tmp_path):
    """``spallkit estimate`` with a calibrated case file whose masses are a factor of two
    too light: the JSON says the answer is not calibrated and the words say why; with
    ``--trust-calibration`` the calibrated assembly is kept."""
    import json
    from pathlib import Path

    from typer.testing import CliRunner

    from spallkit.cli import app

    rec = _plain_record(paper)
    t = np.arange(rec.ax.size) / rec.sample_rate_hz
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, rec.ax, rec.ay]), delimiter=",",
               header="t,ax,ay", comments="")
    text = (Path(__file__).resolve().parents[2] / "examples" / "unknown_defect.toml"
            ).read_text(encoding="utf-8")
    text = text.replace("inner_mass_kg = 0.3", "inner_mass_kg = 0.15").replace(
        "outer_mass_kg = 0.3", "outer_mass_kg = 0.15")
    text += ('\n[calibration]\ncalibrated = true\nrecords = ["baseline.csv"]\n'
             'fitted = ["load_deflection_factor"]\n'
             '[calibration.uncertainty]\nload_deflection_factor = 4e8\n')
    case = tmp_path / "calibrated.toml"
    case.write_text(text, encoding="utf-8")
    runner = CliRunner()
    free = runner.invoke(app, ["estimate", str(path), "--case", str(case), "--json"])
    assert free.exit_code == 0, free.output
    out = json.loads(free.stdout)
    assert out["calibrated"] is False and "did not reproduce" in out["message"]
    kept = runner.invoke(app, ["estimate", str(path), "--case", str(case), "--json",
                               "--trust-calibration"])
    assert kept.exit_code == 0, kept.output
    out = json.loads(kept.stdout)
    assert out["calibrated"] is True and "did not reproduce" not in out["message"]


def test_a_calibrated_case_without_the_housing_the_record_shows(paper):
    """A right calibration without a transfer path, and a record behind a housing mode in
    the mode band: the calibrated case does not reproduce the record, so the search runs
    again with the frequencies free and the housing fitted on the record; the answer names
    both, keeps the housing, and gives no size."""
    rec = _housed_record(paper, 20.0, TransferPath((1800.0,), (0.02,), (1.0,)))
    right = _calibrated(paper)
    res = estimate_defect(rec, right)
    assert "the calibrated case did not reproduce this record" in res.message
    assert "a housing fitted with the defect" in res.message and res.housing is not None
    assert res.size_class != "sized" and not res.calibrated
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo <= 20.0 <= hi


def test_a_search_not_better_enough_is_weighed_beside_the_calibration(paper):
    """The factor-two calibration again, but the search with its frequencies free must
    now lower the score to nothing to replace the calibrated answer
    (``housing_min_total_gain = 1``), so it is weighed beside it instead: one posterior
    over both searches' candidates. The two disagree on the branch (60.6 deg calibrated,
    score 7.0; ~20 deg free, score 0.4), so the answer says so, is never "sized", takes
    the better-scored candidate, is not called calibrated, and its interval holds the
    true 20 deg."""
    rec = _plain_record(paper)
    wrong = _calibrated(paper, 0.5)
    st = replace(DEFAULT_SETTINGS, housing_min_total_gain=1.0)
    res = estimate_defect(rec, wrong, settings=st)
    assert "the calibrated case reproduces this record poorly" in res.message
    assert "the answer weighs both" in res.message and "the frequencies scaled by" in res.message
    assert res.size_class != "sized" and not res.calibrated
    assert res.confidence <= DEFAULT_SETTINGS.caveat_confidence
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo <= 20.0 <= hi and abs(np.degrees(res.extent_rad) - 20.0) < 2.0
    # both searches' candidates are listed, their probabilities one distribution
    scored = [c for c in res.candidates if c.feasible and np.isfinite(c.score)]
    assert abs(sum(c.probability for c in scored) - 1.0) < 1e-9
    assert max(c.score for c in scored) > 5.0 > min(c.score for c in scored)
    # each says which search scored it: the well-fitting ones are the free search's
    from spallkit.estimator.search import FREE_SEARCH

    assert {c.note for c in scored} == {"", FREE_SEARCH}
    assert all(c.note == FREE_SEARCH for c in scored if c.score < 5.0)
    assert res.to_dict()["candidates"][0]["note"] == FREE_SEARCH  # the best, listed first
    # the one spread a combination of records reads is the wider of the two searches'
    free = estimate_defect(rec, replace(wrong, calibration=replace(wrong.calibration,
                                                                   calibrated=False)))
    assert res.extent_std_rad >= free.extent_std_rad - 1e-12


def test_a_free_search_on_the_same_branch_but_another_size_is_weighed_too(paper):
    """Both masses of the calibrated case 1.3 times the machine's: its search stays on
    the true branch but at 21.6 deg, with an interval (20.7-107 deg) that misses the
    true 20 deg; the search with the frequencies free points to 20.0 deg, more than two
    of its spreads away. Agreeing on the branch is not agreeing on the size, so the two
    are weighed as for another branch: the answer says they disagree on the size, is not
    sized nor called calibrated, and its interval holds 20 deg."""
    st = replace(DEFAULT_SETTINGS, housing_min_total_gain=1.0)
    res = estimate_defect(_plain_record(paper), _calibrated(paper, 1.3), settings=st)
    assert res.model_caveat == "the calibrated case and the record disagree on the size"
    assert res.size_class != "sized" and not res.calibrated
    lo, hi = np.degrees(res.extent_interval_rad)
    assert lo <= 20.0 <= hi and abs(res.extent_deg - 20.0) < 1.0

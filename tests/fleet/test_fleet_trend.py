"""Trends: the robust weighted regression on data of known slope, change points, limit
dates, and what each machine's records may honestly say (healthy, watch, bounds)."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from spallkit.fleet.regression import (
    MIN_POINTS,
    Z90,
    fit_segmented,
    limit_crossing,
)
from spallkit.fleet.trend import MACHINE_COLUMNS, machine_trends, trend

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

T = np.linspace(0.0, 90.0, 12)


def test_known_slope_with_outliers_and_weights():
    rng = np.random.default_rng(3)
    sigma = np.full(T.size, 0.3)
    y = 4.0 + 0.15 * T + rng.normal(0, 0.2, T.size)
    y[3] += 16.5  # wrong branch, a ball spacing off, with a narrow interval
    fit = fit_segmented(T, y, sigma)
    rate, lo, hi = fit.rate_interval()
    assert fit.hinges_days == ()
    assert abs(rate - 0.15) < 0.01 and lo < 0.15 < hi
    assert fit.weights[3] < 0.05 and fit.weights[np.arange(T.size) != 3].min() > 0.5
    # an off record whose interval says it is unreliable hardly counts even unflagged: the
    # slope is nearly the one without it, where the same record with a narrow interval
    # pulls it ten times more (sizes with scatter: on an exact line a robust scale
    # collapses to zero and rejects any off record, whatever its interval)
    y2 = 4.0 + 0.15 * T + rng.normal(0, 0.2, T.size)
    without = fit_segmented(T[:-1], y2[:-1], sigma[:-1], max_change_points=0).rate()[0]
    y2[-1] += 5.0
    wide = sigma.copy()
    wide[-1] = 50.0
    pull_wide = abs(fit_segmented(T, y2, wide, max_change_points=0).rate()[0] - without)
    pull_narrow = abs(fit_segmented(T, y2, sigma, max_change_points=0).rate()[0] - without)
    assert pull_wide < 5e-4 and pull_narrow > 1.5e-3 and pull_narrow > 10 * pull_wide


def test_growth_interval_covers_the_truth_about_90_percent():
    rng = np.random.default_rng(7)
    hits = 0
    n = 60
    for _ in range(n):
        y = 2.0 + 0.1 * T + rng.normal(0, 0.3, T.size)
        _, lo, hi = fit_segmented(T, y, np.full(T.size, 0.3), max_change_points=0
                                  ).rate_interval()
        hits += lo <= 0.1 <= hi
    assert 0.8 <= hits / n <= 0.98


def test_change_point_found_where_growth_accelerates_and_not_in_straight_lines():
    rng = np.random.default_rng(11)
    false = 0
    for _ in range(40):
        y = 4.0 + 0.15 * T + rng.normal(0, 0.25, T.size)
        false += len(fit_segmented(T, y, np.full(T.size, 0.36)).hinges_days) > 0
    assert false <= 4  # measured: 2.5 % of 200 at this noise
    y = 3.0 + 0.05 * T + 0.15 * np.maximum(T - 50.0, 0.0) + rng.normal(0, 0.1, T.size)
    fit = fit_segmented(T, y, np.full(T.size, 0.2))
    assert len(fit.hinges_days) == 1 and abs(fit.hinges_days[0] - 50.0) < 6.0
    assert abs(fit.rate()[0] - 0.2) < 0.02 and abs(fit.rate(-2)[0] - 0.05) < 0.01
    # slowing down is not a change point worth reporting
    y = 3.0 + 0.2 * T - 0.15 * np.maximum(T - 50.0, 0.0)
    assert fit_segmented(T, y, np.full(T.size, 0.2)).hinges_days == ()


def test_limit_date_and_its_inverse_prediction_interval():
    y = 2.0 + 0.1 * T + np.tile([0.1, -0.1], 6)
    fit = fit_segmented(T, y, np.full(T.size, 0.2))
    est, lo, hi = limit_crossing(fit, 14.0, 0.0, 180.0)
    assert abs(est - 120.0) < 2.0 and lo < est < hi
    mean, se = fit.mean(np.array([lo, hi]))  # the band's edges reach the limit there
    q = fit.quantile
    assert mean[0] + q * se[0] == pytest.approx(14.0, abs=0.01)
    assert mean[1] - q * se[1] == pytest.approx(14.0, abs=0.01)
    assert limit_crossing(fit, 40.0, 0.0, 180.0) == (None, None, None)  # beyond the horizon


def results(machine: str, sizes, *, detected=True, size_class="sized", half=0.4,
            start="2025-01-06", status="ok", upper=None) -> pd.DataFrame:
    n = len(sizes)
    sizes = np.asarray(sizes, float)
    return pd.DataFrame({
        "machine": machine, "time": pd.date_range(start, periods=n, freq="8D"),
        "status": status, "message": "", "fault_detected": detected,
        "size_class": size_class, "extent_mm": sizes, "extent_mm_low": sizes - half,
        "extent_mm_high": sizes + half,
        "upper_bound_mm": np.nan if upper is None else upper})


def test_fleet_statuses_and_urgency():
    grow = 4.0 + 0.25 * 8 * np.arange(12)  # 0.25 mm/day
    slow = 4.0 + 0.05 * 8 * np.arange(12)
    flat = 6.0 + np.tile([0.1, -0.1], 6)
    lone = results("lone", [np.nan] * 12, detected=False)
    lone.loc[4, ["fault_detected", "extent_mm", "extent_mm_low", "extent_mm_high"]] = (
        True, 3.0, 2.6, 3.4)
    new = results("new", [np.nan] * 10 + [3.0, 3.5], detected=False)
    new.loc[10:, "fault_detected"] = True
    tiny = results("tiny", [np.nan] * 6, detected=True, size_class="below resolution",
                   upper=2.0)
    df = pd.concat([
        results("slow", slow), results("fast", grow), results("flat", flat),
        results("ok-1", [np.nan] * 12, detected=False), lone, new, tiny,
        results("dead", [np.nan] * 3, detected=False, status="bad_input")],
        ignore_index=True)
    table = trend(df, limit_mm=20.0)
    assert list(table.columns) == list(MACHINE_COLUMNS)
    assert dict(table.dtypes.astype(str)) == {k: v if v != "string" else "string"
                                              for k, v in MACHINE_COLUMNS.items()}
    got = dict(zip(table["machine"], table["status"], strict=True))
    assert got == {"fast": "limit reached", "slow": "growing", "new": "watch",
                   "tiny": "watch", "flat": "not growing", "dead": "no data",
                   "ok-1": "healthy", "lone": "healthy"}
    assert list(table["machine"]) == ["fast", "slow", "new", "tiny", "flat", "dead", "lone",
                                      "ok-1"]
    assert list(table["urgency"]) == list(range(1, 9))
    row = table.set_index("machine").loc["fast"]
    assert row["growth_mm_per_day"] == pytest.approx(0.25, rel=1e-6)
    assert row["limit_date"].startswith("2025-03-11")  # 4 + 0.25 d = 20 at day 64
    slow_row = table.set_index("machine").loc["slow"]
    assert pd.isna(slow_row["limit_date"])  # day 320: beyond the 88 days the records span
    assert "not reached within 88 days of the last record" in slow_row["message"]
    healthy = table.set_index("machine").loc[["ok-1", "lone"]]
    assert healthy["growth_mm_per_day"].isna().all() and healthy["n_sized"].tolist() == [0, 1]
    assert "isolated fault detection" in table.set_index("machine").loc["lone", "message"]
    assert table.set_index("machine").loc["tiny", "n_bounds"] == 6


def test_below_resolution_sizes_are_bounds_not_points():
    sizes = 2.0 + 0.1 * 8 * np.arange(12)
    df = results("m", sizes)
    df.loc[:2, "size_class"] = "below resolution"
    df.loc[:2, "upper_bound_mm"] = [3.0, 3.0, 1.5]  # the third is below the trend there
    df.loc[:2, ["extent_mm", "extent_mm_low", "extent_mm_high"]] = [[0.5, 0.0, 3.0]] * 3
    (t,) = machine_trends(df)
    assert t.row["n_bounds"] == 3 and t.row["n_sized"] == 9
    assert t.row["growth_mm_per_day"] == pytest.approx(0.1, rel=1e-6)
    assert t.row["n_bounds_exceeded"] == 1 and "below-resolution bound" in t.row["message"]


def test_too_few_sizes_give_no_trend():
    df = results("m", [3.0, 3.5, 4.0][:MIN_POINTS - 1])
    (t,) = machine_trends(df)
    assert t.fit is None and t.row["status"] == "watch"


def test_sigma_is_the_half_width_over_z90():
    from spallkit.fleet.regression import sigma_from_interval

    assert sigma_from_interval(np.array([1.0]), np.array([2.0]))[0] == pytest.approx(
        0.5 / Z90)


def test_no_runtime_warnings_leak_from_exact_fits():
    y = 1.0 + 0.1 * T  # exact: zero scale
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit_segmented(T, y + 1e-9 * np.sin(T), np.full(T.size, 0.1))


def test_report_detail_views_and_labels_clear_of_the_data():
    """Issue 22 (the fleet report): each machine has a folded detail view below the
    overview, linked from its name, with its trend drawn large and a line per record; in
    every plot the scale's labels lie below the data, so no date label covers a point."""
    import re
    from pathlib import Path

    from spallkit.fleet.report import AXIS, DETAIL_H, DETAIL_W, PAD, H, W, render

    def machine(name, sizes, detected=True):
        sizes = np.asarray(sizes, float)
        return pd.DataFrame({
            "machine": name, "time": pd.date_range("2025-01-06", periods=len(sizes),
                                                   freq="8D"),
            "status": "ok", "message": "", "fault_detected": detected,
            "size_class": "sized", "extent_mm": sizes, "extent_mm_low": sizes - 0.4,
            "extent_mm_high": sizes + 0.4, "upper_bound_mm": np.nan})

    days = 8.0 * np.arange(12)
    results = pd.concat([machine("pump-1", 0.2 + 0.04 * days),  # small sizes: near the axis
                         machine("fan-2", [np.nan] * 12, detected=False)], ignore_index=True)
    results["message"] = results["message"].astype("string")  # as read from parquet
    results.loc[3, ["message", "size_class"]] = [pd.NA, None]
    page = render(machine_trends(results, limit_mm=12.0), results=results, limit_mm=12.0,
                  source=Path("fleet.csv"))
    rows = re.findall(r"<tr data-machine='([^']*)'.*?</tr>\n", page, flags=re.S)
    assert sorted(rows) == ["fan-2", "pump-1"]
    details = re.findall(r"<details class='machine' id='([^']*)'>(.*?)</details>", page,
                         flags=re.S)
    assert [i for i, _ in details] == ["machine-1", "machine-2"]
    assert "<a href='#machine-1'>pump-1</a>" in page
    for _, d in details:
        assert f"class='detail' xmlns='http://www.w3.org/2000/svg' width='{DETAIL_W}' " \
               f"height='{DETAIL_H}'" in d
        assert d.count("<li>") == 12  # one line per record
    for svg in re.findall(r"<svg class='(?:trend|detail)'.*?</svg>", page, flags=re.S):
        h = DETAIL_H if "class='detail'" in svg else H
        bottom = h - PAD - AXIS
        texts = [float(y) for y in re.findall(r"<text x='[^']*' y='([^']*)'", svg)]
        points = [float(y) for y in re.findall(r"<circle cx='[^']*' cy='([^']*)'", svg)]
        assert texts and all(y > bottom for y in texts)
        assert all(y <= bottom for y in points)
    assert f"width='{W}' height='{H}'" in page  # the overview's plots keep their size


def raced(machine: str, sizes, race: str, *, start="2025-01-06", kind=None, detected=True,
          half=0.4) -> pd.DataFrame:
    """Records as a race-aware estimator gives them: ``race`` and the diagnosis' type."""
    df = results(machine, sizes, detected=detected, start=start, half=half)
    df["race"] = race
    df["fault_type"] = kind or (f"{race} race" if race else "none")
    df["extent_deg"] = df["extent_mm"] / 0.35  # mm per degree of some raceway
    return df


def test_a_spall_on_each_race_of_one_machine_is_trended_apart():
    """Issue 21: the fleet trends each machine's spall per race. An outer-race spall
    growing 0.1 mm/day and an inner-race one growing 0.02 mm/day, recorded on alternate
    weeks: fitted together they would give neither rate; apart, each its own."""
    days = 8.0 * np.arange(12)
    wiggle = np.tile([0.05, -0.05], 6)
    df = pd.concat([raced("m", 4.0 + 0.1 * days + wiggle, "outer"),
                    raced("m", 2.0 + 0.02 * days + wiggle, "inner", start="2025-01-10")],
                   ignore_index=True)
    trends = machine_trends(df)
    assert [(t.machine, t.race) for t in trends] == [("m", "outer"), ("m", "inner")]
    by = {t.race: t for t in trends}
    assert by["outer"].row["growth_mm_per_day"] == pytest.approx(0.1, rel=0.02)
    assert by["inner"].row["growth_mm_per_day"] == pytest.approx(0.02, rel=0.05)
    for race, t in by.items():
        assert t.row["race"] == race and t.row["n_sized"] == 12
        assert (t.records["race"] == race).all()  # the other race's records left out
        assert t.row["latest_fault_type"] == f"{race} race"
    table = trend(df)
    assert list(zip(table["machine"], table["race"], strict=True)) == [
        ("m", "outer"), ("m", "inner")]
    # fitted as one spall (the race unknown), the rates mix
    mixed = trend(df.drop(columns=["race", "fault_type"]))
    assert len(mixed) == 1 and not 0.09 < mixed["growth_mm_per_day"].iloc[0] < 0.11


def test_latest_size_combines_only_records_of_its_own_race():
    """The latest records of one spall are combined (the growth over them is nil); an
    inner-race record after them, of another size, must not enter the outer race's."""
    flat = 6.0 + np.tile([0.02, -0.02], 6)
    outer = raced("m", flat, "outer", half=0.5)
    alone = trend(outer).iloc[0]
    assert "latest size from its last" in alone["message"]
    inner = raced("m", [2.0], "inner", start="2025-04-10", half=0.5)  # the machine's latest
    both = machine_trends(pd.concat([outer, inner], ignore_index=True))
    row = {t.race: t.row for t in both}
    assert row["outer"]["latest_extent_mm"] == pytest.approx(alone["latest_extent_mm"],
                                                             rel=0, abs=1e-12)
    assert row["outer"]["latest_extent_mm_low"] == alone["latest_extent_mm_low"]
    assert row["inner"]["status"] == "watch" and row["inner"]["latest_extent_mm"] == 2.0
    assert "inner-race fault detected in 1 records" in row["inner"]["message"]


@pytest.mark.parametrize("kind", ["ball", "cage"])
def test_faults_on_no_race_are_watched_never_healthy(kind):
    """Issue 21 item 2: a ball or cage fault is detected, not sized. Whether the
    estimator flags it detected or not, the machine is "watch" and says why; it is never
    "healthy", not even beside one isolated race-fault detection."""
    for detected in (False, True):
        df = raced("m", [np.nan] * 6, "", kind=kind, detected=detected)
        row = trend(df).iloc[0]
        assert row["status"] == "watch" and row["race"] == ""
        assert row["message"] == (f"{kind} fault in 6 of 6 records (the diagnosis): its size "
                                  "is not estimated")
        assert row["n_detected"] == 0 and pd.isna(row["growth_mm_per_day"])
    df = raced("m", [np.nan] * 6, "", kind=kind)
    df.loc[1, ["fault_detected", "race", "fault_type", "extent_mm", "extent_mm_low",
               "extent_mm_high"]] = [True, "outer", "outer race", 3.0, 2.6, 3.4]
    row = trend(df).iloc[0]
    assert row["status"] == "watch" and "one isolated outer-race fault detection" in row[
        "message"] and row["message"].startswith(f"{kind} fault in 5 of 6 records")
    # beside a spall that is trended, the unsized fault is said too
    grow = raced("m", 4.0 + 0.8 * np.arange(8), "outer")
    grow.loc[5, ["fault_type", "fault_detected", "race"]] = [kind, False, ""]
    row = trend(grow).iloc[0]
    assert row["status"] == "growing" and f"{kind} fault in 1 of 8 records" in row["message"]


def test_an_isolated_detection_of_the_other_race_is_a_note_not_a_row():
    days = 8.0 * np.arange(12)
    df = raced("m", 4.0 + 0.1 * days + np.tile([0.05, -0.05], 6), "outer")
    df.loc[3, ["race", "fault_type"]] = ["inner", "inner race"]  # one call of the other race
    (t,) = machine_trends(df)
    assert t.race == "outer" and t.row["n_records"] == 11 and t.row["status"] == "growing"
    assert t.row["message"].endswith(
        f"; one isolated inner-race fault detection ({df['time'][3].date()}) not confirmed "
        "later")


def test_messages_name_the_race_of_the_spall():
    row = trend(raced("m", [3.0, 3.2], "inner")).iloc[0]
    assert row["status"] == "watch" and row["message"].startswith(
        "inner-race fault detected in 2 records, sized in 2")
    row = trend(raced("m", [np.nan] * 4, "", detected=False)).iloc[0]
    assert row["status"] == "healthy" and row["message"] == "no fault detected"
    assert "outer" not in trend(results("m", [3.0, 3.2])).iloc[0]["message"]

"""Per-machine trends: which machines have a spall, how fast it grows, when it reaches a limit.

From the fleet's results (one row per recording, :func:`spallkit.fleet.run_fleet`) to one
row per machine, or one per machine and race where its records show a spall on each race
(the records of one race's spall are trended, and combined, apart from the other's). The
statistics are in :mod:`spallkit.fleet.regression`; this module decides what each
machine's records can honestly say:

* **healthy**: no record shows a fault (a single race-fault detection in an older record,
  not confirmed by the later ones, is reported in ``message`` but does not flag the
  machine). There is no trend without a detected fault.
* **watch**: a fault is detected but fewer than ``MIN_POINTS`` records size it (a new
  detection, or only bounds), or the diagnosis names a fault whose size is not estimated
  (ball, cage: never "healthy").
* **growing** / **not growing**: a trend is fitted; growing when the growth rate's 90 %
  interval lies above zero.
* **limit reached**: with a limit, the trend (or the latest record's whole interval) is at
  or above it.
* **no data**: no record of the machine could be estimated (``status`` of the records).

Sizes classed "below resolution" are upper bounds, not sizes: they are left out of the
fit and checked against it afterwards (``n_bounds_exceeded`` counts the bounds that the
fitted curve's 90 % band lies wholly above). Sizes classed "branch uncertain" or "near a
multiple of the ball spacing" enter with their (wide) intervals as weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..estimator.verdict import BELOW_RESOLUTION
from .regression import (
    MIN_POINTS,
    SegmentedFit,
    fit_segmented,
    limit_crossing,
    sigma_from_interval,
)
from .task import OK, RACE_OF_FAULT

DAY_S = 86400.0
#: a limit date is predicted at most this many days past a machine's last record, and at
#: most as far past it as its records span: extrapolating further is guessing
MIN_HORIZON_DAYS = 30.0

HEALTHY, WATCH, GROWING, NOT_GROWING, LIMIT_REACHED, NO_DATA = (
    "healthy", "watch", "growing", "not growing", "limit reached", "no data")
#: faults the diagnosis names that are on no race: detected, never sized
UNSIZED_FAULTS = ("ball", "cage")
#: statuses from the most to the least urgent (``urgency`` ranks within them)
URGENCY = (LIMIT_REACHED, GROWING, WATCH, NOT_GROWING, NO_DATA, HEALTHY)

_S, _F, _I = "string", "float64", "Int64"
#: the columns of machines.parquet (one row per machine, or per machine and race), in
#: order, and their types (dates are ISO strings)
MACHINE_COLUMNS: dict[str, str] = {
    "urgency": _I, "machine": _S, "race": _S, "status": _S, "message": _S, "n_records": _I,
    "n_failed": _I, "n_detected": _I, "n_sized": _I, "n_bounds": _I, "first_timestamp": _S,
    "last_timestamp": _S, "latest_timestamp": _S, "latest_fault_type": _S,
    "latest_size_class": _S,
    "latest_extent_mm": _F, "latest_extent_mm_low": _F, "latest_extent_mm_high": _F,
    "latest_upper_bound_mm": _F, "trend_extent_mm": _F, "trend_extent_mm_low": _F,
    "trend_extent_mm_high": _F, "growth_mm_per_day": _F, "growth_mm_per_day_low": _F,
    "growth_mm_per_day_high": _F, "growth_before_mm_per_day": _F, "change_points": _S,
    "fit_scale": _F, "n_downweighted": _I, "n_bounds_exceeded": _I, "limit_mm": _F,
    "limit_date": _S, "limit_date_low": _S, "limit_date_high": _S, "days_to_limit": _F,
    "days_to_limit_low": _F, "days_to_limit_high": _F}


@dataclass
class MachineTrend:
    """One machine's spall on one race (``race``: "outer", "inner", or "" where no record
    shows a race fault): its records (sorted by time; those showing a fault on its other
    race left out), the fit if any, and the summary row."""

    machine: str
    records: pd.DataFrame
    row: dict[str, Any]
    fit: SegmentedFit | None = None
    origin: pd.Timestamp | None = None  # t = 0 of the fit's days
    used: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # rows in the fit
    race: str = ""
    #: the date of the one detection of this race's fault, where later records do not
    #: confirm it (then there is no trend)
    isolated: pd.Timestamp | None = None

    def days(self, times) -> np.ndarray:
        return (pd.DatetimeIndex(times) - self.origin).total_seconds().to_numpy() / DAY_S

    def date(self, days: float | None) -> pd.Timestamp | None:
        if days is None or not math.isfinite(days):
            return None
        return (self.origin + pd.Timedelta(seconds=round(days * DAY_S))).floor("s")


def trend(results: pd.DataFrame, *, limit_mm: float | None = None,
          as_of: Any = None) -> pd.DataFrame:
    """One row per machine, most urgent first: status, latest size, growth rate, limit date.

    Parameters
    ----------
    results : pandas.DataFrame
        One row per recording, as returned by :func:`~spallkit.fleet.run_fleet` (or read
        from ``results.parquet``): at least ``machine``, ``time``, ``status``,
        ``fault_detected``, ``size_class``, ``extent_mm``, ``extent_mm_low``,
        ``extent_mm_high`` and ``upper_bound_mm``; ``race`` and ``fault_type`` where
        known (without them a detected fault is of one, unnamed, race).
    limit_mm : float, optional
        Size at which the bearing is replaced; adds the predicted date and its interval.
    as_of : datetime-like, optional
        The date that ``days_to_limit`` counts from; default the newest record's time.

    Returns
    -------
    pandas.DataFrame
        The :data:`MACHINE_COLUMNS`; dates as ISO strings, empty (None) where not predicted.
        One row per machine, two for a machine with a spall on each race (``race``).

    Examples
    --------
    A spall growing 0.1 mm/day, weekly records with 90 % intervals of +-0.3 mm:

    >>> import pandas as pd, numpy as np
    >>> t = pd.date_range("2024-03-01", periods=10, freq="7D")
    >>> size = 4.0 + 0.1 * 7 * np.arange(10) + np.tile([0.05, -0.05], 5)
    >>> df = pd.DataFrame({"machine": "pump-1", "time": t, "status": "ok",
    ...                    "fault_detected": True, "size_class": "sized", "extent_mm": size,
    ...                    "extent_mm_low": size - 0.3, "extent_mm_high": size + 0.3,
    ...                    "upper_bound_mm": np.nan})
    >>> row = trend(df, limit_mm=12.0).iloc[0]
    >>> row["status"], round(float(row["growth_mm_per_day"]), 3), row["limit_date"][:10]
    ('growing', 0.1, '2024-05-20')
    """
    return machines_table(machine_trends(results, limit_mm=limit_mm, as_of=as_of))


def machines_table(trends: list[MachineTrend]) -> pd.DataFrame:
    """The summary rows of :func:`machine_trends` as a table (the columns of :func:`trend`)."""
    table = pd.DataFrame([t.row for t in trends], columns=list(MACHINE_COLUMNS))
    return table.astype(MACHINE_COLUMNS)


def machine_trends(results: pd.DataFrame, *, limit_mm: float | None = None,
                   as_of: Any = None) -> list[MachineTrend]:
    """The trend of every machine, most urgent first (what :func:`trend` tabulates).

    Each :class:`MachineTrend` keeps the machine's records, the fitted curve (``fit``,
    a :class:`~spallkit.fleet.regression.SegmentedFit`, None without a trend) and its
    summary ``row``; the parameters are those of :func:`trend`.

    Examples
    --------
    >>> import pandas as pd, numpy as np
    >>> df = pd.DataFrame({"machine": "fan-1", "time": pd.date_range("2024-03-01",
    ...                    periods=6, freq="7D"), "status": "ok", "fault_detected": False,
    ...                    "size_class": None, "extent_mm": np.nan, "extent_mm_low": np.nan,
    ...                    "extent_mm_high": np.nan, "upper_bound_mm": np.nan})
    >>> (fan,) = machine_trends(df)
    >>> fan.row["status"], fan.fit is None
    ('healthy', True)
    """
    if limit_mm is not None and not (math.isfinite(limit_mm) and limit_mm > 0):
        raise ValueError(f"limit_mm = {limit_mm!r} must be a positive number of mm")
    df = results.copy()
    df["time"] = pd.to_datetime(df["time"])
    stamp = pd.Timestamp(as_of) if as_of is not None else df["time"].max()
    if stamp.tzinfo is None and df["time"].dt.tz is not None:
        stamp = stamp.tz_localize(df["time"].dt.tz)
    out = [t for name, g in df.groupby("machine", sort=True)
           for t in _machine(str(name), g.sort_values("time", kind="stable")
                             .reset_index(drop=True), limit_mm, stamp)]
    out.sort(key=_urgency_key)
    for rank, t in enumerate(out, start=1):
        t.row["urgency"] = rank
    return out


def _urgency_key(t: MachineTrend):
    r = t.row
    big = math.inf

    def num(key, default=big):
        v = r.get(key)
        return default if v is None or not math.isfinite(v) else v

    return (URGENCY.index(r["status"]), num("days_to_limit_low"), num("days_to_limit"),
            -num("growth_mm_per_day_high", -big), t.machine, t.race)


def _iso(ts: pd.Timestamp | None) -> str | None:
    return None if ts is None else ts.isoformat()


def _f(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _kinds(g: pd.DataFrame) -> tuple[pd.Series, pd.Series]:
    """Each record's fault type (the diagnosis; None where unknown) and race ("" for none:
    no fault, a ball or cage fault, or a race not given)."""
    none = pd.Series([None] * len(g), index=g.index, dtype=object)
    kind = g["fault_type"].astype(object).where(g["fault_type"].notna(), None) \
        if "fault_type" in g else none
    if "race" in g:
        race = g["race"].astype(object).where(g["race"].notna(), "").astype(str)
    else:
        race = kind.map(lambda k: RACE_OF_FAULT.get(k, "")).astype(str)
    return kind, race


def _detected(g: pd.DataFrame, kind: pd.Series) -> np.ndarray:
    """The records whose estimate ran and detected a fault on a race (not a ball or cage
    fault: those are on no race)."""
    return (g["status"] == OK).to_numpy() & g["fault_detected"].fillna(False).astype(
        bool).to_numpy() & ~kind.isin(UNSIZED_FAULTS).to_numpy()


def _race_fault(race: str) -> str:
    return f"{race}-race fault" if race else "fault"


def _machine(machine: str, g: pd.DataFrame, limit_mm: float | None, as_of: pd.Timestamp
             ) -> list[MachineTrend]:
    """A machine's trends: one per race its detected faults are on (one if none)."""
    kind, race = _kinds(g)
    found = _detected(g, kind)
    races = sorted(set(race[found]))
    if len(races) <= 1:
        return [_one(machine, g, races[0] if races else "", limit_mm, as_of)]
    trends = []
    ok = (g["status"] == OK).to_numpy()
    for r in races:  # each race's spall from its own records and the fault-free ones
        mine = found & (race == r).to_numpy()
        # one detection that the machine's later records, of either race, do not repeat
        lone = mine.sum() == 1 and not mine[np.flatnonzero(ok)[-1]] and ok.sum() >= 3
        keep = ~(found & ~mine)
        trends.append(_one(machine, g[keep].reset_index(drop=True), r, limit_mm, as_of,
                           isolated=lone))
    # a race seen once and not since is a note on the machine's other rows, not a row
    lone = [t for t in trends if t.isolated is not None]
    rest = [t for t in trends if t.isolated is None]
    if lone and rest:
        for other in lone:
            for t in rest:
                t.row["message"] += (f"; one isolated {_race_fault(other.race)} detection "
                                     f"({other.isolated.date()}) not confirmed later")
        return rest
    return trends


def _one(machine: str, g: pd.DataFrame, race: str, limit_mm: float | None,
         as_of: pd.Timestamp, isolated: bool | None = None) -> MachineTrend:
    """The trend of ``g``, a machine's records whose detected race faults are on ``race``
    (``isolated``: whether its one detection stands alone, if not judged from ``g``)."""
    ok = (g["status"] == OK).to_numpy()
    kind, _ = _kinds(g)
    detected = _detected(g, kind)
    bound = detected & (g["size_class"] == BELOW_RESOLUTION).fillna(False).to_numpy() & \
        np.isfinite(g["upper_bound_mm"].astype(float).to_numpy())
    sized = detected & ~bound & np.isfinite(g[["extent_mm", "extent_mm_low",
                                               "extent_mm_high"]].astype(float)
                                            .to_numpy()).all(axis=1)
    row: dict[str, Any] = dict.fromkeys(MACHINE_COLUMNS)
    row.update(machine=machine, race=race, n_records=len(g), n_failed=int((~ok).sum()),
               n_detected=int(detected.sum()), n_sized=int(sized.sum()),
               n_bounds=int(bound.sum()), limit_mm=limit_mm,
               first_timestamp=_iso(g["time"].iloc[0]), last_timestamp=_iso(g["time"].iloc[-1]))
    t = MachineTrend(machine, g, row, origin=g["time"].iloc[0], used=sized, race=race)
    failed = f"; {row['n_failed']} of {len(g)} records failed" if row["n_failed"] else ""
    if not ok.any():
        first = g["message"].dropna()
        why = f" (first: {first.iloc[0]})" if len(first) else ""
        row.update(status=NO_DATA, message=f"no record could be estimated{why}")
        return t
    last_ok = int(np.flatnonzero(ok)[-1])
    row["latest_fault_type"] = kind.iloc[last_ok]
    # a fault the diagnosis names that no record sizes (ball, cage; or a race fault an
    # estimator could not take up): still a fault, never "healthy"
    other = ok & ~detected & kind.notna().to_numpy() & ~kind.isin(("none", "")).to_numpy()
    unsized_note = ""
    if other.any():
        latest = kind[other].iloc[-1]
        unsized_note = (f"{latest} fault in {int(other.sum())} of {int(ok.sum())} records "
                        "(the diagnosis): its size is not estimated")
    fault = _race_fault(race)
    if isolated is None:
        isolated = detected.sum() == 1 and not detected[last_ok] and ok.sum() >= 3
    if not detected.any() or isolated:
        note = ""
        if isolated:
            t.isolated = g["time"].iloc[int(np.flatnonzero(detected)[0])]
            note = (f"; one isolated {fault} detection ({t.isolated.date()}) not confirmed "
                    "later")
        if other.any():
            row.update(status=WATCH, latest_timestamp=_iso(g["time"].iloc[int(
                np.flatnonzero(other)[-1])]), message=unsized_note + note + failed)
        else:
            row.update(status=HEALTHY, message=f"no fault detected{note}{failed}")
        return t
    also = f"; {unsized_note}" if unsized_note else ""
    latest = g.iloc[int(np.flatnonzero(detected)[-1])]
    row.update(latest_timestamp=_iso(latest["time"]), latest_size_class=latest["size_class"],
               latest_upper_bound_mm=_f(latest["upper_bound_mm"]) if bound[
                   int(np.flatnonzero(detected)[-1])] else None)
    if sized[int(np.flatnonzero(detected)[-1])]:
        row.update(latest_extent_mm=_f(latest["extent_mm"]),
                   latest_extent_mm_low=_f(latest["extent_mm_low"]),
                   latest_extent_mm_high=_f(latest["extent_mm_high"]))
    if sized.sum() < MIN_POINTS:
        row.update(status=WATCH, message=(
            f"{fault} detected in {int(detected.sum())} records, sized in "
            f"{int(sized.sum())}: a trend needs {MIN_POINTS} sized records{also}{failed}"))
        return t
    _fit(t, g, sized, bound, limit_mm, as_of, also + failed)
    _combine_latest(t, g, sized, detected)
    return t


#: Consecutive records are combined where the trend's growth over their span (its 90 %
#: upper bound) is below this fraction of the latest record's standard deviation.
UNCHANGED_FRACTION = 0.25


def _combine_latest(t: MachineTrend, g: pd.DataFrame, sized: np.ndarray,
                    detected: np.ndarray) -> None:
    """The latest size from the machine's latest sized records taken together, as
    ``estimate --same-defect`` does (:func:`spallkit.estimator.combine.combine_normals`),
    going back while the fitted growth says the size cannot have changed. ``g`` holds
    one race's spall (:func:`_machine`): no record of the other race's is combined."""
    from ..estimator.combine import combine_normals
    from ..estimator.settings import DEFAULT_SETTINGS

    rows = np.flatnonzero(sized)
    if t.fit is None or rows.size < 2 or rows[-1] != np.flatnonzero(detected)[-1]:
        return
    _, _, hi = t.fit.rate_interval()
    obs = g.iloc[rows]
    sigma = sigma_from_interval(obs["extent_mm_low"].to_numpy(float),
                                obs["extent_mm_high"].to_numpy(float))
    days = t.days(obs["time"])
    take = [len(rows) - 1]
    for i in range(len(rows) - 2, -1, -1):
        if not (math.isfinite(hi) and max(hi, 0.0) * (days[-1] - days[i])
                < UNCHANGED_FRACTION * sigma[-1]):
            break
        take.append(i)
    if len(take) < 2:
        return
    e = obs["extent_mm"].to_numpy(float)[take]
    mm_per_deg = float(obs["extent_mm"].iloc[-1] / obs["extent_deg"].iloc[-1]) if (
        "extent_deg" in obs and obs["extent_deg"].iloc[-1]) else 0.0
    common = math.degrees(DEFAULT_SETTINGS.extent_floor_std_rad) * mm_per_deg
    value, std, _ = combine_normals(e, sigma[take], common)
    q = 1.6448536269514722
    t.row.update(latest_extent_mm=value, latest_extent_mm_low=value - q * std,
                 latest_extent_mm_high=value + q * std)
    t.row["message"] += (f"; latest size from its last {len(take)} records together (the "
                         "trend's growth over them is below a quarter of their spread)")


def _fit(t: MachineTrend, g: pd.DataFrame, sized: np.ndarray, bound: np.ndarray,
         limit_mm: float | None, as_of: pd.Timestamp, failed: str) -> None:
    row = t.row
    days = t.days(g["time"])
    obs = g[sized]
    sigma = sigma_from_interval(obs["extent_mm_low"].to_numpy(float),
                                obs["extent_mm_high"].to_numpy(float))
    fit = fit_segmented(days[sized], obs["extent_mm"].to_numpy(float), sigma)
    t.fit = fit
    rate, lo, hi = fit.rate_interval()
    last = float(days[sized].max())
    mean, se = fit.mean(np.array([last]))
    q = fit.quantile
    bounds_exceeded = 0
    if bound.any():
        m_b, se_b = fit.mean(days[bound])
        bounds_exceeded = int(np.sum(m_b - q * se_b > g.loc[bound, "upper_bound_mm"]
                                     .to_numpy(float)))
    row.update(growth_mm_per_day=rate, growth_mm_per_day_low=_f(lo),
               growth_mm_per_day_high=_f(hi), fit_scale=fit.scale,
               n_downweighted=int(np.sum(fit.weights < 0.5)),
               n_bounds_exceeded=bounds_exceeded,
               trend_extent_mm=float(mean[0]), trend_extent_mm_low=_f(mean[0] - q * se[0]),
               trend_extent_mm_high=_f(mean[0] + q * se[0]),
               change_points=";".join(_iso(t.date(h)) for h in fit.hinges_days) or None)
    if fit.hinges_days:
        row["growth_before_mm_per_day"] = fit.rate(-2)[0]
    growing = lo > 0.0
    status = GROWING if growing else NOT_GROWING
    words = [f"growth {rate:.3g} mm/day (90 % {lo:.3g} to {hi:.3g})"
             if math.isfinite(hi) else f"growth {rate:.3g} mm/day"]
    if fit.hinges_days:
        words.append(f"accelerated on {t.date(fit.hinges_days[-1]).date()} from "
                     f"{row['growth_before_mm_per_day']:.3g} mm/day")
    if limit_mm is not None:
        status, said = _limit(t, fit, limit_mm, days, sized, as_of, status)
        words.append(said)
    if bounds_exceeded:
        words.append(f"the trend lies above {bounds_exceeded} below-resolution bound(s)")
    row.update(status=status, message="; ".join(words) + failed)


def _limit(t: MachineTrend, fit: SegmentedFit, limit_mm: float, days: np.ndarray,
           sized: np.ndarray, as_of: pd.Timestamp, status: str) -> tuple[str, str]:
    row = t.row
    first, last = float(days[sized].min()), float(days[sized].max())
    horizon = max(last - first, MIN_HORIZON_DAYS)
    est, low, high = limit_crossing(fit, limit_mm, first, last + horizon)
    latest_low = row.get("latest_extent_mm_low")
    now = (as_of - t.origin).total_seconds() / DAY_S
    reached = (est is not None and est <= last) or (
        latest_low is not None and latest_low >= limit_mm)
    to_days = {}
    for key, value in (("limit_date", est), ("limit_date_low", low), ("limit_date_high", high)):
        row[key] = _iso(t.date(value))
        to_days[key] = None if value is None else value - now
    row.update(days_to_limit=to_days["limit_date"], days_to_limit_low=to_days["limit_date_low"],
               days_to_limit_high=to_days["limit_date_high"])
    if reached:
        when = row["limit_date"] or row["latest_timestamp"]
        return LIMIT_REACHED, f"limit {limit_mm:g} mm reached ({str(when)[:10]})"
    if est is None:
        return status, (f"limit {limit_mm:g} mm not reached within {horizon:.0f} days of the "
                        "last record (not predicted further)")
    span = (f"{str(row['limit_date_low'] or '?')[:10]} to "
            f"{str(row['limit_date_high'] or 'later')[:10]}")
    return status, f"limit {limit_mm:g} mm on {row['limit_date'][:10]} (90 % {span})"

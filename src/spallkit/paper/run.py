"""One run of the paper's case study into an output folder.

:func:`run_paper` loads the case, checks the folder (:func:`prepare_out_dir`), computes
(:mod:`spallkit.paper.compute`), summarises and judges the claims
(:mod:`spallkit.paper.claims`), applies an optional estimator to the simulated records,
draws the figures (:mod:`spallkit.paper.figures`), renders the page
(:mod:`spallkit.paper.report`) and writes every file atomically. :func:`paper_estimator`
adapts spallkit's own size estimator to the ``estimator`` hook.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import xarray as xr

from ..errors import SpallkitError
from .claims import summarise
from .compute import (
    PAPER_EXTENTS_DEG,
    Progress,
    compute,
    paper_settings,
    split_progress,
    study_defects,
)

#: Marker file that identifies a folder written by ``spallkit paper``.
MARKER = ".spallkit-paper"
FIGURES = ("fig2", "fig3", "fig4", "fig5")
OUTPUT_FILES = ("report.html", *(f"{f}.{e}" for f in FIGURES for e in ("png", "svg")),
                "results.nc", "summary.json")

#: ``estimator(case_without_defect, signals) -> dict`` (see :func:`run_paper`).
Estimator = Callable[[Any, xr.Dataset], dict]


def prepare_out_dir(out_dir: Path, *, force: bool) -> None:
    """Create ``out_dir``, or accept it if empty or written by an earlier ``spallkit paper``;
    refuse a foreign non-empty folder unless ``force``. Then leave the marker file."""
    from .. import __version__
    from ..io.outputs import atomic_write

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SpallkitError(f"--out {out_dir} is a file, not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / MARKER).is_file() \
            and not force:
        raise SpallkitError(f"{out_dir} is not empty and was not written by spallkit paper; "
                            "choose another --out or pass --force to write into it")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpallkitError(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    # Written first, so that a later run recognises even an interrupted one as its own.
    with atomic_write(out_dir / MARKER) as tmp:
        tmp.write_text(json.dumps({"written_by": "spallkit paper", "version": __version__,
                                   "files": list(OUTPUT_FILES)}, indent=2) + "\n")


def paper_estimator(case, signals: xr.Dataset) -> dict:
    """Apply :func:`spallkit.estimator.estimate.estimate_defect` to a simulated record:
    the size estimate from the signal alone, with the case minus its defect.

    Returns ``extent_deg``, ``extent_interval_deg`` (90 %), ``confidence``, ``size_class``,
    ``branch_k``, ``branch_probabilities``, ``delta_t_ms``, ``ruled_out_deg``, ``answer``
    (in words), ``assembly`` and ``message`` (NaN values and the reason when the estimator
    refuses the record).
    """
    from ..estimator.estimate import estimate_defect
    from ..io import Signal

    sig = Signal(float(signals.attrs["sample_rate_hz"]), ax=signals["ax_m_per_s2"].values,
                 ay=signals["ay_m_per_s2"].values)
    try:
        res = estimate_defect(sig, case)
    except SpallkitError as exc:
        return {"extent_deg": float("nan"), "confidence": float("nan"), "message": str(exc)}
    d = res.to_dict()
    out = {"extent_deg": float("nan") if res.extent_deg is None else res.extent_deg,
           "extent_interval_deg": d.get("extent_interval_deg"),
           "confidence": float("nan") if res.confidence is None else res.confidence,
           "size_class": d.get("size_class"),
           "branch_k": -1 if res.order is None else res.order,
           "branch_probabilities": d.get("branch_probabilities") or {},
           "delta_t_ms": float("nan") if res.delta_t_s is None else 1e3 * res.delta_t_s}
    ruled_out = [f"{c.extent_deg:.1f}" for c in res.candidates
                 if c.extent_deg != res.extent_deg and c.feasible][:4]
    out["ruled_out_deg"] = ", ".join(ruled_out)
    out["answer"] = d.get("answer", "")
    out["assembly"] = d.get("assembly", "")
    out["message"] = res.message
    return out


#: Sensor noise added to the records the estimator is given, dB below the signal: a real
#: accelerometer always has a noise floor, and the estimator needs one (on a noise-free
#: record the ring-down spectra have deep nulls that its fit of level and floor cannot
#: follow, and it then reports a poor fit). 30 dB is the quiet end of its benchmark.
ESTIMATOR_SNR_DB = 30.0


def _check_settings(case, settings) -> None:
    """Refuse records that would be empty or aliased, and spectra finer than the record
    can resolve, before anything is computed or written."""
    from ..casetools import check_record

    check_record(case, settings.duration_s, settings.sample_rate_hz,
                 duration_from="[simulation] duration_s" + (" (--quick)" if settings.quick
                                                             else ""),
                 rate_from="[simulation] sample_rate_hz")
    if settings.duration_s * settings.resolution_hz < 1.0:
        raise SpallkitError(
            f"[spectrum] resolution_hz = {settings.resolution_hz:g} needs records of at "
            f"least {1.0 / settings.resolution_hz:.3g} s, and these are "
            f"{settings.duration_s:g} s; choose a coarser resolution or a longer record")


def _estimates(case, ds: xr.Dataset, estimator: Estimator, progress: Progress) -> list[dict]:
    """``estimator`` on each defect's simulated record, given the case without its defect."""
    import numpy as np

    estimates = []
    rng = np.random.default_rng(case.operating.seed)
    for k, name in enumerate(ds["defect"].values):
        progress(k / ds.sizes["defect"], f"estimating {name}")
        sig = ds[["ax_m_per_s2", "ay_m_per_s2"]].sel(defect=name).drop_vars(
            ["defect", "defect_extent_deg", "defect_start_rad", "defect_end_rad"])
        for var in ("ax_m_per_s2", "ay_m_per_s2"):  # the record as a sensor gives it
            x = sig[var].values
            noise = 10.0 ** (-ESTIMATOR_SNR_DB / 20.0) * float(np.std(x))
            sig[var] = sig[var].copy(data=x + noise * rng.standard_normal(x.size))
        sig.attrs = {"sample_rate_hz": float(ds.attrs["sample_rate_hz"]),
                     "snr_db": ESTIMATOR_SNR_DB}
        est = dict(estimator(case.with_defect(None), sig))
        est["true_extent_deg"] = float(ds["defect_extent_deg"].sel(defect=name))
        est["sensor_noise_db"] = ESTIMATOR_SNR_DB
        estimates.append(est)
    return estimates


def _write_figures(ds: xr.Dataset, out_dir: Path, progress: Progress) -> dict[str, bytes]:
    """Figs. 2 to 5 as PNG and SVG; returns the PNG bytes for the report."""
    from ..io.outputs import atomic_write
    from . import figures

    draw = {"fig2": figures.plot_load_distribution, "fig3": figures.plot_stiffness_and_modes,
            "fig4": figures.plot_time_response, "fig5": figures.plot_spectra}
    pngs: dict[str, bytes] = {}
    for k, (name, fn) in enumerate(draw.items()):
        progress(k / len(draw), f"drawing {name}")
        fig = fn(ds)
        for fmt in ("png", "svg"):
            with atomic_write(out_dir / f"{name}.{fmt}") as tmp:
                fig.savefig(tmp, format=fmt, dpi=110 if fmt == "png" else None)
        pngs[name] = (out_dir / f"{name}.png").read_bytes()
    return pngs


def run_paper(
    out_dir: Path,
    *,
    case_file: Path | None = None,
    quick: bool = False,
    force: bool = False,
    progress: Progress | None = None,
    estimator: Estimator | None = None,
) -> dict[str, Any]:
    """Reproduce the paper's case study (Section 4, Figures 2 to 5) into ``out_dir``.

    Writes ``report.html`` (self-contained), ``fig2`` to ``fig5`` as PNG and SVG,
    ``results.nc`` (the dataset of :func:`~spallkit.paper.compute.compute`, SI units, with
    the case file and provenance in its attributes) and ``summary.json``, each atomically.

    Parameters
    ----------
    out_dir : Path
        Created if missing. A non-empty folder not written by an earlier run (no
        ``.spallkit-paper`` marker) is refused unless ``force``; other files in it are
        never deleted.
    case_file : Path, optional
        Case file (TOML); default the packaged ``paper.toml``. Its bearing, assembly,
        operating point, damping, record and spectrum settings are used, with square
        outer-race defects of 20 and 60 deg of its defect's depth and centre (50 um at 270
        deg without one).
    quick : bool
        A short run for tests (0.3 s records, coarse cage grid) that writes every file.
    force : bool
        Write into a non-empty folder that ``spallkit paper`` did not write.
    progress : callable, optional
        ``progress(fraction_done, stage_label)``; the fraction rises from 0 to exactly 1.
    estimator : callable, optional
        ``estimator(case_without_defect, signals) -> dict`` with keys such as
        ``extent_deg`` (deg) and ``confidence``; ``signals`` holds ``ax_m_per_s2``,
        ``ay_m_per_s2`` (m/s^2) over ``time_s`` (s), shape ``(n_samples,)`` each, with
        attribute ``sample_rate_hz``: the simulated record plus seeded white sensor noise
        :data:`ESTIMATOR_SNR_DB` below it. Called once per defect; the results fill the
        report's "Estimator" section. :func:`paper_estimator` is spallkit's own.

    Returns
    -------
    dict
        The content of ``summary.json``: the numbers and claims of
        :func:`~spallkit.paper.claims.summarise`, ``provenance``, ``estimates`` (None
        without an estimator), ``files`` and ``timing_s`` (s).

    Raises
    ------
    SpallkitError
        For an unusable case or output folder, before anything is written.

    Examples
    --------
    A folder with someone else's files is left alone:

    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "notes.txt").write_text("mine")
    >>> run_paper(folder, quick=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    spallkit.errors.SpallkitError: ... is not empty and was not written by spallkit paper; ...
    >>> sorted(p.name for p in folder.iterdir())
    ['notes.txt']

    A run (about 10 s with ``quick``; omit it for the paper's resolution):

    >>> summary = run_paper(folder / "report", quick=True)  # doctest: +SKIP
    >>> sum(c["reproduced"] for c in summary["claims"])  # doctest: +SKIP
    9
    """
    from ..casefile import load_case, paper_case, paper_case_text, read_case_text
    from ..io.locks import identity
    from ..io.outputs import check_free_space

    start = time.perf_counter()
    out_dir = Path(out_dir)
    if case_file is None:
        raw, case, source = paper_case_text().encode("utf-8"), paper_case(), \
            "paper.toml (packaged)"
        text = paper_case_text()
    else:
        case = load_case(case_file)
        raw, source = Path(case_file).read_bytes(), str(case_file)
        text = read_case_text(case_file)
    settings = paper_settings(case, quick=quick)
    study_defects(case)  # fail on an unsupported defect before touching the folder
    _check_settings(case, settings)
    check_free_space(out_dir, bytes_needed(case, settings), what="the paper's report")
    before = {name: identity(out_dir / name) for name in OUTPUT_FILES}
    made = not out_dir.exists()
    prepare_out_dir(out_dir, force=force)
    try:
        return _run(case, settings, out_dir, raw=raw, text=text, source=source, quick=quick,
                    start=start, progress=progress, estimator=estimator)
    except Exception:
        # nothing half-made: no figures without their report (an interrupt keeps the
        # complete files, and says so)
        for name, found in before.items():
            if identity(out_dir / name) != found:
                (out_dir / name).unlink(missing_ok=True)
        if made:  # the folder is this run's: none of it is left
            with contextlib.suppress(OSError):
                (out_dir / MARKER).unlink(missing_ok=True)
                out_dir.rmdir()
        raise


def bytes_needed(case, settings) -> float:
    """About the disk space of the report's folder, in bytes: ~4 MB of figures and
    report, and results.nc with the two defects' records (at most a third of their size in
    memory, :func:`~spallkit.casetools.record_bytes`, once compressed)."""
    from ..casetools import record_bytes

    n = math.ceil(settings.duration_s * settings.sample_rate_hz)
    return 4e6 + 2 * record_bytes(case, n, netcdf=True) / 3.0


def _run(case, settings, out_dir: Path, *, raw: bytes, text: str, source: str, quick: bool,
         start: float, progress: Progress | None, estimator: Estimator | None
         ) -> dict[str, Any]:
    from .. import __version__
    from ..casefile import case_hash
    from ..io.outputs import atomic_write
    from ..io.writers import write_netcdf
    from .report import case_rows, render_report

    stage = split_progress(progress, {"compute": 5.0, "estimator": 0.5 if estimator else 0.0,
                                      "figures": 5.0, "write": 1.0})
    ds = compute(case, settings, stage["compute"])
    t_compute = time.perf_counter() - start
    summary = summarise(case, ds)
    estimates = None if estimator is None else _estimates(case, ds, estimator,
                                                          stage["estimator"])
    t0 = time.perf_counter()
    pngs = _write_figures(ds, out_dir, stage["figures"])
    t_figures = time.perf_counter() - t0

    stage["write"](0.2, "writing report")
    created = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    summary["provenance"] = {
        "spallkit_version": __version__, "case_file": source, "case_sha256": case_hash(raw),
        "created_utc": created, "quick": quick,
        "settings": {"duration_s": settings.duration_s,
                     "sample_rate_hz": settings.sample_rate_hz,
                     "resolution_hz": settings.resolution_hz, "window": settings.window,
                     "cage_angles_per_revolution": int(ds.sizes["cage_angle_rad"]),
                     "extents_deg": list(PAPER_EXTENTS_DEG),
                     "depth_um": float(ds.attrs["depth_m"]) * 1e6,
                     "center_deg": math.degrees(float(ds.attrs["center_rad"]))},
        "simulation": json.loads(ds.attrs["simulation_json"]),
    }
    summary["estimates"] = estimates
    summary["files"] = list(OUTPUT_FILES)
    summary["timing_s"] = {"compute": t_compute, "figures": t_figures,
                           "run": time.perf_counter() - start}
    html = render_report(summary, pngs, case_rows(case), estimates=estimates)
    with atomic_write(out_dir / "report.html") as tmp:
        tmp.write_text(html, encoding="utf-8")

    stage["write"](0.5, "writing results.nc")
    ds.attrs.update(spallkit_version=__version__, case_sha256=case_hash(raw),
                    case_file=source, case_toml=text, created_utc=created,
                    title="spallkit paper: case study of the seed paper, Section 4")
    write_netcdf(out_dir / "results.nc", ds)
    summary["timing_s"]["total"] = time.perf_counter() - start
    with atomic_write(out_dir / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    stage["write"](1.0, "done")
    return summary


__all__ = ["FIGURES", "MARKER", "OUTPUT_FILES", "paper_estimator", "prepare_out_dir",
           "run_paper"]

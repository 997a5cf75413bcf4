"""What :func:`~spallkit.estimator.estimate.estimate_defect` answers: the size with its
interval and words, the candidates weighed, the timing and spectra measured, and the
assembly and path used, in SI units (converted to degrees and millimetres only in the
properties and :meth:`EstimateResult.to_dict`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..model.transfer import TransferPath
from .stage1 import EventTiming, FaultEvidence
from .verdict import BELOW_RESOLUTION

if TYPE_CHECKING:  # the annotation only: the answer does not need the search's machinery
    from .search import Candidate


@dataclass(frozen=True)
class EstimateResult:
    """What :func:`~spallkit.estimator.estimate.estimate_defect` found, in SI units;
    ``extent_rad`` is None when no fault is seen. ``to_dict()`` gives degrees, millimetres
    and micrometres."""

    success: bool
    message: str
    fault: FaultEvidence  # (a plain mapping where a result is made by hand)
    extent_rad: float | None = None
    extent_m: float | None = None  # arc length on the defective raceway
    #: the race whose defect was sized ("outer" or "inner"), None where none was
    race: str | None = None
    order: int | None = None
    family: str | None = None
    depth_m: float | None = None  # depth of the best candidate (assumed or searched)
    delta_t_s: float | None = None
    delta_t_std_s: float | None = None
    delta_t_events_s: float | None = None  # raw interval between the detected events
    confidence: float | None = None
    ambiguous: bool = False
    #: why the model itself is in doubt for this record, in words ("" for none): a
    #: calibration the record contradicts, or two searches that disagree on the branch.
    #: It is common to the machine's records, so no combination of them removes it.
    model_caveat: str = ""
    candidates: tuple[Candidate, ...] = ()
    timing: EventTiming | None = None
    #: measured mode-band PSD per channel ``(frequency_hz, psd)`` or None, for plots
    spectra: tuple = ()
    analysis_start_s: float = 0.0
    #: 90 % interval of the extent (rad), calibration uncertainty included
    extent_interval_rad: tuple[float, float] | None = None
    branch_probabilities: dict = field(default_factory=dict)  # k -> probability
    #: "sized", "branch uncertain", "below resolution", "near a multiple of the ball spacing"
    size_class: str | None = None
    bound_rad: tuple[float, float] | None = None  # the bound of a bound-only answer
    answer: str = ""  # the answer in words (text line and figure headline)
    assembly: str = ""  # which assembly was used, and whether it was calibrated
    calibrated: bool = False
    #: the housing's transfer path fitted with the chosen candidate, where the case had
    #: none and the record needed one (:mod:`spallkit.estimator.housing`), else None
    housing: TransferPath | None = None
    mm_per_rad: float = float("nan")  # arc length of a radian on the sized raceway, mm
    #: spread of the extent around each candidate in the interval's mixture, rad (for
    #: combining records: :mod:`spallkit.estimator.combine`)
    extent_std_rad: float | None = None
    #: the part of that spread that is the model's own and common to every record of
    #: the machine's case (the race's, and its timing through the case's transfer path:
    #: :meth:`~spallkit.estimator.forward.ForwardModel.model_std_rad`), rad; no
    #: combination of records removes it
    model_std_rad: float = 0.0
    #: for the record-versus-model view: ``(candidate, synthesized Features)`` of the
    #: chosen candidate and the runner-up (``estimate_defect(..., keep_views=True)``)
    views: tuple = field(default=(), repr=False)
    #: ``(sample_rate_hz, samples)``: the start of the record (ay, else ax) through the
    #: first shown ball passes after the analysis start, for :meth:`plot`
    excerpt: tuple | None = field(default=None, repr=False)

    def plot(self, fig=None, *, passes: int = 3):
        """The answer, the spectra against the candidates' mode bands, the record's first
        ``passes`` ball passes with the events, and (with ``keep_views``) the record against
        the model (:func:`spallkit.estimator.plot.estimate_plot`); a new Figure unless
        ``fig`` (a Figure, or a 3x1 array of Axes) is given. Needs a sized answer."""
        from .plot import estimate_plot

        if self.timing is None:
            raise ValueError(f"nothing to plot: {self.message}")
        return estimate_plot(self, None, axes=fig, passes=passes)

    @property
    def extent_deg(self) -> float | None:
        """The extent in degrees, for display."""
        return None if self.extent_rad is None else math.degrees(self.extent_rad)

    @property
    def extent_mm(self) -> float | None:
        """The arc length in millimetres, for display."""
        return None if self.extent_m is None else self.extent_m * 1e3

    @property
    def depth_um(self) -> float | None:
        """The depth in micrometres, for display."""
        return None if self.depth_m is None else self.depth_m * 1e6

    def to_dict(self) -> dict:
        def deg(pair):
            return None if pair is None else [math.degrees(v) for v in pair]

        def mm(pair):
            return None if pair is None else [v * self.mm_per_rad for v in pair]

        below = self.size_class == BELOW_RESOLUTION and self.bound_rad is not None
        return {
            "success": self.success, "message": self.message, "answer": self.answer,
            "race": self.race,
            "size_class": self.size_class, "extent_deg": self.extent_deg,
            "extent_mm": self.extent_mm,
            "extent_interval_deg": deg(self.extent_interval_rad),
            "extent_interval_mm": mm(self.extent_interval_rad),
            "upper_bound_mm": self.bound_rad[1] * self.mm_per_rad if below else None,
            "bound_deg": deg(self.bound_rad), "bound_mm": mm(self.bound_rad),
            "branch_probabilities": {str(k): v for k, v in
                                     self.branch_probabilities.items()},
            "assembly": self.assembly, "calibrated": self.calibrated,
            "housing": None if self.housing is None else self.housing.to_dict(),
            "order": self.order, "family": self.family,
            "depth_um": self.depth_um,
            "delta_t_s": self.delta_t_s, "delta_t_std_s": self.delta_t_std_s,
            "delta_t_events_s": self.delta_t_events_s,
            "confidence": self.confidence, "ambiguous": self.ambiguous,
            "model_caveat": self.model_caveat,
            "fault": dict(self.fault),
            "candidates": [c.to_dict() for c in self.candidates],
        }

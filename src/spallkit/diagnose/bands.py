"""Bearing fault frequencies and fault bands, as MATLAB's ``bearingFaultBands`` gives them.

From the geometry (:class:`~spallkit.model.bearing.BearingGeometry`) and the shaft speed:
the fundamental train (cage) frequency FTF (Eq. 2 of the paper), the ball-pass frequencies
of the outer and inner races BPFO and BPFI, the ball-spin frequency BSF (a ball defect
strikes both races once a spin: 2xBSF), their harmonics, and the sidebands that the
classical signatures carry: BPFI +- k f_shaft (the inner-race defect turns through the
load zone once a revolution) and 2xBSF +- k FTF (the ball travels with the cage through
it); Randall & Antoni, MSSP 25 (2011) 485, Sec. 2.2 and Table 1. Everything is computed in
orders of the shaft speed and scaled to hertz, so one table serves any speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.bearing import BearingGeometry, characteristic_frequencies

#: the four families, by their usual names, and the part of the bearing each points to
FAMILIES = ("BPFO", "BPFI", "BSF", "FTF")
PART = {"BPFO": "outer race", "BPFI": "inner race", "BSF": "ball", "FTF": "cage"}


@dataclass(frozen=True)
class FaultOrders:
    """The defect frequencies of a bearing in orders of the shaft speed (cycles/rev).

    Examples
    --------
    >>> cwru = BearingGeometry(9, 0.3126 * 0.0254, 1.537 * 0.0254)  # CWRU 6205-2RS
    >>> f = fault_orders(cwru)
    >>> round(f.bpfo * 1797 / 60, 1), round(f.bpfi * 1797 / 60, 1)  # published 107.4, 162.2
    (107.4, 162.2)
    """

    ftf: float
    bpfo: float
    bpfi: float
    bsf: float

    def fundamental(self, family: str) -> float:
        """The order of a family's fundamental line: 2xBSF for the ball family (a ball
        defect strikes the inner and the outer race once each spin)."""
        return {"BPFO": self.bpfo, "BPFI": self.bpfi, "BSF": 2.0 * self.bsf,
                "FTF": self.ftf}[family]

    def sideband_spacing(self, family: str) -> float:
        """The order spacing of a family's sidebands: the shaft for BPFI, the cage for the
        ball, none (0) for BPFO and FTF."""
        return {"BPFO": 0.0, "BPFI": 1.0, "BSF": self.ftf, "FTF": 0.0}[family]

    def to_dict(self, shaft_speed_hz: float | None = None) -> dict:
        d = {"ftf_order": self.ftf, "bpfo_order": self.bpfo, "bpfi_order": self.bpfi,
             "bsf_order": self.bsf}
        if shaft_speed_hz is not None:
            d.update({k.replace("order", "hz"): v * shaft_speed_hz for k, v in d.items()})
        return d


def fault_orders(geometry: BearingGeometry) -> FaultOrders:
    """FTF, BPFO, BPFI and BSF in orders, from the paper's kinematics (Eqs. 2 to 4,
    :func:`spallkit.model.bearing.characteristic_frequencies` at 1 Hz)."""
    f = characteristic_frequencies(geometry, 1.0)
    return FaultOrders(ftf=f.cage_hz, bpfo=f.bpfo_hz, bpfi=f.bpfi_hz, bsf=f.ball_spin_hz)


@dataclass(frozen=True)
class FaultBands:
    """Labelled fault bands: one row per line (a family's harmonic or sideband).

    ``order`` and the band edges are in orders of the shaft speed; ``frequency_hz`` and
    ``low_hz``/``high_hz`` are those at ``shaft_speed_hz``.
    """

    shaft_speed_hz: float
    label: tuple[str, ...]
    family: tuple[str, ...]
    harmonic: np.ndarray  # (n,) int, 1 = the fundamental
    sideband: np.ndarray  # (n,) int, -k..k, 0 = the harmonic itself
    order: np.ndarray  # (n,)
    low_order: np.ndarray
    high_order: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.order * self.shaft_speed_hz

    @property
    def low_hz(self) -> np.ndarray:
        return self.low_order * self.shaft_speed_hz

    @property
    def high_hz(self) -> np.ndarray:
        return self.high_order * self.shaft_speed_hz

    def __len__(self) -> int:
        return len(self.label)

    def to_dict(self) -> list[dict]:
        return [{"label": lab, "family": fam, "harmonic": int(h), "sideband": int(s),
                 "order": float(o), "frequency_hz": float(o * self.shaft_speed_hz),
                 "low_hz": float(lo * self.shaft_speed_hz),
                 "high_hz": float(hi * self.shaft_speed_hz)}
                for lab, fam, h, s, o, lo, hi in zip(
                    self.label, self.family, self.harmonic, self.sideband, self.order,
                    self.low_order, self.high_order, strict=True)]


def family_lines(orders: FaultOrders, family: str, *, harmonics: int, sidebands: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(harmonic, sideband, order)`` of every line of one family (sidebands only where
    the family has them)."""
    f0, ds = orders.fundamental(family), orders.sideband_spacing(family)
    k = np.arange(-sidebands, sidebands + 1) if ds > 0 else np.zeros(1, int)
    h = np.repeat(np.arange(1, harmonics + 1), k.size)
    s = np.tile(k, harmonics)
    return h, s, h * f0 + s * ds


def line_label(family: str, h: int, s: int) -> str:
    """A line's label, ``"2xBPFI-fs"``, ``"1x2xBSF+FTF"``."""
    base = f"{h}x{'2xBSF' if family == 'BSF' else family}"
    if s == 0:
        return base
    side = "fs" if family == "BPFI" else "FTF"
    return f"{base}{'+' if s > 0 else '-'}{abs(s) if abs(s) > 1 else ''}{side}"


def fault_bands(geometry: BearingGeometry, shaft_speed_hz: float = 1.0, *,
                harmonics: int = 3, sidebands: int = 1, width_fraction: float = 0.02,
                families: tuple[str, ...] = FAMILIES) -> FaultBands:
    """The fault bands of a bearing, labelled (``"2xBPFI-fs"``).

    Parameters
    ----------
    geometry : BearingGeometry
    shaft_speed_hz : float
        Shaft speed; 1 gives the bands in orders.
    harmonics : int
        Harmonics 1..N of each family's fundamental (BPFO, BPFI, 2xBSF, FTF).
    sidebands : int
        Sidebands on each side: BPFI +- k f_shaft, 2xBSF +- k FTF.
    width_fraction : float
        Each band spans its line +- this fraction of the harmonic's own frequency (the
        uncertainty of a fault order, from slip and speed, grows with the harmonic).
    families : tuple of str
        Any of ``"BPFO"``, ``"BPFI"``, ``"BSF"``, ``"FTF"``.

    Returns
    -------
    FaultBands

    Examples
    --------
    >>> mfpt = BearingGeometry(8, 0.235 * 0.0254, 1.245 * 0.0254)
    >>> b = fault_bands(mfpt, 25.0, harmonics=2, families=("BPFI",))
    >>> b.label
    ('1xBPFI-fs', '1xBPFI', '1xBPFI+fs', '2xBPFI-fs', '2xBPFI', '2xBPFI+fs')
    >>> [round(float(f), 2) for f in b.frequency_hz[:3]]
    [93.88, 118.88, 143.88]
    """
    if not shaft_speed_hz > 0:
        raise ValueError(f"shaft_speed_hz = {shaft_speed_hz!r} must be > 0")
    if harmonics < 1 or sidebands < 0:
        raise ValueError("give harmonics >= 1 and sidebands >= 0")
    if not 0 <= width_fraction < 0.5:
        raise ValueError(f"width_fraction = {width_fraction!r} must lie in [0, 0.5)")
    unknown = set(families) - set(FAMILIES)
    if unknown:
        raise ValueError(f"unknown fault families {sorted(unknown)}; use {', '.join(FAMILIES)}")
    orders = fault_orders(geometry)
    rows = []
    for fam in families:
        h, s, o = family_lines(orders, fam, harmonics=harmonics, sidebands=sidebands)
        half = width_fraction * h * orders.fundamental(fam)
        rows += [(line_label(fam, hi, si), fam, hi, si, oi, oi - w, oi + w)
                 for hi, si, oi, w in zip(h, s, o, half, strict=True)]
    lab, fam, h, s, o, lo, hi = zip(*rows, strict=True)
    return FaultBands(float(shaft_speed_hz), lab, fam, np.array(h), np.array(s), np.array(o),
                      np.array(lo), np.array(hi))

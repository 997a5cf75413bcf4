"""Linearised multi-body model and its rigid-body modes (paper Sections 3.3 and 3.4).

Eq. (18) is linearised about the quasi-static solution of Eq. (15); Eq. (19) assembles its
stiffness and damping; Eq. (21) is its first-order (state-space) eigenproblem, solved here
in the equivalent form ``A z = lambda z`` with ``A = [[0, I], [-M^-1 K, -M^-1 C]]``
(ERRATA note 8). Eq. (21) as printed carries a sign slip: ``[[0, -K], [-M, 0]] v =
-lambda [[M, C], [0, M]] v`` reduces to ``(lambda^2 M + lambda C - K) v = 0``; the intended
pencil is ``[[0, -K], [M, 0]] v = lambda [[M, C], [0, M]] v``, whose eigenvalues are those of
``A`` (checked in the tests). Eq. (22) turns the eigenvalues into natural frequencies and
damping ratios.

Degrees of freedom are ordered as in Eq. (10): ``[x_i, y_i, x_o, y_o]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .bearing import DEFAULT_CAGE_STEPS, characteristic_frequencies
from .params import Assembly, Case
from .quasistatic import LoadDistribution, load_distribution
from .stiffness import bearing_damping, bearing_stiffness, contact_damping_constant

if TYPE_CHECKING:  # xarray costs a quarter of a second: imported where used
    import xarray as xr

#: Columns of the per-mode arrays: the two most x-dominated modes, then the two y modes,
#: each pair in ascending frequency (Section 4.3).
MODE_LABELS = ("x1", "x2", "y1", "y2")
# Fixed right-hand side for inverse iteration; generic so it is never orthogonal to a mode.
_PROBE = np.array([1.0, 0.7548776662, 0.5698402910, 0.4301597090])


def mass_matrix(assembly: Assembly) -> np.ndarray:
    """``M`` of Eqs. (13) and (14), shape (4, 4)."""
    mi, mo = assembly.inner_mass_kg, assembly.outer_mass_kg
    return np.diag([mi, mi, mo, mo])


def _couple(bearing_part: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Block form of Eq. (19): ``[[B, -B], [-B, B + S]]``."""
    n = bearing_part.shape[:-2]
    out = np.empty(n + (4, 4))
    out[..., :2, :2] = bearing_part
    out[..., :2, 2:] = -bearing_part
    out[..., 2:, :2] = -bearing_part
    out[..., 2:, 2:] = bearing_part + support
    return out


def linearised_stiffness(k_b: np.ndarray, assembly: Assembly) -> np.ndarray:
    """``K_bar`` of Eq. (19) from ``K_b`` (Eq. 17) and ``K_o`` (Eq. 14); shape (..., 4, 4)."""
    k_o = np.diag([assembly.support_stiffness_x_N_per_m, assembly.support_stiffness_y_N_per_m])
    return _couple(k_b, k_o)


def linearised_damping(c_b: np.ndarray, assembly: Assembly) -> np.ndarray:
    """``C_bar`` of Eq. (19) from ``C_b`` (Eq. 20) and ``C_o`` (Eq. 14); shape (..., 4, 4)."""
    c_o = np.diag([assembly.support_damping_x_Ns_per_m, assembly.support_damping_y_Ns_per_m])
    return _couple(c_b, c_o)


def state_matrix(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """First-order form of Eq. (18), ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, shape
    ``(n, 8, 8)``, for ``mass (4, 4)`` and ``stiffness, damping (n, 4, 4)``: ``dz/dt = A z``
    with ``z = [q, dq/dt]``, whose eigenvalues are the ``lambda`` of Eq. (21)."""
    minv = np.linalg.inv(mass)
    a = np.zeros((stiffness.shape[0], 8, 8))
    a[:, :4, 4:] = np.eye(4)
    a[:, 4:, :4] = -minv @ stiffness
    a[:, 4:, 4:] = -minv @ damping
    return a


def eigen_modes(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray):
    """Solve Eq. (21) and apply Eq. (22) at every cage angle.

    Parameters
    ----------
    mass : (4, 4) array
    stiffness, damping : (n, 4, 4) arrays
        ``K_bar`` and ``C_bar`` of Eq. (19).

    Returns
    -------
    omega : (n, 4) array
        Undamped natural frequencies ``|lambda_n|`` in rad/s, columns ordered
        ``x1, x2, y1, y2`` (two most x-dominated modes first, each pair by frequency).
    zeta : (n, 4) array
        Damping ratios ``|Re lambda_n| / |lambda_n|``.
    x_fraction : (n, 4) array
        Share of the mode shape's squared amplitude in the x degrees of freedom (1: pure x).

    Notes
    -----
    Eigenvalues come from LAPACK (``numpy.linalg.eigvals``); each mode shape is then one step
    of inverse iteration, ``(lambda^2 M + lambda C + K) v = b``, which is exact to rounding
    for an eigenvalue known to machine precision and costs far less than computing all
    eight eigenvectors of the state matrix.
    """
    n = stiffness.shape[0]
    lam = np.linalg.eigvals(state_matrix(mass, stiffness, damping))
    # One of each conjugate pair: the four with the largest imaginary part.
    order = np.argsort(-lam.imag, axis=1)[:, :4]
    lam = np.take_along_axis(lam, order, axis=1)
    # Shift by a relative 1e-10 so the pencil is never exactly singular; the nearest mode
    # still dominates the solution by a factor ~1e10 (classical inverse iteration).
    shift = (lam * (1.0 + 1e-10))[..., None, None]
    pencil = shift**2 * mass + shift * damping[:, None] + stiffness[:, None]
    with np.errstate(all="ignore"):
        v = np.linalg.solve(pencil, np.broadcast_to(_PROBE.astype(complex)[:, None],
                                                    (n, 4, 4, 1)))[..., 0]
    amp = np.abs(v) ** 2
    x_fraction = (amp[..., 0] + amp[..., 2]) / amp.sum(axis=-1)
    omega = np.abs(lam)
    zeta = np.abs(lam.real) / omega
    # Label: the two most x-dominated modes are x1, x2 (ascending frequency), the others y.
    by_x = np.argsort(-x_fraction, axis=1, kind="stable")
    groups = []
    for part in (by_x[:, :2], by_x[:, 2:]):
        idx = np.take_along_axis(part, np.argsort(np.take_along_axis(omega, part, 1), 1), 1)
        groups.append(idx)
    pick = np.concatenate(groups, axis=1)
    return (np.take_along_axis(omega, pick, 1), np.take_along_axis(zeta, pick, 1),
            np.take_along_axis(x_fraction, pick, 1))


def cage_angle_grid(case: Case, cage_steps: int = DEFAULT_CAGE_STEPS) -> np.ndarray:
    """Cage angles covering one period of the stiffness variation.

    Outer-race or no defect: one ball spacing (the ball set repeats, Section 4.3).
    Inner-race defect: one shaft revolution (the defect returns to the load zone).
    """
    bearing = case.bearing
    span = bearing.ball_spacing_rad
    if case.defect is not None and case.defect.race == "inner":
        span = 2.0 * math.pi * bearing.cage_ratio
    return np.linspace(0.0, span, cage_steps, endpoint=False)


@dataclass(frozen=True, eq=False)
class ModalResult:
    """Load distribution, stiffness and rigid-body modes at ``n`` cage angles (SI units).

    Returned by :func:`modal_analysis`. Arrays are plain numpy, indexed by cage angle first;
    the per-mode arrays have one column per label of :attr:`modes`. :meth:`to_xarray` gives
    the labelled dataset, :meth:`summary` the headline statistics, and :meth:`frequency_hz`
    one mode's frequencies without building either.
    """

    case: Case
    load: LoadDistribution  # Eqs. (15), (16): q, Q_j, delta_j, d(phi_j) at each cage angle
    stiffness_N_per_m: np.ndarray  # (n, 2, 2) K_b of Eq. (17)
    damping_Ns_per_m: np.ndarray  # (n, 2, 2) C_b of Eq. (20)
    natural_frequency_hz: np.ndarray  # (n, 4) |lambda_n| / 2 pi, Eq. (22)
    damping_ratio: np.ndarray  # (n, 4) |Re lambda_n| / |lambda_n|, Eq. (22)
    x_fraction: np.ndarray  # (n, 4) share of the mode shape's squared amplitude in x
    contact_damping_Ns_per_m: float  # c of Eqs. (9) and (20)
    f_cage_hz: float  # Eq. (2)
    x_outer_m: float  # outer ring on its support, F_x / k_ox (Section 3.3)
    y_outer_m: float  # F_y / k_oy
    modes: tuple[str, ...] = MODE_LABELS

    @property
    def cage_angle_rad(self) -> np.ndarray:
        """``(n,)`` cage angles ``phi_c`` in rad."""
        return self.load.cage_angle_rad

    @property
    def k_xx_N_per_m(self) -> np.ndarray:
        """``(n,)`` ``k_xx`` of Eq. (17) in N/m."""
        return self.stiffness_N_per_m[:, 0, 0]

    @property
    def k_yy_N_per_m(self) -> np.ndarray:
        """``(n,)`` ``k_yy`` of Eq. (17) in N/m."""
        return self.stiffness_N_per_m[:, 1, 1]

    @property
    def k_xy_N_per_m(self) -> np.ndarray:
        """``(n,)`` ``k_xy`` of Eq. (17) in N/m."""
        return self.stiffness_N_per_m[:, 0, 1]

    def _column(self, mode: str | Sequence[str]) -> int | list[int]:
        labels = self.modes
        try:
            if isinstance(mode, str):
                return labels.index(mode)
            return [labels.index(m) for m in mode]
        except ValueError:
            raise KeyError(f"mode {mode!r}: the modes are {', '.join(labels)}") from None

    def frequency_hz(self, mode: str | Sequence[str]) -> np.ndarray:
        """Natural frequencies in Hz of one mode, shape ``(n,)``, or of several, ``(n, k)``.

        Like ``to_xarray().natural_frequency_hz.sel(mode=mode).values``, without xarray.
        """
        return self.natural_frequency_hz[:, self._column(mode)]

    def damping_ratio_of(self, mode: str | Sequence[str]) -> np.ndarray:
        """Damping ratios of one mode, shape ``(n,)``, or of several, ``(n, k)``."""
        return self.damping_ratio[:, self._column(mode)]

    def to_xarray(self) -> xr.Dataset:
        """The labelled dataset: coordinates ``cage_angle_rad``, ``ball`` and ``mode``;
        variables from Eqs. (15) to (22), each with its ``units`` attribute."""
        import xarray as xr

        sol, k_b, c_b = self.load, self.stiffness_N_per_m, self.damping_Ns_per_m
        cage, per_mode = ("cage_angle_rad",), ("cage_angle_rad", "mode")
        variables = sol.variables()
        variables.update({
            "k_xx_N_per_m": (cage, k_b[:, 0, 0], {"units": "N/m", "equation": "Eq. (17)"}),
            "k_yy_N_per_m": (cage, k_b[:, 1, 1], {"units": "N/m", "equation": "Eq. (17)"}),
            "k_xy_N_per_m": (cage, k_b[:, 0, 1], {"units": "N/m", "equation": "Eq. (17)"}),
            "c_xx_Ns_per_m": (cage, c_b[:, 0, 0], {"units": "N s/m", "equation": "Eq. (20)"}),
            "c_yy_Ns_per_m": (cage, c_b[:, 1, 1], {"units": "N s/m", "equation": "Eq. (20)"}),
            "c_xy_Ns_per_m": (cage, c_b[:, 0, 1], {"units": "N s/m", "equation": "Eq. (20)"}),
            "natural_frequency_hz": (per_mode, self.natural_frequency_hz,
                                     {"units": "Hz", "equation": "Eq. (22), |lambda_n| / 2 pi"}),
            "damping_ratio": (per_mode, self.damping_ratio,
                              {"units": "1", "equation": "Eq. (22)"}),
            "x_fraction": (per_mode, self.x_fraction,
                           {"units": "1", "long_name": "share of mode shape in x motion"}),
            "x_inner_m": (cage, self.x_outer_m + sol.delta_x_m,
                          {"units": "m", "equation": "Section 3.3"}),
            "y_inner_m": (cage, self.y_outer_m + sol.delta_y_m,
                          {"units": "m", "equation": "Section 3.3"}),
        })
        coords = sol.coords()
        coords["mode"] = ("mode", list(self.modes))
        return xr.Dataset(variables, coords=coords, attrs={
            "contact_damping_Ns_per_m": self.contact_damping_Ns_per_m,
            "f_cage_hz": self.f_cage_hz,
            "x_outer_m": self.x_outer_m,
            "y_outer_m": self.y_outer_m,
            "newton_iterations": sol.iterations,
        })

    def summary(self) -> dict:
        """Headline statistics over the cage angles, keyed as ``spallkit modes --json``.

        ``f_cage_hz`` and ``f_bpo_hz`` (Eqs. 2 and 4); min, max and mean of ``k_xx``,
        ``k_yy``, ``k_xy`` (N/m); min and max of the balls in the defect; the contact damping
        constant (N s/m); and per mode the min, max and mean frequency (Hz) and mean damping
        ratio.
        """
        freqs = characteristic_frequencies(self.case.bearing, self.case.operating.shaft_speed_hz)

        def stats(values: np.ndarray) -> dict[str, float]:
            return {"min": float(values.min()), "max": float(values.max()),
                    "mean": float(values.mean())}

        nd = self.load.balls_in_defect
        out = {
            "f_cage_hz": freqs.cage_hz,
            "f_bpo_hz": freqs.bpfo_hz,
            "k_xx_N_per_m": stats(self.k_xx_N_per_m),
            "k_yy_N_per_m": stats(self.k_yy_N_per_m),
            "k_xy_N_per_m": stats(self.k_xy_N_per_m),
            "balls_in_defect": {"min": int(nd.min()), "max": int(nd.max())},
            "contact_damping_Ns_per_m": float(self.contact_damping_Ns_per_m),
            "modes": {},
        }
        for label in self.modes:
            f = self.frequency_hz(label)
            z = self.damping_ratio_of(label)
            out["modes"][label] = {"f_min_hz": float(f.min()), "f_max_hz": float(f.max()),
                                   "f_mean_hz": float(f.mean()), "zeta_mean": float(z.mean())}
        return out


def bearing_matrices(case: Case, cage_angle_rad: np.ndarray, *, damped_balls: str = "all"):
    """``(load distribution, c, K_b, C_b)`` at each cage angle: the quasi-static solution of
    Eq. (15), the contact damping constant ``c``, and the bearing stiffness (Eq. 17) and
    damping (Eq. 20) matrices, ``(n, 2, 2)`` each.

    ``damped_balls``: ``"all"`` sums the contact dashpots of Eq. (20) over all balls, as
    printed; ``"loaded"`` over the balls in contact only, which is what the time-domain
    simulator's dashpot does (ERRATA note 6) and so what its records show.
    """
    if damped_balls not in ("all", "loaded"):
        raise ValueError(f"damped_balls = {damped_balls!r} must be 'all' or 'loaded'")
    b, op = case.bearing, case.operating
    c_contact = contact_damping_constant(
        b, case.damping, load_x_N=op.load_x_N, load_y_N=op.load_y_N)
    sol = load_distribution(b, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                            cage_angle_rad=np.atleast_1d(cage_angle_rad), defect=case.defect)
    k_b = bearing_stiffness(sol, b.load_deflection_factor)
    c_b = bearing_damping(sol.ball_angle_rad, c_contact, deformation_m=(
        sol.deformation_m if damped_balls == "loaded" else None))
    return sol, c_contact, k_b, c_b


def modal_analysis(
    case: Case,
    *,
    cage_angle_rad: np.ndarray | None = None,
    cage_steps: int = DEFAULT_CAGE_STEPS,
) -> ModalResult:
    """Load distribution, stiffness and rigid-body modes against cage angle.

    Solves Eq. (15) at each cage angle, linearises about it (Eqs. 17 to 20) and solves the
    eigenproblem of Eq. (21) for the natural frequencies and damping ratios of Eq. (22).

    Parameters
    ----------
    case : Case
        The defect, if any, is ``case.defect``.
    cage_angle_rad : array_like, shape (n,), optional
        Cage angles in rad; default ``cage_steps`` angles over one period
        (:func:`cage_angle_grid`).
    cage_steps : int
        Number of angles of the default grid (``DEFAULT_CAGE_STEPS = 360``).

    Returns
    -------
    ModalResult
        Per cage angle: the quasi-static solution, ``K_b`` and ``C_b`` (``(n, 2, 2)``), and
        natural frequencies in Hz, damping ratios and x fractions (``(n, 4)``, columns
        ``x1, x2, y1, y2``). ``.to_xarray()`` gives the labelled dataset, ``.summary()``
        the statistics that ``spallkit modes --json`` prints.

    Raises
    ------
    NoEquilibriumError
        When the balls outside the defect cannot carry the load at some cage angle.

    Examples
    --------
    >>> from spallkit.casefile import paper_case
    >>> res = modal_analysis(paper_case(), cage_steps=36)  # 20 deg outer-race defect
    >>> res.natural_frequency_hz.shape, res.modes
    ((36, 4), ('x1', 'x2', 'y1', 'y2'))
    >>> bool(np.all(res.frequency_hz("x1") < res.frequency_hz("x2")))
    True
    >>> res.to_xarray().natural_frequency_hz.sel(mode="y2").dims
    ('cage_angle_rad',)
    """
    b, op, asm = case.bearing, case.operating, case.assembly
    phi_c = cage_angle_grid(case, cage_steps) if cage_angle_rad is None else np.atleast_1d(
        np.asarray(cage_angle_rad, dtype=float))
    sol, c_contact, k_b, c_b = bearing_matrices(case, phi_c)
    omega, zeta, x_frac = eigen_modes(
        mass_matrix(asm), linearised_stiffness(k_b, asm), linearised_damping(c_b, asm))
    return ModalResult(
        case=case, load=sol, stiffness_N_per_m=k_b, damping_Ns_per_m=c_b,
        natural_frequency_hz=omega / (2.0 * math.pi), damping_ratio=zeta, x_fraction=x_frac,
        contact_damping_Ns_per_m=c_contact,
        f_cage_hz=characteristic_frequencies(b, op.shaft_speed_hz).cage_hz,
        x_outer_m=op.load_x_N / asm.support_stiffness_x_N_per_m,  # Section 3.3: F_x / k_ox
        y_outer_m=op.load_y_N / asm.support_stiffness_y_N_per_m,
    )

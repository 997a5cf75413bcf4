"""Spectrum of the linearised bearing assembly under broadband excitation (Sections 3.3-3.4).

A real bearing is never quiet: surface roughness pushes the rings apart with a small
broadband force at every contact. Its response shows the rigid-body modes of Eq. (22) as
resonances of the housing spectrum, which is what calibration fits.

The frequency response of Eq. (18), linearised about the quasi-static solution of Eq. (15)
with the stiffness and damping of Eq. (19), is ``H(w) = (K - w^2 M + i w C)^-1``. The
roughness force is internal: ``+F`` on the inner ring and ``-F`` on the outer ring, white,
and independent in x and y. The sensor sees the outer-ring acceleration ``-w^2 H F``. The
time-domain simulator applies the same force (:mod:`spallkit.model.roughness`); its
spectrum :func:`spallkit.model.roughness.force_psd` scales the unit response below.

The stiffness varies with the cage angle (period: one ball spacing, Fig. 3). It varies
slowly next to the modes (``f_bpo`` against kHz), so the spectrum is the average of the
frozen-angle spectra over a ball pass (the quasi-stationary approximation of slowly
time-varying systems; L. A. Zadeh, "Frequency analysis of variable networks", Proc. IRE 38,
1950).
"""

from __future__ import annotations

import numpy as np

from .modes import linearised_damping, linearised_stiffness, mass_matrix
from .params import Case
from .quasistatic import load_distribution
from .stiffness import bearing_damping, bearing_stiffness, contact_damping_constant

#: Cage angles over one ball spacing at which the frozen spectra are averaged.
RESPONSE_CAGE_STEPS = 12


def linearised_system(case: Case, cage_angle_rad: np.ndarray, *, damped_balls: str = "all"):
    """``(M, K, C)`` of Eqs. (13), (19) at each cage angle: shapes (4, 4), (n, 4, 4),
    (n, 4, 4), degrees of freedom ``[x_i, y_i, x_o, y_o]`` as in Eq. (10).

    ``damped_balls``: ``"all"`` sums the contact dashpots of Eq. (20) over all balls, as
    printed; ``"loaded"`` over the balls in contact only, which is what the time-domain
    simulator's dashpot does (ERRATA note 6) and so what its records show: with zero
    clearance about half the balls are loaded, and the bearing modes' damping from the
    contacts is about half that of ``"all"``.
    """
    if damped_balls not in ("all", "loaded"):
        raise ValueError(f"damped_balls = {damped_balls!r} must be 'all' or 'loaded'")
    b, op, asm = case.bearing, case.operating, case.assembly
    sol = load_distribution(b, load_x_N=op.load_x_N, load_y_N=op.load_y_N,
                            cage_angle_rad=np.atleast_1d(cage_angle_rad), defect=case.defect)
    c_contact = contact_damping_constant(b, case.damping, load_x_N=op.load_x_N,
                                         load_y_N=op.load_y_N)
    k_b = bearing_stiffness(sol, b.load_deflection_factor)
    c_b = bearing_damping(sol.ball_angle_rad, c_contact, deformation_m=(
        sol.deformation_m if damped_balls == "loaded" else None))
    return mass_matrix(asm), linearised_stiffness(k_b, asm), linearised_damping(c_b, asm)


def roughness_response_psd(case: Case, frequency_hz: np.ndarray, *,
                           cage_steps: int = RESPONSE_CAGE_STEPS,
                           damped_balls: str = "all") -> np.ndarray:
    """Outer-ring acceleration PSD under a unit white roughness force.

    Parameters
    ----------
    case : Case
        Its defect, if any, is part of the load distribution.
    frequency_hz : ndarray, shape (n_f,)
    cage_steps : int
        Cage angles over one ball spacing in the average.
    damped_balls : {"all", "loaded"}
        Which balls' contact dashpots enter ``C`` (:func:`linearised_system`); ``"loaded"``
        is the linearisation of :func:`spallkit.model.dynamics.simulate`.

    Returns
    -------
    ndarray, shape (n_f, 2)
        PSD of ``(a_x, a_y)`` of the outer ring, (m/s^2)^2/Hz per N^2/Hz of roughness force
        in each direction.

    Examples
    --------
    >>> from spallkit import paper_case
    >>> f = np.linspace(1000.0, 6000.0, 501)
    >>> p = roughness_response_psd(paper_case().with_defect(None), f)
    >>> bool(2800 < f[np.argmax(p[:, 1])] < 3800)  # the bearing mode y2 of Fig. 3(d)
    True
    """
    f = np.asarray(frequency_hz, dtype=float)
    phi = np.linspace(0.0, case.bearing.ball_spacing_rad, cage_steps, endpoint=False)
    m, k, c = linearised_system(case, phi, damped_balls=damped_balls)
    w = 2.0 * np.pi * f
    # dynamic stiffness at every (angle, frequency): (n, n_f, 4, 4)
    z = (k[:, None] - (w ** 2)[None, :, None, None] * m
         + 1j * w[None, :, None, None] * c[:, None])
    forces = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # +F in, -F out
    disp = np.linalg.solve(z, np.broadcast_to(forces, z.shape[:-2] + forces.shape))
    acc = (w ** 2)[None, :, None, None] * disp[..., 2:, :]  # outer ring, per force direction
    return np.mean(np.sum(np.abs(acc) ** 2, axis=-1), axis=0)

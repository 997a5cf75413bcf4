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

from .modes import (
    bearing_matrices,
    linearised_damping,
    linearised_stiffness,
    mass_matrix,
    state_matrix,
)
from .params import Case

#: Cage angles over one ball spacing at which the frozen spectra are averaged.
RESPONSE_CAGE_STEPS = 12


def linearised_system(case: Case, cage_angle_rad: np.ndarray, *, damped_balls: str = "all"):
    """``(M, K, C)`` of Eqs. (13), (19) at each cage angle: shapes (4, 4), (n, 4, 4),
    (n, 4, 4), degrees of freedom ``[x_i, y_i, x_o, y_o]`` as in Eq. (10).

    ``damped_balls``: ``"all"`` sums the contact dashpots of Eq. (20) over all balls, as
    printed; ``"loaded"`` over the balls in contact only, which is what the time-domain
    simulator's dashpot does (ERRATA note 6) and so what its records show: with zero
    clearance about half the balls are loaded, and the bearing modes' damping from the
    contacts is about half that of ``"all"`` (:func:`~spallkit.model.modes.bearing_matrices`).
    """
    _, _, k_b, c_b = bearing_matrices(case, cage_angle_rad, damped_balls=damped_balls)
    asm = case.assembly
    return mass_matrix(asm), linearised_stiffness(k_b, asm), linearised_damping(c_b, asm)


class RoughnessResponse:
    """The assembly's response to roughness, prepared once: evaluate it with :meth:`psd`.

    At each frozen cage angle the linearised system of Eq. (18) is written in first-order
    form, ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, and diagonalised once (LAPACK ``geev``), so
    that ``H(w) = V diag(1 / (i w - lambda)) V^-1 B`` costs a few multiply-adds per
    frequency instead of a linear solve (modal superposition of the state-space form;
    e.g. D. J. Ewins, *Modal Testing*, 2nd ed., 2000, Sec. 2.7). Where the eigenvectors
    are too ill-conditioned for that (repeated, defective modes), the dynamic stiffness
    ``K - w^2 M + i w C`` is solved at every frequency instead. The two agree to ~1e-15
    in the mode band and to ~1e-9 down to 1 Hz; below that the modal sum loses digits
    (as 1/f^2: 1e-5 at 0.01 Hz), far outside any band spallkit analyses (tested from 50 Hz).

    Parameters are those of :func:`roughness_response_psd`.
    """

    #: condition number of the eigenvector matrix above which the direct solve is used
    MAX_CONDITION = 1e8

    def __init__(self, case: Case, *, cage_steps: int = RESPONSE_CAGE_STEPS,
                 damped_balls: str = "all") -> None:
        phi = np.linspace(0.0, case.bearing.ball_spacing_rad, cage_steps, endpoint=False)
        self._mkc = linearised_system(case, phi, damped_balls=damped_balls)
        m, k, c = self._mkc
        n = k.shape[0]
        b = np.zeros((n, 8, 2))
        b[:, 4:, :] = np.linalg.inv(m) @ _FORCES
        lam, v = np.linalg.eig(state_matrix(m, k, c))
        self._modal = bool(np.all(np.linalg.cond(v) < self.MAX_CONDITION))
        if self._modal:
            self._lam = lam  # (n, 8)
            right = np.linalg.solve(v, b.astype(complex))  # (n, 8, 2): V^-1 B
            left = v[:, 2:4, :]  # (n, 2, 8): outer-ring displacements x_o, y_o
            # residues of mode k, (n, 8, 4): outer-ring direction o and force j as o * 2 + j
            self._residues = (left[:, :, :, None] * right[:, None, :, :]).transpose(
                0, 2, 1, 3).reshape(n, 8, 4)

    def psd(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Outer-ring acceleration PSD, shape ``(n_f, 2)``: see
        :func:`roughness_response_psd`."""
        f = np.asarray(frequency_hz, dtype=float)
        w = 2.0 * np.pi * f
        if self._modal:
            g = 1.0 / (1j * w[None, :, None] - self._lam[:, None, :])  # (n, n_f, 8)
            disp = (g @ self._residues).reshape(g.shape[0], f.size, 2, 2)  # (n, n_f, o, j)
        else:
            m, k, c = self._mkc
            z = (k[:, None] - (w ** 2)[None, :, None, None] * m
                 + 1j * w[None, :, None, None] * c[:, None])
            disp = np.linalg.solve(z, np.broadcast_to(_FORCES, z.shape[:-2] + _FORCES.shape)
                                   )[..., 2:, :]
        power = disp.real ** 2 + disp.imag ** 2  # outer ring, per force direction
        return (w ** 4)[:, None] * np.mean(np.sum(power, axis=-1), axis=0)  # accelerations


#: The roughness force, one column per direction: ``+F`` on the inner ring, ``-F`` on the
#: outer ring (degrees of freedom of Eq. 10).
_FORCES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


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
    return RoughnessResponse(case, cage_steps=cage_steps, damped_balls=damped_balls).psd(
        frequency_hz)

"""Surface-roughness excitation: a small random force between the rings (Eq. 9 forcing).

No raceway is smooth: the balls roll over asperities and waviness, which push the rings apart
with a small broadband force at every contact, so even a healthy bearing shows its
rigid-body modes (Eq. 22) as resonances in the housing spectrum. Modelling distributed
surface roughness as a random contact force added to the deterministic Hertz forces is the
approach of N. Tandon and A. Choudhury, "A theoretical model to predict the vibration
response of rolling bearings in a rotor bearing system to distributed defects under radial
load", J. Tribology 122 (2000); A. Sopanen and A. Mikkola, "Dynamic model of a deep-groove
ball bearing including localized and distributed defects", Proc. IMechE K 217 (2003)
(distributed defects as a contact-force perturbation); and S. P. Harsha, "Nonlinear
dynamic response of a balanced rotor supported on rolling element bearings", Mech. Syst.
Signal Process. 19 (2005) (surface waviness as a source of bearing vibration).

The model here is the one that :func:`spallkit.model.response.roughness_response_psd`
linearises: an *internal* force ``F(t) = [F_x, F_y]``, ``+F`` on the inner ring and ``-F``
on the outer ring in Eq. (9), white up to ``bandwidth_hz``, with the two directions
independent. The balls' individual asperity forces are many, uncorrelated and short, so
their sum over the load zone is modelled directly as one resultant per direction.

Realisation
-----------
Gaussian samples ``a_k`` at knots ``t_k = k dt``, ``dt = 1 / (2 bandwidth_hz)`` (the Nyquist
spacing of the band), are interpolated by the cardinal quintic B-spline: the unique C4
quintic spline through the samples, whose kernel is close to the ideal band-limited (sinc)
interpolator (M. Unser, "Splines: a perfect fit for signal and image processing", IEEE
Signal Process. Mag. 16(6), 1999). Why quintic: the Dormand-Prince 5(4) integrator's error
estimate sees jumps in the force's low derivatives at every knot (25 us apart at 20 kHz).
On 0.2 s of the healthy paper case with 1 N at the default tolerance (measured with the
5th-order integrator of the time; the 8th-order one is, if anything, more sensitive),
linear interpolation took 74,000 steps (28,000 rejected), a cubic spline 29,800 (2,200)
and the quintic 27,700 (1,100), each more accurate than the last. The spline is stored as
B-spline coefficients, so the compiled right-hand side evaluates it with six multiply-adds
per direction.

The samples are scaled so that the time-averaged mean square of the continuous force is
``force_rms_N**2``; its spectrum is :func:`force_psd`, flat to within a few percent up to
about 0.7 ``bandwidth_hz`` and rolling off to zero above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

# scipy.interpolate and scipy.ndimage are imported where they are used: they cost a
# quarter of a second, which every command that imports the simulator would pay.

#: Degree of the interpolating spline; the compiled kernel
#: (:func:`spallkit.model._numba.motion._roughness`) is written for it.
DEGREE = 5
#: Spawn key of the roughness random stream: derived from the case's ``seed`` but
#: independent of the slip stream, which draws from ``default_rng(seed)`` itself.
ROUGHNESS_STREAM = 1
#: Knots before ``t = 0`` and after the record's end. The interpolating prefilter is a
#: two-sided recursive filter whose boundary transient decays like ``0.43**k`` (the largest
#: pole of the quintic prefilter); this margin puts it below ``1e-11`` inside the record.
MARGIN_KNOTS = 32


@dataclass(frozen=True)
class RoughnessForce:
    """One realisation of the roughness force over a record, as B-spline coefficients.

    ``F(t) = sum_j c_j beta(t / dt + MARGIN_KNOTS - j)`` with ``beta`` the centred B-spline
    of degree :data:`DEGREE`; ``coefficient_N[j] = (c_x, c_y)``.
    """

    knot_interval_s: float
    coefficient_N: np.ndarray  # (n_knots, 2) B-spline coefficients, N
    force_rms_N: float
    bandwidth_hz: float

    def force_N(self, t: np.ndarray | float) -> np.ndarray:
        """``(F_x, F_y)`` in N at times ``t`` (s); shape ``t.shape + (2,)``.

        Plain scipy (de Boor's algorithm), the oracle for the compiled evaluation in
        :mod:`spallkit.model._numba.motion`.
        """
        return self._spline(np.asarray(t, dtype=float))

    @cached_property
    def _spline(self):
        from scipy.interpolate import BSpline

        n, d = self.coefficient_N.shape[0], DEGREE
        knots = (np.arange(n + d + 1) - 0.5 * (d + 1) - MARGIN_KNOTS) * self.knot_interval_s
        return BSpline(knots, self.coefficient_N, d, extrapolate=False)


def _bspline_dtft(nu: np.ndarray, degree: int) -> np.ndarray:
    """``sum_k beta_degree(k) exp(-2 pi i nu k)``: the B-spline sampled at the integers."""
    from scipy.interpolate import BSpline

    half = (degree + 1) // 2
    k = np.arange(-half, half + 1)
    knots = np.arange(degree + 2) - 0.5 * (degree + 1)
    beta = BSpline.basis_element(knots, extrapolate=False)(k.astype(float))
    beta = np.nan_to_num(beta)
    return np.real(np.exp(-2j * np.pi * np.multiply.outer(nu, k)) @ beta)


@lru_cache(maxsize=4)
def _kernel_energy(degree: int = DEGREE) -> float:
    """``integral of eta(u)^2 du`` for the cardinal spline kernel ``eta`` (unit knot spacing):
    the time-averaged variance of the interpolated force per unit sample variance.

    Periodising ``|eta_hat|^2 = sinc^(2d+2) / B_d^2`` over the integers turns the sum of
    sincs into the DTFT of ``beta_(2d+1)``; the integrand over one period is smooth and
    periodic, so the trapezoid rule converges spectrally.
    """
    nu = (np.arange(4096) + 0.5) / 4096
    return float(np.mean(_bspline_dtft(nu, 2 * degree + 1) / _bspline_dtft(nu, degree) ** 2))


def force_psd(frequency_hz: np.ndarray, force_rms_N: float,
              bandwidth_hz: float) -> np.ndarray:
    """One-sided, time-averaged PSD of the roughness force per direction, N^2/Hz.

    ``S_F(f) = 2 sigma^2 dt |eta_hat(f dt)|^2`` with ``dt = 1 / (2 bandwidth_hz)``, sample
    variance ``sigma^2 = force_rms_N^2 / integral(eta^2)`` and ``eta_hat(nu) =
    sinc(nu)^(d+1) / B_d(nu)`` the spectrum of the cardinal spline kernel. At low
    frequency it is ``force_rms_N^2 / (bandwidth_hz integral(eta^2))``.

    Examples
    --------
    >>> s = force_psd(np.array([0.0, 5e3, 2e4]), 1.0, 2e4)
    >>> bool(abs(s[1] / s[0] - 1.0) < 1e-3), bool(s[2] < 0.6 * s[0])
    (True, True)
    """
    dt = 0.5 / bandwidth_hz
    nu = np.asarray(frequency_hz, dtype=float) * dt
    eta = np.sinc(nu) ** (DEGREE + 1) / _bspline_dtft(nu, DEGREE)
    return 2.0 * force_rms_N**2 / _kernel_energy(DEGREE) * dt * eta**2


def roughness_force(force_rms_N: float, bandwidth_hz: float, *, duration_s: float,
                    seed: int) -> RoughnessForce:
    """Draw the roughness force for a record of ``duration_s`` seconds.

    Parameters
    ----------
    force_rms_N : float
        Time-averaged RMS of the force in each direction, N (> 0).
    bandwidth_hz : float
        Band of the white force, Hz; the knots are ``1 / (2 bandwidth_hz)`` apart.
    duration_s : float
        Record length, s; the knots cover it with :data:`MARGIN_KNOTS` to spare each side.
    seed : int
        The case's seed; the stream is spawned from it (:data:`ROUGHNESS_STREAM`), so the
        force does not change the slip and vice versa. Samples are drawn in time order, so
        a shorter record's force is the start of a longer one's.

    Returns
    -------
    RoughnessForce

    Examples
    --------
    >>> f = roughness_force(2.0, 2e4, duration_s=1.0, seed=3)
    >>> t = np.linspace(0.0, 1.0, 200_001)
    >>> rms = np.sqrt(np.mean(f.force_N(t) ** 2, axis=0))
    >>> bool(np.all(abs(rms / 2.0 - 1.0) < 0.02))
    True
    """
    dt = 0.5 / bandwidth_hz
    n = int(math.ceil(duration_s / dt)) + 1 + 2 * MARGIN_KNOTS
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(ROUGHNESS_STREAM,)))
    samples = rng.standard_normal((n, 2)) * (force_rms_N / math.sqrt(_kernel_energy()))
    import scipy.ndimage

    coef = scipy.ndimage.spline_filter1d(samples, order=DEGREE, axis=0, mode="mirror")
    return RoughnessForce(knot_interval_s=dt, coefficient_N=np.ascontiguousarray(coef),
                          force_rms_N=float(force_rms_N), bandwidth_hz=float(bandwidth_hz))

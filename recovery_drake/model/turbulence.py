"""Continuous turbulence: the Dryden model of MIL-F-8785C at low altitude.

Not in the paper (its assumption 7 admits wind but models none).

Sources: MIL-F-8785C, "Flying qualities of piloted airplanes" (1980),
section 3.7.2 (the Dryden spectra, eqs in 3.7.2.2) and 3.7.2.3 with figure 11
(low altitude, h < 1000 ft: scale lengths and intensities from the wind speed
at 20 ft, W20); the shaping filters are the spectral factors of those spectra,
as tabulated in MIL-HDBK-1797 (1997), section 4.9.1, table for the Dryden form.

Spectra.  With Omega the spatial frequency (rad/m), the one-sided spectra
(variance ``sigma^2 = integral over Omega >= 0``) are::

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2
    Phi_w(Omega) = the same as Phi_v with sigma_w, L_w

Flying through the frozen field at airspeed V (Taylor's hypothesis), the
temporal frequency is ``omega = V Omega`` and ``Phi(omega) = Phi(Omega) / V``.

Shaping filters.  Driven by white noise of unit intensity
(``E[n(t) n(t')] = delta(t - t')``, one-sided spectrum ``1 / pi`` over
omega >= 0), a filter H gives the one-sided spectrum ``|H(j omega)|^2 / pi``,
so the spectral factors are (with ``T = L / V``)::

    H_u(s) = sigma_u sqrt(2 T_u) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(T_v) (1 + sqrt(3) T_v s) / (1 + T_v s)^2

MIL-HDBK-1797 writes the same factors with ``sqrt(2 L / (pi V))``: its white
noise has unit one-sided spectrum, ours unit intensity.  The state-space form
below realises them; tests/test_turbulence.py holds the filter to the
spectrum and a long run's Welch estimate to both.

Axes.  At low altitude MIL-F-8785C takes u_g along the horizontal relative
mean wind and w_g vertical; frames.R_N_turbulence_axes gives those axes in N.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RealContinuousLyapunovEquation

# Unit conversions of MIL-F-8785C's imperial figures.
FOOT_M = 0.3048
KNOT_M_PER_S = 1852.0 / 3600.0
# MIL-F-8785C 3.7.2.3: the wind speed at 20 ft for each intensity (knots).
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
# The altitudes (above ground) for which the low-altitude model is given (ft).
LOW_ALTITUDE_RANGE_FT = (10.0, 1000.0)
# The turbulence components, in the order of every 3-vector here.
COMPONENTS = ("u", "v", "w")


@dataclass(frozen=True)
class DrydenParameters:
    """The Dryden model's intensities and scale lengths along u, v, w (m/s, m)."""

    sigma_m_per_s: tuple
    scale_length_m: tuple


def low_altitude_parameters(intensity: str, altitude_m: float) -> DrydenParameters:
    """MIL-F-8785C's low-altitude intensities and scale lengths (3.7.2.3, fig. 11).

    ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` (h in ft);
    ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``.

    Args:
        intensity: a key of W20_KNOTS.
        altitude_m: the height above ground, within LOW_ALTITUDE_RANGE_FT.
    """
    h_ft = altitude_m / FOOT_M
    factor = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * W20_KNOTS[intensity] * KNOT_M_PER_S
    sigma_uv = sigma_w / factor**0.4
    L_uv = h_ft / factor**1.2 * FOOT_M
    return DrydenParameters((sigma_uv, sigma_uv, sigma_w), (L_uv, L_uv, altitude_m))


def dryden_spectrum(omega, sigma: float, scale_length: float, airspeed: float, component: str):
    """The one-sided temporal spectrum Phi(omega) of one component ((m/s)^2 s/rad).

    Args:
        omega: temporal frequencies (rad/s), an array.
        sigma, scale_length: that component's intensity (m/s) and length (m).
        airspeed: V (m/s).
        component: "u", "v" or "w".
    """
    Omega = np.asarray(omega, dtype=float) / airspeed
    x2 = (scale_length * Omega) ** 2
    if component == "u":
        spatial = sigma**2 * (2.0 * scale_length / np.pi) / (1.0 + x2)
    else:
        spatial = sigma**2 * (scale_length / np.pi) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    return spatial / airspeed


def dryden_filter(parameters: DrydenParameters, airspeed: float):
    """The three shaping filters as one state-space model (A, B, C), D = 0.

    Input: three independent white noises of unit intensity.  Output: the
    turbulence velocities (u_g, v_g, w_g) in m/s.  States: one for u, two
    each for v and w (a controllable canonical form of H_v, H_w).
    """
    A = np.zeros((5, 5))
    B = np.zeros((5, 3))
    C = np.zeros((3, 5))
    sigma_u, sigma_v, sigma_w = parameters.sigma_m_per_s
    L_u, L_v, L_w = parameters.scale_length_m
    # H_u = sigma sqrt(2T) / (1 + T s): x' = (-x + n) / T, u_g = sigma sqrt(2T) x.
    T = L_u / airspeed
    A[0, 0] = -1.0 / T
    B[0, 0] = 1.0 / T
    C[0, 0] = sigma_u * np.sqrt(2.0 * T)
    # H = sigma sqrt(T) (1 + sqrt3 T s) / (1 + T s)^2 = k (1 + sqrt3 T s) / (T^2 s^2 + 2 T s + 1):
    # x1' = x2, x2' = (-x1 - 2 T x2 + n) / T^2, output = k (x1 + sqrt3 T x2).
    for row, (sigma, L) in enumerate(((sigma_v, L_v), (sigma_w, L_w)), start=1):
        T = L / airspeed
        i = 1 + 2 * (row - 1)
        A[i, i + 1] = 1.0
        A[i + 1, i] = -1.0 / T**2
        A[i + 1, i + 1] = -2.0 / T
        B[i + 1, row] = 1.0 / T**2
        k = sigma * np.sqrt(T)
        C[row, i] = k
        C[row, i + 1] = k * np.sqrt(3.0) * T
    return A, B, C


def stationary_covariance(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """P with ``A P + P A^T + B B^T = 0``: the filter state's stationary covariance.

    A run that starts the filters from a draw of N(0, P) flies through
    turbulence that is already developed (its u-filter's time constant
    L_u / V can be longer than the run).
    """
    # Drake's solver takes A^T X + X A + Q = 0; with A^T for A it is ours.
    P = RealContinuousLyapunovEquation(A.T, B @ B.T)
    return 0.5 * (P + P.T)

"""The doubly periodic box: minimum image, wrapping, and the stress servo on both periodic lengths.

Conventions (used throughout ``quadrons.dem``):
- Positions live in [0, Lx) x [0, Ly); a pair separation is taken to its minimum image.
- The box deforms affinely: one step of box strain rate ``edot = (edot_x, edot_y)`` maps every position
  ``x_a -> x_a (1 + edot_a dt)`` and ``L_a -> L_a (1 + edot_a dt)``. Velocities are *peculiar* (non-affine) velocities;
  the affine relative velocity ``edot * l`` of a pair with branch vector ``l`` enters the contact law explicitly, so
  contact dashpots and the tangential springs see the whole relative motion and the tangential history is continuous
  through box rescaling.
- Stress is the contact (Love-Weber) stress, compressive positive:
  :math:`\\sigma_{ab} = \\frac{1}{A}\\sum_c f^{c}_a l^{c}_b` with :math:`f^c` the force on grain j from grain i and
  :math:`l^c = x_j - x_i` (minimum image). Stored flat as (xx, xy, yx, yy), slots ``STRESS_XX`` ... ``STRESS_YY``
  of a vector of ``STRESS_SIZE``. Units: force / length (kn = 1).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["min_image", "wrap_positions", "servo_strain_rate", "servo_strain_rates", "max_strain_rate", "STRESS_XX",
           "STRESS_XY", "STRESS_YX", "STRESS_YY", "STRESS_SIZE"]

#: Slots of the flat stress vector (``STRESS_SIZE``,): sigma_xx, sigma_xy, sigma_yx, sigma_yy (force / length).
STRESS_XX, STRESS_XY, STRESS_YX, STRESS_YY, STRESS_SIZE = range(5)


@njit(cache=True, inline="always", error_model="numpy")
def min_image(d: float, length: float) -> float:
    """Minimum-image separation along one periodic axis (length units).

    Parameters
    ----------
    d : float
        Raw separation :math:`x_j - x_i` along the axis (length units).
    length : float
        The periodic length of the axis, :math:`L_a` (length units, > 0).

    Returns
    -------
    float
        :math:`d - L_a \\lfloor d/L_a + 1/2 \\rfloor`, in [-L_a/2, L_a/2) up to round-off.
    """
    return d - length * math.floor(d / length + 0.5)


@njit(cache=True, error_model="numpy")
def wrap_positions(x: np.ndarray, box: np.ndarray) -> None:
    """Wrap positions (N, 2) into [0, Lx) x [0, Ly) in place.

    Parameters
    ----------
    x : (N, 2) float array
        Positions (length units); overwritten with their wrapped values.
    box : (2,) float array
        The periodic lengths (Lx, Ly) (length units).

    Returns
    -------
    None
        ``x`` is changed in place.
    """
    for i in range(x.shape[0]):
        for a in range(2):
            la = box[a]
            xa = x[i, a] - la * math.floor(x[i, a] / la)
            if xa >= la:  # floor round-off at the upper edge
                xa -= la
            x[i, a] = xa


@njit(cache=True, inline="always", error_model="numpy")
def servo_strain_rate(sigma_aa: float, sigma_c: float, edot_max: float, gain: float) -> float:
    """Box strain rate of one periodic length (1/time).

    A first-order stress servo with saturation:
    ``edot = edot_max * clip(gain * (sigma_aa - sigma_c) / sigma_c, -1, 1)``. Below the target the box shrinks, above it
    the box grows; farther than ``1/gain`` (relative) from the target it moves at the capped rate ``edot_max``,
    which sets the largest inertial number of the compression (see :func:`max_strain_rate`). The affine response of
    the box has no inertia, so the loop is first order and does not overshoot; the loop gain per step is
    ``gain B edot_max dt / sigma_c`` (B the bulk modulus, about kn/2), far below the stability limit 2.

    Parameters
    ----------
    sigma_aa : float
        The normal stress the length follows (force / length; compressive positive).
    sigma_c : float
        The target stress (force / length, > 0).
    edot_max : float
        The capped strain rate (1/time, >= 0).
    gain : float
        The servo's relative gain (dimensionless, > 0).

    Returns
    -------
    float
        The strain rate, in [-edot_max, edot_max] (1/time; negative: the length shrinks).
    """
    e = gain * (sigma_aa - sigma_c) / sigma_c
    if e > 1.0:
        e = 1.0
    elif e < -1.0:
        e = -1.0
    return edot_max * e


@njit(cache=True, inline="always", error_model="numpy")
def servo_strain_rates(stress, sigma_c: float, edot_max: float, gain: float, gain_dev: float, edot) -> None:
    """Both box strain rates (1/time) from the stress ``stress`` (``STRESS_SIZE``,), written into ``edot`` (2,).

    With ``gain_dev == 0`` each periodic length follows its own normal stress (:func:`servo_strain_rate` on
    sigma_xx and on sigma_yy: the servo of the paper's protocol). With ``gain_dev > 0`` the servo acts on the
    invariants instead: the volumetric rate follows the mean stress p = (sigma_xx + sigma_yy)/2 with ``gain``,
    ``edot_v = edot_max clip(gain (p - sigma_c) / sigma_c, -1, 1)``, and the deviatoric rate the stress
    anisotropy q = (sigma_xx - sigma_yy)/2 with its own gain, ``edot_d = edot_max clip(gain_dev q / sigma_c, -1,
    1)``; ``edot_x = edot_v + edot_d``, ``edot_y = edot_v - edot_d``, each clipped to +-edot_max (the largest
    inertial number stays that of :func:`max_strain_rate`). With ``gain_dev = gain`` and no clipping the two
    forms agree; they differ in how fast the anisotropy is removed when it is small and the mean stress is not.

    Parameters
    ----------
    stress : (STRESS_SIZE,) float array
        The contact stress, flat (xx, xy, yx, yy) (force / length; compressive positive).
    sigma_c : float
        The target isotropic stress (force / length, > 0).
    edot_max : float
        The capped strain rate (1/time, >= 0).
    gain : float
        Relative gain of the servo on each normal stress, or on the mean stress when ``gain_dev > 0``.
    gain_dev : float
        Gain of the servo on the stress anisotropy (>= 0); 0: each length follows its own normal stress.
    edot : (2,) float array
        Output: the strain rates (edot_x, edot_y) (1/time), overwritten.

    Returns
    -------
    None
        The rates are written into ``edot``.
    """
    if gain_dev == 0.0:
        edot[0] = servo_strain_rate(stress[STRESS_XX], sigma_c, edot_max, gain)
        edot[1] = servo_strain_rate(stress[STRESS_YY], sigma_c, edot_max, gain)
        return
    p = 0.5 * (stress[STRESS_XX] + stress[STRESS_YY])
    q = 0.5 * (stress[STRESS_XX] - stress[STRESS_YY])
    ev = servo_strain_rate(p, sigma_c, edot_max, gain)
    ed = gain_dev * q / sigma_c
    if ed > 1.0:
        ed = 1.0
    elif ed < -1.0:
        ed = -1.0
    ed *= edot_max
    ex = ev + ed
    ey = ev - ed
    edot[0] = min(max(ex, -edot_max), edot_max)
    edot[1] = min(max(ey, -edot_max), edot_max)


def max_strain_rate(inertial_number: float, mean_diameter: float, density: float, sigma_c: float) -> float:
    """Strain rate (1/time) at which the inertial number
    :math:`I = \\dot\\varepsilon\\, \\bar D \\sqrt{\\rho/\\sigma_c}` equals ``inertial_number`` at the target
    stress (2D: rho = mass per area, sigma_c = force per length).

    Parameters
    ----------
    inertial_number : float
        The inertial number I wanted (dimensionless, > 0).
    mean_diameter : float
        The mean grain diameter :math:`\\bar D` (length units).
    density : float
        The grains' density rho (mass per area).
    sigma_c : float
        The target stress (force / length, > 0).

    Returns
    -------
    float
        :math:`I / (\\bar D \\sqrt{\\rho/\\sigma_c})` (1/time).
    """
    return inertial_number / (mean_diameter * math.sqrt(density / sigma_c))

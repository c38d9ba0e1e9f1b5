"""Limb kinematics of the seed paper, section II (eq. 1-7), as pure vectorised functions.

Conventions (docs/gait.md):

* A limb is a constant-curvature arc of length L in its own frame (executor.robot): z along
  the straight limb, the bend direction theta measured from x toward y, phi the bend angle.
* Muscle j = 1, 2, 3 sits at azimuth beta_j = 2 pi (j - 1) / 3 on radius r. eq. 1,
  ``l_j = -r phi cos(beta_j - theta)``, makes the muscles on the side the limb bends toward
  shorter; the three changes sum to zero.
* eq. 2 as printed, ``theta = atan2(l_3 - l_2, sqrt(3) (l_2 + l_3))``, is the exact inverse of
  eq. 1 (l_3 - l_2 = sqrt(3) r phi sin theta and l_2 + l_3 = r phi cos theta), so no sign or
  quadrant fix is needed; theta comes back in (-pi, pi], and theta = 0 when phi = 0.
* The PMAs extend under pressure: a pressurised muscle lengthens and the limb bends away from
  it (eq. 4-6: muscle 1 alone gives M_y < 0, a bend toward theta = pi).
"""

from __future__ import annotations

import math

import numpy as np

from executor.robot.model import RobotModel
from lattice_planner.errors import BadInput

ArrayLike = float | np.ndarray
SQRT3 = math.sqrt(3.0)
BAR_TO_PA = 1.0e5
#: muscle azimuths beta_j in the limb frame, j = 1, 2, 3
MUSCLE_AZIMUTH_RAD = np.array([0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0])


def _tan_equals_twice(t: float = 1.2) -> float:
    """The root of tan t = 2 t in (0.5, 1.5), by Newton's method (scipy is imported lazily:
    it is half a second of every process's start-up)."""
    for _ in range(50):
        step = (math.tan(t) - 2.0 * t) / (math.tan(t) ** 2 - 1.0)
        t -= step
        if abs(step) < 1e-15:
            break
    return t


# (1 - cos phi) / phi rises on [0, PHI_RADIAL_MAX_RAD] (where tan(phi / 2) = phi) and falls after.
PHI_RADIAL_MAX_RAD = 2.0 * _tan_equals_twice()
RADIAL_RATIO_MAX = (1.0 - math.cos(PHI_RADIAL_MAX_RAD)) / PHI_RADIAL_MAX_RAD


# --------------------------------------------------------------------------- eq. 1 and 2


def muscle_lengths(theta_rad: ArrayLike, phi_rad: ArrayLike, *, radius_m: float) -> np.ndarray:
    """eq. 1: length changes (m) of muscles 1..3, shape ``(..., 3)``; each row sums to 0."""
    theta = np.asarray(theta_rad, dtype=float)[..., None]
    phi = np.asarray(phi_rad, dtype=float)[..., None]
    return -radius_m * phi * np.cos(MUSCLE_AZIMUTH_RAD - theta)


def bend_from_lengths(lengths_m: np.ndarray, *, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """eq. 2: (theta, phi) from muscle length changes ``(..., 3)``.

    Only differences matter: the common extension of the three muscles (their mean) is removed
    first, so measured PMA lengths can be passed as they are. Then eq. 2 is applied to l_2, l_3.
    """
    lm = np.asarray(lengths_m, dtype=float)
    if lm.shape[-1:] != (3,):
        raise BadInput(f"muscle lengths must have 3 values per limb, got shape {lm.shape}")
    lm = lm - lm.mean(axis=-1, keepdims=True)
    l2, l3 = lm[..., 1], lm[..., 2]
    phi = 2.0 / (SQRT3 * radius_m) * np.sqrt(np.maximum(l2 * l2 + l3 * l3 + l2 * l3, 0.0))
    theta = np.arctan2(l3 - l2, SQRT3 * (l2 + l3))
    theta = np.where(phi > 1e-12, theta, 0.0)
    return theta, phi


# --------------------------------------------------------------------------- eq. 3


def radial_ratio(phi_rad: ArrayLike) -> np.ndarray:
    """(1 - cos phi) / phi, with its limit 0 at phi = 0."""
    phi = np.asarray(phi_rad, dtype=float)
    safe = np.where(np.abs(phi) < 1e-8, 1.0, phi)
    return np.where(np.abs(phi) < 1e-8, phi / 2.0, (1.0 - np.cos(phi)) / safe)


def axial_ratio(phi_rad: ArrayLike) -> np.ndarray:
    """sin(phi) / phi, with its limit 1 at phi = 0."""
    return np.sinc(np.asarray(phi_rad, dtype=float) / math.pi)


def tip_from_bend(theta_rad: ArrayLike, phi_rad: ArrayLike, *, length_m: float) -> np.ndarray:
    """eq. 3 forward: tip position ``(..., 3)`` in the limb frame (base at the origin)."""
    theta = np.asarray(theta_rad, dtype=float)
    rho = length_m * radial_ratio(phi_rad)
    z = length_m * axial_ratio(phi_rad)
    return np.stack(np.broadcast_arrays(rho * np.cos(theta), rho * np.sin(theta), z), axis=-1)


def phi_from_radial(radial_m: float, *, length_m: float, high_branch: bool = False) -> float:
    """Solve (1 - cos phi) / phi = radial / L for phi (scipy brentq).

    The ratio is monotone on [0, PHI_RADIAL_MAX_RAD] (2.331 rad, 133.6 deg; ratio up to 0.7246),
    the branch returned by default. Beyond it the ratio falls to 2 / pi at phi = pi: with
    ``high_branch`` the solution in [PHI_RADIAL_MAX_RAD, pi] is returned (ratio >= 2 / pi).
    """
    ratio = radial_m / length_m
    if not (0.0 <= ratio <= RADIAL_RATIO_MAX + 1e-12):
        raise BadInput(
            f"tip radial distance {radial_m:.4f} m is out of reach: at most "
            f"{RADIAL_RATIO_MAX * length_m:.4f} m for a {length_m} m limb"
        )
    ratio = min(ratio, RADIAL_RATIO_MAX)
    from scipy.optimize import brentq  # lazily: see _tan_equals_twice

    def f(p: float) -> float:
        return float(radial_ratio(p)) - ratio

    if ratio >= RADIAL_RATIO_MAX:
        return PHI_RADIAL_MAX_RAD
    if not high_branch:
        return 0.0 if ratio == 0.0 else brentq(f, 0.0, PHI_RADIAL_MAX_RAD, xtol=1e-14)
    if ratio < 2.0 / math.pi - 1e-12:
        raise BadInput(
            f"radial ratio {ratio:.4f} < 2/pi has no solution "
            f"with phi > {PHI_RADIAL_MAX_RAD:.3f} rad"
        )
    if ratio <= 2.0 / math.pi:
        return math.pi
    return brentq(f, PHI_RADIAL_MAX_RAD, math.pi, xtol=1e-14)


def bend_from_tip(tip_m: np.ndarray, *, length_m: float) -> tuple[float, float]:
    """eq. 3 inverse: (theta, phi) of a tip position (x, y, z) in the limb frame.

    theta = atan2(y, x); phi solves (1 - cos phi) / phi = sqrt(x^2 + y^2) / L on the branch
    whose z = L sin(phi) / phi is nearer the given z (z decides past 2.331 rad).
    """
    x, y, z = (float(v) for v in np.asarray(tip_m, dtype=float).reshape(3))
    radial = math.hypot(x, y)
    if radial < 1e-12:
        return 0.0, 0.0
    theta = math.atan2(y, x)
    low = phi_from_radial(radial, length_m=length_m)
    if radial / length_m < 2.0 / math.pi:
        return theta, low
    high = phi_from_radial(radial, length_m=length_m, high_branch=True)
    z_low = length_m * float(axial_ratio(low))
    z_high = length_m * float(axial_ratio(high))
    return theta, (low if abs(z - z_low) <= abs(z - z_high) else high)


def circle_phi(rho_m: float, *, length_m: float) -> float:
    """Bend whose tip runs on an eq. 7 circle of radius rho about the limb axis."""
    return phi_from_radial(rho_m, length_m=length_m)


# --------------------------------------------------------------------------- eq. 4-6


def moments_from_pressures(
    pressures_bar: np.ndarray, *, robot: RobotModel
) -> tuple[np.ndarray, np.ndarray]:
    """eq. 4-5: (M_x, M_y) in N m from gauge pressures ``(..., 3)`` in bar."""
    p = np.asarray(pressures_bar, dtype=float) * BAR_TO_PA
    ar = robot.pma_area_m2 * robot.limb_radius_m
    mx = SQRT3 * ar * (p[..., 1] - p[..., 2]) / 2.0
    my = ar * (-2.0 * p[..., 0] + p[..., 1] + p[..., 2]) / 2.0
    return mx, my


def bend_from_pressures(
    pressures_bar: np.ndarray, *, robot: RobotModel
) -> tuple[np.ndarray, np.ndarray]:
    """eq. 4-6 forward: (theta, phi) from pressures.

    |M| = K_b phi, and the tip moves along (M_y, -M_x).
    """
    mx, my = moments_from_pressures(pressures_bar, robot=robot)
    phi = np.hypot(mx, my) / robot.bending_stiffness_nm_per_rad
    theta = np.where(phi > 1e-12, np.arctan2(-mx, my), 0.0)
    return theta, phi


def pressures_for_bend(
    theta_rad: ArrayLike, phi_rad: ArrayLike, *, robot: RobotModel, saturate: bool = False
) -> np.ndarray:
    """eq. 4-6 inverse: the minimum-pressure solution ``(..., 3)`` in bar (one muscle at 0).

    Any solution plus a common pressure bends the limb the same way; the smallest one puts the
    least loaded muscle at 0: P_j = (2 c / 3) (max_k cos(beta_k - theta) - cos(beta_j - theta)),
    c = K_b phi / (A r). A bend that needs more than the ceiling raises BadInput, unless
    ``saturate``: then the pressures are scaled down to the ceiling (same theta, smaller phi).
    """
    theta = np.asarray(theta_rad, dtype=float)[..., None]
    phi = np.asarray(phi_rad, dtype=float)
    if np.any(phi < -1e-12) or np.any(phi > robot.bend_limit_rad + 1e-9):
        raise BadInput(f"bend phi must lie in [0, {robot.bend_limit_rad:.4f}] rad")
    c = (
        robot.bending_stiffness_nm_per_rad
        * np.maximum(phi, 0.0)
        / (robot.pma_area_m2 * robot.limb_radius_m)
        / BAR_TO_PA
    )
    cosines = np.cos(MUSCLE_AZIMUTH_RAD - theta)
    p = (2.0 / 3.0) * c[..., None] * (cosines.max(axis=-1, keepdims=True) - cosines)
    top = p.max(axis=-1, keepdims=True)
    over = top > robot.pressure_ceiling_bar + 1e-9
    if np.any(over):
        if not saturate:
            worst = float(top.max())
            raise BadInput(
                f"bend needs {worst:.3f} bar, above the {robot.pressure_ceiling_bar} bar ceiling"
            )
        p = np.where(over, p * robot.pressure_ceiling_bar / np.where(over, top, 1.0), p)
    return p


def max_phi_at(theta_rad: float, *, robot: RobotModel) -> float:
    """The largest bend toward theta that the pressure ceiling allows (<= the bend limit)."""
    cosines = np.cos(MUSCLE_AZIMUTH_RAD - theta_rad)
    spread = float(cosines.max() - cosines.min())
    c_max = robot.pressure_ceiling_bar / ((2.0 / 3.0) * spread)
    phi = (
        c_max
        * BAR_TO_PA
        * robot.pma_area_m2
        * robot.limb_radius_m
        / robot.bending_stiffness_nm_per_rad
    )
    return min(phi, robot.bend_limit_rad)


# --------------------------------------------------------------------------- eq. 7


def heel_circle(
    t_s: ArrayLike, *, period_s: float, rho_m: float, phase_cycles: float = 0.0, sense: int = 1
) -> np.ndarray:
    """eq. 7: x = rho cos(2 pi t / T), y = rho sin(2 pi t / T) in the limb frame, ``(..., 2)``.

    ``sense`` +1 runs counter-clockwise (theta increasing), -1 clockwise; ``phase_cycles`` shifts
    the start along the circle by that fraction of a turn.
    """
    if sense not in (1, -1):
        raise BadInput(f"circle sense must be +1 or -1, got {sense!r}")
    if not (0.04 - 1e-12 <= rho_m <= 0.10 + 1e-12):
        raise BadInput(f"eq. 7 circle radius must be in [0.04, 0.10] m, got {rho_m}")
    ang = 2.0 * math.pi * (sense * np.asarray(t_s, dtype=float) / period_s + phase_cycles)
    return np.stack([rho_m * np.cos(ang), rho_m * np.sin(ang)], axis=-1)

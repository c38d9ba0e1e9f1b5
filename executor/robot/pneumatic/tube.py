"""The supply tube ITV -> PMA: a pneumatic RC low-pass and a dead volume.

The tube's resistance R and the muscle's capacitance C make a first-order low-pass of time
constant tau = R C between the ITV outlet and the muscle (the paper names the long tubes as
why the rig fails at high frequency). R is the secant resistance dp / Q of the line at a
reference step (``REFERENCE_DROP_BAR`` across it, the muscle near ``REFERENCE_GAUGE_BAR``, a
Table II pressure): Darcy-Weisbach with the Blasius friction factor f = 0.3164 Re^-1/4 of a
smooth tube (turbulent, Re 4e3-1e5), Hagen-Poiseuille (R = 128 mu L / (pi d^4)) if the flow
is laminar. C = V / p_abs is the isothermal capacitance of the muscle at that pressure.
The transport delay L / c (6 ms for 2 m) is far below tau and is left out. The tube's own
volume sits at the ITV outlet pressure (it is filled and vented with the muscle).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from executor.robot.pneumatic.config import PneumaticConfig

REFERENCE_DROP_BAR = 1.0
REFERENCE_GAUGE_BAR = 1.0
BLASIUS = 0.3164
LAMINAR_RE = 2300.0
PA_PER_BAR = 1.0e5


def bore_area_m2(cfg: PneumaticConfig) -> float:
    return math.pi * cfg.tube_bore_m**2 / 4.0


def dead_volume_m3(cfg: PneumaticConfig) -> float:
    """The tube's inner volume [m^3] (25 mL for 2 m of 4 mm bore)."""
    return bore_area_m2(cfg) * cfg.tube_length_m


def resistance_pa_s_per_m3(
    cfg: PneumaticConfig, *, drop_bar: float = REFERENCE_DROP_BAR, mean_abs_bar: float
) -> float:
    """Secant resistance dp / Q of the tube [Pa s / m^3] at ``drop_bar`` across it."""
    dp = drop_bar * PA_PER_BAR
    d, length, mu = cfg.tube_bore_m, cfg.tube_length_m, cfg.air_viscosity_pa_s
    rho = mean_abs_bar * PA_PER_BAR / (cfg.air_gas_constant_j_per_kg_k * cfg.air_temperature_k)
    laminar = 128.0 * mu * length / (math.pi * d**4)
    if length <= 0.0:
        return 0.0
    v = (2.0 * dp * d**1.25 / (BLASIUS * length * rho**0.75 * mu**0.25)) ** (1.0 / 1.75)
    if rho * v * d / mu < LAMINAR_RE:
        return laminar
    return dp / (v * bore_area_m2(cfg))


def time_constant_s(cfg: PneumaticConfig, *, load_volume_m3: float) -> float:
    """tau = R C of the tube feeding ``load_volume_m3`` at the reference pressure."""
    mean_abs = cfg.atmosphere_bar + REFERENCE_GAUGE_BAR
    r = resistance_pa_s_per_m3(cfg, mean_abs_bar=mean_abs + REFERENCE_DROP_BAR / 2.0)
    c = load_volume_m3 / (mean_abs * PA_PER_BAR)
    return r * c


def lowpass_step(state: np.ndarray, drive: np.ndarray, *, dt_s: float, tau_s: float) -> np.ndarray:
    """One exact step of x' = (u - x) / tau for a held input (tau 0: x follows u)."""
    if tau_s <= 0.0:
        return np.asarray(drive, dtype=np.float64).copy()
    return state + _alpha(dt_s, tau_s) * (drive - state)


@functools.lru_cache(maxsize=64)
def _alpha(dt_s: float, tau_s: float) -> float:
    return 1.0 - math.exp(-dt_s / tau_s)


def lowpass(drive: np.ndarray, start: np.ndarray, *, dt_s: float, tau_s: float) -> np.ndarray:
    """:func:`lowpass_step` along rows: x[k] = x[k-1] + alpha (u[k] - x[k-1]), x[0] = start."""
    u = np.asarray(drive, dtype=np.float64)
    if tau_s <= 0.0:
        out = u.copy()
        out[0] = start
        return out
    from scipy.signal import lfilter  # lazily: scipy.signal is half a second of start-up

    alpha = 1.0 - math.exp(-dt_s / tau_s)
    zi = ((1.0 - alpha) * np.asarray(start, dtype=np.float64))[None, :]
    out = np.empty_like(u)
    out[0] = start
    out[1:], _ = lfilter([alpha], [1.0, alpha - 1.0], u[1:], axis=0, zi=zi)
    return out


def lowpass_gain(frequency_hz: float, *, tau_s: float) -> float:
    """|H(j 2 pi f)| = 1 / sqrt(1 + (2 pi f tau)^2): the amplitude a sine keeps."""
    return 1.0 / math.sqrt(1.0 + (2.0 * math.pi * frequency_hz * tau_s) ** 2)

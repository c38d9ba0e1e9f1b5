"""Tumbling gait: the paper's Table II ceilings turned into smooth per-role profiles.

Everything here is in the *standard (role) frame* of tumbling.md: for a ground role x points
down and inward (away from the up limb), for the head x points horizontally toward the tail;
theta is measured from x toward y = z x x. executor.motion.remap turns roles into physical limbs and
adds each limb's offset gamma.

A profile is a sampled bend vector ``b = (phi cos theta, phi sin theta)`` per role. Each half
period contributes ``ceiling x envelope(u) x (cos theta(u), sin theta(u))`` with u in [0, 1]
over that half; the halves are summed in bend-vector space, so the bend is continuous (every
envelope is 0 at both ends: each limb starts and ends straight) and theta never jumps while
the limb is bent. docs/gait.md shows the profiles (the paper's Fig. 7).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from executor.motion.config import TumbleGait
from lattice_planner.errors import BadInput

HEAD = "head"
TAIL = "tail"
RIGHT = "right"
LEFT = "left"
TUMBLE_ROLES = (HEAD, TAIL, RIGHT, LEFT)
STRAIGHT_EPS_RAD = 1e-12


# --------------------------------------------------------------------------- envelopes


def envelope(
    name: str, u: np.ndarray, *, rise_peak: float = 0.8, tukey_edge: float = 0.25
) -> np.ndarray:
    """Envelope on u in [0, 1], 0 at both ends, peak 1; 0 outside [0, 1].

    sine: sin(pi u). tukey: raised-cosine edges, each over ``tukey_edge`` of the half, flat top.
    rise: raised-cosine rise over [0, rise_peak], then a raised-cosine release to 0 at u = 1.
    """
    u = np.asarray(u, dtype=float)
    inside = (u >= 0.0) & (u <= 1.0)
    uc = np.clip(u, 0.0, 1.0)
    if name == "sine":
        out = np.sin(math.pi * uc)
    elif name == "tukey":
        e = tukey_edge
        out = np.ones_like(uc)
        lo = uc < e
        hi = uc > 1.0 - e
        out[lo] = 0.5 * (1.0 - np.cos(math.pi * uc[lo] / e))
        out[hi] = 0.5 * (1.0 - np.cos(math.pi * (1.0 - uc[hi]) / e))
    elif name == "rise":
        p = rise_peak
        out = np.where(
            uc <= p,
            0.5 * (1.0 - np.cos(math.pi * uc / p)),
            0.5 * (1.0 + np.cos(math.pi * (uc - p) / (1.0 - p))),
        )
    else:
        raise BadInput(f"unknown envelope {name!r} (known: sine, tukey, rise)")
    return np.where(inside, np.maximum(out, 0.0), 0.0)


def ramp_envelope(t_s: np.ndarray, *, duration_s: float, ramp_s: float) -> np.ndarray:
    """Raised-cosine ramp from 0 to 1 over ramp_s, flat, and back to 0 over the last ramp_s."""
    t = np.clip(np.asarray(t_s, dtype=float), 0.0, duration_s)
    up = 0.5 * (1.0 - np.cos(math.pi * np.clip(t / ramp_s, 0.0, 1.0)))
    down = 0.5 * (1.0 - np.cos(math.pi * np.clip((duration_s - t) / ramp_s, 0.0, 1.0)))
    return np.minimum(up, down)


# --------------------------------------------------------------------------- sampling


def sample_times(
    duration_s: float, rate_hz: float, *, intervals_multiple_of: int = 1
) -> np.ndarray:
    """Uniform samples over [0, duration] at rate_hz or a little faster, both ends included.

    The number of intervals is rounded up to a multiple of ``intervals_multiple_of`` (2 puts a
    sample exactly on T/2, where a tumble's halves meet and every limb is straight).
    """
    if not (duration_s > 0.0 and math.isfinite(duration_s)):
        raise BadInput(f"segment duration must be > 0 s, got {duration_s}")
    k = max(int(intervals_multiple_of), 1)
    n = max(int(math.ceil(duration_s * rate_hz - 1e-9)), 1)
    n = k * int(math.ceil(n / k))
    return np.linspace(0.0, duration_s, n + 1)


@dataclass(frozen=True)
class GaitSamples:
    """Role-frame bend vectors of one move, sampled at ``t_s`` (seconds from the start)."""

    kind: str
    t_s: np.ndarray
    bend: dict[str, np.ndarray]  # role -> (N, 2)
    period_s: float
    settle_s: float

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def bend_vectors_to_angles(bend: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(theta, phi) per sample from bend vectors ``(N, 2)``.

    phi = |b|. theta = atan2(b) while bent, made continuous (2 pi added where needed) between
    consecutive bent samples; while straight (phi = 0) theta holds its last value (the first
    bent value before the limb first bends), and the branch is kept across straight samples.
    """
    b = np.asarray(bend, dtype=float)
    phi = np.hypot(b[:, 0], b[:, 1])
    raw = np.arctan2(b[:, 1], b[:, 0])
    bent = phi > STRAIGHT_EPS_RAD
    theta = np.zeros_like(raw)
    if not bent.any():
        return theta, np.where(bent, phi, 0.0)
    two_pi = 2.0 * math.pi
    prev = float(raw[int(np.argmax(bent))])
    offset = 0.0
    prev_bent = False
    for i in range(len(raw)):
        if not bent[i]:
            theta[i] = prev
            prev_bent = False
            continue
        val = float(raw[i]) + offset
        if prev_bent:
            k = round((prev - val) / two_pi)
            val += two_pi * k
            offset += two_pi * k
        theta[i] = val
        prev = val
        prev_bent = True
    return theta, np.where(bent, phi, 0.0)


def _half(t: np.ndarray, period_s: float, which: int) -> np.ndarray:
    """u in [0, 1] over half ``which`` (0: (0, T/2], 1: (T/2, T]); outside -> -1 (envelope 0)."""
    half = period_s / 2.0
    u = (t - which * half) / half
    return np.where((u >= 0.0) & (u <= 1.0), u, -1.0)


def _contribution(
    u: np.ndarray,
    ceiling_rad: float,
    env: np.ndarray,
    theta: Callable[[np.ndarray], np.ndarray] | float,
) -> np.ndarray:
    th = theta(u) if callable(theta) else np.full_like(u, float(theta))
    mag = ceiling_rad * env
    return np.stack([mag * np.cos(th), mag * np.sin(th)], axis=-1)


def tumble_bend_vectors(
    t_s: np.ndarray, gait: TumbleGait, *, period_s: float
) -> dict[str, np.ndarray]:
    """Table II, standard frame, as bend vectors per role at times ``t_s`` in [0, T].

    | role  | 0 < t <= T/2                         | T/2 < t <= T              |
    | head  | theta = -pi, phi up to 5 pi / 12     | straight                  |
    | tail  | theta = 0,   phi up to pi / 3        | theta = -pi, phi up to pi / 4 |
    | right | theta 0 -> -3 pi / 4, phi 7 pi / 18  | straight                  |
    | left  | theta 0 -> +3 pi / 4, phi 7 pi / 18  | straight                  |
    """
    t = np.asarray(t_s, dtype=float)
    u1 = _half(t, period_s, 0)
    u2 = _half(t, period_s, 1)
    s = gait.ceiling_scale
    shape = {"rise_peak": gait.rise_peak, "tukey_edge": gait.tukey_edge}
    sweep = gait.side_sweep_rad * gait.stroke_scale
    head = _contribution(
        u1, s * gait.head_phi_rad, envelope(gait.head_envelope, u1, **shape), -math.pi
    )
    tail = _contribution(
        u1, s * gait.tail_phi_first_rad, envelope(gait.tail_envelope, u1, **shape), 0.0
    ) + _contribution(
        u2, s * gait.tail_phi_second_rad, envelope(gait.tail_envelope, u2, **shape), -math.pi
    )
    side_env = envelope(gait.side_envelope, u1, **shape)
    side = s * gait.side_phi_rad
    right = _contribution(
        u1, side * (1.0 + gait.side_bias), side_env, lambda u: -sweep * np.clip(u, 0.0, 1.0)
    )
    left = _contribution(
        u1, side * (1.0 - gait.side_bias), side_env, lambda u: sweep * np.clip(u, 0.0, 1.0)
    )
    return {HEAD: head, TAIL: tail, RIGHT: right, LEFT: left}


def tumble_samples(gait: TumbleGait, *, frequency_hz: float | None = None) -> GaitSamples:
    """One tumble period sampled at ``gait.rate_hz``; ``frequency_hz`` overrides the gait's."""
    f = gait.frequency_hz if frequency_hz is None else check_frequency(frequency_hz)
    period = 1.0 / f
    t = sample_times(period, gait.rate_hz, intervals_multiple_of=2)
    return GaitSamples(
        "tumble", t, tumble_bend_vectors(t, gait, period_s=period), period, gait.settle_s
    )


def tumble_profiles(
    gait: TumbleGait, *, frequency_hz: float | None = None
) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Standard-frame (theta, phi) of each role over one period: (t_s, {role: (theta, phi)})."""
    samples = tumble_samples(gait, frequency_hz=frequency_hz)
    return samples.t_s, {role: bend_vectors_to_angles(b) for role, b in samples.bend.items()}


def check_frequency(frequency_hz: float) -> float:
    if not (isinstance(frequency_hz, (int, float)) and 0.05 <= frequency_hz <= 5.0):
        raise BadInput(f"actuation frequency must be in [0.05, 5] Hz, got {frequency_hz!r}")
    return float(frequency_hz)

"""Table II profiles (standard frame), envelopes, circles and the gait sections of the robot
file."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from executor.motion.circles import (
    ANCHOR,
    LEAD,
    PIVOT,
    TRAIL,
    UP,
    crawl_samples,
    pivot_samples,
    trim_samples,
)
from executor.motion.config import (
    CrawlGait,
    GaitConfig,
    PivotGait,
    TumbleGait,
    gait_from_doc,
    load_gait,
)
from executor.motion.gait import (
    HEAD,
    LEFT,
    RIGHT,
    TAIL,
    bend_vectors_to_angles,
    envelope,
    sample_times,
    tumble_profiles,
    tumble_samples,
)
from executor.robot.kinematics import circle_phi, tip_from_bend
from executor.robot.model import RobotConfigError, RobotModel
from lattice_planner.errors import BadInput

G = dataclasses.replace(TumbleGait(), stroke_scale=1.0)  # the paper's Table II profile
R = RobotModel()
PI = math.pi
# role -> ((first-half theta or (lo, hi), phi ceiling), (second-half ..., ceiling))
TABLE_II = {
    HEAD: ((-PI, 5 * PI / 12), (None, 0.0)),
    TAIL: ((0.0, PI / 3), (-PI, PI / 4)),
    RIGHT: (((-3 * PI / 4, 0.0), 7 * PI / 18), (None, 0.0)),
    LEFT: (((0.0, 3 * PI / 4), 7 * PI / 18), (None, 0.0)),
}


def test_the_default_is_table_ii_and_a_stroke_scale_widens_only_the_side_sweep():
    """The default profile is the paper's (stroke_scale 1.0, docs/simulation.md); a stroke
    scale (landing control's lever) changes the right/left sweep by its factor and nothing
    else."""
    assert TumbleGait().stroke_scale == 1.0
    t, paper = tumble_profiles(G, frequency_hz=0.75)
    _, default = tumble_profiles(TumbleGait(), frequency_hz=0.75)
    for role in (HEAD, TAIL, RIGHT, LEFT):
        assert np.allclose(default[role][0], paper[role][0])
        assert np.allclose(default[role][1], paper[role][1])
    _, prof = tumble_profiles(dataclasses.replace(G, stroke_scale=1.2), frequency_hz=0.75)
    for role in (HEAD, TAIL):
        assert np.allclose(prof[role][0], paper[role][0]) and np.allclose(
            prof[role][1], paper[role][1]
        )
    for role in (RIGHT, LEFT):
        assert np.allclose(prof[role][1], paper[role][1])
        assert np.max(np.abs(prof[role][0])) <= 1.2 * 3 * PI / 4 + 1e-9
        assert np.max(np.abs(prof[role][0])) == pytest.approx(
            1.2 * np.max(np.abs(paper[role][0])), rel=1e-6
        )


@pytest.mark.parametrize("frequency_hz", [0.45, 0.75, 1.0])
def test_table_ii_ceilings_are_respected_and_reached(frequency_hz):
    t, prof = tumble_profiles(G, frequency_hz=frequency_hz)
    period = 1.0 / frequency_hz
    assert t[-1] == pytest.approx(period)
    assert np.min(np.diff(t)) > 0 and np.max(np.diff(t)) <= 1.0 / G.rate_hz + 1e-12
    for role, halves in TABLE_II.items():
        theta, phi = prof[role]
        for which, (theta_spec, ceiling) in enumerate(halves):
            inside = (t > which * period / 2) & (t < (which + 1) * period / 2)
            ph, th = phi[inside], theta[inside]
            assert ph.max() <= ceiling + 1e-12, (role, which)
            if ceiling == 0.0:
                assert ph.max() == 0.0
                continue
            assert ph.max() >= 0.995 * ceiling, (role, which)  # reached (to the sampling)
            bent = ph > 1e-9
            if isinstance(theta_spec, tuple):
                lo, hi = theta_spec
                assert th[bent].min() >= lo - 1e-12 and th[bent].max() <= hi + 1e-12
                assert (
                    max(abs(th[bent].min()), abs(th[bent].max())) >= 0.99 * 3 * PI / 4
                )  # full sweep
            else:
                np.testing.assert_allclose(th[bent], theta_spec, atol=1e-12)


def test_every_limb_starts_and_ends_straight_and_phi_is_continuous_at_half_period():
    t, prof = tumble_profiles(G)
    half = int(np.argmin(np.abs(t - t[-1] / 2)))
    for role, (_theta, phi) in prof.items():
        assert phi[0] == 0.0 and phi[-1] == 0.0
        assert phi[half] < 0.02, role  # each half's envelope returns to 0 at T/2


def test_profiles_scale_with_frequency():
    slow = tumble_samples(dataclasses.replace(G, rate_hz=400.0), frequency_hz=0.5)
    fast = tumble_samples(dataclasses.replace(G, rate_hz=800.0), frequency_hz=1.0)
    assert slow.period_s == pytest.approx(2.0) and fast.period_s == pytest.approx(1.0)
    for role in slow.bend:  # same shape against t / T
        np.testing.assert_allclose(slow.bend[role], fast.bend[role], atol=1e-12)


def _max_tip_step(samples) -> float:
    worst = 0.0
    for b in samples.bend.values():
        theta, phi = bend_vectors_to_angles(b)
        tips = tip_from_bend(theta, phi, length_m=R.limb_length_m)
        worst = max(worst, float(np.linalg.norm(np.diff(tips, axis=0), axis=1).max()))
    return worst


def test_tip_paths_are_continuous():
    # no step: the largest tip move between samples is small and halves when the rate doubles
    at_100 = _max_tip_step(tumble_samples(dataclasses.replace(G, rate_hz=100.0), frequency_hz=1.0))
    at_200 = _max_tip_step(tumble_samples(dataclasses.replace(G, rate_hz=200.0), frequency_hz=1.0))
    assert at_100 < 0.025
    assert at_200 == pytest.approx(at_100 / 2, rel=0.1)
    for s in (
        pivot_samples(PivotGait(), robot=R, direction=1),
        crawl_samples(CrawlGait(), robot=R, turn_sign=-1),
    ):
        assert _max_tip_step(s) < 0.005


def test_theta_never_jumps_while_bent():
    for samples in (tumble_samples(G), pivot_samples(PivotGait(), robot=R, direction=-1)):
        for b in samples.bend.values():
            theta, phi = bend_vectors_to_angles(b)
            both_bent = (phi[1:] > 1e-6) & (phi[:-1] > 1e-6)
            if both_bent.any():
                assert np.abs(np.diff(theta))[both_bent].max() < 0.1


def test_envelopes():
    u = np.linspace(0.0, 1.0, 1001)
    for name in ("sine", "tukey", "rise"):
        e = envelope(name, u)
        assert e[0] == pytest.approx(0.0, abs=1e-15) and e[-1] == pytest.approx(0.0, abs=1e-15)
        assert e.max() == pytest.approx(1.0) and e.min() >= 0.0
        assert np.all(envelope(name, np.array([-0.1, 1.1])) == 0.0)
    assert u[np.argmax(envelope("rise", u, rise_peak=0.8))] == pytest.approx(0.8)
    flat = envelope("tukey", u, tukey_edge=0.25)
    assert np.all(flat[(u >= 0.25) & (u <= 0.75)] == 1.0)
    with pytest.raises(BadInput, match="unknown envelope"):
        envelope("square", u)


def test_stroke_and_ceiling_scales():
    t, base = tumble_profiles(G)
    _, scaled = tumble_profiles(dataclasses.replace(G, stroke_scale=0.5, ceiling_scale=0.75))
    assert scaled[RIGHT][0].min() == pytest.approx(0.5 * base[RIGHT][0].min(), rel=1e-3)
    assert scaled[HEAD][1].max() == pytest.approx(0.75 * base[HEAD][1].max(), rel=1e-9)


def test_a_side_bias_bends_the_right_limb_more_and_the_left_less_by_the_same_factor():
    t, base = tumble_profiles(G)
    _, biased = tumble_profiles(dataclasses.replace(G, side_bias=0.2))
    assert biased[RIGHT][1].max() == pytest.approx(1.2 * base[RIGHT][1].max(), rel=1e-9)
    assert biased[LEFT][1].max() == pytest.approx(0.8 * base[LEFT][1].max(), rel=1e-9)
    for role in (HEAD, TAIL):  # the sweep and the other roles are untouched
        assert np.allclose(biased[role][1], base[role][1])
    assert np.allclose(biased[RIGHT][0], base[RIGHT][0])


def test_pivot_circles_in_phase_same_sense():
    g = PivotGait()
    s = pivot_samples(g, robot=R, direction=1)
    assert set(s.bend) == {UP, PIVOT}
    assert s.duration_s == pytest.approx(g.cycles / g.frequency_hz)
    assert np.all(s.bend[UP] == 0.0)
    theta, phi = bend_vectors_to_angles(s.bend[PIVOT])
    flat = (s.t_s > g.ramp_cycles / g.frequency_hz) & (
        s.t_s < s.duration_s - g.ramp_cycles / g.frequency_hz
    )
    np.testing.assert_allclose(phi[flat], circle_phi(g.rho_m, length_m=R.limb_length_m))
    turns = (theta[-1] - theta[0]) / (2 * PI)
    assert turns == pytest.approx(
        g.limb_sense_for_ccw_turn * g.cycles, abs=0.01
    )  # +120 deg: limbs clockwise
    back = pivot_samples(g, robot=R, direction=-1)
    np.testing.assert_allclose(back.bend[PIVOT][:, 1], -s.bend[PIVOT][:, 1], atol=1e-12)
    assert phi[0] == 0.0 and phi[-1] == 0.0


def test_crawl_lead_and_trail_opposite_anchor_and_up_circle_the_mirror_kinds():
    g = CrawlGait()
    plus = crawl_samples(g, robot=R, turn_sign=1)
    minus = crawl_samples(g, robot=R, turn_sign=-1)
    turns = {}
    for kind, samples in ((1, plus), (-1, minus)):
        for role in (UP, ANCHOR, LEAD, TRAIL):
            theta, phi = bend_vectors_to_angles(samples.bend[role])
            turns[kind, role] = (theta[-1] - theta[0]) / (2 * PI)
            assert phi[0] == 0.0 and phi[-1] == 0.0
    n = g.cycles_per_step
    for kind in (1, -1):
        assert turns[kind, LEAD] == pytest.approx(g.lead_sense * n, abs=0.01)
        assert turns[kind, TRAIL] == pytest.approx(-g.lead_sense * n, abs=0.01)
        # the anchor and the up limb circle in senses that flip with the kind (mirror images)
        assert turns[kind, ANCHOR] == pytest.approx(g.anchor_sense_for_ccw * kind * n, abs=0.01)
        assert turns[kind, UP] == pytest.approx(g.up_sense_for_ccw * kind * n, abs=0.01)
    mid = len(plus.t_s) // 2
    assert np.hypot(*plus.bend[UP][mid]) == pytest.approx(g.up_phi_rad)

    def phase(samples, role):  # the circle's angle at mid-crawl, in cycles
        return math.atan2(samples.bend[role][mid, 1], samples.bend[role][mid, 0]) / (2 * PI)

    def same(a, b):
        assert math.remainder(a - b, 1.0) == pytest.approx(0.0, abs=1e-9)

    # the lead is the same in both kinds; the trail is shifted by -+ the phase shift
    np.testing.assert_allclose(plus.bend[LEAD], minus.bend[LEAD])
    d = g.phase_sign_for_ccw * g.phase_shift_cycles
    same(phase(plus, TRAIL) - phase(minus, TRAIL), 2 * d)
    # the -1 kind is the mirror image of the +1 kind in time shifted by the lead sense x d
    # (mirror: theta -> -theta, lead and trail swap): the anchor and the up limb carry it
    shift = g.lead_sense * d
    for role in (ANCHOR, UP):
        s_plus = g.anchor_sense_for_ccw if role == ANCHOR else g.up_sense_for_ccw
        same(phase(minus, role), -phase(plus, role) - s_plus * shift)
    same(phase(minus, LEAD), -phase(plus, TRAIL) + d)


def test_a_crawl_without_its_anchor_and_up_circles_is_the_anchor_straight_crawl():
    g = dataclasses.replace(CrawlGait(), anchor_sense_for_ccw=0, up_phi_rad=0.0)
    s = crawl_samples(g, robot=R, turn_sign=1)
    assert np.all(s.bend[ANCHOR] == 0.0) and np.all(s.bend[UP] == 0.0)

def test_trim_is_a_short_pivot_in_the_right_sense():
    g = PivotGait()
    full = pivot_samples(g, robot=R, direction=1)
    for angle_deg in (20.0, -12.0):
        trim = trim_samples(g, robot=R, angle_rad=math.radians(angle_deg))
        assert trim.duration_s < full.duration_s
        theta, phi = bend_vectors_to_angles(trim.bend[PIVOT])
        # a counter-clockwise trim circles the limbs like a +120 deg pivot, for |angle| / turn
        # + a ramp
        turns = (theta[-1] - theta[0]) / (2 * PI)
        expected = (
            math.copysign(1.0, angle_deg)
            * g.limb_sense_for_ccw_turn
            * (math.radians(abs(angle_deg)) / g.turn_rad_per_cycle + g.ramp_cycles)
        )
        assert turns == pytest.approx(expected, abs=0.01)
        assert phi[0] == 0.0 and phi[-1] == 0.0
    with pytest.raises(BadInput, match="trim"):
        trim_samples(g, robot=R, angle_rad=0.0)


def test_sample_times():
    t = sample_times(1.0 / 0.75, 100.0)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0 / 0.75)
    assert np.max(np.diff(t)) <= 0.01 + 1e-12
    halves = sample_times(1.0 / 0.75, 100.0, intervals_multiple_of=2)
    assert (len(halves) - 1) % 2 == 0 and halves[(len(halves) - 1) // 2] == pytest.approx(
        0.5 / 0.75
    )
    with pytest.raises(BadInput):
        sample_times(0.0, 100.0)


def test_robot_file_gait_sections():
    g = load_gait()
    assert g == GaitConfig()  # the packaged file holds the documented defaults
    assert g.tumble.head_phi_rad == pytest.approx(5 * PI / 12)
    custom = gait_from_doc(
        {
            "gait": {
                "tumble": {"frequency_hz": 0.45, "side_envelope": "sine"},
                "crawl": {"cycles_per_step": 3.5},
            }
        }
    )
    assert custom.tumble.frequency_hz == 0.45 and custom.tumble.side_envelope == "sine"
    assert custom.crawl.cycles_per_step == 3.5 and custom.pivot == PivotGait()


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"gait": {"tumble": {"rate_hz": 50.0}}}, "gait.tumble.rate_hz"),
        ({"gait": {"tumble": {"head_envelope": "box"}}}, "gait.tumble.head_envelope"),
        ({"gait": {"tumble": {"speed": 1.0}}}, "gait.tumble.speed: unknown key"),
        ({"gait": {"walk": {}}}, "gait.walk: unknown table"),
        ({"gait": {"pivot": {"rho_m": 0.2}}}, "gait.pivot.rho_m"),
        ({"gait": {"crawl": {"lead_sense": 2}}}, "gait.crawl.lead_sense"),
        (
            {"gait": {"tumble": {"frequency_hz": "fast"}}},
            "gait.tumble.frequency_hz must be a number",
        ),
        ({"gait": {"tumble": {"ceiling_scale": 1.5, "head_phi_rad": 3.0}}}, "> pi"),
        ({"gait": {"tumble": {"side_bias": 0.6}}}, "gait.tumble.side_bias"),
        ({"gait": {"tumble": {"side_phi_rad": 2.8, "side_bias": 0.2}}}, "> pi"),
    ],
)
def test_bad_gait_sections_name_the_key(doc, match):
    with pytest.raises(RobotConfigError, match=match):
        gait_from_doc(doc)

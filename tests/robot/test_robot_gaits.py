"""Gaits as data: durations, neutral start/end, workspace, one foot up at a time, static stability, nominal
motion; pose streams and motion plans expanded by the interpolation rule of docs/interfaces.md."""
import math

import numpy as np
import pytest

from gridwalk.errors import UserError
from gridwalk.motion import MotionStep, read_plan
from gridwalk.primitives import PRIMITIVES
from gridwalk.robot import (
    GAIT_NAMES,
    PoseStream,
    fk_offsets,
    gait,
    gait_duration_s,
    gait_poses,
    load_profile,
    neutral_feet,
    nominal_motion,
    offsets_to_servos,
    plan_duration_s,
    plan_poses,
    servo_deg_to_joint,
    solve,
)
from gridwalk.robot.poses import neutral_deg, ticks
from gridwalk.robot.stability import gait_stability, support_margin

P = load_profile()  # the shipped default gait set, "standard"
PAPER = P.with_gait_set("paper")  # the authors' timing, placements and IK
CREEP = ("forward", "reverse")


def test_gait_names_are_the_primitives_then_stand():
    assert GAIT_NAMES == PRIMITIVES + ("stand",)


def test_paper_set_keeps_the_papers_timing():
    assert gait_duration_s(PAPER, "forward") == pytest.approx(4.9)
    assert gait_duration_s(PAPER, "reverse") == pytest.approx(4.9)
    assert gait_duration_s(PAPER, "turn_left") == pytest.approx(2.7)
    assert gait_duration_s(PAPER, "turn_right") == pytest.approx(2.7)
    assert gait_duration_s(PAPER, "stand") == pytest.approx(0.5)
    with pytest.raises(UserError, match="unknown gait 'walk'"):
        gait_duration_s(P, "walk")


def test_standard_set_durations():
    # Lengthened to the 420 deg/s limit in whole ticks, plus a 40 ms hold after each of the 8 (turn: 4) lowers.
    assert P.gait_set == "standard" and P.ik == "exact"
    assert gait_duration_s(P, "forward") == pytest.approx(6.14)
    assert gait_duration_s(P, "reverse") == pytest.approx(6.14)
    assert gait_duration_s(P, "turn_left") == pytest.approx(3.18)
    assert gait_duration_s(P, "turn_right") == pytest.approx(3.18)
    assert gait_duration_s(P, "stand") == pytest.approx(0.5)


def test_creep_move_table_shape():
    g = gait(P, "forward")
    assert g.labels.count("lean right") == 2 and g.labels.count("lean left") == 2
    lifts = [lab.split()[1] for lab in g.labels if lab.startswith("lift")]
    assert lifts == ["LR", "LF", "RR", "RF", "LR", "LF", "RR", "RF"]
    holds = [lab.split()[1] for lab in g.labels if lab.startswith("hold")]
    assert holds == lifts  # every lower is followed by its touchdown hold
    assert gait(P, "reverse").labels[1:9:4] == ("lift LF", "lift LR")
    assert gait(PAPER, "reverse").labels[1:7:3] == ("lift LF", "lift LR")


@pytest.mark.parametrize("name", GAIT_NAMES)
def test_gait_starts_and_ends_neutral_inside_workspace(name):
    g = gait(P, name)
    assert np.array_equal(g.feet[-1], np.zeros((3, 4)))
    assert solve(P, g.feet).ok.all()
    s = gait_poses(P, name)
    assert np.array_equal(s.deg[0], neutral_deg(P)) and np.array_equal(s.deg[-1], s.deg[0])
    assert np.allclose(s.deg[0], 90.0, atol=1e-9)
    # Every interpolated tick is a pose whose FK feet IK back to themselves inside the limits.
    feet = fk_offsets(P, servo_deg_to_joint(P, s.deg))
    assert solve(P, feet).ok.all()


@pytest.mark.parametrize("name,margin,planted_z", [("forward", 15.0, 5.5), ("reverse", 15.0, 5.5),
                                                    ("turn_left", 12.0, 3.5), ("turn_right", 12.0, 3.5),
                                                    ("stand", 50.0, 1e-9)])
def test_at_most_one_foot_lifted_and_statically_stable(name, margin, planted_z):
    g = gait(P, name)
    assert ((g.feet[:, 2, :] > 0).sum(axis=1) <= 1).all()
    st = gait_stability(P, name)
    assert st.max_lifted <= 1
    # The body centre stays inside the support triangle (or quadrilateral) by a margin, at the commanded
    # targets and at every tick of the servo-space interpolation (feet where the exact linkage puts them).
    assert st.keyframe_margin_mm > margin
    assert st.tick_margin_mm > margin
    # Servo-space interpolation bends a planted foot's path between targets by a few mm.
    assert st.planted_z_mm < planted_z


def test_paper_sets_turn_stands_on_two_feet():
    """The paper IK misplaces sideways feet: in its turn a foot meant to be planted is more than 2 mm up where
    the exact linkage puts it (11.6 mm at a target), so two feet are off the floor at once."""
    st = gait_stability(PAPER, "turn_left")
    assert st.max_lifted == 2 and st.tick_margin_mm == -math.inf


@pytest.mark.parametrize("name,dx,yaw,paper_yaw", [("forward", 105.0, 0.0, 0.0), ("reverse", -105.0, 0.0, 0.0),
                                                   ("turn_left", 0.0, 14.0, 20.0), ("turn_right", 0.0, -14.0, -20.0),
                                                   ("stand", 0.0, 0.0, 0.0)])
def test_nominal_motion(name, dx, yaw, paper_yaw):
    assert nominal_motion(PAPER, gait(PAPER, name)).yaw_deg == pytest.approx(paper_yaw, abs=5e-3)
    m = nominal_motion(P, gait(P, name))
    # Move tables are kept to 1/64 mm, so a turn is exact to about that.
    assert m.dx_mm == pytest.approx(dx, abs=0.02)
    assert m.dy_mm == pytest.approx(0.0, abs=0.02)
    assert m.yaw_deg == pytest.approx(yaw, abs=5e-3)
    assert m.slip_mm < 0.02


def test_turn_feet_follow_the_papers_turn_position():
    g = gait(P, "turn_left")
    corner = neutral_feet(P)[:2]
    f = math.radians(P.gait.turn_angle_deg)
    r, phi0 = P.geometry.body_radius_mm, P.geometry.phi0_rad
    # After the last foot is down, the body only rotates: feet are at the arc positions relative to the
    # start (shifted by the lean), i.e. their spacing is the rotated corners'.
    before_rotate = g.feet[-2][:2] + corner
    lf_minus_rr = before_rotate[:, 0] - before_rotate[:, 3]
    want = 2 * r * np.array([math.cos(phi0 + f), math.sin(phi0 + f)])
    assert lf_minus_rr == pytest.approx(want, abs=1.0 / 64)


def test_support_margin_geometry():
    sq = np.array([[60, -60, 60, -60], [60, 60, -60, -60]], dtype=float)
    assert support_margin(sq, np.ones(4, bool)) == pytest.approx(60)
    assert support_margin(sq, np.array([False, True, True, True])) == pytest.approx(0, abs=1e-9)
    # Feet 20 mm further left = body leaning right: inside the triangle without the left-front foot by
    # 20/sqrt(2) mm; leaning left instead puts the centre outside.
    no_lf = np.array([False, True, True, True])
    assert support_margin(sq + np.array([[0], [20]]), no_lf) == pytest.approx(20 / math.sqrt(2))
    assert support_margin(sq - np.array([[0], [20]]), no_lf) == pytest.approx(-20 / math.sqrt(2))
    assert support_margin(sq, np.array([True, True, False, False])) == -math.inf


@pytest.mark.parametrize("name", GAIT_NAMES)
def test_stream_follows_the_interpolation_rule(name):
    g = gait(P, name)
    s = gait_poses(P, name)
    targets, _ = offsets_to_servos(P, g.feet)
    tick = P.gait.tick_ms
    n = [ticks(T, tick) for T in g.ms]
    assert len(s) == 1 + sum(n)
    assert s.duration_s == pytest.approx(g.duration_s) and s.t_ms[-1] == g.duration_ms
    ends = np.cumsum(n)
    assert np.array_equal(s.deg[ends], targets)  # the reached pose is the target exactly
    prev, i = s.deg[0], 1
    t0 = 0
    for T, k_n, nxt in zip(g.ms, n, targets):
        for k in range(1, k_n + 1):
            assert s.t_ms[i] == pytest.approx(t0 + k * T / k_n)
            assert s.deg[i] == pytest.approx(prev + (nxt - prev) * k / k_n, abs=1e-12)
            i += 1
        prev, t0 = nxt, t0 + T
    # Each tick of a move advances every servo by the same (next - prev) / n, within the speed limit.
    steps = np.abs(np.diff(s.deg, axis=0))
    assert steps.max() <= P.servos.speed_limit_deg_s * tick / 1000 + 1e-9


def test_ticks_round_half_up():
    assert [ticks(T, 20) for T in (500, 100, 10, 30, 29, 1)] == [25, 5, 1, 2, 1, 1]


def test_plan_poses_concatenates_gait_calls():
    plan = [MotionStep("forward", 2, 0, ""), MotionStep("turn_left", 1, 1, "")]
    s = plan_poses(P, plan)
    assert isinstance(s, PoseStream)
    assert s.duration_s == pytest.approx(2 * 6.14 + 3.18) == plan_duration_s(P, plan)
    fwd, turn = gait_poses(P, "forward"), gait_poses(P, "turn_left")
    assert len(s) == 1 + 2 * (len(fwd) - 1) + (len(turn) - 1)
    assert np.array_equal(s.deg[1:len(fwd)], fwd.deg[1:])
    assert np.array_equal(s.deg[len(fwd):2 * len(fwd) - 1], fwd.deg[1:])
    assert np.array_equal(s.t_ms[len(fwd):2 * len(fwd) - 1], fwd.t_ms[1:] + 6140)
    assert np.array_equal(s.deg[-len(turn) + 1:], turn.deg[1:])
    assert s.t_ms[-1] == 15460 and (np.diff(s.t_ms) > 0).all()
    assert s.counts.shape == s.deg.shape and s.counts.dtype.kind == "i"
    assert s.step.tolist().count(-1) == 1 and set(s.step[1:].tolist()) == {0, 1}


def test_plan_time_from_profile():
    plan = [MotionStep("forward", PAPER.forward_multiplier, 0, ""),
            MotionStep("turn_right", PAPER.turn_calls_per_90[1], 0, "")]
    assert plan_duration_s(PAPER, plan) == pytest.approx(9 * 4.9 + 9 * 2.7)
    plan = [MotionStep("forward", P.forward_multiplier, 0, ""), MotionStep("turn_right", P.turn_calls_per_90[1], 0, "")]
    assert plan_duration_s(P, plan) == pytest.approx(9 * 6.14 + 13 * 3.18)
    assert plan_poses(P, []).duration_s == 0.0


@pytest.mark.parametrize("plan,words", [
    ([{"primitive": "jump", "count": 1}], "unknown primitive 'jump'"),
    ([{"primitive": "forward", "count": 0}], "count must be an integer 1..65535"),
    ([{"primitive": "forward", "count": "3"}], "count must be an integer 1..65535"),
    ([{"primitive": "forward", "count": True}], "count must be an integer 1..65535"),
    ([{"primitive": "forward"}], "must be a mapping with 'primitive' and 'count'"),
    (["forward"], "must be a mapping"),
    ({"primitive": "forward"}, "must be a list of steps"),
    ([{"primitive": "forward", "count": 1, "move": -1}], "'move' must be an integer >= 0"),
])
def test_bad_plans_refused_where_they_are_read(plan, words):
    """A plan read back from plan.json is checked once, by read_plan; the pose expansion takes MotionSteps."""
    with pytest.raises(UserError, match=words):
        read_plan(plan)


def test_a_read_plan_is_the_planners_steps():
    steps = [MotionStep("forward", 9, 0, "cell 1 of 1"), MotionStep("stand", 2, 1, "")]
    assert read_plan([s.as_dict() for s in steps]) == steps


@pytest.mark.parametrize("name", GAIT_NAMES)
def test_shipped_gaits_keep_the_servo_speed_and_the_exact_reach(name):
    """Every move of the shipped set within 420 deg/s, every target inside the exact linkage's reach (the
    hip-roll offset counted) with 1.75 mm of the 100 mm leg to spare, whichever IK the profile uses."""
    from gridwalk.robot.gaits import move_speeds
    from gridwalk.robot.kinematics import _ik

    g = gait(P, name)
    assert move_speeds(P, g).max() <= P.servos.speed_limit_deg_s
    assert solve(P, g.feet, "exact").ok.all()
    with np.errstate(all="ignore"):
        assert _ik(P.geometry, g.feet, exact=True)[3].max() < 98.25


def test_too_short_timings_get_lengthened_moves():
    """A set with 20 ms foot and body moves: every move is stretched to whole ticks that keep the
    limit, none is shortened, and the same feet are played."""
    from dataclasses import replace

    from gridwalk.robot.gaits import move_speeds

    fast = replace(P, gait=replace(P.gait, foot_sub_move_ms=20, body_move_ms=20))
    for name in ("forward", "turn_left"):
        g, base = gait(fast, name), gait(P, name)
        assert np.array_equal(g.feet, base.feet)
        assert move_speeds(fast, g).max() <= fast.servos.speed_limit_deg_s
        assert (g.ms % fast.gait.tick_ms == 0).all() and (g.ms >= g.base_ms).all()
        assert len(g.lengthened) > len(base.lengthened)
        # the body moves too: 20 ms is faster than the servos for a 14 mm lean
        assert any(g.labels[i].startswith("lean") for i in g.lengthened)
    # the paper set is played as the authors wrote it, however fast
    assert gait(PAPER, "forward").lengthened == ()


def test_prescale_is_checked_as_a_whole():
    """oscillator 30 MHz at 24 Hz needs prescale 304, which the 8-bit register cannot hold (the firmware used to
    write 304 & 0xFF = 48): refused in Python; the shipped profile's 101 is what C asserts and writes."""
    from dataclasses import replace

    assert P.pwm.prescale == 101
    assert replace(P.pwm, oscillator_hz=30_000_000, frequency_hz=24.0).prescale == 304

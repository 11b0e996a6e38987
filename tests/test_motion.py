import pytest

from gridwalk.grid import DOWN, LEFT, RIGHT, UP
from gridwalk import motion
from gridwalk.motion import call_totals
from gridwalk.robot import DEFAULT_PROFILE, load_profile, plan_duration_s

ROBOT = load_profile(DEFAULT_PROFILE).with_gait_set("paper")  # the authors' gaits and their measured counts


def plan_motion(actions, **kw):
    """The paper robot's plan: 9 forward calls per cell, 10 left and 9 right turn calls per 90 deg."""
    kw.setdefault("forward_multiplier", ROBOT.forward_multiplier)
    kw.setdefault("turn_calls", tuple(ROBOT.turn_calls_per_90))
    return motion.plan_motion(actions, **kw)


def test_the_paper_robots_numbers():
    assert (ROBOT.forward_multiplier, tuple(ROBOT.turn_calls_per_90)) == (9, (10, 9))

PAPER_ACTIONS = [DOWN, DOWN, RIGHT, DOWN, RIGHT, RIGHT]


def plan_seconds(steps):
    """The paper robot's time for a plan (its forward call takes 4.9 s and a turn call 2.7 s)."""
    return plan_duration_s(ROBOT, steps)


def brief(steps):
    return [(s.primitive, s.count) for s in steps]


def test_heading_mode_turns_only_when_the_direction_changes():
    steps = plan_motion(PAPER_ACTIONS)
    assert brief(steps) == [
        ("forward", 9), ("forward", 9),
        ("turn_left", 10), ("forward", 9),  # facing Down, Right is on the robot's left
        ("turn_right", 9), ("forward", 9),
        ("turn_left", 10), ("forward", 9),
        ("forward", 9),
    ]
    assert [s.move for s in steps] == [0, 1, 2, 2, 3, 3, 4, 4, 5]
    assert call_totals(steps) == {"forward": 54, "reverse": 0, "turn_left": 20, "turn_right": 9}
    assert plan_seconds(steps) == pytest.approx(54 * 4.9 + 29 * 2.7)


def test_paper_mode_turns_back_after_every_lateral_cell():
    steps = plan_motion(PAPER_ACTIONS, mode="paper")
    assert call_totals(steps) == {"forward": 54, "reverse": 0, "turn_left": 30, "turn_right": 27}
    assert plan_seconds(steps) == pytest.approx(418.5)  # about 7 minutes, as the authors estimated
    assert brief(plan_motion([UP], mode="paper")) == [("reverse", 3)]
    assert brief(plan_motion([LEFT], mode="paper")) == [("turn_right", 9), ("forward", 9), ("turn_left", 10)]


@pytest.mark.parametrize("heading, action, want", [
    ("Down", DOWN, []),
    ("Down", LEFT, [("turn_right", 9)]),
    ("Down", RIGHT, [("turn_left", 10)]),
    ("Down", UP, [("turn_right", 18)]),  # 180 deg: two right quarter turns are cheaper (18 < 20 calls)
    ("Up", RIGHT, [("turn_right", 9)]),
    ("Left", UP, [("turn_right", 9)]),
    ("Right", UP, [("turn_left", 10)]),
])
def test_turns_from_any_heading(heading, action, want):
    assert brief(plan_motion([action], heading=heading))[:-1] == want


def test_180_takes_the_cheaper_side_and_multiplier_and_calls_are_parameters():
    assert brief(plan_motion([UP], turn_calls=(7, 9))) == [("turn_left", 14), ("forward", 9)]
    assert brief(plan_motion([DOWN, DOWN], forward_multiplier=4)) == [("forward", 4), ("forward", 4)]


def test_bad_mode_or_heading():
    with pytest.raises(ValueError):
        plan_motion([DOWN], mode="zigzag")
    with pytest.raises(ValueError):
        plan_motion([DOWN], heading="North")

"""Error-diffused call counts: never worse than fixed counts on the cumulative error, equal when whole."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from gridwalk.grid import ACTIONS, DOWN, LEFT, RIGHT, UP
from gridwalk.motion import PerCall, end_point_error, plan_motion, whole_calls

PAPER_ACTIONS = [DOWN, DOWN, RIGHT, DOWN, RIGHT, RIGHT]
AXIS = {"Left": (0, -1), "Right": (0, 1), "Up": (1, -1), "Down": (1, 1)}


def plan(actions, pc, cell, counts, heading="Down"):
    m = whole_calls(cell / pc.forward_mm)
    turns = (whole_calls(90 / pc.left_deg), whole_calls(90 / pc.right_deg))
    return plan_motion(actions, forward_multiplier=m, turn_calls=turns, heading=heading, counts=counts,
                       per_call=pc, cell_mm=cell)


def cumulative(steps, actions, pc, cell):
    """After every step: |commanded - route| distance per grid axis (mm) and heading (deg)."""
    dist, want = [0.0, 0.0], [0.0, 0.0]
    yaw = want_yaw = 0.0
    out = []
    for s in steps:
        if s.primitive == "forward":
            axis, sign = AXIS[ACTIONS[actions[s.move]]]
            dist[axis] += sign * s.count * pc.forward_mm
            want[axis] += sign * cell
        else:
            q = 2 if "180" in s.why else 1
            sign, size = (1, pc.left_deg) if s.primitive == "turn_left" else (-1, pc.right_deg)
            yaw += sign * s.count * size
            want_yaw += sign * 90 * q
        out.append((abs(dist[0] - want[0]), abs(dist[1] - want[1]), abs(yaw - want_yaw)))
    return out


def brief(steps, prim):
    return [s.count for s in steps if s.primitive == prim]


def test_the_issues_examples():
    # 8.99 calls per cell -> 9, 9, 9 ...
    pc = PerCall(455.0 / 8.99, 10.0, 10.0)
    assert brief(plan([DOWN] * 6, pc, 455.0, "diffused"), "forward") == [9] * 6
    # 9.47 calls per 90 deg -> 9, 10, 9, 10 ...: a square walked twice, every turn a left one
    a = 90 / 9.47
    loop = [RIGHT, UP, LEFT, DOWN] * 2  # facing Down, each move is a quarter turn to the left
    steps = plan(loop, PerCall(50.0, a, a), 455.0, "diffused")
    assert [s.primitive for s in steps if s.primitive != "forward"] == ["turn_left"] * 8
    assert brief(steps, "turn_left") == [9, 10, 9, 10, 9, 10, 9, 10]  # round(9.47 k) step by step
    # fixed counts: the rounded figure everywhere, and the heading error grows by 4.5 deg per turn
    fixed = plan(loop, PerCall(50.0, a, a), 455.0, "fixed")
    assert brief(fixed, "turn_left") == [9] * 8
    assert cumulative(fixed, loop, PerCall(50.0, a, a), 455.0)[-1][2] > 8 * 4.4
    # left and right turns that cancel keep the fixed counts' zero error
    zig = [RIGHT, DOWN] * 4
    assert brief(plan(zig, PerCall(50.0, a, a), 455.0, "diffused"), "turn_left") == [9] * 4


def test_diffused_cumulative_heading_follows_rounding_of_the_running_total():
    a = 90 / 9.47
    spiral = [RIGHT, UP, LEFT, DOWN] * 10
    steps = plan(spiral, PerCall(50.0, a, a), 455.0, "diffused")
    errs = [e[2] for e, s in zip(cumulative(steps, spiral, PerCall(50.0, a, a), 455.0), steps)
            if s.primitive != "forward"]
    assert max(errs) <= a / 2 + 1e-9  # never more than half a call off, however long the route


per_calls = st.builds(PerCall, st.floats(20.0, 120.0), st.floats(4.0, 30.0), st.floats(4.0, 30.0))
routes = st.lists(st.sampled_from([LEFT, DOWN, RIGHT, UP]), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None)
@given(per_calls, routes, st.sampled_from(["Up", "Down", "Left", "Right"]))
def test_diffusion_never_does_worse_than_fixed_counts(pc, actions, heading):
    cell = 455.0
    fixed = plan(actions, pc, cell, "fixed", heading)
    diff = plan(actions, pc, cell, "diffused", heading)
    assert [(s.primitive, s.move) for s in fixed] == [(s.primitive, s.move) for s in diff]
    assert all(s.count >= 1 for s in diff)
    for ef, ed in zip(cumulative(fixed, actions, pc, cell), cumulative(diff, actions, pc, cell)):
        assert all(d <= f + 1e-6 for d, f in zip(ed, ef))


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 15), st.integers(3, 15), st.integers(3, 15), routes)
def test_diffusion_equals_fixed_counts_when_the_figures_are_whole(calls_cell, calls_left, calls_right, actions):
    pc = PerCall(455.0 / calls_cell, 90.0 / calls_left, 90.0 / calls_right)
    fixed = plan(actions, pc, 455.0, "fixed")
    assert plan(actions, pc, 455.0, "diffused") == fixed


def test_end_point_error_is_dead_reckoning_of_the_figures():
    from gridwalk.calibrate.fit import route_cells

    cells = route_cells(PAPER_ACTIONS)
    exact = PerCall(455.0 / 9, 10.0, 10.0)  # 9 calls per cell and 9 per 90 deg exactly: no error at all
    e = end_point_error(plan(PAPER_ACTIONS, exact, 455.0, "fixed"), cells, exact, 455.0)
    assert math.isclose(e["cm"], 0.0, abs_tol=1e-6) and math.isclose(e["heading_deg"], 0.0, abs_tol=1e-9)
    short = PerCall(50.0, 10.0, 10.0)  # 9 calls of 5 cm leave 0.5 cm per cell: 3 cells each way
    e = end_point_error(plan(PAPER_ACTIONS, short, 455.0, "fixed"), cells, short, 455.0)
    assert math.isclose(e["cm"], math.hypot(1.5, 1.5), abs_tol=1e-3)
    # 1 mm to the robot's left per forward call: facing Down (27 calls) that is to the east, facing Right
    # (27 calls) to the north
    drift = PerCall(455.0 / 9, 10.0, 10.0, lateral_mm=1.0)
    e = end_point_error(plan(PAPER_ACTIONS, drift, 455.0, "fixed"), cells, drift, 455.0)
    assert math.isclose(e["cm"], math.hypot(2.7, 2.7), abs_tol=1e-3)

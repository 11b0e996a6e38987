"""The `fast` gait set (issue 14 part 6): it loads, keeps the servo limits, the exact reach and three feet down
with a static margin, is faster than `standard` on the paper route by the figure docs/twin.md states, and walks
in the fitted twin as bench/bench_fast.py reports. Its call counts are twin estimates (the profile says so)."""
import numpy as np
import pytest

import gridwalk
from gridwalk.robot import gait, gait_duration_s, load_profile
from gridwalk.robot.checks import refuse_unsafe_gait_set, servo_limit_violations
from gridwalk.robot.stability import gait_stability

P = load_profile()
FAST = P.with_gait_set("fast")
# `gridwalk calibrate twin` on the paper's figures (NOTES recipe, bench/bench_fast.py): the fitted [twin] values.
FITTED = {"servo_kp_nm_per_rad": 1.695618, "pwm_clock_error": -0.002688}


def test_fast_set_is_a_robot_gait_set():
    assert "fast" in P.gait_set_names and P.gait_set == "standard"
    g = FAST.gait
    assert g.servo_limits and g.ik == "exact" and g.body_move_segments == 3
    assert P.gait.body_move_segments == 1 and P.with_gait_set("paper").gait.body_move_segments == 1
    assert servo_limit_violations(FAST) == []
    refuse_unsafe_gait_set(FAST)  # firmware build accepts it
    # its own counts, twin estimates until measured
    assert (FAST.forward_multiplier, FAST.turn_calls_per_90) == (4, (3, 3))
    for key in ("forward_multiplier", "turn_calls_per_90_left"):
        assert "not measured" in FAST.about(f"gait.sets.fast.{key}").source


@pytest.mark.parametrize("name,margin", [("forward", 15.0), ("reverse", 15.0), ("turn_left", 11.9),
                                         ("turn_right", 11.9)])
def test_fast_set_keeps_three_feet_down_with_margin(name, margin):
    g = gait(FAST, name)
    assert ((g.feet[:, 2, :] > 0).sum(axis=1) <= 1).all()
    st = gait_stability(FAST, name)
    assert st.max_lifted <= 1
    assert st.keyframe_margin_mm > margin and st.tick_margin_mm > margin


def _body_moves(g):
    """[(label, [move indices])] of the creep's body moves, each the run of its eased pieces."""
    out = []
    for i, lab in enumerate(g.labels):
        if lab.startswith(("lean", "centre")):
            if out and out[-1][1][-1] == i - 1 and out[-1][0] == lab:
                out[-1][1].append(i)
            else:
                out.append((lab, [i]))
    return out


def test_body_moves_are_eased_pieces_timed_by_length():
    g = gait(FAST, "forward")
    moves = _body_moves(g)
    assert [lab for lab, _ in moves] == ["lean right", "lean left", "lean right", "lean left", "centre"]
    assert all(len(ix) == 3 for _, ix in moves)
    # each body move takes body_move_ms * sqrt(its length / the longest's), up to whole ticks (the same peak
    # acceleration): the 16 mm first and last 240 ms, the 37 mm leans 360, the 50 mm middle one 420
    assert [int(g.ms[ix].sum()) for _, ix in moves] == [240, 360, 420, 360, 240]
    assert (g.ms % FAST.gait.tick_ms == 0).all()  # every piece ends on a whole 20 ms tick (the firmware's)
    # each piece goes as far as the cosine ease-in / ease-out says at its end time
    for _, ix in moves:
        x = np.array([g.feet[ix[0] - 1, 0, 0]] + [g.feet[i, 0, 0] for i in ix])
        t = np.concatenate([[0], np.cumsum(g.ms[ix])]) / g.ms[ix].sum()
        step = -np.diff(x)  # feet move back as the body moves forward
        assert step / step.sum() == pytest.approx(np.diff((1 - np.cos(np.pi * t)) / 2), abs=0.003)
    # standard and paper keep one linear move of body_move_ms each
    std = gait(P, "forward")
    assert all(len(ix) == 1 and std.base_ms[ix[0]] == P.gait.body_move_ms for _, ix in _body_moves(std))


def test_fast_set_on_the_paper_route():
    std = gridwalk.run("4x4", seed=0).robot_seconds
    fast = gridwalk.run("4x4", seed=0, gait_set="fast").robot_seconds
    assert std["heading"] == pytest.approx(461.9, abs=0.05)
    assert gait_duration_s(FAST, "forward") == pytest.approx(4.18)
    assert gait_duration_s(FAST, "turn_left") == pytest.approx(1.84)
    assert fast["heading"] == pytest.approx(116.88, abs=0.005)  # 24 x 4.18 s + 9 x 1.84 s
    assert fast["paper"] == pytest.approx(133.44, abs=0.005)


def test_fast_set_walks_in_the_fitted_twin():
    pytest.importorskip("mujoco")
    from gridwalk.sim.trials import simulate_calls

    r = simulate_calls(FAST, "forward", 3, FITTED)
    assert not r.fell and not any(v["count"] for v in r.faults.values())
    # bench/bench_fast.py: 116.35 mm and -0.13 deg per call (the first call starts from the settled stand)
    assert r.dx_mm[1:] == pytest.approx(116.35, abs=3.0)
    assert np.abs(r.yaw_deg[1:]).max() < 1.0
    t = simulate_calls(FAST, "turn_left", 2, FITTED)
    assert not t.fell and t.yaw_deg[1] == pytest.approx(30.0, abs=1.5)  # 3 calls per 90 deg


def test_a_segmented_body_move_needs_whole_pieces():
    import tomllib

    from gridwalk.errors import UserError
    from gridwalk.robot import DEFAULT_PROFILE
    from gridwalk.robot.profile import parse_profile

    doc = tomllib.loads(open(DEFAULT_PROFILE).read())
    doc["gait"]["sets"]["fast"]["body_move_segments"] = 0
    with pytest.raises(UserError, match="body_move_segments"):
        parse_profile(doc, "bad")


def test_calibration_plan_of_the_fast_set_says_which_set_to_fit():
    """Its counts are estimates: the calibration run's instructions fit them into [gait.sets.fast]."""
    from gridwalk.calibrate.runplan import calibration_plan

    fit_line = calibration_plan(FAST)["calibration"]["measure"][-1]
    assert fit_line.startswith("Then: gridwalk calibrate fit") and fit_line.endswith(" --gait-set fast")
    assert "--gait-set" not in calibration_plan(P)["calibration"]["measure"][-1]

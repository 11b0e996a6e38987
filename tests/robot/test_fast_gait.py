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


def test_body_moves_are_eased_pieces():
    g = gait(FAST, "forward")
    assert g.labels.count("lean right") == 6 and g.labels.count("centre") == 3
    # the pieces of one body move: 1/4, 1/2, 1/4 of the way (cosine ease), each at least its base time
    centre = [i for i, lab in enumerate(g.labels) if lab == "centre"]
    x = np.array([g.feet[i - 1, 0, 0] for i in centre] + [g.feet[centre[-1], 0, 0]])
    step = -np.diff(x)  # feet move back as the body moves forward
    assert step / step.sum() == pytest.approx([0.25, 0.5, 0.25], abs=0.01)
    assert (g.ms[centre] >= 100).all()  # 340 ms in pieces of 113 and 114, each lengthened to whole ticks if need be


def test_fast_set_on_the_paper_route():
    std = gridwalk.run("4x4", seed=0).robot_seconds
    fast = gridwalk.run("4x4", seed=0, gait_set="fast").robot_seconds
    assert std["heading"] == pytest.approx(461.9, abs=0.05)
    assert gait_duration_s(FAST, "forward") == pytest.approx(4.26)
    assert gait_duration_s(FAST, "turn_left") == pytest.approx(1.84)
    assert fast["heading"] == pytest.approx(118.8, abs=0.05)  # 24 x 4.26 s + 9 x 1.84 s
    assert fast["paper"] == pytest.approx(135.4, abs=0.05)


def test_fast_set_walks_in_the_fitted_twin():
    pytest.importorskip("mujoco")
    from gridwalk.sim.trials import simulate_calls

    r = simulate_calls(FAST, "forward", 3, FITTED)
    assert not r.fell and not any(v["count"] for v in r.faults.values())
    # bench/bench_fast.py: 115.9 mm and -0.2 deg per call (the first call starts from the settled stand)
    assert r.dx_mm[1:] == pytest.approx(115.9, abs=3.0)
    assert np.abs(r.yaw_deg[1:]).max() < 1.0
    t = simulate_calls(FAST, "turn_left", 2, FITTED)
    assert not t.fell and t.yaw_deg[1] == pytest.approx(29.6, abs=1.5)  # 3 calls per 90 deg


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

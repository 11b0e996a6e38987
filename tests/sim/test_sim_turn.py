"""The split turn in the twin (bench/bench_turn.py has the study): about 30 deg per call where `standard` turns
14.6, both ways alike, every foot down when its lower ends, never fewer than three feet down."""
from dataclasses import replace

import pytest

from gridwalk.robot import load_profile
from gridwalk.sim.trials import simulate_calls

SPLIT = {"turn_angle_deg": 26.0, "turn_pre_rotate": 0.5, "turn_margin_mm": 12.0, "turn_body_move_ms": 200,
         "turn_lift_mm": 20.0}
# The twin fitted to the paper's figures (issue 14 part 5: `gridwalk calibrate twin` on the paper's 10 deg/call).
FITTED = {"servo_kp_nm_per_rad": 1.6956, "pwm_clock_error": -0.0026884}


@pytest.mark.parametrize("overrides", [None, FITTED], ids=["default", "fitted"])
def test_split_turn_yaw_per_call(overrides):
    p = load_profile()
    q = replace(p, gait=replace(p.gait, **SPLIT))
    left = simulate_calls(q, "turn_left", 2, overrides)
    right = simulate_calls(q, "turn_right", 2, overrides)
    # The second call (the first starts from the settled stand): measured 29.6 (default) / 29.0 deg (fitted).
    assert 28.0 < left.yaw_deg[1] < 31.5, left.yaw_deg
    assert -31.5 < right.yaw_deg[1] < -28.0, right.yaw_deg
    assert abs(left.yaw_deg[1] + right.yaw_deg[1]) < (0.05 if overrides is None else 0.5)  # mirror images
    for r in (left, right):
        assert not r.fell and abs(r.dx_mm[1]) < 5.0 and abs(r.dy_mm[1]) < 5.0
        assert r.faults["fewer_than_three_feet"]["count"] == 0
        assert r.faults["foot_airborne_after_lower"]["count"] == 0
    # The shipped standard turn, for scale: about half of it per call.
    std = simulate_calls(p, "turn_left", 2, overrides)
    assert left.yaw_deg[1] > 1.8 * std.yaw_deg[1]

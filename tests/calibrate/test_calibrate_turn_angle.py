"""The turn angle a calibration sets (`gridwalk.calibrate.turn_angle`): whole calls make 90 deg on the measured
robot; proportional from one run, interpolated inside a bracket, bounded by the set's range; and the gait's
per-direction angle (`turn_angle_right_deg`) builds the right turn as the mirror of a left turn of that angle."""
import math

import pytest

from gridwalk.calibrate.turn_angle import turn_angle_update, turn_angle_values
from gridwalk.errors import UserError
from gridwalk.robot import gait, load_profile, nominal_motion

FAST = load_profile().with_gait_set("fast")


def test_one_run_scales_the_angle_so_whole_calls_make_90():
    # robot 4 of bench_fast --calibrated (friction 0.51): 27.45 deg per call at 26 commanded -> 3 calls want 30
    t = turn_angle_update([(26.0, 27.45)])
    assert t.calls == 3 and t.target_deg == pytest.approx(30.0)
    assert t.angle_deg == pytest.approx(26.0 * 30.0 / 27.45, abs=1e-3) and not t.capped
    # a robot that turns too far gets a smaller angle; one already at 90 keeps its own
    assert turn_angle_update([(26.0, 31.0)]).angle_deg < 26.0
    assert turn_angle_update([(26.25, 30.0)]).angle_deg == pytest.approx(26.25)
    # the count to aim at may be given (a set's counts kept)
    assert turn_angle_update([(26.0, 27.45)], calls=4).target_deg == pytest.approx(22.5)


def test_later_runs_interpolate_inside_a_bracket_only():
    # the twin's staircase for robot 4: 26.25 -> 27.70, 28.43 -> 30.24 per call: target 30 lies between
    t = turn_angle_update([(26.25, 27.70), (28.43, 30.24)])
    assert t.angle_deg == pytest.approx(26.25 + (30 - 27.70) / (30.24 - 27.70) * (28.43 - 26.25), abs=1e-3)
    assert 26.25 < t.angle_deg < 28.43
    # both runs short of the target: proportional from the newest, not a secant through the noise
    t = turn_angle_update([(26.0, 28.9), (27.0, 28.91)])
    assert t.angle_deg == pytest.approx(27.0 * 30.0 / 28.91, abs=1e-3) and t.slope == pytest.approx(28.91 / 27)


def test_the_angle_stays_in_its_range_and_says_so():
    t = turn_angle_update([(33.0, 27.0)], bounds=(20.0, 34.0))  # 3 calls want 36.7
    assert t.angle_deg == 34.0 and t.capped
    v = turn_angle_values([(33.0, 27.0)], [(26.25, 30.0)], on="2026-12-15", bounds=(20.0, 34.0))
    assert v["turn_angle_deg"]["value"] == 34.0 and "capped" in v["turn_angle_deg"]["source"]
    assert v["turn_angle_right_deg"]["value"] == pytest.approx(26.25) and v["turn_angle_right_deg"]["range"] == [20.0, 34.0]
    assert v["turn_angle_deg"]["source"].startswith("gridwalk calibrate fit 2026-12-15: left turn walked 27.000")


@pytest.mark.parametrize("runs", [[], [(26.0, 0.0)], [(0.0, 28.0)], [(26.0, math.nan)], [(-26.0, 28.0)]])
def test_bad_runs_are_refused(runs):
    with pytest.raises(UserError, match="turn angle"):
        turn_angle_update(runs)


def test_right_angle_builds_its_own_mirror_turn(tmp_path):
    from dataclasses import replace

    assert FAST.gait.turn_angle_right_deg is None  # shipped: one angle, the right turn the left's mirror
    q = replace(FAST, gait=replace(FAST.gait, turn_angle_right_deg=28.0))
    left, right = nominal_motion(q, gait(q, "turn_left")), nominal_motion(q, gait(q, "turn_right"))
    assert left.yaw_deg == pytest.approx(FAST.gait.turn_angle_deg, abs=0.05)
    assert right.yaw_deg == pytest.approx(-28.0, abs=0.05)
    # unset, the right turn is the very mirror of the left one
    assert nominal_motion(FAST, gait(FAST, "turn_right")).yaw_deg == pytest.approx(-left.yaw_deg, abs=1e-9)


def test_the_profile_reads_and_checks_the_right_angle(tmp_path, capsys):
    import tomli_w
    import tomllib

    from gridwalk.cli import main
    from gridwalk.robot import DEFAULT_PROFILE

    doc = tomllib.loads(open(DEFAULT_PROFILE).read())
    doc["gait"]["sets"]["fast"]["turn_angle_right_deg"] = {"value": 27.5, "range": [20.0, 34.0],
                                                           "source": "gridwalk calibrate fit: test"}
    path = tmp_path / "p.toml"
    path.write_text(tomli_w.dumps(doc))
    q = load_profile(path).with_gait_set("fast")
    assert q.gait.turn_angle_right_deg == 27.5 and q.with_gait_set("standard").gait.turn_angle_right_deg is None
    assert nominal_motion(q, gait(q, "turn_right")).yaw_deg == pytest.approx(-27.5, abs=0.05)
    assert main(["robot", "show", str(path), "--gait-set", "fast"]) == 0
    assert ", right turn 27.5 deg" in capsys.readouterr().out
    for bad in (0.0, 95.0):
        doc["gait"]["sets"]["fast"]["turn_angle_right_deg"] = bad
        path.write_text(tomli_w.dumps(doc))
        with pytest.raises(UserError, match="turn_angle_right_deg"):
            load_profile(path)

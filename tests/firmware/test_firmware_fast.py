"""The `fast` gait set on the real firmware: `firmware build` accepts it (its tables regenerate; the firmware is
unchanged) and simavr plays a plan of every primitive pose for pose, no servo faster than the limit."""
from fwhelpers import largest_step_deg, make_run, simulate, step_limit_deg

from gridwalk import firmware as fwmod
from gridwalk.robot import plan_duration_s
from gridwalk.simcheck import check_against_plan

PLAN = [{"primitive": "forward", "count": 1}, {"primitive": "turn_left", "count": 1},
        {"primitive": "reverse", "count": 1}, {"primitive": "turn_right", "count": 1}]


def test_fast_set_builds_and_plays_in_simavr(tmp_path_factory, tmp_path):
    run = make_run(tmp_path_factory.mktemp("fast"), plan=PLAN)
    (run / "config.toml").write_text('gait_set = "fast"\n')
    fwmod.build(str(run), start_delay_ms=700, quiet=True)
    profile = fwmod.load_run_profile(run)
    assert profile.gait_set == "fast"
    limit_ms = 8000 + 1000 * plan_duration_s(profile, fwmod.run_plan(run)) * 1.05
    s, profile, plan = simulate(run, tmp_path / "sim", limit_ms)
    c = check_against_plan(s, profile, plan)
    assert c["end"] == "done" and c["poses"] == c["expected_poses"]
    assert c["max_count_diff"] <= 1 and c["worst_move_time_error"] <= 0.05
    assert c["log_ends_done"] and not c["moved_after_done"]
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)

"""The twin walking: it stands, forward goes forward, turns yaw the right way, a plan into an obstacle is
reported as such, trials are reproducible, and the authors' 100 ms foot timing is flagged while the shipped
gait set is not."""
import math

import numpy as np
import pytest

from gridwalk.robot import load_profile
from gridwalk.sim import metrics
from gridwalk.sim.drivers import python_commands
from gridwalk.sim.runner import simulate
from gridwalk.sim.trials import check_dt, run_plan, run_trials, simulate_calls


@pytest.fixture(scope="module")
def profile():
    return load_profile()


def test_stands_five_seconds(profile):
    twin = profile.twin
    cmd = python_commands(profile, [{"primitive": "stand", "count": 10}])
    assert cmd.duration_ms == pytest.approx(5000.0, abs=200)
    tr = simulate(profile, twin, cmd)
    after = tr.t_s >= 0
    assert tr.fell_at is None
    height = tr.pos[after, 2] * 1000
    # hip axes at height0 + foot radius, less the servos' sag and the contact's softness
    stand = profile.geometry.height0_mm + twin.foot_radius_mm
    assert np.all(np.abs(height - stand) < 6.0), (height.min(), height.max(), stand)
    assert np.degrees(np.abs(tr.rpy[after, :2])).max() < 2.0
    assert metrics.feet_down(tr, twin)[after].all()
    assert np.linalg.norm(tr.pos[-1, :2] - tr.pos[after][0, :2]) * 1000 < 3.0
    assert metrics.tick_summary(tr, twin)["min_stability_margin_mm"] > 20.0


def test_forward_moves_forward_and_turns_yaw_their_way(profile):
    fwd = simulate_calls(profile, "forward", 2)
    left = simulate_calls(profile, "turn_left", 2)
    right = simulate_calls(profile, "turn_right", 2)
    print(f"forward {fwd.dx_mm.round(1)} mm, yaw {fwd.yaw_deg.round(2)}; turn_left {left.yaw_deg.round(2)} deg; "
          f"turn_right {right.yaw_deg.round(2)} deg")
    assert not (fwd.fell or left.fell or right.fell)
    assert np.all(fwd.dx_mm > 40) and np.all(np.abs(fwd.yaw_deg) < 4) and np.all(np.abs(fwd.dy_mm) < 20)
    assert np.all(left.yaw_deg > 3) and np.all(np.abs(left.dx_mm) < 25)
    assert np.all(right.yaw_deg < -3) and np.all(np.abs(right.dx_mm) < 25)


def test_paper_foot_timing_is_flagged_and_the_shipped_gait_is_not(profile):
    paper = simulate_calls(profile.with_gait_set("paper"), "forward", 1)
    air = paper.faults["foot_airborne_after_lower"]
    print("paper gait set:", {k: v["count"] for k, v in paper.faults.items()}, "worst", air["worst_mm"], "mm")
    assert air["count"] > 0 and air["worst_mm"] > 2.0
    assert air["first"]["move"].startswith("lower")
    for prim in ("forward", "turn_left"):
        shipped = simulate_calls(profile, prim, 1)
        assert shipped.faults["foot_airborne_after_lower"]["count"] == 0, (prim, shipped.faults)
        assert shipped.faults["fewer_than_three_feet"]["count"] == 0, (prim, shipped.faults)
        assert shipped.faults["torso_contact"]["count"] == 0


def test_a_plan_into_an_obstacle_is_reported(profile):
    rows = ("SHF", "FFG")
    run = run_plan(profile, [{"primitive": "forward", "count": 4}], rows, heading="Right")
    assert run.outcome["outcome"] == "hit_obstacle", run.outcome
    assert run.outcome["events"]["hit_obstacle"] > 0
    assert not run.outcome["reached_goal"]
    # facing Down instead, the same plan stays on free floor and ends off the goal
    run2 = run_plan(profile, [{"primitive": "forward", "count": 1}], rows, heading="Down")
    assert run2.outcome["outcome"] == "missed_goal"
    assert run2.outcome["cells"][0] == [0, 0]


def test_randomised_trials_are_reproducible(profile):
    plan = [{"primitive": "forward", "count": 1}, {"primitive": "turn_left", "count": 1}]
    rows = ("SFF", "FFG")

    def strip(t):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in t["trials"]]

    a = run_trials(profile, plan, rows, "Right", n=2, seed=7)
    b = run_trials(profile, plan, rows, "Right", n=2, seed=7, jobs=2)
    c = run_trials(profile, plan, rows, "Right", n=2, seed=8)
    assert strip(a) == strip(b)
    assert strip(a) != strip(c)
    assert a["trials"][0]["params"] != a["trials"][1]["params"]
    assert set(a["per_call"]) == {"forward", "turn_left"} and a["per_call"]["forward"]["calls"] == 2
    assert 0.0 <= a["success_rate"] <= 1.0 and sum(a["outcomes"].values()) == 2


def test_trials_of_one_robot_keep_its_zero_errors(profile):
    """zero_deg: one robot's own servo zero errors in every trial; every other draw stays what it was."""
    plan, rows = [{"primitive": "stand", "count": 1}], ("SG",)
    z = [0.5, -0.25, 1.0, 0.0, 0.0, 0.75, 0.0, 0.0, -1.0, 0.0, 0.0, 0.25]
    a = run_trials(profile, plan, rows, "Right", n=2, seed=3)
    b = run_trials(profile, plan, rows, "Right", n=2, seed=3, zero_deg=z)
    assert all(t["zero_deg"] == z for t in b["trials"])
    assert [t["params"] for t in a["trials"]] == [t["params"] for t in b["trials"]]
    assert [t["start_offset"] for t in a["trials"]] == [t["start_offset"] for t in b["trials"]]


def test_halving_the_time_step_changes_forward_travel_little(profile):
    r = check_dt(profile, n_calls=2, primitives=("forward",))
    f = r["primitives"]["forward"]
    print("dt check:", f)
    assert r["half_ms"] == profile.twin.timestep_ms / 2
    assert f["relative_change"] < 0.10 and r["converged"]

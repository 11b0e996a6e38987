"""The real ELF in simavr (firmware/harness/gw_sim.c: virtual PCA9685 at 0x40, UART capture):
the poses equal Python's expansion of the same plan, moves last their time step, the log, the PCA9685
set-up, the start signal, bus failures, millis() wrap-around and determinism."""
import json
from pathlib import Path

from fwhelpers import built_run, largest_step_deg, simulate, step_limit_deg

from gridwalk import firmware as fwmod
from gridwalk.motion import read_plan
from gridwalk.robot import plan_duration_s
from gridwalk.simcheck import check_against_plan, read_trace

SHORT = [{"primitive": "forward", "count": 1}, {"primitive": "turn_left", "count": 2},
         {"primitive": "reverse", "count": 1}, {"primitive": "turn_right", "count": 1}]
SOFT_START_MS = 1000  # four legs, 250 ms apart


def _sim_run(factory, tmp_path, plan=None, header=None, delay=700, send=True, extra=(), limit_ms=None):
    run = built_run(factory, plan=plan, header=header, delay=delay)
    profile = fwmod.load_run_profile(run)
    plan = read_plan(json.loads((run / "plan.json").read_text())["motion"])
    if limit_ms is None:
        limit_ms = 5000 + SOFT_START_MS + 1000 * plan_duration_s(profile, plan) * 1.05 + max(delay, 0)
    s, profile, plan = simulate(run, tmp_path / "sim", limit_ms, start=send, extra=extra)
    return run, s, profile, plan


def _assert_reproduces(s, profile, plan):
    c = check_against_plan(s, profile, plan)
    assert c["end"] == "done"
    assert c["poses"] == c["expected_poses"]
    assert c["max_count_diff"] <= 1
    assert c["max_time_diff_ms"] <= 3
    assert c["worst_move_time_error"] <= 0.05
    assert c["log_ends_done"] and not c["moved_after_done"]
    lines = [ln["text"] for ln in s["lines"]]
    assert lines == ["power-on", "ready"] + [f"step {i + 1}/{len(plan)} {st.primitive} x{st.count}"
                                             for i, st in enumerate(plan)] + ["done"]
    # No servo steps faster than the speed limit allows, soft start included (a channel switched on from
    # off is not a step: its position before was unknown).
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)
    return c


def test_paper_plan_in_simavr(tmp_path_factory, tmp_path, profile, paper_header):
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, header=paper_header, delay=3000)
    c = _assert_reproduces(s, profile, plan)
    print(f"largest servo step in the PWM trace: {largest_step_deg(s, profile):.2f} deg "
          f"(limit {step_limit_deg(profile):.2f} deg per {profile.gait.tick_ms} ms tick)")
    print(f"paper plan: {s['sim_ms'] / 1000:.1f} s simulated in {s['wall_s']:.1f} s "
          f"({s['speed_vs_real_time']:.1f}x real time), exact poses {100 * c['exact_fraction']:.2f}%")
    p = s["pca9685"]
    assert p["prescale"] == profile.pwm.prescale
    assert p["mode1"] & 0x20 and not p["mode1"] & 0x10  # auto-increment, awake
    assert p["prescale_ignored"] == 0 and p["nacks"] == 0 and p["prescale_writes"] == 1
    # one burst per pose, every burst the 12 channels at once (soft start: all off, then one leg at a time;
    # then the plan's stream)
    times, poses = read_trace(Path(s["trace"]))
    assert p["bursts"] == c["expected_poses"] + 5
    assert all(sum(v >= 0 for v in pose) == 12 for pose in poses)
    on = [sum(v > 0 for v in pose) for pose in poses[:5]]
    assert on == [0, 3, 6, 9, 12]
    assert all(245 <= b - a <= 256 for a, b in zip(times[1:5], times[2:5]))


def test_delay_start_and_neutral_wait(tmp_path_factory, tmp_path):
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, plan=SHORT, delay=700, send=False)
    _assert_reproduces(s, profile, plan)
    times, _ = read_trace(Path(s["trace"]))
    ready = s["lines"][1]["t_ms"]
    assert times[4] < ready  # standing in neutral (soft start done) before "ready"
    assert 700 <= times[5] - ready <= 720  # the plan's t = 0 comes after the configured delay


def test_serial_start_only(tmp_path_factory, tmp_path):
    """With -1 only "start" starts; one typed during the soft start waits for "ready"."""
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, plan=SHORT, delay=-1, send=True)
    _assert_reproduces(s, profile, plan)
    times, _ = read_trace(Path(s["trace"]))
    ready = s["lines"][1]["t_ms"]
    assert ready <= times[5] <= ready + 5


def test_no_start_signal_no_motion(tmp_path_factory, tmp_path):
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, plan=SHORT, delay=-1, send=False, limit_ms=3000)
    assert s["end"] == "time_limit"
    assert [ln["text"] for ln in s["lines"]] == ["power-on", "ready"]
    assert s["pca9685"]["bursts"] == 5  # only the soft start into the neutral stand


def test_millis_wraparound(tmp_path_factory, tmp_path):
    """millis() starts 2 s before its 32-bit wrap: the same poses at the same times."""
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, plan=SHORT,
                                     extra=["--millis-start", str(2**32 - 2000)])
    _assert_reproduces(s, profile, plan)


def test_missing_shield(tmp_path_factory, tmp_path):
    run, s, profile, plan = _sim_run(tmp_path_factory, tmp_path, plan=SHORT, extra=["--addr", "0x41"])
    lines = [ln["text"] for ln in s["lines"]]
    assert lines[0] == "power-on" and len(lines) == 2
    assert lines[1].startswith("error: pca9685 at 0x40: address not acknowledged (twsr 0x")
    assert lines[1].endswith("ALL_LED_OFF not acknowledged, stopped")
    assert s["pca9685"]["bursts"] == 0


def test_deterministic(tmp_path_factory, tmp_path):
    a = _sim_run(tmp_path_factory, tmp_path / "a", plan=SHORT)[1]
    b = _sim_run(tmp_path_factory, tmp_path / "b", plan=SHORT)[1]
    assert Path(a["trace"]).read_bytes() == Path(b["trace"]).read_bytes()
    assert Path(a["log"]).read_bytes() == Path(b["log"]).read_bytes()

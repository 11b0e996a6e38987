"""A robot that is safe to switch on, in simavr (the real ELF, a virtual PCA9685 that keeps its registers over
an MCU reset, Optiboot's MCUSR = 0 at every start): a reset is not a start, stop halts within a tick, a bus
that fails ends with every output off, the watchdog turns a hang into a reset that waits, the stop button,
and no servo ever steps faster than the speed limit. One short plan, built once per variant."""
import numpy as np
import pytest

from fwhelpers import built_run, largest_step_deg, simulate, step_limit_deg, trace_deg

from gridwalk.robot import DEFAULT_PROFILE

PLAN = [{"primitive": "forward", "count": 1}, {"primitive": "turn_left", "count": 1}]
START = 1000.0  # ms: soft start done, "start" typed earlier at 100 ms begins the plan here (about)
STOPPED = "stopped at step 1/2 call 1, 0/2 calls done"
WAITS = ["reset: not a power-on, waiting for start", "ready", "unfinished (resume or start) at step 1/2 call 1, "
         "0/2 calls done"]


def _run(factory, **kw):
    return built_run(factory, plan=PLAN, delay=-1, **kw)


def _lines(s):
    return [ln["text"] for ln in s["lines"]]


def _line_t(s, text):
    return next(ln["t_ms"] for ln in s["lines"] if ln["text"].startswith(text))


def _neutral_counts(profile):
    from gridwalk.robot.poses import neutral_deg
    from gridwalk.robot import servo_deg_to_counts

    return servo_deg_to_counts(profile, neutral_deg(profile))


def test_reset_mid_plan_stands_and_waits(tmp_path_factory, tmp_path):
    """Reset button / DTR / brown-out at 3 s into the plan (MCUSR reads 0, as after Optiboot): the robot reads
    the pose the PCA9685 still drives, ramps to neutral within the speed limit, and never walks on its own."""
    run = _run(tmp_path_factory)
    s, profile, plan = simulate(run, tmp_path, 9000, extra=["--reset-at", "4000"])
    lines = _lines(s)
    assert lines[:3] == ["power-on", "ready", "step 1/2 forward x1"]
    assert lines[3:] == WAITS
    assert [r["kind"] for r in s["reset_log"]] == ["reset"]
    p = s["pca9685"]
    assert p["prescale_writes"] == 1  # never put to sleep again: the PWM never stopped
    t, deg, on = trace_deg(s, profile)
    after = t > 4000
    assert on[after].all()  # no output switched off: the servos kept their pose
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)
    # Standing in neutral after the ramp, and nothing moves after "ready".
    ready = s["lines"][-2]["t_ms"]  # the "ready" after the reset
    assert (t <= ready + 1).all()
    last = np.round(deg[-1] * 450 / 180 + 150).astype(int)
    assert (last == _neutral_counts(profile)).all()
    # The ramp moved something (the reset came mid-stride).
    assert after.sum() >= 3


def test_start_after_reset_walks_from_step_1(tmp_path_factory, tmp_path):
    run = _run(tmp_path_factory)
    s, profile, plan = simulate(run, tmp_path, 20000, extra=["--reset-at", "4000"], send=["6000:start"])
    lines = _lines(s)
    assert lines[3:] == WAITS + ["step 1/2 forward x1", "step 2/2 turn_left x1", "done"]
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)


def test_power_cycle_is_a_power_on(tmp_path_factory, tmp_path):
    """Power lost and back: RAM and the PCA9685 start over, so it is a power-on: soft start again."""
    run = _run(tmp_path_factory)
    s, profile, plan = simulate(run, tmp_path, 6500, extra=["--power-cycle-at", "4000"])
    # a power-on, but a walk was cut (the link's progress in EEPROM): it waits for resume or start
    assert _lines(s)[3:] == ["power-on", "ready", WAITS[2]]
    assert s["pca9685"]["prescale_writes"] == 2
    t, deg, on = trace_deg(s, profile)
    after = t > 4000
    assert [int(n) for n in on[after].sum(axis=1)][:5] == [0, 3, 6, 9, 12]


def test_stop_mid_plan_holds_within_a_tick(tmp_path_factory, tmp_path):
    run = _run(tmp_path_factory)
    s, profile, plan = simulate(run, tmp_path, 9000, send=["3000:stop"])
    lines = _lines(s)
    assert lines == ["power-on", "ready", "step 1/2 forward x1", STOPPED]
    t, _, _ = trace_deg(s, profile)
    typed_end = 3000 + 0.1 * 5  # "stop\n" typed one byte per 100 us
    assert t[-1] <= typed_end + profile.gait.tick_ms + 2  # the tick under way at most, then nothing
    assert _line_t(s, "stopped") < typed_end + profile.gait.tick_ms + 5


def test_s_then_start_walks_from_step_1(tmp_path_factory, tmp_path):
    """"s" stops too; "start" ramps back to neutral within the speed limit and walks the plan from step 1.
    Garbage, NUL bytes and an overlong line before it change nothing."""
    run = _run(tmp_path_factory)
    junk = "x" * 80
    s, profile, plan = simulate(run, tmp_path, 20000,
                                send=["2500:s", f"3000:{junk}start", "3500:\x01\x7fwhat", "4000:start"])
    lines = _lines(s)
    # the overlong line and the one with control bytes are dropped whole
    assert lines == ["power-on", "ready", "step 1/2 forward x1", STOPPED, "step 1/2 forward x1",
                     "step 2/2 turn_left x1", "done"]
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)


@pytest.mark.parametrize("fail_for,recovers", [(2, True), (3, False)])
def test_bus_failure_retries_then_all_off(tmp_path_factory, tmp_path, fail_for, recovers):
    """The shield stops answering after 40 bursts, for `fail_for` transactions. Two failures are retried
    away (the plan goes on, pose for pose); three exhaust the tries: ALL_LED_OFF (which then gets through),
    an error line, and a safe halt."""
    run = _run(tmp_path_factory)
    limit = 16000 if recovers else 6000
    s, profile, plan = simulate(run, tmp_path, limit, extra=["--fail-after", "40", "--fail-for", str(fail_for)])
    p = s["pca9685"]
    lines = _lines(s)
    assert p["fail_transactions"] == fail_for
    if recovers:
        assert lines[-1] == "done" and p["all_led_off_writes"] == 0
        from gridwalk.simcheck import check_against_plan

        c = check_against_plan(s, profile, plan)
        assert c["poses"] == c["expected_poses"] and c["max_count_diff"] <= 1
    else:
        assert s["end"] == "done"  # halted: sleeping with interrupts off
        assert lines[-1].startswith("error: pca9685 at 0x40: address not acknowledged")
        assert lines[-1].endswith("; servos off (ALL_LED_OFF), stopped")
        assert p["all_led_off_writes"] == 1
        t, _, on = trace_deg(s, profile)
        assert not on[-1].any()  # the last thing the outputs did: all off


def test_bus_down_for_good_tries_all_off_and_drives_oe(tmp_path_factory, tmp_path):
    """A profile whose shield wires /OE to D7: OE low once the servos hold a safe pose; the bus dies for good:
    3 tries of the pose, 5 of ALL_LED_OFF (all refused), OE high, error, halt."""
    toml = DEFAULT_PROFILE.read_text() + "\n[board]\noe_pin = 7\n"
    run = _run(tmp_path_factory, profile_toml=toml)
    s, profile, plan = simulate(run, tmp_path, 6000, extra=["--fail-after", "40", "--watch-pin", "7"])
    p = s["pca9685"]
    assert p["fail_transactions"] == 3 + 5 and p["all_led_off_writes"] == 0
    assert _lines(s)[-1].endswith("ALL_LED_OFF not acknowledged, OE high, stopped")
    levels = [c["level"] for c in s["pin_changes"]]
    assert levels[-2:] == [0, 1]  # driven low when standing, high at the failure
    assert s["pin_changes"][-1]["t_ms"] > START


def test_stop_button(tmp_path_factory, tmp_path):
    """A push button from D2 to GND (profile [board] stop_button_pin = 2): a 3 ms bounce is ignored, a 50 ms
    press stops the robot like "stop"."""
    toml = DEFAULT_PROFILE.read_text() + "\n[board]\nstop_button_pin = 2\n"
    run = _run(tmp_path_factory, profile_toml=toml)
    s, profile, plan = simulate(run, tmp_path, 7000, extra=["--pin-low", "2500:2:3", "--pin-low", "4000:2:50"])
    assert _lines(s) == ["power-on", "ready", "step 1/2 forward x1", STOPPED]
    t, _, _ = trace_deg(s, profile)
    assert 4000 < t[-1] <= 4000 + 10 + profile.gait.tick_ms + 2


def test_watchdog_turns_a_hang_into_a_reset_that_waits(tmp_path_factory, tmp_path):
    """A test build (-DGW_TEST_HANG) hangs when step 2 begins: the watchdog (500 ms) resets the MCU, which then
    stands and waits (the link's progress says where: the first call was done)."""
    run = _run(tmp_path_factory, extra_defs="-DGW_TEST_HANG")
    s, profile, plan = simulate(run, tmp_path, 12000)
    assert [r["kind"] for r in s["reset_log"]] == ["watchdog"]
    lines = _lines(s)
    assert lines[:3] == ["power-on", "ready", "step 1/2 forward x1"]  # it hangs as step 2 begins
    assert lines[3:] == WAITS[:2] + ["unfinished (resume or start) at step 2/2 call 1, 1/2 calls done"]
    hang = _line_t(s, "reset") - s["reset_log"][0]["t_ms"]
    assert 0 <= hang < 50
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)


def test_reset_while_waiting_after_a_stop_still_waits(tmp_path_factory, tmp_path):
    run = _run(tmp_path_factory)
    s, profile, plan = simulate(run, tmp_path, 8000, send=["2500:stop"], extra=["--reset-at", "4000"])
    assert _lines(s) == ["power-on", "ready", "step 1/2 forward x1", STOPPED] + WAITS
    assert largest_step_deg(s, profile) <= step_limit_deg(profile)

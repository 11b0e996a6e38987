"""The real ELF in simavr (firmware/harness/gw_sim.c: virtual PCA9685 at 0x40, UART capture):
the poses equal Python's expansion of the same plan, moves last their time step, the log, the PCA9685
set-up, the start signal, bus failures, millis() wrap-around and determinism."""
import json
from pathlib import Path

from fwhelpers import make_run

from gridwalk import firmware as fwmod
from gridwalk.motion import read_plan
from gridwalk.simcheck import check_against_plan, read_trace

SHORT = [{"primitive": "forward", "count": 1}, {"primitive": "turn_left", "count": 2},
         {"primitive": "reverse", "count": 1}, {"primitive": "turn_right", "count": 1}]


def _sim_run(tmp_path, plan=None, header=None, delay=3000, send=True, extra=(), limit_ms=None):
    run = make_run(tmp_path / "run", plan=plan, header=header)
    fwmod.build(str(run), start_delay_ms=delay, quiet=True)
    from gridwalk.robot import load_profile, plan_duration_s
    profile = load_profile(fwmod.run_profile(run))
    plan = read_plan(json.loads((run / "plan.json").read_text())["motion"])
    if limit_ms is None:
        limit_ms = 20000 + 1000 * plan_duration_s(profile, plan) * 1.1 + max(delay, 0)
    s = fwmod.simulate(run / "firmware" / "gridwalk.elf", run / "firmware" / "sim", limit_ms,
                       send_start_ms=fwmod.SIM_START_MS if send else None, extra=list(extra),
                       build_dir=run / "firmware" / "build")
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
    assert lines == ["ready"] + [f"step {i + 1}/{len(plan)} {st.primitive} x{st.count}"
                                 for i, st in enumerate(plan)] + ["done"]
    return c


def test_paper_plan_in_simavr(tmp_path, profile, paper_header):
    run, s, profile, plan = _sim_run(tmp_path, header=paper_header)
    c = _assert_reproduces(s, profile, plan)
    print(f"paper plan: {s['sim_ms'] / 1000:.1f} s simulated in {s['wall_s']:.1f} s "
          f"({s['speed_vs_real_time']:.1f}x real time), exact poses {100 * c['exact_fraction']:.2f}%")
    p = s["pca9685"]
    assert p["prescale"] == profile.pwm.prescale
    assert p["mode1"] & 0x20 and not p["mode1"] & 0x10  # auto-increment, awake
    assert p["prescale_ignored"] == 0 and p["nacks"] == 0
    # one burst per pose, every burst the 12 channels at once (power-up neutral + the plan's stream)
    times, poses = read_trace(Path(s["trace"]))
    assert p["bursts"] == c["expected_poses"] + 1
    assert all(sum(v >= 0 for v in pose) == 12 for pose in poses)


def test_delay_start_and_neutral_wait(tmp_path):
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, delay=700, send=False)
    _assert_reproduces(s, profile, plan)
    times, _ = read_trace(Path(s["trace"]))
    ready = s["lines"][0]["t_ms"]
    assert times[0] < ready  # neutral written before "ready"
    assert 700 <= times[1] - times[0] <= 720  # the plan's t = 0 comes after the configured delay


def test_serial_start_only(tmp_path):
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, delay=-1, send=True)
    _assert_reproduces(s, profile, plan)
    times, _ = read_trace(Path(s["trace"]))
    assert fwmod.SIM_START_MS <= times[1] <= fwmod.SIM_START_MS + 5


def test_no_start_signal_no_motion(tmp_path):
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, delay=-1, send=False, limit_ms=3000)
    assert s["end"] == "time_limit"
    assert [ln["text"] for ln in s["lines"]] == ["ready"]
    assert s["pca9685"]["bursts"] == 1  # only the neutral stand


def test_millis_wraparound(tmp_path):
    """millis() starts 2 s before its 32-bit wrap: the same poses at the same times."""
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, extra=["--millis-start", str(2**32 - 2000)])
    _assert_reproduces(s, profile, plan)


def test_bus_failure_stops_and_reports(tmp_path):
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, extra=["--fail-after", "40"])
    lines = [ln["text"] for ln in s["lines"]]
    assert s["end"] == "done"  # halted: sleeping with interrupts off
    assert lines[-1].startswith("error: pca9685 at 0x40") and "stopped" in lines[-1]
    assert "done" not in lines
    assert s["pca9685"]["bursts"] == 40 and s["pca9685"]["nacks"] >= 1


def test_missing_shield(tmp_path):
    run, s, profile, plan = _sim_run(tmp_path, plan=SHORT, extra=["--addr", "0x41"])
    lines = [ln["text"] for ln in s["lines"]]
    assert len(lines) == 1 and lines[0].startswith("error: pca9685 at 0x40: address not acknowledged (twsr 0x")
    assert s["pca9685"]["bursts"] == 0


def test_deterministic(tmp_path):
    a = _sim_run(tmp_path / "a", plan=SHORT)[1]
    b = _sim_run(tmp_path / "b", plan=SHORT)[1]
    assert Path(a["trace"]).read_bytes() == Path(b["trace"]).read_bytes()
    assert Path(a["log"]).read_bytes() == Path(b["log"]).read_bytes()

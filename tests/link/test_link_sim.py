"""The link end to end with the real firmware in simavr: the paper plan streamed into the virtual robot over
a pty walks exactly the poses of the compiled-in plan; refused plans keep the old one; the EEPROM plan
survives a reset and `resume` runs each remaining call once; line-mode commands move the robot; and 50
fault-injected streams (drops, bit flips, duplicates, delays, reordering, cut links) skip or double no call."""
import json
import random
import struct
from pathlib import Path

import pytest
from linkhelpers import build_elf, fast_profile, fast_profile_toml, fwmod, paper_dir, paper_header, plan_from_header  # noqa: F401

from gridwalk.cli import main
from gridwalk.link import proto
from gridwalk.link.client import Link, NackError
from gridwalk.link.proxy import Faults
from gridwalk.link.soak import calls_in_trace, expected_calls, run_trial
from gridwalk.link.tables import tables_hash
from gridwalk.link.virtual import VirtualRobot
from gridwalk.robot import gait_duration_s

ONE = [{"primitive": "turn_right", "count": 1}]


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    d = tmp_path_factory.mktemp("fast")
    toml = fast_profile_toml(d / "fast.toml")
    prof = fast_profile(d)
    elf = build_elf(d / "fw", prof, plan=ONE)  # compiled-in: one turn; everything else comes over the link
    harness = fwmod.harness(d / "harness")
    return {"dir": d, "toml": toml, "profile": prof, "elf": elf, "harness": harness, "hash": tables_hash(prof)}


def _run_folder(path: Path, plan, toml: Path) -> Path:
    path.mkdir(parents=True)
    (path / "plan.json").write_text(json.dumps({"motion": plan}))
    (path / "config.toml").write_text(f'profile = "{toml}"\n')
    return path


def test_stream_paper_plan_into_virtual_robot(fast, tmp_path, capsys, paper_header):
    plan = plan_from_header(paper_header)
    run = _run_folder(tmp_path / "run", plan, fast["toml"])
    vr = VirtualRobot(fast["elf"], tmp_path / "vr", fast["harness"]).start()
    try:
        assert main(["stream", str(run), "--port", vr.port, "--ack-timeout", "0.3"]) == 0
        out = capsys.readouterr().out
        assert "uploaded" in out and "first step" in out
        assert main(["robot", "status", "--port", vr.port]) == 0
        st = capsys.readouterr().out
        assert "plan: eeprom" in st and "state: done" in st and "95/95 calls done" in st
    finally:
        s = vr.stop()
    # every pose after the power-up neutral is the compiled-in plan's (plan_poses), in order
    s["trace"] = str(tmp_path / "vr" / "trace.csv")
    from gridwalk.motion import MotionStep
    from gridwalk.simcheck import check_against_plan

    c = check_against_plan(s, fast["profile"], [MotionStep(st["primitive"], st["count"], 0, "") for st in plan])
    assert c["poses"] == c["expected_poses"] and c["max_count_diff"] <= 1
    assert c["worst_move_time_error"] <= 0.1  # 20 ms moves against the 1-2 ms steps of millis()
    assert calls_in_trace(Path(s["trace"]), fast["profile"]) == expected_calls(plan)


def test_refused_plans_keep_the_old_one(fast, tmp_path):
    vr = VirtualRobot(fast["elf"], tmp_path / "vr", fast["harness"]).start()
    try:
        link = Link(vr.port, ack_timeout=0.3)
        link.connect()
        a = proto.plan_words([{"primitive": "forward", "count": 1}, {"primitive": "reverse", "count": 2}])
        st = link.upload(a, 7, fast["hash"])
        assert (st.source, st.plan_crc, st.plan_id) == (proto.Source.EEPROM, proto.plan_crc(a), 7)
        b = proto.plan_words([{"primitive": "turn_left", "count": 3}])
        with pytest.raises(NackError) as e:  # a plan for other robot tables
            link.upload(b, 8, fast["hash"] ^ 1)
        assert e.value.reason == proto.Nack.PROFILE
        with pytest.raises(NackError) as e:  # more steps than the EEPROM holds
            link.upload([1] * (proto.EEPROM.max_steps + 1), 9, fast["hash"])
        assert e.value.reason == proto.Nack.TOO_LONG
        link.request(proto.T.PLAN_BEGIN, proto.PLAN_BEGIN.pack(10, len(b), proto.plan_crc(b) ^ 0x55, fast["hash"]))
        link.request(proto.T.PLAN_CHUNK, struct.pack("<HH", 0, *b))
        with pytest.raises(NackError) as e:  # steps that do not match the plan's CRC
            link.request(proto.T.PLAN_END)
        assert e.value.reason == proto.Nack.PLAN_CRC
        with pytest.raises(NackError) as e:  # run a plan the robot does not hold
            link.request(proto.T.RUN, proto.RUN_ARGS.pack(proto.plan_crc(b), 5))
        assert e.value.reason == proto.Nack.WRONG_PLAN
        st = link.status()
        assert (st.plan_crc, st.plan_id, st.state) == (proto.plan_crc(a), 7, proto.State.IDLE)
        link.close()
    finally:
        vr.stop()


def test_eeprom_plan_survives_reset_and_resume_runs_each_call_once(fast, tmp_path):
    plan = [{"primitive": "forward", "count": 2}, {"primitive": "turn_left", "count": 2},
            {"primitive": "reverse", "count": 1}]
    words = proto.plan_words(plan)
    out = tmp_path / "sim"
    out.mkdir()
    (out / "eeprom.bin").write_bytes(proto.eeprom_image(words, 0x77))  # the robot received it earlier
    p = fast["profile"]
    # after the 1 s soft start (four legs, 250 ms apart) the compiled-in start begins the plan
    t_reset = 1000 + 100 + 1000 * (2 * gait_duration_s(p, "forward") + 0.5 * gait_duration_s(p, "turn_left"))
    s = fwmod.simulate(fast["elf"], out, 60000, send_start_ms=100,
                       extra=["--eeprom", str(out / "eeprom.bin"), "--reset-at", f"{t_reset:.0f}",
                              "--send", f"{t_reset + 300:.0f}:status", "--send", f"{t_reset + 400:.0f}:resume"],
                       build_dir=fast["dir"] / "harness")
    lines = [ln["text"] for ln in s["lines"]]
    crc = f"{proto.plan_crc(words):X}"
    assert s["end"] == "done" and s["resets"] == 1
    assert lines.count("ready") == 2 and lines[0] == "power-on"
    after = lines[lines.index("reset: not a power-on, waiting for start") + 1:]
    assert after[1].startswith("unfinished (resume or start) at step 2/3 call 1, 2/5 calls done"), after
    assert after[2] == f"status: unfinished, plan eeprom crc {crc}, 3 steps, 2/5 calls done"
    assert after[3:] == ["step 2/3 turn_left x2", "step 3/3 reverse x1", "done"]
    # the turn cut by the reset is unfinished: it runs again from its start; no call is skipped or doubled
    assert calls_in_trace(Path(s["trace"]), p) == expected_calls(plan)


def test_line_mode_moves_the_robot(fast, tmp_path):
    out = tmp_path / "sim"
    s = fwmod.simulate(fast["elf"], out, 60000, send_start_ms=None,
                       extra=["--send", "50:help", "--send", "60:f 0", "--send", "70:jump", "--send", "100:f 1",
                              "--send", "1800:l 2", "--send", "3600:b 1", "--end-on-line", "done b 1"],
                       build_dir=fast["dir"] / "harness")
    lines = [ln["text"] for ln in s["lines"]]
    assert lines[0] == "power-on"  # and the soft start: the commands typed meanwhile wait for the session
    lines = lines[1:]
    assert lines[1].startswith("help: status | start | stop")
    assert lines[2] == f"error: f wants a call count 1..{proto.MAX_COUNT}"
    assert lines[3] == "error: unknown command 'jump' (help lists the commands)"
    assert lines[4:] == ["ok f 1", "done f 1", "ok l 2", "done l 2", "ok b 1", "done b 1"]
    assert calls_in_trace(Path(s["trace"]), fast["profile"]) == ["forward", "turn_left", "turn_left", "reverse"]


FAULTS = Faults(drop=0.004, corrupt=0.004, duplicate=0.004, reorder=0.004, delay=0.004, delay_ms=(5, 80),
                cut_every_s=3.0, cut_s=(0.1, 0.5))


def test_fifty_fault_injected_streams(fast, tmp_path):
    trials = [run_trial(fast["elf"], fast["harness"], tmp_path / f"t{i}", fast["profile"], fast["hash"], 1000 + i,
                        FAULTS, give_up_after=3.0, max_steps=2, max_count=1) for i in range(50)]
    bad = [t for t in trials if t.verdict in ("doubled", "skipped")]
    assert not bad, bad
    for t in trials:
        if t.outcome == "completed":
            assert t.verdict == "ok", t
        else:  # a clear error, and the robot holds a state to resume from (or finished on its own)
            assert t.error and t.final_state in ("done", "unfinished", "paused", "stopped", "idle"), t
    done = sum(t.outcome == "completed" for t in trials)
    print(f"link: {len(trials)} runs, {done} completed, {len(trials) - done} stopped with an error, 0 skipped, "
          f"0 doubled; resent {sum(t.resent for t in trials)}, reconnects {sum(t.reconnects for t in trials)}")
    assert done >= 40  # the faults are survivable: most streams finish

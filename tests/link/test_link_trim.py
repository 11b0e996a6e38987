"""Servo trims on the robot: the firmware's one-servo jog (`j SERVO DEG`) in simavr with the real ELF of
`gridwalk calibrate neutral` (the shipped profile: the real 420 deg/s speed limit), and `gridwalk robot trim`
end to end on the virtual robot's pty, down to firmware built from the new profile standing in the trimmed
neutral."""
import csv
import io
import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from linkhelpers import fwmod  # noqa: F401  (the toolchain check and sys.path of the firmware helpers)

from gridwalk.cli import main
from gridwalk.link.trim import trimmed_profile_text
from gridwalk.link.virtual import VirtualRobot
from gridwalk.robot import DEFAULT_PROFILE, load_profile
from gridwalk.robot.kinematics import servo_deg_to_counts
from gridwalk.robot.profile import SERVO_NAMES

PROFILE = load_profile(DEFAULT_PROFILE)
LIMIT = PROFILE.servos.speed_limit_deg_s  # 420 deg/s
COUNTS_PER_DEG = (PROFILE.pwm.count_180deg - PROFILE.pwm.count_0deg) / 180.0
NEUTRAL = servo_deg_to_counts(PROFILE, [n + t for n, t in zip(PROFILE.servos.neutral_deg, PROFILE.servos.trim_deg)])


@pytest.fixture(scope="module")
def neutral(tmp_path_factory):
    """`gridwalk calibrate neutral` of the shipped profile, built: the firmware a user trims with."""
    from linkhelpers import _require_toolchain

    _require_toolchain()
    d = tmp_path_factory.mktemp("trim")
    assert main(["calibrate", "neutral", "--out", str(d / "run")]) == 0
    return d / "run" / "firmware" / "gridwalk.elf"


def _sim(elf: Path, out: Path, sends: list[str], limit_ms: float, extra=()) -> dict:
    s = fwmod.simulate(elf, out, limit_ms, send_start_ms=None,
                       extra=[a for x in sends for a in ("--send", x)] + ["--end-on-line", "(never)", *extra])
    s["said"] = [(ln["t_ms"], ln["text"]) for ln in s["lines"]]
    return s


def _poses(trace: Path, profile=PROFILE) -> tuple[np.ndarray, np.ndarray]:
    """(t_ms, counts (n, 12) in joint order) of every complete burst of the PWM trace."""
    slot = {ch: j for j, ch in enumerate(profile.servos.channel)}
    bursts: dict[int, tuple[float, dict]] = {}
    with open(trace) as fh:
        for r in csv.DictReader(fh):
            ch = int(r["channel"])
            if ch in slot:
                bursts.setdefault(int(r["burst"]), (float(r["t_ms"]), {}))[1][slot[ch]] = int(r["counts"])
    rows = [(t, [c[j] for j in range(12)]) for _, (t, c) in sorted(bursts.items()) if len(c) == 12]
    return np.array([t for t, _ in rows]), np.array([c for _, c in rows], dtype=np.int64)


def _at(t, counts, when):
    """The pose held at time `when` (the last burst before it)."""
    return counts[np.searchsorted(t, when) - 1]


def _lines(s, prefix=""):
    return [txt for _, txt in s["said"] if txt.startswith(prefix)]


def test_jog_moves_one_servo_within_the_speed_limit_and_stop_returns_to_neutral(neutral, tmp_path):
    j = 4  # LR.beta, sign -1: the jog is in servo degrees, as the trim
    s = _sim(neutral, tmp_path / "sim", ["2000:j LR.beta -20", "2500:j 0 +3.5", "3000:j", "3500:stop",
                                         "4000:j 11 1.5", "4010:j 11 2", "4500:j 11 0", "5000:j 7 -12",
                                         "5005:s"], 6000)
    t, c = _poses(Path(s["trace"]))
    said = _lines(s, "jog")
    zero = ["0.0"] * 12
    assert said[0] == "jog LR.beta -20.0: offsets " + " ".join(zero[:4] + ["-20.0"] + zero[5:])
    assert said[1] == "jog LF.alpha +3.5: offsets +3.5 0.0 0.0 0.0 -20.0" + " 0.0" * 7
    assert said[2] == "jog: offsets +3.5 0.0 0.0 0.0 -20.0" + " 0.0" * 7
    assert (_at(t, c, 1999) == NEUTRAL).all()
    # the jog: that servo alone, by exactly the offset, never faster than the servo speed limit
    want = NEUTRAL.copy()
    want[j] = servo_deg_to_counts(PROFILE, PROFILE.servos.neutral_deg[j] - 20.0)
    assert (_at(t, c, 2499) == want).all() and want[j] == NEUTRAL[j] - 50
    move = (t > 2000) & (t < 2499)
    dt = np.diff(np.concatenate([[2000.0], t[move]]))
    step = np.abs(np.diff(np.concatenate([[NEUTRAL[j]], c[move, j]]))) / COUNTS_PER_DEG
    speed = step / (dt / 1000.0)
    assert len(step) == 3 and step.max() <= LIMIT * 0.020 + 1 / COUNTS_PER_DEG  # 8.4 deg per 20 ms tick
    assert (np.diff(t[move]) >= 19.0).all() and speed[1:].max() <= LIMIT * 1.05
    others = np.delete(c[move], j, axis=1)
    assert (others == np.delete(NEUTRAL, j)).all()
    # LF.alpha +3.5 deg = 8.75 counts -> 9; then `stop` walks back to plain neutral
    want[0] = NEUTRAL[0] + 9
    assert (_at(t, c, 3499) == want).all()
    assert "ok stop: back to neutral" in _lines(s, "ok stop")
    assert (_at(t, c, 3999) == NEUTRAL).all()
    # a jog changed while it moves ends at the last offset; `j 11 0` takes it back
    assert (_at(t, c, 4499)[11] == servo_deg_to_counts(PROFILE, 90.0 + 2.0))
    assert (_at(t, c, 4999) == NEUTRAL).all()
    # `s` in the middle of a jog: the jog stops at once, then goes back to neutral
    assert "stopped jog: back to neutral" in _lines(s, "stopped")
    assert (c[t > 5000] == NEUTRAL).all()  # stopped before its first tick: RF.beta never left neutral
    print(f"jog speed: {speed[1:].max():.0f} deg/s at most (limit {LIMIT:g}), {step.max():.2f} deg per tick")


def test_jog_refusals_walking_range_names_and_a_reset_drops_the_jog(neutral, tmp_path):
    s = _sim(neutral, tmp_path / "sim", ["2000:j RR.gamma 20.5", "2050:j rr.gamma -20", "2100:j 12 1",
                                         "2150:j LF.knee 1", "2200:j 0 1.25", "2250:j 0", "2300:f 1",
                                         "3000:j 1 2", "3100:s", "3600:j 2 -7.5"],
             6000, extra=["--reset-at", "4000", "--send", "5000:j"])
    said = [txt for _, txt in s["said"] if txt.startswith(("jog", "error", "ok", "stopped", "ready", "reset"))]
    usage = "error: j wants SERVO DEG (0..11 or LF.alpha.., -2.5)"
    assert said[:2] == ["ready", "error: jog RR.gamma: -20.0..+20.0 (trim range)"]
    assert said[2].startswith("jog RR.gamma -20.0: offsets")  # names in any case, the range's end included
    assert said[3:7] == [usage, usage, usage, usage]
    assert said[7] == "ok f 1"
    assert said[8] == "error: busy (walking: stop first)"  # no jog while it walks
    assert said[9].startswith("stopped f after 0/1")
    assert said[10] == "jog LF.gamma -7.5: offsets" + " 0.0" * 2 + " -7.5" + " 0.0" * 9
    assert said[11:] == ["reset: not a power-on, waiting for start", "ready", "jog: offsets" + " 0.0" * 12]
    t, c = _poses(Path(s["trace"]))
    assert _at(t, c, 3999)[2] == servo_deg_to_counts(PROFILE, 90.0 - 7.5)
    assert (_at(t, c, 5999) == NEUTRAL).all()  # after the reset: plain neutral, the jog is gone


def _vr(elf: Path, out: Path) -> VirtualRobot:
    return VirtualRobot(elf, out, fwmod.harness()).start()


def test_robot_trim_writes_the_profile_and_its_firmware_stands_trimmed(neutral, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    vr = _vr(neutral, tmp_path / "vr")
    try:
        assert main(["robot", "trim", "--port", vr.port, "--out", "new.toml", "--set", "LF.alpha=+3.5",
                     "--set", "rr.beta=-2", "--set", "5=0.3"]) == 0
        out = capsys.readouterr().out
        assert "LF.alpha (joint 0, channel 0): offset +3.5 deg, trim 0.0 -> +3.5" in out and "wrote new.toml" in out
        # a script on stdin: the same commands as at the prompt, ending in accept
        monkeypatch.setattr(sys, "stdin", io.StringIO("RF.gamma\n+++\n-\nshow\n3 -1.5\naccept\n"))
        assert main(["robot", "trim", "--port", vr.port, "--out", "script.toml"]) == 0
        out = capsys.readouterr().out
        assert "RF.gamma (joint 8, channel 8): offset +1.0 deg" in out and "wrote script.toml" in out
        # refused: out of range (the robot goes back to neutral, nothing written), no accept, wrong firmware
        monkeypatch.setattr(sys, "stdin", io.StringIO("LF.beta 5\nLF.beta 21\naccept\n"))
        assert main(["robot", "trim", "--port", vr.port, "--out", "bad.toml"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: 'LF.beta 21': LF.beta +21.0: the trim would be +21.0 deg, outside") \
            and err.count("\n") == 1
        monkeypatch.setattr(sys, "stdin", io.StringIO("LF.beta 5\n"))
        assert main(["robot", "trim", "--port", vr.port, "--out", "bad.toml"]) == 2
        assert "ended without `accept`" in capsys.readouterr().err
        assert main(["robot", "trim", "--port", vr.port, "--profile", "new.toml", "--out", "bad.toml"]) == 2
        assert "other robot tables" in capsys.readouterr().err
        assert not Path("bad.toml").exists()
        # the line mode's jog through `robot do` too (its answer ends the command)
        assert main(["robot", "do", "j RR.alpha 1", "--port", vr.port, "--timeout", "5"]) == 0
        assert capsys.readouterr().out.startswith("jog RR.alpha +1.0: offsets")
        from gridwalk.link.client import Link  # a STOP frame cancels the jog as the line's `stop` does
        from gridwalk.link.proto import State, T

        link = Link(vr.port, ack_timeout=0.5)
        try:
            link.connect()
            link.request(T.STOP)
            link.pump(0.3)
            assert link.status().state != State.MOVING
        finally:
            link.close()
    finally:
        vr.stop()
    log = (tmp_path / "vr" / "serial.log").read_bytes().decode("ascii", "replace")
    assert log.count("ok stop: back to neutral") + log.count("stopped jog") >= 3  # each refusal
    t, c = _poses(tmp_path / "vr" / "trace.csv")
    assert (c[-1] == NEUTRAL).all()

    new = load_profile("new.toml")
    trims = [3.5, 0, 0, 0, 0, 0.3, 0, 0, 0, 0, -2.0, 0]
    assert list(new.servos.trim_deg) == trims
    assert new.trim_range_deg == (-20.0, 20.0)
    src = new.about("servos.trim_deg").source
    assert src.startswith("measured with gridwalk robot trim on ") and "LF.alpha +3.5" in src
    text = Path("new.toml").read_text()
    assert text.startswith("# gridwalk calibrated profile: paper_quadruped.toml trimmed on ")
    assert "# Per-servo zero correction, added to every commanded angle." in text  # comments kept
    scripted = load_profile("script.toml").servos.trim_deg
    assert scripted[8] == 1.0 and scripted[3] == -1.5 and sum(map(abs, scripted)) == 2.5

    # firmware built from the new profile stands in the trimmed neutral: its PWM counts moved by the trims
    assert main(["calibrate", "neutral", "--profile", "new.toml", "--out", "run2"]) == 0
    s = _sim(Path("run2/firmware/gridwalk.elf"), tmp_path / "sim2", [], 2500)
    t2, c2 = _poses(Path(s["trace"]))
    want = servo_deg_to_counts(PROFILE, [90.0 + x for x in trims])
    assert (c2[-1] == want).all() and (want - NEUTRAL).tolist() == [9, 0, 0, 0, 0, 1, 0, 0, 0, 0, -5, 0]
    # and it is the pose the jog showed on the old firmware
    jogged = c[(c != NEUTRAL).any(axis=1)]
    assert any((row == want).all() for row in jogged)


@pytest.mark.parametrize("args, msg", [
    (["--set", "LF.knee=1"], "no servo 'LF.knee'"),
    (["--set", "LF.alpha=25"], "outside the profile's range -20..20"),
    (["--set", "LF.alpha=nan"], "is not a number"),
    (["--set", "LF.alpha"], "want SERVO=DEG"),
    (["--set", "0=1", "--set", "LF.alpha=2"], "LF.alpha is set twice"),
    (["--step", "0"], "--step"),
    (["--out", str(DEFAULT_PROFILE)], "is the input profile"),
    (["--out", "mine.toml"], "was not written by gridwalk"),
    (["--profile", "nope.toml"], "nope.toml"),
    ([], "no such serial port"),
])
def test_bad_trim_input_is_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys, args, msg):
    monkeypatch.chdir(tmp_path)
    Path("mine.toml").write_text("# my notes\n")
    argv = ["robot", "trim", "--port", str(tmp_path / "no-port"), *args]
    if "--out" not in args:
        argv += ["--out", "new.toml"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and msg in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]
    assert Path("mine.toml").read_text() == "# my notes\n"


def test_trimmed_text_keeps_other_layouts():
    """A profile written by gridwalk's own serialiser (no comments, inline tables) is trimmed just as well."""
    from gridwalk.robot.profile import parse_profile, profile_toml

    doc = tomllib.loads(Path(DEFAULT_PROFILE).read_text())
    text = profile_toml(doc)
    trims = [0.0] * 12
    trims[6] = -4.5
    new = trimmed_profile_text(text, trims, {6: -4.5}, "p.toml", "2026-12-15")
    back = tomllib.loads(new)
    assert back["servos"]["trim_deg"]["value"] == trims and back["servos"]["trim_deg"]["range"] == [-20.0, 20.0]
    assert {k: v for k, v in back.items() if k != "servos"} == {k: v for k, v in doc.items() if k != "servos"}
    assert parse_profile(back).servos.trim_deg[6] == -4.5
    assert SERVO_NAMES[6] == "RF.alpha" and "RF.alpha -4.5" in back["servos"]["trim_deg"]["source"]
    assert json.dumps(back)  # plain data


def test_a_trim_drops_the_calibration_runs_walked_with_the_old_trims(tmp_path, capsys):
    """`calibrate fit` draws its next update through [calibration]'s recorded runs; runs walked with other trims
    say nothing about the re-trimmed robot, so a trim that moves a servo drops them (layout kept) and one that
    moves none keeps them."""
    cal = tmp_path / "cal.toml"
    assert main(["calibrate", "fit", "--forward-cm", "46", "--forward-calls", "10", "--left-deg", "280",
                 "--left-calls", "10", "--right-deg", "290", "--right-calls", "10", "--forward-yaw-deg", "8",
                 "--gait-set", "fast", "--date", "2026-12-15", "--out", str(cal)]) == 0
    capsys.readouterr()
    text = cal.read_text()
    before = tomllib.loads(text)
    assert {"forward_yaw_runs", "turn_angle_runs"} <= set(before["calibration"])
    trims = list(PROFILE.servos.trim_deg)
    trims[0] += 2.0
    new = trimmed_profile_text(text, trims, {0: 2.0}, "cal.toml", "2026-12-16")
    back = tomllib.loads(new)
    assert "forward_yaw_runs" not in back["calibration"] and "turn_angle_runs" not in back["calibration"]
    assert {k: v for k, v in back["calibration"].items()} == {
        k: v for k, v in before["calibration"].items() if k not in ("forward_yaw_runs", "turn_angle_runs")}
    assert back["gait"] == before["gait"]  # the corrections stay: the next fit starts from them
    from gridwalk.calibrate.fit import MARK

    def comments(t):
        return [ln for ln in t.split("\n") if ln.lstrip().startswith("#") and not ln.startswith(MARK)]

    assert comments(new) == comments(text) and comments(text)  # the layout is kept, not re-serialised
    assert new.count("\n") == text.count("\n") - 2 + 1  # two record lines out, one mark line in
    same = trimmed_profile_text(text, list(PROFILE.servos.trim_deg), {}, "cal.toml", "2026-12-16")
    assert tomllib.loads(same)["calibration"] == before["calibration"]


def test_jog_limits_on_the_host(tmp_path):
    """gw_jog_limit, the C the UNO runs, on the host: the trim range refuses, the servo limits clamp."""
    import subprocess

    from linkhelpers import FW, _require_toolchain, header_for

    from gridwalk.export.robot_tables import export
    from gridwalk.robot.profile import profile_toml, read_profile, set_value

    _require_toolchain()
    doc = tomllib.loads(Path(DEFAULT_PROFILE).read_text())
    trims = [15.0, -2.0] + [0.0] * 10
    lo = [10.0, 85.0] + [10.0] * 10
    hi = [170.0, 170.0, 95.05] + [170.0] * 9
    for key, v in (("trim_deg", trims), ("min_deg", lo), ("max_deg", hi)):
        doc = set_value(doc, f"servos.{key}", v)
    (tmp_path / "p.toml").write_text(profile_toml(doc))
    prof = read_profile(tmp_path / "p.toml")  # the schema only: these limits leave no gait reachable
    export(prof, tmp_path / "profile", golden=False)
    (tmp_path / "plan").mkdir()
    (tmp_path / "plan" / "dataArray.h").write_text(header_for([{"primitive": "forward", "count": 1}]))
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), f"BUILD={tmp_path / 'b'}",
                        f"PLAN_DIR={tmp_path / 'plan'}", f"PROFILE_DIR={tmp_path / 'profile'}", "host"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]

    def jog(j, tenths):
        out = subprocess.run([str(tmp_path / "b" / "host" / "gw_host"), "jog", str(j), str(tenths)],
                             capture_output=True, text=True, check=True).stdout.split()
        assert out[4] == "allowed" and out[7] == "counts"
        return out[1], int(out[2]), out[3], (int(out[5]), int(out[6])), [int(v) for v in out[8:]]

    rest = [n + t for n, t in zip(prof.servos.neutral_deg, trims)]

    def counts(j, deg):
        d = list(rest)
        d[j] += deg
        return servo_deg_to_counts(prof, d).tolist()

    allowed, limits = prof.jog_bounds_tenths()
    assert allowed[0] == (-350, 50) and limits[1] == (-30, 820) and limits[2] == (-800, 50)
    assert jog(0, 50) == ("ok", 50, "LF.alpha", (-350, 50), counts(0, 5.0))   # trim 15 + 5 = 20: the range's end
    assert jog(0, 51)[:2] == ("outside", 51) and jog(0, 51)[4] == counts(0, 0.0)
    assert jog(0, -350) == ("ok", -350, "LF.alpha", (-350, 50), counts(0, -35.0))  # 15 - 35 = -20
    assert jog(1, -100) == ("clamped", -30, "LF.beta", (-180, 220), counts(1, -3.0))  # neutral 88, min 85
    assert jog(2, 60) == ("clamped", 50, "LF.gamma", (-200, 200), counts(2, 5.0))  # max 95.05: whole tenths
    assert jog(11, -7) == ("ok", -7, "RR.gamma", (-200, 200), counts(11, -0.7))


def test_robot_trim_at_a_terminal(neutral, tmp_path):
    """The interactive form on a real terminal (a pty): prompts, + / - steps and arrow keys, a refusal that does
    not end the session, quit writes nothing (exit 1) and takes the robot back to neutral; then accept writes."""
    import os
    import pty
    import select
    import time

    gridwalk = str(Path(sys.executable).with_name("gridwalk"))

    def session(keys: list[str], out: Path) -> tuple[int, str]:
        pid, fd = pty.fork()
        if pid == 0:  # the child: gridwalk with the pty as its terminal
            os.execv(gridwalk, [gridwalk, "robot", "trim", "--port", vr.port, "--out", str(out), "--step", "1"])
        text = b""

        def read_until(done, seconds: float) -> None:
            nonlocal text
            end = time.monotonic() + seconds
            while not done() and time.monotonic() < end:
                if select.select([fd], [], [], 0.05)[0]:
                    try:
                        text += os.read(fd, 4096)
                    except OSError:  # the child ended
                        return
        for k in keys:
            n = text.count(b"] > ")
            read_until(lambda: text.count(b"] > ") > n, 15.0)  # the next prompt
            assert text.count(b"] > ") > n, text.decode("utf-8", "replace")
            os.write(fd, (k if k.startswith("\x1b") else k + "\n").encode())  # an arrow key acts at once
        read_until(lambda: False, 3.0)  # to the end
        _, status = os.waitpid(pid, 0)
        os.close(fd)
        return os.waitstatus_to_exitcode(status), text.decode("utf-8", "replace")

    vr = _vr(neutral, tmp_path / "vr")
    try:
        up, down, right = "\x1b[A", "\x1b[B", "\x1b[C"
        code, text = session(["RF.beta", "+", up, "++", down, "30", right, "quit"], tmp_path / "q.toml")
        assert code == 1 and all(f"[RF.beta {v}] > " in text for v in ("+1.0", "+2.0", "+4.0", "+3.0"))
        assert "refused: RF.beta +30.0: the trim would be +30.0 deg" in text and "[RF.gamma 0.0] > " in text
        assert "nothing written" in text
        assert not (tmp_path / "q.toml").exists()
        code, text = session(["#8\x7f7", down, "accept"], tmp_path / "a.toml")  # a typo taken back
        assert code == 0 and "wrote " in text
    finally:
        vr.stop()
    assert load_profile(tmp_path / "a.toml").servos.trim_deg[7] == -1.0


def test_jog_drives_the_servo_on_its_profile_channel(tmp_path):
    """Joint j = 3 * leg + joint is named by the profile and drives the PCA9685 output the profile maps it to:
    with the channels wired in reverse, jogging LF.alpha (joint 0) moves output 11 and nothing else."""
    from gridwalk.robot.profile import profile_toml, set_value

    from linkhelpers import _require_toolchain

    _require_toolchain()
    doc = set_value(tomllib.loads(Path(DEFAULT_PROFILE).read_text()), "servos.channel", list(range(11, -1, -1)))
    (tmp_path / "rev.toml").write_text(profile_toml(doc))
    assert main(["calibrate", "neutral", "--profile", str(tmp_path / "rev.toml"), "--out", str(tmp_path / "run")]) == 0
    s = _sim(tmp_path / "run" / "firmware" / "gridwalk.elf", tmp_path / "sim", ["2000:j LF.alpha 3.5"], 2500)
    assert _lines(s, "jog") == ["jog LF.alpha +3.5: offsets +3.5" + " 0.0" * 11]
    raw: dict[int, list[int]] = {}
    with open(s["trace"]) as fh:
        for r in csv.DictReader(fh):
            raw.setdefault(int(r["channel"]), []).append(int(r["counts"]))
    assert raw[11][-1] == NEUTRAL[0] + 9
    assert all(v[-1] == NEUTRAL[11 - ch] for ch, v in raw.items() if ch != 11)

"""Issue 7 for the firmware commands: RUN_DIR/firmware is replaced only when gridwalk wrote it and never through a
link; nothing from a path or a profile reaches make, the compiler or avrdude unescaped; what does not fit the
UNO is refused in one line; hand-edited run files are clean errors; the servo tick floor holds in simavr."""
import json
import os
import re
import stat
import sys
from pathlib import Path

import pytest
from fwhelpers import make_run

from gridwalk import firmware as fwmod
from gridwalk.cli import main
from gridwalk.robot import DEFAULT_PROFILE
from gridwalk.robot.profile import TICK_MS_MIN

SHORT = [{"primitive": "turn_right", "count": 1}]


def tree(folder: Path) -> dict:
    out = {}
    for dirpath, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = Path(dirpath) / n
            out[str(p.relative_to(folder))] = (os.readlink(p) if p.is_symlink() else
                                               None if p.is_dir() else p.read_bytes())
    return out


def refused(capsys, argv, match=None):
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    if match:
        assert re.search(match, err), err
    return err


def test_a_folder_with_a_dataarray_and_a_firmware_tree_is_not_wiped(tmp_path, capsys):
    """The issue's case: a folder holding dataArray.h whose firmware/ is someone's sources."""
    repo = make_run(tmp_path / "repo", plan=SHORT)
    for f in ("firmware/Makefile", "firmware/harness/gw_sim.c", "firmware/host/gw_host.cpp"):
        (repo / f).parent.mkdir(parents=True, exist_ok=True)
        (repo / f).write_text("mine\n")
    before = tree(tmp_path)
    refused(capsys, ["firmware", "build", str(repo)], match="not replaced")
    refused(capsys, ["firmware", "sim", str(repo)], match="not replaced")
    assert tree(tmp_path) == before


def test_firmware_through_a_symlink_is_refused(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "precious.txt").write_text("x")
    os.symlink(target, run / "firmware")
    before = tree(tmp_path)
    refused(capsys, ["firmware", "build", str(run)], match="symbolic link")
    refused(capsys, ["firmware", "build", str(run), "--force"], match="symbolic link")
    refused(capsys, ["firmware", "sim", str(run)], match="symbolic link")
    assert tree(tmp_path) == before


def test_a_user_file_in_firmware_is_kept_and_a_plan_too_big_is_refused(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    assert main(["firmware", "build", str(run)]) == 0
    capsys.readouterr()
    before = tree(run / "firmware")
    (run / "firmware" / "gridwalk" / "my_notes.txt").write_text("wiring")
    refused(capsys, ["firmware", "build", str(run)], match="gridwalk/my_notes.txt")
    assert (run / "firmware" / "gridwalk" / "my_notes.txt").read_text() == "wiring"
    (run / "firmware" / "gridwalk" / "my_notes.txt").unlink()
    # 7000 plan steps need more flash than the UNO has below its bootloader: refused in one line, and the
    # previous build stays as it was
    big = [{"primitive": ("forward", "turn_left")[i % 2], "count": 1} for i in range(7000)]
    make_run(run, plan=big)
    refused(capsys, ["firmware", "build", str(run)], match=r"plan needs \d\d \d{3} B of flash, the UNO has 32 256 \(\d")
    assert tree(run / "firmware") == before


def test_hostile_run_folder_names_build_simulate_and_flash(tmp_path, capsys, monkeypatch):
    """make would run `id` for this name, and spaces, `$` and `:` used to break the build and avrdude's -U."""
    monkeypatch.chdir(tmp_path)
    name = "inj$(shell id>made_by_injection) my map:1 é"
    run = make_run(tmp_path / name, plan=SHORT)
    assert main(["firmware", "build", str(run)]) == 0
    assert main(["firmware", "sim", str(run)]) == 0
    assert "-> OK" in capsys.readouterr().out
    assert main(["firmware", "flash", str(run), "--port", "/dev/ttyACM0", "--dry-run"]) == 0
    cmd = capsys.readouterr().out
    assert "flash:w:gridwalk.hex:i" in cmd and "shell" not in cmd.split("&&")[1]
    assert not list(tmp_path.rglob("made_by_injection")) and not Path("made_by_injection").exists()
    assert not (Path(fwmod.firmware_dir()) / "made_by_injection").exists()
    # the batch folders of maps with spaces build too
    assert (run / "firmware" / "sim" / "check.json").is_file()


def test_injection_through_a_profile_name_is_refused(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    text = Path(DEFAULT_PROFILE).read_text()
    for bad in ('x */ static const int injected = 42; /*', 'a\\n#include \\"/etc/passwd\\"\\nb'):
        (run / "robot.toml").write_text(re.sub(r'(?m)^name = ".*"$', lambda m: f'name = "{bad}"', text))
        (run / "config.toml").write_text('profile = "robot.toml"\n')
        refused(capsys, ["firmware", "build", str(run)], match="name must be (a letter|one line of printable)")
    assert not (run / "firmware").exists()


def test_the_linkers_overflow_is_the_same_one_line():
    from gridwalk.errors import UserError

    with pytest.raises(UserError, match=r"plan needs 32 826 B of flash, the UNO has 32 256 \(570 B over"):
        fwmod._raise_if_too_big("ld: gridwalk.elf section `.text' will not fit in region `text'\n"
                                "ld: region `text' overflowed by 58 bytes\ncollect2: error: ld returned 1")
    with pytest.raises(UserError, match="static SRAM"):
        fwmod._raise_if_too_big("ld: region `data' overflowed by 12 bytes")
    fwmod._raise_if_too_big("some other error")  # not a size problem: no size message


def _hex(top: int) -> bytes:
    """A valid Intel HEX image whose last data byte is at top - 1."""
    def rec(addr, kind, data):
        body = bytes([len(data), addr >> 8 & 0xFF, addr & 0xFF, kind]) + data
        return b":" + body.hex().upper().encode() + b"%02X" % (-sum(body) & 0xFF) + b"\n"
    return rec(0, 0, b"\x0c\x94\x5c\x00") + rec(top - 4, 0, b"\x00" * 4) + rec(0, 1, b"")


def test_flash_refuses_an_image_reaching_the_bootloader(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    (run / "firmware").mkdir()
    usable = fwmod.memory()[0]
    (run / "firmware" / "gridwalk.hex").write_bytes(_hex(usable + 170))
    refused(capsys, ["firmware", "flash", str(run), "--port", "/dev/ttyACM0", "--dry-run"],
            match="reaches 0x7EA9, into the bootloader's region from 0x7E00")
    (run / "firmware" / "gridwalk.hex").write_bytes(b":10000000ZZ\n")
    refused(capsys, ["firmware", "flash", str(run), "--port", "/dev/ttyACM0", "--dry-run"],
            match="line 1 is not a valid Intel HEX record")
    (run / "firmware" / "gridwalk.hex").write_bytes(_hex(usable))
    assert main(["firmware", "flash", str(run), "--port", "/dev/ttyACM0", "--dry-run"]) == 0


def test_flash_checks_the_port_and_reports_avrdude_in_one_line(tmp_path, capsys, monkeypatch):
    run = make_run(tmp_path / "run", plan=SHORT)
    (run / "firmware").mkdir()
    (run / "firmware" / "gridwalk.hex").write_bytes(_hex(1000))
    refused(capsys, ["firmware", "flash", str(run), "--port", str(tmp_path / "ttyACM9")], match="no such device")
    (tmp_path / "plain").write_text("")
    refused(capsys, ["firmware", "flash", str(run), "--port", str(tmp_path / "plain")], match="not a serial device")
    # a stand-in avrdude that fails the way a real one does without a board
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    fake = bin_ / "avrdude"
    fake.write_text(f"#!{sys.executable}\nimport sys, os\n"
                    "open(os.path.join(os.environ['FAKE_LOG']), 'w').write(repr((os.getcwd(), sys.argv)))\n"
                    "print('avrdude: stk500_recv(): programmer is not responding', file=sys.stderr)\n"
                    "print('avrdude: stk500_getsync() attempt 10 of 10: not in sync: resp=0x00', file=sys.stderr)\n"
                    "print('\\navrdude done.  Thank you.\\n', file=sys.stderr)\nsys.exit(1)\n")
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", f"{bin_}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("FAKE_LOG", str(tmp_path / "log"))
    err = refused(capsys, ["firmware", "flash", str(run), "--port", "/dev/null"], match="avrdude failed on /dev/null")
    assert "not responding" in err or "not in sync" in err
    cwd, argv = eval((tmp_path / "log").read_text())
    assert Path(cwd).resolve() == (run / "firmware").resolve() and "flash:w:gridwalk.hex:i" in argv


def test_hand_edited_run_files_are_clean_errors(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    (run / "config.toml").write_text("profile = 5\n")
    refused(capsys, ["firmware", "build", str(run)], match="profile must be the path of a robot profile")
    (run / "config.toml").write_text("profile = [")
    refused(capsys, ["firmware", "build", str(run)], match="not valid TOML")
    (run / "config.toml").unlink()
    (run / "plan.json").write_text("[1, 2]")
    refused(capsys, ["firmware", "sim", str(run)], match="not a gridwalk plan")
    (run / "plan.json").write_text(json.dumps({"motion": [{"primitive": "fly", "count": 1}]}))
    refused(capsys, ["firmware", "sim", str(run)], match="unknown primitive 'fly'")
    os.unlink(run / "dataArray.h")
    os.mkfifo(run / "dataArray.h")
    refused(capsys, ["firmware", "build", str(run)], match="FIFO")
    assert not (run / "firmware").exists()


def test_bounds_of_the_firmware_flags(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    refused(capsys, ["firmware", "sim", str(run), "--limit-ms", "1e300"], match="limit-ms")
    refused(capsys, ["firmware", "flash", str(run), "--port", "/dev/null", "--baud", "99999999999"], match="baud")


def test_the_tick_floor_is_kept_in_simavr(tmp_path):
    """profile.TICK_MS_MIN: the firmware keeps every move's time at the shortest tick the profile admits (1 ms
    was 55 % off). A firmware change that makes a tick slower must raise the floor."""
    run = make_run(tmp_path / "run", plan=[{"primitive": "forward", "count": 1}])
    text = re.sub(r"(?m)^tick_ms = .*$", f"tick_ms = {TICK_MS_MIN}", Path(DEFAULT_PROFILE).read_text())
    assert f"tick_ms = {TICK_MS_MIN}" in text
    (run / "robot.toml").write_text(text)
    (run / "config.toml").write_text('profile = "robot.toml"\n')
    report = fwmod.sim(str(run), quiet=True)
    c = report["check"]
    assert c["poses"] == c["expected_poses"] and c["worst_move_time_error"] <= 0.05, c

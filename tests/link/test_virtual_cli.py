"""`gridwalk firmware sim RUN_DIR --pty` (the virtual robot from the CLI) writes into the run folder only through
atomic_dir: RUN_DIR/firmware/virtual/ appears, with its manifest and as a part of RUN_DIR/firmware, only when the
session stops; nothing else lands in RUN_DIR/firmware (no harness binary), so `firmware build` still replaces its
own folder without --force; the next session starts from the last one's EEPROM image; a folder gridwalk did not
write is not replaced (unless --force)."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from linkhelpers import fast_profile_toml, fwmod
from fwhelpers import _require_toolchain, built_run  # tests/firmware is on the path through linkhelpers

from gridwalk import runs

ONE = [{"primitive": "turn_right", "count": 1}]
GW = [sys.executable, "-m", "gridwalk"]


@pytest.fixture
def run(tmp_path_factory) -> Path:
    """A run folder of the fast test robot with one turn compiled in, its firmware built, waiting for `start`."""
    _require_toolchain()
    toml = fast_profile_toml(tmp_path_factory.mktemp("prof") / "fast.toml")
    return built_run(tmp_path_factory, plan=ONE, delay=-1, profile_toml=toml.read_text())


def _session(run: Path, say: str = "", until: bytes = b"", *more: str) -> tuple[str, bytes]:
    """One `firmware sim --pty` session: after `ready`, type `say` and read until `until`; then SIGTERM.
    Returns (stderr, what the robot said)."""
    import serial  # the link extra (part of the test extra)

    p = subprocess.Popen([*GW, "firmware", "sim", str(run), "--pty", "--realtime", "0", *more],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = b""
    try:
        port = p.stdout.readline().strip()
        assert port.startswith("/dev/"), p.stderr.read()
        tmp = [n for n in os.listdir(run / "firmware") if n.startswith(".virtual.tmp-")]
        assert len(tmp) == 1  # the session is written beside RUN_DIR/firmware/virtual, which is not touched

        with serial.Serial(port, 115200, timeout=10) as s:
            for want, line in ((b"ready", say), (until, "")):
                while want not in seen:
                    chunk = s.read(s.in_waiting or 1)
                    assert chunk, seen[-300:]
                    seen += chunk
                if line:
                    s.write(line.encode() + b"\n")
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:  # a failed check: end it (its harness goes with it, SIGKILL or not)
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    return err, seen


def test_pty_session_writes_its_folder_atomically_and_keeps_the_eeprom(run):
    fw = run / "firmware"
    before = set(os.listdir(fw))
    assert "virtual" not in before

    err, _ = _session(run, "start", b"done")
    v = fw / "virtual"
    assert f"trace, log and EEPROM in {v}" in err
    assert runs.foreign_content(fw) is None  # everything in RUN_DIR/firmware is gridwalk's, per its manifests
    assert "virtual" in json.loads((fw / "manifest.json").read_text())["parts"]
    m = runs.read_manifest(v)
    assert m["kind"] == "virtual" and {"trace.csv", "serial.log", "eeprom.bin", "summary.json"} <= set(m["files"])
    assert set(os.listdir(fw)) == before | {"virtual"}  # no harness binary, no temporary folder left

    # the next session starts from the last one's EEPROM, as a real EEPROM keeps its bytes: the plan is done
    _, said = _session(run, "status", b"calls done")
    assert b"status: done" in said and b"1/1 calls done" in said
    assert runs.foreign_content(fw) is None

    fwmod.build(str(run), start_delay_ms=-1, quiet=True)  # the rebuild replaces RUN_DIR/firmware, no --force
    assert not (fw / "virtual").exists()


def test_the_harness_ends_with_a_killed_gridwalk(run):
    p = subprocess.Popen([*GW, "firmware", "sim", str(run), "--pty", "--realtime", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().startswith("/dev/")
        kids = [int(k) for k in Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split()]
        assert len(kids) == 1
    finally:
        p.kill()
        p.wait()
        p.stdout.close()
        p.stderr.close()
    import time

    deadline = time.monotonic() + 10
    while Path(f"/proc/{kids[0]}").exists() and time.monotonic() < deadline:
        try:
            if Path(f"/proc/{kids[0]}/stat").read_text().split(") ", 1)[1].startswith("Z"):
                break  # ended, not yet reaped
        except OSError:
            break
        time.sleep(0.05)
    alive = Path(f"/proc/{kids[0]}").exists() and not Path(f"/proc/{kids[0]}/stat").read_text().split(
        ") ", 1)[1].startswith("Z")
    assert not alive, "the simavr harness outlived gridwalk"


def test_pty_session_does_not_replace_a_folder_gridwalk_did_not_write(run):
    mine = run / "firmware" / "virtual"
    mine.mkdir(exist_ok=True)
    (mine / "notes.txt").write_text("mine\n")
    before = set(os.listdir(run / "firmware"))
    try:
        r = subprocess.run([*GW, "firmware", "sim", str(run), "--pty", "--realtime", "0"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.startswith("error:") and "not replaced" in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""
        assert (mine / "notes.txt").read_text() == "mine\n"
        assert set(os.listdir(run / "firmware")) == before  # no temporary folder made
        err, _ = _session(run, "status", b"calls done", "--force")  # told to: replaced, with everything in it
        assert not (mine / "notes.txt").exists() and runs.foreign_content(run / "firmware") is None
    finally:
        if (mine / "notes.txt").exists():
            (mine / "notes.txt").unlink()
            mine.rmdir()


def test_firmware_sim_replaces_a_foreign_sim_folder_only_with_force(tmp_path_factory, capsys):
    from gridwalk.cli import main

    _require_toolchain()
    run = built_run(tmp_path_factory, plan=ONE)  # the shipped robot (its moves are whole ticks at real speed)
    mine = run / "firmware" / "sim"
    mine.mkdir(exist_ok=True)
    (mine / "notes.txt").write_text("mine\n")
    assert main(["firmware", "sim", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "not replaced" in err and err.count("\n") == 1
    assert (mine / "notes.txt").read_text() == "mine\n"
    assert main(["firmware", "sim", str(run), "--force"]) == 0
    assert not (mine / "notes.txt").exists() and (mine / "check.json").is_file()
    assert runs.foreign_content(run / "firmware") is None

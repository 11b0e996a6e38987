"""`gridwalk firmware build|sim|flash`: bad input is a one-line error (exit 2); flash runs avrdude for an UNO."""
import subprocess
import sys
from pathlib import Path

from fwhelpers import make_run

from gridwalk import firmware as fwmod
from gridwalk.cli import main

SHORT = [{"primitive": "turn_right", "count": 1}]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "gridwalk", *args], capture_output=True, text=True)


def test_run_dir_without_header(tmp_path):
    for sub in (["build"], ["sim"], ["flash", "--port", "/dev/null"]):
        r = _cli("firmware", *sub[:1], str(tmp_path), *sub[1:])
        assert r.returncode == 2
        assert r.stderr.startswith("error: ") and "dataArray.h" in r.stderr and r.stderr.count("\n") == 1


def test_build_sim_flash(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    assert main(["firmware", "build", str(run)]) == 0
    out = capsys.readouterr().out
    assert "flash " in out and "SRAM " in out
    for f in ("gridwalk.elf", "gridwalk.hex", "size.json", "gridwalk/gridwalk.ino", "gridwalk/dataArray.h",
              "gridwalk/gw_profile.h"):
        assert (run / "firmware" / f).is_file(), f
    # The sketch folder holds what the IDE compiles: no golden vectors, no calibration figures in a header.
    assert {p.suffix for p in (run / "firmware" / "gridwalk").iterdir()} <= {".cpp", ".h", ".ino"}
    assert "MULTIPLIER" not in (run / "firmware" / "gridwalk" / "gw_profile.h").read_text()
    assert main(["firmware", "sim", str(run)]) == 0
    out = capsys.readouterr().out
    assert "-> OK" in out
    for f in ("trace.csv", "serial.log", "summary.json", "check.json"):
        assert (run / "firmware" / "sim" / f).is_file(), f
    assert main(["firmware", "flash", str(run), "--port", "/dev/ttyACM0", "--dry-run"]) == 0
    cmd = capsys.readouterr().out.strip()
    # avrdude runs in the firmware folder and sees only the image's plain name (it splits -U at ':')
    fwdir = (run / "firmware").resolve()
    assert cmd == f"cd {fwdir} && " + " ".join(fwmod.flash_command("gridwalk.hex", "/dev/ttyACM0"))
    assert f" -b {fwmod.toolchain('BAUD_UPLOAD')} " in cmd


def _arg(cmd, flag):
    return cmd[cmd.index(flag) + 1]


def test_flash_command():
    """toolchain.mk's avrdude line, filled in: an UNO's bootloader, the MCU of the build, the port and the hex."""
    cmd = fwmod.flash_command(Path("my runs/x.hex"), "COM3", 57600)
    assert cmd[0] == "avrdude" and _arg(cmd, "-c") == "arduino" and _arg(cmd, "-p") == fwmod.toolchain("MCU")
    assert (_arg(cmd, "-P"), _arg(cmd, "-b"), _arg(cmd, "-U")) == ("COM3", "57600", "flash:w:my runs/x.hex:i")


def test_flash_needs_a_build(tmp_path):
    run = make_run(tmp_path / "run", plan=SHORT)
    r = _cli("firmware", "flash", str(run), "--port", "/dev/ttyACM0")
    assert r.returncode == 2 and "firmware build" in r.stderr


def test_bad_flag_values_are_refused_before_any_work(tmp_path, capsys):
    run = make_run(tmp_path / "run", plan=SHORT)
    for argv in (["firmware"], ["firmware", "build", str(run), "--start-delay-ms", "-7"],
                 ["firmware", "build", str(run), "--start-delay-ms", "soon"],
                 ["firmware", "sim", str(run), "--limit-ms", "-1"],
                 ["firmware", "sim", str(run), "--limit-ms", "nan"],
                 ["firmware", "flash", str(run), "--port", "/dev/null", "--baud", "0", "--dry-run"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, (argv, err)
    assert not (run / "firmware").exists()


def test_sketch_folder_carries_the_start_delay_and_the_ide_builds_the_same_hex(tmp_path, capsys):
    """`firmware build --start-delay-ms` reaches the sketch folder's gw_config.h (the IDE has no -D flags), and
    Debian's arduino-builder, run as an Arduino IDE user would (toolchain.mk's line), makes a byte-identical
    .hex from that folder. `firmware sketch` writes the same folder without compiling."""
    import shutil as sh

    run = make_run(tmp_path / "run", plan=SHORT)
    assert main(["firmware", "build", str(run), "--start-delay-ms", "1234"]) == 0
    folder = run / "firmware" / "gridwalk"
    assert "#define GW_START_DELAY_MS 1234\n" in (folder / "gw_config.h").read_text()
    assert main(["firmware", "sketch", str(run), "--out", str(tmp_path / "ide"), "--start-delay-ms", "1234"]) == 0
    written = tmp_path / "ide" / "gridwalk"
    names = sorted(p.name for p in written.iterdir() if p.name != "manifest.json")  # gridwalk's own record
    assert names == sorted(p.name for p in folder.iterdir())
    for p in folder.iterdir():
        assert (written / p.name).read_bytes() == p.read_bytes(), p.name
    assert sh.which("arduino-builder"), "arduino-builder is missing: `make apt` installs it"
    cmd = fwmod.arduino_builder_command(written, tmp_path / "ab")
    (tmp_path / "ab").mkdir()
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert (tmp_path / "ab" / "gridwalk.ino.hex").read_bytes() == (run / "firmware" / "gridwalk.hex").read_bytes()


def test_paper_gait_set_is_refused_for_the_robot(tmp_path):
    run = make_run(tmp_path / "run", plan=SHORT)
    (run / "config.toml").write_text('gait_set = "paper"\n')
    for sub in (["build"], ["sketch", "--out", str(tmp_path / "o")]):
        r = _cli("firmware", sub[0], str(run), *sub[1:])
        assert r.returncode == 2 and r.stderr.count("\n") == 1
        assert r.stderr.startswith("error: gait set 'paper' is not for the robot: gait 'forward': 20 of 29 moves "
                                   "faster than the servos' 420 deg/s")
    assert not (run / "firmware").exists() and not (tmp_path / "o").exists()

"""`gridwalk robot show / poses / export` through the main CLI, and bad input as one `error:` line, exit 2."""
import csv
import io

import pytest

from gridwalk.cli import main
from gridwalk.robot import DEFAULT_PROFILE, gait_poses, load_profile


def test_show(capsys):
    assert main(["robot", "show", str(DEFAULT_PROFILE)]) == 0
    out = capsys.readouterr().out
    for words in ("paper_quadruped", "L0 86.60", "height0 96.55", "gamma0 11.70", "body radius 84.85",
                  "PCA9685 0x40 at 60 Hz", "forward     6.14 s", "turn_left   3.18 s", "dx +105.00 mm",
                  "yaw +14.00 deg", "left 14, right 13", "forward multiplier 9", "cell 455 mm",
                  "servo speed limit 420 deg/s (600 deg/s no-load x 0.7 load derating)",
                  "gait set 'standard' of standard, paper, fast: ik exact", "peak 408 deg/s (+3% margin)",
                  "lengthened 20 of 37 moves (ms): lift LR 100->140"):
        assert words in out
    assert "NOT FOR THE ROBOT" not in out


def test_show_paper_set(capsys):
    assert main(["robot", "show", "--gait-set", "paper"]) == 0
    out = capsys.readouterr().out
    for words in ("forward     4.90 s", "turn_left   2.70 s", "yaw +20.00 deg", "left 10, right 9",
                  "ik paper, servo limits NOT kept", "peak 710 deg/s",
                  "NOT FOR THE ROBOT: gait 'forward': 20 of 29 moves faster than the servos' 420 deg/s",
                  "leaves the exact linkage's reach"):
        assert words in out


def test_poses_csv(capsys):
    assert main(["robot", "poses", "forward", "--csv"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    s = gait_poses(load_profile(), "forward")
    assert rows[0] == ["t_ms"] + [f"deg{j}" for j in range(12)] + [f"count{j}" for j in range(12)]
    assert len(rows) == len(s) + 1
    assert float(rows[-1][0]) == 6140.0 and [int(c) for c in rows[-1][13:]] == [375] * 12


def test_poses_table_and_count(capsys):
    assert main(["robot", "poses", "turn_right", "--profile", str(DEFAULT_PROFILE), "--count", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("# turn_right x2") and "6.360 s" in out[0]
    assert len(out) == 2 + len(gait_poses(load_profile(), "turn_right", 2))


def test_export(tmp_path, capsys):
    assert main(["robot", "export", str(DEFAULT_PROFILE), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o/gw_profile.h").is_file() and (tmp_path / "o/golden/ik.json").is_file()


@pytest.mark.parametrize("argv,words", [
    (["robot", "poses", "moonwalk"], "unknown gait 'moonwalk'"),
    (["robot", "show", "/nonexistent/robot.toml"], "no such file"),
    (["robot", "show", "."], "is a directory"),
    (["robot", "poses", "forward", "--profile", "BAD"], "no such file"),
    (["robot", "show", "--gait-set", "moon"], "no gait set 'moon' (known: standard, paper, fast)"),
])
def test_bad_input_is_one_error_line(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0]


def test_bad_profile_field_via_cli(tmp_path, capsys):
    bad = tmp_path / "r.toml"
    bad.write_text(DEFAULT_PROFILE.read_text().replace("lift_height_mm = { value = 30.0", "lift_height_mm = { value = -3.0"))
    assert main(["robot", "export", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "[gait].lift_height_mm must be > 0" in err
    assert not (tmp_path / "x").exists()

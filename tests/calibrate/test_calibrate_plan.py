"""calibrate plan: a run folder whose plan has no map route; and runs planned with a calibrated profile."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gridwalk.cli import main
from gridwalk.motion import read_plan
from gridwalk.robot import load_profile, plan_duration_s, plan_poses

ROOT = Path(__file__).resolve().parents[2]
PAPER_MAP = ROOT / "examples" / "maps" / "paper_4x4.txt"


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_plan_writes_a_route_less_run_folder(work, capsys):
    assert main(["calibrate", "plan", "--out", "cal"]) == 0
    assert sorted(p.name for p in (work / "cal").iterdir()) == ["config.toml", "dataArray.h", "manifest.json", "plan.json", "robot.toml"]
    plan = json.loads((work / "cal" / "plan.json").read_text())
    assert plan["kind"] == "calibration" and plan["map"] is None and plan["actions"] == [] == plan["cells"]
    steps = [(s["primitive"], s["count"]) for s in plan["motion"]]
    assert steps == [("forward", 10), ("stand", 10), ("turn_left", 10), ("stand", 10), ("turn_right", 10)]
    assert plan["estimated_robot_seconds"] == pytest.approx(
        plan_duration_s(load_profile(work / "cal" / "robot.toml"), read_plan(plan["motion"])))
    h = (work / "cal" / "dataArray.h").read_text()
    assert "#define GW_PLAN_KIND_CALIBRATION 1" in h and "#define GW_ROUTE_LEN 0" in h
    assert "gw_route_actions[" not in h and "#define GW_PLAN_CODE_STAND 4" in h
    assert "what to measure" not in capsys.readouterr().err


def test_route_plans_are_marked_too(work):
    assert main(["run", "--map", str(PAPER_MAP), "--out", "run"]) == 0
    plan = json.loads((work / "run" / "plan.json").read_text())
    assert plan["kind"] == "route" and plan["counts"] == "fixed" and plan["predicted_end_point_error"] is None
    assert "#define GW_PLAN_KIND_CALIBRATION 0" in (work / "run" / "dataArray.h").read_text()


@pytest.mark.parametrize("args", [["--forward", "0"], ["--turns", "-1"], ["--turns", "x"], ["--stand-s", "nan"],
                                  ["--stand-s", "0"], ["--profile", "nope.toml"], []])
def test_bad_plan_input(work, capsys, args):
    out = [] if args == [] else ["--out", "cal"]
    assert main(["calibrate", "plan", *out, *args]) == 2
    assert capsys.readouterr().err.startswith("error: ") and not (work / "cal").exists()


def test_the_header_compiles_and_the_firmware_runs_it(work):
    """The route-less plan builds, and the simulated UNO walks it pose for pose; while it stands, every servo
    holds its neutral degrees plus trim (what `calibrate neutral`'s one stand call holds for good)."""
    if not shutil.which("avr-gcc") or not Path("/usr/include/simavr/sim_avr.h").is_file():
        pytest.skip("avr-gcc / simavr not installed")
    import tomllib

    from gridwalk import firmware
    from gridwalk.robot import DEFAULT_PROFILE
    from gridwalk.robot.kinematics import servo_deg_to_counts
    from gridwalk.robot.profile import profile_toml, set_value

    trims = [0.0] * 12
    trims[4], trims[9] = 3.5, -2.0
    doc = set_value(tomllib.loads(Path(DEFAULT_PROFILE).read_text()), "servos.trim_deg", trims)
    (work / "trimmed.toml").write_text(profile_toml(doc))
    assert main(["calibrate", "plan", "--out", "cal", "--forward", "1", "--turns", "1", "--stand-s", "1",
                 "--profile", "trimmed.toml"]) == 0
    # host C++ reads it back
    src = work / "read.cpp"
    src.write_text('#include "dataArray.h"\n#include <cstdio>\nint main() { printf("%d %d %d %d\\n", '
                   "GW_PLAN_KIND_CALIBRATION, GW_ROUTE_LEN, GW_PLAN_LEN, gw_plan_prim[1]); }\n")
    subprocess.run(["g++", "-I", "cal", str(src), "-o", "read"], check=True)
    assert subprocess.run(["./read"], capture_output=True, text=True).stdout == "1 0 5 4\n"
    firmware.build("cal", quiet=True)
    report = firmware.sim("cal", quiet=True)
    c = report["check"]
    assert c["poses"] == c["expected_poses"] and c["max_count_diff"] <= 1 and c["log_ends_done"]
    log = (work / "cal" / "firmware" / "sim" / "serial.log").read_text()
    assert "step 2/5 stand x2" in log
    prof = load_profile(work / "trimmed.toml")
    ps = plan_poses(prof, read_plan(json.loads((work / "cal" / "plan.json").read_text())["motion"]))
    want = servo_deg_to_counts(prof, [90.0 + t for t in trims])
    standing = ps.counts[np.isin(ps.step, [1, 3])]
    assert len(standing) > 10 and (standing == want).all()


def calibrated(work, left_deg="90", forward_cm="50.6"):
    assert main(["calibrate", "fit", "--forward-cm", forward_cm, "--forward-calls", "10", "--left-deg", left_deg,
                 "--left-calls", "10", "--right-deg", "95", "--right-calls", "10", "--out", "cal.toml"]) == 0
    return work / "cal.toml"


def test_a_calibrated_profile_diffuses_and_predicts_the_end_point(work, capsys):
    calibrated(work, left_deg="85")  # 8.5 deg per left call (11 calls: +3.5 deg), 9.5 per right call (9: +4.5)
    assert main(["run", "--map", str(PAPER_MAP), "--profile", "cal.toml", "--out", "run"]) == 0
    plan = json.loads((work / "run" / "plan.json").read_text())
    assert plan["counts"] == "diffused" and plan["per_call"]["forward_mm"] == pytest.approx(50.6)
    turns = [(s["primitive"], s["count"]) for s in plan["motion"] if s["primitive"] != "forward"]
    # left, right, left: fixed counts end 3.5 + 4.5 + 3.5 = 11.5 deg off; the right turn's tenth call brings
    # the heading back to -1.5 deg, and the last left turn ends +2.0 deg off
    assert turns == [("turn_left", 11), ("turn_right", 10), ("turn_left", 11)]
    e = plan["predicted_end_point_error"]
    assert set(e) == {"cm", "heading_deg", "worst_cell_cm"} and e["cm"] < 45.5 / 2
    assert main(["run", "--map", str(PAPER_MAP), "--profile", "cal.toml", "--counts", "fixed", "--out", "fx"]) == 0
    fixed = json.loads((work / "fx" / "plan.json").read_text())
    assert [s["count"] for s in fixed["motion"] if s["primitive"] != "forward"] == [11, 9, 11]
    assert e["heading_deg"] == pytest.approx(2.0) and fixed["predicted_end_point_error"]["heading_deg"] == \
        pytest.approx(11.5)
    assert e["cm"] < fixed["predicted_end_point_error"]["cm"]
    # the run folder carries the calibrated profile: its firmware gets the same numbers
    assert "forward_mm_per_call" in (work / "run" / "robot.toml").read_text()


def test_paper_mode_and_the_paper_profile_keep_the_papers_numbers(work, capsys):
    # The paper's numbers come with the paper's gaits (the shipped "standard" set keeps to the servo speed).
    assert main(["run", "--map", str(PAPER_MAP), "--out", "p", "--motion", "paper", "--gait-set", "paper"]) == 0
    plan = json.loads((work / "p" / "plan.json").read_text())
    assert plan["estimated_robot_seconds"] == pytest.approx(418.5) and plan["counts"] == "fixed"
    calibrated(work)
    assert main(["run", "--map", str(PAPER_MAP), "--out", "pc", "--motion", "paper", "--profile", "cal.toml"]) == 0
    assert json.loads((work / "pc" / "plan.json").read_text())["counts"] == "fixed"
    assert main(["run", "--map", str(PAPER_MAP), "--out", "x", "--counts", "diffused"]) == 2  # uncalibrated
    assert main(["run", "--map", str(PAPER_MAP), "--out", "x", "--counts", "diffused", "--motion", "paper",
                 "--profile", "cal.toml"]) == 2
    assert main(["run", "--map", str(PAPER_MAP), "--out", "x", "--counts", "some"]) == 2
    assert not (work / "x").exists()


def test_cell_cm_overrides_the_profiles_cell(work):
    assert main(["run", "--map", str(PAPER_MAP), "--out", "a", "--cell-cm", "30"]) == 0
    a = json.loads((work / "a" / "plan.json").read_text())
    assert a["forward_multiplier"] == 6 and a["cell_mm"] == 300.0  # 9 calls per 45.5 cm scaled: 5.93 -> 6
    calibrated(work)  # 50.6 mm per call
    assert main(["run", "--map", str(PAPER_MAP), "--out", "b", "--cell-cm", "60", "--profile", "cal.toml"]) == 0
    assert json.loads((work / "b" / "plan.json").read_text())["forward_multiplier"] == 12  # 600 / 50.6 = 11.86
    assert main(["run", "--map", str(PAPER_MAP), "--out", "c", "--cell-cm", "0"]) == 2


def test_neutral_writes_a_hold_plan(work, capsys):
    assert main(["calibrate", "neutral", "--out", "neu", "--no-build"]) == 0
    plan = json.loads((work / "neu" / "plan.json").read_text())
    assert plan["kind"] == "calibration" and plan["calibration"]["purpose"] == "neutral"
    assert [(s["primitive"], s["count"]) for s in plan["motion"]] == [("stand", 1)]
    assert "#define GW_PLAN_KIND_CALIBRATION 1" in (work / "neu" / "dataArray.h").read_text()
    assert "Mount each horn" in capsys.readouterr().out
    assert main(["calibrate", "neutral"]) == 2  # --out is required

"""`gridwalk twin RUN_DIR`: what it writes, trials, headless video, and bad input of every kind (one line
`error:`, exit 2, nothing written)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gridwalk.cli import main

MAP = "S\nG\n"  # one forward cell, facing Down: the shortest plan there is


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("twin")
    (d / "line.txt").write_text(MAP)
    assert main(["run", "--map", str(d / "line.txt"), "--out", str(d / "run"), "--forward-multiplier", "2"]) == 0
    return d / "run"


def _twin_files(run: Path):
    return sorted(p.name for p in (run / "twin").iterdir()) if (run / "twin").exists() else None


def test_twin_writes_its_folder(run_dir, capsys):
    assert main(["twin", str(run_dir), "--trials", "2", "--jobs", "1", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "twin (python driver)" in out and "2 trials (seed 3)" in out
    assert _twin_files(run_dir) == ["manifest.json", "trajectory.csv", "trajectory.png", "twin.json"]
    doc = json.loads((run_dir / "twin" / "twin.json").read_text())
    for key in ("outcome", "reached_goal", "per_call", "calls", "faults", "trials", "model", "wall_seconds",
                "simulated_seconds", "cells", "end_error_cm"):
        assert key in doc, key
    assert doc["outcome"] in ("reached_goal", "missed_goal", "hit_obstacle", "left_grid", "fell")
    assert doc["reached_goal"] == (doc["outcome"] == "reached_goal")
    assert len(doc["calls"]) == 2 and doc["per_call"]["forward"]["forward_mm"] > 40
    assert doc["trials"]["n"] == 2 and 0 <= doc["trials"]["success_rate"] <= 1
    assert len(doc["trials"]["end_points_cm"]) == 2 and len(doc["trials"]["reached"]) == 2
    assert set(doc["faults"]) == {"fewer_than_three_feet", "foot_airborne_after_lower", "foot_drags_in_swing",
                                  "torso_contact", "fell"}
    p = doc["model"]["parameters"]["friction"]
    assert p["value"] == 0.8 and p["range"] == [0.4, 1.0] and p["source"]
    assert doc["simulated_seconds"] > 2 * 9.0 and doc["wall_seconds"] > 0
    assert (run_dir / "twin" / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    head = (run_dir / "twin" / "trajectory.csv").read_text().splitlines()[0]
    assert head.startswith("t_s,x_mm,y_mm")


def _fails(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def test_bad_input_is_one_line_and_writes_nothing(run_dir, tmp_path, capsys):
    import shutil

    assert "not a folder" in _fails(["twin", str(tmp_path / "nope")], capsys)
    (tmp_path / "empty").mkdir()
    assert "no plan.json" in _fails(["twin", str(tmp_path / "empty")], capsys)
    assert "must be in 0..1000000" in _fails(["twin", str(run_dir), "--trials", "-1"], capsys)
    assert "friction" in _fails(["twin", str(run_dir), "--set", "friction=-1"], capsys)
    assert "not a [twin] field" in _fails(["twin", str(run_dir), "--set", "gravity=1"], capsys)

    # a profile without [twin]
    bare = tmp_path / "bare"
    shutil.copytree(run_dir, bare, ignore=shutil.ignore_patterns("twin"))
    text = (bare / "robot.toml").read_text()
    (bare / "robot.toml").write_text(text[: text.index("\n[twin]")] + "\n")
    assert "has no [twin] table" in _fails(["twin", str(bare)], capsys)
    assert not (bare / "twin").exists()

    # a twin/ folder gridwalk did not write is never replaced
    mine = tmp_path / "mine"
    shutil.copytree(run_dir, mine, ignore=shutil.ignore_patterns("twin"))
    (mine / "twin").mkdir()
    (mine / "twin" / "notes.txt").write_text("my notes")
    _fails(["twin", str(mine)], capsys)
    assert sorted(p.name for p in (mine / "twin").iterdir()) == ["notes.txt"]

    # a plan made for another profile
    other = tmp_path / "other"
    shutil.copytree(run_dir, other, ignore=shutil.ignore_patterns("twin"))
    plan = json.loads((other / "plan.json").read_text())
    plan["gait_seconds"]["forward"] = plan["gait_seconds"]["forward"] + 1.0
    (other / "plan.json").write_text(json.dumps(plan))
    assert "another robot profile" in _fails(["twin", str(other)], capsys)
    assert not (other / "twin").exists()


def _cli(args, env_extra, cwd):
    env = {**os.environ, **env_extra}
    return subprocess.run([sys.executable, "-m", "gridwalk", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def test_video_without_gl_is_an_error_and_keeps_what_was_there(run_dir, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    before = {p.name: p.read_bytes() for p in (run / "twin").iterdir()} if (run / "twin").exists() else None
    # osmesa without libosmesa (not installed by gridwalk): no GL context can be made
    p = _cli(["twin", str(run), "--video"], {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}, tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: --video") and p.stderr.count("\n") == 1, p.stderr
    after = {p.name: p.read_bytes() for p in (run / "twin").iterdir()} if (run / "twin").exists() else None
    assert after == before


def test_video_renders_headless(run_dir, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("twin"))
    p = _cli(["twin", str(run), "--video"], {"MUJOCO_GL": "egl"}, tmp_path)
    assert p.returncode == 0, p.stderr
    gif = (run / "twin" / "video.gif").read_bytes()
    assert gif[:6] == b"GIF89a"
    doc = json.loads((run / "twin" / "twin.json").read_text())
    assert doc["video_frames"] > 10

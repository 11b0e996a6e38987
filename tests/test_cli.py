"""The CLI contract: outputs of a run, config files and overrides, and bad input of every kind."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gridwalk.cli import main

from samples import PAPER, PAPER_ROUTE

ROOT = Path(__file__).resolve().parents[1]
PAPER_TEXT = "\n".join(PAPER) + "\n"


def snapshot(folder: Path):
    return {p.relative_to(folder): (p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper.txt").write_text(PAPER_TEXT)
    return tmp_path


@pytest.mark.report
def test_run_writes_every_output(work, capsys):
    assert main(["run", "--map", "paper.txt", "--out", "out"]) == 0
    files = sorted(p.name for p in (work / "out").iterdir())
    assert files == ["config.toml", "dataArray.h", "manifest.json", "map.txt", "plan.json", "q_table.csv",
                     "q_table.npy", "report", "robot.toml", "training.csv"]
    plan = json.loads((work / "out" / "plan.json").read_text())
    assert plan["actions"] == PAPER_ROUTE
    assert plan["map"] == list(PAPER) and plan["start"] == [0, 0] and plan["goal"] == [3, 3]
    assert len(plan["cells"]) == len(plan["actions"]) + 1 == len(plan["coords"])
    assert plan["coords"][0] == [0, 3] and plan["coords"][-1] == [3, 0]
    assert plan["reached_goal"] is True and plan["episodes_used"] == 500
    # The shipped "standard" gaits: 9 forward calls per cell, 14 / 13 turn calls per 90 deg (estimated).
    assert sum(s["count"] for s in plan["motion"]) == 95 and plan["gait_set"] == "standard"
    assert plan["estimated_robot_seconds"] < plan["estimated_robot_seconds_by_mode"]["paper"]
    # The estimate is the robot's own pose stream of this very plan, read from the run's profile copy.
    from gridwalk.motion import read_plan
    from gridwalk.robot import load_profile, plan_poses

    stream = plan_poses(load_profile(work / "out" / "robot.toml"), read_plan(plan["motion"]))
    assert plan["estimated_robot_seconds"] == pytest.approx(stream.duration_s) == pytest.approx(461.94)
    q = np.load(work / "out" / "q_table.npy")
    assert q.shape == (16, 4)
    rows = list(csv.reader((work / "out" / "q_table.csv").open()))
    assert rows[0] == ["state", "row", "col", "Left", "Down", "Right", "Up"]
    assert float(rows[1][4]) == q[0, 1]  # exact: written with repr
    training = list(csv.DictReader((work / "out" / "training.csv").open()))
    assert len(training) == 500 and training[0]["epsilon"] == "1.0"
    assert not [p for p in work.iterdir() if p.name.startswith(".")]  # no temp folders left
    out = capsys.readouterr().out
    assert "Down Down Right Down Right Right" in out and "paper mode" in out and "heading mode" in out


def test_config_file_flags_override_and_the_run_reproduces_itself(work):
    (work / "cfg.toml").write_text('map = "paper.txt"\nout = "a"\nseed = 3\nforward_multiplier = 5\n')
    assert main(["run", "cfg.toml"]) == 0
    plan_a = json.loads((work / "a" / "plan.json").read_text())
    assert plan_a["learning"]["seed"] == 3 and plan_a["forward_multiplier"] == 5
    assert main(["run", "cfg.toml", "--out", "b", "--forward-multiplier", "7", "--motion", "paper"]) == 0
    plan_b = json.loads((work / "b" / "plan.json").read_text())
    assert plan_b["forward_multiplier"] == 7 and plan_b["motion_mode"] == "paper"
    # The resolved config in the run folder reproduces the run, from anywhere.
    os.chdir(work / "a")
    assert main(["run", "config.toml", "--out", str(work / "c")]) == 0
    for name in ("plan.json", "q_table.npy", "training.csv", "dataArray.h"):
        assert (work / "a" / name).read_bytes() == (work / "c" / name).read_bytes()


def test_builtin_map_and_a_successful_run_replaces_an_old_folder(work):
    assert main(["run", "--map", "4x4", "--out", "out", "--episodes", "500", "--seed", "1"]) == 0
    assert main(["run", "--map", "4x4", "--out", "out", "--episodes", "500"]) == 0
    assert json.loads((work / "out" / "plan.json").read_text())["learning"]["seed"] == 0
    # a folder gridwalk did not write is replaced only on request
    (work / "other").mkdir()
    (work / "other" / "stale.txt").write_text("old")
    assert main(["run", "--map", "4x4", "--out", "other"]) == 2
    assert main(["run", "--map", "4x4", "--out", "other", "--force"]) == 0
    assert not (work / "other" / "stale.txt").exists() and (work / "other" / "plan.json").exists()


def test_fixed_budget_without_a_safe_route_is_an_error(work, capsys):
    assert main(["run", "--map", "8x8", "--out", "o", "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no safe shortest route after 2 episodes") and err.count("\n") == 1
    assert not (work / "o").exists()


def test_batch(work, capsys):
    (work / "bad.txt").write_text("SFH\nHHF\nFFG\n")
    (work / "small.txt").write_text("SFF\nFHF\nFFG\n")
    assert main(["batch", "paper.txt", "bad.txt", "small.txt", "--out", "b"]) == 2
    rows = list(csv.DictReader((work / "b" / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert "cannot be reached" in rows[1]["error"] and rows[0]["route length"] == "6"
    assert (work / "b" / "paper" / "plan.json").exists() and not (work / "b" / "bad").exists()
    assert main(["batch", "paper.txt", "small.txt", "--out", "b2"]) == 0


BAD_MAPS = {
    "empty": b"",
    "only-newlines": b"\n\n\n",
    "no-start": b"FFF\nFFG\n",
    "two-starts": b"SFS\nFFG\n",
    "no-goal": b"SFF\nFFF\n",
    "two-goals": b"SGF\nFFG\n",
    "unknown-letter": b"SFX\nFFG\n",
    "lowercase": b"sff\nffg\n",
    "ragged": b"SFFF\nFFG\n",
    "blank-line-inside": b"SFF\n\nFFG\n",
    "trailing-space": b"SFF \nFFG\n",
    "tab": b"SF\tF\nFFFG\n",
    "non-utf8": b"SFF\nF\xffG\n",
    "utf16": "SFF\nFFG\n".encode("utf-16"),
    "single-cell": b"S\n",
    "unsolvable-boxed": b"SFFFF\nFFHFF\nFHGHF\nFFHFF\n",
    "unsolvable-wall": b"SFF\nHHH\nFFG\n",
    "start-walled-in": b"SHF\nHFF\nFFG\n",
    "binary": bytes(range(256)),
}


@pytest.mark.parametrize("name", sorted(BAD_MAPS))
def test_bad_maps(work, capsys, name):
    (work / "m.txt").write_bytes(BAD_MAPS[name])
    assert_refused(work, capsys, ["run", "--map", "m.txt", "--out", "out"])


BAD_ARGS = {
    "seed-abc": ["--seed", "abc"],
    "seed-negative": ["--seed", "-1"],
    "seed-float": ["--seed", "1.5"],
    "episodes-negative": ["--episodes", "-5"],
    "episodes-zero": ["--episodes", "0"],
    "episodes-word": ["--episodes", "many"],
    "max-episodes-zero": ["--max-episodes", "0"],
    "alpha-zero": ["--alpha", "0"],
    "alpha-big": ["--alpha", "1.5"],
    "alpha-nan": ["--alpha", "nan"],
    "gamma-negative": ["--gamma", "-0.1"],
    "max-steps-zero": ["--max-steps", "0"],
    "eps-min-word": ["--eps-min", "low"],
    "ties-unknown": ["--ties", "middle"],
    "init-unknown": ["--init", "ones"],
    "episode-unknown": ["--episode", "forever"],
    "time-limit-zero": ["--time-limit", "0"],
    "slippery-word": ["--slippery", "maybe"],
    "motion-unknown": ["--motion", "dance"],
    "heading-unknown": ["--heading", "North"],
    "multiplier-zero": ["--forward-multiplier", "0"],
    "multiplier-word": ["--forward-multiplier", "lots"],
    "unknown-flag": ["--speed", "3"],
    "missing-value": ["--seed"],
    "missing-profile": ["--profile", "no/such/robot.toml"],
    "out-is-a-file": ["--out", "paper.txt"],
}


@pytest.mark.parametrize("name", sorted(BAD_ARGS))
def test_bad_flags(work, capsys, name):
    argv = ["run", "--map", "paper.txt", "--out", "out"] + BAD_ARGS[name]
    if name == "out-is-a-file":
        argv = ["run", "--map", "paper.txt"] + BAD_ARGS[name]
    assert_refused(work, capsys, argv)


BAD_CONFIGS = {
    "not-toml": "map = \n",
    "unknown-key": 'map = "paper.txt"\nspeed = 3\n',
    "wrong-type": 'map = "paper.txt"\nseed = "x"\n',
    "map-not-string": "map = 3\n",
    "no-map": "seed = 1\n",
}


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_bad_config_files(work, capsys, name):
    (work / "c.toml").write_text(BAD_CONFIGS[name])
    assert_refused(work, capsys, ["run", "c.toml", "--out", "out"])


@pytest.mark.parametrize("argv", [["run", "missing.toml"], ["run", "."], ["run", "--map", "."],
                                  ["run", "--map", "nowhere/m.txt"], ["bogus-command"]])
def test_unreadable_inputs(work, capsys, argv):
    assert_refused(work, capsys, argv)


def test_existing_output_folder_is_left_exactly_as_it_was(work, capsys):
    (work / "out").mkdir()
    (work / "out" / "plan.json").write_text("{}")
    (work / "m.txt").write_text("SFH\nHHG\n")
    assert_refused(work, capsys, ["run", "--map", "m.txt", "--out", "out"])


def assert_refused(work, capsys, argv):
    before = snapshot(work)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert "Traceback" not in captured.err + captured.out
    assert snapshot(work) == before


@pytest.mark.parametrize("args", [["--seed", "abc"], ["--map", "missing.txt"], []])
def test_real_process_one_line_no_traceback(tmp_path, args):
    """The installed entry point, as outside tools call it."""
    (tmp_path / "paper.txt").write_text(PAPER_TEXT)
    argv = [sys.executable, "-m", "gridwalk", "run", "--out", "o"] + (args if args[:1] == ["--map"] else
                                                                       ["--map", "paper.txt"] + args)
    if not args:
        argv = [sys.executable, "-m", "gridwalk", "run", "--map", "paper.txt", "--out", "o"]
    p = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    if args:
        assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and p.stderr.startswith("error:")
        assert not (tmp_path / "o").exists()
    else:
        assert p.returncode == 0, p.stderr
        assert json.loads((tmp_path / "o" / "plan.json").read_text())["actions"] == PAPER_ROUTE

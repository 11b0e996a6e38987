"""calibrate fit: measured figures -> whole call counts, residuals and a calibrated copy of the profile."""

import json
import math
import tomllib
from pathlib import Path

import pytest

from gridwalk.calibrate.fit import Measurements, fit
from gridwalk.cli import main
from gridwalk.robot import DEFAULT_PROFILE, load_profile

PAPER = ["--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100", "--left-calls", "10",
         "--right-deg", "100", "--right-calls", "10"]


def test_the_papers_figures_give_9_and_9_9():
    f = fit(Measurements(5.0, 1, 10.0, 1, 10.0, 1), 455.0)  # about 5 cm and 10 deg per call, 45.5 cm cells
    assert (f.multiplier, f.turn_calls) == (9, (9, 9))
    assert math.isclose(f.cell_residual_mm, -5.0) and f.turn_residual_deg == (0.0, 0.0)


def test_a_left_turn_of_9_deg_per_call_gives_10_left():
    f = fit(Measurements(50.0, 10, 90.0, 10, 100.0, 10), 455.0)
    assert f.turn_calls == (10, 9)  # the authors' firmware: 10 left, 9 right


def test_the_cell_belongs_to_the_floor():
    m = Measurements(50.0, 10, 100.0, 10, 100.0, 10)
    assert fit(m, 300.0).multiplier == 6 and fit(m, 600.0).multiplier == 12
    assert fit(m, 475.0).multiplier == 10  # 9.5 calls: halves round up, like the firmware


@pytest.mark.parametrize("field, value", [("forward_cm", 0.0), ("forward_cm", -3.0), ("forward_cm", math.nan),
                                          ("left_deg", math.inf), ("right_calls", 0), ("left_calls", 2.5)])
def test_bad_measurements_are_refused(field, value):
    from dataclasses import replace

    from gridwalk.errors import UserError

    with pytest.raises(UserError, match=field.replace("_", "-")):
        fit(replace(Measurements(50.0, 10, 100.0, 10, 100.0, 10), **{field: value}), 455.0)


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_fit_writes_a_calibrated_copy_and_prints_the_residuals(work, capsys):
    assert main(["calibrate", "fit", *PAPER[:4], "--left-deg", "90", *PAPER[6:], "--lateral-cm", "1.2",
                 "--date", "2026-12-01", "--out", "cal.toml"]) == 0
    out = capsys.readouterr().out
    assert "multiplier 9" in out and "-0.50 cm per cell" in out and "end point of Down Down Right" in out
    text = (work / "cal.toml").read_text()
    assert text.startswith("# gridwalk calibrated profile:")
    assert "# The seed paper's 12-servo quadruped" in text  # the input's comments are kept
    p = load_profile(work / "cal.toml")
    assert (p.forward_multiplier, p.turn_calls_per_90, p.cell_size_mm) == (9, (10, 9), 455.0)
    assert p.measured.forward_mm_per_call == 50.0 and p.measured.turn_left_deg_per_call == 9.0
    assert p.measured.lateral_mm_per_call == pytest.approx(1.2) and p.measured.measured_on == "2026-12-01"
    cal = tomllib.loads(text)["calibration"]
    assert cal["forward_mm_per_call"]["range"] == [49.5, 50.5]
    assert "2026-12-01" in cal["forward_mm_per_call"]["source"]
    # everything else is the input profile's, untouched
    base = tomllib.loads(Path(DEFAULT_PROFILE).read_text())
    assert {k: v for k, v in tomllib.loads(text).items() if k != "calibration"} == \
        {k: v for k, v in base.items() if k != "calibration"}
    # a second fit may replace the file it wrote
    assert main(["calibrate", "fit", *PAPER, "--profile", "cal.toml", "--out", "cal2.toml"]) == 0
    assert main(["calibrate", "fit", *PAPER, "--out", "cal.toml"]) == 0
    assert load_profile(work / "cal.toml").turn_calls_per_90 == (9, 9)


def test_fit_json_and_plan_route(work, capsys):
    (work / "run").mkdir()
    plan = {"kind": "route", "action_ids": [1, 2], "cells": [[0, 0], [1, 0], [1, 1]], "heading": "Down"}
    (work / "run" / "plan.json").write_text(json.dumps(plan))
    assert main(["calibrate", "fit", *PAPER, "--plan", "run", "--json", "--out", "c.toml"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out[out.index("{"):])
    ends = data["residuals"]["plan_end_point"]
    assert ends["route"] == ["Down", "Right"] and ends["fixed"]["counts"][0] == ["forward", 9]


def snapshot(folder: Path):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("args", [
    [*PAPER[:1], "0", *PAPER[2:]],  # zero distance
    [*PAPER[:1], "-50", *PAPER[2:]],  # negative
    [*PAPER[:5], "nan", *PAPER[6:]],  # NaN yaw
    [*PAPER[:3], "0", *PAPER[4:]],  # zero calls
    [*PAPER[:3], "2.5", *PAPER[4:]],  # fractional calls
    PAPER[:-2],  # missing --right-calls
    [*PAPER, "--cell-cm", "-1"],
    [*PAPER, "--lateral-cm", "inf"],
    [*PAPER, "--date", "yesterday"],
    [*PAPER, "--profile", "missing.toml"],
    [*PAPER, "--plan", "nowhere"],
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(work, capsys, args):
    (work / "keep.txt").write_text("x")
    before = snapshot(work)
    assert main(["calibrate", "fit", *args, "--out", "cal.toml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert snapshot(work) == before


def test_never_over_its_input_nor_a_file_it_did_not_write(work, capsys):
    src = work / "robot.toml"
    src.write_text(Path(DEFAULT_PROFILE).read_text())
    mine = work / "notes.toml"
    mine.write_text("# my notes\n")
    for out in ("robot.toml", "./robot.toml", "notes.toml", "."):
        assert main(["calibrate", "fit", *PAPER, "--profile", "robot.toml", "--out", out]) == 2
    (work / "link.toml").symlink_to(src)
    assert main(["calibrate", "fit", *PAPER, "--profile", "robot.toml", "--out", "link.toml"]) == 2
    assert src.read_text() == Path(DEFAULT_PROFILE).read_text() and mine.read_text() == "# my notes\n"
    assert capsys.readouterr().err.count("error: ") == 5


def test_a_named_gait_sets_counts_go_into_its_own_table(work, capsys):
    base = load_profile(DEFAULT_PROFILE)
    assert main(["calibrate", "fit", *PAPER, "--gait-set", "paper", "--out", "cal.toml"]) == 0
    p = load_profile(work / "cal.toml")
    assert p.measured.gait_set == "paper"
    assert (p.turn_calls_per_90, p.forward_multiplier) == (base.turn_calls_per_90, base.forward_multiplier)
    q = p.with_gait_set("paper")
    assert (q.turn_calls_per_90, q.forward_multiplier) == ((9, 9), 9)
    paper_map = str(Path(__file__).resolve().parents[2] / "examples" / "maps" / "paper_4x4.txt")
    assert main(["run", "--map", paper_map, "--profile", "cal.toml", "--gait-set", "paper", "--out", "a"]) == 0
    assert json.loads((work / "a" / "plan.json").read_text())["counts"] == "diffused"
    # the default set was not measured: fixed counts, no end-point prediction
    assert main(["run", "--map", paper_map, "--profile", "cal.toml", "--out", "b"]) == 0
    b = json.loads((work / "b" / "plan.json").read_text())
    assert b["counts"] == "fixed" and b["predicted_end_point_error"] is None
    capsys.readouterr()
    assert main(["calibrate", "fit", *PAPER, "--gait-set", "nosuch", "--out", "x.toml"]) == 2
    assert "nosuch" in capsys.readouterr().err and not (work / "x.toml").exists()


def test_the_three_profile_writers_keep_gridwalks_marks_newest_first_and_bounded():
    """`robot trim`, `calibrate fit` and `calibrate twin` each put what they did on the first line and keep the
    marks of the profile they read below it (newest first), MARK_HISTORY lines at most."""
    from gridwalk.calibrate import twinfit
    from gridwalk.calibrate.fit import MARK, MARK_HISTORY, calibrated_profile_text
    from gridwalk.link.trim import trimmed_profile_text
    from gridwalk.robot.profile import parse_profile

    def marks(text):
        lines = text.split("\n")
        return [ln[len(MARK) + 1:] for ln in lines[:next(i for i, ln in enumerate(lines) if not ln.startswith(MARK))]]

    shipped = Path(DEFAULT_PROFILE).read_text()
    t1 = trimmed_profile_text(shipped, [0.5] + [0.0] * 11, {0: 0.5}, "paper_quadruped.toml", "2026-12-01")
    f = fit(Measurements(50.0, 10, 100.0, 10, 100.0, 10, on="2026-12-02"), 455.0)
    t2 = calibrated_profile_text(t1, f, "trimmed.toml")
    tw = twinfit.TwinFit(names=("servo_kp_nm_per_rad",), values={"servo_kp_nm_per_rad": 2.0}, start={},
                         ranges={"servo_kp_nm_per_rad": (0.7, 2.6)}, figures={}, target=None, used=("left_deg",),
                         unreached={}, at_bound=(), evaluations=0, cost=0.0, stderr={})
    t3 = twinfit.fitted_profile_text(t2, tw, "calibrated.toml", "2026-12-03")
    assert marks(t3) == ["calibrated.toml with the twin fitted on 2026-12-03 by `gridwalk calibrate twin`",
                         "trimmed.toml calibrated on 2026-12-02 by `gridwalk calibrate fit`",
                         "paper_quadruped.toml trimmed on 2026-12-01 by `gridwalk robot trim`"]
    assert t3.split("\n")[3] == shipped.split("\n")[0]  # then the shipped profile's own text, as it was
    t4 = trimmed_profile_text(t3, [1.0] + [0.0] * 11, {0: 1.0}, "twinned.toml", "2026-12-04")
    assert marks(t4)[0].startswith("twinned.toml trimmed on 2026-12-04") and marks(t4)[1:] == marks(t3)
    p = parse_profile(tomllib.loads(t4))
    assert p.servos.trim_deg[0] == 1.0 and p.forward_multiplier == 9  # every writer's values kept
    text = t4
    for k in range(10):  # ten more calibrations: the newest MARK_HISTORY marks stay, the oldest go
        text = calibrated_profile_text(text, f, f"c{k}.toml")
    assert len(marks(text)) == MARK_HISTORY and marks(text)[0].startswith("c9.toml calibrated")
    assert marks(text)[-1].startswith(f"c{10 - MARK_HISTORY}.toml") and tomllib.loads(text) == tomllib.loads(t4) | \
        {"calibration": tomllib.loads(text)["calibration"]}

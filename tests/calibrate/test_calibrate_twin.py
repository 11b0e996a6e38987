"""calibrate twin: the sensitivity rule, the bounded fit, recovery of a twin's own parameters, Fig. 6."""

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gridwalk.calibrate import fig6, twinfit
from gridwalk.calibrate.twinfit import FIGURES, Target
from gridwalk.cli import main
from gridwalk.robot import DEFAULT_PROFILE, load_profile

TOL = {"forward_mm": 0.5, "lateral_mm": 0.5, "left_deg": 0.2, "right_deg": 0.2}


def sens_of(columns: dict, fell=()):
    """A sensitivity study with given scaled effects (figure order FIGURES)."""
    return {"base": {f: 0.0 for f in FIGURES}, "calls": 3,
            "rows": [{"name": n, "range": [0, 1], "value": 0.5, "effect": dict(zip(FIGURES, c)),
                      "low": {f: 0.0 for f in FIGURES}, "high": {f: 0.0 for f in FIGURES}, "fell": n in fell}
                     for n, c in columns.items()]}


def test_choose_keeps_only_what_the_figures_can_tell_apart():
    s = sens_of({
        "kp": (-20, 0, 100, 100),  # scales both turns (and a little forward)
        "friction": (1, 0, -30, -30),  # nearly kp's direction: not separately identifiable
        "clock": (-5, 0, -2, 25),  # turns left and right differently
        "mass": (0.3, 0.2, 0.1, 0.1),  # under one tolerance over its whole range
        "wobbly": (0, 0, 500, -500),  # falls at an end of its range
    }, fell={"wobbly"})
    picked = [p["name"] for p in twinfit.choose(s)]
    assert picked[:2] == ["kp", "clock"] and "friction" not in picked[:2] and "mass" not in picked
    assert "wobbly" not in picked
    assert [p["name"] for p in twinfit.choose(s, k=1)] == ["kp"]
    # with only the forward figure to fit, one parameter at most
    assert len(twinfit.choose(s, figures=("forward_mm",))) == 1


@pytest.fixture
def fake_twin(monkeypatch):
    """A smooth stand-in for the twin: forward 80..100 mm over kp's range (never 50), turns 2..14 deg."""
    prof = load_profile(DEFAULT_PROFILE)

    def figures(profile, overrides=None, calls=3, forward_calls=10, figures=FIGURES):
        v = {**profile.twin.as_dict(), **(overrides or {})}
        kp, clock = v["servo_kp_nm_per_rad"], v["pwm_clock_error"]
        u = (kp - 0.7) / 1.9
        return {"forward_mm": 100 - 20 * u, "lateral_mm": 3.0, "left_deg": 2 + 12 * u - 40 * clock,
                "right_deg": 2 + 12 * u + 40 * clock, "fell": False}

    monkeypatch.setattr(twinfit, "twin_figures", figures)
    return prof, figures


def target(values):
    return Target({**{f: 0.0 for f in FIGURES}, **values}, TOL, 10)


def test_the_fit_reproduces_reachable_figures_and_stays_in_range(fake_twin):
    prof, figures = fake_twin
    want = figures(prof, {"servo_kp_nm_per_rad": 2.0, "pwm_clock_error": 0.01})
    fit = twinfit.fit_twin(prof, ["servo_kp_nm_per_rad", "pwm_clock_error"], target(want),
                           figures=("left_deg", "right_deg"))
    assert fit.values["servo_kp_nm_per_rad"] == pytest.approx(2.0, abs=0.02)
    assert fit.values["pwm_clock_error"] == pytest.approx(0.01, abs=0.001)
    assert "left_deg" not in fit.unreached and "right_deg" not in fit.unreached
    # a forward figure no plausible twin walks: said so, by how much, and kp stays on its range
    fit = twinfit.fit_twin(prof, ["servo_kp_nm_per_rad"], target({**want, "forward_mm": 50.0}),
                           figures=("forward_mm",))
    lo, hi = fit.ranges["servo_kp_nm_per_rad"]
    assert lo <= fit.values["servo_kp_nm_per_rad"] <= hi and "servo_kp_nm_per_rad" in fit.at_bound
    assert fit.unreached["forward_mm"]["gap"] == pytest.approx(30.0, abs=0.5)


def test_reachable_drops_what_no_plausible_twin_reaches(fake_twin):
    prof, figures = fake_twin
    tg = target({"forward_mm": 50.0, "lateral_mm": 3.0, "left_deg": 10.0, "right_deg": 9.0})
    s = twinfit.sensitivity(prof, tg, names=["servo_kp_nm_per_rad", "pwm_clock_error"])
    assert twinfit.reachable(s, tg) == ("lateral_mm", "left_deg", "right_deg")


def test_fitted_profile_keeps_everything_else(tmp_path, fake_twin):
    import tomllib

    prof, figures = fake_twin
    fit = twinfit.fit_twin(prof, ["servo_kp_nm_per_rad"], target(figures(prof, {"servo_kp_nm_per_rad": 2.0})),
                           figures=("left_deg",))
    text = Path(DEFAULT_PROFILE).read_text()
    new = twinfit.fitted_profile_text(text, fit, "paper_quadruped.toml", "2026-12-15")
    a, b = tomllib.loads(text), tomllib.loads(new)
    got = b["twin"].pop("servo_kp_nm_per_rad")
    old = a["twin"].pop("servo_kp_nm_per_rad")
    assert a == b and got["range"] == old["range"] and "calibrate twin 2026-12-15" in got["source"]
    assert got["value"] == pytest.approx(2.0, abs=0.02)
    assert new.startswith("# gridwalk calibrated profile:")


def test_the_twin_recovers_its_own_parameter():
    """A twin run made with a PCA9685 clock 2 % fast (the profile's other values): the fit from 0 finds it again.
    (On the shipped gait set the clock error is what moves the turns; the servo gain hardly does: docs.)"""
    prof = load_profile(DEFAULT_PROFILE)
    made = twinfit.twin_figures(prof, {"pwm_clock_error": 0.02}, calls=1, figures=("left_deg", "right_deg"))
    fit = twinfit.fit_twin(prof, ["pwm_clock_error"], target({k: made[k] for k in ("left_deg", "right_deg")}),
                           figures=("left_deg", "right_deg"), calls=1, max_nfev=12)
    se = fit.stderr["pwm_clock_error"]
    assert abs(fit.values["pwm_clock_error"] - 0.02) <= max(2 * se, 0.002) and se < 0.01
    assert abs(fit.figures["left_deg"] - made["left_deg"]) <= TOL["left_deg"]


def test_fig6_walk_rules():
    rows = ("SFFF", "FHFH", "FFFH", "HFFG")
    from gridwalk.motion import plan_motion

    steps = plan_motion([1, 1, 2, 1, 2, 2], forward_multiplier=9, turn_calls=(9, 9), mode="paper")
    exact = {"forward": (455 / 9, 0.0, 0.0), "turn_left": (0.0, 0.0, 10.0), "turn_right": (0.0, 0.0, -10.0),
             "stand": (0.0, 0.0, 0.0)}
    assert fig6.walk(rows, (0, 0), (3, 3), steps, exact, "Down", 455.0, (0, 0, 0))["outcome"] == "reached_goal"
    short = {**exact, "forward": (455 / 18, 0.0, 0.0)}  # half way per cell: ends in (1, 1), an obstacle
    assert fig6.walk(rows, (0, 0), (3, 3), steps, short, "Down", 455.0, (0, 0, 0))["outcome"] == "hit_obstacle"
    # a start heading 30 deg off takes it off the grid
    assert fig6.walk(rows, (0, 0), (3, 3), steps, exact, "Down", 455.0, (0, 0, -30.0))["outcome"] in (
        "left_grid", "hit_obstacle")


@pytest.mark.parametrize("extra, why", [
    ([], "measured per-call figures"),  # the shipped profile is not calibrated
    (["--params", "nonsense"], "--params"),
    (["--fig6-trials", "-1"], "--fig6-trials"),
])
def test_twin_bad_input_is_refused_before_any_simulation(tmp_path, monkeypatch, capsys, extra, why):
    monkeypatch.chdir(tmp_path)
    prof = str(DEFAULT_PROFILE)
    if extra:  # a calibrated copy, so that only the flag is wrong
        assert main(["calibrate", "fit", "--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100",
                     "--left-calls", "10", "--right-deg", "100", "--right-calls", "10", "--out", "p2.toml"]) == 0
        prof = "p2.toml"
    capsys.readouterr()
    monkeypatch.setattr(twinfit, "twin_figures", lambda *a, **k: pytest.fail("simulated before refusing"))
    assert main(["calibrate", "twin", "--profile", prof, "--out", "p3.toml", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and why in err and err.count("\n") == 1
    assert not (tmp_path / "p3.toml").exists() and not (tmp_path / "p3-twin").exists()
    assert main(["calibrate", "twin", "--profile", prof, "--out", prof]) == 2  # never over its input


def test_without_mujoco_every_twin_command_says_how_to_get_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["calibrate", "fit", "--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100",
                 "--left-calls", "10", "--right-deg", "100", "--right-calls", "10", "--out", "p2.toml"]) == 0
    assert main(["run", "--map", "4x4", "--out", "run", "--no-report", "--quiet"]) == 0
    capsys.readouterr()
    monkeypatch.setitem(__import__("sys").modules, "mujoco", None)  # `import mujoco` raises ImportError
    for argv in (["calibrate", "twin", "--profile", "p2.toml", "--out", "p3.toml"], ["twin", "run"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err == "error: the twin needs MuJoCo: pip install 'gridwalk[twin]'\n", (argv, err)
    assert not (tmp_path / "p3.toml").exists() and not (tmp_path / "run" / "twin").exists()

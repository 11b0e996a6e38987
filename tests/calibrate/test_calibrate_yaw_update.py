"""The forward-yaw update from several measured runs (`calibrate.fit.yaw_update`) on plain numbers, and the
record of runs a calibrated profile carries (`[calibration] forward_yaw_runs`): used by the next fit, refused
with one `error:` line when it is malformed or does not describe the profile's correction."""
import tomllib
from pathlib import Path

import pytest

from gridwalk.calibrate.fit import YAW_CONVERGED, YAW_MAX_RUNS, yaw_update
from gridwalk.cli import main
from gridwalk.robot import load_profile

RUN = ["--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100", "--left-calls", "10",
       "--right-deg", "95", "--right-calls", "10", "--date", "2026-12-15"]


def _walk(c, gain=0.5, b=1.66):
    """A linear robot: yaw per call for correction c."""
    return gain * c + b


def test_two_rounds_converge_on_a_linear_robot_of_gain_one_half():
    b = 1.2  # yaw per call with no correction
    runs = [(0.0, _walk(0.0, b=b))]
    c1 = yaw_update(runs, scatter=0.0).new  # one run: today's c - y
    assert c1 == pytest.approx(-1.2)
    runs.append((c1, _walk(c1, b=b)))  # the second run yaws +0.6: half answered
    up = yaw_update(runs, scatter=0.0)  # exact readings: the secant
    assert up.gain == pytest.approx(0.5) and up.secant == pytest.approx(0.5) and up.runs == 2
    assert up.new == pytest.approx(-2.4, abs=1e-4) and abs(_walk(up.new, b=b)) < 1e-3 and not up.capped
    # Robot 3's figures on a linear robot of gain 1/2 want -3.32: capped at -3.
    runs = [(0.0, 1.66), (-1.66, _walk(-1.66))]
    up = yaw_update(runs, scatter=0.0)
    assert up.capped and up.new == -3.0


def test_with_the_staircases_scatter_the_gain_is_shrunk_toward_one():
    # Robot 3 of bench_fast --calibrated: +1.66 with none, +0.85 with -1.66 (runs alone: gain 0.49).
    up = yaw_update([(0.0, 1.66), (-1.66, 0.85)])
    assert up.secant == pytest.approx(0.488, abs=1e-3) and 0.8 < up.gain < 0.95
    assert up.new == pytest.approx(-0.83 - 1.255 / up.gain, abs=1e-3)


@pytest.mark.parametrize("c, y", [(0.0, 1.8), (-1.2, 0.7), (2.0, -0.9), (0.0, -0.31)])
def test_one_run_is_todays_update(c, y):
    up = yaw_update([(c, y)])
    assert up.new == pytest.approx(round(c - y, 4)) and up.gain == 1.0 and up.secant is None and up.runs == 1


def test_a_run_within_the_threshold_keeps_its_correction():
    up = yaw_update([(0.0, 1.66), (-1.9, YAW_CONVERGED - 0.01)])
    assert up.converged and up.new == -1.9
    assert not yaw_update([(0.0, 1.66), (-1.9, YAW_CONVERGED)]).converged


def test_after_the_last_run_the_best_measured_correction_is_kept():
    runs = [(0.0, 0.97), (-0.97, 0.41), (-1.24, 0.33), (-1.5, 0.45), (-1.3, 0.31)]  # none within 0.3
    assert YAW_MAX_RUNS == 5
    up = yaw_update(runs)
    assert up.best and not up.converged and up.new == -1.3
    assert yaw_update(runs[:3], max_runs=3).new == -1.24
    assert not yaw_update(runs[:4]).best  # fewer runs: the line's zero


def test_the_gain_is_clamped_and_the_result_capped():
    # Runs that say the robot barely answers (gain 0.1): without scatter the gain is clamped to 0.5.
    up = yaw_update([(0.0, 1.0), (-1.0, 0.9)], scatter=0.0)
    assert up.secant == pytest.approx(0.1) and up.gain == 0.5
    assert up.new == pytest.approx(-0.5 - 0.95 / 0.5) and not up.capped
    # ... or a gain of 10: clamped to 2.
    assert yaw_update([(0.0, 1.0), (-0.1, 0.0)], scatter=0.0, converged=0.0).gain == 2.0
    # A wrong-signed answer (the yaw grew when corrected) is clamped to the smallest gain, never reversed.
    assert yaw_update([(0.0, 1.0), (-1.0, 1.5)], scatter=0.0).gain == 0.5
    up = yaw_update([(0.0, 2.5), (-2.5, 1.5)], scatter=0.0)
    assert up.capped and up.new == -3.0
    up = yaw_update([(0.0, -2.9), (2.9, -1.0)])
    assert up.capped and up.new == 3.0


def test_the_same_correction_walked_twice_averages_its_readings():
    up = yaw_update([(-1.0, 0.6), (-1.0, 0.4)])
    assert up.secant is None and up.gain == 1.0 and up.new == pytest.approx(-1.5)


def _fit(tmp_path, name, *extra, profile=None):
    out = tmp_path / name
    argv = ["calibrate", "fit", *RUN, *extra, "--out", str(out)] + (["--profile", str(profile)] if profile else [])
    return main(argv), out


def test_the_second_fit_uses_the_recorded_run(tmp_path, capsys):
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "16.6")
    assert rc == 0
    t = tomllib.loads(p2.read_text())["calibration"]["forward_yaw_runs"]
    assert t["value"] == [{"on": "2026-12-15", "gait_set": "standard", "calls": 10, "walked_deg": 0.0,
                           "yaw_deg_per_call": 1.66, "wrote_deg": -1.66}]
    rc, p3 = _fit(tmp_path, "p3.toml", "--forward-yaw-deg", "8.5", profile=p2)
    out = capsys.readouterr().out
    assert rc == 0 and "from the 2 recorded runs of this gait set" in out and "walk the calibration run again" in out
    p = load_profile(p3)
    want = yaw_update([(0.0, 1.66), (-1.66, 0.85)], reading=2.0 / 10 / 12 ** 0.5).new
    assert p.gait.forward_yaw_correction_deg == pytest.approx(want)
    assert [r.walked_deg for r in p.measured.yaw_runs] == [0.0, -1.66]
    # A third run within the threshold: kept, converged.
    rc, p4 = _fit(tmp_path, "p4.toml", "--forward-yaw-deg", "2", profile=p3)
    assert rc == 0 and "converged, no further run needed" in capsys.readouterr().out
    assert load_profile(p4).gait.forward_yaw_correction_deg == pytest.approx(want)


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


@pytest.mark.parametrize("old, new, says", [
    ("wrote_deg = -1.66", "wrote_deg = -1.5", "the record is not this correction's"),  # edited correction
    ('walked_deg = 0.0', 'walked_deg = "x"', "walked_deg must be a number"),
    ('walked_deg = 0.0', 'walked_deg = 7.0', "walked_deg must be a number within +-3"),
    ('on = "2026-12-15"', 'on = "yesterday"', ".on must be a date"),
    ('calls = 10, ', '', "must be a table of on, gait_set, calls"),
    ('gait_set = "standard"', 'gait_set = "no such"', "gait_set must be a gait set name"),
])
def test_a_bad_or_inconsistent_record_is_one_error(tmp_path, capsys, old, new, says):
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "16.6")
    assert rc == 0
    capsys.readouterr()
    _edit(p2, old, new)
    rc, p3 = _fit(tmp_path, "p3.toml", "--forward-yaw-deg", "8.5", profile=p2)
    err = capsys.readouterr().err
    assert rc == 2 and not p3.exists()
    assert err.startswith("error: ") and says in err and len(err.strip().splitlines()) == 1


def test_an_edited_correction_is_refused_and_restart_starts_anew(tmp_path, capsys):
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "16.6")
    _edit(p2, "forward_yaw_correction_deg = { value = -1.66", "forward_yaw_correction_deg = { value = -1.0")
    rc, p3 = _fit(tmp_path, "p3.toml", "--forward-yaw-deg", "8.5", profile=p2)
    assert rc == 2 and not p3.exists() and "edited by hand?" in capsys.readouterr().err
    rc, p3 = _fit(tmp_path, "p3.toml", "--forward-yaw-deg", "8.5", "--forward-yaw-restart", profile=p2)
    assert rc == 0 and load_profile(p3).gait.forward_yaw_correction_deg == pytest.approx(-1.85)
    assert [r.walked_deg for r in load_profile(p3).measured.yaw_runs] == [-1.0]


def test_two_runs_in_the_twin_go_through_the_users_second_fit():
    """calibration_rounds: the second run is walked with the first fit's profile and fitted with the run it
    records, as `calibrate fit --profile P2` fits it (fit_profile), so its correction is yaw_update's of both."""
    import numpy as np

    from gridwalk.calibrate.twin_robot import calibration_rounds

    p = load_profile().with_gait_set("fast")
    zero = np.zeros(12)
    zero[2::3] = [-0.64, 0.58, 0.74, 1.03]  # bench_fast robot 3's hip-roll residuals
    fitted = {"servo_kp_nm_per_rad": 1.695618, "pwm_clock_error": -0.002688, "friction": 0.63}
    out = list(calibration_rounds(p, zero, fitted, forward_calls=4, turn_calls=1, rounds=2))
    (p1, f1) = out[0]
    assert abs(f1.yaw_per_call) > 0.5 and not f1.yaw_update.converged  # so a second run is walked
    assert len(out) == 2
    p2, f2 = out[1]
    c0 = p.gait.forward_yaw_correction_deg or 0.0  # what the shipped set carries
    assert p1.gait_set == p2.gait_set == "fast" and f1.yaw_update.runs == 1
    assert p1.gait.forward_yaw_correction_deg == pytest.approx(c0 - f1.yaw_per_call, abs=1e-4)  # one run: c - y
    assert [r.walked_deg for r in p2.measured.yaw_runs] == [c0, p1.gait.forward_yaw_correction_deg]
    runs = [(r.walked_deg, r.yaw_deg_per_call) for r in p2.measured.yaw_runs]
    want = yaw_update(runs, reading=2.0 / 4 / 12 ** 0.5).new
    assert f2.yaw_update.runs == 2 and p2.gait.forward_yaw_correction_deg == pytest.approx(want, abs=1e-4)
    assert abs(f2.yaw_per_call) < abs(f1.yaw_per_call)  # the first correction helped


FAST = ["--forward-cm", "46", "--forward-calls", "10", "--left-calls", "3", "--right-calls", "3", "--gait-set", "fast",
        "--date", "2026-12-15"]


def test_a_coarse_turn_gets_its_angle_and_the_next_fit_uses_the_record(tmp_path, capsys):
    """The fast set's turn (3 calls per 90 deg): a left turn 5.9 deg short per 90 gets a larger commanded angle
    (calibrate.turn_angle, the counts kept); a right turn within 2 deg keeps its angle; both runs recorded."""
    from gridwalk.calibrate.turn_angle import turn_angle_update

    p1, p2 = tmp_path / "p1.toml", tmp_path / "p2.toml"
    argv = ["calibrate", "fit", *FAST, "--left-deg", "84.1", "--right-deg", "88.2", "--out", str(p1)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "turn angle left (turn_angle_deg): 28.092 deg commanded" in out and "right (turn_angle_right_deg): kept" in out
    g = load_profile(p1).with_gait_set("fast")
    want = turn_angle_update([(26.25, 84.1 / 3)], 3, (20.0, 34.0)).angle_deg
    assert g.gait.turn_angle_deg == want and g.gait.turn_angle_right_deg == 26.25 and g.turn_calls_per_90 == (3, 3)
    (run,) = g.measured.turn_runs
    assert run.walked_angles == (26.25, 26.25) and run.wrote_angles == (want, 26.25)
    # The second run walked with it turns 92 deg left: one step from both runs (they bracket 90).
    argv = ["calibrate", "fit", *FAST, "--left-deg", "92.5", "--right-deg", "88.2", "--profile", str(p1), "--out", str(p2)]
    assert main(argv) == 0
    g2 = load_profile(p2).with_gait_set("fast")
    assert g2.gait.turn_angle_deg == turn_angle_update([(26.25, 84.1 / 3), (want, 92.5 / 3)], 3, (20.0, 34.0)).angle_deg
    assert len(g2.measured.turn_runs) == 2
    # The standard set (9-10 calls per 90 deg) keeps its angle: its counts are fine enough.
    p3 = tmp_path / "p3.toml"
    assert main(["calibrate", "fit", *RUN, "--out", str(p3)]) == 0
    assert "turn_angle_runs" not in p3.read_text() and load_profile(p3).gait.turn_angle_deg == 14.0


def test_an_edited_turn_angle_is_refused(tmp_path, capsys):
    p1, p2 = tmp_path / "p1.toml", tmp_path / "p2.toml"
    assert main(["calibrate", "fit", *FAST, "--left-deg", "84.1", "--right-deg", "88.2", "--out", str(p1)]) == 0
    _edit(p1, "turn_angle_deg = { value = 28.092", "turn_angle_deg = { value = 27.0")
    capsys.readouterr()
    rc = main(["calibrate", "fit", *FAST, "--left-deg", "92.5", "--right-deg", "88.2", "--profile", str(p1),
               "--out", str(p2)])
    err = capsys.readouterr().err
    assert rc == 2 and not p2.exists() and "last recorded turn run" in err and len(err.strip().splitlines()) == 1

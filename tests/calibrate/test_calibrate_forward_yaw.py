"""The forward yaw, calibrated: `calibrate fit --forward-yaw-deg A` gives the gait set a
`forward_yaw_correction_deg` (-A / N, added to the one it had, capped at 3 deg), the forward creep turns back by
it (reverse too, the same way), and in the twin a robot with hip-roll zero errors calibrated that way yaws far less."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from gridwalk.cli import main
from gridwalk.robot import gait, load_profile, nominal_motion
from gridwalk.robot.checks import servo_limit_violations
from gridwalk.robot.stability import gait_stability

PACKAGED = Path(__file__).resolve().parents[2] / "src/gridwalk/robot/profiles/paper_quadruped.toml"
RUN = ["--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100", "--left-calls", "10",
       "--right-deg", "95", "--right-calls", "10"]


def _fit(tmp_path, name, *extra, profile=None):
    out = tmp_path / name
    argv = ["calibrate", "fit", *RUN, *extra, "--out", str(out)] + (["--profile", str(profile)] if profile else [])
    return main(argv), out


def _correction(path, table=("gait",)):
    t = tomllib.loads(path.read_text())
    for k in table:
        t = t[k]
    return t.get("forward_yaw_correction_deg")


def test_fit_writes_the_correction_and_it_adds_up(tmp_path, capsys):
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "18")
    assert rc == 0
    out = capsys.readouterr().out
    assert "forward yaw: +1.800 deg per call" in out and "forward_yaw_correction_deg -1.800" in out
    c = _correction(p2)
    assert c["value"] == -1.8 and c["range"] == [-3.0, 3.0]
    cal = tomllib.loads(p2.read_text())["calibration"]["forward_yaw_deg_per_call"]
    assert cal["value"] == 1.8 and cal["range"] == [1.6, 2.0]
    p = load_profile(p2)
    assert p.gait.forward_yaw_correction_deg == -1.8 and p.measured.forward_yaw_deg_per_call == 1.8
    assert p.with_gait_set("paper").gait.forward_yaw_correction_deg is None  # a set's own, never inherited
    # The run is recorded with the correction it was walked with and the one the fit wrote.
    assert [(r.walked_deg, r.yaw_deg_per_call, r.wrote_deg, r.gait_set) for r in p.measured.yaw_runs] == [
        (0.0, 1.8, -1.8, "standard")]
    # Measured again with the corrected gait: the two runs' line (gain (-0.3 - 1.8) / -1.8 = 1.17, shrunk toward
    # 1 by the staircase's scatter: 1.05) has its zero at -0.9 - 0.75 / 1.05 ...
    rc, p3 = _fit(tmp_path, "p3.toml", "--forward-yaw-deg", "-3", profile=p2)
    assert rc == 0 and _correction(p3)["value"] == pytest.approx(-1.616, abs=0.001)
    assert "from the 2 recorded runs" in capsys.readouterr().out
    assert len(load_profile(p3).measured.yaw_runs) == 2
    # ... and with --forward-yaw-restart only this run counts: what is left adds to the correction, as one run.
    rc, p4 = _fit(tmp_path, "p4.toml", "--forward-yaw-deg", "-3", "--forward-yaw-restart", profile=p2)
    assert rc == 0 and _correction(p4)["value"] == -1.5 and len(load_profile(p4).measured.yaw_runs) == 1
    # Without the flag nothing of it is written.
    rc, plain = _fit(tmp_path, "plain.toml")
    doc = tomllib.loads(plain.read_text())
    assert rc == 0 and "forward_yaw_correction_deg" not in doc["gait"]
    assert not any(k.startswith("forward_yaw") for k in doc["calibration"])
    assert "forward_yaw_correction_deg" not in doc["gait"]["sets"]["fast"]  # (the shipped profile's comments name it)


def test_fit_caps_the_correction_and_names_the_cure(tmp_path, capsys):
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "-45")
    assert rc == 0 and _correction(p2)["value"] == 3.0
    out = capsys.readouterr().out
    assert "CAPPED" in out and "gridwalk robot trim" in out
    assert load_profile(p2).gait.forward_yaw_correction_deg == 3.0


@pytest.mark.parametrize("value", ["nan", "inf", "180", "-200"])
def test_bad_forward_yaw_is_refused(tmp_path, capsys, value):
    rc, out = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", value)
    assert rc == 2 and not out.exists()
    err = capsys.readouterr().err
    assert err.startswith("error: --forward-yaw-deg") and len(err.strip().splitlines()) == 1


def test_a_gait_sets_correction_goes_to_its_table(tmp_path):
    doc = tomllib.loads(PACKAGED.read_text())
    doc["gait"]["sets"]["quick"] = {"foot_sub_move_ms": 20}
    src = tmp_path / "robot.toml"
    src.write_text(tomli_w.dumps(doc))
    rc, p2 = _fit(tmp_path, "p2.toml", "--forward-yaw-deg", "10", "--gait-set", "quick", profile=src)
    assert rc == 0
    assert _correction(p2, ("gait", "sets", "quick"))["value"] == -1.0 and _correction(p2) is None
    p = load_profile(p2)
    assert p.gait.forward_yaw_correction_deg is None
    assert p.with_gait_set("quick").gait.forward_yaw_correction_deg == -1.0


@pytest.mark.parametrize("c", [-3.0, -1.0, 2.5])
def test_the_corrected_creep_turns_by_it_within_the_limits(c):
    from dataclasses import replace

    p0 = load_profile()
    p = replace(p0, gait=replace(p0.gait, forward_yaw_correction_deg=c))
    fwd, rev = nominal_motion(p, gait(p, "forward")), nominal_motion(p, gait(p, "reverse"))
    # Reverse turns the same way: a robot's reverse yaw has the sign of its forward yaw.
    assert fwd.yaw_deg == pytest.approx(c, abs=5e-3) and rev.yaw_deg == pytest.approx(c, abs=5e-3)
    assert rev.dx_mm == pytest.approx(-105.0, abs=0.05)
    assert fwd.dx_mm == pytest.approx(105.0, abs=0.05) and abs(fwd.dy_mm) < 0.05 and fwd.slip_mm < 0.05
    for name in ("forward", "reverse"):
        st = gait_stability(p, name)
        assert st.max_lifted <= 1 and st.tick_margin_mm > 14.5
    assert servo_limit_violations(p) == []
    assert np.array_equal(gait(p, "turn_left").feet, gait(p0, "turn_left").feet)  # the turns are untouched


def test_calibrating_in_the_twin_cures_a_robots_forward_yaw(tmp_path):
    """A robot with hip-roll zero errors (sigma 1 deg, fixed), on a fast creep (300 ms body moves): its
    calibration run in the twin, fitted as a user's, gives a correction that takes most of the yaw away."""
    from gridwalk.calibrate.twin_robot import yaw_before_after

    doc = tomllib.loads(PACKAGED.read_text())
    doc["gait"]["sets"]["quick"] = {"foot_sub_move_ms": 20, "lift_height_mm": 17.0, "body_move_ms": 300,
                                    "turn_angle_deg": 26.0, "turn_pre_rotate": 0.5, "turn_margin_mm": 12.0,
                                    "turn_body_move_ms": 200, "turn_lift_mm": 20.0}
    src = tmp_path / "robot.toml"
    src.write_text(tomli_w.dumps(doc))
    p = load_profile(src).with_gait_set("quick")
    zero = np.zeros(12)
    zero[2::3] = [0.91, 0.45, -0.54, 0.58]  # hip-roll servos of LF, LR, RF, RR
    fitted = {"servo_kp_nm_per_rad": 1.6956, "pwm_clock_error": -0.0026884}
    before, after, cal = yaw_before_after(p, zero, fitted, forward_calls=6)
    assert before > 2.0  # measured +2.9 deg per call
    assert abs(after) < 0.5 * abs(before)
    assert cal.gait_set == "quick" and math.isclose(cal.gait.forward_yaw_correction_deg, -before, abs_tol=1.0)
    assert cal.turn_calls_per_90 == (3, 3) and cal.measured.forward_yaw_deg_per_call is not None

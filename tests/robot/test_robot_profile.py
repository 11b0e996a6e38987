"""The robot profile: the paper robot's figures, and bad profiles refused with the field named."""
import math
import re
from pathlib import Path

import pytest
import tomli_w
import tomllib

from gridwalk.errors import UserError
from gridwalk.robot import DEFAULT_PROFILE, RobotProfile, load_profile

PACKAGED = Path(__file__).resolve().parents[2] / "src/gridwalk/robot/profiles/paper_quadruped.toml"


def test_default_profile_is_the_repository_file_and_the_packaged_one():
    assert DEFAULT_PROFILE.name == "paper_quadruped.toml"
    assert DEFAULT_PROFILE.parent.name == "robots"
    assert DEFAULT_PROFILE.resolve() == PACKAGED.resolve()


def test_paper_robot_matches_robot_md():
    p = load_profile()
    assert isinstance(p, RobotProfile)
    g = p.geometry
    assert (g.segment_mm, g.hip_offset_mm, g.toe_out_mm) == (50, 12, 20)
    assert (g.feet_spacing_x_mm, g.feet_spacing_y_mm) == (120, 120)
    assert (g.alpha0_deg, g.beta0_deg, g.leg_length_max_mm) == (30, 60, 100)
    assert g.L0_mm == pytest.approx(86.60, abs=0.005)
    assert math.degrees(g.gamma0_rad) == pytest.approx(11.70, abs=0.005)
    assert g.height0_mm == pytest.approx(96.55, abs=0.005)
    assert g.body_radius_mm == pytest.approx(84.85, abs=0.005)
    assert math.degrees(g.phi0_rad) == pytest.approx(45.0)
    s = p.servos
    assert s.channel == tuple(range(12))
    assert s.sign == (1, 1, -1, -1, -1, 1, -1, -1, -1, 1, 1, 1)
    assert s.neutral_deg == (90.0,) * 12 and s.trim_deg == (0.0,) * 12
    assert (p.pwm.i2c_address, p.pwm.frequency_hz, p.pwm.count_0deg, p.pwm.count_180deg) == (0x40, 60, 150, 600)
    # The authors' gaits are the "paper" set; the shipped default is "standard" (servo speed, exact reach).
    gp = p.with_gait_set("paper").gait
    assert (gp.step_length_mm, gp.lift_height_mm, gp.turn_angle_deg, gp.lean_mm) == (70, 30, 20, 20)
    assert (gp.body_move_ms, gp.foot_sub_move_ms, gp.touchdown_hold_ms, gp.ik) == (500, 100, 0, "paper")
    assert not gp.servo_limits
    assert p.with_gait_set("paper").turn_calls_per_90 == (10, 9)
    assert p.with_gait_set("paper").forward_multiplier == 9
    assert p.cell_size_mm == 455


def test_servo_speed_and_shipped_gait_set():
    p = load_profile()
    assert p.servos.max_speed_deg_s == 600 and p.servos.load_derating == 0.7
    assert p.servos.speed_limit_deg_s == pytest.approx(420)
    assert p.gait_set_names == ("standard", "paper") and p.gait_set == "standard" and p.ik == "exact"
    gp = p.gait
    assert gp.servo_limits and (gp.turn_angle_deg, gp.turn_lean, gp.lean_mm) == (14, 12, 14)
    assert gp.touchdown_hold_ms == 40
    # Estimated from the authors' counts, scaled by the nominal turn (20 / 14), until measured.
    assert p.turn_calls_per_90 == (14, 13) and p.forward_multiplier == 9
    assert p.with_gait_set("profile") == p and p.with_gait_set(None) == p


def _data():
    return tomllib.loads(PACKAGED.read_text())


def _write(tmp_path, data) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def _set(data, dotted, value):
    *parents, key = dotted.split(".")
    t = data
    for k in parents:
        t = t[k]
    if value is _DELETE:
        del t[key]
    else:
        t[key] = value


_DELETE = object()

BAD = [
    ("servos.max_speed_deg_s", {"value": 900.0, "range": [500.0, 750.0], "source": "x"},
     r"\[servos\]\.max_speed_deg_s value 900.0 is outside its stated range"),
    ("servos.load_derating", 1.5, r"\[servos\]\.load_derating must be <= 1"),
    ("ik", "approx", r"ik must be one of 'paper', 'exact'"),
    ("gait.sets.paper.ik", "x", r"\[paper\]\.ik must be one of"),
    ("gait.sets.paper.wobble", 1, r"\[paper\]\.wobble is not a known field"),
    ("gait.turn_angle_deg", 20.0, r"gait set 'standard'.*turn_left.*unreachable for leg"),
    ("gait.servo_limits", "yes", r"\[gait\]\.servo_limits must be true or false"),
    ("geometry.segment_mm", _DELETE, r"\[geometry\]\.segment_mm is missing"),
    ("geometry.segment_mm", "50", r"\[geometry\]\.segment_mm must be a number"),
    ("geometry.segment_mm", -1.0, r"\[geometry\]\.segment_mm must be > 0"),
    ("geometry.toe_out_mm", True, r"\[geometry\]\.toe_out_mm must be a number"),
    ("geometry.beta0_deg", 50.0, r"\[geometry\]\.beta0_deg must be 2 \* alpha0_deg"),
    ("geometry.leg_length_max_mm", 120.0, r"\[geometry\]\.leg_length_max_mm must be <= 2 \* segment_mm"),
    ("geometry.toe_out_mm", 200.0, r"\[geometry\]\.toe_out_mm must be <"),
    ("geometry.knee_mm", 3.0, r"\[geometry\]\.knee_mm is not a known field"),
    ("servos.sign", [1] * 11, r"\[servos\]\.sign must be a list of 12"),
    ("servos.sign", [1] * 11 + [2], r"\[servos\]\.sign\[11\] must be \+1 or -1"),
    ("servos.channel", [0] * 12, r"\[servos\]\.channel uses output 0 twice"),
    ("servos.channel", list(range(11)) + [16], r"\[servos\]\.channel\[11\] must be a PCA9685 output"),
    ("servos.neutral_deg", [90.0] * 11 + ["x"], r"\[servos\]\.neutral_deg\[11\] must be a number"),
    ("servos.min_deg", [100.0] + [10.0] * 11, r"\[servos\]\.trim_deg\[0\] puts the neutral pose at 90.0"),
    ("servos.max_deg", [5.0] + [170.0] * 11, r"\[servos\]\.min_deg\[0\] and max_deg\[0\] must satisfy"),
    ("servos.trim_deg", [85.0] + [0.0] * 11, r"\[servos\]\.trim_deg\[0\] puts the neutral pose at 175.0"),
    ("pwm.count_180deg", 100, r"\[pwm\]\.count_180deg must be > count_0deg"),
    ("pwm.count_0deg", 5000, r"\[pwm\]\.count_0deg must be <= 4095"),
    ("pwm.frequency_hz", 5.0, r"\[pwm\]\.frequency_hz must be >= 24"),
    ("pwm.i2c_address", 0x80, r"\[pwm\]\.i2c_address must be <= 119"),
    ("pwm.oscillator_hz", 25.0e6, r"\[pwm\]\.oscillator_hz must be an integer"),
    ("gait.tick_ms", 0, r"\[gait\]\.tick_ms must be >= 1"),
    ("gait.body_move_ms", 500.5, r"\[gait\]\.body_move_ms must be an integer"),
    ("gait.step_length_mm", 200.0, r"\[gait\]\.step_length_mm .* make gait 'forward' move \d+ .* unreachable"),
    ("gait.lift_height_mm", 95.0, r"lift_height_mm .* unreachable"),
    ("gait.turn_angle_deg", 80.0, r"\[gait\]\.turn_angle_deg .* make gait 'turn_left'"),
    ("calibration.forward_multiplier", 0, r"\[calibration\]\.forward_multiplier must be >= 1"),
    ("calibration.turn_calls_per_90_left", _DELETE, r"\[calibration\]\.turn_calls_per_90_left is missing"),
    ("calibration.cell_size_mm", 0.0, r"\[calibration\]\.cell_size_mm must be > 0"),
    ("schema", 2, r"schema must be 1"),
    ("name", 3, r"name must be a string"),
    ("gait", 3, r"gait must be a table"),
]


@pytest.mark.parametrize("field,value,pattern", BAD, ids=[f"{b[0]}={b[1]!r}"[:40] for b in BAD])
def test_bad_profile_names_the_field(tmp_path, field, value, pattern):
    data = _data()
    _set(data, field, value)
    path = _write(tmp_path, data)
    with pytest.raises(UserError) as e:
        load_profile(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg
    assert re.search(pattern, msg), msg


def test_unreadable_profiles(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        load_profile(tmp_path / "missing.toml")
    with pytest.raises(UserError, match="is a directory"):
        load_profile(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"name = \xff\n")
    with pytest.raises(UserError, match="not valid UTF-8"):
        load_profile(bad)
    bad.write_text("name = [\n")
    with pytest.raises(UserError, match="not valid TOML"):
        load_profile(bad)


def test_optional_trim_and_limits_default(tmp_path):
    data = _data()
    for key in ("trim_deg", "min_deg", "max_deg"):
        del data["servos"][key]
    p = load_profile(_write(tmp_path, data))
    assert p.servos.trim_deg == (0.0,) * 12
    assert (p.servos.min_deg, p.servos.max_deg) == ((0.0,) * 12, (180.0,) * 12)


def test_profile_is_hashable_and_trim_is_checked():
    p = load_profile()
    hash(p)
    q = p.with_trim([1.5] * 12)
    assert q.servos.trim_deg == (1.5,) * 12 and p.servos.trim_deg == (0.0,) * 12
    with pytest.raises(UserError, match=r"trim_deg\[0\]"):
        p.with_trim([90.0] + [0.0] * 11)

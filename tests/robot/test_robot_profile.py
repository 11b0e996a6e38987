"""The robot profile: the paper robot's figures, and bad profiles refused with the field named."""
import copy
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
import tomli_w
import tomllib

from gridwalk.errors import UserError
from gridwalk.cli import main
from gridwalk.robot import DEFAULT_PROFILE, RobotProfile, check_profile, load_profile, parse_profile
from gridwalk.robot.profile import ProfileNote, Provenance, profile_toml, set_value

PACKAGED = Path(__file__).resolve().parents[2] / "src/gridwalk/robot/profiles/paper_quadruped.toml"


def test_default_profile_is_the_packaged_one_and_robots_links_to_it():
    assert DEFAULT_PROFILE.name == "paper_quadruped.toml"
    assert DEFAULT_PROFILE.resolve() == PACKAGED.resolve()
    assert (PACKAGED.parents[4] / "robots" / "paper_quadruped.toml").resolve() == PACKAGED.resolve()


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
    assert p.gait_set_names == ("standard", "paper", "fast") and p.gait_set == "standard" and p.ik == "exact"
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
     r"\[servos\]\.max_speed_deg_s = 900.0 is outside its stated range"),
    ("servos.load_derating", 1.5, r"\[servos\]\.load_derating must be <= 1"),
    ("ik", "approx", r"ik must be one of 'paper', 'exact'"),
    ("gait.sets.paper.ik", "x", r"\[gait\.sets\.paper\]\.ik must be one of"),
    ("gait.sets.paper.wobble", 1, r"\[gait\.sets\.paper\]\.wobble is not a known field"),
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
    ("gait.tick_ms", 0, r"\[gait\]\.tick_ms must be >= 2"),
    ("gait.tick_ms", 1, r"\[gait\]\.tick_ms must be >= 2"),  # simavr: 55 % move-time error at 1 ms
    ("pwm.count_0deg", 10 ** 400, r"\[pwm\]\.count_0deg is too large \(401 digits\)"),
    ("geometry.segment_mm", -10 ** 400, r"\[geometry\]\.segment_mm is too large"),
    ("servos.neutral_deg", [10 ** 400] + [90.0] * 11, r"\[servos\]\.neutral_deg is too large"),
    ("name", "x */ static const int injected = 42; /*", r"name must be a letter then letters, digits"),
    ("name", 'a\n#include "/etc/passwd"\nb', r"name must be one line of printable text"),
    ("name", "", r"name must be a letter"),
    ("description", "red \x1b[31malert", r"description must be one line of printable text; it holds the control"),
    ("description", "x" * 2001, r"description must be one line of printable text; it is longer than 2000"),
    ("name", "p" * 65, r"name must be a letter"),
    ("gait.body_move_ms", 500.5, r"\[gait\]\.body_move_ms must be an integer"),
    ("gait.step_length_mm", 200.0, r"\[gait\]\.step_length_mm .* make gait 'forward' move \d+ .* unreachable"),
    ("gait.lift_height_mm", 95.0, r"lift_height_mm .* unreachable"),
    ("gait.turn_angle_deg", 80.0, r"\[gait\]\.turn_angle_deg .* make gait 'turn_left'"),
    ("calibration.forward_multiplier", 0, r"\[calibration\]\.forward_multiplier must be >= 1"),
    ("calibration.turn_calls_per_90_left", _DELETE, r"\[calibration\]\.turn_calls_per_90_left is missing"),
    ("calibration.cell_size_mm", 0.0, r"\[calibration\]\.cell_size_mm must be > 0"),
    ("schema", 4, r"schema must be 1\.\.3, got 4"),
    ("schema", "2", r"schema must be an integer"),
    ("schema", _DELETE, r"schema is missing"),
    ("pwm.oscillator_hz.value", 31_000_000, r"\[pwm\]\.oscillator_hz = 31000000 is outside its stated range"),
    ("servos.trim_deg.value", [0.0] * 11 + [25.0], r"\[servos\]\.trim_deg\[11\] = 25.0 is outside its stated"),
    ("pwm.oscillator_hz.unit", "Hz", r"\[pwm\]\.oscillator_hz\.unit is not a known field"),
    ("pwm.oscillator_hz.value", _DELETE, r"\[pwm\]\.oscillator_hz\.value is missing"),
    ("pwm.oscillator_hz.range", [27e6, 23e6], r"\[pwm\]\.oscillator_hz\.range must be \[lo, hi\]"),
    ("pwm.oscillator_hz.source", 3, r"\[pwm\]\.oscillator_hz\.source must be a string"),
    ("gait.lean_mm", {"value": "20"}, r"\[gait\]\.lean_mm must be a number"),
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


def _plain(doc):
    """The document with every value table replaced by its bare value (how schema 1 files were written)."""
    if isinstance(doc, dict):
        if "value" in doc and set(doc) <= {"value", "range", "source"}:
            return doc["value"]
        return {k: _plain(v) for k, v in doc.items()}
    return doc


def test_schema_1_files_migrate_with_a_note(tmp_path):
    data = _plain(_data())
    data["schema"] = 1
    for key in ("trim_deg", "min_deg", "max_deg"):
        del data["servos"][key]
    del data["pwm"]["oscillator_hz"]
    path = _write(tmp_path, data)
    with pytest.warns(ProfileNote) as notes:
        p = load_profile(path)
    text = " ".join(str(n.message) for n in notes)
    for field in ("[servos].trim_deg", "[servos].min_deg", "[servos].max_deg", "[pwm].oscillator_hz = 25000000"):
        assert field in text and str(path) in text
    assert p.servos.trim_deg == (0.0,) * 12
    assert (p.servos.min_deg, p.servos.max_deg) == ((0.0,) * 12, (180.0,) * 12)
    assert p.pwm.oscillator_hz == 25_000_000
    assert p.about("pwm.oscillator_hz").source == "schema 1 default"
    # A complete schema 1 file is the same robot as today's.
    full = _plain(_data())
    full["schema"] = 1
    with pytest.warns(ProfileNote, match="schema 1 -> 2"):
        old = load_profile(_write(tmp_path, full))
    assert replace(old, source="") == replace(load_profile(), source="")


def test_cli_prints_the_migration_note(tmp_path, capsys):
    data = _plain(_data())
    data["schema"] = 1
    del data["pwm"]["oscillator_hz"]
    assert main(["robot", "show", str(_write(tmp_path, data))]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"note: robot profile {tmp_path / 'robot.toml'}: schema 1 -> 2: [pwm].oscillator_hz = "
                   f"25000000 (the schema 1 default)",
                   f"note: robot profile {tmp_path / 'robot.toml'}: schema 2 -> 3"]


def _schema_2(doc: dict) -> dict:
    """The shipped profile as schema 2 wrote it: no servo speed, no IK choice, one gait of the authors'."""
    doc = copy.deepcopy(doc)
    doc["schema"] = 2
    del doc["ik"]
    for key in ("max_speed_deg_s", "load_derating"):
        del doc["servos"][key]
    g = doc["gait"]
    for key in ("name", "servo_limits", "turn_lean_mm", "touchdown_hold_ms", "sets"):
        del g[key]
    g["lean_mm"], g["turn_angle_deg"] = 20.0, 20.0
    return doc


def test_schema_2_files_keep_their_gaits_but_not_for_the_robot(tmp_path):
    """A schema 2 profile (every run folder made before the servo speed) still loads, with the paper's IK and
    its gaits as written; they are marked not servo-safe, so firmware build refuses them with a reason."""
    from gridwalk.robot import gait_duration_s
    from gridwalk.robot.checks import refuse_unsafe_gait_set

    path = _write(tmp_path, _schema_2(_data()))
    with pytest.warns(ProfileNote) as notes:
        p = load_profile(path)
    text = " ".join(str(n.message) for n in notes)
    for words in ('ik = "paper"', "[servos].max_speed_deg_s = 600", "[servos].load_derating = 0.7",
                  "[gait].servo_limits = false"):
        assert words in text
    assert p.ik == "paper" and not p.gait.servo_limits and p.gait_set_names == ("standard",)
    assert gait_duration_s(p, "forward") == pytest.approx(4.9) and gait_duration_s(p, "turn_left") == 2.7
    with pytest.raises(UserError, match="gait set 'standard' is not for the robot: gait 'forward': 20 of 29 moves "
                                        "faster than the servos' 420 deg/s"):
        refuse_unsafe_gait_set(p)


def test_schema_2_states_every_robot_number(tmp_path):
    for section, key in (("servos", "trim_deg"), ("pwm", "oscillator_hz")):
        data = _data()
        del data[section][key]
        with pytest.raises(UserError, match=rf"\[{section}\]\.{key} is missing"):
            load_profile(_write(tmp_path, data))


def test_sources_and_ranges_are_data_and_survive_a_rewrite(tmp_path):
    p = load_profile()
    osc = p.about("pwm.oscillator_hz")
    assert osc.range == (23_000_000, 27_000_000) and "datasheet" in osc.source
    assert p.about("gait.tick_ms") is None  # a plain number states neither
    doc = _data()
    assert tomllib.loads(profile_toml(doc)) == doc
    # A tool writes a measured value back: its new source is stated, every other one kept.
    doc2 = set_value(doc, "calibration.forward_multiplier", 11, source="measured 2026-12-15, 3 runs")
    doc2 = set_value(doc2, "gait.tick_ms", 20, range=(10.0, 30.0))
    path = tmp_path / "robot.toml"
    path.write_text(profile_toml(doc2))
    q = load_profile(path)
    assert q.forward_multiplier == 11
    assert q.about("calibration.forward_multiplier").source == "measured 2026-12-15, 3 runs"
    assert q.about("gait.tick_ms") == Provenance("", (10.0, 30.0)) and q.gait.tick_ms == 20
    assert q.about("pwm.oscillator_hz") == osc
    assert doc == _data()  # set_value copies


def test_schema_alone_needs_no_gaits():
    """read_profile checks numbers only (the twin and calibration read profiles without building gaits);
    load_profile adds the gait checks."""
    data = _data()
    data["gait"]["step_length_mm"] = 200.0
    p = parse_profile(data, "x.toml")
    with pytest.raises(UserError, match="unreachable"):
        check_profile(p)


def test_profile_is_hashable_and_trim_is_checked():
    p = load_profile()
    hash(p)
    q = p.with_trim([1.5] * 12)
    assert q.servos.trim_deg == (1.5,) * 12 and p.servos.trim_deg == (0.0,) * 12
    with pytest.raises(UserError, match=r"trim_deg\[0\]"):
        p.with_trim([90.0] + [0.0] * 11)


def test_prescale_out_of_range_is_refused(tmp_path):
    data = _data()
    data["pwm"]["oscillator_hz"] = {"value": 27_000_000, "range": [23_000_000, 27_000_000], "source": "x"}
    data["pwm"]["frequency_hz"] = 24.0
    with pytest.raises(UserError, match=r"\[pwm\]\.frequency_hz needs a PCA9685 prescale of 274"):
        load_profile(_write(tmp_path, data))

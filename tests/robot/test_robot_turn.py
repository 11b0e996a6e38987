"""The turn's structure keys (`turn_pre_rotate`, `turn_margin_mm`, `turn_lift_mm`, `turn_body_move_ms`,
`turn_settle_ms`): unset they are the paper's turn as `standard` runs it; set, the split turn (body turns half
before the steps, half after, placed for a static margin) turns about twice as far per call inside the same
reach, within the servo limit, with one foot up at a time."""
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import tomllib

from gridwalk.errors import UserError
from gridwalk.robot import gait, load_profile, neutral_feet, nominal_motion
from gridwalk.robot.checks import servo_limit_violations
from gridwalk.robot.gaits import LF, LR, RF, RR, _mirror, turn_body_points
from gridwalk.robot.kinematics import _ik
from gridwalk.robot.profile import TURN_KEYS
from gridwalk.robot.stability import gait_stability, support_margin

PACKAGED = Path(__file__).resolve().parents[2] / "src/gridwalk/robot/profiles/paper_quadruped.toml"
# The split turn FAST-TURN measured (docs/benchmarks.md, bench/bench_turn.py); the rest as the standard set.
SPLIT = {"turn_angle_deg": 26.0, "turn_pre_rotate": 0.5, "turn_margin_mm": 12.0, "turn_body_move_ms": 200,
         "turn_lift_mm": 20.0}


def _write(tmp_path, **keys) -> Path:
    """The shipped profile with a gait set `quick` holding `keys`, written to tmp_path."""
    doc = tomllib.loads(PACKAGED.read_text())
    doc["gait"]["sets"]["quick"] = keys
    path = tmp_path / "robot.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def _profile(tmp_path, **keys):
    """That profile loaded (checked), its `quick` set selected."""
    return load_profile(_write(tmp_path, **keys)).with_gait_set("quick")


def _max_leg(p, name="turn_left"):
    with np.errstate(all="ignore"):
        return float(np.nanmax(_ik(p.geometry, gait(p, name).feet, True)[3]))


def test_unset_turn_keys_are_todays_turn(tmp_path):
    p = load_profile()
    for name in ("standard", "paper"):  # `fast` sets them (its split turn)
        gp = p.with_gait_set(name).gait
        assert all(getattr(gp, k) is None for k in TURN_KEYS)
    # Written out at their neutral values they build the very same move table.
    q = _profile(tmp_path, turn_pre_rotate=0.0, turn_lift_mm=30.0, turn_body_move_ms=500, turn_settle_ms=0)
    for name in ("turn_left", "turn_right"):
        a, b = gait(p, name), gait(q, name)
        assert np.array_equal(a.feet, b.feet) and np.array_equal(a.ms, b.ms) and a.labels == b.labels


def test_turn_keys_are_read_inherited_and_checked(tmp_path):
    q = _profile(tmp_path, **SPLIT)
    assert (q.gait.turn_pre_rotate, q.gait.turn_margin_mm, q.gait.turn_lift, q.gait.turn_body_ms) == (
        0.5, 12.0, 20.0, 200)
    assert q.gait.turn_settle_ms is None and q.gait.lift_height_mm == 30.0 and q.gait.body_move_ms == 500
    for key, bad, why in [("turn_pre_rotate", 1.5, "must be <= 1"), ("turn_lift_mm", 0.0, "must be > 0"),
                          ("turn_body_move_ms", 0.5, "must be an integer"), ("turn_margin_mm", -1.0, "must be >= 0"),
                          ("turn_settle_ms", -20, "must be >= 0")]:
        with pytest.raises(UserError, match=rf"\[gait\.sets\.quick\]\.{key} {why}"):
            _profile(tmp_path, **{**SPLIT, key: bad})
    # A margin no body position can keep is refused when the profile is loaded, naming the key.
    with pytest.raises(UserError, match="robot.toml: gait set .quick.: turn_margin_mm = 40: no body position"):
        _profile(tmp_path, **{**SPLIT, "turn_margin_mm": 40.0})


def test_split_turn_twice_the_turn_in_the_same_reach(tmp_path):
    p, q = load_profile(), _profile(tmp_path, **SPLIT)
    left, right = gait(q, "turn_left"), gait(q, "turn_right")
    m = nominal_motion(q, left)
    assert m.yaw_deg == pytest.approx(26.0, abs=5e-3) and abs(m.dx_mm) < 1e-3 and abs(m.dy_mm) < 1e-3
    assert m.slip_mm < 2e-2
    assert nominal_motion(q, right).yaw_deg == pytest.approx(-26.0, abs=5e-3)
    mirrored = _mirror(left, "turn_right", 1)
    assert np.array_equal(right.feet, mirrored.feet) and right.labels == mirrored.labels
    assert np.array_equal(right.ms, left.ms)
    # 26 deg per call (the standard set: 14) with a shorter longest leg than standard's 98.2 mm.
    assert _max_leg(q) < _max_leg(p) < q.geometry.leg_length_max_mm
    assert len(left.ms) == len(gait(p, "turn_left").ms) == 19
    assert left.duration_s < 0.7 * gait(p, "turn_left").duration_s
    assert servo_limit_violations(q) == []


@pytest.mark.parametrize("name", ["turn_left", "turn_right"])
def test_split_turn_keeps_its_static_margin(tmp_path, name):
    q = _profile(tmp_path, **SPLIT)
    g = gait(q, name)
    assert ((g.feet[:, 2, :] > 0).sum(axis=1) <= 1).all()
    assert g.feet[:, 2, :].max() == pytest.approx(20.0)  # the turn's own lift
    st = gait_stability(q, name)
    assert st.max_lifted <= 1
    assert st.keyframe_margin_mm >= 12.0 - 1e-2  # feet tables are kept to 1/64 mm
    assert st.tick_margin_mm >= 11.5
    assert st.planted_z_mm < 3.5


def test_turn_body_points_are_the_nearest_with_the_margin():
    p = load_profile()
    corner = neutral_feet(p)[:2]
    f = math.radians(26.0)
    r = p.geometry.body_radius_mm
    phi = np.arctan2(corner[1], corner[0])
    target = r * np.vstack([np.cos(phi + f), np.sin(phi + f)])
    order = ((LF, LR), (RR, RF))
    points = turn_body_points(corner, target, order, 12.0)
    ground = corner.copy()
    for (x, y), legs in zip(points, order):
        tris = []
        for leg in legs:
            down = np.ones(4, dtype=bool)
            down[leg] = False
            tris.append((ground.copy(), down))
            ground[:, leg] = target[:, leg]

        def margin(px, py):
            return min(support_margin(gr - np.array([[px], [py]]), d) for gr, d in tris)

        assert margin(x, y) == pytest.approx(12.0, abs=1e-6)
        assert margin(0.99 * x, 0.99 * y) < 12.0  # nearer the centre loses the margin
    # Unset, the paper's rule stands: no margin asked, the centre itself is the answer.
    assert turn_body_points(corner, corner, order, 0.0) == [(0.0, 0.0), (0.0, 0.0)]


def test_settle_and_body_time_shape_the_table(tmp_path):
    q = _profile(tmp_path, **SPLIT, turn_settle_ms=60)
    g = gait(q, "turn_left")
    assert g.labels.count("settle") == 2 and g.labels[1] == "settle" and g.ms[1] == 60
    # Body moves start from turn_body_move_ms and are lengthened only where a servo would be too fast.
    body = [i for i, lab in enumerate(g.labels) if lab in ("lean right", "lean left", "rotate")]
    assert all(g.ms[i] >= 200 and g.base_ms[i] == 200 for i in body)
    p = replace(q, gait=replace(q.gait, turn_body_move_ms=20))
    fast = gait(p, "turn_left")
    assert all(fast.ms[i] > 20 and fast.ms[i] % p.gait.tick_ms == 0 for i in body)
    assert servo_limit_violations(p) == []


def test_robot_show_prints_the_turn_structure(tmp_path, capsys):
    from gridwalk.cli import main

    assert main(["robot", "show", str(_write(tmp_path, **SPLIT)), "--gait-set", "quick"]) == 0
    out = capsys.readouterr().out
    assert "turn: pre-rotate 0.5, margin 12 mm, lift 20 mm, body moves 200 ms, settle 0 ms" in out
    assert main(["robot", "show"]) == 0
    assert "turn: pre-rotate" not in capsys.readouterr().out  # standard: the paper's turn, no such line

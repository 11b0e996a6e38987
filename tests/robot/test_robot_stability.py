"""Static stability is checked when a profile loads: a gait set whose creep lifts two feet at once (where the
exact linkage puts them) or brings the body centre to the edge of its feet's support polygon is refused with one
`error:` line, exit 2, nothing written, at the first command that reads the profile; the shipped sets pass."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from gridwalk.cli import main
from gridwalk.errors import UserError
from gridwalk.robot import DEFAULT_PROFILE, load_profile
from gridwalk.robot.profile import parse_profile, set_value
from gridwalk.robot.checks import check_profile
from gridwalk.robot.stability import creep_problem, gait_stability, support_margin, support_margins

PAPER_MAP = Path(__file__).resolve().parents[2] / "examples" / "paper_4x4.toml"
DOC = tomllib.loads(Path(DEFAULT_PROFILE).read_text())


def test_the_shipped_gait_sets_keep_their_promises():
    p = load_profile()
    for g in p.gait_sets:
        q = p.with_gait_set(g.name)
        for name in ("forward", "reverse", "turn_left", "turn_right"):
            assert creep_problem(q, name, at_ticks=g.servo_limits) is None, (g.name, name)
    # the authors' `paper` set stands on two feet at some ticks (its paper IK: test_robot_gaits), which is why
    # it is for comparison only and only its commanded targets are held to the rule
    assert creep_problem(p.with_gait_set("paper"), "turn_left", at_ticks=True) is not None


BAD = [
    # a robot-ready set whose servos follow the paper IK: two feet up at once where the exact linkage holds them
    ({"gait.ik": "paper"}, "gait set 'standard' ([gait]): gait 'forward' is not statically stable: move 0 "
                           "(lean right) has 2 feet off the floor (LF, LR) at a tick"),
    ({"gait.sets.fast.ik": "paper"}, "gait set 'fast' ([gait.sets.fast]): gait 'forward' is not statically "
                                     "stable"),
    # a narrow robot: the `paper` set's 20 mm lean puts the body centre outside the triangle of its feet down
    ({"geometry.feet_spacing_y_mm": 36.0}, "gait set 'paper' ([gait.sets.paper]): gait 'forward' is not "
                                           "statically stable: move 0 (lean right) puts the body centre 2.0 mm "
                                           "outside the support polygon of its feet down at its target"),
]


@pytest.mark.parametrize("change,msg", BAD, ids=[next(iter(b[0])) for b in BAD])
def test_an_unstable_profile_is_refused_when_it_loads(tmp_path, capsys, change, msg):
    doc = DOC
    for k, v in change.items():
        doc = set_value(doc, k, v)
    bad = tmp_path / "bad.toml"
    bad.write_text(tomli_w.dumps(doc))
    with pytest.raises(UserError, match="not statically stable"):
        load_profile(bad)
    out = tmp_path / "run"
    assert main(["run", str(PAPER_MAP), "--profile", str(bad), "--out", str(out), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and msg in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing written


def test_vectorised_margins_are_support_margin():
    rng = np.random.default_rng(1)
    xy = rng.normal(size=(3000, 2, 4)) * 50
    planted = rng.random((3000, 4)) > 0.25
    xy[:40, :, 3] = xy[:40, :, 0]  # coincident feet
    xy[40:80, :, 2] = (xy[40:80, :, 0] + xy[40:80, :, 1]) / 2  # three feet in a line
    want = np.array([support_margin(x, p) for x, p in zip(xy, planted)])
    got = support_margins(xy, planted)
    assert np.array_equal(np.isinf(got), np.isinf(want)) and np.allclose(got[np.isfinite(want)],
                                                                          want[np.isfinite(want)], atol=1e-9)
    st = gait_stability(load_profile().with_gait_set("fast"), "turn_left")
    assert math.isclose(st.tick_margin_mm, 11.9971, abs_tol=1e-3)  # docs: the fast turn's 12.0 mm (26.25 deg)

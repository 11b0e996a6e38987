"""The twin's faults from synthetic traces (no simulation): `foot_drags_in_swing` flags a swinging foot that touches
the floor between its lift and its lower, and nothing else; the bench's swing figures are the same function's."""
import numpy as np
import pytest

from gridwalk.robot import load_profile
from gridwalk.sim import metrics
from gridwalk.sim.drivers import plan_calls
from gridwalk.sim.runner import Trace

PROFILE = load_profile()
PLAN = [{"primitive": "forward", "count": 2}, {"primitive": "turn_left", "count": 1}]


def _walk(dt_ms: float = 2.0) -> tuple[Trace, tuple, metrics.Schedule]:
    """A trace that walks the plan perfectly: each foot 12 mm up while the gait has it up, else on the floor."""
    calls = plan_calls(PROFILE, PLAN)
    sch = metrics.schedule(PROFILE, calls)
    t_ms = np.arange(0.0, sch.t1_ms[-1], dt_ms)
    m = np.searchsorted(sch.t1_ms, t_ms, side="right")
    up = sch.lifted[m]
    n = len(t_ms)
    clearance = np.where(up, 0.012, 0.0)
    feet = np.zeros((n, 4, 3))
    feet[:, :, 2] = clearance
    tr = Trace(t_ms / 1000.0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), feet, clearance, ~up,
               np.zeros(n, bool), np.zeros(n, bool), np.zeros((n, 1)), None, 0.0, n * dt_ms / 1000.0)
    return tr, calls, sch


def test_a_clean_walk_has_no_drag():
    tr, calls, sch = _walk()
    f = metrics.faults(PROFILE, PROFILE.twin, tr, calls)
    assert set(f) == set(metrics.FAULTS)
    d = f["foot_drags_in_swing"]
    swings = 2 * 8 + 4  # a forward call steps each foot twice, a turn once
    assert d == {"count": 0, "of": swings, "records": 0, "min_clearance_mm": 12.0, "first": None}
    assert int(sch.swinging.sum()) == swings and not (sch.swinging & ~sch.lifted).any()
    labels = {sch.label[m] for m in np.flatnonzero(sch.swinging.any(axis=1))}
    assert labels == {"move LF", "move LR", "move RF", "move RR"}  # exactly the steps' "move" sub-moves


def test_a_foot_that_touches_during_its_swing_is_flagged_where_it_happened():
    tr, calls, sch = _walk()
    m, leg = (int(v) for v in np.argwhere(sch.swinging)[5])  # the sixth swing: in the first forward call
    t = tr.t_s * 1000.0
    during = np.flatnonzero((t >= sch.t0_ms[m]) & (t < sch.t1_ms[m]))[3:8]  # 5 records mid-swing
    tr.foot_contact[during, leg] = True
    tr.clearance[during, leg] = -0.0005  # pressed 0.5 mm into the floor
    d = metrics.faults(PROFILE, PROFILE.twin, tr, calls)["foot_drags_in_swing"]
    assert (d["count"], d["records"], d["min_clearance_mm"]) == (1, 5, -0.5)
    assert d["first"] == {"t_s": round(float(tr.t_s[during[0]]), 3), "call": 0, "primitive": "forward",
                          "move": sch.label[m]}
    # a foot on the floor while it is meant to be down, or touching only at its lift or lower, is no drag
    tr2, _, _ = _walk()
    lift = next(i for i in range(m) if sch.label[i] == f"lift {sch.label[m].split()[1]}")
    near = np.flatnonzero((t >= sch.t0_ms[lift]) & (t < sch.t1_ms[lift]))
    tr2.foot_contact[near, leg] = True
    assert metrics.faults(PROFILE, PROFILE.twin, tr2, calls)["foot_drags_in_swing"]["count"] == 0


def test_a_trace_that_ends_early_counts_only_the_swings_it_finished():
    tr, calls, sch = _walk()
    keep = tr.t_s * 1000.0 < sch.t1_ms[np.argwhere(sch.swinging)[3][0]] + 1.0
    short = Trace(*(a[keep] if isinstance(a, np.ndarray) else a for a in (
        tr.t_s, tr.pos, tr.com, tr.rpy, tr.feet, tr.clearance, tr.foot_contact, tr.torso_contact,
        tr.obstacle_contact, tr.qpos)), 1.0, 0.0, 1.0)
    assert metrics.swing_drags(short, sch)["of"] == 4


@pytest.mark.parametrize("dt_ms", [1.0, 5.0])
def test_the_record_rate_does_not_change_the_count(dt_ms):
    tr, calls, sch = _walk(dt_ms)
    m, leg = (int(v) for v in np.argwhere(sch.swinging)[0])
    t = tr.t_s * 1000.0
    tr.foot_contact[np.flatnonzero((t >= sch.t0_ms[m]) & (t < sch.t1_ms[m]))[1], leg] = True
    assert metrics.swing_drags(tr, sch)["count"] == 1

"""The firmware's motion core compiled with the host g++, against the Python reference (issue B's
gridwalk.robot: IK, servo mapping, gait and plan pose streams). Every count within +-1, times exact."""
import json

import numpy as np

from fwhelpers import parse_stream, plan_from_header, run_host

from gridwalk.motion import read_plan
from gridwalk.robot import gait_poses, offsets_to_servos, plan_poses
from gridwalk.robot.gaits import GAIT_NAMES, gait


def _ik_host(tool, feet):
    stdin = "\n".join(" ".join(f"{v:.9g}" for v in f.reshape(-1)) for f in feet) + "\n"
    out = run_host(tool, "ik", stdin=stdin).splitlines()
    deg = np.array([[float(v) for v in ln.split()[1:13]] for ln in out])
    counts = np.array([[int(v) for v in ln.split()[14:26]] for ln in out])
    return deg, counts


def test_ik_of_every_gait_move(host_tool, profile):
    feet = np.concatenate([gait(profile, n).feet for n in GAIT_NAMES])
    deg, counts = _ik_host(host_tool, feet)
    ref_deg, ref_counts = offsets_to_servos(profile, feet)
    assert np.abs(deg - ref_deg).max() < 1e-3
    assert np.abs(counts - ref_counts).max() <= 1


def test_ik_random_reachable_offsets(host_tool, profile):
    from gridwalk.robot import solve
    rng = np.random.default_rng(7)
    feet = rng.uniform(-1, 1, (1000, 3, 4)) * np.array([40.0, 25.0, 30.0])[None, :, None]
    ok = solve(profile, feet).ok.all(axis=1)
    feet = feet[ok]
    assert len(feet) > 100, len(feet)
    deg, counts = _ik_host(host_tool, feet)
    ref_deg, ref_counts = offsets_to_servos(profile, feet)
    assert np.abs(deg - ref_deg).max() < 2e-3
    assert np.abs(counts - ref_counts).max() <= 1


def test_golden_ik_vectors(host_tool, profile_dir):
    """Issue B's golden/ik.json: feet -> servo degrees -> counts, reachable and refused cases alike
    (a refused leg stays neutral on both sides). Every count within +-1, degrees within 0.01."""
    cases = json.loads((profile_dir / "golden" / "ik.json").read_text())["cases"]
    ok = [c for c in cases if c["reachable"]]
    bad = [c for c in cases if not c["reachable"]]
    assert len(ok) >= 10 and bad
    deg, counts = _ik_host(host_tool, np.array([c["feet"] for c in ok], dtype=float))
    assert np.abs(counts - np.array([c["counts"] for c in ok])).max() <= 1
    assert np.abs(deg - np.array([c["deg"] for c in ok])).max() <= 0.01
    # Refused targets: the firmware keeps each refused leg neutral instead of commanding it.
    neutral = np.array(ok[0]["deg"]) if not np.any(ok[0]["feet"]) else None
    deg, _ = _ik_host(host_tool, np.array([c["feet"] for c in bad], dtype=float))
    for c, d in zip(bad, deg):
        for leg, reason in enumerate(c["leg_reason"]):
            if reason:
                assert np.allclose(d[3 * leg:3 * leg + 3], neutral[3 * leg:3 * leg + 3]), (c, leg)


def test_golden_gait_streams(host_tool, profile_dir):
    """Issue B's golden/gait_<name>.json: one call's full pose stream (times exact, counts within +-1)."""
    for code, name in enumerate(GAIT_NAMES):
        g = json.loads((profile_dir / "golden" / f"gait_{name}.json").read_text())
        t, counts = parse_stream(run_host(host_tool, "gait", str(code), "1"))
        ref_t = np.array(g["stream"]["t_ms"])
        ref_c = np.array(g["stream"]["counts"])
        assert len(t) == len(ref_t), name
        assert np.abs(t - ref_t).max() <= 0.5, name
        assert np.abs(counts - ref_c).max() <= 1, name


def test_each_gait_stream(host_tool, profile):
    for code, name in enumerate(GAIT_NAMES):
        t, counts = parse_stream(run_host(host_tool, "gait", str(code), "2"))
        ref = gait_poses(profile, name, 2)
        assert len(t) == len(ref), name
        assert np.array_equal(t, np.rint(ref.t_ms).astype(int)), name
        assert np.abs(counts - ref.counts).max() <= 1, name


def test_paper_plan_stream(host_tool, profile, paper_header):
    plan = plan_from_header(paper_header)
    out = run_host(host_tool, "plan")
    t, counts = parse_stream(out)
    ref = plan_poses(profile, read_plan(plan))
    assert len(t) == len(ref)
    assert np.abs(t - ref.t_ms).max() <= 1
    assert np.abs(counts - ref.counts).max() <= 1
    steps = [ln[2:] for ln in out.splitlines() if ln.startswith("# step")]
    assert steps == [f"step {i + 1}/{len(plan)} {s['primitive']} x{s['count']}" for i, s in enumerate(plan)]
    assert out.splitlines()[-1] == "# done"


def test_millis_wraparound_changes_nothing(host_tool):
    """The same plan with the millis() counter starting 1 s before its 32-bit wrap."""
    assert run_host(host_tool, "plan", str(2**32 - 1000)) == run_host(host_tool, "plan", "0")
    assert run_host(host_tool, "plan", str(2**32 - 1)) == run_host(host_tool, "plan", "0")


def test_neutral_and_tables(host_tool, profile):
    from gridwalk.robot.poses import neutral_deg
    from gridwalk.robot import servo_deg_to_counts
    info = run_host(host_tool, "info").splitlines()
    neutral = [int(v) for v in info[1].split()[1:]]
    assert neutral == list(servo_deg_to_counts(profile, neutral_deg(profile)))
    assert info[0] == f"tick_ms {profile.gait.tick_ms}"
    for code, name in enumerate(GAIT_NAMES):
        assert info[2 + code] == f"gait {code} {name} moves {len(gait(profile, name).ms)}"


def test_stop_halts_the_plan_within_a_tick(host_tool, profile):
    """The runner on the host: a stop asked for at plan time 1234 ms writes no pose after it."""
    out = run_host(host_tool, "plan", "0", "1234")
    assert out.splitlines()[-1] == "# stopped"
    t, _ = parse_stream(out)
    assert t[-1] <= 1234 and t[-1] > 1234 - profile.gait.tick_ms


def test_rate_limiter_lengthens_a_fast_ramp(host_tool, profile):
    """A ramp from a pose 60 deg away asked to take 20 ms takes 60 / 420 s rounded up to whole ticks, and no
    tick steps more than the limit allows."""
    start = [90.0] * 12
    start[4] = 150.0
    out = run_host(host_tool, "ramp", *map(str, start), "20")
    t, counts = parse_stream(out)
    need = 60.0 / profile.servos.speed_limit_deg_s * 1000
    assert t[-1] == profile.gait.tick_ms * np.ceil(need / profile.gait.tick_ms)
    from gridwalk.robot import servo_deg_to_counts

    first = servo_deg_to_counts(profile, np.array(start))
    step = np.abs(np.diff(np.vstack([first, counts]), axis=0)).max() * 180 / 450
    assert step <= profile.servos.speed_limit_deg_s * profile.gait.tick_ms / 1000 + 0.4

"""Firmware in the loop: the real ELF's PCA9685 writes in simavr drive the twin and give the same trajectory as
the Python pose stream of the same plan, within the tolerance below. On the paper plan's first three steps (two
cells and the first 90 deg turn: every gait the plan uses but turn_right, about a third of its time), so that the
test stays inside its time budget; `gridwalk twin RUN_DIR --firmware` does the whole plan."""
import json
import shutil

import numpy as np
import pytest

from gridwalk import firmware as fwmod
from gridwalk.cli import main
from gridwalk.sim import metrics
from gridwalk.sim.cli import driver_agreement
from gridwalk.sim.drivers import firmware_commands, plan_calls, python_commands
from gridwalk.sim.trials import run_plan

# The drivers differ only in the firmware's millisecond timing (every count is equal). Walking on free floor the
# body paths stay within PATH_TOL_MM (1 % of the metre the first cell's calls walk) and YAW_TOL_DEG; pushing
# against an obstacle block is chaotic (ms differ, contacts differ), so from the first obstacle contact on only
# the per-call figures are compared.
PATH_TOL_MM = 10.0
YAW_TOL_DEG = 1.0
PER_CALL_DX_TOL_MM = 2.0
PER_CALL_YAW_TOL_DEG = 0.3
STEPS = 3


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    if not shutil.which("avr-gcc"):
        pytest.skip(f"avr-gcc not installed (`make apt` installs {fwmod.toolchain('APT_PKGS')})")
    d = tmp_path_factory.mktemp("fw") / "paper"
    assert main(["run", "--map", "4x4", "--out", str(d)]) == 0
    fwmod.build(str(d), start_delay_ms=-1, quiet=True)
    return d


def test_firmware_and_python_drivers_agree_on_the_paper_plan(paper_run):
    from gridwalk.robot import load_profile

    plan = json.loads((paper_run / "plan.json").read_text())
    profile = load_profile(fwmod.run_profile(paper_run))
    motion = plan["motion"]
    end_ms = plan_calls(profile, motion[:STEPS])[-1].t1_ms
    out = paper_run / "firmware" / "sim"
    # power-up and the firmware's soft start come before the plan's t = 0: a margin for them
    fwmod.simulate(paper_run / "firmware" / "gridwalk.elf", out, fwmod.SIM_START_MS + end_ms + 15000,
                   build_dir=paper_run / "firmware" / "build")
    fw = firmware_commands(profile, motion, out)
    py = python_commands(profile, motion)
    n = len(fw.t_ms)
    assert fw.t_ms[-1] >= end_ms and np.array_equal(fw.counts, py.counts[:n])
    assert np.abs(fw.t_ms - py.t_ms[:n]).max() <= 3.0
    rows, heading = tuple(plan["map"]), plan["heading"]
    a = run_plan(profile, motion, rows, heading, commands=fw, until_ms=end_ms)
    b = run_plan(profile, motion, rows, heading, commands=py, until_ms=end_ms)
    hits = [e for e in (a.outcome["events"]["hit_obstacle"], b.outcome["events"]["hit_obstacle"]) if e is not None]
    free = min(hits, default=end_ms / 1000.0)
    agree_free = driver_agreement(a.trace, b.trace, until_s=free)
    agree = driver_agreement(a.trace, b.trace)
    print(f"paper plan, first {STEPS} steps ({end_ms / 1000:.1f} s): firmware {a.outcome['outcome']}, python "
          f"{b.outcome['outcome']}; on free floor (to {free:.1f} s) {agree_free}; to the end {agree}")
    assert agree_free["max_path_distance_mm"] <= PATH_TOL_MM
    assert agree_free["max_yaw_difference_deg"] <= YAW_TOL_DEG
    assert a.outcome["outcome"] == b.outcome["outcome"]
    sa, sb = metrics.call_stats(a.calls), metrics.call_stats(b.calls)
    assert sa.keys() == sb.keys()
    for prim in sa:
        assert abs(sa[prim]["forward_mm"] - sb[prim]["forward_mm"]) <= PER_CALL_DX_TOL_MM, prim
        assert abs(sa[prim]["yaw_deg"] - sb[prim]["yaw_deg"]) <= PER_CALL_YAW_TOL_DEG, prim

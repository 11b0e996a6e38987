"""Firmware in the loop: the real ELF's PCA9685 writes in simavr drive the twin, and give the same trajectory
as the Python pose stream of the same plan (within the tolerance below), on the paper plan."""
import json
import shutil

import numpy as np
import pytest

from gridwalk import firmware as fwmod
from gridwalk.cli import main
from gridwalk.robot import load_profile
from gridwalk.sim.cli import driver_agreement
from gridwalk.sim.drivers import firmware_commands, python_commands
from gridwalk.sim.trials import run_plan

# The drivers differ only in the firmware's millisecond timing (every count is equal): the body paths may part by
# this much over the whole paper plan.
PATH_TOL_MM = 10.0
YAW_TOL_DEG = 1.0


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    if fwmod.have_toolchain():
        pytest.skip(f"AVR toolchain missing: {fwmod.have_toolchain()} (make test installs it)")
    d = tmp_path_factory.mktemp("fw") / "paper"
    assert main(["run", "--map", "4x4", "--out", str(d)]) == 0
    fwmod.sim(str(d), quiet=True)
    return d


def test_firmware_and_python_drivers_agree_on_the_paper_plan(paper_run):
    plan = json.loads((paper_run / "plan.json").read_text())
    profile = load_profile(fwmod.run_profile(paper_run))
    fw = firmware_commands(profile, plan["motion"], paper_run / "firmware" / "sim" / "trace.csv")
    py = python_commands(profile, plan["motion"])
    assert fw.counts.shape == py.counts.shape and np.array_equal(fw.counts, py.counts)
    assert np.abs(fw.t_ms - py.t_ms).max() <= 3.0
    rows, heading = tuple(plan["map"]), plan["heading"]
    a = run_plan(profile, plan["motion"], rows, heading, commands=fw)
    b = run_plan(profile, plan["motion"], rows, heading, commands=py)
    agree = driver_agreement(a.trace, b.trace)
    print(f"paper plan: firmware {a.outcome['outcome']}, python {b.outcome['outcome']}; {agree}")
    assert agree["max_path_distance_mm"] <= PATH_TOL_MM and agree["max_yaw_difference_deg"] <= YAW_TOL_DEG
    assert a.outcome["outcome"] == b.outcome["outcome"]
    assert {k: v["count"] for k, v in a.faults.items()} == {k: v["count"] for k, v in b.faults.items()}

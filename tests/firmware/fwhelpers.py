"""Shared helpers of the firmware tests: toolchain check, run folders from plans, builds, host tool, simavr."""
from __future__ import annotations

import json
import random
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from gridwalk import firmware as fwmod
from gridwalk.primitives import PRIMITIVES

PAPER_CONFIG = Path(__file__).resolve().parents[2] / "examples" / "paper_4x4.toml"
FW = fwmod.firmware_dir()


def _require_toolchain():
    # Skip ONLY when avr-gcc itself is absent; CI installs it, so there the tests run.
    if not shutil.which("avr-gcc"):
        pytest.skip(f"avr-gcc not installed (`make apt` installs {fwmod.toolchain('APT_PKGS')})")


@pytest.fixture(autouse=True)
def _toolchain():
    _require_toolchain()


def plan_from_header(text: str) -> list[dict]:
    """The motion plan of a dataArray.h, read back from its arrays."""
    def arr(name):
        m = re.search(rf"static const \w+ {name}\[[^\]]*\][^=]*=\s*\{{([^}}]*)\}}", text)
        return [int(v) for v in m.group(1).replace("\n", " ").split(",") if v.strip()]

    return [{"primitive": PRIMITIVES[p], "count": c} for p, c in zip(arr("gw_plan_prim"), arr("gw_plan_count"))]


def header_for(plan: list[dict]) -> str:
    """dataArray.h for a motion plan through gridwalk's own header writer (issue A)."""
    from gridwalk.export.data_array import render_header
    from gridwalk.motion import MotionStep

    steps = [MotionStep(s["primitive"], int(s["count"]), 0, "test") for s in plan]
    return render_header([1], [(0, 0), (1, 0)], [(0, 1), (0, 0)], steps)


def make_run(path: Path, plan: list[dict] | None = None, header: str | None = None) -> Path:
    """A minimal run folder: dataArray.h and plan.json (the default robot profile)."""
    path.mkdir(parents=True, exist_ok=True)
    if header is None:
        header = header_for(plan)
    if plan is None:
        plan = plan_from_header(header)
    (path / "dataArray.h").write_text(header)
    (path / "plan.json").write_text(json.dumps({"motion": plan}))
    return path


def random_plan(rng: random.Random, n: int, max_count: int = 12) -> list[dict]:
    return [{"primitive": rng.choice(PRIMITIVES), "count": rng.randint(1, max_count)} for _ in range(n)]


@pytest.fixture(scope="session")
def paper_dir(tmp_path_factory) -> Path:
    """The paper's run folder, made by `gridwalk run examples/paper_4x4.toml` (never a committed copy)."""
    from gridwalk.cli import main

    d = tmp_path_factory.mktemp("paper") / "run"
    assert main(["run", str(PAPER_CONFIG), "--out", str(d)]) == 0
    return d


@pytest.fixture(scope="session")
def paper_header(paper_dir) -> str:
    return (paper_dir / "dataArray.h").read_text()


@pytest.fixture(scope="session")
def profile():
    from gridwalk.robot import DEFAULT_PROFILE, load_profile
    return load_profile(DEFAULT_PROFILE)


@pytest.fixture(scope="session")
def profile_dir(tmp_path_factory):
    _require_toolchain()
    from gridwalk.export.robot_tables import export
    from gridwalk.robot import load_profile

    d = tmp_path_factory.mktemp("profile")
    export(load_profile(), d)  # gw_profile.h and golden/
    return d


def make(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", "-C", str(FW), *args], capture_output=True, text=True)


@pytest.fixture(scope="session")
def host_tool(tmp_path_factory, profile_dir, paper_dir):
    """gw_host built with g++ for the paper's plan."""
    b = tmp_path_factory.mktemp("host")
    r = make(f"BUILD={b}", f"PLAN_DIR={paper_dir}", f"PROFILE_DIR={profile_dir}", "host")
    assert r.returncode == 0, r.stdout + r.stderr
    return b / "host" / "gw_host"


@pytest.fixture(scope="session")
def harness_bin(tmp_path_factory):
    b = tmp_path_factory.mktemp("harness")
    return fwmod.harness(b)


def run_host(tool: Path, *args: str, stdin: str | None = None) -> str:
    r = subprocess.run([str(tool), *args], input=stdin, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def parse_stream(text: str):
    import numpy as np
    rows = [list(map(int, ln.split())) for ln in text.splitlines() if ln and not ln.startswith("#")]
    a = np.array(rows, dtype=np.int64)
    return a[:, 0], a[:, 1:]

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


_BUILDS: dict = {}


def built_run(factory, plan: list[dict] | None = None, header: str | None = None, delay: int = 3000,
              profile_toml: str | None = None, extra_defs: str = "") -> Path:
    """A run folder with its firmware built, shared by every test of the session that asks for the same one
    (a build costs seconds; a simulation of it is what each test is about)."""
    key = (json.dumps(plan), header, delay, profile_toml, extra_defs)
    if key not in _BUILDS:
        run = make_run(factory.mktemp("run"), plan=plan, header=header)
        if profile_toml is not None:
            (run / "robot.toml").write_text(profile_toml)
            (run / "config.toml").write_text('profile = "robot.toml"\n')
        fwmod.build(str(run), start_delay_ms=delay, quiet=True, extra_defs=extra_defs)
        _BUILDS[key] = run
    return _BUILDS[key]


def simulate(run: Path, out: Path, limit_ms: float, send: list[str] | None = None, extra=(), start: bool = True):
    """Run a built run folder's ELF in the harness: `send` items are "MS:TEXT"; start=True types "start" at
    SIM_START_MS. Returns (summary, profile, plan)."""
    sends = [f"{fwmod.SIM_START_MS}:start"] if start else []
    args = []
    for item in sends + list(send or []):
        args += ["--send", item]
    s = fwmod.simulate(run / "firmware" / "gridwalk.elf", out, limit_ms, send_start_ms=None,
                       extra=args + list(extra), build_dir=run / "firmware" / "build")
    from gridwalk.motion import read_plan

    profile = fwmod.load_run_profile(run)
    plan = read_plan(json.loads((run / "plan.json").read_text())["motion"])
    return s, profile, plan


def trace_deg(summary: dict, profile):
    """(t_ms (N,), servo degrees (N, 12) in joint order, on (N, 12): the channel had a pulse) of a PWM trace."""
    import numpy as np

    from gridwalk.simcheck import read_trace

    times, poses = read_trace(Path(summary["trace"]))
    ch = list(profile.servos.channel)
    c = np.array([[p[k] for k in ch] for p in poses], dtype=float).reshape(-1, 12)
    p = profile.pwm
    deg = (c - p.count_0deg) * 180.0 / (p.count_180deg - p.count_0deg)
    return np.array(times), deg, c > 0


def largest_step_deg(summary: dict, profile) -> float:
    """The largest change of one servo between two bursts in which it had a pulse (degrees)."""
    import numpy as np

    _, deg, on = trace_deg(summary, profile)
    if len(deg) < 2:
        return 0.0
    both = on[1:] & on[:-1]
    d = np.abs(np.diff(deg, axis=0))
    return float(np.where(both, d, 0.0).max())


def step_limit_deg(profile) -> float:
    """What the speed limit allows one servo per tick, plus one count of rounding."""
    p = profile.pwm
    return profile.servos.speed_limit_deg_s * profile.gait.tick_ms / 1000.0 + 180.0 / (p.count_180deg - p.count_0deg)

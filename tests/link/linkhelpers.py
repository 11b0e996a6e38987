"""Helpers of the link tests: a fast-gait robot (the protocol does not care how long a call takes, the test
budget does), its firmware with a compiled-in plan, the virtual robot, and the check that reads gait calls back
out of a PWM trace."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "firmware"))
from fwhelpers import FW, _require_toolchain, header_for, paper_dir, paper_header, plan_from_header  # noqa: E402,F401

from gridwalk import firmware as fwmod  # noqa: E402
from gridwalk.robot import DEFAULT_PROFILE, load_profile  # noqa: E402


FAST = {"body_move_ms": 40, "foot_sub_move_ms": 20, "touchdown_hold_ms": 0}


def fast_profile_toml(path: Path) -> Path:
    """The shipped robot profile with every move 5-12x shorter, as a profile file: the protocol does not
    care how long a call takes, the test budget does."""
    text = Path(DEFAULT_PROFILE).read_text()
    for key, v in FAST.items():
        # the first is the default gait set's ([gait]); the `paper` set below may repeat a key
        text, n = re.subn(rf"^({key}\s*=\s*(?:\{{\s*value\s*=\s*)?)\d+", rf"\g<1>{v}", text, count=1, flags=re.M)
        assert n == 1, f"{key} not found in the profile"
    # and a servo no MG90S could be, so the moves are not lengthened to the real speed limit
    text, n = re.subn(r"^max_speed_deg_s\s*=.*$", "max_speed_deg_s = 10000.0", text, flags=re.M)
    assert n == 1, "max_speed_deg_s not found in the profile"
    text = re.sub(r'^name\s*=.*$', 'name = "fast_test_quadruped"', text, count=1, flags=re.M)
    path.write_text(text)
    return path


def fast_profile(tmp: Path | None = None):
    import tempfile

    d = Path(tmp or tempfile.mkdtemp(prefix="gw-fast-"))
    return load_profile(fast_profile_toml(d / "fast.toml"))


def build_elf(out: Path, profile, plan: list[dict] | None = None, header: str | None = None,
              start_delay_ms: int = -1) -> Path:
    """The firmware for `profile` with `plan` (or a dataArray.h text) compiled in."""
    from gridwalk.export.robot_tables import export

    _require_toolchain()
    (out / "plan").mkdir(parents=True, exist_ok=True)
    (out / "plan" / "dataArray.h").write_text(header if header is not None else header_for(plan))
    export(profile, out / "profile")
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), f"BUILD={out / 'build'}",
                        f"PLAN_DIR={out / 'plan'}", f"PROFILE_DIR={out / 'profile'}",
                        f"START_DELAY_MS={start_delay_ms}", "all"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out / "build" / "gridwalk.elf"


def link_host(out: Path, profile_dir: Path) -> Path:
    _require_toolchain()
    (out / "plan").mkdir(parents=True, exist_ok=True)
    (out / "plan" / "dataArray.h").write_text(header_for([{"primitive": "forward", "count": 9}]))
    r = subprocess.run(["make", "--no-print-directory", "-C", str(FW), f"BUILD={out}", f"PLAN_DIR={out / 'plan'}",
                        f"PROFILE_DIR={profile_dir}", "link-host"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out / "host" / "gw_link_host"


__all__ = ["FW", "build_elf", "fast_profile", "fast_profile_toml", "header_for", "link_host", "paper_header",
           "plan_from_header", "pytest", "np", "fwmod"]

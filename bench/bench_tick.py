"""The shortest servo tick the UNO firmware keeps: build the firmware with profiles of tick_ms = 1..20,
run one call of every gait in simavr and report the worst move-time error against Python's pose stream.
Results go into docs/benchmarks.md; profile.TICK_MS_MIN is set from them.

    .venv/bin/python bench/bench_tick.py [TICK ...]
"""
from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

from gridwalk import firmware as fw
from gridwalk.export.data_array import render_header
from gridwalk.motion import MotionStep
from gridwalk.robot import DEFAULT_PROFILE, load_profile
from gridwalk.simcheck import check_against_plan

PLAN = [{"primitive": p, "count": 1} for p in ("forward", "turn_left", "reverse", "turn_right")]


def measure(tick: int, root: Path) -> dict:
    run = root / f"tick{tick}"
    run.mkdir()
    text = Path(DEFAULT_PROFILE).read_text()
    text = re.sub(r"(?m)^tick_ms = \d+", f"tick_ms = {tick}", text)
    (run / "robot.toml").write_text(text)
    (run / "config.toml").write_text('profile = "robot.toml"\n')
    steps = [MotionStep(s["primitive"], s["count"], 0, "bench") for s in PLAN]
    (run / "dataArray.h").write_text(render_header([1], [(0, 0), (1, 0)], [(0, 1), (0, 0)], steps))
    fw.build(str(run), start_delay_ms=-1, quiet=True)
    profile = load_profile(run / "robot.toml")
    with tempfile.TemporaryDirectory() as t:
        s = fw.simulate(run / "firmware" / "gridwalk.elf", Path(t), 60000.0,
                        extra=["--addr", str(profile.pwm.i2c_address)])
        c = check_against_plan(s, profile, steps)
    return {"tick_ms": tick, "poses": c["poses"], "expected": c["expected_poses"],
            "worst_move_time_error": c.get("worst_move_time_error"), "max_count_diff": c.get("max_count_diff")}


def main() -> None:
    import gridwalk.robot.profile as profile_module

    profile_module.TICK_MS_MIN = 1  # measure below the floor this very measurement sets
    ticks = [int(a) for a in sys.argv[1:]] or [1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20]
    with tempfile.TemporaryDirectory(prefix="gwtick") as root:
        print("tick_ms  poses/expected  worst move time error  max count diff")
        for t in ticks:
            r = measure(t, Path(root))
            e = r["worst_move_time_error"]
            print(f"{t:7d}  {r['poses']:6d}/{r['expected']:<6d}  "
                  f"{'-' if e is None else f'{100 * e:8.2f} %':>20}  {r['max_count_diff']}", flush=True)


if __name__ == "__main__":
    main()

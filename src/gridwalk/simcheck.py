"""Does the simulated firmware reproduce the plan? The simavr harness's PWM trace and serial log against
gridwalk.robot.plan_poses: verification, kept apart from the build/simulate/flash wrappers (gridwalk.firmware)."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gridwalk.motion import MotionStep
from gridwalk.robot import plan_poses
from gridwalk.robot.gaits import gait
from gridwalk.robot.poses import ticks

MAX_COUNT_DIFF = 1  # Python computes in double, the UNO in float
MAX_MOVE_TIME_ERROR = 0.05


def read_trace(path: Path) -> tuple[list[float], list[list[int]]]:
    """Bursts of the PWM trace: (time ms, counts by channel 0..15, -1 where not written)."""
    times: list[float] = []
    poses: list[list[int]] = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            b = int(row["burst"])
            while len(poses) <= b:
                poses.append([-1] * 16)
                times.append(float(row["t_ms"]))
            poses[b][int(row["channel"])] = int(row["counts"])
    return times, poses


def plan_bursts(summary_json: Path, trace_csv: Path, profile):
    """The plan's PCA9685 writes of a simulated run: (t_ms (N,) from the plan's t = 0 burst, counts (N, 12) in
    joint order, -1 where a channel was not written). The plan's t = 0 is the first burst after the last "ready"
    line (before it: power-up and whatever the firmware writes before it is ready)."""
    summary = json.loads(Path(summary_json).read_text())
    times, poses = read_trace(Path(trace_csv))
    ready_t = max((ln["t_ms"] for ln in summary["lines"] if ln["text"] == "ready"), default=0.0)
    first = next((i for i, tt in enumerate(times) if tt >= ready_t), len(times))
    ch = list(profile.servos.channel)
    counts = np.array([[p[c] for c in ch] for p in poses[first:]], dtype=np.int64).reshape(-1, len(ch))
    t = np.array(times[first:], dtype=float) - (times[first] if len(times) > first else 0.0)
    return t, counts


def check_against_plan(summary: dict, profile, plan: Sequence[MotionStep]) -> dict:
    """Compare a simulated run with gridwalk.robot.plan_poses: the poses from the plan's t = 0 burst on (the first
    burst after the last "ready": before it the soft start, or the ramp from a pose held over a reset), their
    times relative to it, every move's duration, the log."""
    ps = plan_poses(profile, plan)
    times, poses = read_trace(Path(summary["trace"]))
    ch = list(profile.servos.channel)
    ready_t = max((ln["t_ms"] for ln in summary["lines"] if ln["text"] == "ready"), default=0.0)
    first = next((i for i, tt in enumerate(times) if tt >= ready_t), len(times))
    got = np.array([[p[c] for c in ch] for p in poses[first:]], dtype=np.int64).reshape(-1, len(ch))  # joint order
    t = np.array(times[first:]) - (times[first] if len(times) > first else 0.0)
    lines = [ln["text"] for ln in summary["lines"]]
    done_t = next((ln["t_ms"] for ln in summary["lines"] if ln["text"] == "done"), None)
    res = {"poses": len(got), "expected_poses": len(ps), "end": summary["end"], "log_ends_done": lines[-1:] == ["done"],
           "moved_after_done": bool(done_t is not None and any(tt > done_t for tt in times))}
    if len(got) == len(ps):
        diff = np.abs(got - ps.counts)
        res["max_count_diff"] = int(diff.max())
        res["exact_fraction"] = float((diff == 0).mean())
        res["max_time_diff_ms"] = float(np.abs(t - ps.t_ms).max())
        # every move: from the pose it starts at to its last tick, against the gait's move time
        durations = []
        for st in plan:
            durations += [int(m) for m in gait(profile, st.primitive).ms] * st.count
        tick = profile.gait.tick_ms
        idx, start_t, worst = 0, 0.0, 0.0
        for T in durations:
            idx += ticks(T, tick)
            end_t = t[idx]
            worst = max(worst, abs((end_t - start_t) - T) / T)
            start_t = end_t
        res["worst_move_time_error"] = worst
    return res


def reproduces(check: dict) -> bool:
    """The verdict on a check_against_plan result: every pose within a count, every move on time, the log ends
    with done and nothing moves after it."""
    return (check["poses"] == check["expected_poses"] and check.get("max_count_diff", 99) <= MAX_COUNT_DIFF
            and check["log_ends_done"] and not check["moved_after_done"]
            and check.get("worst_move_time_error", 1) <= MAX_MOVE_TIME_ERROR)

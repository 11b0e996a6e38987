"""Timed 12-servo pose streams: gaits and motion plans expanded exactly as the firmware plays them.

docs/interfaces.md, "Pose stream": neutral at t = 0; a move of T ms from the pose reached (prev) to the IK pose
of its feet (next) takes n = max(1, round_half_up(T / tick_ms)) ticks, tick k = 1..n writes
prev + (next - prev) * k / n at t0 + k * T / n, and the pose reached is `next` exactly (the authors' firmware
forgot to record it). Interpolation is in servo degrees: the paper's servo speed (next - prev) / T.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gridwalk.motion import MotionStep
from gridwalk.robot.gaits import Gait, gait
from gridwalk.robot.kinematics import joint_to_servo_deg, offsets_to_servos, servo_deg_to_counts, theta0
from gridwalk.robot.profile import RobotProfile


@dataclass(frozen=True)
class PoseStream:
    """t_ms (N,), deg (N, 12) and counts (N, 12) in joint order j = 3*leg + joint; step (N,) the plan step
    each pose belongs to (-1 for the neutral pose at t = 0); duration_s the time of the last pose."""

    t_ms: np.ndarray
    deg: np.ndarray
    counts: np.ndarray
    step: np.ndarray
    duration_s: float

    def __len__(self) -> int:
        return len(self.t_ms)


def ticks(move_ms: int, tick_ms: int) -> int:
    """Ticks of a move: max(1, round(T / tick)) with halves rounded up (integer maths, as in C)."""
    return max(1, (2 * int(move_ms) + int(tick_ms)) // (2 * int(tick_ms)))


def neutral_deg(profile: RobotProfile) -> np.ndarray:
    return joint_to_servo_deg(profile, theta0(profile))[0]


def expand_call(profile: RobotProfile, g: Gait) -> tuple[np.ndarray, np.ndarray]:
    """(t_ms relative to the call's start, deg) of one call starting from neutral, without the start pose."""
    targets, _ = offsets_to_servos(profile, g.feet)
    tick = profile.gait.tick_ms
    prev = neutral_deg(profile)
    t0 = 0
    ts, poses = [], []
    for nxt, T in zip(targets, g.ms):
        n = ticks(T, tick)
        k = np.arange(1, n + 1)
        seg = prev + (nxt - prev) * (k / n)[:, None]
        seg[-1] = nxt  # exactly the target: the next move starts from what was reached
        ts.append(t0 + k * (T / n))
        poses.append(seg)
        prev, t0 = nxt, t0 + int(T)
    return np.concatenate(ts), np.concatenate(poses)


@lru_cache(maxsize=64)
def _call(profile: RobotProfile, name: str) -> tuple[np.ndarray, np.ndarray, int]:
    g = gait(profile, name)
    t, deg = expand_call(profile, g)
    t.setflags(write=False)
    deg.setflags(write=False)
    return t, deg, g.duration_ms


def _stream(profile: RobotProfile, steps: list[tuple[str, int]]) -> PoseStream:
    t_parts = [np.zeros(1)]
    d_parts = [neutral_deg(profile)[None, :]]
    s_parts = [np.full(1, -1)]
    t0 = 0
    for i, (name, count) in enumerate(steps):
        t, deg, dur = _call(profile, name)
        # Every gait starts and ends at neutral, so `count` calls are the one call repeated in time.
        t_parts.append((t0 + dur * np.arange(count)[:, None] + t[None, :]).ravel())
        d_parts.append(np.tile(deg, (count, 1)))
        s_parts.append(np.full(count * len(t), i))
        t0 += count * dur
    deg = np.concatenate(d_parts)
    return PoseStream(np.concatenate(t_parts), deg, servo_deg_to_counts(profile, deg), np.concatenate(s_parts),
                      t0 / 1000.0)


def gait_poses(profile: RobotProfile, name: str, count: int = 1) -> PoseStream:
    """The stream of `count` calls of one gait (neutral at t = 0 first)."""
    gait(profile, name)
    return _stream(profile, [(name, count)])


def plan_poses(profile: RobotProfile, steps: Sequence[MotionStep]) -> PoseStream:
    """Expand a motion plan (MotionSteps; `gridwalk.motion.read_plan` makes them from plan.json) into poses."""
    return _stream(profile, [(st.primitive, st.count) for st in steps])


def plan_duration_s(profile: RobotProfile, steps: Sequence[MotionStep]) -> float:
    """Duration of a motion plan without expanding it: sum of count * gait duration."""
    return sum(st.count * gait(profile, st.primitive).duration_ms for st in steps) / 1000.0

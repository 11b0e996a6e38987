"""Timed 12-servo pose streams: gaits and motion plans expanded exactly as the firmware plays them.

docs/interfaces.md, "Pose stream": neutral at t = 0; a move of T ms from the pose reached (prev) to the IK pose
of its feet (next) takes n = max(1, round_half_up(T / tick_ms)) ticks, tick k = 1..n writes
prev + (next - prev) * k / n at t0 + k * T / n, and the pose reached is `next` exactly (the authors' firmware
forgot to record it). Interpolation is in servo degrees: the paper's servo speed (next - prev) / T.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.gaits import GAIT_NAMES, Gait, gait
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


def _expand(profile: RobotProfile, g: Gait) -> tuple[np.ndarray, np.ndarray]:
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
    t, deg = _expand(profile, g)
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


def plan_poses(profile: RobotProfile, plan) -> PoseStream:
    """Expand a motion plan (steps {"primitive": name, "count": n >= 1}, extra keys ignored) into poses."""
    steps = []
    for i, st in enumerate(plan):
        if not isinstance(st, dict) or "primitive" not in st or "count" not in st:
            raise UserError(f"motion plan step {i}: must be a mapping with 'primitive' and 'count'")
        name, count = st["primitive"], st["count"]
        if name not in GAIT_NAMES:
            raise UserError(f"motion plan step {i}: unknown primitive {name!r}; known: {', '.join(GAIT_NAMES)}")
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise UserError(f"motion plan step {i}: count must be an integer >= 1, got {count!r}")
        steps.append((name, int(count)))
    return _stream(profile, steps)


def plan_duration_s(profile: RobotProfile, plan) -> float:
    """Duration of a motion plan without expanding it: sum of count * gait duration."""
    total = 0
    for i, st in enumerate(plan):
        name, count = st.get("primitive"), st.get("count")
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise UserError(f"motion plan step {i}: count must be an integer >= 1, got {count!r}")
        total += int(count) * gait(profile, name).duration_ms
    return total / 1000.0


@dataclass(frozen=True)
class Stability:
    """Static stability of one gait call. Margins are the body centre's distance inside the support polygon
    (mm); `keyframe_margin_mm` over the commanded move targets, `tick_margin_mm` over every tick's feet from
    the exact linkage's FK of the interpolated servo degrees (where the feet physically are). `max_lifted` is
    the most feet up at once; `planted_z_mm` the largest |z| of a foot that counts as planted (servo-space
    interpolation bends the foot path between targets, and the paper IK misplaces sideways feet)."""

    keyframe_margin_mm: float
    tick_margin_mm: float
    max_lifted: int
    planted_z_mm: float


def gait_stability(profile: RobotProfile, name: str, lift_tol_mm: float = 2.0) -> Stability:
    from gridwalk.robot.gaits import support_margin
    from gridwalk.robot.kinematics import fk_exact, neutral_feet, servo_deg_to_joint

    g = gait(profile, name)
    corner = neutral_feet(profile)[:2]
    key = min(support_margin(corner + f[:2], f[2] <= 0) for f in g.feet)
    _, deg = _expand(profile, g)
    # Where the feet physically are (the exact linkage), whichever IK computed the servo angles.
    feet = fk_exact(profile, servo_deg_to_joint(profile, deg))
    lifted = feet[:, 2, :] > lift_tol_mm
    tick = min(support_margin(corner + f[:2], ~up) for f, up in zip(feet, lifted))
    planted_z = float(np.abs(np.where(lifted, 0.0, feet[:, 2, :])).max())
    return Stability(float(key), float(tick), int(lifted.sum(axis=1).max()), planted_z)

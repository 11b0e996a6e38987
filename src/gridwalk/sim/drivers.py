"""What the servos receive, as joint-angle commands over time: from the plan's pose stream (Python driver) or
from the PCA9685 writes of the real firmware in simavr (firmware driver). Both go through the same inverse of
the profile's servo mapping, from integer PCA9685 counts, so the quantisation a real servo sees is included.

A `Commands` is a zero-order hold: the PCA9685 counts `counts[k]` (joint order j = 3*leg + joint) hold from
`t_ms[k]` until the next write; the runner turns them into joint targets with the trial's pulse-width error and
servo zero errors. `step[k]` is the plan step of each write (-1 for
the neutral pose at t = 0); `calls` lists every gait call of the plan with its start and end in ms.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.gaits import gait
from gridwalk.robot.kinematics import servo_deg_to_joint, theta0
from gridwalk.robot.profile import N_JOINTS, RobotProfile


@dataclass(frozen=True)
class Call:
    """One gait call of a plan: its primitive, plan step, and time span (ms from the plan's t = 0)."""

    primitive: str
    step: int
    t0_ms: float
    t1_ms: float


@dataclass(frozen=True)
class Commands:
    t_ms: np.ndarray  # (N,) write times
    counts: np.ndarray  # (N, 12) PCA9685 counts, joint order
    step: np.ndarray  # (N,)
    calls: tuple[Call, ...]
    source: str  # "python" or "firmware"

    @property
    def duration_ms(self) -> float:
        return float(self.calls[-1].t1_ms) if self.calls else float(self.t_ms[-1])


def counts_to_servo_deg(profile: RobotProfile, counts, pulse_scale: float = 1.0) -> np.ndarray:
    """The servo angle a PCA9685 count produces: the inverse of the profile's linear count mapping, with the
    pulse width scaled by `pulse_scale` (an oscillator that runs fast by e makes every pulse 1/(1+e) long)."""
    p = profile.pwm
    c = np.asarray(counts, dtype=float) * pulse_scale
    return (c - p.count_0deg) * 180.0 / (p.count_180deg - p.count_0deg)


def servo_deg_to_joint_rel(profile: RobotProfile, deg) -> np.ndarray:
    """Joint angles (..., 12) rad from neutral, joint order, from servo degrees (..., 12)."""
    rel = servo_deg_to_joint(profile, deg) - theta0(profile)  # (..., 3, 4)
    return np.swapaxes(rel, -1, -2).reshape(rel.shape[:-2] + (N_JOINTS,))


def counts_to_joint(profile: RobotProfile, counts, pulse_scale: float = 1.0) -> np.ndarray:
    """Joint targets (..., 12) rad from neutral, joint order, from counts (..., 12) in joint order."""
    return servo_deg_to_joint_rel(profile, counts_to_servo_deg(profile, counts, pulse_scale))


def plan_steps(plan) -> list:
    """A plan as MotionSteps: given as such, or as plan.json's list of {"primitive", "count"} (checked by
    `gridwalk.motion.read_plan`)."""
    from gridwalk.motion import MotionStep, read_plan

    plan = list(plan)
    return plan if all(isinstance(st, MotionStep) for st in plan) else read_plan(plan)


def plan_calls(profile: RobotProfile, plan) -> tuple[Call, ...]:
    """Every gait call of a plan with its time span, from the gait durations (as the pose stream times them)."""
    out, t = [], 0.0
    for i, st in enumerate(plan_steps(plan)):
        dur = gait(profile, st.primitive).duration_ms
        for _ in range(st.count):
            out.append(Call(st.primitive, i, t, t + dur))
            t += dur
    return tuple(out)


def python_commands(profile: RobotProfile, plan) -> Commands:
    """The plan's pose stream (`gridwalk.robot.plan_poses`), as the servos receive it: the integer counts."""
    from gridwalk.robot import plan_poses

    ps = plan_poses(profile, plan_steps(plan))
    return Commands(np.asarray(ps.t_ms, dtype=float), np.asarray(ps.counts, dtype=float), np.asarray(ps.step),
                    plan_calls(profile, plan), "python")


def firmware_commands(profile: RobotProfile, plan, sim_dir) -> Commands:
    """The PCA9685 writes of a simavr run (`gridwalk firmware sim`'s RUN_DIR/firmware/sim/: trace.csv, one burst
    per pose, and summary.json with the serial log). The plan's t = 0 is the first burst after the last "ready"
    (before it: power-up, soft start): `gridwalk.simcheck.plan_bursts`.
    Channels map to joints through the profile's `[servos].channel`."""
    from gridwalk.simcheck import plan_bursts

    sim_dir = Path(sim_dir)
    t, counts = plan_bursts(sim_dir / "summary.json", sim_dir / "trace.csv", profile)
    if len(t) == 0:
        raise UserError(f"{sim_dir}: the firmware wrote no plan poses (run `gridwalk firmware sim` first)")
    if (counts < 0).any():
        raise UserError(f"{sim_dir / 'trace.csv'}: a burst leaves a servo channel unwritten")
    calls = plan_calls(profile, plan)
    # The plan step of each write, from the firmware's own timing.
    starts = np.array([c.t0_ms for c in calls] + [np.inf])
    idx = np.searchsorted(starts, t, side="right") - 1
    step = np.where(idx >= 0, np.array([c.step for c in calls] + [calls[-1].step])[np.clip(idx, 0, None)], -1)
    step[0] = -1
    return Commands(np.asarray(t, dtype=float), np.asarray(counts, dtype=float), step, calls, "firmware")

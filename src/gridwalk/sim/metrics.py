"""What a simulation measured: per gait call, per tick, structural faults, and a plan's outcome on the grid.

- Per call: body displacement in the heading frame at the call's start (forward dx, left dy, mm) and yaw (deg).
- Per tick: feet down (a contact, or within `foot_down_mm` of the floor), the static-stability margin (the centre
  of mass's distance inside the support polygon of the feet down; negative outside), roll and pitch.
- Faults, by name: `fewer_than_three_feet` (fewer than three feet down while the gait expects at least three),
  `foot_airborne_after_lower` (a foot still above `foot_down_mm` when its "lower" move ends),
  `foot_drags_in_swing` (a swinging foot touching the floor, or anything, between its lift and its lower: it
  scuffs or trips), `torso_contact`, `fell` (roll or pitch beyond `fall_tilt_deg`).
- Outcome of a plan on a grid, the first of: `fell`, `hit_obstacle`, `left_grid` (in time order), else
  `reached_goal` if the body centre ends in the goal cell, else `missed_goal`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gridwalk.robot.gaits import gait
from gridwalk.robot.stability import support_margin
from gridwalk.robot.profile import RobotProfile
from gridwalk.robot.twin import Twin
from gridwalk.sim.drivers import Call
from gridwalk.sim.model import MM, cell_centre, world_to_cell
from gridwalk.sim.runner import Trace

OUTCOMES = ("reached_goal", "missed_goal", "hit_obstacle", "left_grid", "fell")
FAULTS = ("fewer_than_three_feet", "foot_airborne_after_lower", "foot_drags_in_swing", "torso_contact", "fell")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class CallMotion:
    primitive: str
    step: int
    dx_mm: float  # forward, in the heading at the call's start
    dy_mm: float  # left
    yaw_deg: float


def _at(trace: Trace, t_ms: float) -> int:
    return int(np.clip(np.searchsorted(trace.t_s, t_ms / 1000.0 - 1e-9), 0, len(trace.t_s) - 1))


def per_call(trace: Trace, calls: tuple[Call, ...]) -> list[CallMotion]:
    """The motion of every call the simulation completed (a fall ends the list)."""
    out = []
    end = trace.t_s[-1] + 1e-9
    for c in calls:
        if c.t1_ms / 1000.0 > end:
            break
        i0, i1 = _at(trace, c.t0_ms), _at(trace, c.t1_ms)
        yaw0 = trace.rpy[i0, 2]
        d = trace.pos[i1, :2] - trace.pos[i0, :2]
        fwd = d[0] * math.cos(yaw0) + d[1] * math.sin(yaw0)
        left = -d[0] * math.sin(yaw0) + d[1] * math.cos(yaw0)
        out.append(CallMotion(c.primitive, c.step, fwd / MM, left / MM,
                              math.degrees(_wrap(trace.rpy[i1, 2] - yaw0))))
    return out


def call_stats(motions: list[CallMotion]) -> dict:
    """Per primitive: calls, and the mean and std over them of forward_mm (dx), lateral_mm (dy, + left) and
    yaw_deg."""
    out = {}
    for prim in sorted({m.primitive for m in motions}):
        a = np.array([(m.dx_mm, m.dy_mm, m.yaw_deg) for m in motions if m.primitive == prim])
        out[prim] = {"calls": len(a)}
        for i, k in enumerate(("forward_mm", "lateral_mm", "yaw_deg")):
            out[prim][k] = round(float(a[:, i].mean()), 3)
            out[prim][f"{k}_std"] = round(float(a[:, i].std()), 3)
    return out


@dataclass(frozen=True)
class Schedule:
    """Every move of the plan's gait calls: [t0, t1) ms, feet expected up, and the leg a "lower" move sets down
    (on the hold that follows it, if the gait holds after touchdown); `swinging`: feet up at both ends of the
    move (a step's "move" sub-move, between its lift and its lower)."""

    t0_ms: np.ndarray
    t1_ms: np.ndarray
    lifted: np.ndarray  # (M, 4) bool
    lowered: np.ndarray  # (M,) leg, -1 if the move is not a "lower"
    call: np.ndarray  # (M,) index into calls
    label: tuple[str, ...]
    swinging: np.ndarray  # (M, 4) bool


def schedule(profile: RobotProfile, calls: tuple[Call, ...]) -> Schedule:
    t0, t1, lifted, lowered, call, label, swinging = [], [], [], [], [], [], []
    for ci, c in enumerate(calls):
        g = gait(profile, c.primitive)
        prev = np.zeros((3, 4))
        t = c.t0_ms
        for feet, ms, lab in zip(g.feet, g.ms, g.labels):
            up_before, up_after = prev[2] > 1e-9, feet[2] > 1e-9
            t0.append(t)
            t1.append(t + float(ms))
            lifted.append(up_before | up_after)
            swinging.append(up_before & up_after)
            down = np.flatnonzero(up_before & ~up_after)
            lowered.append(int(down[0]) if lab.startswith("lower") and len(down) else -1)
            # A touchdown hold after a "lower" (issue F's gait sets) is part of setting the foot down: the
            # foot must be down when the hold ends.
            if lab.startswith("hold") and len(lowered) > 1 and lowered[-2] >= 0 and label[-1].startswith("lower"):
                lowered[-1], lowered[-2] = lowered[-2], -1
            call.append(ci)
            label.append(lab)
            t += float(ms)
            prev = feet
    return Schedule(np.array(t0), np.array(t1), np.array(lifted).reshape(-1, 4), np.array(lowered, dtype=int),
                    np.array(call, dtype=int), tuple(label), np.array(swinging, dtype=bool).reshape(-1, 4))


def feet_down(trace: Trace, twin: Twin) -> np.ndarray:
    return trace.foot_contact | (trace.clearance <= twin.foot_down_mm * MM)


def stability_margin(trace: Trace, down: np.ndarray) -> np.ndarray:
    """Static-stability margin per record (mm): centre of mass to the support polygon's edge."""
    out = np.empty(len(trace.t_s))
    for i in range(len(out)):
        xy = (trace.feet[i, :, :2] - trace.com[i, :2]).T / MM
        out[i] = support_margin(xy, down[i])
    return out


def _episodes(flag: np.ndarray, t_s: np.ndarray, min_ms: float) -> list[tuple[float, float]]:
    """(start s, duration ms) of runs of True lasting at least min_ms (a run of one record lasts one record)."""
    out = []
    if not flag.any():
        return out
    rec_ms = float(np.median(np.diff(t_s))) * 1000.0 if len(t_s) > 1 else 0.0
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        dur = (b - a) * rec_ms
        if dur >= min_ms:
            out.append((float(t_s[a]), dur))
    return out


def faults(profile: RobotProfile, twin: Twin, trace: Trace, calls: tuple[Call, ...]) -> dict:
    """Every fault by name: how often, the first time (s) with the call and move it happened in, the worst."""
    sch = schedule(profile, calls)
    after = trace.t_s >= 0
    down = feet_down(trace, twin)
    # Expected feet down at each record: from the move it falls in.
    t_ms = trace.t_s * 1000.0
    mi = np.clip(np.searchsorted(sch.t1_ms, t_ms, side="right"), 0, len(sch.t1_ms) - 1)
    in_plan = after & (t_ms < sch.t1_ms[-1])
    expected = np.where(in_plan, 4 - sch.lifted[mi].sum(axis=1), 4)

    def where(t_s: float, m: int | None = None) -> dict:
        if m is None:
            m = int(np.clip(np.searchsorted(sch.t1_ms, t_s * 1000.0, side="right"), 0, len(sch.t1_ms) - 1))
        c = calls[sch.call[m]]
        return {"t_s": round(t_s, 3), "call": int(sch.call[m]), "primitive": c.primitive, "move": sch.label[m]}

    out: dict = {}
    few = after & (expected >= 3) & (down.sum(axis=1) < 3)
    eps = _episodes(few, trace.t_s, twin.fault_min_ms)
    out["fewer_than_three_feet"] = {"count": len(eps), "worst_ms": max((d for _, d in eps), default=0.0),
                                    "first": where(eps[0][0]) if eps else None}
    # A lowered foot still up when its move ends (measured at the record nearest the end of the move).
    lows = np.flatnonzero(sch.lowered >= 0)
    heights = []
    for m in lows:
        if sch.t1_ms[m] / 1000.0 > trace.t_s[-1]:
            break
        i = _at(trace, sch.t1_ms[m])
        leg = sch.lowered[m]
        up = not trace.foot_contact[i, leg] and trace.clearance[i, leg] > twin.foot_down_mm * MM
        if up:
            heights.append((float(trace.t_s[i]), float(trace.clearance[i, leg] / MM), int(m)))
    out["foot_airborne_after_lower"] = {"count": len(heights), "of": int(len(lows)),
                                        "worst_mm": round(max((h for _, h, _ in heights), default=0.0), 2),
                                        "first": where(heights[0][0], heights[0][2]) if heights else None}
    out["foot_drags_in_swing"] = swing_drags(trace, sch, where)
    eps = _episodes(trace.torso_contact & after, trace.t_s, 0.0)
    out["torso_contact"] = {"count": len(eps), "first": where(eps[0][0]) if eps else None}
    out["fell"] = {"count": int(trace.fell_at is not None),
                   "first": where(trace.fell_at) if trace.fell_at is not None else None}
    return out


def swing_drags(trace: Trace, sch: Schedule, where=None) -> dict:
    """The swinging feet (`Schedule.swinging`) in contact during their swing: `count` swings of `of` that touched,
    `records` in contact, the lowest `min_clearance_mm` of a swinging foot (None: no swing simulated), and where
    the first touch was (`where(t_s, move)`, as `faults` says it)."""
    t_ms = trace.t_s * 1000.0
    end_ms = t_ms[-1] if len(t_ms) else -math.inf
    touched, swings, records, low = [], 0, 0, math.inf
    for m, leg in zip(*np.nonzero(sch.swinging)):
        if sch.t1_ms[m] > end_ms:
            break
        a, b = np.searchsorted(t_ms, [sch.t0_ms[m], sch.t1_ms[m]])
        if b <= a:
            continue
        swings += 1
        low = min(low, float(trace.clearance[a:b, leg].min()) / MM)
        hit = trace.foot_contact[a:b, leg]
        if hit.any():
            touched.append((float(trace.t_s[a + int(np.argmax(hit))]), int(m)))
            records += int(hit.sum())
    return {"count": len(touched), "of": swings, "records": records,
            "min_clearance_mm": round(low, 2) if swings else None,
            "first": where(*touched[0]) if touched and where is not None else None}


def tick_summary(trace: Trace, twin: Twin, margin: np.ndarray | None = None) -> dict:
    """Worst per-tick figures after t = 0 (`margin`: stability_margin's, if already computed)."""
    after = trace.t_s >= 0
    down = feet_down(trace, twin)
    margin = (stability_margin(trace, down) if margin is None else margin)[after]
    finite = margin[np.isfinite(margin)]
    return {
        "records": int(after.sum()),
        "min_feet_down": int(down[after].sum(axis=1).min()) if after.any() else 4,
        "min_stability_margin_mm": round(float(margin.min()), 2) if len(margin) else None,
        "negative_margin_fraction": round(float((margin < 0).mean()), 4) if len(margin) else 0.0,
        "min_finite_margin_mm": round(float(finite.min()), 2) if len(finite) else None,
        "max_roll_deg": round(float(np.degrees(np.abs(trace.rpy[after, 0])).max()), 2) if after.any() else 0.0,
        "max_pitch_deg": round(float(np.degrees(np.abs(trace.rpy[after, 1])).max()), 2) if after.any() else 0.0,
    }


def plan_outcome(profile: RobotProfile, trace: Trace, grid_rows: tuple[str, ...]) -> dict:
    """Outcome on the grid, the cells the body centre passed through, and the end point's error to the goal."""
    shape = (len(grid_rows), len(grid_rows[0]))
    cell_mm = profile.cell_size_mm
    after = trace.t_s >= 0
    xy = trace.pos[after, :2]
    t = trace.t_s[after]
    cells: list[list[int]] = []  # in the order first entered
    left_at = None
    for i in range(len(xy)):
        c = world_to_cell(shape, xy[i], cell_mm)
        if c is None:
            if left_at is None:
                left_at = float(t[i])
        elif list(c) not in cells:
            cells.append(list(c))
    hit = np.flatnonzero(trace.obstacle_contact & after)
    hit_at = float(trace.t_s[hit[0]]) if len(hit) else None
    goal = next((r, c) for r, row in enumerate(grid_rows) for c, ch in enumerate(row) if ch == "G")
    gx, gy = cell_centre(shape, goal, cell_mm)
    end = trace.pos[-1, :2]
    events = [(trace.fell_at, "fell"), (hit_at, "hit_obstacle"), (left_at, "left_grid")]
    events = sorted((e for e in events if e[0] is not None), key=lambda e: e[0])
    end_cell = world_to_cell(shape, end, cell_mm)
    if events:
        outcome = events[0][1]
    else:
        outcome = "reached_goal" if end_cell == goal else "missed_goal"
    return {
        "outcome": outcome,
        "reached_goal": outcome == "reached_goal",
        "events": {name: (round(t_, 3) if t_ is not None else None)
                   for t_, name in [(trace.fell_at, "fell"), (hit_at, "hit_obstacle"), (left_at, "left_grid")]},
        "end_cell": list(end_cell) if end_cell is not None else None,
        "end_xy_mm": [round(float(end[0] / MM), 1), round(float(end[1] / MM), 1)],
        "goal_xy_mm": [round(gx / MM, 1), round(gy / MM, 1)],
        "end_error_cm": round(float(math.hypot(end[0] - gx, end[1] - gy) / MM / 10.0), 2),
        "cells": cells,
    }

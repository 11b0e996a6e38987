"""From a route (grid moves) to a motion plan (robot primitives with call counts), and its duration.

Headings are grid directions, named like the actions. Seen from above with the map's first line at the top,
a right (clockwise) turn goes Up -> Right -> Down -> Left -> Up.

Modes:
- `heading`: the robot tracks where it faces; it turns only when the direction changes (90 deg left or right,
  180 deg as two 90 deg turns to the cheaper side), then walks `forward_multiplier` forward-creep calls per cell.
- `paper`: the authors' firmware, for comparison. The robot always faces its start heading: a move that way is
  a forward walk, a sideways move is turn, walk, turn back, and a move backwards is three reverse-creep calls
  (uncalibrated, as the authors had it).

Counts (heading mode):
- `fixed`: every cell gets `forward_multiplier` calls and every 90 deg turn the profile's turn calls.
- `diffused`: with the robot's measured per-call figures (`PerCall`), each cell and turn gets the count that
  keeps the *cumulative* commanded distance (per grid axis) and heading closest to the route's, so rounding
  errors do not add up (8.99 calls per cell -> 9, 9, 9 ...; 9.47 calls per 90 deg -> 9, 10, 9, 10 ...).
  Never worse than fixed counts at any point of the route, and equal to them when the figures are whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gridwalk.errors import UserError
from gridwalk.grid import ACTIONS
from gridwalk.primitives import PLAN_STEPS, PRIMITIVES

CLOCKWISE = ("Up", "Right", "Down", "Left")
MODES = ("heading", "paper")
COUNTS = ("fixed", "diffused")
PAPER_REVERSE_CALLS = 3


@dataclass(frozen=True)
class PerCall:
    """What one call of each gait does on the real floor (measured, `gridwalk calibrate fit`)."""

    forward_mm: float  # body travel of one forward-creep call
    left_deg: float  # yaw of one left-turn call (counter-clockwise, > 0)
    right_deg: float  # yaw of one right-turn call (clockwise, > 0)
    lateral_mm: float = 0.0  # sideways drift of one forward call, + = to the robot's left


@dataclass(frozen=True)
class MotionStep:
    primitive: str  # one of PRIMITIVES, or "stand" (calibration plans)
    count: int  # calls of that primitive, >= 1
    move: int  # index of the route move this step serves (0-based)
    why: str  # "turn left 90", "cell 3 of 6", ...

    def as_dict(self) -> dict:
        return {"primitive": self.primitive, "count": self.count, "move": self.move, "why": self.why}


def read_plan(motion, where: str = "motion plan") -> list[MotionStep]:
    """The steps of a plan read back from plan.json (`motion`: a list of {"primitive", "count", "move",
    "why"}), checked: the one place a plan is validated as data; everything downstream takes MotionSteps."""
    if not isinstance(motion, list):
        raise UserError(f"{where}: must be a list of steps, got {type(motion).__name__}")
    steps = []
    for i, st in enumerate(motion):
        if not isinstance(st, dict) or "primitive" not in st or "count" not in st:
            raise UserError(f"{where} step {i}: must be a mapping with 'primitive' and 'count'")
        name, count, move, why = st["primitive"], st["count"], st.get("move", 0), st.get("why", "")
        if name not in PLAN_STEPS:
            raise UserError(f"{where} step {i}: unknown primitive {name!r}; known: {', '.join(PLAN_STEPS)}")
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 0xFFFF:
            raise UserError(f"{where} step {i}: count must be an integer 1..65535, got {count!r}")
        if isinstance(move, bool) or not isinstance(move, int) or move < 0 or not isinstance(why, str):
            raise UserError(f"{where} step {i}: 'move' must be an integer >= 0 and 'why' a string")
        steps.append(MotionStep(name, count, move, why))
    return steps


def whole_calls(x: float) -> int:
    """The nearest whole number of calls to x (halves up, as the firmware rounds), at least one."""
    return max(1, math.floor(x + 0.5))


def _turn(quarter: int, calls_left: int, calls_right: int) -> tuple[str, int, str]:
    """quarter = clockwise quarter turns (1, 2 or 3) -> (primitive, calls, description)."""
    if quarter == 1:
        return "turn_right", calls_right, "turn right 90"
    if quarter == 3:
        return "turn_left", calls_left, "turn left 90"
    if 2 * calls_right <= 2 * calls_left:
        return "turn_right", 2 * calls_right, "turn right 180"
    return "turn_left", 2 * calls_left, "turn left 180"


def plan_motion(actions, *, forward_multiplier: int, turn_calls: tuple[int, int], mode: str = "heading",
                heading: str = "Down", counts: str = "fixed", per_call: PerCall | None = None,
                cell_mm: float | None = None) -> list[MotionStep]:
    """actions (ids 0..3) -> motion steps. The robot's numbers come from its profile: forward-creep calls per
    cell and turn_calls = (left, right) calls per 90 deg. `counts="diffused"` (heading mode only) needs the
    measured `per_call` figures and the cell size `cell_mm`."""
    if mode not in MODES:
        raise ValueError(f"motion mode {mode!r}: want one of {', '.join(MODES)}")
    if heading not in CLOCKWISE:
        raise ValueError(f"heading {heading!r}: want one of {', '.join(CLOCKWISE)}")
    if counts not in COUNTS:
        raise ValueError(f"counts {counts!r}: want one of {', '.join(COUNTS)}")
    if counts == "diffused" and (mode != "heading" or per_call is None or not cell_mm or cell_mm <= 0):
        raise ValueError("diffused counts need heading mode, the measured per-call figures and the cell size")
    calls_left, calls_right = turn_calls
    n = len(actions)
    steps: list[MotionStep] = []
    facing = CLOCKWISE.index(heading)
    for i, a in enumerate(actions):
        want = CLOCKWISE.index(ACTIONS[a])
        quarter = (want - facing) % 4
        cell = f"cell {i + 1} of {n}"
        if mode == "heading":
            if quarter:
                prim, calls, why = _turn(quarter, calls_left, calls_right)
                steps.append(MotionStep(prim, calls, i, why))
            steps.append(MotionStep("forward", forward_multiplier, i, f"forward, {cell}"))
            facing = want
        elif quarter == 0:
            steps.append(MotionStep("forward", forward_multiplier, i, f"forward, {cell}"))
        elif quarter == 2:
            steps.append(MotionStep("reverse", PAPER_REVERSE_CALLS, i, f"reverse, {cell}"))
        else:
            prim, calls, why = _turn(quarter, calls_left, calls_right)
            back, back_calls, back_why = _turn(4 - quarter, calls_left, calls_right)
            steps.append(MotionStep(prim, calls, i, why))
            steps.append(MotionStep("forward", forward_multiplier, i, f"forward, {cell}"))
            steps.append(MotionStep(back, back_calls, i, back_why + " (back)"))
    if counts == "diffused":
        steps = _diffuse(steps, actions, per_call, cell_mm)
    assert all(s.primitive in PRIMITIVES and s.count >= 1 for s in steps)
    return steps


# ---------------------------------------------------------------------------------------------------------
# Error diffusion of call counts.

_AXIS = {"Left": (0, -1), "Right": (0, 1), "Up": (1, -1), "Down": (1, 1)}  # grid axis (col, row), sign
_BEAM = 48  # partial count sequences kept per step (the fixed counts' one always among them)


def _best_counts(items) -> list[int]:
    """items: (size per call, target, fixed count) with signs folded in, along one error channel whose
    cumulative error after item k is E_k = sum_{i<=k} (n_i * size_i - target_i). Returns counts n_i >= 1
    minimising sum_k E_k^2 subject to |E_k| <= |F_k| (F = the fixed counts' error) at every k, so the result is
    never worse than fixed counts anywhere and equals them when every target is a whole number of calls.
    One size per channel makes this plain rounding of the cumulative target; mixed sizes (left and right
    turns) need the search, a beam over partial sequences that always keeps the fixed one."""
    eps = 1e-9
    fixed_err = 0.0
    beam = [(0.0, 0.0, 0.0, ())]  # (cost, deviation from fixed, E, counts); beam[0] is the fixed prefix
    for size, target, m in items:
        fixed_err += m * size - target
        bound = abs(fixed_err) + eps
        nxt: dict[float, tuple] = {}
        fixed_state = None
        for idx, (cost, dev, err, seq) in enumerate(beam):
            ideal = (target - err) / size
            for n in {math.floor(ideal), math.ceil(ideal), m}:
                if n < 1:
                    continue
                e = err + n * size - target
                is_fixed = idx == 0 and n == m
                if abs(e) > bound and not is_fixed:
                    continue
                state = (cost + e * e, dev + abs(n - m), e, seq + (n,))
                if is_fixed:
                    fixed_state = state
                key = round(e, 9)
                if key not in nxt or state[:2] < nxt[key][:2]:
                    nxt[key] = state
        ranked = sorted(nxt.values(), key=lambda st: st[:2])
        beam = [fixed_state] + [st for st in ranked if st is not fixed_state][:_BEAM - 1]
    best = min(beam, key=lambda st: st[:2])
    return list(best[3])


def _diffuse(steps: list[MotionStep], actions, pc: PerCall, cell_mm: float) -> list[MotionStep]:
    """Heading-mode steps with error-diffused counts: forward calls per grid axis, turn calls on the heading."""
    out = list(steps)
    fwd: dict[int, list[int]] = {0: [], 1: []}  # step indices of forward steps per grid axis
    fwd_items: dict[int, list] = {0: [], 1: []}
    turn_idx, turn_items = [], []
    for k, st in enumerate(steps):
        if st.primitive == "forward":
            axis, sign = _AXIS[ACTIONS[actions[st.move]]]
            fwd[axis].append(k)
            fwd_items[axis].append((sign * pc.forward_mm, sign * cell_mm, st.count))
        else:  # turn_left (counter-clockwise, +) or turn_right; a 180 deg turn is two quarters
            quarters = 2 if "180" in st.why else 1
            sign, size = (1, pc.left_deg) if st.primitive == "turn_left" else (-1, pc.right_deg)
            turn_idx.append(k)
            turn_items.append((sign * size, sign * 90.0 * quarters, st.count))
    for idx, items in [(fwd[0], fwd_items[0]), (fwd[1], fwd_items[1]), (turn_idx, turn_items)]:
        for k, n in zip(idx, _best_counts(items)):
            s = steps[k]
            out[k] = MotionStep(s.primitive, n, s.move, s.why)
    return out


# ---------------------------------------------------------------------------------------------------------
# What a plan does on the floor, from the measured per-call figures.

_HEADING_DEG = {"Right": 0.0, "Up": 90.0, "Left": 180.0, "Down": -90.0}  # x = column, y = up the map


def call_moves(per_call: PerCall) -> dict[str, tuple[float, float, float]]:
    """What one call of each primitive does, (forward mm, left mm, yaw deg) in the heading frame at its start.
    A reverse call is taken to move back as far as a forward call moves ahead; turns turn on the spot."""
    f, lat = per_call.forward_mm, per_call.lateral_mm
    return {"forward": (f, lat, 0.0), "reverse": (-f, -lat, 0.0), "turn_left": (0.0, 0.0, per_call.left_deg),
            "turn_right": (0.0, 0.0, -per_call.right_deg), "stand": (0.0, 0.0, 0.0)}


def dead_reckon(steps, per_call, heading: str = "Down", every_call: bool = False) -> list[tuple[float, float, float]]:
    """Pose (x mm, y mm, yaw deg) after each step (or after every call), from (0, 0) facing `heading`; x = columns
    to the right, y = rows up the map. `per_call` is a PerCall or {primitive: (forward mm, left mm, yaw deg)}:
    each call moves in the heading frame at its start, then turns."""
    moves = call_moves(per_call) if isinstance(per_call, PerCall) else per_call
    x = y = 0.0
    yaw = _HEADING_DEG[heading]
    poses = []
    for st in steps:
        st = st if isinstance(st, dict) else st.as_dict()
        dx, dy, dyaw = moves[st["primitive"]]
        for _ in range(int(st["count"])):
            c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
            x += dx * c - dy * s
            y += dx * s + dy * c
            yaw += dyaw
            if every_call:
                poses.append((x, y, yaw))
        if not every_call:
            poses.append((x, y, yaw))
    return poses


def end_point_error(steps, cells, per_call: PerCall, cell_mm: float, heading: str = "Down") -> dict:
    """Where the plan ends against the goal cell's centre, by dead reckoning from the per-call figures: the
    distance (cm), the heading error (deg) and the worst distance from the route at the end of a cell."""
    if not steps:
        return {"cm": 0.0, "heading_deg": 0.0, "worst_cell_cm": 0.0}
    (r0, c0) = cells[0]
    poses = dead_reckon(steps, per_call, heading)

    def off(pose, cell):
        r, c = cell
        return math.hypot(pose[0] - (c - c0) * cell_mm, pose[1] + (r - r0) * cell_mm) / 10.0

    worst = 0.0
    for k, st in enumerate(steps):
        st = st if isinstance(st, dict) else st.as_dict()
        last_of_cell = k + 1 == len(steps) or (steps[k + 1] if isinstance(steps[k + 1], dict)
                                               else steps[k + 1].as_dict())["move"] != st["move"]
        if last_of_cell:
            worst = max(worst, off(poses[k], cells[st["move"] + 1]))
    end = poses[-1]
    (r1, c1), (r2, c2) = cells[-2], cells[-1]
    want = math.degrees(math.atan2(-(r2 - r1), c2 - c1))
    err_deg = (end[2] - want + 180.0) % 360.0 - 180.0
    return {"cm": round(off(end, cells[-1]), 3), "heading_deg": round(err_deg, 3), "worst_cell_cm": round(worst, 3)}


def call_totals(steps) -> dict[str, int]:
    totals = {p: 0 for p in PRIMITIVES}
    for s in steps:
        totals[s.primitive] += s.count
    return totals

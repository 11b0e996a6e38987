"""From a route (grid moves) to a motion plan (robot primitives with call counts), and its duration.

Headings are grid directions, named like the actions. Seen from above with the map's first line at the top,
a right (clockwise) turn goes Up -> Right -> Down -> Left -> Up.

Modes:
- `heading`: the robot tracks where it faces; it turns only when the direction changes (90 deg left or right,
  180 deg as two 90 deg turns to the cheaper side), then walks `forward_multiplier` forward-creep calls per cell.
- `paper`: the authors' firmware, for comparison. The robot always faces its start heading: a move that way is
  a forward walk, a sideways move is turn, walk, turn back, and a move backwards is three reverse-creep calls
  (uncalibrated, as the authors had it).
"""

from __future__ import annotations

from dataclasses import dataclass

from gridwalk.grid import ACTIONS
from gridwalk.primitives import PRIMITIVES

CLOCKWISE = ("Up", "Right", "Down", "Left")
MODES = ("heading", "paper")
PAPER_REVERSE_CALLS = 3


@dataclass(frozen=True)
class MotionStep:
    primitive: str  # one of PRIMITIVES
    count: int  # calls of that primitive, >= 1
    move: int  # index of the route move this step serves (0-based)
    why: str  # "turn left 90", "cell 3 of 6", ...

    def as_dict(self) -> dict:
        return {"primitive": self.primitive, "count": self.count, "move": self.move, "why": self.why}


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
                heading: str = "Down") -> list[MotionStep]:
    """actions (ids 0..3) -> motion steps. The robot's numbers come from its profile: forward-creep calls per
    cell and turn_calls = (left, right) calls per 90 deg."""
    if mode not in MODES:
        raise ValueError(f"motion mode {mode!r}: want one of {', '.join(MODES)}")
    if heading not in CLOCKWISE:
        raise ValueError(f"heading {heading!r}: want one of {', '.join(CLOCKWISE)}")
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
    assert all(s.primitive in PRIMITIVES and s.count >= 1 for s in steps)
    return steps


def call_totals(steps) -> dict[str, int]:
    totals = {p: 0 for p in PRIMITIVES}
    for s in steps:
        totals[s.primitive] += s.count
    return totals

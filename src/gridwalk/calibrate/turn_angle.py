"""The turn angle a calibration sets: whole turn calls must make 90 deg on THIS robot and floor.

A turn call of the `fast` set turns about 30 deg, so its count per 90 deg cannot absorb a turn that is a few
percent short: a robot that turns 27.45 deg per call (a trimmed robot on a slippery floor in the twin) turns 82
deg in 3 calls and 110 in 4, and walks off the grid after two left turns. What fixes it is the commanded angle:
keep the nearest whole count K per direction and scale that direction's angle so K calls make 90 deg.

The walked angle is not proportional to the commanded one (feet slip and servo counts are whole, so it is a
staircase with a slope of its own: in the twin 1.24 deg walked per deg commanded near 26-28 deg, while walked /
commanded is 1.06, with plateaus of about 0.3 deg per call), so one proportional step overshoots a little. When
the last two runs of a direction bracket the target the step interpolates between them (its slope kept within
[0.5, 2] x the proportional one); otherwise it is proportional from the newest run (a secant through two runs on
one side of the target follows the staircase's noise). The angle always stays inside the gait set's range, and
says when it is capped.

`turn_angle_update(runs, calls)` is the pure step; `turn_angle_values(...)` the gait set's TOML values (value,
range, source) for `calibrate fit` to write into [gait.sets.NAME].
"""

from __future__ import annotations

from dataclasses import dataclass

from gridwalk.errors import UserError

QUARTER_DEG = 90.0
# Relative slope bounds of the secant step against the proportional one (walked / commanded).
SLOPE_BOUNDS = (0.5, 2.0)


@dataclass(frozen=True)
class TurnAngle:
    """One direction's new commanded angle: `angle_deg` (inside `bounds`), the whole `calls` per 90 deg it is
    for, the per-call turn it aims at (90 / calls), the step's slope (walked deg per commanded deg) and
    whether the range capped it."""

    angle_deg: float
    calls: int
    target_deg: float
    slope: float
    capped: bool
    runs: tuple[tuple[float, float], ...]


def turn_angle_update(runs, calls: int | None = None, bounds: tuple[float, float] = (1.0, 90.0)) -> TurnAngle:
    """runs: (commanded angle deg, walked deg per call) of one direction, oldest first (positive degrees).
    calls: the whole calls per 90 deg to aim at (default: the nearest for the newest run's walked turn)."""
    runs = tuple((float(a), float(w)) for a, w in runs)
    if not runs:
        raise UserError("turn angle: no measured run")
    for a, w in runs:
        if not (a > 0 and w > 0) or a != a or w != w:
            raise UserError(f"turn angle: commanded {a:g} and walked {w:g} deg per call must be > 0")
    lo, hi = bounds
    a1, w1 = runs[-1]
    n = calls if calls is not None else max(1, round(QUARTER_DEG / w1))
    target = QUARTER_DEG / n
    proportional = w1 / a1
    slope = proportional
    if len(runs) > 1:
        a0, w0 = runs[-2]
        # Only inside a bracket: the staircase makes a secant between two runs on one side of the target noise.
        if a1 != a0 and (w0 - target) * (w1 - target) < 0:
            lo_s, hi_s = (b * proportional for b in SLOPE_BOUNDS)
            slope = min(hi_s, max(lo_s, (w1 - w0) / (a1 - a0)))
    want = a1 + (target - w1) / slope
    new = min(hi, max(lo, want))
    return TurnAngle(round(new, 3) + 0.0, n, target, slope, new != want, runs)


def turn_angle_values(left_runs, right_runs, calls: tuple[int, int] | None = None, on: str = "",
                      bounds: tuple[float, float] | None = None) -> dict:
    """The gait set's `turn_angle_deg` (the left turn) and `turn_angle_right_deg` as { value, range, source },
    from each direction's runs (commanded angle, walked deg per call). `bounds`: the angle's allowed range
    (pass the set's turn_angle_deg range, `profile.about(...).range`; default 1..90)."""
    rng = bounds or (1.0, 90.0)
    out = {}
    for key, runs, k in (("turn_angle_deg", left_runs, None if calls is None else calls[0]),
                         ("turn_angle_right_deg", right_runs, None if calls is None else calls[1])):
        t = turn_angle_update(runs, k, rng)
        side = "left" if key == "turn_angle_deg" else "right"
        a, w = t.runs[-1]
        out[key] = {"value": t.angle_deg, "range": [rng[0], rng[1]], "source": (
            f"gridwalk calibrate fit {on}".rstrip() + f": {side} turn walked {w:.3f} deg per call at {a:g} deg "
            f"commanded; {t.calls} calls per 90 deg want {t.target_deg:.3f} per call, step slope {t.slope:.3f} "
            f"walked per commanded ({len(t.runs)} run{'s' if len(t.runs) > 1 else ''})"
            + (f", capped at the set's range [{rng[0]:g}, {rng[1]:g}]" if t.capped else ""))}
    return out

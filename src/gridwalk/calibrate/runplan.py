"""The calibration runs: run folders whose plan has no map route.

`neutral_plan`: stand in neutral and hold it (every servo at its neutral degrees + trim), for mounting the
horns and setting trims. `calibration_plan`:

forward x N, stand, turn left x K, stand, turn right x K. The stands (the firmware's neutral stand gait,
repeated) give time to mark where the robot is. The folder builds, simulates and flashes like any run
(`gridwalk firmware build|sim|flash RUN_DIR`); how it is marked as a plan without a route:
- plan.json: `"kind": "calibration"`, `"map": null`, empty `actions`, `cells` and `coords`, and a
  `calibration` object with the counts and what to measure;
- dataArray.h: `GW_PLAN_KIND_CALIBRATION 1`, `GW_ROUTE_LEN 0` and no route arrays; stand steps use
  `GW_PLAN_CODE_STAND` (the code of the firmware's stand gait).
"""

from __future__ import annotations

import math
from pathlib import Path

from gridwalk import __version__
from gridwalk.errors import UserError
from gridwalk.motion import MotionStep, call_totals, read_plan
from gridwalk.primitives import PLAN_STEPS, STAND

MEASURE = (
    "Before: tape a start mark under the body centre and a line along the start heading (two marks 30 cm "
    "apart ahead of the robot).",
    "After the forward calls (the robot stands still): measure the distance from the start mark along the "
    "heading line (--forward-cm), how far the body centre is off that line (--lateral-cm, + = left) and how "
    "far its heading has turned from it (--forward-yaw-deg, + = left; two marks on the body's centre line).",
    "After the left turns (it stands again): measure the yaw against the heading line with a protractor, or "
    "from two marks on the body's centre line (--left-deg).",
    "After the right turns: measure the yaw of the right turns alone, from the heading after the left turns "
    "(--right-deg).",
    "Then: gridwalk calibrate fit --forward-cm D --forward-calls N --left-deg A --left-calls K "
    "--right-deg B --right-calls K --profile PROFILE --out CALIBRATED.toml",
)


NEUTRAL = (
    "Flash it, power the servos: every servo turns to its neutral degrees (plus trim) and holds there.",
    "Mount each horn on its spline as close as it goes to the neutral stance: each leg's hip pitch at alpha0 "
    "and knee at beta0 (the two segments symmetric about the leg line, foot under the hip), hip roll leaning "
    "the leg out by gamma0 (`gridwalk robot show` prints them).",
    "What the spline's teeth cannot reach goes into the profile's [servos] trim_deg (degrees, + = the servo's "
    "own positive direction): with this firmware running, `gridwalk robot trim --port PORT [--profile P] --out "
    "NEW.toml` (P: the profile this run was made from) jogs one servo at a time until every leg is straight and square and writes the trims to a new profile "
    "(or edit trim_deg by hand, rebuild, and check again).",
)


def neutral_plan(profile) -> dict:
    """plan.json of the neutral-hold run: one stand call, after which the firmware holds the pose (pure)."""
    from gridwalk.robot import gait_duration_s, plan_duration_s

    steps = [MotionStep(STAND, 1, 0, "stand in neutral and hold it")]
    totals = {p: 0 for p in PLAN_STEPS}
    totals[STAND] = 1
    return {
        "gridwalk": __version__,
        "kind": "calibration",
        "map": None,
        "actions": [],
        "cells": [],
        "coords": [],
        "calibration": {"purpose": "neutral", "measure": list(NEUTRAL)},
        "motion": [s.as_dict() for s in steps],
        "motion_calls": totals,
        "gait_seconds": {p: gait_duration_s(profile, p) for p in PLAN_STEPS},
        "estimated_robot_seconds": round(plan_duration_s(profile, steps), 3),
    }


def calibration_steps(forward: int, turns: int, stand_calls: int) -> list[MotionStep]:
    if forward < 1 or turns < 1 or stand_calls < 1:
        raise ValueError("a calibration plan needs at least one call of each part")
    return [
        MotionStep("forward", forward, 0, f"forward x{forward}: measure the distance"),
        MotionStep(STAND, stand_calls, 0, "stand: mark the position"),
        MotionStep("turn_left", turns, 1, f"turn left x{turns}: measure the yaw"),
        MotionStep(STAND, stand_calls, 1, "stand: mark the heading"),
        MotionStep("turn_right", turns, 2, f"turn right x{turns}: measure the yaw"),
    ]


def _set_flag(profile) -> str:
    """The fit's --gait-set for a plan walked with another set than the profile's default ("" for that)."""
    default = profile.gait_set_names[0] if profile.gait_set_names else profile.gait_set
    return "" if profile.gait_set == default else f" --gait-set {profile.gait_set}"


def calibration_plan(profile, forward: int = 10, turns: int = 10, stand_s: float = 5.0) -> dict:
    """plan.json of a calibration run (pure)."""
    from gridwalk.robot import gait_duration_s, plan_duration_s

    for name, v, hi in (("--forward", forward, 1000), ("--turns", turns, 1000)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
            raise UserError(f"{name}: {v!r} is out of range (want 1..{hi})")
    if not (isinstance(stand_s, (int, float)) and math.isfinite(stand_s) and 0 < stand_s <= 600):
        raise UserError(f"--stand-s: {stand_s!r} is out of range (want a number of seconds in (0, 600])")
    stand_call_s = gait_duration_s(profile, STAND)
    stand_calls = max(1, math.ceil(stand_s / stand_call_s - 1e-9))
    steps = calibration_steps(forward, turns, stand_calls)
    motion = [s.as_dict() for s in steps]
    totals = {p: 0 for p in PLAN_STEPS}
    totals.update(call_totals([s for s in steps if s.primitive != STAND]))
    totals[STAND] = 2 * stand_calls
    return {
        "gridwalk": __version__,
        "kind": "calibration",  # no map route: forward, stand, left turns, stand, right turns
        "map": None,
        "actions": [],
        "cells": [],
        "coords": [],
        "calibration": {
            "purpose": "counts",
            "forward_calls": forward,
            "turn_calls": turns,
            "stand_calls": stand_calls,
            "stand_seconds": round(stand_calls * stand_call_s, 3),
            "measure": list(MEASURE[:-1]) + [MEASURE[-1] + _set_flag(profile)],
        },
        "motion": motion,
        "motion_calls": totals,
        "gait_seconds": {p: gait_duration_s(profile, p) for p in PLAN_STEPS},
        "estimated_robot_seconds": round(plan_duration_s(profile, steps), 3),
    }


def write_calibration_run(out: str | Path, profile_path: Path, plan: dict, gait_set: str = "") -> None:
    """The run folder, atomically: plan.json, dataArray.h, robot.toml, config.toml."""
    import shutil

    from gridwalk.export.data_array import render_plan_header
    from gridwalk.pipeline import dumps_json
    from gridwalk.runs import atomic_dir

    steps = read_plan(plan["motion"])
    c = plan["calibration"]
    if c["purpose"] == "neutral":
        title = "Neutral pose: stand and hold it, for mounting the servo horns and setting trims (no map route)"
        again = "gridwalk calibrate neutral --out DIR --profile robot.toml"
    else:
        title = (f"Calibration run: forward x{c['forward_calls']}, stand, turn left x{c['turn_calls']}, stand, "
                 f"turn right x{c['turn_calls']} (no map route)")
        again = (f"gridwalk calibrate plan --out DIR --forward {c['forward_calls']} --turns {c['turn_calls']} "
                 f"--stand-s {c['stand_seconds']:g} --profile robot.toml" + (f" --gait-set {gait_set}" if gait_set else ""))
    with atomic_dir(out) as tmp:
        (tmp / "plan.json").write_text(dumps_json(plan) + "\n", encoding="utf-8")
        (tmp / "dataArray.h").write_text(render_plan_header(steps, title=title), encoding="utf-8")
        shutil.copyfile(profile_path, tmp / "robot.toml")
        (tmp / "config.toml").write_text(
            f"# gridwalk calibration run (no map): `{again}` re-makes it;\n"
            "# the firmware commands read the robot profile from here.\n"
            'profile = "robot.toml"\n' + (f'gait_set = "{gait_set}"\n' if gait_set else ""), encoding="utf-8")

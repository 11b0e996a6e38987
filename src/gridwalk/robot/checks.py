"""Checks of a profile that need its gaits, and `load_profile`: read the schema, then check.

`gridwalk.robot.profile` validates numbers and their relations alone; a profile that passes can still make a
gait step outside the workspace or the servo limits. Such checks live here, after the gaits, so the profile
stays a plain schema that imports nothing of the robot model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.gaits import all_gaits, move_speeds
from gridwalk.robot.kinematics import REASONS, solve
from gridwalk.robot.profile import LEG_NAMES, RobotProfile, read_profile

# Which gait parameters shape which gait, for error messages.
_PARAMS = {
    "forward": "step_length_mm / lift_height_mm / lean_mm",
    "reverse": "step_length_mm / lift_height_mm / lean_mm",
    "turn_left": "turn_angle_deg / turn_lean_mm / turn_margin_mm / turn_pre_rotate / turn_lift_mm",
    "turn_right": "turn_angle_deg / turn_angle_right_deg / turn_lean_mm / turn_margin_mm / turn_pre_rotate / turn_lift_mm",
    "stand": "[geometry] / [servos]",
}


def check_gaits(profile: RobotProfile) -> None:
    """Refuse a profile whose gaits (of the selected gait set) leave the workspace or the servo limits, naming
    set, gait, move and leg. A set the robot may run (`servo_limits`) must also keep every target inside the
    exact linkage's reach (hip-roll offset included), whichever IK drives the servos."""
    checks = [None, "exact"] if profile.gait.servo_limits else [None]
    table = "[gait]" if profile.gait_set == profile.gait_set_names[0] else f"[gait.sets.{profile.gait_set}]"
    for name, g in all_gaits(profile).items():
        for ik in checks:
            sol = solve(profile, g.feet, ik)
            if not sol.ok.all():
                m, leg = (int(i) for i in np.argwhere(~sol.ok)[0])
                how = " of the exact linkage" if ik == "exact" and profile.ik != "exact" else ""
                params = _PARAMS[name] if name == "stand" else f"{table}.{_PARAMS[name]}"
                raise UserError(
                    f"robot profile {profile.source or profile.name}: gait set {profile.gait_set!r}: {params} make "
                    f"gait {name!r} move {m} ({g.labels[m]}) unreachable{how} for leg {leg} ({LEG_NAMES[leg]}): "
                    f"{REASONS[int(sol.reason[m, leg])]}")


def check_stability(profile: RobotProfile) -> None:
    """Refuse a gait set whose creeps (forward, reverse, turns) lift more than one foot at once or bring the body
    centre closer to the support polygon's edge than they promise (gridwalk.robot.stability.creep_problem): at
    the commanded targets for every set, and at every tick of the servo interpolation (where the exact linkage
    puts the feet) for a set the robot may run (`servo_limits`; the authors' `paper` set is for comparison)."""
    from gridwalk.robot.stability import creep_problem

    table = "[gait]" if profile.gait_set == profile.gait_set_names[0] else f"[gait.sets.{profile.gait_set}]"
    for name in all_gaits(profile):
        if name == "stand":
            continue
        why = creep_problem(profile, name, at_ticks=profile.gait.servo_limits)
        if why is not None:
            ik = (f" (the paper IK drives its servos: ik = \"exact\" in {table} puts the feet where the gait "
                  "says)") if "exact linkage" in why and profile.gait.ik != "exact" else ""
            raise UserError(f"robot profile {profile.source or profile.name}: gait set {profile.gait_set!r} "
                            f"({table}): gait {name!r} is not statically stable: {why}{ik}")


def servo_limit_violations(profile: RobotProfile) -> list[str]:
    """What keeps the selected gait set off a real robot: moves faster than the servo speed limit and targets
    outside the exact linkage's reach (empty for a `servo_limits` set, which is built and checked to avoid
    both)."""
    out = []
    limit = profile.servos.speed_limit_deg_s
    for name, g in all_gaits(profile).items():
        v = move_speeds(profile, g)
        fast = np.flatnonzero(v > limit * (1 + 1e-9))
        if len(fast):
            m = int(fast[np.argmax(v[fast])])
            out.append(f"gait {name!r}: {len(fast)} of {len(v)} moves faster than the servos' {limit:g} deg/s "
                       f"(move {m} {g.labels[m]}: {v[m]:.0f} deg/s)")
        sol = solve(profile, g.feet, "exact")
        if not sol.ok.all():
            m, leg = (int(i) for i in np.argwhere(~sol.ok)[0])
            out.append(f"gait {name!r}: move {m} ({g.labels[m]}) leaves the exact linkage's reach for leg {leg} "
                       f"({LEG_NAMES[leg]}): {REASONS[int(sol.reason[m, leg])]}")
    return out


def refuse_unsafe_gait_set(profile: RobotProfile) -> None:
    """A gait set the servos cannot follow (or whose feet leave the exact reach) never reaches the robot."""
    problems = servo_limit_violations(profile)
    if not profile.gait.servo_limits or problems:
        why = problems[0] if problems else "it does not keep the servo limits (servo_limits = false)"
        safe = [g.name for g in profile.gait_sets if g.servo_limits]
        hint = f"; build with gait_set = {safe[0]!r}" if safe else ""
        raise UserError(f"gait set {profile.gait_set!r} is not for the robot: {why}{hint}")


def check_profile(profile: RobotProfile) -> RobotProfile:
    """Every check that needs the robot model (the gaits' reach and static stability, of every gait set);
    returns the profile."""
    for g in profile.gait_sets or (profile.gait,):
        p = profile.with_gait_set(g.name)
        check_gaits(p)
        check_stability(p)
    return profile


def load_profile(path: str | Path | None = None) -> RobotProfile:
    """Read a robot profile TOML (the default profile when path is None), validated and checked."""
    return check_profile(read_profile(path))

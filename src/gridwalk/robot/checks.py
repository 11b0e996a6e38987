"""Checks of a profile that need its gaits, and `load_profile`: read the schema, then check.

`gridwalk.robot.profile` validates numbers and their relations alone; a profile that passes can still make a
gait step outside the workspace or the servo limits. Such checks live here, after the gaits, so the profile
stays a plain schema that imports nothing of the robot model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.gaits import all_gaits
from gridwalk.robot.kinematics import REASONS, solve
from gridwalk.robot.profile import LEG_NAMES, RobotProfile, read_profile

# Which gait parameters shape which gait, for error messages.
_PARAMS = {
    "forward": "[gait].step_length_mm / lift_height_mm / lean_mm",
    "reverse": "[gait].step_length_mm / lift_height_mm / lean_mm",
    "turn_left": "[gait].turn_angle_deg / lift_height_mm / lean_mm",
    "turn_right": "[gait].turn_angle_deg / lift_height_mm / lean_mm",
    "stand": "[geometry] / [servos]",
}


def check_gaits(profile: RobotProfile) -> None:
    """Refuse a profile whose gaits leave the workspace or the servo limits, naming gait, move and leg."""
    for name, g in all_gaits(profile).items():
        sol = solve(profile, g.feet)
        if not sol.ok.all():
            m, leg = (int(i) for i in np.argwhere(~sol.ok)[0])
            raise UserError(
                f"robot profile {profile.source or profile.name}: {_PARAMS[name]} make gait {name!r} move {m} "
                f"({g.labels[m]}) unreachable for leg {leg} ({LEG_NAMES[leg]}): {REASONS[int(sol.reason[m, leg])]}")


def check_profile(profile: RobotProfile) -> RobotProfile:
    """Every check that needs the robot model (today: the gaits' reach); returns the profile."""
    check_gaits(profile)
    return profile


def load_profile(path: str | Path | None = None) -> RobotProfile:
    """Read a robot profile TOML (the default profile when path is None), validated and checked."""
    return check_profile(read_profile(path))

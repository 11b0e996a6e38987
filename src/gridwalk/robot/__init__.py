"""The robot as data: profile (TOML), the paper's kinematics, gaits, servo mapping, pose streams, C tables.

Public API: load_profile (read and check), read_profile (the schema only), RobotProfile, DEFAULT_PROFILE,
gait_duration_s, plan_poses, PoseStream. Only numpy is imported here; the C-table writer and CLI load on use.
"""

from gridwalk.robot.checks import check_profile, load_profile
from gridwalk.robot.gaits import GAIT_NAMES, Gait, all_gaits, gait, gait_duration_s, nominal_motion
from gridwalk.robot.kinematics import (
    UnreachableError,
    fk_offsets,
    forward_kinematics,
    ik_offsets,
    inverse_kinematics,
    joint_to_servo_deg,
    neutral_feet,
    offsets_to_servos,
    servo_deg_to_counts,
    servo_deg_to_joint,
    solve,
)
from gridwalk.robot.poses import PoseStream, gait_poses, plan_duration_s, plan_poses
from gridwalk.robot.profile import DEFAULT_PROFILE, RobotProfile, parse_profile, read_profile

__all__ = [
    "DEFAULT_PROFILE", "GAIT_NAMES", "Gait", "PoseStream", "RobotProfile", "UnreachableError", "check_profile",
    "fk_offsets", "forward_kinematics", "all_gaits", "gait", "gait_duration_s", "gait_poses", "ik_offsets",
    "inverse_kinematics", "joint_to_servo_deg", "load_profile", "neutral_feet", "nominal_motion",
    "offsets_to_servos", "parse_profile", "plan_duration_s", "plan_poses", "read_profile", "servo_deg_to_counts",
    "servo_deg_to_joint", "solve",
]

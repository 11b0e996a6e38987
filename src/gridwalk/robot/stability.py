"""Static stability: the body centre's margin inside the support polygon, per gait move and per tick."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gridwalk.robot.gaits import gait
from gridwalk.robot.kinematics import fk_exact, neutral_feet, servo_deg_to_joint
from gridwalk.robot.poses import expand_call
from gridwalk.robot.profile import RobotProfile


def support_margin(xy: np.ndarray, planted: np.ndarray) -> float:
    """Signed distance (mm) of the body centre (0, 0) inside the support polygon of the planted feet
    (convex hull, body frame); negative outside, -inf with fewer than three feet down."""
    pts = xy[:, planted].T
    if len(pts) < 3:
        return -math.inf
    # Convex hull (monotone chain) of at most four points, counter-clockwise.
    pts = sorted(map(tuple, pts))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for pt in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], pt) <= 0:
            lower.pop()
        lower.append(pt)
    for pt in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], pt) <= 0:
            upper.pop()
        upper.append(pt)
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:
        return -math.inf
    margin = math.inf
    for a, b in zip(hull, hull[1:] + hull[:1]):
        ex, ey = b[0] - a[0], b[1] - a[1]
        # Left of a CCW edge is inside: distance of the origin to the edge line.
        margin = min(margin, (ex * (0 - a[1]) - ey * (0 - a[0])) / math.hypot(ex, ey))
    return margin


@dataclass(frozen=True)
class Stability:
    """Static stability of one gait call. Margins are the body centre's distance inside the support polygon
    (mm); `keyframe_margin_mm` over the commanded move targets, `tick_margin_mm` over every tick's feet from
    the exact linkage's FK of the interpolated servo degrees (where the feet physically are, whichever IK
    drove them). `max_lifted` is the most feet up at once; `planted_z_mm` the largest |z| of a foot that counts
    as planted (servo-space interpolation bends the foot path between targets, and the paper IK misplaces
    sideways feet)."""

    keyframe_margin_mm: float
    tick_margin_mm: float
    max_lifted: int
    planted_z_mm: float


def gait_stability(profile: RobotProfile, name: str, lift_tol_mm: float = 2.0) -> Stability:
    g = gait(profile, name)
    corner = neutral_feet(profile)[:2]
    key = min(support_margin(corner + f[:2], f[2] <= 0) for f in g.feet)
    _, deg = expand_call(profile, g)
    feet = fk_exact(profile, servo_deg_to_joint(profile, deg))
    lifted = feet[:, 2, :] > lift_tol_mm
    tick = min(support_margin(corner + f[:2], ~up) for f, up in zip(feet, lifted))
    planted_z = float(np.abs(np.where(lifted, 0.0, feet[:, 2, :])).max())
    return Stability(float(key), float(tick), int(lifted.sum(axis=1).max()), planted_z)

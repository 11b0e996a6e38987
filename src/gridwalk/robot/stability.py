"""Static stability: the body centre's margin inside the support polygon, per gait move and per tick."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gridwalk.robot.gaits import gait
from gridwalk.robot.kinematics import fk_exact, neutral_feet, servo_deg_to_joint
from gridwalk.robot.poses import expand_call, ticks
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


_I, _J = np.array([(i, j) for i in range(4) for j in range(i + 1, 4)]).T  # the six pairs of feet
_O = np.array([[k for k in range(4) if k not in (i, j)] for i, j in zip(_I, _J)])  # the other two of each


def support_margins(xy: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """support_margin of many stances at once: xy (T, 2, 4) feet in the body frame, planted (T, 4) -> (T,).
    A pair of planted feet is an edge of their convex hull when every other planted foot lies on one side of
    its line; the margin is the least distance of the body centre inside those edges, as support_margin's.
    Stances with coincident or collinear feet are left to support_margin."""
    xy = np.asarray(xy, dtype=float)
    planted = np.asarray(planted, dtype=bool)
    tol = 1e-9
    a, e = xy[:, :, _I], xy[:, :, _J] - xy[:, :, _I]  # (T, 2, 6)
    n = np.hypot(e[:, 0], e[:, 1])  # (T, 6)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = xy[:, :, _O] - a[..., None]  # (T, 2, 6, 2): the other feet from the edge's start
        d = (e[:, 0, :, None] * p[:, 1] - e[:, 1, :, None] * p[:, 0]) / n[..., None]  # + left of the edge
        origin = (e[:, 1] * a[:, 0] - e[:, 0] * a[:, 1]) / n  # the body centre's side, same sign convention
    other = planted[:, _O]  # (T, 6, 2)
    left = np.all(~other | (d >= -tol), axis=2) & np.any(other & (d > tol), axis=2)
    right = np.all(~other | (d <= tol), axis=2) & np.any(other & (d < -tol), axis=2)
    both = planted[:, _I] & planted[:, _J] & (n > 0)
    hull = both & (left | right)
    m = np.where(hull, np.where(left, origin, -origin), np.inf).min(axis=1)
    on_line = both & np.all(~other | (np.abs(d) <= tol), axis=2)
    down = planted.sum(axis=1)
    m[down < 3] = -np.inf
    odd = (down >= 3) & ((hull.sum(axis=1) < 3) | on_line.any(axis=1) | (n == 0).any(axis=1))
    for t in np.flatnonzero(odd):
        m[t] = support_margin(xy[t], planted[t])
    return m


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


LIFT_TOL_MM = 2.0  # a foot more than this above the floor (exact linkage) is off it
MARGIN_TOL_MM = 0.05  # what the 1/64 mm feet steps of a move table may take off a promised margin


def _tick_feet(profile: RobotProfile, g) -> tuple[np.ndarray, np.ndarray]:
    """(feet (T, 3, 4) where the exact linkage puts them at every tick of one call, the move of each tick)."""
    _, deg = expand_call(profile, g)
    feet = fk_exact(profile, servo_deg_to_joint(profile, deg))
    move = np.repeat(np.arange(len(g.ms)), [ticks(T, profile.gait.tick_ms) for T in g.ms])
    return feet, move


def gait_stability(profile: RobotProfile, name: str, lift_tol_mm: float = LIFT_TOL_MM) -> Stability:
    g = gait(profile, name)
    corner = neutral_feet(profile)[:2]
    key = min(support_margin(corner + f[:2], f[2] <= 0) for f in g.feet)
    feet, _ = _tick_feet(profile, g)
    lifted = feet[:, 2, :] > lift_tol_mm
    tick = support_margins(corner + feet[:, :2, :], ~lifted).min()
    planted_z = float(np.abs(np.where(lifted, 0.0, feet[:, 2, :])).max())
    return Stability(float(key), float(tick), int(lifted.sum(axis=1).max()), planted_z)


def promised_margin_mm(profile: RobotProfile, name: str) -> float:
    """The static margin a creep promises: a margin-placed turn's `turn_margin_mm`, else 0 (the body centre
    inside the support triangle of the three feet down)."""
    gp = profile.gait
    return float(gp.turn_margin_mm) if name.startswith("turn_") and gp.turn_margin_mm is not None else 0.0


@lru_cache(maxsize=64)  # every load of the same profile asks again (a profile is a frozen, hashable value)
def creep_problem(profile: RobotProfile, name: str, at_ticks: bool) -> str | None:
    """What breaks a creep's promise in one call of gait `name`: a move with more than one foot off the floor,
    or the body centre closer to the edge of the feet's support polygon than `promised_margin_mm` (at the
    commanded targets; with `at_ticks`, also at every tick, feet where the exact linkage puts them). None: kept."""
    g = gait(profile, name)
    corner = neutral_feet(profile)[:2]
    want = promised_margin_mm(profile, name)
    names = ("LF", "LR", "RF", "RR")
    stances = [(g.feet[:, :2, :], g.feet[:, 2, :] > 0, np.arange(len(g.ms)), "at its target")]
    if at_ticks:
        feet, move = _tick_feet(profile, g)
        stances.append((feet[:, :2, :], feet[:, 2, :] > LIFT_TOL_MM, move,
                        "at a tick, where the exact linkage puts the feet"))
    for xy, up, move, where in stances:
        many = np.flatnonzero(up.sum(axis=1) > 1)
        if len(many):
            t = int(many[0])
            m = int(move[t])
            feet_up = ", ".join(n for n, u in zip(names, up[t]) if u)
            return (f"move {m} ({g.labels[m]}) has {int(up[t].sum())} feet off the floor ({feet_up}) {where}; "
                    "a creep keeps three down")
        margin = support_margins(corner + xy, ~up)
        t = int(np.argmin(margin))
        if not margin[t] > want - (MARGIN_TOL_MM if want > 0 else 0.0):
            m = int(move[t])
            at = ("on the edge of" if abs(margin[t]) < 0.05 else f"{margin[t]:.1f} mm inside" if margin[t] > 0
                  else "outside" if margin[t] == -math.inf else f"{-margin[t]:.1f} mm outside") + \
                " the support polygon of its feet down"
            promise = f"the {want:g} mm turn_margin_mm promises" if want > 0 else "a creep keeps it inside"
            return f"move {m} ({g.labels[m]}) puts the body centre {at} {where}; {promise}"
    return None

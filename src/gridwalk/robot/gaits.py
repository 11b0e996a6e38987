"""Gaits as data: keyframe tables expanded into move tables (feet offsets 3x4 mm + move time ms).

A keyframe either moves the body (a new body pose in the ground frame of the call, all feet planted) or steps one
foot (lift, move, lower: three sub-moves) to a new ground position. Feet offsets of every move follow from the
body pose and the feet's ground positions, so a table cannot make a planted foot slide unless it says so; the
nominal displacement and yaw are then measured back from the move table alone (rigid fit of the planted feet),
which is how the firmware's tables are checked too.

Forward creep (one call, rear-before-front on each side, body leaning away from the stepping side; body
travel as a fraction of the call's 1.5 step lengths, 105 mm nominal):
    lean right, body 0.075 | LR, LF half steps
    lean left,  body 0.3   | RR, RF full steps
    lean right, body 0.7   | LR, LF full steps
    lean left,  body 0.925 | RR, RF half steps
    centred,    body 1.0
A gait set's `forward_yaw_correction_deg` c (a measured forward yaw's cure) turns the body by c over the call
in proportion to its travel, each foot stepping to where its corner is then. Reverse creep is its mirror image
in x (front legs lead), with the correction turning the same way as forward's (what the twin says of a robot's
reverse yaw). Left turn: lean right | LF, LR onto the arc of the
paper's turn-position equation, body_radius * (cos, sin)(phi_i + f) | lean left | RR, RF onto the arc |
rotate the body by f with all feet planted. The right turn is its mirror image in y.
The turn's structure keys (all unset: the paper's turn above) split it: with `turn_pre_rotate` = k the body
turns k f while it leans right and the rest in the last move, so the feet swing from -k f to (1 - k) f about
their corners (k = 0.5: twice the turn for the same reach); `turn_margin_mm` places the body, before each pair
of steps, at the point nearest the centre that keeps that static margin in both support triangles (instead of
the +-turn_lean_mm leans and the 1/3 rule); `turn_lift_mm` and `turn_body_move_ms` set the turn's lift and its
body moves' time before lengthening, `turn_settle_ms` holds after each lean. A fast body move with all four feet
down rocks the robot and makes unloaded feet slip (bench/bench_turn.py); so the turn's leans are kept small.

A gait set's `body_move_segments` > 1 splits each forward (and reverse) body move into that many eased pieces (see
`_Builder.body_to`); 1, the default, keeps one linear move, as `standard` and `paper` have.

Servo speed (a gait set with `servo_limits`): a move whose fastest servo would turn faster than the profile's
derated `speed_limit_deg_s` is lengthened to the next whole tick that keeps it within the limit (speed is judged
over a move: the interpolation is linear in servo degrees, so every tick of it steps the same amount), and a
foot's "lower" is followed by a `touchdown_hold_ms` hold so it lands before the next foot lifts. A set without
`servo_limits` (the authors' `paper` timing) keeps its moves as written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gridwalk.errors import UserError
from gridwalk.primitives import PRIMITIVES
from gridwalk.robot.kinematics import joint_to_servo_deg, neutral_feet, solve, theta0
from gridwalk.robot.profile import RobotProfile

GAIT_NAMES: tuple[str, ...] = PRIMITIVES + ("stand",)
LF, LR, RF, RR = 0, 1, 2, 3
_SHORT = ("LF", "LR", "RF", "RR")

# Body travel of the creep's five body moves as a fraction of the call's travel (1.5 step lengths). A grid
# search (steps of 0.025) for the largest worst-case static margin of the paper robot found 0.075 / 0.925 for
# the half-step moves (19.4 mm; even fifths give 8.7 mm: the body is too far forward when a front leg lifts).
CREEP_BODY = (0.075, 0.3, 0.7, 0.925, 1.0)

# Move tables hold feet offsets in steps of 1/64 mm: the firmware stores them as int16 (half the flash of
# float, +-512 mm), and k / 64 is exact in float32, in double and in the 6 decimals of the golden files, so
# Python, the header and the UNO hold the very same numbers.
FEET_STEPS_PER_MM = 64


@dataclass(frozen=True)
class Gait:
    """One call of a gait: moves[i] takes the feet to `feet[i]` (offsets 3x4 mm) in `ms[i]` milliseconds."""

    name: str
    feet: np.ndarray  # (M, 3, 4) float mm, offsets from the neutral stance
    ms: np.ndarray  # (M,) int
    labels: tuple[str, ...]  # what each move does, for tables and logs
    base_ms: np.ndarray | None = None  # (M,) move times as the gait set writes them, before lengthening

    @property
    def lengthened(self) -> tuple[int, ...]:
        """Indices of the moves lengthened to the servo speed limit."""
        if self.base_ms is None:
            return ()
        return tuple(int(i) for i in np.flatnonzero(self.ms != self.base_ms))

    @property
    def duration_ms(self) -> int:
        return int(self.ms.sum())

    @property
    def duration_s(self) -> float:
        return self.duration_ms / 1000.0


class _Builder:
    """Tracks the body pose (x, y, yaw) and feet ground positions (2x4) in the call's ground frame."""

    def __init__(self, profile: RobotProfile):
        self.p = profile
        self.corner = neutral_feet(profile)[:2]
        self.ground = self.corner.copy()
        self.body = np.zeros(3)
        self.lift = np.zeros(4)
        self.feet: list[np.ndarray] = []
        self.ms: list[int] = []
        self.labels: list[str] = []

    def _offsets(self) -> np.ndarray:
        x, y, yaw = self.body
        c, s = math.cos(yaw), math.sin(yaw)
        rel = self.ground - np.array([[x], [y]])
        local = np.array([[c, s], [-s, c]]) @ rel  # ground -> body frame
        return np.vstack([local - self.corner, self.lift[None, :]])

    def _emit(self, ms: int, label: str) -> None:
        # Tables are kept to 1/64 mm: the last move is exactly the neutral stance, and the header and golden
        # files carry the very numbers Python plays.
        self.feet.append(np.round(self._offsets() * FEET_STEPS_PER_MM) / FEET_STEPS_PER_MM + 0.0)
        self.ms.append(int(ms))
        self.labels.append(label)

    def body_to(self, x: float, y: float, yaw: float = 0.0, label: str = "body", ms: int | None = None,
                segments: int = 1) -> None:
        """Move the body (all feet planted) to (x, y, yaw) in `ms` (default `body_move_ms`). In `segments` > 1
        pieces the body follows a cosine ease-in / ease-out: a linear move starts and stops the 0.45 kg body at
        once, which rocks a fast creep onto two feet; the pieces' speeds rise and fall instead (each piece is
        still linear in servo space and is lengthened to the speed limit like any move)."""
        start, end = self.body.copy(), np.array([x, y, yaw], dtype=float)
        ms = self.p.gait.body_move_ms if ms is None else ms
        # The pieces end on whole servo ticks (the firmware plays whole ticks), the ease sampled at those times.
        tick = self.p.gait.tick_ms
        edges = [0] + [tick * round(ms * i / segments / tick) for i in range(1, segments)] + [ms]
        for t0, t1 in zip(edges, edges[1:]):
            self.body = start + (end - start) * (1 - math.cos(math.pi * t1 / ms)) / 2
            self._emit(t1 - t0, label)

    def step(self, leg: int, gx: float, gy: float, lift: float | None = None) -> None:
        """Lift, carry to ground position (gx, gy), lower: the paper's three ~100 ms foot sub-moves."""
        t = self.p.gait.foot_sub_move_ms
        self.lift[leg] = self.p.gait.lift_height_mm if lift is None else lift
        self._emit(t, f"lift {_SHORT[leg]}")
        self.ground[:, leg] = (gx, gy)
        self._emit(t, f"move {_SHORT[leg]}")
        self.lift[leg] = 0.0
        self._emit(t, f"lower {_SHORT[leg]}")
        if self.p.gait.touchdown_hold_ms > 0:
            self._emit(self.p.gait.touchdown_hold_ms, f"hold {_SHORT[leg]}")

    def gait(self, name: str) -> Gait:
        return Gait(name, np.array(self.feet), np.array(self.ms, dtype=np.int64), tuple(self.labels))


def _forward(profile: RobotProfile, yaw_sign: float = 1.0) -> Gait:
    g = profile.gait
    s, e = g.step_length_mm, g.lean_mm
    travel = 1.5 * s
    b = _Builder(profile)
    cx, cy = b.corner
    k = g.body_move_segments
    # A forward-yaw correction c turns the body by c over the call, in proportion to its travel: each foot steps
    # to where its corner is when the body, `ahead` along, has turned c * ahead / travel (the call still ends in
    # the neutral stance). c = 0 is the plain creep, to the bit.
    c = yaw_sign * math.radians(g.forward_yaw_correction_deg or 0.0)

    def turned(ahead):
        return c * ahead / travel

    def feet_to(legs, ahead):
        a = turned(ahead)
        ca, sa = math.cos(a) - 1.0, math.sin(a)
        for leg in legs:
            b.step(leg, cx[leg] + ahead + (ca * cx[leg] - sa * cy[leg]), cy[leg] + (sa * cx[leg] + ca * cy[leg]))

    at = [(CREEP_BODY[i] * travel, lean) for i, lean in enumerate((-e, +e, -e, +e, 0.0))]
    ms = _creep_body_ms(g, at)
    b.body_to(*at[0], turned(at[0][0]), label="lean right", segments=k, ms=ms[0])
    feet_to((LR, LF), 0.5 * s)
    b.body_to(*at[1], turned(at[1][0]), label="lean left", segments=k, ms=ms[1])
    feet_to((RR, RF), s)
    b.body_to(*at[2], turned(at[2][0]), label="lean right", segments=k, ms=ms[2])
    feet_to((LR, LF), 1.5 * s)
    b.body_to(*at[3], turned(at[3][0]), label="lean left", segments=k, ms=ms[3])
    feet_to((RR, RF), 1.5 * s)
    b.body_to(*at[4], turned(at[4][0]), label="centre", segments=k, ms=ms[4])
    return b.gait("forward")


def _creep_body_ms(g, at) -> list[int]:
    """The creep's five body-move times: body_move_ms each, or with `body_move_by_distance` body_move_ms for the
    longest and sqrt(its distance / the longest's) of it for the others, up to whole ticks: an eased move's peak
    acceleration goes as distance / time^2, so every move then shakes the robot as little as the longest does,
    and the short ones (the call's first and last, 16 of 50 mm) stop wasting time."""
    if not g.body_move_by_distance:
        return [g.body_move_ms] * len(at)
    d = [math.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1) in zip([(0.0, 0.0)] + at[:-1], at)]
    longest = max(d)
    return [int(g.tick_ms * math.ceil(g.body_move_ms * math.sqrt(di / longest) / g.tick_ms - 1e-9)) for di in d]


def _turn_left(profile: RobotProfile, angle_deg: float | None = None) -> Gait:
    g = profile.gait
    f = math.radians(g.turn_angle_deg if angle_deg is None else angle_deg)
    e = g.turn_lean
    b = _Builder(profile)
    # The paper's turn position: each foot at body_radius * (cos, sin)(phi_i + f), phi_i its corner angle.
    r = profile.geometry.body_radius_mm
    phi = np.arctan2(b.corner[1], b.corner[0])
    target = r * np.vstack([np.cos(phi + f), np.sin(phi + f)])
    order = ((LF, LR), (RR, RF))
    if g.turn_margin_mm is None:
        # Rotated left feet sit further back (front) and inward (rear), which pulls the support triangles behind
        # the body centre; the body follows the front foot's backward shift, 1/3 then 2/3 of it, and the right
        # rear foot steps before the right front. Without this the right-front lift had a -3.3 mm margin; with
        # it the worst margin is about 19.6 mm (a grid search over both shifts and both step orders).
        back = target[0, LF] - b.corner[0, LF]
        at = [(back / 3, -e), (2 * back / 3, +e)]
    else:
        try:
            at = turn_body_points(b.corner, target, order, g.turn_margin_mm)
        except UserError as e:
            raise UserError(f"robot profile {profile.source or profile.name}: gait set {profile.gait_set!r}: "
                            f"{e}") from None
    # The body turns by turn_pre_rotate * f before the steps (feet then start behind their corners, end ahead
    # of them) and the rest after them, with all feet planted.
    yaw = (g.turn_pre_rotate or 0.0) * f
    ms = g.turn_body_ms
    for (x, y), legs, label in zip(at, order, ("lean right", "lean left")):
        b.body_to(x, y, yaw, label=label, ms=ms)
        if g.turn_settle_ms:
            b._emit(g.turn_settle_ms, "settle")
        for leg in legs:
            b.step(leg, *target[:, leg], lift=g.turn_lift)
    b.body_to(0.0, 0.0, f, label="rotate", ms=ms)
    return b.gait("turn_left")


def _inside(tri: np.ndarray, margin: float) -> list[tuple[np.ndarray, float]]:
    """Half-planes (n, c), n.p >= c, of the points at least `margin` inside the triangle tri (2x3)."""
    centre = tri.mean(axis=1)
    t = tri[:, np.argsort(np.arctan2(tri[1] - centre[1], tri[0] - centre[0]))]  # counter-clockwise
    out = []
    for i in range(3):
        a, edge = t[:, i], t[:, (i + 1) % 3] - t[:, i]
        n = np.array([-edge[1], edge[0]]) / math.hypot(*edge)  # inward: left of a counter-clockwise edge
        out.append((n, float(n @ a) + margin))
    return out


def turn_body_points(corner: np.ndarray, target: np.ndarray, order, margin: float) -> list[tuple[float, float]]:
    """Where the body centre goes (ground frame) before each pair of steps: the point nearest the neutral
    centre with at least `margin` mm of static margin in the support triangle of every step of the pair (feet
    already stepped at their targets). Nearest keeps the legs' reach for the turn itself; it is a tiny
    quadratic programme, solved exactly by trying the centre, its projections on the constraint lines and
    their intersections."""
    ground = corner.copy()
    out = []
    for legs in order:
        cons = []
        for leg in legs:
            cons += _inside(ground[:, [i for i in range(4) if i != leg]], margin)
            ground[:, leg] = target[:, leg]
        cands = [np.zeros(2)] + [n * c for n, c in cons]
        for i in range(len(cons)):
            for j in range(i + 1, len(cons)):
                a = np.array([cons[i][0], cons[j][0]])
                if abs(np.linalg.det(a)) > 1e-12:
                    cands.append(np.linalg.solve(a, [cons[i][1], cons[j][1]]))
        ok = [q for q in cands if all(n @ q >= c - 1e-9 for n, c in cons)]
        if not ok:
            raise UserError(f"turn_margin_mm = {margin:g}: no body position keeps that static margin while "
                            f"legs {', '.join(_SHORT[leg] for leg in legs)} step")
        q = min(ok, key=lambda q: float(q @ q))
        out.append((float(q[0]), float(q[1])))
    return out


def _mirror(gait: Gait, name: str, axis: int) -> Gait:
    """Mirror a gait in x (axis 0: front <-> rear) or y (axis 1: left <-> right)."""
    swap = [LR, LF, RR, RF] if axis == 0 else [RF, RR, LF, LR]
    feet = gait.feet[:, :, swap].copy()
    feet[:, axis, :] *= -1
    names = dict(zip(_SHORT, [_SHORT[i] for i in swap]))
    labels = []
    for lab in gait.labels:
        word, _, rest = lab.partition(" ")
        if rest in names:
            labels.append(f"{word} {names[rest]}")
        elif axis == 1 and rest in ("left", "right"):
            labels.append(f"{word} {'right' if rest == 'left' else 'left'}")
        else:
            labels.append(lab)
    return Gait(name, feet, gait.ms.copy(), tuple(labels), None if gait.base_ms is None else gait.base_ms.copy())


def _stand(profile: RobotProfile) -> Gait:
    b = _Builder(profile)
    b.body_to(0.0, 0.0, label="neutral")
    return b.gait("stand")


def _build(profile: RobotProfile) -> dict[str, Gait]:
    fwd = _forward(profile)
    left = _turn_left(profile)
    # The right turn is the mirror image of a left turn of its own angle (turn_angle_right_deg, default the same).
    right = left if profile.gait.turn_angle_right_deg is None else _turn_left(profile, profile.gait.turn_angle_right_deg)
    table = {
        "forward": fwd,
        # Reverse is the mirror image of forward, but its correction turns the same way: in the twin a robot's
        # reverse yaw from hip-roll zero errors has the sign of its forward yaw (bench/bench_forward_yaw.py).
        "reverse": _mirror(_forward(profile, -1.0) if profile.gait.forward_yaw_correction_deg else fwd, "reverse", 0),
        "turn_left": left,
        "turn_right": _mirror(right, "turn_right", 1),
        "stand": _stand(profile),
    }
    if profile.gait.servo_limits:
        table = {n: _speed_limited(profile, g) for n, g in table.items()}
    return table


def _move_degrees(profile: RobotProfile, g: Gait) -> np.ndarray:
    """(M + 1, 12) servo degrees: the neutral pose every gait starts from, then each move's target."""
    neutral = joint_to_servo_deg(profile, theta0(profile))[0]
    return np.vstack([neutral[None, :], solve(profile, g.feet).deg])


def move_speeds(profile: RobotProfile, g: Gait) -> np.ndarray:
    """(M,) deg/s: the fastest servo of each move (its largest change over the move's time)."""
    deg = _move_degrees(profile, g)
    return np.abs(np.diff(deg, axis=0)).max(axis=1) * 1000.0 / g.ms


def _speed_limited(profile: RobotProfile, g: Gait) -> Gait:
    """The gait with every move lengthened, to whole ticks, until no servo exceeds the speed limit."""
    tick = profile.gait.tick_ms
    limit = profile.servos.speed_limit_deg_s
    step = np.abs(np.diff(_move_degrees(profile, g), axis=0)).max(axis=1)  # deg
    need = step * 1000.0 / limit  # ms
    # 1e-9: a move exactly at the limit stays; the firmware allows itself 0.5 % for float rounding.
    lengthened = tick * np.ceil(need / tick - 1e-9).astype(np.int64)
    ms = np.where(g.ms * (1 + 1e-12) < need, lengthened, g.ms).astype(np.int64)
    return Gait(g.name, g.feet, ms, g.labels, g.ms.copy())


@lru_cache(maxsize=32)
def all_gaits(profile: RobotProfile) -> dict[str, Gait]:
    """All gaits of the profile, keyed by name (the four primitives, then "stand")."""
    return _build(profile)


def gait(profile: RobotProfile, name: str) -> Gait:
    table = all_gaits(profile)
    if name not in table:
        raise UserError(f"unknown gait {name!r}; known: {', '.join(GAIT_NAMES)}")
    return table[name]


def gait_duration_s(profile: RobotProfile, name: str) -> float:
    """Duration of one call of the gait (the sum of its move times), seconds."""
    return gait(profile, name).duration_s


# ---------------------------------------------------------------------------------------------------------
# Analysis: nominal motion from the move table (static stability is in gridwalk.robot.stability).

def _rigid_fit(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """R, d minimising |p - (R q + d)| over 2xk point sets (2-D Kabsch), and the worst residual."""
    pc, qc = p.mean(axis=1, keepdims=True), q.mean(axis=1, keepdims=True)
    h = (q - qc) @ (p - pc).T
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    d = pc - R @ qc
    return R, d, float(np.abs(p - (R @ q + d)).max())


@dataclass(frozen=True)
class Motion:
    dx_mm: float  # body displacement of one call, in the body frame at its start
    dy_mm: float
    yaw_deg: float
    slip_mm: float  # worst non-rigid motion of planted feet (0 for a sound table)


def nominal_motion(profile: RobotProfile, g: Gait) -> Motion:
    """Body displacement and yaw of one call, measured from the move table: during each move the planted feet
    (z offset 0 before and after) stay put on the ground, so the body moves by their rigid fit."""
    corner = neutral_feet(profile)[:2]
    prev = np.zeros((3, 4))
    pose_R, pose_t = np.eye(2), np.zeros((2, 1))
    slip = 0.0
    for feet in g.feet:
        planted = (np.abs(prev[2]) < 1e-9) & (np.abs(feet[2]) < 1e-9)
        if planted.sum() < 2:
            raise UserError(f"gait {g.name!r} has a move with fewer than two planted feet")
        p = (corner + prev[:2])[:, planted]
        q = (corner + feet[:2])[:, planted]
        R, d, res = _rigid_fit(p, q)
        slip = max(slip, res)
        pose_t = pose_t + pose_R @ d
        pose_R = pose_R @ R
        prev = feet
    yaw = math.degrees(math.atan2(pose_R[1, 0], pose_R[0, 0]))
    return Motion(float(pose_t[0, 0]), float(pose_t[1, 0]), yaw, slip)

"""The robot profile: one TOML file per robot, read into a frozen, validated `RobotProfile`.

A plain schema: this module checks the numbers and their relations, and needs nothing else of the package (no
gaits, no kinematics), so any tool can read a profile. Checks that need the gaits (every gait reachable within
the servo limits) are in `gridwalk.robot.checks`; `gridwalk.robot.load_profile` reads and checks.

Every number the kinematics, gaits, firmware tables and twin use comes from here. Derived geometry (L0, gamma0,
height0, body radius, phi0) is computed, not stored, so it cannot disagree with its inputs.

A value may be plain (`segment_mm = 50.0`) or carry where it comes from and what is plausible:
`oscillator_hz = { value = 25000000, range = [23000000, 27000000], source = "PCA9685 datasheet" }`. A value
outside its own range is refused. `RobotProfile.about("pwm.oscillator_hz")` gives the source and range, and
`profile_toml` writes a document back with them, so a tool that rewrites a profile keeps them.

Gaits come in named sets (`[gait]` is the default set, `[gait.sets.NAME]` variants overriding some of its
fields): a set with `servo_limits` is what a robot may run, one without (the authors' `paper` timing) is for
comparison. `RobotProfile.with_gait_set(name)` selects one; `ik` ("paper" | "exact") says which IK drives the
servos. `[servos].max_speed_deg_s * load_derating` is the speed limit every gait, the firmware and the twin keep.

Files carry `schema = N`. Older schemas are migrated on reading (`MIGRATIONS`, one function per version step),
with a `ProfileNote` warning that says what was filled in; unknown fields are refused with the field named.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from gridwalk.errors import Note, UserError
from gridwalk.files import read_toml
from gridwalk.robot.twin import Twin, read_twin

SCHEMA_VERSION = 3

N_LEGS = 4
N_JOINTS = 12
LEG_NAMES = ("left-front", "left-rear", "right-front", "right-rear")
JOINT_NAMES = ("alpha", "beta", "gamma")
LEG_SHORT = ("LF", "LR", "RF", "RR")
# A servo's name in messages, the firmware's line mode and `gridwalk robot trim`: "LF.alpha" is joint 0.
SERVO_NAMES = tuple(f"{leg}.{joint}" for leg in LEG_SHORT for joint in JOINT_NAMES)
# Leg layout: front legs 0 and 2, left legs 0 and 1 (docs/interfaces.md).
LEG_IS_FRONT = (True, False, True, False)
LEG_IS_LEFT = (True, True, False, False)
# A profile's name: a letter, then letters, digits, `_`, `-` or `.`, at most 64 in all (it goes into C).
NAME_RULE = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")
# The shortest servo tick the UNO firmware keeps: simavr measured 55 % move-time error at 1 ms and 0.67 % (the
# same as at 20 ms) from 2 ms up (bench/bench_tick.py, docs/benchmarks.md).
TICK_MS_MIN = 2

# The robot profiles ship in the package (in a checkout, robots/ holds symlinks to them).
DEFAULT_PROFILE: Path = Path(str(resources.files("gridwalk.robot") / "profiles" / "paper_quadruped.toml"))

# The keys of a value written with its provenance: `key = { value = ..., range = [lo, hi], source = "..." }`.
PROVENANCE_KEYS = ("value", "range", "source")


class ProfileNote(Note):
    """An older profile schema was migrated on reading: what was filled in (the CLI prints `note: ...`)."""


@dataclass(frozen=True)
class Provenance:
    """Where a profile value comes from and the range it is plausible in (None: not stated)."""

    source: str = ""
    range: tuple[float, float] | None = None


@dataclass(frozen=True)
class Geometry:
    segment_mm: float
    hip_offset_mm: float
    toe_out_mm: float
    feet_spacing_x_mm: float
    feet_spacing_y_mm: float
    alpha0_deg: float
    beta0_deg: float
    leg_length_max_mm: float

    @property
    def L0_mm(self) -> float:
        return 2.0 * self.segment_mm * math.cos(math.radians(self.alpha0_deg))

    @property
    def gamma0_rad(self) -> float:
        return math.asin(self.toe_out_mm / (self.L0_mm + self.hip_offset_mm))

    @property
    def height0_mm(self) -> float:
        return math.sqrt((self.L0_mm + self.hip_offset_mm) ** 2 - self.toe_out_mm ** 2)

    @property
    def body_radius_mm(self) -> float:
        return math.hypot(self.feet_spacing_x_mm / 2.0, self.feet_spacing_y_mm / 2.0)

    @property
    def phi0_rad(self) -> float:
        return math.atan2(self.feet_spacing_y_mm, self.feet_spacing_x_mm)


@dataclass(frozen=True)
class Servos:
    channel: tuple[int, ...]
    sign: tuple[int, ...]
    neutral_deg: tuple[float, ...]
    trim_deg: tuple[float, ...]
    min_deg: tuple[float, ...]
    max_deg: tuple[float, ...]
    max_speed_deg_s: float = 600.0  # no-load speed at the supply voltage (datasheet)
    load_derating: float = 1.0  # fraction of the no-load speed a servo keeps under the robot's load

    @property
    def speed_limit_deg_s(self) -> float:
        """The derated speed every gait, the firmware's rate limiter and the twin keep to (deg/s)."""
        return self.max_speed_deg_s * self.load_derating


@dataclass(frozen=True)
class Pwm:
    i2c_address: int
    frequency_hz: float
    count_0deg: int
    count_180deg: int
    oscillator_hz: int

    @property
    def prescale(self) -> int:
        """The PCA9685 PRESCALE register value for frequency_hz: round(osc / (4096 f)) - 1, halves up
        (datasheet 7.3.5). The firmware writes this number; it is computed here only."""
        return math.floor(self.oscillator_hz / (4096.0 * self.frequency_hz) + 0.5) - 1


IK_KINDS = ("paper", "exact")
# The largest forward-yaw correction a gait set may carry (deg per call): beyond it the servos want trimming
# (`gridwalk robot trim`), not a curved creep.
YAW_CORRECTION_MAX_DEG = 3.0
# The gait-set keys that shape the turn beyond the paper's (GaitParams, gridwalk.robot.gaits._turn_left).
TURN_KEYS = ("turn_pre_rotate", "turn_margin_mm", "turn_lift_mm", "turn_body_move_ms", "turn_settle_ms",
             "turn_angle_right_deg")


@dataclass(frozen=True)
class GaitParams:
    """One named gait set: the shape and timing of every gait. A `servo_limits` set is what a robot may run
    (moves lengthened to the servo speed limit, every target inside the exact linkage's reach); a set without
    it (the authors' `paper` timing) is for comparison only, and `firmware build` refuses it."""

    step_length_mm: float
    lift_height_mm: float
    lean_mm: float
    turn_angle_deg: float
    body_move_ms: int
    foot_sub_move_ms: int
    tick_ms: int
    name: str = "standard"
    ik: str = "paper"  # which IK turns feet targets into servo angles: "paper" or "exact"
    turn_lean_mm: float | None = None  # lean of the turn gaits (None: lean_mm)
    body_move_segments: int = 1  # forward/reverse body moves in this many eased pieces (1: one linear move)
    body_move_by_distance: bool = False  # creep body moves timed by their distance (gaits._creep_body_ms)
    touchdown_hold_ms: int = 0  # after each "lower", hold the pose this long: the foot lands before the next lifts
    # Turn structure (gridwalk.robot.gaits._turn_left). None everywhere is the paper's turn as `standard` runs it
    # (and keeps a profile's summary, golden files and tables byte-identical).
    turn_pre_rotate: float | None = None  # fraction of the turn the body rotates before the first step (0.5: the
    #                                       feet swing from -f/2 to +f/2 about their corners: twice the turn per reach)
    turn_margin_mm: float | None = None  # body placed for this static margin (None: turn_lean_mm and the 1/3 rule)
    turn_lift_mm: float | None = None  # foot lift of the turn's steps (None: lift_height_mm)
    turn_body_move_ms: int | None = None  # the turn's body moves before lengthening (None: body_move_ms)
    turn_settle_ms: int | None = None  # hold after each of the turn's leans before a foot lifts (None: none)
    turn_angle_right_deg: float | None = None  # the right turn's f (None: turn_angle_deg, the left turn's mirror)
    # Counter-rotation of every forward call (deg, + = left; reverse turns the same way), the cure for a measured
    # forward yaw (`gridwalk calibrate fit --forward-yaw-deg`); a set's own, never inherited. None: 0, the creep.
    forward_yaw_correction_deg: float | None = None
    servo_limits: bool = False
    about: str = ""
    # Calibration measured with this set, where it differs from the profile's [calibration] (left, right).
    turn_calls_per_90: tuple[int, int] | None = None
    forward_multiplier: int | None = None

    @property
    def turn_lean(self) -> float:
        return self.lean_mm if self.turn_lean_mm is None else self.turn_lean_mm

    @property
    def turn_lift(self) -> float:
        return self.lift_height_mm if self.turn_lift_mm is None else self.turn_lift_mm

    @property
    def turn_body_ms(self) -> int:
        return self.body_move_ms if self.turn_body_move_ms is None else self.turn_body_move_ms


# Arduino UNO pins a stop button or the shield's OE line may use: D2..D13 and A0..A3 (14..17). D0/D1 are the
# serial line, A4/A5 (18, 19) the I2C bus.
FREE_PINS = tuple(range(2, 18))


@dataclass(frozen=True)
class Board:
    stop_button_pin: int = -1  # a push button from this pin to GND (internal pull-up) stops the robot; -1 none
    oe_pin: int = -1  # pin wired to the PCA9685's /OE (active low); driven high on a bus failure; -1 not wired


@dataclass(frozen=True)
class YawRun:
    """One measured calibration run of the forward yaw (`[calibration] forward_yaw_runs`, written by `gridwalk
    calibrate fit`): the gait set's forward_yaw_correction_deg it was walked with, the yaw per forward call it
    showed (+ = left) and the correction the fit then wrote; the next fit uses them all (calibrate.fit.yaw_update)."""

    on: str  # ISO date of the run
    gait_set: str  # the gait set it was walked with (its name)
    calls: int  # forward calls measured
    walked_deg: float
    yaw_deg_per_call: float
    wrote_deg: float


YAW_RUN_KEYS = ("on", "gait_set", "calls", "walked_deg", "yaw_deg_per_call", "wrote_deg")


@dataclass(frozen=True)
class TurnRun:
    """One measured calibration run's turns (`[calibration] turn_angle_runs`, written by `gridwalk calibrate fit`
    for a set whose turn calls are coarse): the commanded angles walked, the walked turn per call and the
    angles the fit then wrote, left and right (deg, positive); the next fit uses them all (calibrate.turn_angle)."""

    on: str
    gait_set: str
    walked_angles: tuple[float, float]  # (left, right) commanded turn_angle_deg / turn_angle_right_deg walked
    deg_per_call: tuple[float, float]  # (left, right) measured
    wrote_angles: tuple[float, float]


TURN_RUN_KEYS = ("on", "gait_set", "left_angle_deg", "right_angle_deg", "left_deg_per_call", "right_deg_per_call",
                 "wrote_left_deg", "wrote_right_deg")


@dataclass(frozen=True)
class Measured:
    """Per-call figures measured on the real floor ([calibration], written by `gridwalk calibrate fit`); their
    sources and ranges are in the profile's provenance ("calibration.forward_mm_per_call")."""

    forward_mm_per_call: float
    turn_left_deg_per_call: float
    turn_right_deg_per_call: float
    lateral_mm_per_call: float = 0.0  # sideways drift per forward call, + = to the robot's left
    measured_on: str = ""  # ISO date of the measurement
    calls: tuple[int, int, int] = (0, 0, 0)  # forward, left and right calls measured (0: not stated)
    gait_set: str = ""  # the gait set they were measured with ("": the profile's default set)
    forward_yaw_deg_per_call: float | None = None  # heading change per forward call, + = left (None: not measured)
    yaw_runs: tuple[YawRun, ...] = ()  # every forward-yaw run measured so far, oldest first
    turn_runs: tuple[TurnRun, ...] = ()  # every turn-angle run measured so far, oldest first

    @property
    def forward_calls(self) -> int:
        return self.calls[0]


@dataclass(frozen=True)
class RobotProfile:
    name: str
    description: str
    geometry: Geometry
    servos: Servos
    pwm: Pwm
    gait: GaitParams
    turn_calls_per_90: tuple[int, int]  # (left, right)
    forward_multiplier: int
    cell_size_mm: float
    source: str = ""  # the file it came from, for messages
    # "section.key" -> Provenance of the values that state one; not part of equality or the hash (caches).
    provenance: tuple[tuple[str, Provenance], ...] = field(default=(), compare=False)
    notes: tuple[str, ...] = field(default=(), compare=False)  # what a schema migration filled in
    measured: Measured | None = None  # None: not calibrated on a floor (fixed call counts only)
    gait_sets: tuple[GaitParams, ...] = ()  # every named set; the first is the profile's default
    board: Board = Board()
    # The [calibration] table's (turn calls, multiplier), which a gait set's own calibration figures override.
    base_calibration: tuple = field(default=(), compare=False)
    twin: Twin | None = None  # the [twin] table (gridwalk.robot.twin), None if the profile has none

    def __post_init__(self):
        if not self.base_calibration:
            object.__setattr__(self, "base_calibration", (self.turn_calls_per_90, self.forward_multiplier))

    @property
    def ik(self) -> str:
        """The IK driving the servos: the selected gait set's (the profile's top-level `ik` unless it overrides)."""
        return self.gait.ik

    @property
    def gait_set(self) -> str:
        return self.gait.name

    @property
    def gait_set_names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.gait_sets) or (self.gait.name,)

    def with_gait_set(self, name: str | None) -> "RobotProfile":
        """The same robot with another named gait set (None or "profile": the profile's default)."""
        if name in (None, "profile"):
            name = self.gait_set_names[0]
        for g in self.gait_sets or (self.gait,):
            if g.name == name:
                turn, fm = self.base_calibration
                return replace(self, gait=g, turn_calls_per_90=g.turn_calls_per_90 or turn,
                               forward_multiplier=g.forward_multiplier or fm)
        raise UserError(f"robot profile {self.source or self.name}: no gait set {name!r} "
                        f"(known: {', '.join(self.gait_set_names)})")

    def about(self, key: str) -> Provenance | None:
        """Source and plausible range of a value, by its TOML path ("pwm.oscillator_hz"); None if unstated."""
        return dict(self.provenance).get(key)

    @property
    def trim_range_deg(self) -> tuple[float, float] | None:
        """The plausible range of every trim (`[servos] trim_deg`'s range), None if the profile states none."""
        about = self.about("servos.trim_deg")
        return about.range if about and about.range else None

    def jog_bounds_tenths(self) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]:
        """The line mode's one-servo jog, per joint in tenths of a degree from neutral + trim: (the jogs whose
        trim + jog stays inside the trim range, refused outside; the jogs the servo limits allow, clamped to).
        gw_profile.h carries both; `gridwalk robot trim` checks with the same numbers."""
        s, rng, eps = self.servos, self.trim_range_deg, 1e-6
        allowed, limits = [], []
        for j in range(N_JOINTS):
            t = s.trim_deg[j]
            lo, hi = rng if rng else (-180.0, 180.0)
            allowed.append((math.ceil(round((lo - t) * 10, 6) - eps), math.floor(round((hi - t) * 10, 6) + eps)))
            rest = min(max(s.neutral_deg[j] + t, s.min_deg[j]), s.max_deg[j])
            limits.append((-math.floor(round((rest - s.min_deg[j]) * 10, 6) + eps),
                           math.floor(round((s.max_deg[j] - rest) * 10, 6) + eps)))
        return tuple(allowed), tuple(limits)

    def with_trim(self, trim_deg) -> "RobotProfile":
        """The same robot with other per-servo trims (calibration tools, tests)."""
        trims = tuple(float(t) for t in trim_deg)
        servos = replace(self.servos, trim_deg=trims)
        _check_servos(servos, self.source or self.name)
        return replace(self, servos=servos)


class _Reader:
    """Pulls typed fields out of a TOML table; every error names the file and the field. A value written as
    `{ value = ..., range = [lo, hi], source = "..." }` is unwrapped here, its provenance kept in `facts`."""

    def __init__(self, where: str, table: dict, section: str, facts: dict[str, Provenance]):
        self.where, self.t, self.section, self.facts = where, table, section, facts
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"[{self.section}].{key}" if self.section else key

    def fail(self, key: str, msg: str) -> UserError:
        return UserError(f"robot profile {self.where}: {self._name(key)} {msg}")

    def raw(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        if key not in self.t:
            if default is None:
                raise self.fail(key, "is missing")
            return default
        v = self.t[key]
        big = _huge_int(v)
        if big is not None:
            raise self.fail(key, f"is too large ({big} digits)")
        if isinstance(v, dict):
            v = self._unwrap(key, v)
        return v

    def _unwrap(self, key: str, t: dict) -> Any:
        extra = sorted(set(t) - set(PROVENANCE_KEYS))
        if extra:
            raise self.fail(f"{key}.{extra[0]}", f"is not a known field (a value table holds "
                            f"{', '.join(PROVENANCE_KEYS)})")
        if "value" not in t:
            raise self.fail(f"{key}.value", "is missing")
        v, source, rng = t["value"], t.get("source", ""), t.get("range")
        if not isinstance(source, str):
            raise self.fail(f"{key}.source", f"must be a string, got {source!r}")
        _check_text(self, f"{key}.source", source)
        if rng is not None:
            if (not isinstance(rng, list) or len(rng) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                           for x in rng) or rng[0] > rng[1]):
                raise self.fail(f"{key}.range", f"must be [lo, hi] with lo <= hi, got {rng!r}")
            for i, x in enumerate(v if isinstance(v, list) else [v]):
                ok = not isinstance(x, bool) and isinstance(x, (int, float))
                if ok and not rng[0] <= x <= rng[1]:
                    at = f"[{i}]" if isinstance(v, list) else ""
                    raise self.fail(key + at, f"= {x!r} is outside its stated range [{rng[0]}, {rng[1]}]")
            rng = (rng[0], rng[1])
        path = f"{self.section}.{key}" if self.section else key
        self.facts[path] = Provenance(source, rng)
        return v

    def number(self, key: str, *, lo=None, hi=None, lo_open=False, default=None) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(key, f"must be a number, got {v!r}")
        _range(self, key, v, lo, hi, lo_open)
        return float(v)

    def integer(self, key: str, *, lo=None, hi=None, default=None) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an integer, got {v!r}")
        _range(self, key, v, lo, hi, False)
        return int(v)

    def string(self, key: str, default=None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise self.fail(key, f"must be a string, got {v!r}")
        _check_text(self, key, v)
        return v

    def vector(self, key: str, kind: type) -> tuple:
        v = self.raw(key)
        if not isinstance(v, list) or len(v) != N_JOINTS:
            raise self.fail(key, f"must be a list of {N_JOINTS} values (joint order 3*leg+joint), got {v!r}")
        out = []
        for i, x in enumerate(v):
            ok = not isinstance(x, bool) and (isinstance(x, int) if kind is int else isinstance(x, (int, float)))
            if not ok or (kind is float and not math.isfinite(x)):
                raise self.fail(f"{key}[{i}]", f"must be {'an integer' if kind is int else 'a number'}, got {x!r}")
            out.append(kind(x))
        return tuple(out)

    def boolean(self, key: str, default=None) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise self.fail(key, f"must be true or false, got {v!r}")
        return v

    def choice(self, key: str, options, default=None) -> str:
        v = self.string(key, default)
        if v not in options:
            raise self.fail(key, f"must be one of {', '.join(map(repr, options))}, got {v!r}")
        return v

    def has(self, key: str) -> bool:
        return key in self.t

    def sub(self, key: str) -> "_Reader":
        self.used.add(key)
        if key not in self.t:
            raise self.fail(key, "is missing")
        v = self.t[key]
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        return _Reader(self.where, v, f"{self.section}.{key}" if self.section else key, self.facts)

    def done(self) -> None:
        extra = sorted(set(self.t) - self.used)
        if extra:
            raise self.fail(extra[0], "is not a known field (misspelt?)")


TEXT_MAX = 2000  # characters of a profile's description or a value's source


def _check_text(r: "_Reader", key: str, v: str) -> None:
    """Profile text is shown on terminals and in reports: one line of printable characters (no terminal escape
    sequences), of sane length."""
    if len(v) > TEXT_MAX or not v.isprintable():
        bad = next((c for c in v if not c.isprintable()), None)
        why = f"holds the control character {bad!r}" if bad is not None else f"is longer than {TEXT_MAX} characters"
        raise r.fail(key, f"must be one line of printable text; it {why}")


def _huge_int(v) -> int | None:
    """The digits of an integer in v (a value, list or value table) beyond 64 bits, else None: such a number
    cannot be a robot figure, and float() of it would overflow."""
    if isinstance(v, int) and not isinstance(v, bool):
        return len(str(abs(v))) if abs(v) >= 2 ** 63 else None
    items = v.values() if isinstance(v, dict) else v if isinstance(v, list) else ()
    return next((d for d in map(_huge_int, items) if d is not None), None)


def _range(r: _Reader, key: str, v, lo, hi, lo_open: bool) -> None:
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise r.fail(key, f"must be {'>' if lo_open else '>='} {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise r.fail(key, f"must be <= {hi}, got {v!r}")


def _check_servos(s: Servos, where: str) -> None:
    def fail(field: str, msg: str) -> UserError:
        return UserError(f"robot profile {where}: [servos].{field} {msg}")

    for j in range(N_JOINTS):
        if not 0 <= s.channel[j] <= 15:
            raise fail(f"channel[{j}]", f"must be a PCA9685 output 0..15, got {s.channel[j]}")
        if s.sign[j] not in (1, -1):
            raise fail(f"sign[{j}]", f"must be +1 or -1, got {s.sign[j]}")
        if not 0.0 <= s.min_deg[j] < s.max_deg[j] <= 180.0:
            raise fail(f"min_deg[{j}]", f"and max_deg[{j}] must satisfy 0 <= min < max <= 180, "
                       f"got {s.min_deg[j]} and {s.max_deg[j]}")
        rest = s.neutral_deg[j] + s.trim_deg[j]
        if not s.min_deg[j] <= rest <= s.max_deg[j]:
            raise fail(f"trim_deg[{j}]", f"puts the neutral pose at {rest} deg, outside the limits "
                       f"{s.min_deg[j]}..{s.max_deg[j]}")
    dup = {c for c in s.channel if s.channel.count(c) > 1}
    if dup:
        raise fail("channel", f"uses output {min(dup)} twice")


# ---------------------------------------------------------------------------------------------------------
# Schema versions. MIGRATIONS[n] takes a document of schema n to schema n + 1 (in place) and returns notes
# saying what it filled in or renamed. To change the schema: bump SCHEMA_VERSION, add MIGRATIONS[old], and
# give the new field a value the old files meant.

def _from_1(doc: dict) -> list[str]:
    """Schema 1 had code defaults for these; schema 2 states every robot number in the file."""
    notes = []
    filled = {
        ("servos", "trim_deg"): [0.0] * N_JOINTS,
        ("servos", "min_deg"): [0.0] * N_JOINTS,
        ("servos", "max_deg"): [180.0] * N_JOINTS,
        ("pwm", "oscillator_hz"): 25_000_000,
    }
    for (section, key), value in filled.items():
        table = doc.get(section)
        if isinstance(table, dict) and key not in table:
            table[key] = {"value": value, "source": "schema 1 default"}
            shown = value if not isinstance(value, list) else f"[{value[0]:g}] * {len(value)}"
            notes.append(f"[{section}].{key} = {shown} (the schema 1 default)")
    return notes


def _from_2(doc: dict) -> list[str]:
    """Schema 3 adds the servo speed, the IK choice and named gait sets. A schema 2 file's gaits were never
    checked against the servo speed or the exact linkage: they become a set that keeps its timing but is
    marked `servo_limits = false`, so `firmware build` refuses it until its gaits are made servo-safe."""
    notes = []
    if "ik" not in doc:
        doc["ik"] = "paper"
        notes.append('ik = "paper" (the IK schema 2 files were written for)')
    servos = doc.get("servos")
    if isinstance(servos, dict):
        for key, value, src in (("max_speed_deg_s", 600.0, "schema 2 default: MG90S datasheet, 4.8 V, no load"),
                                ("load_derating", 0.7, "schema 2 default: the paper robot's derating")):
            if key not in servos:
                servos[key] = {"value": value, "source": src}
                notes.append(f"[servos].{key} = {value:g} ({src})")
    gait = doc.get("gait")
    if isinstance(gait, dict) and "servo_limits" not in gait:
        gait["servo_limits"] = False
        notes.append("[gait].servo_limits = false (gaits not checked against the servo speed: firmware build "
                     "refuses them; set it to true to have them lengthened)")
    return notes


MIGRATIONS: dict[int, Callable[[dict], list[str]]] = {1: _from_1, 2: _from_2}


def migrate(data: dict, where: str = "<profile>") -> tuple[dict, list[str]]:
    """A document of any known schema -> (a copy at SCHEMA_VERSION, notes of what migration changed)."""
    schema = data.get("schema")
    if isinstance(schema, bool) or not isinstance(schema, int):
        raise UserError(f"robot profile {where}: schema must be an integer, got {schema!r}"
                        if "schema" in data else f"robot profile {where}: schema is missing")
    if not 1 <= schema <= SCHEMA_VERSION:
        raise UserError(f"robot profile {where}: schema must be 1..{SCHEMA_VERSION}, got {schema} (a newer "
                        f"gridwalk wrote it?)")
    doc = copy.deepcopy(data)
    notes: list[str] = []
    for n in range(schema, SCHEMA_VERSION):
        changed = MIGRATIONS[n](doc)
        doc["schema"] = n + 1
        notes += [f"schema {n} -> {n + 1}: {c}" for c in changed] or [f"schema {n} -> {n + 1}"]
    return doc, notes


def parse_profile(data: dict, where: str = "<profile>") -> RobotProfile:
    """Validate a parsed TOML document (any known schema) into a RobotProfile (errors name the field).
    This checks the schema only; `gridwalk.robot.checks.check_profile` adds the checks that need the gaits."""
    doc, notes = migrate(data, where)
    facts: dict[str, Provenance] = {}
    top = _Reader(where, doc, "", facts)
    top.used.add("schema")
    name = top.string("name")
    if not NAME_RULE.fullmatch(name):
        raise top.fail("name", f"must be a letter then letters, digits, '_', '-' or '.', at most 64, got {name[:80]!r}")
    description = top.string("description", default="")
    ik = top.choice("ik", IK_KINDS)

    g = top.sub("geometry")
    geometry = Geometry(
        segment_mm=g.number("segment_mm", lo=0, lo_open=True),
        hip_offset_mm=g.number("hip_offset_mm", lo=0),
        toe_out_mm=g.number("toe_out_mm", lo=0),
        feet_spacing_x_mm=g.number("feet_spacing_x_mm", lo=0, lo_open=True),
        feet_spacing_y_mm=g.number("feet_spacing_y_mm", lo=0, lo_open=True),
        alpha0_deg=g.number("alpha0_deg", lo=0, hi=90, lo_open=True),
        beta0_deg=g.number("beta0_deg", lo=0, hi=180, lo_open=True),
        leg_length_max_mm=g.number("leg_length_max_mm", lo=0, lo_open=True),
    )
    g.done()
    if abs(geometry.beta0_deg - 2 * geometry.alpha0_deg) > 1e-9:
        raise g.fail("beta0_deg", f"must be 2 * alpha0_deg (the paper's IK rests at beta = 2 alpha), "
                     f"got {geometry.beta0_deg} with alpha0_deg {geometry.alpha0_deg}")
    if geometry.leg_length_max_mm > 2 * geometry.segment_mm:
        raise g.fail("leg_length_max_mm", f"must be <= 2 * segment_mm = {2 * geometry.segment_mm}, "
                     f"got {geometry.leg_length_max_mm}")
    if geometry.leg_length_max_mm < geometry.L0_mm:
        raise g.fail("leg_length_max_mm", f"must be >= the neutral leg length L0 = {geometry.L0_mm:.3f}")
    if geometry.toe_out_mm >= geometry.L0_mm + geometry.hip_offset_mm:
        raise g.fail("toe_out_mm", f"must be < L0 + hip_offset_mm = "
                     f"{geometry.L0_mm + geometry.hip_offset_mm:.3f}, got {geometry.toe_out_mm}")

    s = top.sub("servos")
    servos = Servos(
        channel=s.vector("channel", int),
        sign=s.vector("sign", int),
        neutral_deg=s.vector("neutral_deg", float),
        trim_deg=s.vector("trim_deg", float),
        min_deg=s.vector("min_deg", float),
        max_deg=s.vector("max_deg", float),
        # A servo turns slower than its no-load figure under load; the derating is stated with its reason.
        max_speed_deg_s=s.number("max_speed_deg_s", lo=1, hi=10_000),
        load_derating=s.number("load_derating", lo=0, hi=1, lo_open=True),
    )
    s.done()
    _check_servos(servos, where)

    p = top.sub("pwm")
    pwm = Pwm(
        i2c_address=p.integer("i2c_address", lo=0x08, hi=0x77),
        # The PCA9685 prescaler (3..255 at 25 MHz) allows about 24..1526 Hz.
        frequency_hz=p.number("frequency_hz", lo=24, hi=1526),
        count_0deg=p.integer("count_0deg", lo=0, hi=4095),
        count_180deg=p.integer("count_180deg", lo=0, hi=4095),
        oscillator_hz=p.integer("oscillator_hz", lo=20_000_000, hi=30_000_000),
    )
    p.done()
    if not 3 <= pwm.prescale <= 255:
        raise p.fail("frequency_hz", f"needs a PCA9685 prescale of {pwm.prescale} with oscillator_hz "
                     f"{pwm.oscillator_hz}; the chip takes 3..255")
    if pwm.count_180deg <= pwm.count_0deg:
        raise p.fail("count_180deg", f"must be > count_0deg = {pwm.count_0deg}, got {pwm.count_180deg}")

    gt = top.sub("gait")
    base = _gait_params(gt, None, ik)
    sets = [base]
    if gt.has("sets"):
        st = gt.sub("sets")
        for set_name in st.t:
            if set_name == base.name or not _SET_NAME.fullmatch(set_name):
                raise st.fail(set_name, f"is not a usable gait set name (letters, digits, _; not {base.name!r})")
            sets.append(_gait_params(st.sub(set_name), base, ik))
        st.done()
    gt.done()
    gait = base

    board = Board()
    if top.has("board"):
        b = top.sub("board")
        pins = {}
        for key in ("stop_button_pin", "oe_pin"):
            pin = b.integer(key, lo=-1, hi=19, default=-1)
            if pin != -1 and pin not in FREE_PINS:
                raise b.fail(key, f"must be -1 or a free UNO pin 2..17 (not the serial pins 0/1 or I2C 18/19), "
                             f"got {pin}")
            pins[key] = pin
        b.done()
        if pins["stop_button_pin"] != -1 and pins["stop_button_pin"] == pins["oe_pin"]:
            raise b.fail("oe_pin", "must differ from stop_button_pin")
        board = Board(**pins)

    c = top.sub("calibration")
    turn = (c.integer("turn_calls_per_90_left", lo=1, hi=1000), c.integer("turn_calls_per_90_right", lo=1, hi=1000))
    forward_multiplier = c.integer("forward_multiplier", lo=1, hi=1000)
    cell_size_mm = c.number("cell_size_mm", lo=0, lo_open=True)
    measured = _measured(c)
    c.done()
    twin = read_twin(top.sub("twin")) if "twin" in doc else None
    top.done()

    return RobotProfile(name, description, geometry, servos, pwm, gait, turn, forward_multiplier, cell_size_mm,
                        where, tuple(sorted(facts.items())), tuple(notes), measured, tuple(sets), board,
                        twin=twin)


_SET_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")


def _gait_params(r: _Reader, base: GaitParams | None, ik: str) -> GaitParams:
    """A gait set from its table; a named set under [gait.sets] inherits every field it does not give."""
    def get(key, kind, **kw):
        if base is not None and not r.has(key):
            return getattr(base, key)
        return kind(key, **kw)

    num, integer = r.number, r.integer
    name = r.string("name", default="standard") if base is None else r.section.rsplit(".", 1)[-1]
    if base is None and not _SET_NAME.fullmatch(name):
        raise r.fail("name", f"must be letters, digits and _ (at most 32), got {name!r}")
    turn_lean = r.number("turn_lean_mm", lo=0) if r.has("turn_lean_mm") else (
        base.turn_lean_mm if base is not None else None)

    def optional(key, kind, **kw):  # None (inherit another field) unless given here or in the base set
        return kind(key, **kw) if r.has(key) else (getattr(base, key) if base is not None else None)
    params = GaitParams(
        step_length_mm=get("step_length_mm", num, lo=0, lo_open=True),
        lift_height_mm=get("lift_height_mm", num, lo=0, lo_open=True),
        lean_mm=get("lean_mm", num, lo=0),
        turn_angle_deg=get("turn_angle_deg", num, lo=0, hi=90, lo_open=True),
        body_move_ms=get("body_move_ms", integer, lo=1, hi=60000),
        foot_sub_move_ms=get("foot_sub_move_ms", integer, lo=1, hi=60000),
        tick_ms=get("tick_ms", integer, lo=TICK_MS_MIN, hi=1000),
        name=name,
        ik=r.choice("ik", IK_KINDS) if r.has("ik") else (base.ik if base is not None else ik),
        turn_lean_mm=turn_lean,
        touchdown_hold_ms=get("touchdown_hold_ms", integer, lo=0, hi=60000, default=0),
        body_move_segments=get("body_move_segments", integer, lo=1, hi=10, default=1),
        body_move_by_distance=get("body_move_by_distance", r.boolean, default=False),
        turn_pre_rotate=optional("turn_pre_rotate", num, lo=0, hi=1),
        turn_margin_mm=optional("turn_margin_mm", num, lo=0, hi=60),
        turn_lift_mm=optional("turn_lift_mm", num, lo=0, lo_open=True),
        turn_body_move_ms=optional("turn_body_move_ms", integer, lo=1, hi=60000),
        turn_settle_ms=optional("turn_settle_ms", integer, lo=0, hi=60000),
        turn_angle_right_deg=optional("turn_angle_right_deg", num, lo=0, hi=90, lo_open=True),
        servo_limits=get("servo_limits", r.boolean),
        about=r.string("about", default="") if r.has("about") or base is None else "",
        turn_calls_per_90=(r.integer("turn_calls_per_90_left", lo=1, hi=1000),
                           r.integer("turn_calls_per_90_right", lo=1, hi=1000))
        if base is not None and r.has("turn_calls_per_90_left") else None,
        forward_multiplier=(r.integer("forward_multiplier", lo=1, hi=1000)
                            if base is not None and r.has("forward_multiplier") else None),
        forward_yaw_correction_deg=(r.number("forward_yaw_correction_deg", lo=-YAW_CORRECTION_MAX_DEG,
                                             hi=YAW_CORRECTION_MAX_DEG)
                                    if r.has("forward_yaw_correction_deg") else None),
    )
    if base is not None:
        r.done()
    return params


MEASURED_FIELDS = ("forward_mm_per_call", "turn_left_deg_per_call", "turn_right_deg_per_call")


def _measured(c: _Reader) -> Measured | None:
    """The measured per-call figures of [calibration]: the three together or none (lateral drift optional)."""
    got = {k: c.number(k, lo=0, lo_open=True) if k in c.t else None for k in MEASURED_FIELDS}
    lateral = c.number("lateral_mm_per_call") if "lateral_mm_per_call" in c.t else None
    yaw = c.number("forward_yaw_deg_per_call") if "forward_yaw_deg_per_call" in c.t else None
    date = c.raw("measured_on") if "measured_on" in c.t else ""
    if hasattr(date, "isoformat"):  # a TOML date
        date = date.isoformat()
    if not isinstance(date, str):
        raise c.fail("measured_on", f"must be a date, got {date!r}")
    calls = (0, 0, 0)
    if "measured_calls" in c.t:
        calls = c.raw("measured_calls")
        if not (isinstance(calls, list) and len(calls) == 3 and all(
                isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in calls)):
            raise c.fail("measured_calls", f"must be [forward, left, right] whole numbers of calls, got {calls!r}")
        calls = tuple(calls)
    gait_set = c.string("measured_gait_set") if "measured_gait_set" in c.t else ""
    runs = _yaw_runs(c) if "forward_yaw_runs" in c.t else ()
    turns = _turn_runs(c) if "turn_angle_runs" in c.t else ()
    missing = [k for k, v in got.items() if v is None]
    if len(missing) == len(MEASURED_FIELDS):
        if lateral is not None or yaw is not None or date or any(calls) or gait_set or runs or turns:
            raise c.fail(missing[0], "is missing (the measured figures come together)")
        return None
    if missing:
        raise c.fail(missing[0], "is missing (the measured figures come together)")
    return Measured(got["forward_mm_per_call"], got["turn_left_deg_per_call"], got["turn_right_deg_per_call"],
                    lateral or 0.0, date, calls, gait_set, yaw, runs, turns)


def _run_rows(c: _Reader, key: str, keys: tuple[str, ...]) -> list[tuple[str, dict]]:
    """The rows of a [calibration] run record (a list of tables with exactly `keys`): (name for errors, row),
    `on` and `gait_set` checked."""
    rows = c.raw(key)
    if not isinstance(rows, list) or not rows or len(rows) > 100:
        raise c.fail(key, f"must be a list of 1..100 measured runs, got {rows!r}"[:200])
    out = []
    for i, r in enumerate(rows):
        name = f"{key}[{i}]"
        if not isinstance(r, dict) or set(r) != set(keys):
            raise c.fail(name, f"must be a table of {', '.join(keys)}, got {r!r}"[:200])
        on = r["on"].isoformat() if hasattr(r["on"], "isoformat") else r["on"]
        if not (isinstance(on, str) and re.fullmatch(r"\d{4}-\d{2}-\d{2}", on)):
            raise c.fail(name + ".on", f"must be a date YYYY-MM-DD, got {on!r}")
        if not (isinstance(r["gait_set"], str) and _SET_NAME.fullmatch(r["gait_set"])):
            raise c.fail(name + ".gait_set", f"must be a gait set name, got {r['gait_set']!r}")
        out.append((name, {**r, "on": on}))
    return out


def _run_number(c: _Reader, name: str, v, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise c.fail(name, f"must be a number within [{lo:g}, {hi:g}] deg, got {v!r}")
    return float(v)


def _turn_runs(c: _Reader) -> tuple[TurnRun, ...]:
    """[calibration] turn_angle_runs: rows of TURN_RUN_KEYS (angles and turns per call in (0, 90] deg)."""
    out = []
    for name, r in _run_rows(c, "turn_angle_runs", TURN_RUN_KEYS):
        n = {k: _run_number(c, f"{name}.{k}", r[k], 1e-9, 90.0) for k in TURN_RUN_KEYS[2:]}
        out.append(TurnRun(r["on"], r["gait_set"], (n["left_angle_deg"], n["right_angle_deg"]),
                           (n["left_deg_per_call"], n["right_deg_per_call"]), (n["wrote_left_deg"], n["wrote_right_deg"])))
    return tuple(out)


def _yaw_runs(c: _Reader) -> tuple[YawRun, ...]:
    """[calibration] forward_yaw_runs: a list of { on, gait_set, calls, walked_deg, yaw_deg_per_call, wrote_deg }."""
    rows = c.raw("forward_yaw_runs")
    if not isinstance(rows, list) or not rows or len(rows) > 100:
        raise c.fail("forward_yaw_runs", f"must be a list of 1..100 measured runs, got {rows!r}"[:200])
    out = []
    for i, r in enumerate(rows):
        key = f"forward_yaw_runs[{i}]"
        if not isinstance(r, dict) or set(r) != set(YAW_RUN_KEYS):
            raise c.fail(key, f"must be a table of {', '.join(YAW_RUN_KEYS)}, got {r!r}"[:200])
        on, name, calls = r["on"], r["gait_set"], r["calls"]
        on = on.isoformat() if hasattr(on, "isoformat") else on
        if not (isinstance(on, str) and re.fullmatch(r"\d{4}-\d{2}-\d{2}", on)):
            raise c.fail(key + ".on", f"must be a date YYYY-MM-DD, got {on!r}")
        if not (isinstance(name, str) and _SET_NAME.fullmatch(name)):
            raise c.fail(key + ".gait_set", f"must be a gait set name, got {name!r}")
        if isinstance(calls, bool) or not isinstance(calls, int) or not 1 <= calls <= 1000:
            raise c.fail(key + ".calls", f"must be a whole number of calls 1..1000, got {calls!r}")
        nums = []
        for k, hi in (("walked_deg", YAW_CORRECTION_MAX_DEG), ("yaw_deg_per_call", 180.0 / calls),
                      ("wrote_deg", YAW_CORRECTION_MAX_DEG)):
            v = r[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > hi:
                raise c.fail(f"{key}.{k}", f"must be a number within +-{hi:g} deg, got {v!r}")
            nums.append(float(v))
        out.append(YawRun(on, name, calls, *nums))
    return tuple(out)


def read_profile(path: str | Path | None = None) -> RobotProfile:
    """Read a robot profile TOML (DEFAULT_PROFILE when path is None) against the schema only; a migrated
    older schema warns with a ProfileNote. `gridwalk.robot.load_profile` also checks the gaits."""
    path = Path(DEFAULT_PROFILE if path is None else path)
    where = str(path)
    profile = parse_profile(read_toml(path, f"robot profile {where}"), where)
    for note in profile.notes:
        warnings.warn(ProfileNote(f"robot profile {where}: {note}"), stacklevel=2)
    return profile


# ---------------------------------------------------------------------------------------------------------
# Writing a document back (a tool that updates a value keeps every other value's source and range).

def set_value(doc: dict, key: str, value, *, source: str | None = None, range=None) -> dict:
    """A copy of `doc` with `key` ("calibration.forward_multiplier") set; a source or range given is stated
    with it, else the ones already stated are kept."""
    *parents, last = key.split(".")
    out = copy.deepcopy(doc)
    t = out
    for k in parents:
        t = t.setdefault(k, {})
    old = t.get(last)
    entry = dict(old) if isinstance(old, dict) and "value" in old else {}
    entry["value"] = value
    if source is not None:
        entry["source"] = source
    if range is not None:
        entry["range"] = [range[0], range[1]]
    t[last] = entry if set(entry) != {"value"} else value
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} in a profile")
        return repr(v)
    if isinstance(v, str):
        out = []
        for ch in v:
            if ch in '"\\':
                out.append("\\" + ch)
            elif ord(ch) < 0x20 or ord(ch) == 0x7F:
                out.append(f"\\u{ord(ch):04x}")
            else:
                out.append(ch)
        return '"' + "".join(out) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"cannot write a {type(v).__name__} in a profile")


def _toml_key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "-_" for c in k) else _toml_value(k)


def _is_value_table(v) -> bool:
    return isinstance(v, dict) and "value" in v and set(v) <= set(PROVENANCE_KEYS)


def profile_toml(doc: dict) -> str:
    """A profile document as TOML text: values with provenance as inline tables, sections as [tables].
    tomllib reads it back to the same document."""
    lines: list[str] = []

    def table(prefix: str, t: dict) -> None:
        subs = [(k, v) for k, v in t.items() if isinstance(v, dict) and not _is_value_table(v)]
        for k, v in t.items():
            if not (isinstance(v, dict) and not _is_value_table(v)):
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            lines.extend(["", f"[{name}]"])
            table(name, v)

    table("", doc)
    return "\n".join(lines) + "\n"

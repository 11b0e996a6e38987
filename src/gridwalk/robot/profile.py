"""The robot profile: one TOML file per robot, loaded into a frozen, validated `RobotProfile`.

Every number the kinematics, gaits, firmware tables and twin use comes from here. Derived geometry
(L0, gamma0, height0, body radius, phi0) is computed, not stored, so it cannot disagree with its inputs.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gridwalk.errors import UserError
from gridwalk.files import read_toml

N_LEGS = 4
N_JOINTS = 12
LEG_NAMES = ("left-front", "left-rear", "right-front", "right-rear")
JOINT_NAMES = ("alpha", "beta", "gamma")
# Leg layout: front legs 0 and 2, left legs 0 and 1 (docs/interfaces.md).
LEG_IS_FRONT = (True, False, True, False)
LEG_IS_LEFT = (True, True, False, False)

_PACKAGED = Path(__file__).resolve().parent / "profiles" / "paper_quadruped.toml"
_REPO = Path(__file__).resolve().parents[3] / "robots" / "paper_quadruped.toml"
# The repository path when running from a checkout (robots/ links to the packaged file), else the packaged file.
DEFAULT_PROFILE: Path = _REPO if _REPO.is_file() else _PACKAGED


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
    oscillator_hz: int = 25_000_000

    @property
    def prescale(self) -> int:
        """The PCA9685 PRESCALE register: round(osc / (4096 f)) - 1 (datasheet 7.3.5); valid 3..255. The one
        place it is computed: the firmware gets the number, and only asserts its range."""
        return int(math.floor(self.oscillator_hz / (4096.0 * self.frequency_hz) + 0.5)) - 1


IK_KINDS = ("paper", "exact")


@dataclass(frozen=True)
class GaitParams:
    """One named gait set: the shape and timing of every gait. `servo_limits` sets are what a robot may run
    (moves lengthened to the servo speed limit, every target inside the exact linkage's reach); a set without
    it (the authors' `paper` timing) is for comparison only and `firmware build` refuses it."""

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
    touchdown_hold_ms: int = 0  # after each "lower", hold the pose this long: the foot lands before the next lifts
    servo_limits: bool = False
    about: str = ""
    # Calibration measured with this set, where it differs from the profile's [calibration] (left, right).
    turn_calls_per_90: tuple[int, int] | None = None
    forward_multiplier: int | None = None

    @property
    def turn_lean(self) -> float:
        return self.lean_mm if self.turn_lean_mm is None else self.turn_lean_mm


@dataclass(frozen=True)
class RobotProfile:
    name: str
    description: str
    geometry: Geometry
    servos: Servos
    pwm: Pwm
    gait: GaitParams  # the selected gait set
    turn_calls_per_90: tuple[int, int]  # (left, right)
    forward_multiplier: int
    cell_size_mm: float
    source: str = ""  # the file it came from, for messages
    gait_sets: tuple[GaitParams, ...] = ()  # every named set; the first is the profile's default
    board: "Board | None" = None
    # The [calibration] table's (turn calls, multiplier), which a gait set's own calibration figures override.
    _calibration: tuple = ()

    def __post_init__(self):
        if not self._calibration:
            object.__setattr__(self, "_calibration", (self.turn_calls_per_90, self.forward_multiplier))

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
            name = self.gait_sets[0].name if self.gait_sets else self.gait.name
        for g in self.gait_sets or (self.gait,):
            if g.name == name:
                base = self._calibration
                return _replace(self, gait=g, turn_calls_per_90=g.turn_calls_per_90 or base[0],
                                forward_multiplier=g.forward_multiplier or base[1])
        raise UserError(f"robot profile {self.source or self.name}: no gait set {name!r} "
                        f"(known: {', '.join(self.gait_set_names)})")

    def with_trim(self, trim_deg) -> "RobotProfile":
        """The same robot with other per-servo trims (calibration tools, tests)."""
        trims = tuple(float(t) for t in trim_deg)
        s = self.servos
        servos = _replace(s, trim_deg=trims)
        _check_servos(servos, self.source or self.name)
        return _replace(self, servos=servos)


# Arduino UNO pins a stop button or the shield's OE line may use: D2..D13 and A0..A3 (14..17). D0/D1 are the
# serial line, A4/A5 (18, 19) the I2C bus.
FREE_PINS = tuple(range(2, 18))


@dataclass(frozen=True)
class Board:
    stop_button_pin: int = -1  # a push button from this pin to GND (internal pull-up) stops the robot; -1 none
    oe_pin: int = -1  # pin wired to the PCA9685's /OE (active low); driven high on a bus failure; -1 not wired


def _replace(p, **kw):
    from dataclasses import replace

    return replace(p, **kw)


class _Reader:
    """Pulls typed fields out of a TOML table; every error names the file and the field."""

    def __init__(self, where: str, table: dict, section: str):
        self.where, self.t, self.section = where, table, section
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
        if isinstance(v, dict) and "value" in v:
            # A physical number with its plausible range and source: { value = .., range = [lo, hi], source = ".." }
            extra = sorted(set(v) - {"value", "range", "source"})
            if extra:
                raise self.fail(key, f"has an unknown field {extra[0]!r} (want value, range, source)")
            rng = v.get("range")
            if rng is not None:
                ok = (isinstance(rng, list) and len(rng) == 2
                      and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rng))
                if not ok or rng[0] > rng[1]:
                    raise self.fail(key, f"range must be [low, high], got {rng!r}")
                x = v["value"]
                if isinstance(x, (int, float)) and not isinstance(x, bool) and not rng[0] <= x <= rng[1]:
                    raise self.fail(key, f"value {x!r} is outside its stated range {rng!r}")
            return v["value"]
        return v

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
        return v

    def vector(self, key: str, kind: type, *, default=None) -> tuple:
        v = self.raw(key, default)
        if not isinstance(v, list) or len(v) != N_JOINTS:
            raise self.fail(key, f"must be a list of {N_JOINTS} values (joint order 3*leg+joint), got {v!r}")
        out = []
        for i, x in enumerate(v):
            ok = not isinstance(x, bool) and (isinstance(x, int) if kind is int else isinstance(x, (int, float)))
            if not ok or (kind is float and not math.isfinite(x)):
                raise self.fail(f"{key}[{i}]", f"must be {'an integer' if kind is int else 'a number'}, got {x!r}")
            out.append(kind(x))
        return tuple(out)

    def sub(self, key: str) -> "_Reader":
        v = self.raw(key)
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        return _Reader(self.where, v, key)

    def done(self) -> None:
        extra = sorted(set(self.t) - self.used)
        if extra:
            raise self.fail(extra[0], "is not a known field (misspelt?)")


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


def parse_profile(data: dict, where: str = "<profile>") -> RobotProfile:
    """Validate a parsed TOML document into a RobotProfile (errors name the field)."""
    top = _Reader(where, data, "")
    schema = top.integer("schema")
    if schema != 1:
        raise top.fail("schema", f"must be 1, got {schema}")
    name = top.string("name")
    description = top.string("description", default="")
    ik = top.choice("ik", IK_KINDS, default="paper")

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
    zeros = [0.0] * N_JOINTS
    servos = Servos(
        channel=s.vector("channel", int),
        sign=s.vector("sign", int),
        neutral_deg=s.vector("neutral_deg", float),
        trim_deg=s.vector("trim_deg", float, default=zeros),
        min_deg=s.vector("min_deg", float, default=[0.0] * N_JOINTS),
        max_deg=s.vector("max_deg", float, default=[180.0] * N_JOINTS),
        # A servo turns slower than its no-load figure under load; the derating is stated with its reason.
        max_speed_deg_s=s.number("max_speed_deg_s", lo=1, hi=10_000, default=600.0),
        load_derating=s.number("load_derating", lo=0, hi=1, lo_open=True, default=1.0),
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
        # The PCA9685's internal oscillator is nominally 25 MHz but varies by a few percent per chip.
        oscillator_hz=p.integer("oscillator_hz", lo=20_000_000, hi=30_000_000, default=25_000_000),
    )
    p.done()
    if pwm.count_180deg <= pwm.count_0deg:
        raise p.fail("count_180deg", f"must be > count_0deg = {pwm.count_0deg}, got {pwm.count_180deg}")
    if not 3 <= pwm.prescale <= 255:
        raise p.fail("frequency_hz", f"{pwm.frequency_hz:g} Hz with oscillator_hz {pwm.oscillator_hz} needs PCA9685 "
                     f"prescale {pwm.prescale}, outside 3..255")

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
    turn = _turn_calls(c)
    forward_multiplier = c.integer("forward_multiplier", lo=1, hi=1000)
    cell_size_mm = c.number("cell_size_mm", lo=0, lo_open=True)
    c.done()
    top.done()

    profile = RobotProfile(name, description, geometry, servos, pwm, gait, turn, forward_multiplier,
                           cell_size_mm, where, tuple(sets), board, (turn, forward_multiplier))
    # Every gait must be inside the workspace and servo limits: say which parameter breaks it.
    from gridwalk.robot.gaits import check_gaits

    for g in profile.gait_sets:
        check_gaits(profile.with_gait_set(g.name))
    return profile


_SET_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
_GAIT_INTS = ("body_move_ms", "foot_sub_move_ms", "tick_ms", "touchdown_hold_ms")


def _gait_params(r: _Reader, base: GaitParams | None, ik: str) -> GaitParams:
    """A gait set from its table; a named set under [gait.sets] inherits every field it does not give."""
    def get(key, kind, **kw):
        if base is not None and not r.has(key):
            r.used.add(key)
            return getattr(base, key)
        return kind(key, **kw)

    num, integer = r.number, r.integer
    name = r.string("name", default="standard") if base is None else r.section
    if base is None and not _SET_NAME.fullmatch(name):
        raise r.fail("name", f"must be letters, digits and _ (at most 32), got {name!r}")
    lean = get("lean_mm", num, lo=0)
    turn_lean = None
    if r.has("turn_lean_mm"):
        turn_lean = r.number("turn_lean_mm", lo=0)
    elif base is not None:
        turn_lean = base.turn_lean_mm
    params = GaitParams(
        step_length_mm=get("step_length_mm", num, lo=0, lo_open=True),
        lift_height_mm=get("lift_height_mm", num, lo=0, lo_open=True),
        lean_mm=lean,
        turn_angle_deg=get("turn_angle_deg", num, lo=0, hi=90, lo_open=True),
        body_move_ms=get("body_move_ms", integer, lo=1, hi=60000),
        foot_sub_move_ms=get("foot_sub_move_ms", integer, lo=1, hi=60000),
        tick_ms=get("tick_ms", integer, lo=1, hi=1000),
        name=name,
        ik=r.choice("ik", IK_KINDS) if r.has("ik") else (base.ik if base is not None else ik),
        turn_lean_mm=turn_lean,
        touchdown_hold_ms=get("touchdown_hold_ms", integer, lo=0, hi=60000, default=0),
        servo_limits=get("servo_limits", r.boolean, default=True),
        about=r.string("about", default="") if r.has("about") or base is None else "",
        turn_calls_per_90=_turn_calls(r) if base is not None and r.has("turn_calls_per_90_left") else None,
        forward_multiplier=(r.integer("forward_multiplier", lo=1, hi=1000)
                            if base is not None and r.has("forward_multiplier") else None),
    )
    if base is not None:
        r.done()
    return params


def _turn_calls(r: _Reader) -> tuple[int, int]:
    return (r.integer("turn_calls_per_90_left", lo=1, hi=1000), r.integer("turn_calls_per_90_right", lo=1, hi=1000))


def load_profile(path: str | Path | None = None) -> RobotProfile:
    """Read and validate a robot profile TOML (DEFAULT_PROFILE when path is None)."""
    path = Path(DEFAULT_PROFILE if path is None else path)
    where = str(path)
    data = read_toml(path, f"robot profile {where}")
    return parse_profile(data, where)

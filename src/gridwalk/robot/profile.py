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
# A profile's name: a letter, then letters, digits, `_`, `-` or `.`, at most 64 in all (it goes into C).
NAME_RULE = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")
# The shortest servo tick the UNO firmware keeps: simavr measured 55 % move-time error at 1 ms and 0.67 % (the
# same as at 20 ms) from 2 ms up (bench/bench_tick.py, docs/benchmarks.md).
TICK_MS_MIN = 2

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


@dataclass(frozen=True)
class Pwm:
    i2c_address: int
    frequency_hz: float
    count_0deg: int
    count_180deg: int
    oscillator_hz: int = 25_000_000


@dataclass(frozen=True)
class GaitParams:
    step_length_mm: float
    lift_height_mm: float
    lean_mm: float
    turn_angle_deg: float
    body_move_ms: int
    foot_sub_move_ms: int
    tick_ms: int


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

    def with_trim(self, trim_deg) -> "RobotProfile":
        """The same robot with other per-servo trims (calibration tools, tests)."""
        trims = tuple(float(t) for t in trim_deg)
        s = self.servos
        servos = Servos(s.channel, s.sign, s.neutral_deg, trims, s.min_deg, s.max_deg)
        _check_servos(servos, self.source or self.name)
        return _replace(self, servos=servos)


def _replace(p: RobotProfile, **kw) -> RobotProfile:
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
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 2 ** 63:
            raise self.fail(key, f"is too large ({len(str(abs(v)))} digits)")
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
        return v

    def vector(self, key: str, kind: type, *, default=None) -> tuple:
        v = self.raw(key, default)
        if not isinstance(v, list) or len(v) != N_JOINTS:
            raise self.fail(key, f"must be a list of {N_JOINTS} values (joint order 3*leg+joint), got {v!r}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 2 ** 63:
                raise self.fail(f"{key}[{i}]", f"is too large ({len(str(abs(x)))} digits)")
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
    if not NAME_RULE.fullmatch(name):
        raise top.fail("name", f"must be a letter then letters, digits, '_', '-' or '.', at most 64, got {name[:80]!r}")
    description = top.string("description", default="")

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

    gt = top.sub("gait")
    gait = GaitParams(
        step_length_mm=gt.number("step_length_mm", lo=0, lo_open=True),
        lift_height_mm=gt.number("lift_height_mm", lo=0, lo_open=True),
        lean_mm=gt.number("lean_mm", lo=0),
        turn_angle_deg=gt.number("turn_angle_deg", lo=0, hi=90, lo_open=True),
        body_move_ms=gt.integer("body_move_ms", lo=1, hi=60000),
        foot_sub_move_ms=gt.integer("foot_sub_move_ms", lo=1, hi=60000),
        tick_ms=gt.integer("tick_ms", lo=TICK_MS_MIN, hi=1000),
    )
    gt.done()

    c = top.sub("calibration")
    turn = (c.integer("turn_calls_per_90_left", lo=1, hi=1000), c.integer("turn_calls_per_90_right", lo=1, hi=1000))
    forward_multiplier = c.integer("forward_multiplier", lo=1, hi=1000)
    cell_size_mm = c.number("cell_size_mm", lo=0, lo_open=True)
    c.done()
    top.done()

    profile = RobotProfile(name, description, geometry, servos, pwm, gait, turn, forward_multiplier,
                           cell_size_mm, where)
    # Every gait must be inside the workspace and servo limits: say which parameter breaks it.
    from gridwalk.robot.gaits import check_gaits

    check_gaits(profile)
    return profile


def load_profile(path: str | Path | None = None) -> RobotProfile:
    """Read and validate a robot profile TOML (DEFAULT_PROFILE when path is None)."""
    path = Path(DEFAULT_PROFILE if path is None else path)
    where = str(path)
    data = read_toml(path, f"robot profile {where}")
    return parse_profile(data, where)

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

SCHEMA_VERSION = 2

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

    def about(self, key: str) -> Provenance | None:
        """Source and plausible range of a value, by its TOML path ("pwm.oscillator_hz"); None if unstated."""
        return dict(self.provenance).get(key)

    def with_trim(self, trim_deg) -> "RobotProfile":
        """The same robot with other per-servo trims (calibration tools, tests)."""
        trims = tuple(float(t) for t in trim_deg)
        s = self.servos
        servos = Servos(s.channel, s.sign, s.neutral_deg, trims, s.min_deg, s.max_deg)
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


MIGRATIONS: dict[int, Callable[[dict], list[str]]] = {1: _from_1}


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
    measured = _measured(c)
    c.done()
    top.done()

    return RobotProfile(name, description, geometry, servos, pwm, gait, turn, forward_multiplier, cell_size_mm,
                        where, tuple(sorted(facts.items())), tuple(notes), measured)


MEASURED_FIELDS = ("forward_mm_per_call", "turn_left_deg_per_call", "turn_right_deg_per_call")


def _measured(c: _Reader) -> Measured | None:
    """The measured per-call figures of [calibration]: the three together or none (lateral drift optional)."""
    got = {k: c.number(k, lo=0, lo_open=True) if k in c.t else None for k in MEASURED_FIELDS}
    lateral = c.number("lateral_mm_per_call") if "lateral_mm_per_call" in c.t else None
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
    missing = [k for k, v in got.items() if v is None]
    if len(missing) == len(MEASURED_FIELDS):
        if lateral is not None or date or any(calls) or gait_set:
            raise c.fail(missing[0], "is missing (the measured figures come together)")
        return None
    if missing:
        raise c.fail(missing[0], "is missing (the measured figures come together)")
    return Measured(got["forward_mm_per_call"], got["turn_left_deg_per_call"], got["turn_right_deg_per_call"],
                    lateral or 0.0, date, calls, gait_set)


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

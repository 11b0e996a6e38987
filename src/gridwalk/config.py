"""RunConfig: every knob of a run, from a TOML file, overridden by CLI flags, written back resolved.

Each setting is declared once, as a field of RunConfig: its name (the TOML key; the flag is --name-with-dashes),
type, default, check (range or choices) and help. The CLI's flags and help text, the validation of flags and
TOML files alike, and the resolved config.toml of a run folder are all generated from these fields. To add a
setting, add a field here. Relative paths in a config file are relative to the file's folder.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from gridwalk.errors import UserError
from gridwalk.files import read_toml
from gridwalk.grid import BUILTIN_MAPS
from gridwalk.learn.qlearning import EPISODE_KINDS, INITS, TIES, QLearningConfig
from gridwalk.motion import CLOCKWISE, COUNTS, MODES

AUTO = "auto"
LEARNERS = ("compiled", "gymnasium")
PROFILE = "profile"
MAP_NAMES = ", ".join(BUILTIN_MAPS)


# ---------------------------------------------------------------------------------------------------------
# Checks: each turns a flag's text or a TOML value into the setting's value, or raises a one-line UserError.

@dataclass(frozen=True)
class Int:
    lo: int
    hi: int | None = None
    word: str | None = None  # a word allowed instead of a number ("auto", "profile")

    def __call__(self, name: str, v):
        if self.word is not None and isinstance(v, str) and v.strip() == self.word:
            return self.word
        if isinstance(v, str):
            try:
                v = int(v.strip())
            except ValueError:
                raise UserError(f"{name}: {v!r} is not a whole number") from None
        if isinstance(v, bool) or not isinstance(v, int):
            raise UserError(f"{name}: {v!r} is not a whole number")
        if v < self.lo or (self.hi is not None and v > self.hi):
            shown = str(v) if len(str(v)) <= 40 else f"a {len(str(abs(v)))}-digit number"
            raise UserError(f"{name}: {shown} is out of range (want {self.lo}..{'' if self.hi is None else self.hi})")
        return v


@dataclass(frozen=True)
class Float:
    lo: float
    hi: float
    lo_open: bool = False
    word: str | None = None

    def __call__(self, name: str, v):
        if self.word is not None and isinstance(v, str) and v.strip() == self.word:
            return self.word
        if isinstance(v, bool):
            raise UserError(f"{name}: {v!r} is not a number")
        try:
            x = float(v)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an integer of hundreds of digits
            raise UserError(f"{name}: {v!r} is not a number") from None
        if not (x == x) or x < self.lo or x > self.hi or (self.lo_open and x == self.lo):
            raise UserError(f"{name}: {v!r} is out of range (want {'(' if self.lo_open else '['}{self.lo}, {self.hi}])")
        return x


@dataclass(frozen=True)
class Choice:
    options: tuple[str, ...]

    def __call__(self, name: str, v):
        if not isinstance(v, str) or v not in self.options:
            raise UserError(f"{name}: {v!r} is not one of {', '.join(self.options)}")
        return v


@dataclass(frozen=True)
class Bool:
    def __call__(self, name: str, v):
        if isinstance(v, bool):
            return v
        if isinstance(v, str) and v.lower() in ("true", "yes", "1", "false", "no", "0"):
            return v.lower() in ("true", "yes", "1")
        raise UserError(f"{name}: {v!r} is not true or false")


@dataclass(frozen=True)
class PathText:
    """A path (relative ones in a config file are taken from the file's folder)."""

    def __call__(self, name: str, v):
        if v is not None and (not isinstance(v, str) or not v.strip()):
            raise UserError(f"{name}: {v!r} is not a path")
        return v


@dataclass(frozen=True)
class Name:
    """A name of letters, digits and _ (which names exist is checked where they are used: a profile's gait sets)."""

    word: str | None = None

    def __call__(self, name: str, v):
        import re

        if self.word is not None and isinstance(v, str) and v.strip() == self.word:
            return self.word
        if not isinstance(v, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,31}", v):
            raise UserError(f"{name}: {v!r} is not a name (a letter, then letters, digits or _)")
        return v


def setting(default: Any, help: str, check, shown: str | None = None):
    """A RunConfig field: `help` without the default, which is appended (`shown` if the value alone says too
    little, e.g. for None; "" for none)."""
    text = shown if shown is not None else str(default).lower() if isinstance(default, bool) else str(default)
    return field(default=default, metadata={"help": f"{help} (default {text})" if text else help, "check": check})


_Q = QLearningConfig  # the learner's own defaults (the paper's), so they are stated once
_STEPS = Int(1, 100_000_000, word=AUTO)


@dataclass(frozen=True)
class RunConfig:
    map: str | None = setting(None, f"map file, or a built-in map: {MAP_NAMES} (required, here or as `map =` in "
                              "the config)", PathText(), shown="")
    out: str | None = setting(None, "output folder", PathText(), shown="runs/<map name>")
    seed: int = setting(0, "random seed", Int(0, 2**63 - 1))
    # learner
    episodes: int | str = setting(AUTO, f"episodes, or auto: {_Q.episodes} and more until the route is shortest",
                                  _STEPS)
    max_episodes: int = setting(128_000, "cap of --episodes auto", Int(1, 100_000_000))
    alpha: float = setting(_Q.alpha, "learning rate", Float(0.0, 1.0, lo_open=True))
    gamma: float = setting(_Q.gamma, "discount", Float(0.0, 1.0))
    max_steps: int | str = setting(AUTO, f"environment steps per episode, or auto: {_Q.max_steps} or one whole try",
                                   _STEPS)
    eps_min: float = setting(_Q.eps_min, "epsilon floor", Float(0.0, 1.0))
    eps_max: float = setting(_Q.eps_max, "epsilon at episode 0", Float(0.0, 1.0))
    eps_decay: float = setting(_Q.eps_decay, "epsilon decay rate per episode", Float(0.0, 1e6))
    ties: str = setting(_Q.ties, "greedy ties while training: first (lowest index) or random", Choice(TIES))
    init: str = setting(_Q.init, "initial Q: zero (the paper), optimistic or heuristic", Choice(INITS))
    episode: str = setting(_Q.episode, f"block ({_Q.max_steps} steps with restarts, the authors') or try",
                           Choice(EPISODE_KINDS))
    time_limit: int | str = setting(AUTO, f"steps of one try inside a block, or auto: at least {_Q.time_limit} "
                                    "(Gymnasium's) and 4 x the shortest route", _STEPS)
    slippery: bool = setting(False, "slippery moves as Gymnasium's is_slippery: true/false", Bool())
    restart_where_fell: bool = setting(_Q.restart_where_fell, "in a block, a try after a fall into a hole starts "
                                       "from the cell the agent fell from, not from S (auto's directed learner "
                                       "does this)", Bool())
    replay: bool = setting(_Q.replay, "replay each try once, last transition first (auto's directed learner "
                           "does this)", Bool())
    learner: str = setting("compiled", "training loop: compiled, or gymnasium (the same algorithm through "
                           "Gymnasium's API, slow; needs gridwalk[gym])", Choice(LEARNERS))
    # motion
    motion: str = setting(MODES[0], f"motion plan mode: {' or '.join(MODES)}", Choice(MODES))
    heading: str = setting("Down", f"start heading: {', '.join(CLOCKWISE)}", Choice(CLOCKWISE))
    forward_multiplier: int | str = setting(PROFILE, "forward-creep calls per cell", Int(1, 10_000, word=PROFILE),
                                            shown="profile: the robot profile's")
    counts: str = setting(AUTO, "calls per cell and turn: fixed, diffused (error diffusion) or auto",
                          Choice((AUTO, *COUNTS)), shown="auto: diffused for a calibrated profile in heading "
                                                         "mode, else fixed")
    cell_cm: float | str = setting(PROFILE, "the floor's cell size in cm", Float(0.0, 100_000.0, lo_open=True,
                                                                                   word=PROFILE),
                                   shown="profile: the robot profile's")
    profile: str | None = setting(None, "robot profile TOML", PathText(), shown="the paper's quadruped")
    gait_set: str = setting(PROFILE, "the profile's gait set: standard (servo-safe), fast (servo-safe, faster; "
                            "its counts are twin estimates until measured) or paper (the authors' gaits, "
                            "for comparison; firmware build refuses it)", Name(word=PROFILE),
                            shown="profile: the profile's, standard")


SETTINGS = fields(RunConfig)
FIELD_NAMES = tuple(f.name for f in SETTINGS)
PATHS = tuple(f.name for f in SETTINGS if isinstance(f.metadata["check"], PathText))


def validate(cfg: RunConfig) -> RunConfig:
    """Check and normalise every field; raises UserError naming the field."""
    if cfg.map is None:
        raise UserError(f"no map given (use --map FILE, a built-in name {MAP_NAMES}, or `map =` in the config)")
    checked = dataclasses.replace(cfg, **{f.name: f.metadata["check"](f.name, getattr(cfg, f.name)) for f in SETTINGS})
    if checked.eps_min > checked.eps_max:
        raise UserError(f"eps_min: {checked.eps_min} is above eps_max {checked.eps_max} (want eps_min <= eps_max)")
    return checked


def load_toml(path: str, tables: tuple[str, ...] = ()) -> dict:
    """A config file -> {field: value}, relative paths made relative to the file's folder. `tables` are
    sections the caller reads itself (batch: `sweep`); they are left out."""
    p = Path(path)
    data = read_toml(p, f"config {path}")
    for t in tables:
        data.pop(t, None)
    unknown = sorted(set(data) - set(FIELD_NAMES))
    if unknown == ["sweep"]:
        raise UserError(f"config {path}: a [sweep] table is read by `gridwalk batch`, not by `gridwalk run`")
    if unknown:
        raise UserError(f"config {path}: unknown key {unknown[0]!r} (known: {', '.join(FIELD_NAMES)})")
    base = p.resolve().parent
    for key in PATHS:
        v = data.get(key)
        if isinstance(v, str) and v and not Path(v).is_absolute():
            # A built-in map name stays a name unless a file of that name sits beside the config.
            if key == "map" and v in BUILTIN_MAPS and not (base / v).exists():
                continue
            data[key] = os.path.normpath(base / v)
    return data


def resolve(config_file: str | None, overrides: dict, tables: tuple[str, ...] = ()) -> RunConfig:
    """Defaults <- config file <- flags (None in overrides = not given)."""
    values = load_toml(config_file, tables) if config_file else {}
    values.update({k: v for k, v in overrides.items() if v is not None})
    return validate(RunConfig(**values))


def to_toml_dict(cfg: RunConfig) -> dict:
    return {k: v for k, v in dataclasses.asdict(cfg).items() if v is not None}

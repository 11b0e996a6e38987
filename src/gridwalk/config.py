"""RunConfig: every knob of a run, from a TOML file, overridden by CLI flags, written back resolved.

Values in a config file are checked like flags; relative paths in a file are relative to the file's folder.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, fields
from pathlib import Path

from gridwalk.errors import UserError
from gridwalk.files import read_toml
from gridwalk.learn.qlearning import INITS, TIES, QLearningConfig
from gridwalk.motion import CLOCKWISE, COUNTS, MODES

EPISODE_KINDS = ("block", "try")
AUTO = "auto"


@dataclass(frozen=True)
class RunConfig:
    map: str | None = None  # a map file or a built-in name (4x4, 8x8)
    out: str | None = None  # output folder (default runs/<map name>)
    seed: int = 0
    # learner: the paper's defaults
    episodes: int | str = AUTO  # "auto": start at 500 and grow until the route is shortest and safe
    max_episodes: int = 128_000  # cap of "auto"
    alpha: float = QLearningConfig.alpha
    gamma: float = QLearningConfig.gamma
    max_steps: int | str = AUTO  # steps per episode; auto = the paper's 1000, or longer if one try needs it
    eps_min: float = QLearningConfig.eps_min
    eps_max: float = QLearningConfig.eps_max
    eps_decay: float = QLearningConfig.eps_decay
    ties: str = QLearningConfig.ties
    init: str = QLearningConfig.init
    episode: str = "block"  # "block": the authors' 1000-step blocks with restarts; "try": one try per episode
    time_limit: int | str = AUTO  # steps of one try in a block; auto = max(100, 4 x shortest route)
    slippery: bool = False
    # motion
    motion: str = "heading"
    heading: str = "Down"
    forward_multiplier: int | str = "profile"  # forward-creep calls per cell; "profile" = the robot's value
    counts: str = AUTO  # calls per cell and turn: fixed, diffused (error diffusion), auto = diffused if calibrated
    cell_cm: float | str = "profile"  # the floor's cell size, cm; "profile" = the robot profile's
    profile: str | None = None  # robot profile TOML (default: the paper's quadruped)


def _int(name: str, v, lo: int, hi: int | None = None) -> int:
    if isinstance(v, bool):
        raise UserError(f"{name}: {v!r} is not a whole number")
    if isinstance(v, str):
        try:
            v = int(v.strip())
        except ValueError:
            raise UserError(f"{name}: {v!r} is not a whole number") from None
    if not isinstance(v, int):
        raise UserError(f"{name}: {v!r} is not a whole number")
    if v < lo or (hi is not None and v > hi):
        raise UserError(f"{name}: {v} is out of range (want {lo}..{hi if hi is not None else ''})".rstrip("."))
    return v


def _float(name: str, v, lo: float, hi: float, lo_open: bool = False) -> float:
    if isinstance(v, bool):
        raise UserError(f"{name}: {v!r} is not a number")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise UserError(f"{name}: {v!r} is not a number") from None
    if not (x == x) or x < lo or x > hi or (lo_open and x == lo):
        raise UserError(f"{name}: {v!r} is out of range (want {'(' if lo_open else '['}{lo}, {hi}])")
    return x


def _choice(name: str, v, options) -> str:
    if not isinstance(v, str) or v not in options:
        raise UserError(f"{name}: {v!r} is not one of {', '.join(options)}")
    return v


def _bool(name: str, v) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "yes", "1", "false", "no", "0"):
        return v.lower() in ("true", "yes", "1")
    raise UserError(f"{name}: {v!r} is not true or false")


def _auto_or_int(name: str, v, lo: int, hi: int | None = None, word: str = AUTO):
    if isinstance(v, str) and v.strip() == word:
        return word
    return _int(name, v, lo, hi)


def validate(cfg: RunConfig) -> RunConfig:
    """Check and normalise every field; raises UserError naming the field."""
    c = cfg
    if c.map is None:
        raise UserError("no map given (use --map FILE, a built-in name 4x4 / 8x8, or `map =` in the config)")
    for name in ("map", "out", "profile"):
        v = getattr(c, name)
        if v is not None and (not isinstance(v, str) or not v.strip()):
            raise UserError(f"{name}: {v!r} is not a path")
    return dataclasses.replace(
        c,
        seed=_int("seed", c.seed, 0, 2**63 - 1),
        episodes=_auto_or_int("episodes", c.episodes, 1, 100_000_000),
        max_episodes=_int("max_episodes", c.max_episodes, 1, 100_000_000),
        alpha=_float("alpha", c.alpha, 0.0, 1.0, lo_open=True),
        gamma=_float("gamma", c.gamma, 0.0, 1.0),
        max_steps=_auto_or_int("max_steps", c.max_steps, 1, 100_000_000),
        eps_min=_float("eps_min", c.eps_min, 0.0, 1.0),
        eps_max=_float("eps_max", c.eps_max, 0.0, 1.0),
        eps_decay=_float("eps_decay", c.eps_decay, 0.0, 1e6),
        ties=_choice("ties", c.ties, TIES),
        init=_choice("init", c.init, INITS),
        episode=_choice("episode", c.episode, EPISODE_KINDS),
        time_limit=_auto_or_int("time_limit", c.time_limit, 1, 100_000_000),
        slippery=_bool("slippery", c.slippery),
        motion=_choice("motion", c.motion, MODES),
        heading=_choice("heading", c.heading, CLOCKWISE),
        forward_multiplier=_auto_or_int("forward_multiplier", c.forward_multiplier, 1, 10_000, word="profile"),
        counts=_choice("counts", c.counts, (AUTO, *COUNTS)),
        cell_cm=("profile" if isinstance(c.cell_cm, str) and c.cell_cm.strip() == "profile"
                 else _float("cell_cm", c.cell_cm, 0.0, 100_000.0, lo_open=True)),
    )


FIELD_NAMES = tuple(f.name for f in fields(RunConfig))


def load_toml(path: str) -> dict:
    """A config file -> {field: value}, relative paths made relative to the file's folder."""
    p = Path(path)
    data = read_toml(p, f"config {path}")
    unknown = sorted(set(data) - set(FIELD_NAMES))
    if unknown:
        raise UserError(f"config {path}: unknown key {unknown[0]!r} (known: {', '.join(FIELD_NAMES)})")
    base = p.resolve().parent
    for key in ("map", "out", "profile"):
        v = data.get(key)
        if isinstance(v, str) and v and not Path(v).is_absolute():
            # A built-in map name stays a name unless a file of that name sits beside the config.
            if key == "map" and v in ("4x4", "8x8") and not (base / v).exists():
                continue
            data[key] = os.path.normpath(base / v)
    return data


def resolve(config_file: str | None, overrides: dict) -> RunConfig:
    """Defaults <- config file <- flags (None in overrides = not given)."""
    values = load_toml(config_file) if config_file else {}
    values.update({k: v for k, v in overrides.items() if v is not None})
    return validate(RunConfig(**values))


def to_toml_dict(cfg: RunConfig) -> dict:
    return {k: v for k, v in dataclasses.asdict(cfg).items() if v is not None}

"""One run: map -> learn -> route -> motion plan -> outputs. `compute` does all the work in memory (and raises
UserError before anything is written); `write` puts the result into the run folder atomically."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gridwalk import __version__, qtable_csv
from gridwalk.config import AUTO, RunConfig, to_toml_dict
from gridwalk.errors import UserError
from gridwalk.export.data_array import render_header
from gridwalk.grid import Grid, make_grid, read_map
from gridwalk.learn.budget import Learned, learn
from gridwalk.learn.exact import exact_q
from gridwalk.learn.qlearning import QLearningConfig, train_chunk
from gridwalk.motion import MODES, MotionStep, PerCall, call_totals, end_point_error, plan_motion, whole_calls
from gridwalk.primitives import PRIMITIVES
from gridwalk.route import table1_coords
from gridwalk.runs import atomic_dir

EXACT_MAX_STATES = 65_536  # slippery maps: value iteration for the report only up to 256 x 256


@dataclass(frozen=True)
class RunResult:
    cfg: RunConfig
    grid: Grid
    learned: Learned
    steps: list[MotionStep]
    gait_seconds: dict[str, float]
    estimates: dict[str, float]  # robot seconds per motion mode
    profile_path: Path
    profile_bytes: bytes  # the profile file as read: robot.toml of the run folder
    forward_multiplier: int
    turn_calls: tuple[int, int]
    q_optimal: np.ndarray | None
    counts: str = "fixed"  # fixed or diffused, as resolved
    cell_mm: float = 455.0
    per_call: PerCall | None = None  # the profile's measured per-call figures, if calibrated
    end_point: dict | None = None  # predicted end-point error of the plan (needs per_call)
    gait_set: str = "standard"  # the profile's gait set the plan's durations are of


def learner_config(cfg: RunConfig, grid: Grid) -> QLearningConfig:
    """The learner of a run: RunConfig's learner settings by name, with `auto` lengths resolved. A try gets
    4 x the shortest route (at least Gymnasium's time limit), an episode the paper's steps or one whole try if
    that is longer; explicit values are kept as given. The episode count is the budget's (`learn`)."""
    try_steps = max(QLearningConfig.time_limit, 4 * grid.shortest_length())
    if cfg.episode == "block":
        time_limit = try_steps if cfg.time_limit == AUTO else cfg.time_limit
        max_steps = max(QLearningConfig.max_steps, time_limit) if cfg.max_steps == AUTO else cfg.max_steps
        time_limit = min(time_limit, max_steps)
    else:  # one try per episode: the episode's length is the try's
        max_steps = max(QLearningConfig.max_steps, try_steps) if cfg.max_steps == AUTO else cfg.max_steps
        time_limit = max_steps
    shared = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(QLearningConfig)
              if f.name not in ("episodes", "max_steps", "time_limit")}
    return QLearningConfig(**shared, max_steps=max_steps, time_limit=time_limit)


@dataclass(frozen=True)
class RobotCounts:
    """The robot's side of a plan for this run: calls per cell and per 90 deg turn, how counts are chosen, the
    floor's cell size and the measured per-call figures (None for an uncalibrated profile)."""

    forward_multiplier: int
    turn_calls: tuple[int, int]
    counts: str  # fixed or diffused, as resolved
    cell_mm: float
    per_call: PerCall | None


def robot_counts(cfg: RunConfig, profile, profile_path) -> RobotCounts:
    per_call = per_call_figures(profile)
    cell_mm = profile.cell_size_mm if cfg.cell_cm == "profile" else 10.0 * float(cfg.cell_cm)
    if cfg.forward_multiplier != "profile":
        multiplier = int(cfg.forward_multiplier)
    elif cfg.cell_cm == "profile":
        multiplier = profile.forward_multiplier
    elif per_call is not None:  # another floor: the measured travel per call gives its multiplier
        multiplier = whole_calls(cell_mm / per_call.forward_mm)
    else:  # uncalibrated: scale the profile's multiplier with the cell
        multiplier = whole_calls(profile.forward_multiplier * cell_mm / profile.cell_size_mm)
    counts = cfg.counts
    if counts == AUTO:
        counts = "diffused" if per_call is not None and cfg.motion == "heading" else "fixed"
    elif counts == "diffused" and per_call is None:
        raise UserError(f"counts diffused: robot profile {profile_path} has no measured per-call figures "
                        "(make a calibrated one with `gridwalk calibrate fit`)")
    elif counts == "diffused" and cfg.motion != "heading":
        raise UserError("counts diffused: works in heading mode only (paper mode keeps the authors' counts)")
    return RobotCounts(multiplier, tuple(profile.turn_calls_per_90), counts, cell_mm, per_call)


def training_loop(learner: str):
    """The loop that trains: the compiled kernel, or the same algorithm through the Gymnasium API."""
    if learner == "gymnasium":
        from gridwalk.learn.gym_loop import gym_chunk

        return gym_chunk
    return train_chunk


def learn_route(cfg: RunConfig, grid: Grid, on_attempt=None) -> Learned:
    """The learned route, or a UserError saying why there is no safe shortest one."""
    learned = learn(grid, learner_config(cfg, grid), cfg.episodes, cfg.max_episodes, on_attempt,
                    chunk=training_loop(cfg.learner))
    if not learned.ok:
        a = learned.attempts[-1]
        hint = "; try --episodes auto" if cfg.episodes != AUTO else f" (cap --max-episodes {cfg.max_episodes})"
        if cfg.slippery:
            hint += "; a slippery learner's policy hugs walls and holes, and the robot walks without slipping"
        raise UserError(
            f"no safe shortest route after {a.episodes} episodes ({a.init} start): {a.problem}{hint}"
        )
    return learned


def plans_by_mode(cfg: RunConfig, actions, rc: RobotCounts) -> dict[str, list[MotionStep]]:
    """The plan of every motion mode (the run's own counts for its mode, fixed counts for the others)."""
    return {m: plan_motion(actions, forward_multiplier=rc.forward_multiplier, turn_calls=rc.turn_calls, mode=m,
                           heading=cfg.heading, counts=rc.counts if m == cfg.motion else "fixed",
                           per_call=rc.per_call, cell_mm=rc.cell_mm) for m in MODES}


@dataclass(frozen=True)
class Inputs:
    """What a run reads from files, read once: a batch driver reads them and ships them to its workers."""

    rows: tuple[str, ...]
    profile: object  # RobotProfile
    profile_path: Path
    profile_bytes: bytes


def read_profile(cfg: RunConfig) -> tuple[object, Path, bytes]:
    """(RobotProfile, its path, the file's bytes) of a run."""
    from gridwalk.robot import DEFAULT_PROFILE, load_profile

    path = Path(cfg.profile) if cfg.profile else Path(DEFAULT_PROFILE)
    profile = load_profile(str(path)).with_gait_set(cfg.gait_set)
    return profile, path, path.read_bytes()


def read_inputs(cfg: RunConfig, rows=None) -> Inputs:
    return Inputs(read_map(cfg.map) if rows is None else tuple(rows), *read_profile(cfg))


def compute(cfg: RunConfig, on_attempt=None, rows=None, inputs: Inputs | None = None) -> RunResult:
    """rows: the map's rows given directly (the Python API), instead of reading cfg.map; inputs: everything read
    already (a batch worker)."""
    from gridwalk.robot import gait_duration_s, plan_duration_s

    inputs = inputs or read_inputs(cfg, rows)
    grid = make_grid(inputs.rows, slippery=cfg.slippery, source=f"map {cfg.map}")
    profile, profile_path = inputs.profile, inputs.profile_path
    rc = robot_counts(cfg, profile, profile_path)
    learned = learn_route(cfg, grid, on_attempt)
    plans = plans_by_mode(cfg, learned.route.actions, rc)
    estimates = {m: plan_duration_s(profile, steps) for m, steps in plans.items()}
    q_opt = exact_q(grid, cfg.gamma) if not grid.slippery or grid.n_states <= EXACT_MAX_STATES else None
    end_point = None
    if rc.per_call is not None:
        end_point = end_point_error(plans[cfg.motion], learned.route.cells, rc.per_call, rc.cell_mm, cfg.heading)
    return RunResult(cfg, grid, learned, plans[cfg.motion], {p: gait_duration_s(profile, p) for p in PRIMITIVES},
                     estimates, profile_path, inputs.profile_bytes, rc.forward_multiplier, rc.turn_calls, q_opt, rc.counts, rc.cell_mm,
                     rc.per_call, end_point, profile.gait_set)


def per_call_figures(profile) -> PerCall | None:
    """The profile's measured per-call figures as the motion planner takes them: None if not calibrated, or if
    they were measured with another gait set than the one the profile walks with now."""
    m = profile.measured
    if m is None or (m.gait_set or profile.gait_set_names[0]) != profile.gait_set:
        return None
    return PerCall(m.forward_mm_per_call, m.turn_left_deg_per_call, m.turn_right_deg_per_call,
                   m.lateral_mm_per_call)


def plan_json(res: RunResult) -> dict:
    grid, learned = res.grid, res.learned
    route = learned.route
    cells = [list(c) for c in route.cells]
    lc = learned.learner
    start_state = grid.state(grid.start)
    exact = None
    if res.q_optimal is not None:
        on_route = [grid.state(c) for c in route.cells[:-1]]
        exact = {
            "v_start": float(res.q_optimal[start_state].max()),
            "q_start_learned": float(learned.q[start_state].max()),
            "max_abs_error_on_route": float(np.abs(learned.q[on_route] - res.q_optimal[on_route]).max()),
        }
    return {
        "gridwalk": __version__,
        "kind": "route",  # a learned route; `gridwalk calibrate plan` writes "calibration" plans (no route)
        "map": list(grid.rows),
        "rows": grid.shape[0],
        "cols": grid.shape[1],
        "start": list(grid.start),
        "goal": list(grid.goal),
        "actions": route.names,
        "action_ids": list(route.actions),
        "cells": cells,
        "coords": table1_coords(grid, route.cells),
        "reached_goal": route.reached_goal,
        "route_length": len(route.actions),
        "shortest_length": grid.shortest_length(),
        "episodes_used": lc.episodes,
        "learning": {
            "episodes": lc.episode,
            "steps_per_episode": lc.max_steps,
            "time_limit": lc.time_limit,
            "alpha": lc.alpha, "gamma": lc.gamma,
            "epsilon": {"min": lc.eps_min, "max": lc.eps_max, "decay": lc.eps_decay},
            "ties": lc.ties, "init": lc.init, "seed": lc.seed, "slippery": grid.slippery,
            "env_steps": int(learned.history.steps.sum()),
            "successful_episodes": int(learned.history.success.sum()),
            "attempts": [{"episodes": a.episodes, "init": a.init, **_attempt_learner(a), "ok": a.problem is None,
                          "problem": a.problem} for a in learned.attempts],
            "exact": exact,
        },
        "gait_set": res.gait_set,
        "motion_mode": res.cfg.motion,
        "heading": res.cfg.heading,
        "forward_multiplier": res.forward_multiplier,
        "turn_calls_per_90": {"left": res.turn_calls[0], "right": res.turn_calls[1]},
        "counts": res.counts,
        "cell_mm": res.cell_mm,
        "per_call": None if res.per_call is None else dataclasses.asdict(res.per_call),
        # Dead reckoning of this plan from the measured per-call figures (null for an uncalibrated profile).
        "predicted_end_point_error": res.end_point,
        "motion": [s.as_dict() for s in res.steps],
        "motion_calls": call_totals(res.steps),
        "gait_seconds": res.gait_seconds,
        "estimated_robot_seconds": round(res.estimates[res.cfg.motion], 3),
        "estimated_robot_seconds_by_mode": {m: round(v, 3) for m, v in res.estimates.items()},
    }


def _attempt_learner(a) -> dict:
    """How an attempt learned, beyond its start: alpha, epsilon and the directed learner's two aids."""
    lc = a.learner
    if lc is None:
        return {}
    return {"alpha": lc.alpha, "epsilon": {"min": lc.eps_min, "max": lc.eps_max, "decay": lc.eps_decay},
            "restart_where_fell": lc.restart_where_fell, "replay": lc.replay}


def dumps_json(obj, indent: int = 2, _level: int = 0) -> str:
    """JSON with lists of plain values (cells, coords, actions) kept on one line, for reading by eye."""
    pad, inner = " " * (indent * _level), " " * (indent * (_level + 1))
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(k)}: {dumps_json(v, indent, _level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and any(isinstance(v, (dict, list)) for v in obj):
        flat = all(isinstance(v, list) and not any(isinstance(x, (dict, list)) for x in v) for v in obj)
        if flat and len(obj) <= 64:
            return "[" + ", ".join(json.dumps(v, separators=(", ", ": ")) for v in obj) + "]"
        return "[\n" + ",\n".join(inner + dumps_json(v, indent, _level + 1) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj, separators=(", ", ": "))


def _csv(header, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


TRAINING_COLUMNS = ("attempt", "episode", "return", "steps", "epsilon", "success")


def training_csv(learned: Learned) -> str:
    """One row per episode of every attempt (1-based, as plan.json's `learning.attempts` lists them); the last
    attempt is the one whose Q-table the run keeps."""
    def rows():
        for k, a in enumerate(learned.attempts, 1):
            h = a.history if a.history is not None else learned.history
            yield from zip([k] * len(h.ret), range(len(h.ret)), h.ret.tolist(), h.steps.tolist(),
                           h.epsilon.tolist(), h.success.astype(int).tolist())
    return _csv(TRAINING_COLUMNS, rows())


def render(res: RunResult) -> tuple[dict, dict[str, bytes]]:
    """plan.json's content and every file of the run folder, in memory: a batch worker renders them, the
    driver writes them, so a run folder has the same bytes however it was made."""
    import tomli_w

    grid, learned = res.grid, res.learned
    plan = plan_json(res)
    files: dict[str, bytes] = {"plan.json": (dumps_json(plan) + "\n").encode()}
    npy = io.BytesIO()
    np.save(npy, learned.q)
    files["q_table.npy"] = npy.getvalue()
    # Python floats print their shortest exact form, so the CSVs read back bit for bit.
    files["q_table.csv"] = qtable_csv.render(learned.q, grid.shape[1])
    files["training.csv"] = training_csv(learned).encode()
    files["dataArray.h"] = render_header(learned.route.actions, plan["cells"], plan["coords"], res.steps,
                                         map_rows=grid.rows).encode()
    # The folder reproduces itself: its own copy of the map and the robot profile, the config beside them.
    files["map.txt"] = ("\n".join(grid.rows) + "\n").encode()
    files["robot.toml"] = res.profile_bytes
    resolved = to_toml_dict(res.cfg)
    resolved.pop("out", None)
    resolved.update(map="map.txt", profile="robot.toml")
    text = "# gridwalk run config, fully resolved: `gridwalk run THIS_FILE --out DIR` reproduces the run.\n"
    files["config.toml"] = (text + tomli_w.dumps(resolved)).encode()
    return plan, files


def write_files(files: dict[str, bytes], out: str | Path, force: bool = False, inputs=()) -> None:
    """A run folder from render()'s files, atomically (gridwalk.runs: it replaces only a folder gridwalk wrote,
    or --force)."""
    with atomic_dir(out, kind="run", force=force, inputs=inputs) as tmp:
        for name, data in files.items():
            (tmp / name).write_bytes(data)  # plain writes: a full disk is an OSError with its errno


def write(res: RunResult, out: str, force: bool = False, inputs=()) -> dict:
    """The run folder, atomically; returns plan.json's content."""
    plan, files = render(res)
    write_files(files, out, force, inputs)
    return plan

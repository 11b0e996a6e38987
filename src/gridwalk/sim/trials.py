"""Whole simulations as pure functions: N calls of one gait, a plan on its grid, randomised trials, and the
time-step convergence check. Everything is seeded: the same inputs give the same numbers, whatever `jobs`.

For calibration (issue H): `simulate_calls(profile, "forward", 3, {"friction": 0.6})` and
`run_trials(profile, plan, grid_rows, n=30, seed=0, overrides=...)`; overrides are `[twin]` names -> values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gridwalk.errors import UserError
from gridwalk.robot.profile import N_JOINTS, RobotProfile
from gridwalk.robot.twin import TWIN_FIELDS, Twin, check_twin, ranges
from gridwalk.sim import metrics
from gridwalk.sim.drivers import Commands, python_commands
from gridwalk.sim.model import HEADING_YAW, MM, cell_centre
from gridwalk.sim.runner import Trace, simulate


def twin_of(profile: RobotProfile, overrides: dict | None = None) -> Twin:
    """The profile's [twin] values with overrides applied (validated like the profile's own)."""
    if profile.twin is None:
        raise UserError(f"robot profile {profile.source or profile.name}: has no [twin] table (the twin needs "
                        f"its masses, friction, servo and contact figures; see the shipped profile)")
    if not overrides:
        return profile.twin
    values = profile.twin.as_dict()
    for k, v in overrides.items():
        if k not in values:
            raise UserError(f"twin override {k!r}: not a [twin] field (known: {', '.join(sorted(values))})")
        values[k] = v
    return check_twin(values, lambda k, msg: UserError(f"twin override {k} {msg}"))


@dataclass(frozen=True)
class CallsResult:
    """N calls of one gait on open floor, from neutral: per call dx (forward), dy (left) in the heading frame at
    the call's start (mm) and yaw (deg); `fell` if it fell (the arrays then hold the calls before the fall)."""

    primitive: str
    dx_mm: np.ndarray
    dy_mm: np.ndarray
    yaw_deg: np.ndarray
    fell: bool
    faults: dict
    sim_s: float
    wall_s: float


def simulate_calls(profile: RobotProfile, primitive: str, n_calls: int, overrides: dict | None = None, *,
                   zero_deg=None) -> CallsResult:
    """Simulate `n_calls` calls of one gait with `[twin]` overrides (the calibration's building block)."""
    if not isinstance(n_calls, int) or n_calls < 1:
        raise UserError(f"n_calls must be an integer >= 1, got {n_calls!r}")
    twin = twin_of(profile, overrides)
    cmd = python_commands(profile, [{"primitive": primitive, "count": n_calls}])
    tr = simulate(profile, twin, cmd, zero_deg=_zero(zero_deg))
    m = metrics.per_call(tr, cmd.calls)
    a = np.array([(c.dx_mm, c.dy_mm, c.yaw_deg) for c in m]).reshape(-1, 3)
    return CallsResult(primitive, a[:, 0], a[:, 1], a[:, 2], tr.fell_at is not None,
                       metrics.faults(profile, twin, tr, cmd.calls), tr.sim_s, tr.wall_s)


def _zero(zero_deg):
    if zero_deg is None:
        return None
    z = np.asarray(zero_deg, dtype=float)
    if z.shape != (N_JOINTS,):
        raise UserError(f"zero_deg must hold {N_JOINTS} servo zero errors, got shape {z.shape}")
    return z


def start_pose(profile: RobotProfile, grid_rows: tuple[str, ...], heading: str,
               offset=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """World (x, y, yaw) of the start: the S cell's centre facing `heading`, plus (dx mm, dy mm, dyaw deg)."""
    start = next((r, c) for r, row in enumerate(grid_rows) for c, ch in enumerate(row) if ch == "S")
    x, y = cell_centre((len(grid_rows), len(grid_rows[0])), start, profile.cell_size_mm)
    if heading not in HEADING_YAW:
        raise UserError(f"heading {heading!r}: want one of {', '.join(HEADING_YAW)}")
    return x + offset[0] * MM, y + offset[1] * MM, HEADING_YAW[heading] + math.radians(offset[2])


@dataclass(frozen=True)
class PlanRun:
    outcome: dict
    calls: list
    faults: dict
    ticks: dict | None
    trace: Trace
    twin: Twin
    margin_mm: np.ndarray | None  # static-stability margin per record (-inf: fewer than three feet down)


def run_plan(profile: RobotProfile, plan, grid_rows: tuple[str, ...], heading: str = "Down", *,
             overrides: dict | None = None, twin: Twin | None = None, commands: Commands | None = None,
             zero_deg=None, start_offset=(0.0, 0.0, 0.0), until_ms: float | None = None,
             stop_at_outcome: bool = False, ticks: bool = True) -> PlanRun:
    """One simulation of a whole plan on its grid (Python driver unless `commands` are given). `until_ms` stops
    it early (plan time); `stop_at_outcome` at the first obstacle contact or on leaving the grid; `ticks=False`
    skips the per-tick stability figures (`ticks` and `margin_mm` are then None)."""
    twin = twin if twin is not None else twin_of(profile, overrides)
    cmd = commands if commands is not None else python_commands(profile, plan)
    tr = simulate(profile, twin, cmd, grid_rows=tuple(grid_rows),
                  start_xy_yaw=start_pose(profile, grid_rows, heading, start_offset), zero_deg=_zero(zero_deg),
                  until_ms=until_ms, stop_at_outcome=stop_at_outcome)
    margin = metrics.stability_margin(tr, metrics.feet_down(tr, twin)) if ticks else None
    return PlanRun(metrics.plan_outcome(profile, tr, tuple(grid_rows)), metrics.per_call(tr, cmd.calls),
                   metrics.faults(profile, twin, tr, cmd.calls),
                   metrics.tick_summary(tr, twin, margin) if ticks else None, tr, twin, margin)


# ---------------------------------------------------------------------------------------------------------
# Randomised trials

def sample_trial(profile: RobotProfile, twin: Twin, rng: np.random.Generator, fixed=()) -> tuple[Twin, np.ndarray, tuple]:
    """One trial's robot: every "physical" [twin] value with a range drawn uniformly from it (except `fixed`),
    servo zero errors ~ N(0, servo_zero_sigma_deg), start offset ~ N(0, sigma) per axis and in heading."""
    rng_of = ranges(profile)
    values = twin.as_dict()
    for name, (kind, *_rest) in TWIN_FIELDS.items():
        if kind == "physical" and name in rng_of and name not in fixed:
            lo, hi = rng_of[name]
            values[name] = float(rng.uniform(lo, hi))
    t = check_twin(values, lambda k, msg: UserError(f"[twin].{k} sampled {msg}"))
    zero = rng.normal(0.0, twin.servo_zero_sigma_deg, N_JOINTS)
    off = (float(rng.normal(0, twin.start_position_sigma_mm)), float(rng.normal(0, twin.start_position_sigma_mm)),
           float(rng.normal(0, twin.start_heading_sigma_deg)))
    return t, zero, off


def _trial(args) -> dict:
    profile, plan, grid_rows, heading, twin, seed_seq, commands, fixed, robot_zero = args
    rng = np.random.default_rng(seed_seq)
    t, zero, off = sample_trial(profile, twin, rng, fixed)
    if robot_zero is not None:  # one robot's own zero errors (drawn anyway: the other draws stay the same)
        zero = robot_zero
    # A trial stops once its outcome is decided (a fall, an obstacle, off the grid): its end point is that place.
    run = run_plan(profile, plan, grid_rows, heading, twin=t, commands=commands, zero_deg=zero, start_offset=off,
                   stop_at_outcome=True, ticks=False)
    ranged = ranges(profile)
    return {
        "outcome": run.outcome["outcome"],
        "end_xy_mm": run.outcome["end_xy_mm"],
        "end_error_cm": run.outcome["end_error_cm"],
        "calls": [(c.primitive, c.dx_mm, c.dy_mm, c.yaw_deg) for c in run.calls],
        "faults": {k: v["count"] for k, v in run.faults.items()},
        "params": {k: round(getattr(t, k), 6) for k in ranged if TWIN_FIELDS[k][0] == "physical"},
        "zero_deg": [round(float(z), 3) for z in zero],
        "start_offset": [round(v, 3) for v in off],
        "sim_s": run.trace.sim_s,
        "wall_s": run.trace.wall_s,
    }


def ellipse90(xy: np.ndarray) -> dict | None:
    """Mean and the 90 % ellipse of 2-D points (Gaussian: chi-square 2 dof, 4.605): semi-axes and angle."""
    if len(xy) < 2:
        return None
    cov = np.cov(xy.T)
    w, v = np.linalg.eigh(cov)
    k = 4.605170185988092  # chi2.ppf(0.9, 2)
    w = np.clip(w, 0, None)
    return {"mean_mm": [round(float(x), 1) for x in xy.mean(axis=0)],
            "semi_axes_mm": [round(float(math.sqrt(k * w[1])), 1), round(float(math.sqrt(k * w[0])), 1)],
            "angle_deg": round(float(math.degrees(math.atan2(v[1, 1], v[0, 1]))), 1)}


def run_trials(profile: RobotProfile, plan, grid_rows, heading: str = "Down", n: int = 30, seed: int = 0, *,
               overrides: dict | None = None, commands: Commands | None = None, jobs: int = 1,
               fixed=(), progress=None, zero_deg=None) -> dict:
    """`n` randomised trials of a plan (seeded: trial i always draws from SeedSequence(seed).spawn(n)[i]).
    Returns success rate, outcome counts, end-point scatter (mean, 90 % ellipse), per-call dx / yaw
    (mean +- std over every call of every trial) and each trial's record. `progress(i)` is called per trial.
    `zero_deg` (12 servo zero errors): one robot's own, in every trial, instead of a draw per trial."""
    if not isinstance(n, int) or n < 1:
        raise UserError(f"trials must be an integer >= 1, got {n!r}")
    twin = twin_of(profile, overrides)
    seqs = np.random.SeedSequence(seed).spawn(n)
    zero = _zero(zero_deg)
    tasks = [(profile, plan, tuple(grid_rows), heading, twin, s, commands, tuple(fixed), zero) for s in seqs]
    results: list[dict] = []
    if jobs > 1 and n > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(min(jobs, n)) as pool:
            for r in pool.imap(_trial, tasks):
                results.append(r)
                if progress:
                    progress(len(results))
    else:
        for t in tasks:
            results.append(_trial(t))
            if progress:
                progress(len(results))
    return summarise_trials(results, seed)


def summarise_trials(results: list[dict], seed: int) -> dict:
    outcomes = {o: sum(r["outcome"] == o for r in results) for o in metrics.OUTCOMES}
    ends = np.array([r["end_xy_mm"] for r in results], dtype=float)
    per_call = {}
    for prim in sorted({c[0] for r in results for c in r["calls"]}):
        a = np.array([c[1:] for r in results for c in r["calls"] if c[0] == prim])
        trial_means = np.array([np.mean([c[1:] for c in r["calls"] if c[0] == prim], axis=0)
                                for r in results if any(c[0] == prim for c in r["calls"])])
        per_call[prim] = {
            "calls": int(len(a)),
            "dx_mm": {"mean": round(float(a[:, 0].mean()), 2), "std": round(float(a[:, 0].std()), 2)},
            "dy_mm": {"mean": round(float(a[:, 1].mean()), 2), "std": round(float(a[:, 1].std()), 2)},
            "yaw_deg": {"mean": round(float(a[:, 2].mean()), 3), "std": round(float(a[:, 2].std()), 3)},
            "between_trials_std": {"dx_mm": round(float(trial_means[:, 0].std()), 2),
                                   "yaw_deg": round(float(trial_means[:, 2].std()), 3)},
        }
    return {
        "n": len(results),
        "seed": seed,
        "success_rate": outcomes["reached_goal"] / len(results),
        "outcomes": outcomes,
        "end_point": ellipse90(ends),
        "end_error_cm": {"mean": round(float(np.mean([r["end_error_cm"] for r in results])), 2),
                         "max": round(float(np.max([r["end_error_cm"] for r in results])), 2)},
        "per_call": per_call,
        "faults": {k: sum(r["faults"].get(k, 0) > 0 for r in results) for k in metrics.FAULTS},
        "sim_s": round(sum(r["sim_s"] for r in results), 2),
        "wall_s_sum": round(sum(r["wall_s"] for r in results), 2),
        "trials": results,
    }


def _call_trial(args) -> dict:
    profile, primitive, n_calls, twin, seed_seq, fixed, robot_zero = args
    t, zero, _ = sample_trial(profile, twin, np.random.default_rng(seed_seq), fixed)
    zero = zero if robot_zero is None else robot_zero
    cmd = python_commands(profile, [{"primitive": primitive, "count": n_calls}])
    tr = simulate(profile, t, cmd, zero_deg=zero)
    m = metrics.per_call(tr, cmd.calls)
    return {"calls": [(c.dx_mm, c.dy_mm, c.yaw_deg) for c in m], "fell": tr.fell_at is not None,
            "sim_s": tr.sim_s, "wall_s": tr.wall_s}


def call_trials(profile: RobotProfile, primitive: str, n_calls: int = 3, n: int = 30, seed: int = 0, *,
                overrides: dict | None = None, jobs: int = 1, fixed=(), zero_deg=None) -> dict:
    """Per-call figures of one gait over n randomised robots (drawn as run_trials draws them; same seed, same
    robots), on open floor: n_calls calls each, the first dropped (it starts from the settled stand). Returns
    dx_mm, dy_mm, yaw_deg as mean and std over every kept call, the spread of the robots' means, and falls.
    `zero_deg` as run_trials'."""
    twin = twin_of(profile, overrides)
    zero = _zero(zero_deg)
    tasks = [(profile, primitive, n_calls, twin, s, tuple(fixed), zero)
             for s in np.random.SeedSequence(seed).spawn(n)]
    if jobs > 1 and n > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(min(jobs, n)) as pool:
            results = list(pool.imap(_call_trial, tasks))
    else:
        results = [_call_trial(t) for t in tasks]
    keep = [np.array(r["calls"][1:] if n_calls > 1 else r["calls"]).reshape(-1, 3) for r in results]
    a = np.vstack(keep)
    means = np.array([k.mean(axis=0) for k in keep if len(k)])
    out = {"primitive": primitive, "n": n, "seed": seed, "calls": int(len(a)),
           "falls": int(sum(r["fell"] for r in results)),
           "sim_s": round(sum(r["sim_s"] for r in results), 2), "wall_s_sum": round(sum(r["wall_s"] for r in results), 2)}
    for i, k in enumerate(("dx_mm", "dy_mm", "yaw_deg")):
        out[k] = {"mean": round(float(a[:, i].mean()), 3), "std": round(float(a[:, i].std()), 3),
                  "between_robots_std": round(float(means[:, i].std()), 3) if len(means) else None}
    return out


# ---------------------------------------------------------------------------------------------------------
# Numerics

def check_dt(profile: RobotProfile, overrides: dict | None = None, n_calls: int = 3,
             primitives=("forward", "turn_left")) -> dict:
    """Halve the time step: how much per-call forward displacement and yaw change (relative, of the mean of the
    last n_calls - 1 calls, the first one starting from the settled stand), per primitive."""
    twin = twin_of(profile, overrides)
    half = dataclasses.replace(twin, timestep_ms=twin.timestep_ms / 2)
    out = {"timestep_ms": twin.timestep_ms, "half_ms": half.timestep_ms, "primitives": {}}
    for prim in primitives:
        a = simulate_calls(profile, prim, n_calls, overrides)
        b = simulate_calls(profile, prim, n_calls, {**(overrides or {}), "timestep_ms": half.timestep_ms})
        sl = slice(1, None) if n_calls > 1 else slice(None)
        key = "dx_mm" if prim in ("forward", "reverse") else "yaw_deg"
        va, vb = float(getattr(a, key)[sl].mean()), float(getattr(b, key)[sl].mean())
        out["primitives"][prim] = {
            "figure": key, "at_dt": round(va, 3), "at_half_dt": round(vb, 3),
            "relative_change": round(abs(va - vb) / max(abs(vb), 1e-9), 4),
            "dx_mm": [round(float(a.dx_mm[sl].mean()), 2), round(float(b.dx_mm[sl].mean()), 2)],
            "yaw_deg": [round(float(a.yaw_deg[sl].mean()), 3), round(float(b.yaw_deg[sl].mean()), 3)],
            "fell": [a.fell, b.fell],
        }
    out["converged"] = all(p["relative_change"] < 0.10 for p in out["primitives"].values())
    return out

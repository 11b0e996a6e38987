"""The paper's Fig. 6 predicted, held out from the fit: success rate per forward multiplier (5-10) on the paper's
route and 45.5 cm cells, over randomised trials of the (fitted) twin.

What varies from trial to trial (`vary`):
- "start" (the paper's experiment: one robot, 30 runs): the robot is the calibrated one, the fitted twin; each
  run it is put down by hand, with the `[twin]` start position and heading sigmas;
- "robot": every trial is another robot built from the same parts: `sample_trial` draws every physical
  `[twin]` value from its plausible range, the servo zero errors (`servo_zero_sigma_deg`) and the start.
The twin walks a few calls of each gait of the trial's robot (`simulate_calls`), and the plan of each
multiplier is composed from those per-call motions (forward, left, heading change of each call, in the heading
frame at its start) from the offset start: the trial reaches the goal when the body centre ends in the goal
cell and never stands on an obstacle or off the grid after a call. One robot serves every multiplier. Composing calls instead of
simulating the whole route costs 3 short simulations per trial instead of six routes of 4-7 minutes; what it
leaves out is call-to-call interaction and contact with the obstacle blocks (the whole-route runner,
`gridwalk twin --trials`, checks a plan that way).

Two predictions from the same trials:
- `twin`: the per-call motions as the twin simulates them;
- `measured`: the measured per-call figures (the calibration) with the twin's trial-to-trial spread: a trial's
  forward travel and turn yaw are the measured ones times the trial's ratio to the twin's own nominal figure,
  its sideways drift and forward-call yaw the measured drift plus the trial's deviation from nominal.
"""

from __future__ import annotations

import math

import numpy as np

from gridwalk.calibrate.trials import clopper_pearson
from gridwalk.calibrate.twinfit import call_motions
from gridwalk.errors import UserError

MULTIPLIERS = tuple(range(5, 11))


def measured_moves(trial: dict, nominal: dict, measured) -> dict:
    """The measured per-call figures with a trial's relative spread (see the module's docstring)."""
    f_t, f_n = trial["forward"], nominal["forward"]
    out = {"forward": (measured.forward_mm_per_call * f_t[0] / f_n[0],
                       measured.lateral_mm_per_call + (f_t[1] - f_n[1]), f_t[2] - f_n[2]),
           "stand": (0.0, 0.0, 0.0)}
    for prim, meas, sign in (("turn_left", measured.turn_left_deg_per_call, 1.0),
                             ("turn_right", measured.turn_right_deg_per_call, -1.0)):
        t, n = trial[prim], nominal[prim]
        out[prim] = (t[0] - n[0], t[1] - n[1], sign * meas * t[2] / n[2])
    return out


def walk(rows, start, goal, steps, moves, heading, cell_mm, offset) -> dict:
    """Compose a plan from per-call motions, from the start cell's centre plus offset (x mm right, y mm up,
    deg); the outcome like the twin's (the first of hit_obstacle, left_grid, else reached_goal or missed_goal)
    and the end point's distance from the goal's centre (the walk goes on through what it hit, as a sketch)."""
    from gridwalk.motion import dead_reckon

    poses = dead_reckon(steps, moves, heading, every_call=True)
    ox, oy, oyaw = offset
    c, s = math.cos(math.radians(oyaw)), math.sin(math.radians(oyaw))
    (r0, c0), (rg, cg) = start, goal
    n_rows, n_cols = len(rows), len(rows[0])
    outcome = None
    x = y = 0.0
    for (px, py, _) in poses:
        x, y = ox + px * c - py * s, oy + px * s + py * c  # the start's heading error turns the whole walk
        col, row = c0 + math.floor(x / cell_mm + 0.5), r0 - math.floor(y / cell_mm + 0.5)
        if outcome is None and not (0 <= row < n_rows and 0 <= col < n_cols):
            outcome = "left_grid"
        elif outcome is None and rows[row][col] == "H":
            outcome = "hit_obstacle"
    if outcome is None:
        col, row = c0 + math.floor(x / cell_mm + 0.5), r0 - math.floor(y / cell_mm + 0.5)
        outcome = "reached_goal" if (row, col) == (rg, cg) else "missed_goal"
    err = math.hypot(x - (cg - c0) * cell_mm, y + (rg - r0) * cell_mm) / 10.0
    return {"outcome": outcome, "end_error_cm": round(err, 2)}


def _start(twin, rng) -> tuple:
    return (float(rng.normal(0, twin.start_position_sigma_mm)), float(rng.normal(0, twin.start_position_sigma_mm)),
            float(rng.normal(0, twin.start_heading_sigma_deg)))


def _trial(args) -> dict:
    profile, twin, seq, calls, fixed = args
    from gridwalk.sim.trials import sample_trial

    rng = np.random.default_rng(seq)
    t, zero, off = sample_trial(profile, twin, rng, fixed)
    base = twin.as_dict()
    overrides = {k: v for k, v in t.as_dict().items() if v != base[k]}
    moves, fell = call_motions(profile, overrides, calls, zero)
    return {"moves": moves, "fell": fell, "offset": off}


VARY = ("start", "robot")


def predict(profile, trials: int = 20, seed: int = 0, multipliers=MULTIPLIERS, mode: str = "paper",
            heading: str = "Down", calls: int = 3, jobs: int = 1, vary: str = "start", progress=None) -> dict:
    """Fig. 6 by the twin: per multiplier, successes of `trials` randomised robots (seeded)."""
    from gridwalk.grid import make_grid, read_map
    from gridwalk.motion import plan_motion
    from gridwalk.calibrate.fit import PAPER_ROUTE
    from gridwalk.sim.trials import twin_of

    if not isinstance(trials, int) or trials < 1:
        raise UserError(f"--fig6-trials: {trials!r} is not a whole number >= 1")
    grid = make_grid(read_map("4x4"), source="the paper's 4x4 map")
    rows, start, goal = grid.rows, grid.start, grid.goal
    twin = twin_of(profile)
    nominal, nominal_fell = call_motions(profile, None, calls)
    if nominal_fell:
        raise UserError("the twin falls with the profile's own [twin] values: nothing to predict from")
    if vary not in VARY:
        raise UserError(f"--fig6-vary: {vary!r} is not one of {', '.join(VARY)}")
    seqs = np.random.SeedSequence(seed).spawn(trials)
    tasks = [(profile, twin, s, calls, ()) for s in seqs]
    results = []
    if vary == "start":  # one robot: its motions are the same every run, only where it is put down varies
        results = [{"moves": nominal, "fell": False, "offset": _start(twin, np.random.default_rng(s))} for s in seqs]
        tasks = []
    if jobs > 1 and len(tasks) > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(min(jobs, trials)) as pool:
            for r in pool.imap(_trial, tasks):
                results.append(r)
                if progress:
                    progress(len(results), trials)
    elif tasks:
        for t in tasks:
            results.append(_trial(t))
            if progress:
                progress(len(results), trials)
    cell = profile.cell_size_mm
    turn_calls = tuple(profile.turn_calls_per_90)
    per_m = []
    for m in multipliers:
        steps = plan_motion(list(PAPER_ROUTE), forward_multiplier=m, turn_calls=turn_calls, mode=mode,
                            heading=heading)
        row = {"multiplier": m}
        for model in ("twin", "measured"):
            if model == "measured" and profile.measured is None:
                continue
            outs = []
            for r in results:
                mv = r["moves"] if model == "twin" else measured_moves(r["moves"], nominal, profile.measured)
                if r["fell"]:
                    outs.append({"outcome": "fell", "end_error_cm": None})
                else:
                    outs.append(walk(rows, start, goal, steps, mv, heading, cell, r["offset"]))
            k = sum(o["outcome"] == "reached_goal" for o in outs)
            lo, hi = clopper_pearson(k, len(outs))
            errs = [o["end_error_cm"] for o in outs if o["end_error_cm"] is not None]
            row[model] = {"reached": k, "trials": len(outs), "rate": k / len(outs), "interval": [lo, hi],
                          "outcomes": {o: sum(x["outcome"] == o for x in outs) for o in
                                       ("reached_goal", "missed_goal", "hit_obstacle", "left_grid", "fell")},
                          "median_end_error_cm": float(np.median(errs)) if errs else None}
        per_m.append(row)
    return {"trials": trials, "seed": seed, "vary": vary, "calls_per_gait": calls, "mode": mode, "cell_mm": cell,
            "turn_calls_per_90": list(turn_calls), "nominal_moves": nominal, "multipliers": per_m,
            "paper": {"9": "reached in all 5 runs (the paper: 5 runs per multiplier 5-10; only 9 always reached)"}}


def describe(pred: dict) -> list[str]:
    models = [m for m in ("twin", "measured") if m in pred["multipliers"][0]]
    pct = lambda x: f"{100 * x:.0f}%"  # noqa: E731
    what = "runs of the calibrated robot" if pred["vary"] == "start" else "randomised robots"
    lines = [f"Fig. 6 predicted ({pred['trials']} {what}, {pred['mode']} motion, "
             f"{pred['cell_mm'] / 10:g} cm cells):",
             "multiplier  " + "  ".join(f"{m + ' model':<26}" for m in models) + "  paper"]
    for row in pred["multipliers"]:
        cells = []
        for m in models:
            r = row[m]
            lo, hi = r["interval"]
            cells.append(f"{r['reached']:>3}/{r['trials']:<3} {pct(r['rate']):>4} [{pct(lo)}, {pct(hi)}]".ljust(26))
        paper = "5/5 reached" if row["multiplier"] == 9 else "fewer than 5/5"
        lines.append(f"{row['multiplier']:>10}  " + "  ".join(cells) + f"  {paper}")
    return lines


def plot(pred: dict, path) -> None:
    """Bar chart PNG: success rate per multiplier with exact 95 % intervals, each model, and the paper's 9 (the
    report's figure, gridwalk.report.figures.fig6_prediction; `gridwalk report` draws the same from fig6.json)."""
    from pathlib import Path

    from gridwalk.report.figures import fig6_prediction

    Path(path).write_bytes(fig6_prediction(pred).png())

"""A gait set on the paper route in the fitted twin (issue 14, part 6). Not a test: `make bench` or
`.venv/bin/python bench/bench_fast.py [--gait-set fast] [--trials 100] [--seed 0] [--jobs 2]`.

1. the fitted twin: the shipped profile's [twin] with the values `gridwalk calibrate twin` fits to the paper's
   figures (`calibrate fit --forward-cm 50 --forward-calls 10 --left-deg 100 --left-calls 10 --right-deg 95
   --right-calls 10 --gait-set paper`, then `calibrate twin`), made in a temporary folder unless `--fitted P3`;
2. the gait set's per-call figures in that twin (`simulate_calls`, nominal robot; `call_trials`, randomised
   robots) and the counts they give, by `calibrate.fit` as a measured run would: forward calls per cell and turn
   calls per 90 deg each way;
3. the paper route (`gridwalk.run("4x4")`) planned with those counts: robot time in heading and paper mode;
4. `run_trials` of the heading plan: success rate, outcomes, falls and faults, end-point error. The fitted
   parameters stay at their fitted values in every trial (they are what the calibration measured); everything
   else physical is drawn from its range, with servo zero errors and the start placement (`--vary-fitted` draws
   the fitted ones too).
`--json OUT` writes every figure. The figures in docs/benchmarks.md ("Fast gait") come from this script.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

PRIMS = ("forward", "turn_left", "turn_right")
FIT_ARGS = ["--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100", "--left-calls", "10",
            "--right-deg", "95", "--right-calls", "10", "--gait-set", "paper"]


def _quiet(argv: list[str]) -> None:
    from gridwalk.cli import main

    with open(os.devnull, "w") as null:
        old, sys.stdout = sys.stdout, null
        try:
            rc = main(argv)
        finally:
            sys.stdout = old
    if rc != 0:
        raise SystemExit(f"gridwalk {' '.join(argv)} failed ({rc})")


def fitted_overrides(profile, fitted: str | None = None) -> dict:
    """The [twin] values of the fitted profile that differ from `profile`'s (made afresh unless given)."""
    with tempfile.TemporaryDirectory() as tmp:
        if fitted is None:
            p2, fitted = f"{tmp}/p2.toml", f"{tmp}/p3.toml"
            _quiet(["calibrate", "fit", *FIT_ARGS, "--date", "2026-12-15", "--out", p2])
            _quiet(["calibrate", "twin", "--profile", p2, "--out", fitted, "--fig6-trials", "0",
                    "--date", "2026-12-15"])
        table = tomllib.loads(Path(fitted).read_text())["twin"]
    base = profile.twin.as_dict()
    values = {k: (v["value"] if isinstance(v, dict) else v) for k, v in table.items()}
    return {k: v for k, v in values.items() if k in base and v != base[k]}


def per_call(profile, overrides: dict, calls: int = 4) -> dict:
    """Nominal robot: per-call (dx mm, dy mm, yaw deg) of each gait, mean of the calls after the first."""
    from gridwalk.sim.trials import simulate_calls

    out = {}
    for prim in PRIMS:
        r = simulate_calls(profile, prim, calls, overrides)
        sl = slice(1, None)
        out[prim] = {"dx_mm": float(r.dx_mm[sl].mean()), "dy_mm": float(r.dy_mm[sl].mean()),
                     "yaw_deg": float(r.yaw_deg[sl].mean()), "fell": r.fell,
                     "faults": {k: v["count"] for k, v in r.faults.items() if v["count"]}}
    return out


def swing_clearance(profile, overrides: dict, prim: str = "forward", calls: int = 2) -> dict:
    """Nominal robot, `calls` calls: the swinging foot's lowest point above the floor (mm) during each "move"
    sub-move (lift done, lower not begun), and the ticks it touched the floor there (drag)."""
    import numpy as np

    from gridwalk.robot import gait
    from gridwalk.robot.gaits import LF, LR, RF, RR
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import twin_of

    legs = {"LF": LF, "LR": LR, "RF": RF, "RR": RR}
    g = gait(profile, prim)
    cmd = python_commands(profile, [{"primitive": prim, "count": calls}])
    tr = simulate(profile, twin_of(profile, overrides), cmd)
    t_ms = tr.t_s * 1000.0
    edges = np.concatenate([[0], np.cumsum(g.ms)])
    low, touched = np.inf, 0
    for c in range(calls):
        for i, lab in enumerate(g.labels):
            word, _, leg = lab.partition(" ")
            if word != "move" or leg not in legs:
                continue
            a, b = np.searchsorted(t_ms, c * g.duration_ms + edges[i: i + 2])
            low = min(low, float(tr.clearance[a:b, legs[leg]].min()) * 1000.0)
            touched += int(tr.foot_contact[a:b, legs[leg]].sum())
    return {"min_clearance_mm": round(low, 2), "drag_ticks": touched}


def counts(pc: dict, cell_mm: float, n: int = 10):
    """The counts a measured run with these per-call figures gives (calibrate.fit, n calls of each)."""
    from gridwalk.calibrate.fit import Measurements, fit

    f, left, right = pc["forward"], pc["turn_left"], pc["turn_right"]
    m = Measurements(forward_cm=f["dx_mm"] * n / 10, forward_calls=n, left_deg=left["yaw_deg"] * n, left_calls=n,
                     right_deg=-right["yaw_deg"] * n, right_calls=n, lateral_cm=f["dy_mm"] * n / 10)
    return fit(m, cell_mm)


def paper_route() -> tuple[list[str], tuple[str, ...], str]:
    import gridwalk

    run = gridwalk.run("4x4", seed=0)
    return run.actions, tuple(run.grid.rows), run.config.heading


def plans(profile, actions, heading, multiplier: int, turns: tuple[int, int]) -> dict:
    from gridwalk.grid import ACTIONS
    from gridwalk.motion import plan_motion
    from gridwalk.robot import plan_duration_s

    ids = [ACTIONS.index(a) for a in actions]
    out = {}
    for mode in ("heading", "paper"):
        steps = plan_motion(ids, forward_multiplier=multiplier, turn_calls=turns, mode=mode, heading=heading)
        out[mode] = {"steps": [s.as_dict() for s in steps], "calls": sum(s.count for s in steps),
                     "robot_s": plan_duration_s(profile, steps)}
    return out


VARY = ("robot", "start")


def trial_setup(profile, overrides: dict, vary: str = "robot", vary_fitted: bool = False) -> tuple[dict, tuple]:
    """(overrides, fixed names) of the trials. "robot": every trial another robot built from the same parts
    (physical [twin] values drawn from their ranges, servo zero errors, start placement), the fitted values kept
    unless `vary_fitted`; "start": the fitted robot itself, zero errors 0, put down by hand each run (start
    position and heading sigmas only): the paper's experiment, one robot, many runs."""
    from gridwalk.robot.twin import TWIN_FIELDS

    physical = tuple(k for k, (kind, *_r) in TWIN_FIELDS.items() if kind == "physical")
    if vary == "start":
        return {**overrides, "servo_zero_sigma_deg": 0.0}, physical
    return overrides, () if vary_fitted else tuple(k for k in overrides if k in physical)


def evaluate(profile, overrides: dict, *, trials: int = 100, seed: int = 0, jobs: int = 2, robots: int = 0,
             vary: str = "robot", vary_fitted: bool = False, progress=None) -> dict:
    """Every figure of a gait set (the profile's selected one) in the twin with `overrides`."""
    from gridwalk.robot import gait_duration_s
    from gridwalk.robot.stability import gait_stability
    from gridwalk.sim.trials import call_trials, run_trials

    pc = per_call(profile, overrides)
    f = counts(pc, profile.cell_size_mm)
    actions, rows, heading = paper_route()
    pl = plans(profile, actions, heading, f.multiplier, f.turn_calls)
    res = {
        "gait_set": profile.gait_set,
        "overrides": overrides,
        "call_s": {p: gait_duration_s(profile, p) for p in PRIMS},
        "margin_mm": {p: round(gait_stability(profile, p).tick_margin_mm, 2) for p in PRIMS},
        "per_call": pc,
        "swing": {p: swing_clearance(profile, overrides, p) for p in PRIMS},
        "calls_per_cell": f.calls_per_cell, "forward_multiplier": f.multiplier,
        "calls_per_90": list(f.calls_per_90), "turn_calls_per_90": list(f.turn_calls),
        "dead_reckoned_end_cm": f.plan["fixed"]["cm"],
        "plans": pl,
    }
    t_over, fixed = trial_setup(profile, overrides, vary, vary_fitted)
    if robots:
        res["robots"] = {p: call_trials(profile, p, 3, robots, seed, overrides=t_over, jobs=jobs, fixed=fixed)
                         for p in PRIMS}
    if trials:
        t0 = time.perf_counter()
        tr = run_trials(profile, pl["heading"]["steps"], rows, heading, n=trials, seed=seed, overrides=t_over,
                        jobs=jobs, fixed=fixed, progress=progress)
        res["trials"] = {k: v for k, v in tr.items() if k != "trials"}
        res["trials"]["wall_s"] = round(time.perf_counter() - t0, 1)
        res["trials"]["vary"] = vary
        res["trials"]["fixed"] = sorted(fixed)
        res["trials"]["falls"] = tr["outcomes"].get("fell", 0)
    return res


def describe(r: dict) -> list[str]:
    pc = r["per_call"]
    lines = [f"gait set {r['gait_set']!r} in the twin with {r['overrides']}"]
    if "trials" in r:
        lines[0] += f"; trials: vary {r['trials']['vary']}"
    for p in PRIMS:
        c = pc[p]
        lines.append(f"  {p:10s} {r['call_s'][p]:5.2f} s  dx {c['dx_mm']:+7.2f} mm  dy {c['dy_mm']:+6.2f} mm  "
                     f"yaw {c['yaw_deg']:+6.2f} deg  margin {r['margin_mm'][p]:5.1f} mm  fell {c['fell']}  "
                     f"faults {c['faults'] or 'none'}")
    lines.append("  swing foot during its move sub-moves (nominal robot): " + ", ".join(
        f"{p} lowest {c['min_clearance_mm']:.1f} mm above the floor, {c['drag_ticks']} ticks touching"
        for p, c in r["swing"].items()))
    for p, c in r.get("robots", {}).items():
        lines.append(f"  {p:10s} over {c['n']} robots: dx {c['dx_mm']['mean']:+.1f} +- {c['dx_mm']['std']:.1f} mm, "
                     f"yaw {c['yaw_deg']['mean']:+.2f} +- {c['yaw_deg']['std']:.2f} deg, falls {c['falls']}")
    lines.append(f"  counts: {r['calls_per_cell']:.3f} calls per cell -> multiplier {r['forward_multiplier']}; "
                 f"{r['calls_per_90'][0]:.2f} / {r['calls_per_90'][1]:.2f} calls per 90 deg -> "
                 f"{r['turn_calls_per_90'][0]} left / {r['turn_calls_per_90'][1]} right; dead-reckoned end "
                 f"{r['dead_reckoned_end_cm']:.1f} cm from the goal")
    for mode, p in r["plans"].items():
        lines.append(f"  paper route, {mode} mode: {p['calls']} calls, {p['robot_s']:.1f} s of robot time")
    if "trials" in r:
        t = r["trials"]
        held = "every physical value" if t["vary"] == "start" else (", ".join(t["fixed"]) or "none")
        lines.append(f"  {t['n']} trials (seed {t['seed']}, vary {t['vary']}, held: {held}): success "
                     f"{100 * t['success_rate']:.0f} %, outcomes {t['outcomes']}, end error "
                     f"{t['end_error_cm']['mean']:.1f} cm mean / {t['end_error_cm']['max']:.1f} max, faults "
                     f"(trials with any) {t['faults']}, {t['wall_s']:.0f} s wall")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gait-set", action="append", help="gait set(s) to evaluate (default: fast)")
    ap.add_argument("--profile", default=None, help="robot profile (default: the shipped one)")
    ap.add_argument("--fitted", default=None, help="a fitted profile (calibrate twin --out) to take [twin] from")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--robots", type=int, default=20, help="randomised robots for the per-call spread (0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vary", choices=VARY, action="append",
                    help="what differs between trials: robot (default; other robots of the same parts) and/or start")
    ap.add_argument("--zero-sigma", type=float, default=None,
                    help="servo zero error sigma (deg) of the trials instead of [twin]'s (a trimmed robot: about 1)")
    ap.add_argument("--vary-fitted", action="store_true", help="draw the fitted [twin] values from their ranges too")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args()

    from gridwalk.robot import load_profile

    base = load_profile(args.profile)
    overrides = fitted_overrides(base, args.fitted)
    if args.zero_sigma is not None:
        overrides["servo_zero_sigma_deg"] = args.zero_sigma
    out = []
    for name in args.gait_set or ["fast"]:
        for vary in args.vary or ["robot"]:
            r = evaluate(base.with_gait_set(name), overrides, trials=args.trials, seed=args.seed, jobs=args.jobs,
                         robots=args.robots, vary=vary, vary_fitted=args.vary_fitted)
            print("\n".join(describe(r)), flush=True)
            out.append(r)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

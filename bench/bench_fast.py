"""A gait set on the paper route in the fitted twin (issue 14, part 6). Not a test:
`.venv/bin/python bench/bench_fast.py [--gait-set fast] [--calibrated [--rounds R] | --vary run|start|robot]
[--robot-seed N-M] [--trials 100] [--seed 1]`.

1. the fitted twin: the shipped profile's [twin] with the values `gridwalk calibrate twin` fits to the paper's
   figures (`calibrate fit --forward-cm 50 --forward-calls 10 --left-deg 100 --left-calls 10 --right-deg 95
   --right-calls 10 --gait-set paper`, then `calibrate twin`), made in a temporary folder unless `--fitted P3`;
2. the gait set's per-call figures in that twin (`simulate_calls`, nominal robot; `call_trials`, randomised)
   and the counts they give, by `calibrate.fit` as a measured run would: forward calls per cell and turn calls
   per 90 deg each way; the swing foot's clearance;
3. the paper route (`gridwalk.run("4x4")`) planned with those counts: robot time in heading and paper mode;
4. `run_trials` of the heading plan: success rate, outcomes, falls and faults, end-point error, with what
   differs between trials chosen by `--vary` (see `trial_setup`): `run` (one trimmed fitted robot walked
   many times with the nominal twin's counts), `start`, or `robot` (other robots built from the same parts);
5. `--calibrated` (the headline as a user gets it, `calibrated`): each trimmed robot on its own floor calibrated in
   the twin (`calibration_rounds`: counts and forward yaw correction, at most `--rounds` runs as README's
   "Calibrating" says), then the route walked with its own plan; the walked yaw per call after each run.
`--json OUT` writes every figure. The figures in docs/benchmarks.md ("The fast gait set") come from this script.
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
    sub-move (lift done, lower not begun), and the records it touched the floor there (drag): the twin's
    `foot_drags_in_swing` fault (gridwalk.sim.metrics.swing_drags)."""
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import twin_of

    cmd = python_commands(profile, [{"primitive": prim, "count": calls}])
    tr = simulate(profile, twin_of(profile, overrides), cmd)
    drag = metrics.swing_drags(tr, metrics.schedule(profile, cmd.calls))
    return {"min_clearance_mm": drag["min_clearance_mm"], "drag_ticks": drag["records"]}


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


VARY = ("run", "robot", "start")
PER_RUN = ("friction",)  # the floor under each run; the robot's build stays


def residual_zero(sigma_deg: float, robot_seed: int):
    """A trimmed robot's residual servo zero errors (deg, 12): what is left after `gridwalk robot trim`, drawn
    ONCE from N(0, sigma) with `robot_seed`, the same in every run of that robot."""
    import numpy as np

    return np.random.default_rng([robot_seed, 14]).normal(0.0, sigma_deg, 12)


def trial_setup(profile, overrides: dict, vary: str = "run", vary_fitted: bool = False, trim_sigma: float = 1.0,
                robot_seed: int = 0) -> tuple:
    """(profile, overrides, fixed names, residual zero errors) of the trials.
    "run": ONE robot, the fitted twin, trimmed (residual zero errors drawn once), walked many
    times: each run is put down by hand (start position and heading sigmas) on a floor whose friction is drawn
    from its range; every other physical value stays the fitted twin's.
    "start": the same without zero errors or friction: only the start placement varies.
    "robot": every trial another robot built from the same parts (physical [twin] values drawn from their
    ranges, servo zero errors N(0, servo_zero_sigma_deg) per trial, start placement), the fitted values held
    unless `vary_fitted`."""
    from gridwalk.robot.twin import TWIN_FIELDS

    physical = tuple(k for k, (kind, *_r) in TWIN_FIELDS.items() if kind == "physical")
    if vary == "start":
        return profile, {**overrides, "servo_zero_sigma_deg": 0.0}, physical, None
    if vary == "run":
        z = residual_zero(trim_sigma, robot_seed)
        return profile, overrides, tuple(k for k in physical if k not in PER_RUN), z
    return profile, overrides, () if vary_fitted else tuple(k for k in overrides if k in physical), None


def evaluate(profile, overrides: dict, *, trials: int = 100, seed: int = 0, jobs: int = 2, robots: int = 0,
             vary: str = "run", vary_fitted: bool = False, trim_sigma: float = 1.0, robot_seed: int = 0,
             progress=None) -> dict:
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
    robot, t_over, fixed, zero = trial_setup(profile, overrides, vary, vary_fitted, trim_sigma, robot_seed)
    if robots:
        res["robots"] = {p: call_trials(robot, p, 3, robots, seed, overrides=t_over, jobs=jobs, fixed=fixed,
                                        zero_deg=zero) for p in PRIMS}
    if trials:
        t0 = time.perf_counter()
        tr = run_trials(robot, pl["heading"]["steps"], rows, heading, n=trials, seed=seed, overrides=t_over,
                        jobs=jobs, fixed=fixed, progress=progress, zero_deg=zero)
        res["trials"] = {k: v for k, v in tr.items() if k != "trials"}
        res["trials"]["wall_s"] = round(time.perf_counter() - t0, 1)
        res["trials"]["vary"] = vary
        if zero is not None:
            res["trials"]["robot"] = {"trim_sigma_deg": trim_sigma, "robot_seed": robot_seed,
                                      "zero_deg": [round(float(v), 3) for v in zero]}
        res["trials"]["fixed"] = sorted(fixed)
        res["trials"]["falls"] = tr["outcomes"].get("fell", 0)
    return res


def walked_yaw(profile, overrides: dict, zero, calls: int = 4) -> float:
    """Yaw per forward call (deg, mean of calls 2..) of one twin robot walking `profile`."""
    from gridwalk.sim.trials import simulate_calls

    return float(simulate_calls(profile, "forward", calls, overrides, zero_deg=zero).yaw_deg[1:].mean())


def calibrated(profile, overrides: dict, *, robots=range(5), trials: int = 100, seed: int = 1, jobs: int = 2,
               trim_sigma: float = 1.0, rounds: int = 1, fitted_robot: bool = False, progress=None) -> list[dict]:
    """What a user does, per drawn robot: the robot is trimmed (residual zero errors N(0, trim_sigma), drawn once)
    and stands on its floor (friction drawn once from its range); its calibration run is walked in the twin and
    fitted by `calibrate fit`'s code (`calibration_rounds`: counts and the forward yaw correction; at most `rounds`
    runs, each further one walked with the previous fit's profile and fitted with the runs it records); the paper
    route is planned with that calibrated profile as `gridwalk run` would (error-diffused counts from its
    measured per-call figures, heading mode) and walked `trials` times, only the start placement varying.
    `fitted_robot`: instead, the fitted twin itself (no zero errors) calibrated on its own floor (the [twin]
    friction), then walked with the start placement and the floor's friction drawn per run (`robots` ignored)."""
    import numpy as np

    from gridwalk.calibrate.twin_robot import calibration_rounds
    from gridwalk.grid import ACTIONS
    from gridwalk.motion import plan_motion
    from gridwalk.pipeline import per_call_figures
    from gridwalk.robot import plan_duration_s
    from gridwalk.robot.twin import TWIN_FIELDS, ranges
    from gridwalk.sim.trials import run_trials

    physical = tuple(k for k, (kind, *_r) in TWIN_FIELDS.items() if kind == "physical")
    lo, hi = ranges(profile)["friction"]
    actions, rows, heading = paper_route()
    ids = [ACTIONS.index(a) for a in actions]
    out = []
    held = physical
    if fitted_robot:
        robots, held = ["fitted"], tuple(k for k in physical if k not in PER_RUN)
    for k in robots:
        if fitted_robot:
            zero, mu = np.zeros(12), float(overrides.get("friction", profile.twin.friction))
        else:
            zero = residual_zero(trim_sigma, k)
            mu = float(np.random.default_rng([k, 15]).uniform(lo, hi))
        over = {**overrides, "friction": mu}
        t0 = time.perf_counter()
        history = [{"round": 0, "correction_deg": profile.gait.forward_yaw_correction_deg or 0.0,
                    "walked_yaw_deg_per_call": walked_yaw(profile, over, zero)}]
        for i, (cal, f) in enumerate(calibration_rounds(profile, zero, over, rounds=rounds), 1):
            up = f.yaw_update
            history[-1]["measured_yaw_deg_per_call"] = f.yaw_per_call
            history.append({"round": i, "correction_deg": cal.gait.forward_yaw_correction_deg or 0.0,
                            "walked_yaw_deg_per_call": walked_yaw(cal, over, zero),
                            "gain": up.gain, "converged": up.converged, "best_of_runs": up.best})
        pc = per_call_figures(cal)
        steps = plan_motion(ids, forward_multiplier=cal.forward_multiplier, turn_calls=tuple(cal.turn_calls_per_90),
                            mode="heading", heading=heading, counts="diffused" if pc else "fixed", per_call=pc,
                            cell_mm=cal.cell_size_mm)
        tr = run_trials(cal, [s.as_dict() for s in steps], rows, heading, n=trials, seed=seed, overrides=over,
                        jobs=jobs, fixed=held, zero_deg=zero, progress=progress) if trials else {
            "n": 0, "outcomes": {"reached_goal": None}, "end_error_cm": None}
        out.append({"robot": k, "gait_set": profile.gait_set, "friction": round(mu, 3),
                    "zero_deg": [round(float(v), 3) for v in zero],
                    "forward_multiplier": cal.forward_multiplier, "turn_calls_per_90": list(cal.turn_calls_per_90),
                    "forward_yaw_correction_deg": cal.gait.forward_yaw_correction_deg,
                    "rounds": rounds, "runs": len(history) - 1, "yaw_rounds": history,
                    "turn_angles_deg": [cal.gait.turn_angle_deg, cal.gait.turn_angle_right_deg or cal.gait.turn_angle_deg],
                    "counts": [[s.primitive, s.count] for s in steps], "robot_s": plan_duration_s(cal, steps),
                    "n": tr["n"], "seed": seed, "reached": tr["outcomes"]["reached_goal"], "outcomes": tr["outcomes"],
                    "falls": tr["outcomes"].get("fell", 0), "end_error_cm": tr["end_error_cm"],
                    "wall_s": round(time.perf_counter() - t0, 1)})
    return out


def describe_calibrated(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows:
        c = r["forward_yaw_correction_deg"]
        if "yaw_rounds" in r:
            lines.append(f"  {r['gait_set']} robot {r['robot']}: walked yaw per forward call by run (correction): " +
                         ", ".join(f"{h['walked_yaw_deg_per_call']:+.2f} ({h['correction_deg']:+.2f})"
                                   for h in r["yaw_rounds"]) + f" after 0..{r['runs']} of at most {r['rounds']} runs")
        head = (f"  {r['gait_set']} robot {r['robot']} (friction {r['friction']:.2f}, worst zero error "
                f"{max(abs(v) for v in r['zero_deg']):.2f} deg): calibrated multiplier {r['forward_multiplier']}, "
                f"turns {r['turn_calls_per_90'][0]}/{r['turn_calls_per_90'][1]} at "
                f"{'/'.join(f'{a:g}' for a in r.get('turn_angles_deg', []))} deg, yaw correction "
                f"{0.0 if c is None else c:+.2f} deg/call, route {r['robot_s']:.1f} s")
        if not r["n"]:
            lines.append(head + f": no trials, {r['wall_s']:.0f} s wall")
            continue
        lines.append(head + f": reached {r['reached']} / {r['n']} (seed {r['seed']}), falls {r['falls']}, outcomes "
                     f"{r['outcomes']}, end error {r['end_error_cm']['mean']:.1f} / {r['end_error_cm']['max']:.1f} cm, "
                     f"{r['wall_s']:.0f} s wall")
    return lines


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
        held = {"start": "every physical value",
                "run": "every physical value but friction"}.get(t["vary"], ", ".join(t["fixed"]) or "none")
        if "robot" in t:
            rb = t["robot"]
            held += (f"; trimmed robot {rb['robot_seed']}: residual zero errors N(0, {rb['trim_sigma_deg']:g} deg) "
                     f"drawn once, worst {max(abs(v) for v in rb['zero_deg']):.2f} deg")
        lines.append(f"  {t['n']} trials (seed {t['seed']}, vary {t['vary']}, held: {held}): success "
                     f"{100 * t['success_rate']:.0f} %, outcomes {t['outcomes']}, end error "
                     f"{t['end_error_cm']['mean']:.1f} cm mean / {t['end_error_cm']['max']:.1f} max, faults "
                     f"(trials with any) {t['faults']}, {t['wall_s']:.0f} s wall")
    return lines


def _seeds(text: str) -> list[int]:
    """`--robot-seed` N or N-M (inclusive)."""
    lo, _, hi = text.partition("-")
    try:
        a, b = int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not N or N-M") from None
    if a < 0 or b < a:
        raise argparse.ArgumentTypeError(f"{text!r}: want 0 <= N <= M")
    return list(range(a, b + 1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gait-set", action="append", help="gait set(s) to evaluate (default: fast)")
    ap.add_argument("--profile", default=None, help="robot profile (default: the shipped one)")
    ap.add_argument("--fitted", default=None, help="a fitted profile (calibrate twin --out) to take [twin] from")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--robots", type=int, default=20, help="randomised robots for the per-call spread (0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--calibrated", action="store_true",
                    help="the headline as a user gets it: each trimmed robot (--robot-seed, default 0-4) calibrated "
                         "in the twin on its own floor, then --trials runs of the paper route varying the start only")
    ap.add_argument("--vary", choices=VARY, action="append",
                    help="what differs between trials: run (default: one trimmed fitted robot, start and floor per run), "
                         "start (the fitted robot without zero errors, start only), robot (other robots of the same parts)")
    ap.add_argument("--trim-sigma", type=float, default=1.0,
                    help="--vary run: residual zero error sigma after trimming (deg), drawn once (default 1)")
    ap.add_argument("--robot-seed", type=_seeds, action="append",
                    help="which trimmed robot(s): N or N-M, repeatable (--vary run: default 0; --calibrated: 0-4)")
    ap.add_argument("--fitted-robot", action="store_true",
                    help="--calibrated: the fitted twin itself (no zero errors) calibrated on its floor, then trials "
                         "varying the start placement and the floor's friction per run")
    ap.add_argument("--rounds", type=int, default=1,
                    help="--calibrated: calibration runs at most per robot, each further one walked with the previous "
                         "fit's profile and fitted with the runs it records (default 1); stops when a fit converges")
    ap.add_argument("--zero-sigma", type=float, default=None,
                    help="servo zero error sigma (deg) of the trials instead of [twin]'s (a trimmed robot: about 1)")
    ap.add_argument("--vary-fitted", action="store_true", help="draw the fitted [twin] values from their ranges too")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args()
    args.robot_seed = [k for ks in args.robot_seed for k in ks] if args.robot_seed else None
    if args.rounds < 1:
        ap.error("--rounds: want >= 1")

    from gridwalk.robot import load_profile

    base = load_profile(args.profile)
    overrides = fitted_overrides(base, args.fitted)
    if args.zero_sigma is not None:
        overrides["servo_zero_sigma_deg"] = args.zero_sigma
    out = []
    if args.calibrated:
        for name in args.gait_set or ["fast"]:
            rows = calibrated(base.with_gait_set(name), overrides, robots=args.robot_seed or range(5),
                              trials=args.trials, seed=args.seed, jobs=args.jobs, trim_sigma=args.trim_sigma,
                              rounds=args.rounds, fitted_robot=args.fitted_robot)
            print("\n".join(describe_calibrated(rows)), flush=True)
            out += rows
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
        return 0
    for name in args.gait_set or ["fast"]:
        for vary in args.vary or ["run"]:
            for robot_seed in (args.robot_seed or [0]) if vary == "run" else [0]:
                r = evaluate(base.with_gait_set(name), overrides, trials=args.trials, seed=args.seed,
                             jobs=args.jobs, robots=args.robots, vary=vary, vary_fitted=args.vary_fitted,
                             trim_sigma=args.trim_sigma, robot_seed=robot_seed)
                print("\n".join(describe(r)), flush=True)
                out.append(r)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

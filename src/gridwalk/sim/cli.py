"""`gridwalk twin RUN_DIR`: the run's plan walked by the MuJoCo twin, written to RUN_DIR/twin/.

RUN_DIR/twin/twin.json     outcome, per-call figures, faults, trials, model parameters, timings
RUN_DIR/twin/trajectory.png  grid, obstacles, planned route, simulated body path (and the trial end points)
RUN_DIR/twin/trajectory.csv  the body pose and the feet down at every servo tick of the nominal run
RUN_DIR/twin/video.gif     with --video: the nominal run rendered headless (MUJOCO_GL=egl)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from gridwalk.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser("twin", help="walk the run's plan in the MuJoCo twin; results in RUN_DIR/twin/")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--trials", type=_count(0), default=0,
                   help="randomised trials over the profile's [twin] ranges (default 0: the nominal run only)")
    p.add_argument("--seed", type=_count(0), default=0, help="seed of the trials (default 0)")
    p.add_argument("--jobs", type=_count(1), default=None, help="processes for the trials (default: CPUs)")
    p.add_argument("--firmware", action="store_true",
                   help="drive the twin with the real firmware's PCA9685 writes in simavr (runs `gridwalk "
                        "firmware sim` first if its trace is missing or stale)")
    p.add_argument("--video", action="store_true", help="also render RUN_DIR/twin/video.gif (needs EGL)")
    p.add_argument("--check-dt", action="store_true",
                   help="halve the time step and report how much per-call displacement and yaw change")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a [twin] value for this run (repeatable), e.g. --set friction=0.5")
    p.set_defaults(func=cmd_twin)


def _count(lo: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if not lo <= n <= 1_000_000:
            raise argparse.ArgumentTypeError(f"must be in {lo}..1000000, got {n}")
        return n
    return parse


def _overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise UserError(f"--set {item!r}: want NAME=VALUE")
        if name == "cone":
            out[name] = value
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise UserError(f"--set {item!r}: {value!r} is not a number") from None
    return out


def _read_run(run_path: str):
    """(run folder, profile, plan.json) with every consistency check a user can fail."""
    from gridwalk.firmware import load_run_profile
    from gridwalk.robot import gait_duration_s

    from gridwalk.runs import read_run_plan

    run, plan = read_run_plan(run_path, need=("map", "motion", "cells"))
    pj = run / "plan.json"
    if plan["map"] is None:
        raise UserError(f"{pj}: a plan without a map (a calibration run): the twin walks plans on their grid; "
                        f"use gridwalk.sim.trials.simulate_calls for per-call figures")
    from gridwalk.grid import make_grid

    make_grid(tuple(plan["map"]), source=str(pj))
    from gridwalk.motion import read_plan

    plan["motion"] = read_plan(plan["motion"], f"{pj}: motion")
    profile = load_run_profile(run)  # with the run's gait set
    if profile.twin is None:
        raise UserError(f"robot profile {profile.source}: has no [twin] table (the twin needs its masses, "
                        f"friction, servo and contact figures; copy them from the shipped profile)")
    # The plan's robot figures must be this profile's: a plan made for another robot walks differently.
    want = plan.get("gait_seconds", {})
    for prim, secs in want.items():
        if abs(gait_duration_s(profile, prim) - float(secs)) > 1e-6:
            raise UserError(f"{pj}: made for another robot profile ({prim} takes {secs} s there, "
                            f"{gait_duration_s(profile, prim)} s in {profile.source})")
    turns = plan.get("turn_calls_per_90")
    if turns and (turns.get("left"), turns.get("right")) != tuple(profile.turn_calls_per_90):
        raise UserError(f"{pj}: made for another robot profile (turn calls per 90 deg {turns}, the profile has "
                        f"{list(profile.turn_calls_per_90)})")
    return run, profile, plan


def _trace_commands(run: Path, run_path: str, profile, motion):
    from gridwalk import firmware as fw
    from gridwalk.sim.drivers import firmware_commands

    trace = run / "firmware" / "sim" / "trace.csv"
    elf = run / "firmware" / f"{fw.SKETCH}.elf"
    if not trace.is_file() or not elf.is_file() or elf.stat().st_mtime > trace.stat().st_mtime \
            or (run / "dataArray.h").stat().st_mtime > trace.stat().st_mtime:
        fw.sim(run_path, quiet=True)
    return firmware_commands(profile, motion, trace.parent)


def _progress(total: int):
    if not sys.stderr.isatty() or total < 1:
        return None, None
    from rich.console import Console
    from rich.progress import Progress

    bar = Progress(console=Console(stderr=True), transient=True)
    bar.start()
    task = bar.add_task("twin trials", total=total)
    return bar, (lambda done: bar.update(task, completed=done))


def _round(x, nd=3):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else round(float(x), nd)


def cmd_twin(args) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from gridwalk.robot.twin import ranges
    from gridwalk.runs import atomic_dir, check_out_dir
    from gridwalk.sim import metrics, render
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.model import MM, build_model
    from gridwalk.sim.runner import speed_limit_deg_s
    from gridwalk.sim.trials import check_dt, run_plan, run_trials, start_pose, twin_of

    t_wall = time.perf_counter()
    run, profile, plan = _read_run(args.run_dir)
    check_out_dir(run / "twin")  # a twin/ that gridwalk did not write is refused before any work
    overrides = _overrides(args.set)
    twin = twin_of(profile, overrides)
    if args.video:
        render.check_gl()  # before any work: without GL, nothing is simulated or written
    from gridwalk.sim import import_mujoco

    mujoco = import_mujoco()
    rows, motion, heading = tuple(plan["map"]), plan["motion"], plan.get("heading", "Down")
    py_cmd = python_commands(profile, motion)
    cmd = _trace_commands(run, args.run_dir, profile, motion) if args.firmware else py_cmd
    nominal = run_plan(profile, motion, rows, heading, twin=twin, commands=cmd)
    sim_s = nominal.trace.sim_s
    doc: dict = {"driver": cmd.source, "cell_cm": profile.cell_size_mm / 10}
    doc.update({k: nominal.outcome[k] for k in ("outcome", "reached_goal", "end_error_cm", "end_cell", "end_xy_mm",
                                                "goal_xy_mm", "events", "cells")})
    doc["per_call"] = metrics.call_stats(nominal.calls)
    doc["calls"] = [{"primitive": c.primitive, "step": c.step, "dx_mm": _round(c.dx_mm, 2),
                     "dy_mm": _round(c.dy_mm, 2), "yaw_deg": _round(c.yaw_deg, 3)} for c in nominal.calls]
    doc["faults"] = nominal.faults
    doc["ticks"] = nominal.ticks
    if args.firmware:
        ref = run_plan(profile, motion, rows, heading, twin=twin, commands=py_cmd)
        sim_s += ref.trace.sim_s
        hits = [e for e in (nominal.outcome["events"]["hit_obstacle"], ref.outcome["events"]["hit_obstacle"])
                if e is not None]
        doc["firmware_vs_python"] = {
            "whole_run": driver_agreement(nominal.trace, ref.trace),
            "before_obstacle_contact": driver_agreement(nominal.trace, ref.trace, min(hits, default=None)),
            "outcomes": [nominal.outcome["outcome"], ref.outcome["outcome"]],
            "per_call": [metrics.call_stats(nominal.calls), metrics.call_stats(ref.calls)]}
    doc["trials"] = None
    if args.trials:
        bar, tick = _progress(args.trials)
        try:
            trials = run_trials(profile, motion, rows, heading, args.trials, args.seed, overrides=overrides,
                                commands=cmd if args.firmware else None, jobs=args.jobs or os.cpu_count() or 1,
                                progress=tick)
        finally:
            if bar is not None:
                bar.stop()
        sim_s += trials["sim_s"]
        # End points relative to the goal cell's centre (cm), for plots that centre on the goal.
        g = nominal.outcome["goal_xy_mm"]
        trials["end_points_cm"] = [[round((t["end_xy_mm"][0] - g[0]) / 10, 2), round((t["end_xy_mm"][1] - g[1]) / 10, 2)]
                                   for t in trials["trials"]]
        trials["reached"] = [t["outcome"] == "reached_goal" for t in trials["trials"]]
        doc["trials"] = trials
    doc["dt_check"] = None
    if args.check_dt:
        doc["dt_check"] = check_dt(profile, overrides)
    rng = ranges(profile)
    doc["model"] = {
        "mujoco": mujoco.__version__, "profile": profile.name, "profile_file": str(profile.source),
        "speed_limit_deg_s": speed_limit_deg_s(profile), "start_xy_yaw": list(start_pose(profile, rows, heading)),
        "parameters": {k: {"value": v, "range": list(rng[k]) if k in rng else None,
                           "source": (profile.about(f"twin.{k}").source if profile.about(f"twin.{k}") else "")}
                       for k, v in twin.as_dict().items()},
        "overrides": overrides,
    }

    with atomic_dir(run / "twin", kind="twin", inputs=(run / "plan.json",)) as out:
        path_mm = nominal.trace.pos[nominal.trace.t_s >= 0, :2] / MM
        render.trajectory_png(out / "trajectory.png", profile, rows, plan["cells"], path_mm, doc["outcome"],
                              doc["trials"], title=f"{run.name}: {doc['outcome']} ({cmd.source} driver)"
                              + (f", {args.trials} trials: {100 * doc['trials']['success_rate']:.0f} % reach the goal"
                                 if doc["trials"] else ""))
        _write_csv(out / "trajectory.csv", nominal.trace, metrics.feet_down(nominal.trace, twin), nominal.margin_mm)
        if args.video:
            model, _ = build_model(profile, twin, rows, start_pose(profile, rows, heading))
            doc["video_frames"] = render.video_gif(out / "video.gif", model, nominal.trace)
        doc["simulated_seconds"] = round(sim_s, 3)
        doc["wall_seconds"] = round(time.perf_counter() - t_wall, 3)
        (out / "twin.json").write_text(json.dumps(doc, indent=1, default=_json_default) + "\n", encoding="utf-8")
    _report(doc, run)
    return 0


def driver_agreement(a, b, until_s: float | None = None) -> dict:
    """How far apart two runs' body paths are (same record times; up to `until_s` of plan time if given)."""
    import numpy as np

    n = min(len(a.t_s), len(b.t_s))
    if until_s is not None:
        n = min(n, int(np.searchsorted(a.t_s[:n], until_s, side="right")))
    d = np.linalg.norm(a.pos[:n, :2] - b.pos[:n, :2], axis=1) * 1000.0
    yaw = np.degrees(np.abs((a.rpy[:n, 2] - b.rpy[:n, 2] + math.pi) % (2 * math.pi) - math.pi))
    return {"max_path_distance_mm": round(float(d.max()), 2), "end_distance_mm": round(float(d[-1]), 2),
            "max_yaw_difference_deg": round(float(yaw.max()), 3), "records": int(n),
            "until_s": round(float(a.t_s[n - 1]), 3)}


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return None if not np.isfinite(o) else float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _write_csv(path: Path, tr, down, margin) -> None:
    """One row per servo tick: body pose, feet down, static-stability margin (-inf: fewer than three down)."""
    import numpy as np

    cols = np.column_stack([tr.t_s, tr.pos * 1000.0, np.degrees(tr.rpy), down.astype(int), margin])
    head = "t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg,down_lf,down_lr,down_rf,down_rr,margin_mm"
    np.savetxt(path, cols, delimiter=",", header=head, comments="",
               fmt=["%.3f"] + ["%.2f"] * 3 + ["%.3f"] * 3 + ["%d"] * 4 + ["%.2f"])


def _report(doc: dict, run: Path) -> None:
    pc = doc["per_call"]
    fig = ", ".join(f"{k} {v['forward_mm']:.0f} mm / {v['yaw_deg']:+.1f} deg" for k, v in pc.items())
    print(f"twin ({doc['driver']} driver): {doc['outcome']}, end {doc['end_error_cm']:.1f} cm from the goal "
          f"centre; per call: {fig}")
    bad = [f"{k} x{v['count']}" for k, v in doc["faults"].items() if v["count"]]
    print("faults: " + (", ".join(bad) if bad else "none"))
    if doc.get("firmware_vs_python"):
        a, w = doc["firmware_vs_python"]["before_obstacle_contact"], doc["firmware_vs_python"]["whole_run"]
        print(f"firmware vs python driver: paths within {a['max_path_distance_mm']:.1f} mm and "
              f"{a['max_yaw_difference_deg']:.2f} deg for {a['until_s']:.0f} s on free floor, "
              f"{w['max_path_distance_mm']:.1f} mm over the whole run")
    t = doc["trials"]
    if t:
        print(f"{t['n']} trials (seed {t['seed']}): {100 * t['success_rate']:.0f} % reached the goal; "
              + ", ".join(f"{k} {v}" for k, v in t["outcomes"].items() if v))
    c = doc["dt_check"]
    if c:
        print("dt check (" + f"{c['timestep_ms']} -> {c['half_ms']} ms): " + ", ".join(
            f"{k} {v['figure']} {v['at_dt']} -> {v['at_half_dt']} ({100 * v['relative_change']:.1f} %)"
            for k, v in c["primitives"].items()))
    print(f"wrote {run / 'twin'}/ in {doc['wall_seconds']:.1f} s ({doc['simulated_seconds']:.0f} s simulated)")

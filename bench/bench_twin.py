"""The MuJoCo twin's speed and its figures for the paper plan. Not a test: `make bench` or
`.venv/bin/python bench/bench_twin.py [--trials 30] [--jobs 2] [--seed 0]`.

Prints (targets from issue G):
1. simulated seconds per wall second of the Python driver, single-threaded, on the paper plan (>= 50x);
2. the wall time of N randomised paper-plan trials on `--jobs` processes (30 trials <= 60 s on 2 cores), their
   success rate, end-point scatter and per-call forward displacement and yaw (mean +- std over trials);
3. the time-step convergence check (halve dt: per-call displacement and yaw change < 10 %);
4. the faults the nominal run flags, for the shipped gait set and the authors' `paper` set.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def paper_plan(gait_set: str | None = None) -> dict:
    from gridwalk.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        argv = ["run", "--map", "4x4", "--out", f"{tmp}/paper"]
        if gait_set:
            argv += ["--gait-set", gait_set]
        with open(os.devnull, "w") as null:
            old, sys.stdout = sys.stdout, null
            try:
                assert main(argv) == 0
            finally:
                sys.stdout = old
        return json.loads(Path(f"{tmp}/paper/plan.json").read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-dt", action="store_true")
    args = ap.parse_args()

    from gridwalk.robot import load_profile
    from gridwalk.sim.trials import call_trials, check_dt, run_plan, run_trials

    profile = load_profile()
    plan = paper_plan()
    rows, motion, heading = tuple(plan["map"]), plan["motion"], plan["heading"]
    print(f"paper plan: {len(motion)} steps, {sum(s['count'] for s in motion)} calls, "
          f"{plan['estimated_robot_seconds']:.1f} s of robot time; gait set {getattr(profile, 'gait_set', '?')}")

    t0 = time.perf_counter()
    run = run_plan(profile, motion, rows, heading)
    wall = time.perf_counter() - t0
    print(f"1. nominal run (python driver, 1 thread): {run.trace.sim_s:.1f} s simulated in {wall:.2f} s wall = "
          f"{run.trace.sim_s / wall:.0f}x real time (target >= 50x); outcome {run.outcome['outcome']}, "
          f"end {run.outcome['end_error_cm']:.1f} cm from the goal centre")
    print("   faults: " + ", ".join(f"{k} {v['count']}" for k, v in run.faults.items()))

    t0 = time.perf_counter()
    tr = run_trials(profile, motion, rows, heading, n=args.trials, seed=args.seed, jobs=args.jobs)
    wall = time.perf_counter() - t0
    print(f"2. {args.trials} randomised trials on {args.jobs} processes: {wall:.1f} s wall (target <= 60 s for 30 "
          f"on 2 cores), {tr['sim_s']:.0f} s simulated")
    print(f"   success rate {100 * tr['success_rate']:.0f} %; outcomes {tr['outcomes']}; end point {tr['end_point']}")
    for prim, s in tr["per_call"].items():
        print(f"   {prim:10s} dx {s['dx_mm']['mean']:7.1f} +- {s['dx_mm']['std']:5.1f} mm   "
              f"dy {s['dy_mm']['mean']:6.1f} +- {s['dy_mm']['std']:5.1f} mm   "
              f"yaw {s['yaw_deg']['mean']:+6.2f} +- {s['yaw_deg']['std']:5.2f} deg   ({s['calls']} calls; "
              f"between-trial std dx {s['between_trials_std']['dx_mm']} mm, yaw {s['between_trials_std']['yaw_deg']} deg)")
    print(f"   trials with a fault: {tr['faults']}")
    t0 = time.perf_counter()
    print(f"   per call on open floor, the same {args.trials} randomised robots (3 calls each, the first dropped):")
    for prim in ("forward", "turn_left", "turn_right"):
        c = call_trials(profile, prim, 3, args.trials, args.seed, jobs=args.jobs)
        print(f"   {prim:10s} dx {c['dx_mm']['mean']:7.1f} +- {c['dx_mm']['std']:5.1f} mm   "
              f"dy {c['dy_mm']['mean']:6.1f} +- {c['dy_mm']['std']:5.1f} mm   "
              f"yaw {c['yaw_deg']['mean']:+6.2f} +- {c['yaw_deg']['std']:5.2f} deg   ({c['calls']} calls, "
              f"{c['falls']} falls)")
    print(f"   ({time.perf_counter() - t0:.1f} s wall)")

    if not args.skip_dt:
        for prims in (("forward", "turn_left", "turn_right"),):
            c = check_dt(profile, n_calls=3, primitives=prims)
            print(f"3. dt check {c['timestep_ms']} -> {c['half_ms']} ms (converged: {c['converged']}):")
            for k, v in c["primitives"].items():
                print(f"   {k:10s} dx {v['dx_mm'][0]:7.2f} -> {v['dx_mm'][1]:7.2f} mm, yaw {v['yaw_deg'][0]:+7.3f} -> "
                      f"{v['yaw_deg'][1]:+7.3f} deg; {v['figure']} changes {100 * v['relative_change']:.1f} %")

    names = getattr(profile, "gait_set_names", ())
    if "paper" in names:
        p = profile.with_gait_set("paper")
        pp = paper_plan("paper")
        r = run_plan(p, pp["motion"], rows, pp["heading"])
        print(f"4. gait set 'paper' (the authors' timing): outcome {r.outcome['outcome']}; faults "
              + ", ".join(f"{k} {v['count']}" for k, v in r.faults.items())
              + f"; worst airborne foot {r.faults['foot_airborne_after_lower']['worst_mm']} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())

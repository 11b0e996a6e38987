"""Calibration with the twin, end to end on the paper's figures (docs/calibration.md, "Measured"). Not a test:
`.venv/bin/python bench/bench_calibrate.py [--trials 40] [--robots 20] [--whole 2] [--jobs 1]`.

1. `gridwalk calibrate fit --gait-set paper` with the paper's figures (the authors' gaits): 10 forward calls
   50 cm, 10 left calls 100 deg, 10 right calls 95 deg (a robot a little weaker turning right), no drift;
2. `gridwalk calibrate twin`: the sensitivity study, the identifiable parameters, the fit, Fig. 6 held out;
3. Fig. 6 again with every trial a different robot (`vary robot`);
4. the composed-calls prediction against whole-route simulations of the same robot (`--whole N` runs of
   G's `run_plan` per multiplier 5, 9 and 10): does composing per-call motions give the same outcome?
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--whole", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=None, help="keep the outputs here (default: a temporary folder)")
    a = ap.parse_args()

    from gridwalk.calibrate import fig6
    from gridwalk.cli import main as gw
    from gridwalk.robot import load_profile

    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="gw-bench-cal-"))
    out.mkdir(parents=True, exist_ok=True)
    p2, p3 = out / "paper_calibrated.toml", out / "paper_twin.toml"
    for p in (p2, p3):
        p.unlink(missing_ok=True)
    t0 = time.perf_counter()
    assert gw(["calibrate", "fit", "--forward-cm", "50", "--forward-calls", "10", "--left-deg", "100",
               "--left-calls", "10", "--right-deg", "95", "--right-calls", "10", "--gait-set", "paper",
               "--out", str(p2)]) == 0
    t1 = time.perf_counter()
    assert gw(["calibrate", "twin", "--profile", str(p2), "--out", str(p3), "--fig6-trials", str(a.trials),
               "--jobs", str(a.jobs), "--report", str(out / "twin")]) == 0
    t2 = time.perf_counter()
    print(f"calibrate fit {t1 - t0:.1f} s, calibrate twin (sensitivity, fit, Fig. 6 x {a.trials}) {t2 - t1:.1f} s")
    fitted = load_profile(p3).with_gait_set("paper")
    pred = fig6.predict(fitted, trials=a.robots, seed=1, vary="robot", jobs=a.jobs)
    t3 = time.perf_counter()
    print("\n".join(fig6.describe(pred)))
    print(f"({a.robots} robots in {t3 - t2:.1f} s)")
    (out / "fig6_robots.json").write_text(json.dumps(pred, indent=1))
    fig6.plot(pred, out / "fig6_robots.png")
    if a.whole:
        from gridwalk.calibrate.fit import PAPER_ROUTE
        from gridwalk.grid import read_map
        from gridwalk.motion import plan_motion
        from gridwalk.sim.trials import run_plan

        from gridwalk.calibrate.twinfit import call_motions

        rows = tuple(read_map("4x4"))
        nominal, _ = call_motions(fitted, None, 3)
        for m in (5, 9, 10):
            steps = plan_motion(list(PAPER_ROUTE), forward_multiplier=m, turn_calls=tuple(fitted.turn_calls_per_90),
                                mode="paper")
            composed = fig6.walk(rows, (0, 0), (3, 3), steps, nominal, "Down", fitted.cell_size_mm, (0, 0, 0))
            for k in range(a.whole):
                t = time.perf_counter()
                run = run_plan(fitted, steps, rows, "Down")
                print(f"multiplier {m}: whole route {run.outcome['outcome']}, end {run.outcome['end_error_cm']} cm "
                      f"from the goal; composed calls {composed['outcome']}, end {composed['end_error_cm']} cm "
                      f"({time.perf_counter() - t:.0f} s)")
    print(f"outputs in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The forward yaw's cure in the twin: robots with hip-roll zero errors, before and after a calibration run
walked in the twin and fitted as a user's (`gridwalk.calibrate.twin_robot`). Not a test:
`.venv/bin/python bench/bench_forward_yaw.py [--robots 10] [--sigma 1] [--seed 1] [--profile P --gait-set S]`.

Default gait: the shipped profile's `fast` set; `--gait-set creep300` builds a fast creep here (300 ms linear body
moves, 20 ms foot sub-moves at the servo limit, 17 mm lift). Prints per robot its hip-roll zero errors, the yaw
per forward call (mean of calls 2-4) before, the correction the fit gives, the yaw after one and after two
calibration runs (`--rounds`: after 1..R), and the mean |yaw| over the robots.

`--response LO:HI:STEP [--robot-seed N-M] [--unrounded]`: the response study instead (docs/benchmarks.md, "Why one
run left robot 3 at +0.83"): for bench_fast.py --calibrated's robots (residual zero errors N(0, 1 deg) on all
twelve servos and the floor's friction, drawn per robot seed), the walked yaw per forward call (mean of calls
2-4) for each commanded forward_yaw_correction_deg c from LO to HI, the least-squares line through it (slope:
the response gain) and the rms of the walk about that line (the staircase). `--unrounded` feeds the twin
unrounded PCA9685 counts (a diagnostic only: the firmware's counts are whole).
`--rules [--robot-seed N-M]`: the procedure a user follows (runs until one is within +-0.3 deg per call, at most
five) with several update rules on those robots: last stop's additive one, the plain secant clamped two ways,
and calibrate fit's shrunk line.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

FITTED = {"servo_kp_nm_per_rad": 1.6956, "pwm_clock_error": -0.0026884}
# --response and --rules: the fitted values as `calibrate twin` writes them (6 decimals), which bench_fast.py reads:
# the walk's staircase is sensitive enough that the 4 digits above give other figures.
FITTED_FAST = {"servo_kp_nm_per_rad": 1.695618, "pwm_clock_error": -0.002688}
FAST_CREEP = {"foot_sub_move_ms": 20, "lift_height_mm": 17.0, "body_move_ms": 300, "turn_angle_deg": 26.0,
              "turn_pre_rotate": 0.5, "turn_margin_mm": 12.0, "turn_body_move_ms": 200, "turn_lift_mm": 20.0}


def _profile(path, gait_set):
    import tomllib

    import tomli_w

    from gridwalk.robot import DEFAULT_PROFILE, load_profile

    if path:
        return load_profile(path).with_gait_set(gait_set)
    p = load_profile(DEFAULT_PROFILE)
    if gait_set != "creep300":
        return p.with_gait_set(gait_set or ("fast" if "fast" in p.gait_set_names else None))
    doc = tomllib.loads(Path(DEFAULT_PROFILE).read_text())
    doc["gait"]["sets"]["creep300"] = FAST_CREEP
    out = Path(tempfile.mkdtemp()) / "robot.toml"
    out.write_text(tomli_w.dumps(doc))
    return load_profile(out).with_gait_set("creep300")


def response(p, lo: float, hi: float, step: float, seeds, unrounded: bool = False) -> list[dict]:
    """Walked yaw per forward call against the commanded correction, per bench_fast robot (see the docstring)."""
    import sys
    from dataclasses import replace

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_fast import residual_zero

    from gridwalk.robot.twin import ranges
    from gridwalk.sim.trials import simulate_calls

    if unrounded:
        import gridwalk.robot.poses as poses

        def counts(profile, deg):
            w = profile.pwm
            return w.count_0deg + (w.count_180deg - w.count_0deg) * np.asarray(deg, dtype=float) / 180.0
        poses.servo_deg_to_counts = counts
    f_lo, f_hi = ranges(p)["friction"]
    cs = np.round(np.arange(lo, hi + step / 2, step), 4)
    out = []
    for k in seeds:
        zero = residual_zero(1.0, k)
        over = {**FITTED_FAST, "friction": float(np.random.default_rng([k, 15]).uniform(f_lo, f_hi))}
        ys = np.array([simulate_calls(replace(p, gait=replace(p.gait, forward_yaw_correction_deg=float(c))),
                                      "forward", 4, over, zero_deg=zero).yaw_deg[1:].mean() for c in cs])
        line = np.polyfit(cs, ys, 1)
        dev = ys - np.polyval(line, cs)
        out.append({"robot": k, "friction": over["friction"], "c": cs.tolist(), "yaw": ys.tolist(),
                    "gain": float(line[0]), "zero_at": float(-line[1] / line[0]), "rms": float(dev.std()),
                    "max": float(np.abs(dev).max())})
    return out


RULES = {  # name -> keyword arguments of calibrate.fit.yaw_update (None: last stop's additive update c - y)
    "additive (last stop)": None,
    "secant, gain 0.5-2": {"scatter": 0.0, "gain_range": (0.5, 2.0)},
    "secant, gain 0.9-1.3": {"scatter": 0.0, "gain_range": (0.9, 1.3)},
    "shrunk line (calibrate fit)": {},
}


def rules(p, seeds, max_runs: int = 5) -> dict:
    """The forward-yaw procedure a user follows (runs until one is within +-YAW_CONVERGED, at most `max_runs`),
    with each update rule of RULES, on bench_fast.py --calibrated's robots: {rule: [(walked yaws, runs), ...]}.
    A run is 10 forward calls from the stand (the yaw measured: their heading change / 10; walked: calls 2-4)."""
    import sys
    from dataclasses import replace

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_fast import residual_zero

    from gridwalk.calibrate.fit import YAW_CONVERGED, yaw_update
    from gridwalk.robot.twin import ranges
    from gridwalk.sim.trials import simulate_calls

    f_lo, f_hi = ranges(p)["friction"]
    memo = {}

    def run(k, c):
        if (k, c) not in memo:
            over = {**FITTED_FAST, "friction": float(np.random.default_rng([k, 15]).uniform(f_lo, f_hi))}
            r = simulate_calls(replace(p, gait=replace(p.gait, forward_yaw_correction_deg=c)), "forward", 10, over,
                               zero_deg=residual_zero(1.0, k))
            memo[k, c] = (float(r.yaw_deg.sum() / 10), float(r.yaw_deg[1:4].mean()))
        return memo[k, c]

    out = {}
    for name, kw in RULES.items():
        out[name] = []
        for k in seeds:
            # walked[0]: before; walked[i]: with the correction the fit of run i wrote (a kept one: no entry).
            c, runs, walked = 0.0, [], []
            for i in range(max_runs):
                y, w = run(k, c)
                runs.append((c, y))
                if i == 0:
                    walked.append(w)
                if abs(y) < YAW_CONVERGED:
                    break
                if kw is None:
                    c = round(max(-3.0, min(3.0, c - y)), 4) + 0.0
                else:
                    up = yaw_update(runs, reading=0.2 / 12 ** 0.5, max_runs=max_runs, **kw)
                    c = up.new
                walked.append(run(k, c)[1])
                if kw is not None and up.best:
                    break
            out[name].append((walked, len(runs)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2, help="calibration runs at most (default 2)")
    ap.add_argument("--response", default=None, metavar="LO:HI:STEP",
                    help="the response study: walked yaw against the commanded correction (deg)")
    ap.add_argument("--robot-seed", default="0-9", help="--response: bench_fast robots N-M (default 0-9)")
    ap.add_argument("--unrounded", action="store_true", help="--response: unrounded counts (diagnostic)")
    ap.add_argument("--rules", action="store_true", help="compare forward-yaw update rules on the --robot-seed "
                    "robots of bench_fast (at most --rounds runs, default 5 here)")
    ap.add_argument("--sigma", type=float, default=1.0, help="hip-roll zero errors, deg (default 1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", default=None)
    ap.add_argument("--gait-set", default=None)
    args = ap.parse_args()

    from gridwalk.calibrate.twin_robot import calibration_rounds
    from gridwalk.sim.trials import simulate_calls

    p = _profile(args.profile, args.gait_set)
    if args.rules:
        a, _, b = args.robot_seed.partition("-")
        seeds = range(int(a), int(b or a) + 1)
        t0 = time.perf_counter()
        res = rules(p, seeds, args.rounds if args.rounds != 2 else 5)
        print(f"gait set {p.gait_set!r}; bench_fast robots {seeds.start}-{seeds.stop - 1}: walked yaw per forward "
              "call (calls 2-4) before and after each run until one is within +-0.3 deg per call")
        for name, rows in res.items():
            rows, n_runs = [w for w, _ in rows], [n for _, n in rows]
            two = [w[min(2, len(w) - 1)] for w in rows]  # a robot that stopped earlier keeps its last
            final = [w[-1] for w in rows]
            print(f"  {name}: after 2 runs " + " ".join(f"{v:+.2f}" for v in two) + f" (max |.| "
                  f"{max(map(abs, two)):.2f}); final " + " ".join(f"{v:+.2f}" for v in final) + f" (max |.| "
                  f"{max(map(abs, final)):.2f}); runs measured {n_runs}")
        print(f"{time.perf_counter() - t0:.0f} s wall")
        return 0
    if args.response:
        lo, hi, step = (float(x) for x in args.response.split(":"))
        a, _, b = args.robot_seed.partition("-")
        t0 = time.perf_counter()
        rows = response(p, lo, hi, step, range(int(a), int(b or a) + 1), args.unrounded)
        print(f"gait set {p.gait_set!r}; fitted twin {FITTED_FAST}; bench_fast robots; walked yaw per forward call "
              f"(deg, mean of calls 2-4) for each commanded correction c" + (" -- UNROUNDED counts" if args.unrounded
                                                                                 else ""))
        for r in rows:
            print(f"  robot {r['robot']} (friction {r['friction']:.2f}): gain {r['gain']:.2f}, zero at c = "
                  f"{r['zero_at']:+.2f}, staircase rms {r['rms']:.2f} (max {r['max']:.2f}); " +
                  " ".join(f"{c:+.2f}:{y:+.2f}" for c, y in zip(r["c"], r["yaw"])))
        g, rms = [r["gain"] for r in rows], [r["rms"] for r in rows]
        print(f"gain {min(g):.2f}..{max(g):.2f}, staircase rms {min(rms):.2f}..{max(rms):.2f}; "
              f"{time.perf_counter() - t0:.0f} s wall")
        return 0
    print(f"gait set {p.gait_set!r} ({p.source}); fitted twin {FITTED}; hip-roll zero errors sigma {args.sigma} "
          f"deg, seed {args.seed}")
    rng = np.random.default_rng(args.seed)
    rows = []
    t0 = time.perf_counter()

    def yaw(prof, zero):
        return float(np.mean(simulate_calls(prof, "forward", 4, FITTED, zero_deg=zero).yaw_deg[1:]))

    for k in range(args.robots):
        zero = np.zeros(12)
        zero[2::3] = rng.normal(0.0, args.sigma, 4)
        before = yaw(p, zero)
        row, cal = [before], p
        for cal, _f in calibration_rounds(p, zero, FITTED, rounds=args.rounds):
            row.append(yaw(cal, zero))
        row += [row[-1]] * (args.rounds + 1 - len(row))  # converged earlier: it stays
        rows.append(row)
        print(f"  robot {k}: hip-roll {np.array2string(zero[2::3], precision=2)}  before {before:+.2f}  after 1.."
              f"{args.rounds} runs " + " ".join(f"{v:+.2f}" for v in row[1:]) + f" deg per call (correction "
              f"{cal.gait.forward_yaw_correction_deg or 0.0:+.2f})", flush=True)
    r = np.abs(np.array(rows))
    print("mean |yaw| per forward call before and after 1.." + str(args.rounds) + " runs: "
          + " / ".join(f"{v:.2f}" for v in r.mean(0)) + " deg (max " + " / ".join(f"{v:.2f}" for v in r.max(0))
          + f"); {time.perf_counter() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The forward yaw's cure in the twin: robots with hip-roll zero errors, before and after a calibration run
walked in the twin and fitted as a user's (`gridwalk.calibrate.twin_robot`). Not a test:
`.venv/bin/python bench/bench_forward_yaw.py [--robots 10] [--sigma 1] [--seed 1] [--profile P --gait-set S]`.

Default gait: the shipped profile's `fast` set; `--gait-set creep300` builds a fast creep here (300 ms linear body
moves, 20 ms foot sub-moves at the servo limit, 17 mm lift). Prints per robot its hip-roll zero errors, the yaw
per forward call (mean of calls 2-4) before, the correction the fit gives, the yaw after one and after two
calibrations, and the mean |yaw| over the robots.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

FITTED = {"servo_kp_nm_per_rad": 1.6956, "pwm_clock_error": -0.0026884}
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--sigma", type=float, default=1.0, help="hip-roll zero errors, deg (default 1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", default=None)
    ap.add_argument("--gait-set", default=None)
    args = ap.parse_args()

    from gridwalk.calibrate.twin_robot import calibrate_in_twin
    from gridwalk.sim.trials import simulate_calls

    p = _profile(args.profile, args.gait_set)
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
        one = calibrate_in_twin(p, zero, FITTED)
        two = calibrate_in_twin(p, zero, FITTED, rounds=2)
        a1, a2 = yaw(one, zero), yaw(two, zero)
        rows.append((before, a1, a2))
        print(f"  robot {k}: hip-roll {np.array2string(zero[2::3], precision=2)}  before {before:+.2f}  correction "
              f"{one.gait.forward_yaw_correction_deg:+.2f} -> after {a1:+.2f}  (2 rounds: "
              f"{two.gait.forward_yaw_correction_deg:+.2f} -> {a2:+.2f}) deg per call", flush=True)
    r = np.abs(np.array(rows))
    print(f"mean |yaw| per forward call: before {r[:, 0].mean():.2f}, after one calibration {r[:, 1].mean():.2f}, "
          f"after two {r[:, 2].mean():.2f} deg (max {r[:, 0].max():.2f} / {r[:, 1].max():.2f} / {r[:, 2].max():.2f}); "
          f"{time.perf_counter() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

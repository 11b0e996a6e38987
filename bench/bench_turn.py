"""The turn in the twin: why faster timing alone collapses it, and the split turn that is fast. Not a test:
`.venv/bin/python bench/bench_turn.py [--trials 30] [--jobs 2] [--fitted P3.toml]` (about 3 minutes on 2 cores).

Prints:
1. the collapse: the shipped `standard` turn with only its body moves made faster (500 -> 60 ms): yaw per call
   in the default twin at dt 2 and 1 ms, with friction 1.0, with stiff servos (kp 2.6) and with a hold after
   each lean; the planted feet's slip per call; and the move where the yaw is lost, with each foot's slip there;
2. the split turn's candidates (`turn_pre_rotate`, `turn_margin_mm`, `turn_body_move_ms`, `turn_lift_mm`, and the
   foot timing a `fast` set may use): s per call, longest leg, static margin, yaw per call in the default and the
   fitted twin, the heading after a 3-call turn between two forward calls, the spread over `--trials`
   randomised robots (all physical [twin] values drawn; and with the fitted values held), s per 90 deg;
3. the time-step check of the chosen candidate;
4. a 90 deg turn (3 calls between two forward calls) on `--trials` randomised robots, fitted values held
   (the standard turn's 6 calls for scale);
5. three trimmed robots (residual zero errors sigma 0.75 deg drawn once each) on floors of friction 0.4 ... 1.0;
6. the turn's lift (20, 17, 15 mm) against untrimmed robots: how many drag a carried foot on the floor.
"Fitted twin": `--fitted P3.toml` (`gridwalk calibrate twin`'s output), else the values that command gives from
the paper's figures (servo_kp_nm_per_rad 1.6956, pwm_clock_error -0.0026884; /work/fast/NOTES.md).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

FITTED = {"servo_kp_nm_per_rad": 1.6956, "pwm_clock_error": -0.0026884}
CHOSEN = {"turn_angle_deg": 26.0, "turn_pre_rotate": 0.5, "turn_margin_mm": 12.0, "turn_body_move_ms": 200,
          "turn_lift_mm": 20.0}
CANDIDATES = {
    "standard (14 deg, paper turn)": {},
    "split 26, body 200, lift 20": CHOSEN,
    "  + foot sub-moves 20 ms": {**CHOSEN, "foot_sub_move_ms": 20},
    "  + foot sub-moves 20, hold 20": {**CHOSEN, "foot_sub_move_ms": 20, "touchdown_hold_ms": 20},
    "  + foot sub-moves 20, body 160": {**CHOSEN, "foot_sub_move_ms": 20, "turn_body_move_ms": 160},
    "  + foot sub-moves 20, body 120": {**CHOSEN, "foot_sub_move_ms": 20, "turn_body_move_ms": 120},
    "  + foot sub-moves 20, lift 17": {**CHOSEN, "foot_sub_move_ms": 20, "turn_lift_mm": 17.0},
    "  + foot sub-moves 20, lift 17, hold 20": {**CHOSEN, "foot_sub_move_ms": 20, "turn_lift_mm": 17.0,
                                                "touchdown_hold_ms": 20},
    "  + foot sub-moves 20, lift 15": {**CHOSEN, "foot_sub_move_ms": 20, "turn_lift_mm": 15.0},
    "  + foot sub-moves 20, margin 14": {**CHOSEN, "foot_sub_move_ms": 20, "turn_margin_mm": 14.0},
    "  + foot sub-moves 20, margin 16": {**CHOSEN, "foot_sub_move_ms": 20, "turn_margin_mm": 16.0},
    "split 27, body 200, lift 20, sub 20": {**CHOSEN, "turn_angle_deg": 27.0, "foot_sub_move_ms": 20},
    "split 30, body 200, lift 20, sub 20": {**CHOSEN, "turn_angle_deg": 30.0, "foot_sub_move_ms": 20},
}


def variant(profile, **kw):
    from gridwalk.robot.checks import check_gaits

    p = replace(profile, gait=replace(profile.gait, **kw))
    check_gaits(p)
    return p


def moves_of_call(profile, twin, prim="turn_left", n=3, call=1, zero=None):
    """Simulate n calls; per move of call `call`: label, ms, yaw change (deg), each foot's ground slip (mm),
    planted flags, fewest feet down."""
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.model import MM
    from gridwalk.sim.runner import simulate

    cmd = python_commands(profile, [{"primitive": prim, "count": n}])
    tr = simulate(profile, twin, cmd, zero_deg=zero)
    sch = metrics.schedule(profile, cmd.calls)
    down = metrics.feet_down(tr, twin)
    rows = []
    for m in np.flatnonzero(sch.call == call):
        i0, i1 = metrics._at(tr, sch.t0_ms[m]), metrics._at(tr, sch.t1_ms[m])
        rows.append({"label": sch.label[m], "ms": sch.t1_ms[m] - sch.t0_ms[m],
                     "yaw": math.degrees(metrics._wrap(tr.rpy[i1, 2] - tr.rpy[i0, 2])),
                     "slip": np.linalg.norm(tr.feet[i1, :, :2] - tr.feet[i0, :, :2], axis=1) / MM,
                     "planted": ~sch.lifted[m], "down": int(down[i0:i1 + 1].sum(axis=1).min())})
    return rows, metrics.per_call(tr, cmd.calls)


def collapse(profile) -> None:
    from gridwalk.sim.trials import twin_of

    print("1. the standard turn with faster body moves (default twin; yaw of the 2nd call, deg; planted feet's slip "
          "summed over that call, mm; moves with fewer than 3 feet down)")
    print(f"   {'body ms':>7} {'s/call':>6} | {'dt 2 ms':>20} | {'dt 1 ms':>20} | {'friction 1.0':>20} | "
          f"{'servo kp 2.6':>20} | {'+200 ms hold':>20}")
    worst = None
    for bm in (500, 300, 200, 100, 60):
        cells = []
        for kw, ov in [({}, None), ({}, {"timestep_ms": 1.0}), ({}, {"friction": 1.0}),
                       ({}, {"servo_kp_nm_per_rad": 2.6}), ({"turn_settle_ms": 200}, None)]:
            p = variant(profile, body_move_ms=bm, **kw)
            rows, calls = moves_of_call(p, twin_of(p, ov))
            slip = sum(float(r["slip"][r["planted"]].sum()) for r in rows)
            few = sum(r["down"] < 3 for r in rows)
            cells.append(f"{calls[1].yaw_deg:5.1f} deg {slip:5.1f} mm {few:2d}")
            if not kw and ov is None:
                dur = sum(r["ms"] for r in rows) / 1000
                if bm == 100:
                    worst = rows
        print(f"   {bm:>7} {dur:6.2f} | " + " | ".join(f"{c:>20}" for c in cells))
    print("   where the 100 ms version loses its yaw (2nd call; slip per foot LF LR RF RR, * = lifted):")
    for r in worst:
        if r["label"].startswith(("lean", "rotate", "lift")) or abs(r["yaw"]) > 1.0:
            slip = " ".join(f"{s:5.1f}{' ' if pl else '*'}" for s, pl in zip(r["slip"], r["planted"]))
            print(f"     {r['label']:<11} {r['ms']:4.0f} ms  yaw {r['yaw']:+6.2f}  slip {slip}  feet down >= {r['down']}")


def block_heading(profile, overrides, prim="turn_left", k=3) -> float:
    """Heading change (deg) of k turn calls between two forward calls, to the end of the second forward call
    (the last rotate's servo lag settles there), less the first forward call's own yaw."""
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import twin_of

    cmd = python_commands(profile, [{"primitive": "forward", "count": 1}, {"primitive": prim, "count": k},
                                    {"primitive": "forward", "count": 1}])
    calls = metrics.per_call(simulate(profile, twin_of(profile, overrides), cmd), cmd.calls)
    return sum(c.yaw_deg for c in calls[1:]) - calls[0].yaw_deg


def _block_trial(args):
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import sample_trial

    profile, twin, seq, fixed, prim, k = args
    t, zero, _ = sample_trial(profile, twin, np.random.default_rng(seq), fixed)
    cmd = python_commands(profile, [{"primitive": "forward", "count": 1}, {"primitive": prim, "count": k},
                                    {"primitive": "forward", "count": 1}])
    tr = simulate(profile, t, cmd, zero_deg=zero)
    calls = metrics.per_call(tr, cmd.calls)
    if tr.fell_at is not None or len(calls) < k + 2:
        return None
    return sum(c.yaw_deg for c in calls[1:]) - calls[0].yaw_deg


def block_trials(profile, fitted: dict, n: int, seed: int, jobs: int, prim="turn_left", k=3) -> np.ndarray:
    """The heading change of a k-call turn between two forward calls (as block_heading) on n randomised robots
    drawn as `run_trials` draws them (seed, spawned sequences) with the fitted values held; NaN for a fall."""
    from gridwalk.sim.trials import twin_of

    twin = twin_of(profile, fitted)
    tasks = [(profile, twin, s, tuple(fitted), prim, k) for s in np.random.SeedSequence(seed).spawn(n)]
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(jobs) as pool:
            out = pool.map(_block_trial, tasks)
    else:
        out = [_block_trial(t) for t in tasks]
    return np.array([np.nan if v is None else v for v in out])


def turn_blocks(profile, fitted: dict, trials: int, jobs: int, seed: int) -> None:
    p = variant(profile, **CANDIDATES["  + foot sub-moves 20 ms"])
    print(f"\n4. a 90 deg turn (3 calls between two forward calls) on {trials} randomised robots, fitted values held "
          f"(chosen split turn, foot sub-moves 20 ms; standard: 6 calls, for scale):")
    for what, q, prim, k in [("split", p, "turn_left", 3), ("split", p, "turn_right", 3),
                             ("standard", profile, "turn_left", 6)]:
        h = block_trials(q, fitted, trials, seed, jobs, prim, k)
        ok = h[np.isfinite(h)]
        print(f"   {what:<8} {prim:<10} x{k} {np.mean(ok):+6.1f} +- {np.std(ok):.1f} deg (min {np.min(ok):+.1f}, max {np.max(ok):+.1f}; "
              f"|error| > 10 deg: {int((np.abs(np.abs(ok) - 90) > 10).sum())} of {len(ok)}; falls {int((~np.isfinite(h)).sum())})")


def trimmed_robots(profile, fitted: dict, robots: int = 3, sigma: float = 0.75) -> None:
    """One trimmed robot at a time (residual zero errors ~ N(0, sigma) drawn once, seeds 100, 101, ...), the
    fitted values held, floor friction 0.4 ... 1.0: the heading change of a 90 deg turn (as block_heading)."""
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import twin_of

    print(f"\n5. trimmed robots (zero errors sigma {sigma} deg drawn once each), fitted values held, friction "
          f"0.4..1.0 in 7 steps: a 90 deg turn, mean (min..max) over the floors")
    for name, kw, k in [("split", CANDIDATES["  + foot sub-moves 20 ms"], 3), ("standard", {}, 6)]:
        p = variant(profile, **kw)
        for robot in range(robots):
            zero = np.random.default_rng(100 + robot).normal(0, sigma, 12)
            cells = []
            for prim in ("turn_left", "turn_right"):
                hs = []
                for mu in np.linspace(0.4, 1.0, 7):
                    cmd = python_commands(p, [{"primitive": "forward", "count": 1}, {"primitive": prim, "count": k},
                                              {"primitive": "forward", "count": 1}])
                    tr = simulate(p, twin_of(p, {**fitted, "friction": float(mu)}), cmd, zero_deg=zero)
                    calls = metrics.per_call(tr, cmd.calls)
                    hs.append(sum(c.yaw_deg for c in calls[1:]) - calls[0].yaw_deg)
                cells.append(f"{prim} x{k} {np.mean(hs):+6.1f} ({np.min(hs):+.1f}..{np.max(hs):+.1f})")
            print(f"   {name:<8} robot {robot}: " + "   ".join(cells), flush=True)


def _drag_trial(args):
    """One randomised robot (all physical values drawn): its mean yaw per call (2nd and 3rd) and how many of its
    carries ("move" sub-moves) had the carried foot touching the floor for at least two records."""
    from gridwalk.sim import metrics
    from gridwalk.sim.drivers import python_commands
    from gridwalk.sim.runner import simulate
    from gridwalk.sim.trials import sample_trial

    profile, twin, seq = args
    t, zero, _ = sample_trial(profile, twin, np.random.default_rng(seq))
    cmd = python_commands(profile, [{"primitive": "turn_left", "count": 3}])
    tr = simulate(profile, t, cmd, zero_deg=zero)
    sch = metrics.schedule(profile, cmd.calls)
    drags = 0
    for m in range(len(sch.label)):
        if sch.label[m].startswith("move") and sch.call[m] > 0:
            leg = int(np.flatnonzero(sch.lifted[m])[0])
            i0, i1 = metrics._at(tr, sch.t0_ms[m]), metrics._at(tr, sch.t1_ms[m])
            drags += int(tr.foot_contact[i0 + 1:i1 + 1, leg].sum() >= 2)
    calls = metrics.per_call(tr, cmd.calls)
    return float(np.mean([c.yaw_deg for c in calls[1:]])), drags


def lift_drag(profile, trials: int, jobs: int, seed: int) -> None:
    from gridwalk.sim.trials import twin_of

    print(f"\n6. turn lift against untrimmed robots ({trials} robots, all physical values drawn, zero errors sigma "
          f"3 deg, seed {seed}): yaw per call, robots with a carried foot dragging on the floor")
    for lift in (20.0, 17.0, 15.0):
        p = variant(profile, **{**CANDIDATES["  + foot sub-moves 20 ms"], "turn_lift_mm": lift})
        tasks = [(p, twin_of(p), s) for s in np.random.SeedSequence(seed).spawn(trials)]
        if jobs > 1:
            import multiprocessing as mp

            with mp.get_context("fork").Pool(jobs) as pool:
                out = pool.map(_drag_trial, tasks)
        else:
            out = [_drag_trial(t) for t in tasks]
        yaw = np.array([o[0] for o in out])
        dragging = np.array([o[1] for o in out]) > 0
        print(f"   lift {lift:4.1f} mm: {yaw.mean():5.2f} +- {yaw.std():.2f} deg (min {yaw.min():.1f}); "
              f"{int(dragging.sum())} of {trials} robots drag a foot (their yaw {yaw[dragging].mean() if dragging.any() else float('nan'):.1f}, "
              f"the others {yaw[~dragging].mean():.1f})")


def candidates(profile, fitted: dict, trials: int, jobs: int, seed: int) -> None:
    from gridwalk.robot.gaits import gait, nominal_motion
    from gridwalk.robot.kinematics import _ik
    from gridwalk.robot.stability import gait_stability
    from gridwalk.sim.trials import call_trials, simulate_calls

    print(f"\n2. turn candidates (yaw per call = the 2nd of 3 calls; spread: mean +- std over {trials} randomised "
          f"robots, seed {seed}; s/90 = calls per 90 deg (rounded, fitted twin) x s/call)")
    print(f"   {'candidate':<36} {'s/call':>6} {'nom':>5} {'leg':>5} {'margin':>6} | {'default':>7} {'fitted':>7} | "
          f"{'3 calls (def/fit)':>17} | {'random (all)':>13} {'random (fitted)':>15} | {'calls':>5} {'s/90':>5}")
    hold = tuple(fitted)
    for name, kw in CANDIDATES.items():
        p = variant(profile, **kw)
        g = gait(p, "turn_left")
        with np.errstate(all="ignore"):
            leg = float(np.nanmax(_ik(p.geometry, g.feet, True)[3]))
        st = gait_stability(p, "turn_left")
        y0 = simulate_calls(p, "turn_left", 3).yaw_deg[1]
        y1 = simulate_calls(p, "turn_left", 3, fitted).yaw_deg[1]
        k = max(1, round(90.0 / y1))
        b0, b1 = block_heading(p, None, k=3), block_heading(p, fitted, k=3)
        ra = call_trials(p, "turn_left", 3, n=trials, seed=seed, jobs=jobs)
        rf = call_trials(p, "turn_left", 3, n=trials, seed=seed, jobs=jobs, overrides=fitted, fixed=hold)
        falls = ra["falls"] + rf["falls"]
        print(f"   {name:<36} {g.duration_s:6.2f} {nominal_motion(p, g).yaw_deg:5.1f} {leg:5.1f} "
              f"{st.tick_margin_mm:6.1f} | {y0:7.2f} {y1:7.2f} | {b0:8.1f}/{b1:<8.1f} | "
              f"{ra['yaw_deg']['mean']:6.2f}+-{ra['yaw_deg']['std']:<4.2f} {rf['yaw_deg']['mean']:8.2f}+-"
              f"{rf['yaw_deg']['std']:<4.2f} | {k:5d} {k * g.duration_s:5.1f}" + (f"  FALLS {falls}" if falls else ""),
              flush=True)
        if name.startswith("  + foot sub-moves 20 ms"):
            r = call_trials(p, "turn_right", 3, n=trials, seed=seed, jobs=jobs, overrides=fitted, fixed=hold)
            print(f"   {'    (its turn_right, random fitted)':<36} {'':>6} {'':>5} {'':>5} {'':>6} | "
                  f"{simulate_calls(p, 'turn_right', 3).yaw_deg[1]:7.2f} "
                  f"{simulate_calls(p, 'turn_right', 3, fitted).yaw_deg[1]:7.2f} | "
                  f"{block_heading(p, None, 'turn_right'):8.1f}/{block_heading(p, fitted, 'turn_right'):<8.1f} | "
                  f"{'':>13} {r['yaw_deg']['mean']:8.2f}+-{r['yaw_deg']['std']:<4.2f} |")


def dt_check(profile) -> None:
    from gridwalk.sim.trials import check_dt

    p = variant(profile, **CHOSEN)
    r = check_dt(p, primitives=("turn_left", "turn_right"))
    print(f"\n3. dt {r['timestep_ms']} -> {r['half_ms']} ms, chosen split turn: " + "; ".join(
        f"{k} {v['at_dt']:+.2f} -> {v['at_half_dt']:+.2f} deg ({100 * v['relative_change']:.1f} %)"
        for k, v in r["primitives"].items()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fitted", help="a profile written by `gridwalk calibrate twin` (default: the values above)")
    ap.add_argument("--zero-sigma", type=float, help="servo zero errors of the randomised robots, deg (default: the "
                    "profile's 3, untrimmed; 0.5-1 for trimmed robots)")
    ap.add_argument("--skip-collapse", action="store_true")
    args = ap.parse_args()

    from gridwalk.robot import load_profile
    from gridwalk.robot.twin import TWIN_FIELDS

    profile = load_profile()
    fitted = dict(FITTED)
    if args.fitted:
        fit = load_profile(args.fitted).twin
        base = profile.twin
        fitted = {k: getattr(fit, k) for k in TWIN_FIELDS if getattr(fit, k) != getattr(base, k)}
    if args.zero_sigma is not None:
        fitted["servo_zero_sigma_deg"] = args.zero_sigma
    print(f"fitted twin: {', '.join(f'{k} = {v:.6g}' for k, v in fitted.items())}")
    t0 = time.perf_counter()
    if not args.skip_collapse:
        collapse(profile)
    candidates(profile, fitted, args.trials, args.jobs, args.seed)
    dt_check(profile)
    turn_blocks(profile, fitted, args.trials, args.jobs, args.seed)
    trimmed_robots(profile, fitted)
    lift_drag(profile, args.trials, args.jobs, args.seed)
    print(f"\n({time.perf_counter() - t0:.0f} s wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

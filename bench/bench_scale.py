"""Scale, measured in one run (the table of docs/benchmarks.md):

1. `gridwalk batch` on random 8x8 .. 16x16 maps (20 % holes), whole processes: maps per second with --jobs 1
   and --jobs 2;
2. the Gymnasium-loop learner (`--learner gymnasium`) against the compiled one on identical work (same map,
   config and random numbers; the Q-tables are checked equal): environment steps per second;
3. big maps: the whole `gridwalk run` process (warm compile cache, every output written; without and with the
   report's figures) to a shortest learned route on random 256, 512 and 1024 maps with 20, 25 and 30 % holes,
   start and goal in opposite corners (the longest routes).

Not a test: `.venv/bin/python bench/bench_scale.py [--maps 200] [--sizes 256 512 1024] [--holes 0.2 0.25 0.3]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GRIDWALK = [sys.executable, "-m", "gridwalk"]


def random_map(size: int, holes: float, seed: int, corners: bool) -> list[str]:
    """A solvable random map: S and G in opposite corners, or anywhere."""
    from gridwalk.grid import Grid

    rng = np.random.default_rng(seed)
    while True:
        cells = np.where(rng.random((size, size)) < holes, "H", "F")
        if corners:
            s, g = (0, 0), (size - 1, size - 1)
        else:
            s, g = tuple(rng.integers(0, size, 2)), tuple(rng.integers(0, size, 2))
            if s == g:
                continue
        cells[s], cells[g] = "S", "G"
        rows = ["".join(r) for r in cells]
        if Grid(tuple(rows)).shortest_length() is not None:
            return rows


def timed(cmd, cwd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _spin(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def machine_speedup() -> tuple[str, str]:
    """What two processes gain on this machine right now: the ceiling of any --jobs 2 figure (other work on a
    shared machine takes its share of the cores)."""
    import multiprocessing

    n = 4_000_000
    t0 = time.perf_counter()
    _spin(n), _spin(n)
    t1 = time.perf_counter() - t0
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1, 1])  # started
        t0 = time.perf_counter()
        pool.map(_spin, [n, n])
        t2 = time.perf_counter() - t0
    return ("the machine: 2 processes of a pure CPU loop / 1 (the ceiling of the next figure)", f"{t1 / t2:.2f}×")


def batch_rates(n_maps: int, work: Path) -> list[tuple[str, str]]:
    rng = np.random.default_rng(1)
    names = []
    for i in range(n_maps):
        size = int(rng.integers(8, 17))
        (work / f"m{i:03d}.txt").write_text("\n".join(random_map(size, 0.2, 1000 + i, corners=False)) + "\n")
        names.append(f"m{i:03d}.txt")
    subprocess.run([*GRIDWALK, "run", "--map", "4x4", "--out", "warm"], cwd=work, check=True,
                   stdout=subprocess.DEVNULL)  # the compile cache is warm for both
    t1 = timed([*GRIDWALK, "batch", *names, "--out", "b1", "--jobs", "1"], work)
    t2 = timed([*GRIDWALK, "batch", *names, "--out", "b2", "--jobs", "2"], work)
    same = all((work / "b1" / n[:-4] / "plan.json").read_bytes() == (work / "b2" / n[:-4] / "plan.json").read_bytes()
               for n in names)
    ok = sum(1 for line in (work / "b1" / "summary.csv").read_text().splitlines()[1:] if ",ok," in line)
    return [
        machine_speedup(),
        (f"batch, {n_maps} random 8×8–16×16 maps, `--jobs 1`", f"{n_maps / t1:.1f} maps/s ({t1:.1f} s, {ok} solved)"),
        (f"batch, the same maps, `--jobs 2`", f"{n_maps / t2:.1f} maps/s ({t2:.1f} s); run folders equal: {same}"),
        ("batch speed-up, `--jobs 2` / `--jobs 1`", f"{t1 / t2:.2f}×"),
    ]


def learner_rates() -> list[tuple[str, str]]:
    from gridwalk.grid import BUILTIN_MAPS, Grid
    from gridwalk.learn.gym_loop import gym_chunk
    from gridwalk.learn.qlearning import QLearningConfig, train

    grid = Grid(BUILTIN_MAPS["8x8"])
    cfg = QLearningConfig(episodes=200, ties="random", seed=3, time_limit=200)  # 200 000 env steps
    train(grid, dataclasses.replace(cfg, episodes=1))  # compile / load the kernel first
    t0 = time.perf_counter()
    q_fast, h = train(grid, cfg)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    q_gym, _ = train(grid, cfg, gym_chunk)
    t_gym = time.perf_counter() - t0
    steps = int(h.steps.sum())
    same = q_fast.tobytes() == q_gym.tobytes()
    return [
        ("Gymnasium-loop learner (8×8, 200 000 steps)", f"{steps / t_gym / 1e3:.0f} k steps/s"),
        ("compiled learner, identical work", f"{steps / t_fast / 1e6:.1f} M steps/s; Q-tables equal: {same}"),
        ("compiled / Gymnasium loop", f"{t_gym / t_fast:.0f}×"),
    ]


def big_maps(sizes, holes, work: Path) -> list[tuple[str, str]]:
    out = []
    for size in sizes:
        for p in holes:
            path = work / f"big{size}_{p}.txt"
            path.write_text("\n".join(random_map(size, p, size, corners=True)) + "\n")
            run_dir = work / f"run{size}_{p}"
            t = timed([*GRIDWALK, "run", "--map", str(path), "--out", str(run_dir), "--no-report"], work)
            t_report = timed([*GRIDWALK, "run", "--map", str(path), "--out", str(run_dir) + "r"], work)
            try:
                plan = json.loads((run_dir / "plan.json").read_text())
                ok = plan["route_length"] == plan["shortest_length"] and (Path(str(run_dir) + "r") / "report").is_dir()
                what = (f"{t:.1f} s ({t_report:.1f} s with report/); route {plan['route_length']}"
                        f"{' = ' if ok else ' != '}shortest {plan['shortest_length']}, {plan['episodes_used']} "
                        f"episodes; q_table.csv {(run_dir / 'q_table.csv').stat().st_size / 1e6:.0f} MB")
            except FileNotFoundError:
                what = f"{t:.1f} s; FAILED (no plan.json)"
            out.append((f"`gridwalk run`, {size}×{size}, {round(p * 100)} % holes, corner to corner", what))
            print(f"  {out[-1][0]}: {out[-1][1]}", file=sys.stderr, flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--maps", type=int, default=200)
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024])
    ap.add_argument("--holes", type=float, nargs="+", default=[0.2, 0.25, 0.3])
    args = ap.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="gw-bench-scale-") as tmp:
        work = Path(tmp)
        subprocess.run([*GRIDWALK, "run", "--map", "4x4", "--out", str(work / "warm")], check=True,
                       stdout=subprocess.DEVNULL)  # a warm compile cache, as the targets say
        rows = batch_rates(args.maps, work) + learner_rates() + big_maps(args.sizes, args.holes, work)
    print(f"cores: {len(os.sched_getaffinity(0))}; load average at the start {load:.1f}, at the end "
          f"{os.getloadavg()[0]:.1f} (other work on the machine slows every figure)")
    print("| measurement | result |\n|---|---|")
    for k, v in rows:
        print(f"| {k} | {v} |")


if __name__ == "__main__":
    main()

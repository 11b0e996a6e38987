"""Cold-process time of `gridwalk run` on the paper map (target <= 3 s on a 2-core machine), and the
learner's speed. Not a test: run it with `make bench` or `.venv/bin/python bench/bench_run.py [--runs N]`."""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "examples" / "maps" / "paper_4x4.txt"


def cold_runs(n: int, env: dict) -> list[float]:
    exe = Path(sys.executable).with_name("gridwalk")
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            t0 = time.perf_counter()
            subprocess.run([str(exe), "run", "--map", str(MAP), "--out", f"{tmp}/r{i}"], check=True,
                           stdout=subprocess.DEVNULL, env=env)
            times.append(time.perf_counter() - t0)
    return times


def learner_speed() -> str:
    from gridwalk.grid import BUILTIN_MAPS, Grid
    from gridwalk.learn.qlearning import QLearningConfig, train

    out = []
    for name, cfg in (("4x4", QLearningConfig()), ("8x8", QLearningConfig(episodes=5000, init="optimistic"))):
        g = Grid(BUILTIN_MAPS[name])
        train(g, QLearningConfig(episodes=1))  # compile / load the cache
        t0 = time.perf_counter()
        _, h = train(g, cfg)
        dt = time.perf_counter() - t0
        out.append(f"{name}: {h.steps.sum() / dt / 1e6:.1f} M env steps/s ({cfg.episodes} episodes in {dt:.3f} s)")
    return "; ".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        first = cold_runs(1, env)[0]
    warm = cold_runs(args.runs, dict(os.environ))
    print(f"gridwalk run, paper map, fresh process, empty numba cache: {first:.2f} s")
    print(f"gridwalk run, paper map, fresh process, warm cache: median {statistics.median(warm):.2f} s, "
          f"min {min(warm):.2f} s, max {max(warm):.2f} s over {len(warm)} runs (target <= 3 s)")
    print("learner:", learner_speed())
    print(f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}")


if __name__ == "__main__":
    main()

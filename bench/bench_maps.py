"""How `--episodes auto` scales: random maps (20 % holes) of growing size, the attempts each needed and the
time they took. Not a test: `.venv/bin/python bench/bench_maps.py [--maps N] [--sizes 8 16 ...]`."""

from __future__ import annotations

import argparse
import collections
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from samples import random_rows  # noqa: E402

from gridwalk.config import RunConfig  # noqa: E402
from gridwalk.grid import Grid  # noqa: E402
from gridwalk.learn.budget import learn  # noqa: E402
from gridwalk.pipeline import learner_config  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 16, 32, 64, 128])
    ap.add_argument("--holes", type=float, default=0.2)
    args = ap.parse_args()
    for size in args.sizes:
        rng = random.Random(size)
        outcomes: collections.Counter = collections.Counter()
        seconds = []
        while len(seconds) < args.maps:
            grid = Grid(random_rows(rng, size, size, args.holes))
            if grid.shortest_length() is None:
                continue
            t0 = time.perf_counter()
            out = learn(grid, learner_config(RunConfig(map="bench"), grid), "auto", RunConfig.max_episodes)
            seconds.append(time.perf_counter() - t0)
            outcomes[f"{out.learner.episodes} {out.learner.init}" if out.ok else "failed"] += 1
        print(f"{size:4d}x{size:<4d} {dict(sorted(outcomes.items()))}  median {sorted(seconds)[len(seconds) // 2]:.2f} s,"
              f" max {max(seconds):.2f} s a map", flush=True)


if __name__ == "__main__":
    main()

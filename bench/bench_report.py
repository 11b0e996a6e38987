"""How long the report takes: `gridwalk run` on the paper map warm with and without the report (target
<= 1.5 s with it), and `gridwalk report` on the paper map and on open 256 x 256 and 1024 x 1024 maps (target
< 10 s). Not a test: `.venv/bin/python bench/bench_report.py [--runs N] [--no-1024]`."""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "examples" / "maps" / "paper_4x4.txt"
EXE = Path(sys.executable).with_name("gridwalk")


CPU: list[float] = []  # CPU seconds (user + sys) of the last call, its helper process included


def timed(args: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([str(EXE), *args], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall


def open_map(path: Path, n: int) -> None:
    rows = ["S" + "F" * (n - 1)] + ["F" * n] * (n - 2) + ["F" * (n - 1) + "G"]
    path.write_text("\n".join(rows) + "\n")


def median(xs: list[float]) -> str:
    cpu = CPU[-len(xs):]
    return (f"median {statistics.median(xs):.2f} s (min {min(xs):.2f}, max {max(xs):.2f}, n={len(xs)}); "
            f"CPU {statistics.median(cpu):.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--no-1024", action="store_true", help="skip the 1024 x 1024 map (about a minute)")
    args = ap.parse_args()
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        timed(["run", "--map", str(MAP), "--out", str(t / "warm")])  # numba cache and page cache warm
        for flag in ([], ["--no-report"]):
            xs = [timed(["run", "--map", str(MAP), "--out", str(t / f"p{i}"), *flag]) for i in range(args.runs)]
            print(f"gridwalk run, paper map {' '.join(flag) or '(with the report)'}: {median(xs)}")
        xs = [timed(["report", str(t / "p0")]) for _ in range(args.runs)]
        print(f"gridwalk report, paper map: {median(xs)}")
        for n in (256,) + (() if args.no_1024 else (1024,)):
            open_map(t / f"open{n}.txt", n)
            run_s = timed(["run", "--map", str(t / f"open{n}.txt"), "--out", str(t / f"o{n}"), "--no-report"])
            xs = [timed(["report", str(t / f"o{n}")]) for _ in range(3)]
            print(f"gridwalk report, open {n}x{n} map: {median(xs)}  (the run itself: {run_s:.1f} s)")


if __name__ == "__main__":
    main()

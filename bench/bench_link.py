"""Soak of the serial link: N seeded streams of random plans through the fault-injecting proxy into the
virtual robot (the real firmware in simavr on a pty), each judged from the PWM trace: every primitive call ran
exactly once and in order, or the stream stopped with a clear error and the robot holds a resumable state.

    python bench/bench_link.py --runs 1000 [--seed S] [--jobs 2]

The robot uses the shipped profile with every move 5-12x shorter (the protocol does not care how long a call
takes). Ends with one line: `link: N runs, C completed, E stopped with an error, S skipped, D doubled`."""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "link"))

FAULTS = dict(drop=0.004, corrupt=0.004, duplicate=0.004, reorder=0.004, delay=0.004, delay_ms=(5, 80),
              cut_every_s=3.0, cut_s=(0.1, 0.5))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2, help="streams at once (each is one simavr process)")
    ap.add_argument("--max-steps", type=int, default=3)
    args = ap.parse_args()
    if args.runs < 1 or args.jobs < 1:
        print("error: --runs and --jobs must be >= 1", file=sys.stderr)
        return 2
    from linkhelpers import build_elf, fast_profile, fwmod

    from gridwalk.link.proxy import Faults
    from gridwalk.link.soak import run_trial
    from gridwalk.link.tables import tables_hash

    tmp = Path(tempfile.mkdtemp(prefix="gw-bench-link-"))
    prof = fast_profile(tmp)
    elf = build_elf(tmp / "fw", prof, plan=[{"primitive": "turn_right", "count": 1}])
    harness = fwmod.harness(tmp / "harness")
    h = tables_hash(prof)
    faults = Faults(**FAULTS)
    t0 = time.monotonic()

    def one(i: int):
        t = run_trial(elf, harness, tmp / f"r{i}", prof, h, args.seed * 1_000_003 + i, faults,
                      give_up_after=3.0, max_steps=args.max_steps)
        if t.verdict not in ("skipped", "doubled"):
            shutil.rmtree(tmp / f"r{i}", ignore_errors=True)  # kept only for a run to look at
        return t

    counts = {"completed": 0, "error": 0, "skipped": 0, "doubled": 0}
    resent = reconnects = 0
    not_resumable = []
    done = 0
    with ThreadPoolExecutor(args.jobs) as ex:
        for t in ex.map(one, range(args.runs)):
            done += 1
            counts[t.outcome] += 1
            if t.verdict in ("skipped", "doubled"):
                counts[t.verdict] += 1
                print(f"  run seed {t.seed}: {t.verdict}: {t.plan} ({t.error})", flush=True)
            if t.outcome == "error" and t.final_state not in ("done", "unfinished", "paused", "stopped", "idle"):
                not_resumable.append(t)
                print(f"  run seed {t.seed}: stopped with robot state {t.final_state!r}", flush=True)
            resent += t.resent
            reconnects += t.reconnects
            if done % 50 == 0:
                print(f"  {done}/{args.runs} runs, {time.monotonic() - t0:.0f} s", flush=True)
    wall = time.monotonic() - t0
    print(f"faults per byte and direction: drop, corrupt, duplicate, reorder, delay {FAULTS['drop']}; a cut of "
          f"{FAULTS['cut_s'][0]}-{FAULTS['cut_s'][1]} s every {FAULTS['cut_every_s']} s on average")
    print(f"{args.runs} runs in {wall:.0f} s ({wall / args.runs:.2f} s per run, {args.jobs} at once); frames resent "
          f"{resent}, reconnects {reconnects}, errors without a resumable robot {len(not_resumable)}")
    print(f"link: {args.runs} runs, {counts['completed']} completed, {counts['error']} stopped with an error, "
          f"{counts['skipped']} skipped, {counts['doubled']} doubled")
    return 0 if counts["skipped"] == counts["doubled"] == 0 and not not_resumable else 1


if __name__ == "__main__":
    sys.exit(main())

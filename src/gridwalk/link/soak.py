"""Seeded streams of random plans through the fault proxy into the virtual robot, each judged from what the
servos received: every primitive call ran exactly once and in order, or the stream stopped with an error and
the robot holds a resumable state. Used by the tests (a few runs) and bench/bench_link.py (1000)."""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gridwalk.link import proto
from gridwalk.link.client import Link, LinkError, stream_plan
from gridwalk.link.proxy import FaultProxy, Faults
from gridwalk.link.virtual import VirtualRobot
from gridwalk.primitives import PRIMITIVES


def call_streams(profile) -> dict[str, np.ndarray]:
    """The counts (joint order) one call of each primitive writes after the neutral pose it starts from."""
    from gridwalk.robot import gait_poses

    return {p: np.asarray(gait_poses(profile, p).counts)[1:] for p in PRIMITIVES}


def calls_in_trace(trace: Path, profile) -> list[str]:
    """Every whole gait call in a PWM trace, in order. Poses that are no whole call (a call cut by a stop or a
    reset, a stand move back to neutral, the power-up soft start) are skipped; a call counts only if all its
    poses appear in a row (each within the 1 count that the UNO's float and Python's double may differ by)."""
    from gridwalk.simcheck import read_trace

    _, poses = read_trace(trace)
    ch = list(profile.servos.channel)
    got = np.array([[p[c] for c in ch] for p in poses], dtype=np.int64).reshape(-1, len(ch))
    streams = call_streams(profile)
    out, i = [], 0
    while i < len(got):
        for name, s in streams.items():
            if i + len(s) <= len(got) and np.abs(got[i:i + len(s)] - s).max() <= 1:
                out.append(name)
                i += len(s)
                break
        else:
            i += 1
    return out


def expected_calls(plan: list[dict]) -> list[str]:
    return [s["primitive"] for s in plan for _ in range(int(s["count"]))]


def judge(calls: list[str], expected: list[str]) -> str:
    """"ok" (all, once, in order), "prefix" (the first k, once, in order), "doubled" or "skipped"."""
    if calls == expected:
        return "ok"
    if len(calls) < len(expected) and calls == expected[:len(calls)]:
        return "prefix"
    # the first difference tells: a call that comes again, or one that is missing
    i = next((k for k, (a, b) in enumerate(zip(calls, expected)) if a != b), min(len(calls), len(expected)))
    if len(calls) > len(expected) or (i > 0 and i < len(calls) and calls[i] == expected[i - 1]):
        return "doubled"
    return "skipped"


def random_plan(rng: random.Random, max_steps: int = 3, max_count: int = 2) -> list[dict]:
    return [{"primitive": rng.choice(PRIMITIVES), "count": rng.randint(1, max_count)}
            for _ in range(rng.randint(1, max_steps))]


@dataclass
class Trial:
    seed: int
    plan: list[dict]
    outcome: str      # "completed" or "error"
    verdict: str      # judge(): ok / prefix / doubled / skipped
    error: str
    seconds: float
    resent: int
    reconnects: int
    final_state: str


def run_trial(elf: Path, harness: Path, out: Path, profile, tables_hash: int, seed: int,
              faults: Faults, ack_timeout: float = 0.1, give_up_after: float = 4.0,
              max_steps: int = 3, max_count: int = 2) -> Trial:
    """One stream of a random plan (from `seed`) through a fault proxy into a fresh virtual robot."""
    rng = random.Random(seed)
    plan = random_plan(rng, max_steps, max_count)
    words = proto.plan_words(plan)
    t0 = time.monotonic()
    vr = VirtualRobot(elf, out, harness).start()
    proxy = None
    err, outcome = "", "completed"
    link = None
    try:
        proxy = FaultProxy(vr.port, faults, seed=seed)
        link = Link(proxy.port, ack_timeout=ack_timeout, tries=4)
        try:
            link.connect()
            stream_plan(link, words, tables_hash, give_up_after=give_up_after, poll_s=0.05, rng=rng)
        except LinkError as e:
            outcome, err = "error", str(e)
        stats = dict(link.stats)
    finally:
        if link is not None:
            link.close()
        if proxy is not None:
            proxy.close()
    final = ""
    if outcome == "error":
        # what the robot holds now, asked without faults: a walk the host lost goes on to its end; then the
        # robot must be done, or resumable, or not started
        try:
            clean = Link(vr.port, ack_timeout=0.3, tries=5)
            clean.connect()
            end = time.monotonic() + 30
            st = clean.status()
            while st.state in (proto.State.RUNNING, proto.State.MOVING) and time.monotonic() < end:
                clean.pump(0.05)
                st = clean.status()
            clean.close()
            final = st.state.name.lower() if hasattr(st.state, "name") else str(st.state)
        except LinkError as e:
            final = f"unreachable ({e})"
    vr.stop()
    verdict = judge(calls_in_trace(out / "trace.csv", profile), expected_calls(plan))
    return Trial(seed, plan, outcome, verdict, err, time.monotonic() - t0, stats["resent"], stats["reconnects"],
                 final)

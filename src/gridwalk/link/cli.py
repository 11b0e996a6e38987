"""`gridwalk stream RUN_DIR --port PORT` and `gridwalk robot status|do --port PORT`. The protocol is in
docs/protocol.md; the virtual robot (`gridwalk firmware sim RUN_DIR --pty`) is gridwalk.link.virtual."""

from __future__ import annotations

import math
import random
import sys
import time

from gridwalk.errors import UserError

TERMINAL = ("error:", "status:", "help:", "done", "stopped", "paused", "ok stop", "ok pause", "jog")


def _positive_float(name: str, v: float) -> float:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise UserError(f"{name}: {v} is not a positive number of seconds")
    return float(v)


def _run_plan(run_dir: str):
    from gridwalk import firmware as fwmod
    from gridwalk.export.tables_hash import tables_hash
    from gridwalk.link import proto
    from gridwalk.robot import load_profile
    from gridwalk.runs import read_run_plan

    run, plan = read_run_plan(run_dir)
    pj = run / "plan.json"
    try:
        plan = plan["motion"]
        words = proto.plan_words(plan)
    except (ValueError, KeyError, TypeError) as e:
        raise UserError(f"{pj}: not a gridwalk motion plan ({e})") from None
    if not words:
        raise UserError(f"{pj}: the motion plan is empty")
    return plan, words, tables_hash(load_profile(fwmod.run_profile(run)))


def cmd_stream(args) -> int:
    from gridwalk.link.client import Link, stream_plan

    t_start = time.monotonic()
    timeout = _positive_float("--timeout", args.timeout)
    ack = _positive_float("--ack-timeout", args.ack_timeout)
    if args.resume and args.restart:
        raise UserError("stream: --resume and --restart exclude each other")
    plan, words, thash = _run_plan(args.run_dir)
    total = sum(int(s["count"]) for s in plan)
    show = _progress(len(plan), total)
    link = Link(args.port, ack_timeout=ack, on_text=None)
    try:
        link.connect()
        t_link = time.monotonic()
        res = stream_plan(link, words, thash, resume=args.resume, restart=args.restart, give_up_after=timeout,
                          on_progress=show.update, rng=random.Random())
    finally:
        show.close()
        link.close()
    first = "n/a" if res.first_step_s is None else f"{t_link - t_start + res.first_step_s:.2f} s"
    print(f"streamed {len(plan)} steps ({total} calls) to {args.port} "
          f"({'uploaded' if res.uploaded else 'already on the robot'}): first step {first} after the command "
          f"started, done after {time.monotonic() - t_start:.1f} s; resumed {res.resumed}x, frames sent "
          f"{res.stats['sent']}, resent {res.stats['resent']}, reconnects {res.stats['reconnects']}")
    return 0


class _progress:
    """A rich progress bar per step on a terminal, else one line per step."""

    def __init__(self, n_steps: int, total_calls: int):
        self.n, self.total, self.last = n_steps, total_calls, None
        self.bar = None
        if sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), console=Console(stderr=True), transient=False)
            self.bar.start()
            self.task = self.bar.add_task("waiting for the robot", total=total_calls)

    def update(self, st) -> None:
        step = min(st.step + 1, st.n_steps)
        desc = f"step {step}/{st.n_steps} {st.state.name.lower() if hasattr(st.state, 'name') else st.state}"
        if self.bar is not None:
            self.bar.update(self.task, completed=st.done_calls, description=desc)
        elif (st.state, step) != self.last:  # a pipe or a log: one line per step and state
            print(f"{desc}: {st.done_calls}/{st.total_calls} calls", flush=True)
        self.last = (st.state, step)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def cmd_robot_status(args) -> int:
    from gridwalk.link.client import Link

    link = Link(args.port, ack_timeout=_positive_float("--ack-timeout", args.ack_timeout))
    try:
        info = link.connect()
        st = link.status()
    finally:
        link.close()
    step = min(st.step + 1, st.n_steps)
    state = st.state.name.lower() if hasattr(st.state, "name") else str(st.state)
    source = st.source.name.lower() if hasattr(st.source, "name") else str(st.source)
    print(f"firmware {'.'.join(map(str, info.firmware))}, link protocol {info.proto}, robot tables "
          f"{info.tables_hash:08x}, EEPROM holds {info.max_steps} steps")
    print(f"plan: {source}, crc {st.plan_crc:04x}, {st.n_steps} steps, {st.total_calls} calls")
    print(f"state: {state} at step {step}/{st.n_steps}, call {st.call_in_step + 1}; "
          f"{st.done_calls}/{st.total_calls} calls done (run {st.run_id})")
    return 0


def cmd_robot_do(args) -> int:
    from gridwalk.link.client import Link

    command = " ".join(args.command.split())
    if not command or len(command) > 18 or not all(0x20 <= ord(c) < 0x7F for c in command):
        raise UserError(f"do: {args.command!r} is not a line-mode command (try help)")
    timeout = _positive_float("--timeout", args.timeout)
    link = Link(args.port, ack_timeout=_positive_float("--ack-timeout", args.ack_timeout))
    lines: list[str] = []
    link.on_text = lambda t: lines.append(t)
    try:
        link.connect()  # checks the firmware's protocol version first
        lines.clear()
        link.ser.write(command.encode("ascii") + b"\n")
        end = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < end:
            link.pump(0.05)
            while seen < len(lines):
                ln = lines[seen]
                seen += 1
                print(ln, flush=True)
                if ln.startswith(TERMINAL):
                    if ln.startswith("error:"):
                        raise UserError(f"the robot answered: {ln[6:].strip()}")
                    return 0
        raise UserError(f"do {command!r}: no final answer from the robot within {timeout:g} s")
    finally:
        link.close()


def register(subparsers) -> None:
    st = subparsers.add_parser("stream", help="send a run's plan to the robot over USB serial, start it, follow it")
    st.add_argument("run_dir", metavar="RUN_DIR")
    st.add_argument("--port", required=True, help="serial port of the robot, e.g. /dev/ttyACM0 (or a pty)")
    st.add_argument("--resume", action="store_true", help="continue the robot's unfinished walk of this plan")
    st.add_argument("--restart", action="store_true", help="walk this plan from step 1 even if it is unfinished")
    st.add_argument("--timeout", type=float, default=60.0, help="give up after this many seconds without the robot")
    st.add_argument("--ack-timeout", type=float, default=0.5, help="seconds to wait for one answer (default 0.5)")
    st.set_defaults(func=cmd_stream)


def register_robot(sub) -> None:
    s = sub.add_parser("status", help="what the robot on PORT holds and does (firmware, plan, progress)")
    s.add_argument("--port", required=True, help="serial port of the robot")
    s.add_argument("--ack-timeout", type=float, default=0.5)
    s.set_defaults(func=cmd_robot_status)
    d = sub.add_parser("do", help='one line-mode command on the robot: "f 9", "l 10", "r 9", "b 3", stop, ...')
    d.add_argument("command", help="the command line, e.g. 'f 9'")
    d.add_argument("--port", required=True, help="serial port of the robot")
    d.add_argument("--timeout", type=float, default=900.0, help="seconds to wait for the final answer")
    d.add_argument("--ack-timeout", type=float, default=0.5)
    d.set_defaults(func=cmd_robot_do)

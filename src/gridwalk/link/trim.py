"""`gridwalk robot trim --port P [--profile IN] --out OUT.toml`: servo trims measured on the robot.

The robot runs firmware built from IN (`gridwalk calibrate neutral --profile IN --out RUN_DIR`, flashed), so
it stands in IN's neutral pose with IN's trims. The firmware's line mode jogs one servo at a time from there
(`j SERVO DEG`: an absolute offset in servo degrees, inside the profile's trim range, clamped to the servo
limits, at the servo speed limit; `stop` goes back to neutral; a reset drops the jog). When every leg is
straight and square, the offsets the robot acknowledges are added to IN's trims and written to a NEW profile
(`[servos] trim_deg`, range kept, source "measured with gridwalk robot trim on DATE"): new trim = old trim +
jog. Firmware built from it stands in the trimmed neutral.

Three ways to drive it: interactive on a terminal (select a servo, `+`/`-` steps or a typed offset, `accept`),
the same commands from stdin when stdin is not a terminal (a script, ending in `accept`), or `--set
LF.alpha=+3.5` (repeatable) for offsets measured already. Nothing is written unless the jog is accepted.
"""

from __future__ import annotations

import contextlib
import math
import re
import sys
import time
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path
from typing import Callable

from gridwalk.errors import UserError
from gridwalk.robot.profile import JOINT_NAMES, LEG_NAMES, N_JOINTS, SERVO_NAMES

# The firmware's acknowledgement: "jog LF.alpha +3.5[ (servo limit)]: offsets o0 .. o11", or "jog: offsets ..."
ACK = re.compile(r"^jog(?: (?P<name>\S+) (?P<off>[+-]?\d+\.\d)(?P<limit> \(servo limit\))?)?: offsets"
                 r"(?P<all>(?: [+-]?\d+\.\d){12})$")
STEP_DEG = 0.5  # one `+` or `-`: a little more than one PWM count of the paper robot (0.4 deg)


def servo_index(text: str) -> int:
    """A servo by joint index (0..11), short name ("LF.alpha", any case) or long name ("left-front.alpha")."""
    t = text.strip()
    if t.isdigit() and int(t) < N_JOINTS:
        return int(t)
    low = t.lower()
    for j, name in enumerate(SERVO_NAMES):
        leg, joint = LEG_NAMES[j // 3], JOINT_NAMES[j % 3]
        if low in (name.lower(), f"{leg}.{joint}"):
            return j
    raise UserError(f"no servo {text!r} (0..11, or {SERVO_NAMES[0]} .. {SERVO_NAMES[-1]}: legs LF LR RF RR, "
                    f"joints alpha beta gamma)")


def _degrees(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise UserError(f"{what}: {text!r} is not a number of degrees")
    return round(v, 1)  # the firmware jogs in tenths of a degree


def _fmt(v: float) -> str:
    return f"{v:+.1f}" if round(v, 1) else "0.0"


class Refused(UserError):
    """The robot (or the profile's range) refused one jog; the session goes on."""


def check_jog(profile, j: int, off: float) -> None:
    """Refuses a jog of servo j by `off` deg whose trim the profile would refuse (its range, or neutral + trim past
    a servo limit), with the firmware's own bounds (RobotProfile.jog_bounds_tenths, the numbers of gw_profile.h)."""
    allowed, limits = profile.jog_bounds_tenths()
    trim = float(profile.servos.trim_deg[j])
    t, new = round(off * 10), round(trim + off, 3)
    rng = profile.trim_range_deg or (-180.0, 180.0)
    if not allowed[j][0] <= t <= allowed[j][1]:
        raise Refused(f"{SERVO_NAMES[j]} {_fmt(off)}: the trim would be {_fmt(new)} deg, outside the "
                      f"profile's range {rng[0]:g}..{rng[1]:g} ([servos] trim_deg)")
    if not limits[j][0] <= t <= limits[j][1]:
        s = profile.servos
        raise Refused(f"{SERVO_NAMES[j]} {_fmt(off)}: neutral + trim would be {s.neutral_deg[j] + new:g} deg, "
                      f"outside the servo limits {s.min_deg[j]:g}..{s.max_deg[j]:g}")


@dataclass
class Trimmer:
    """The profile's trims and the robot's jog, one servo at a time. `link` is a connected gridwalk Link."""

    link: object
    profile: object
    reply_s: float = 2.0
    offsets: list[float] = field(default_factory=lambda: [0.0] * N_JOINTS)
    lines: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.link.on_text = self.lines.append

    # --- what the profile allows ---
    def trim(self, j: int) -> float:
        return float(self.profile.servos.trim_deg[j])

    def check(self, j: int, off: float) -> None:
        check_jog(self.profile, j, off)

    # --- the robot ---
    def _say(self, line: str, want) -> str:
        """Sends one line-mode command; returns the first answer line `want` accepts (or an error line)."""
        self.link.pump(0.01)  # what came before this command is not its answer
        self.lines.clear()
        try:
            self.link.ser.write(line.encode("ascii") + b"\n")
        except Exception as e:
            from gridwalk.link.client import LinkLost

            raise LinkLost(f"port {self.link.port}: {e}") from None
        end = time.monotonic() + self.reply_s
        while time.monotonic() < end:
            self.link.pump(0.02)
            for ln in self.lines:
                if ln.startswith("error:") or want(ln):
                    return ln
        from gridwalk.link.client import LinkError

        raise LinkError(f"the robot on {self.link.port} did not answer {line!r} within {self.reply_s:g} s "
                        f"(firmware without the jog? flash firmware of this gridwalk version)")

    def _offsets_of(self, ln: str) -> re.Match:
        m = ACK.match(ln)
        if not m:
            raise Refused(f"the robot answered: {ln[6:].strip() if ln.startswith('error:') else ln}")
        self.offsets = [float(v) for v in m.group("all").split()]
        return m

    def query(self) -> list[float]:
        ln = self._say("j", lambda ln: ln.startswith("jog: offsets"))
        if ln.startswith("error: unknown command"):
            from gridwalk.link.client import LinkError

            raise LinkError("the robot's firmware has no servo jog: flash firmware of this gridwalk version "
                            "(gridwalk calibrate neutral --out RUN_DIR, then gridwalk firmware flash RUN_DIR)")
        self._offsets_of(ln)
        return list(self.offsets)

    def jog(self, j: int, off: float) -> tuple[float, bool]:
        """Servo j to neutral + off (deg); returns the offset the robot took and whether a limit clamped it."""
        off = round(off, 1)
        self.check(j, off)
        m = self._offsets_of(self._say(f"j {j} {off:.1f}", lambda ln: ACK.match(ln) is not None))
        return self.offsets[j], bool(m.group("limit"))

    def cancel(self) -> None:
        """Every offset back to 0: the robot walks back to neutral (the firmware's `stop`)."""
        self._say("stop", lambda ln: ln.startswith(("ok stop", "stopped")))
        self.offsets = [0.0] * N_JOINTS

    def new_trims(self) -> list[float]:
        return [round(self.trim(j) + self.offsets[j], 3) for j in range(N_JOINTS)]


def connect(port: str, profile, ack_timeout: float):
    """A Link to the robot, checked: firmware of these robot tables (so its neutral is the profile's), standing."""
    from gridwalk.export.tables_hash import tables_hash
    from gridwalk.link.client import Link, LinkError
    from gridwalk.link.proto import State

    link = Link(port, ack_timeout=ack_timeout)
    try:
        info = link.connect()
        want = tables_hash(profile)
        if info.tables_hash != want:
            raise LinkError(f"the robot's firmware was built for other robot tables (hash {info.tables_hash:08x}, "
                            f"the profile gives {want:08x}): its neutral pose is not this profile's; flash "
                            f"`gridwalk calibrate neutral --profile PROFILE --out RUN_DIR` first")
        st = link.status()
        end = time.monotonic() + 3.0  # the neutral firmware's own stand call, just after power-on, ends soon
        while st.state in (State.RUNNING, State.MOVING) and time.monotonic() < end:
            link.pump(0.2)
            st = link.status()
        if st.state in (State.RUNNING, State.MOVING):
            raise LinkError("the robot is walking: stop it first (gridwalk robot do stop --port ...)")
        if st.state == State.FAULT:
            raise LinkError("the robot reports a servo-bus fault and waits in its safe state")
    except BaseException:
        link.close()
        raise
    return link


# ---------------------------------------------------------------------------------------------------------
# The new profile

def trimmed_profile_text(text: str, trims: list[float], moved: dict[int, float], source_name: str,
                         on: str) -> str:
    """The input profile's text with [servos] trim_deg replaced (range kept, a new source; comments and layout
    elsewhere kept when the text allows it), under gridwalk's first-line mark."""
    import tomllib

    from gridwalk.calibrate.fit import _drop_keys, _set_counts, stamped
    from gridwalk.robot.profile import profile_toml, set_value

    data = tomllib.loads(text)
    what = ", ".join(f"{SERVO_NAMES[j]} {_fmt(d)}" for j, d in sorted(moved.items())) or "no servo moved"
    source = f"measured with gridwalk robot trim on {on} (jogged from {source_name}'s trims: {what})"
    want = set_value(data, "servos.trim_deg", [float(t) for t in trims], source=source)
    new = _set_counts(text, "servos", {"trim_deg": want["servos"]["trim_deg"]})
    stale = stale_run_records(data, moved)
    for key in stale:  # walked with the old trims: a fit must not draw its line through them
        del want["calibration"][key]
    if stale and new is not None:
        new = _drop_keys(new, "calibration", stale)
    try:
        same = new is not None and tomllib.loads(new) == want
    except tomllib.TOMLDecodeError:
        same = False
    if not same:  # a layout the line surgery does not understand: the document anew (comments lost)
        new = profile_toml(want)
    return stamped(text, new, f"{source_name} trimmed on {on} by `gridwalk robot trim`")


# [calibration] records of measured runs that `calibrate fit` draws its next update through: a run walked with
# other trims says nothing about this robot, so a trim that moves a servo drops them (the next fit starts anew).
RUN_RECORDS = ("forward_yaw_runs", "turn_angle_runs")


def stale_run_records(data: dict, moved: dict[int, float]) -> list[str]:
    cal = data.get("calibration")
    return [k for k in RUN_RECORDS if moved and isinstance(cal, dict) and k in cal]


# ---------------------------------------------------------------------------------------------------------
# The session: interactive, scripted (stdin) or --set

HELP = """commands (one a line):
  SERVO            select a servo: LF.alpha .. RR.gamma, or #0 .. #11 (n / p: next / previous)
  + or -           jog the selected servo one step ({step:g} deg; ++ or --- for more steps); at a terminal
                   the up / down arrow keys do it at once, left / right select the previous / next servo
  DEG              offset of the selected servo from the profile's neutral, e.g. 3.5 or -2 (absolute)
  SERVO DEG        select SERVO (a name, or 0..11) and set its offset
  show             the offsets and the trims they give
  stop             every offset back to 0 (the robot returns to neutral)
  accept           write the new profile with trim = old trim + offset, and end
  quit             end without writing (the robot returns to neutral)"""


@dataclass
class Session:
    t: Trimmer
    out: Callable[[str], None] = print
    step: float = STEP_DEG
    strict: bool = False  # a script: a refused command ends the session (nothing written)
    sel: int = 0
    accepted: bool = False
    done: bool = False

    def status(self, j: int, clamped: bool = False) -> str:
        off = self.t.offsets[j]
        rng = self.t.profile.trim_range_deg
        return (f"{SERVO_NAMES[j]} (joint {j}, channel {self.t.profile.servos.channel[j]}): offset {_fmt(off)} deg, "
                f"trim {_fmt(self.t.trim(j))} -> {_fmt(self.t.trim(j) + off)}"
                + (f" (range {rng[0]:g}..{rng[1]:g})" if rng else "") + (" [servo limit]" if clamped else ""))

    def table(self) -> list[str]:
        rows = ["servo        joint  offset  trim -> new"]
        for j in range(N_JOINTS):
            mark = "*" if j == self.sel else " "
            rows.append(f"{mark}{SERVO_NAMES[j]:<11} {j:>5}  {_fmt(self.t.offsets[j]):>6}  "
                        f"{_fmt(self.t.trim(j)):>5} -> {_fmt(self.t.trim(j) + self.t.offsets[j])}")
        return rows

    def _jog(self, j: int, off: float) -> None:
        self.sel = j
        got, clamped = self.t.jog(j, off)
        self.out(self.status(j, clamped))

    def do(self, line: str) -> None:
        """One command; a refused jog is said and the session goes on."""
        words = line.replace("=", " ").split()
        if not words:
            return
        cmd = words[0].lower()
        try:
            if cmd in ("help", "?", "h"):
                self.out(HELP.format(step=self.step))
            elif cmd in ("accept", "a", "write", "w"):
                self.accepted = self.done = True
            elif cmd in ("quit", "q", "exit"):
                self.done = True
            elif cmd in ("show", "list", "l"):
                for row in self.table():
                    self.out(row)
            elif cmd in ("stop", "s"):
                self.t.cancel()
                self.out("every offset 0: the robot is back in neutral")
            elif cmd in ("n", "next", "p", "prev"):
                self.sel = (self.sel + (1 if cmd.startswith("n") else -1)) % N_JOINTS
                self.out(self.status(self.sel))
            elif len(words) == 1 and (set(cmd) <= {"+"} or set(cmd) <= {"-"}):
                n = len(cmd) if cmd[0] == "+" else -len(cmd)
                self._jog(self.sel, self.t.offsets[self.sel] + n * self.step)
            elif len(words) == 1 and re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)", cmd):
                self._jog(self.sel, _degrees(cmd, "offset"))
            elif len(words) == 1:
                self.sel = servo_index(words[0][1:] if words[0].startswith("#") else words[0])
                self.out(self.status(self.sel))
            elif len(words) == 2:
                self._jog(servo_index(words[0]), _degrees(words[1], f"offset of {words[0]}"))
            else:
                raise Refused(f"{line.strip()!r} is not a command (help lists them)")
        except UserError as e:
            from gridwalk.link.client import LinkError

            if self.strict or isinstance(e, LinkError):
                raise UserError(f"{line.strip()!r}: {e}; nothing written") from None
            self.out(f"refused: {e}")


def _parse_sets(items: list[str], profile) -> list[tuple[int, float]]:
    """--set SERVO=DEG items, each checked against the profile before the robot is touched."""
    out: list[tuple[int, float]] = []
    for item in items:
        name, sep, val = item.partition("=")
        if not sep:
            raise UserError(f"--set {item!r}: want SERVO=DEG, e.g. LF.alpha=+3.5")
        try:
            j = servo_index(name)
        except UserError as e:
            raise UserError(f"--set {item!r}: {e}") from None
        off = _degrees(val, f"--set {item!r}")
        try:
            check_jog(profile, j, off)
        except Refused as e:
            raise UserError(f"--set {item!r}: {e}") from None
        if any(k == j for k, _ in out):
            raise UserError(f"--set {item!r}: {SERVO_NAMES[j]} is set twice")
        out.append((j, off))
    return out


def cmd_robot_trim(args) -> int:
    from gridwalk.calibrate.fit import check_out, write_text_atomic
    from gridwalk.files import read_text
    from gridwalk.link.cli import _positive_float
    from gridwalk.robot import DEFAULT_PROFILE, check_profile, load_profile, parse_profile

    ack = _positive_float("--ack-timeout", args.ack_timeout)
    step = args.step
    if not (math.isfinite(step) and 0.1 <= step <= 5.0):
        raise UserError(f"--step: {step!r} is not 0.1..5 degrees")
    prof_path = Path(args.profile) if args.profile else Path(DEFAULT_PROFILE)
    out = Path(args.out)
    check_out(prof_path, out, tool="robot trim")
    text = read_text(prof_path, f"robot profile {prof_path}")
    profile = load_profile(prof_path)
    sets = _parse_sets(args.set or [], profile)
    on = date.today().isoformat()
    interactive = not sets and sys.stdin.isatty()
    say = _console_print() if interactive else (lambda s: print(s, flush=True))

    link = connect(args.port, profile, ack)
    t = Trimmer(link, profile, reply_s=max(1.0, 4 * ack))
    session = Session(t, out=say, step=step, strict=not interactive)
    written = False
    try:
        if any(t.query()):  # a jog left from before: start from neutral, so only this session's jog counts
            t.cancel()
            say("the robot held a jog from before: back to neutral first")
        if sets:
            for j, off in sets:
                got, clamped = t.jog(j, off)
                if clamped or abs(got - off) > 1e-9:
                    raise UserError(f"--set {SERVO_NAMES[j]}={off:g}: the servo limit stops it at {_fmt(got)} deg")
                say(session.status(j))
            session.accepted = True
        else:
            if interactive:
                say(f"robot trim on {args.port}: every servo stands in the neutral of {prof_path.name}. Jog one "
                    f"servo at a time until each leg is straight and square; `help` lists the commands.")
                say(session.status(0))
            with keys_at_once() if interactive else contextlib.nullcontext():
                while not session.done:
                    prompt = f"[{SERVO_NAMES[session.sel]} {_fmt(t.offsets[session.sel])}] > "
                    line = read_command(prompt) if interactive else sys.stdin.readline() or None
                    if line is None:  # the end of the input (Ctrl-D)
                        break
                    if not interactive and line.strip():
                        say(f"> {line.strip()}")
                    session.do(line)
            if not session.accepted:
                if interactive:
                    t.cancel()
                    say("nothing written; the robot is back in neutral")
                    return 1
                raise UserError("the commands ended without `accept`: nothing written (the robot returns to neutral)")
        t.query()  # the offsets the robot holds are the ones written
        moved = {j: off for j, off in enumerate(t.offsets) if off}
        new_text = trimmed_profile_text(text, t.new_trims(), moved, prof_path.name, on)
        import tomllib

        stale = stale_run_records(tomllib.loads(text), moved)

        check_profile(parse_profile(tomllib.loads(new_text), str(out)))  # it must load as a robot profile
        write_text_atomic(out, new_text)
        written = True
    except BaseException:
        if not written:  # nothing written: the jog is abandoned, back to neutral (best effort)
            try:
                if link.ser is not None and any(t.offsets):
                    t.cancel()
            except Exception:
                pass
        raise
    finally:
        link.close()
    trims = ", ".join(f"{SERVO_NAMES[j]} {_fmt(t.new_trims()[j])}" for j in moved) or "unchanged"
    print(f"wrote {out}: [servos] trim_deg = old trim + jog ({trims}). The robot holds the jog until it is reset; "
          f"next: gridwalk calibrate neutral --profile {out} --out RUN_DIR, flash it and check the legs")
    if stale:
        print(f"dropped [calibration] {', '.join(stale)}: those runs were walked with the old trims, so the next "
              f"`gridwalk calibrate fit` starts new records (measure a calibration run again with {out})")
    return 0


ARROWS = {b"A": "+", b"B": "-", b"C": "n", b"D": "p"}  # ESC [ A..D: up, down, right, left


class keys_at_once:
    """The terminal in cbreak mode for the whole session (keys one by one, echoed by read_command; Ctrl-C still
    interrupts), restored on the way out. Set once and at once (TCSANOW), so nothing typed ahead is lost."""

    def __enter__(self):
        import termios
        import tty

        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd, termios.TCSANOW)
        return self

    def __exit__(self, *exc):
        import termios

        termios.tcsetattr(self.fd, termios.TCSANOW, self.saved)


def read_command(prompt: str) -> str | None:
    """One command line from the terminal (in keys_at_once), with the arrow keys acting at once (up/down: + / -,
    right/left: next / previous servo) when nothing is typed yet; None at the end of the input."""
    import os
    import select

    fd = sys.stdin.fileno()
    out = sys.stdout
    out.write(prompt)
    out.flush()
    buf = ""
    try:
        while True:
            ch = os.read(fd, 1)
            if not ch or (ch == b"\x04" and not buf):
                out.write("\n")
                return None
            if ch == b"\x1b":  # an escape sequence: an arrow key, or nothing we know
                seq = b""
                while len(seq) < 2 and select.select([fd], [], [], 0.05)[0]:
                    seq += os.read(fd, 1)
                key = ARROWS.get(seq[1:]) if seq[:1] == b"[" else None
                if key and not buf:
                    out.write(key + "\n")
                    return key
            elif ch in (b"\r", b"\n"):
                out.write("\n")
                return buf
            elif ch in (b"\x7f", b"\x08"):
                if buf:
                    buf = buf[:-1]
                    out.write("\b \b")
            elif b" " <= ch < b"\x7f":
                buf += ch.decode("ascii")
                out.write(buf[-1])
            out.flush()
    finally:
        out.flush()


def _console_print():
    try:
        from rich.console import Console
    except ImportError:
        return lambda s: print(s, flush=True)
    con = Console(highlight=False)
    return lambda s: con.print(s, markup=False)


def register(sub) -> None:
    t = sub.add_parser("trim", help="jog one servo at a time from neutral and write the trims to a new profile")
    t.add_argument("--port", required=True, help="serial port of the robot (firmware of --profile, e.g. from "
                   "gridwalk calibrate neutral)")
    t.add_argument("--profile", default=None, help="the robot profile the robot's firmware was built from "
                   "(default: the paper's quadruped)")
    t.add_argument("--out", required=True, help="the new profile to write (never the input)")
    t.add_argument("--set", action="append", metavar="SERVO=DEG", help="an offset measured already, e.g. "
                   "LF.alpha=+3.5 (repeatable; no prompt: jog them, then write)")
    t.add_argument("--step", type=float, default=STEP_DEG, help=f"degrees of one + or - (default {STEP_DEG:g})")
    t.add_argument("--ack-timeout", type=float, default=0.5, help="seconds to wait for one answer (default 0.5)")
    t.set_defaults(func=cmd_robot_trim)

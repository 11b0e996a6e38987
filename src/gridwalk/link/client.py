"""The host side of the link: a request/acknowledge client over a serial port and `stream_plan`, which sends a
plan, starts it, follows the robot's progress and, when the link or the robot drops out, reconnects and resumes.

Every request is sent stop-and-wait (one frame in flight, so the robot's 64-byte receive buffer never overflows
while it writes EEPROM) with a sequence number; an unanswered request is sent again with the same number, and
the robot answers a repeat from its cache without doing it twice. RUN carries a run id that the robot keeps in
EEPROM, so even a RUN repeated across a robot reset never walks the plan from step 1 twice.
"""

from __future__ import annotations

import random
import struct
import time
from dataclasses import dataclass, field
from typing import Callable

from gridwalk.errors import UserError
from gridwalk.link import proto
from gridwalk.link.proto import T, Frame, FrameReader, HelloInfo, Nack, State, Status


class LinkError(UserError):
    """The link failed in a way the user must hear about (one line)."""


class NackError(LinkError):
    def __init__(self, ftype: int, reason: int, detail: int):
        self.ftype, self.reason, self.detail = ftype, reason, detail
        name = Nack(reason).name if reason in Nack._value2member_map_ else str(reason)
        super().__init__(f"the robot refused {T(ftype).name if ftype in T._value2member_map_ else ftype}: "
                         f"{name.lower().replace('_', ' ')} (detail {detail})")


class LinkLost(LinkError):
    pass


def open_serial(port: str, baud: int = proto.BAUD, timeout: float = 0.02):
    """Opens `port` without resetting an UNO: DTR (and RTS) are set low before the port is opened, so the
    auto-reset capacitor sees no edge where the OS allows it (docs/protocol.md: the 10 uF RESET-GND capacitor
    for boards where it does not)."""
    try:
        import serial
    except ImportError:
        raise UserError("pyserial is not installed (pip install 'gridwalk[link]')") from None
    s = serial.Serial()
    s.port = port
    s.baudrate = baud
    s.timeout = timeout
    s.write_timeout = 2.0
    s.dtr = False
    s.rts = False
    s.exclusive = True  # a port another program holds is busy, not shared
    try:
        s.open()
    except serial.SerialException as e:
        msg = str(e)
        if "busy" in msg.lower() or "lock" in msg.lower() or "Errno 16" in msg or "Errno 11" in msg:
            raise LinkError(f"port {port} is busy (another program has it open)") from None
        if "No such file" in msg or "Errno 2" in msg:
            raise LinkError(f"port {port}: no such serial port") from None
        raise LinkError(f"port {port}: cannot open ({msg.split(':')[-1].strip() or msg})") from None
    return s


@dataclass
class Link:
    """One robot on one port. `opener` returns an object with read(n)/write(b)/close() (a pyserial port)."""
    port: str
    opener: Callable = open_serial
    ack_timeout: float = 0.5     # per try; an UNO writing EEPROM needs up to ~0.2 s for a chunk
    tries: int = 6               # tries of one request before the link counts as lost
    on_event: Callable[[Status], None] | None = None
    on_text: Callable[[str], None] | None = None
    seq: int = field(default_factory=lambda: random.randrange(256))
    ser: object = None
    reader: FrameReader = field(default_factory=FrameReader)
    hello: HelloInfo | None = None
    last_status: Status | None = None
    stats: dict = field(default_factory=lambda: {"sent": 0, "resent": 0, "reconnects": 0, "nacks": 0})

    # --- port ---
    def open(self) -> None:
        self.close()
        self.ser = self.opener(self.port)
        self.reader = FrameReader()

    def close(self) -> None:
        if self.ser is not None:
            try:
                self.ser.close()
            except Exception:
                pass
            self.ser = None

    def _read(self) -> list:
        try:
            data = self.ser.read(256)
        except Exception as e:  # a vanished USB port reads as an error
            raise LinkLost(f"port {self.port}: {e}") from None
        return self.reader.feed(data) if data else []

    def _dispatch(self, item) -> Frame | None:
        if isinstance(item, str):
            if self.on_text and item:
                self.on_text(item)
            return None
        if item.type == T.EVENT and len(item.payload) >= proto.STATUS.size:
            st = Status.unpack(item.payload)
            self.last_status = st
            if self.on_event:
                self.on_event(st)
            return None
        return item

    def pump(self, seconds: float) -> None:
        """Reads (events, text) for about `seconds`."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for item in self._read():
                self._dispatch(item)

    # --- requests ---
    def request(self, ftype: int, payload: bytes = b"") -> bytes:
        """Sends one request until it is answered; returns the ACK's reply (after the acked-type byte)."""
        self.seq = (self.seq + 1) & 0xFF
        frame = proto.encode(self.seq, ftype, payload)
        for attempt in range(self.tries):
            try:
                self.ser.write(frame)
            except Exception as e:
                raise LinkLost(f"port {self.port}: {e}") from None
            self.stats["sent" if attempt == 0 else "resent"] += 1
            end = time.monotonic() + self.ack_timeout
            while time.monotonic() < end:
                for item in self._read():
                    f = self._dispatch(item)
                    if f is None or f.seq != self.seq or not f.payload or f.payload[0] != ftype:
                        continue  # a late answer to an earlier request, or not an answer
                    if f.type == T.ACK:
                        return f.payload[1:]
                    if f.type == T.NACK and len(f.payload) >= proto.NACK_INFO.size:
                        self.stats["nacks"] += 1
                        _, reason, detail = proto.NACK_INFO.unpack(f.payload[:proto.NACK_INFO.size])
                        raise NackError(ftype, reason, detail)
        raise LinkLost(f"no answer from the robot on {self.port} to {T(ftype).name} after {self.tries} tries")

    def status_request(self, ftype: int, payload: bytes = b"") -> Status:
        st = Status.unpack(self.request(ftype, payload))
        self.last_status = st
        return st

    def connect(self) -> HelloInfo:
        """Opens the port and says HELLO; refuses a robot that speaks another protocol version."""
        if self.ser is None:
            self.open()
        info = HelloInfo.unpack(self.request(T.HELLO))
        if info.proto != proto.PROTO_VERSION:
            raise LinkError(f"the robot's firmware speaks link protocol {info.proto}, this gridwalk speaks "
                            f"{proto.PROTO_VERSION}: flash the firmware of this gridwalk version")
        self.hello = info
        return info

    def status(self) -> Status:
        return self.status_request(T.STATUS)

    def reconnect(self, give_up_after: float) -> HelloInfo:
        """Closes and reopens the port until the robot answers HELLO, for at most `give_up_after` seconds."""
        end = time.monotonic() + give_up_after
        last = None
        while True:
            self.stats["reconnects"] += 1
            try:
                self.close()
                self.open()
                return self.connect()
            except LinkLost as e:
                last = e
            except LinkError as e:
                if "no such serial port" not in str(e) and "busy" not in str(e):
                    raise
                last = e
            if time.monotonic() > end:
                raise LinkLost(f"the link to the robot on {self.port} is lost ({last})")
            time.sleep(min(0.5, self.ack_timeout))

    # --- plan upload ---
    def upload(self, words: list[int], plan_id: int, tables_hash: int) -> Status:
        crc = proto.plan_crc(words)
        self.request(T.PLAN_BEGIN, proto.PLAN_BEGIN.pack(plan_id, len(words), crc, tables_hash))
        off = 0
        while off < len(words):
            part = words[off:off + proto.STEPS_PER_CHUNK]
            try:
                r = self.request(T.PLAN_CHUNK, struct.pack(f"<H{len(part)}H", off, *part))
                nxt = struct.unpack("<H", r[:2])[0]
            except NackError as e:
                if e.reason != Nack.ORDER:
                    raise
                nxt = e.detail  # the robot says where it is
            off = nxt
        return self.status_request(T.PLAN_END)


@dataclass
class StreamResult:
    status: Status
    uploaded: bool
    resumed: int
    seconds: float
    first_step_s: float | None
    stats: dict


def stream_plan(link: Link, words: list[int], tables_hash: int, *, resume: bool = False, restart: bool = False,
                give_up_after: float = 30.0, poll_s: float = 1.0, on_progress: Callable[[Status], None] | None = None,
                rng: random.Random | None = None) -> StreamResult:
    """Makes the robot walk the plan `words` once: upload it if the robot does not hold it, RUN it, follow the
    progress, and after a lost link or a robot reset reconnect and RESUME. Returns when the robot reports DONE
    for this run; raises LinkError (the robot keeps a resumable state) otherwise."""
    rng = rng or random.Random()
    crc = proto.plan_crc(words)
    run_id = rng.randrange(1, 0x10000)
    t0 = time.monotonic()
    first_step: list[float] = []
    started, uploaded, resumed = False, False, 0

    def progress(st: Status) -> None:
        if st.plan_crc == crc and st.run_id == run_id and st.state == State.RUNNING and not first_step:
            first_step.append(time.monotonic() - t0)
        if on_progress:
            on_progress(st)

    link.on_event = progress
    if link.hello is None:
        link.connect()
    info = link.hello
    if info.tables_hash != tables_hash:
        raise LinkError(f"the robot's firmware was built for other robot tables (hash {info.tables_hash:08x}, "
                        f"this run's profile gives {tables_hash:08x}): build and flash this run's firmware")
    if len(words) > info.max_steps:
        raise LinkError(f"the plan has {len(words)} steps; the robot's EEPROM holds {info.max_steps}")
    last_seen = time.monotonic()
    while True:
        try:
            st = link.status()
            last_seen = time.monotonic()
            if st.plan_crc != crc:
                if started:
                    raise LinkError("the robot's plan was replaced while this one was walking")
                if st.state in (State.RUNNING, State.MOVING):
                    raise LinkError("the robot is walking: stop it first (gridwalk robot do stop --port ...)")
                link.upload(words, rng.randrange(1, 2**32), tables_hash)
                uploaded = True
                continue
            mine = st.run_id == run_id
            if st.state == State.FAULT:
                raise LinkError("the robot reports a servo-bus fault and waits in its safe state")
            if not started:
                if st.state in (State.RUNNING, State.MOVING):
                    raise LinkError("the robot is walking: stop it first (gridwalk robot do stop --port ...)")
                if st.state in (State.PAUSED, State.STOPPED, State.UNFINISHED) and not restart:
                    if not resume:
                        raise LinkError(f"the robot holds this plan {st.state.name.lower()} after "
                                        f"{st.done_calls}/{st.total_calls} calls: --resume continues it, "
                                        f"--restart walks it from step 1")
                    progress(link.status_request(T.RESUME, proto.RUN_ARGS.pack(crc, run_id)))
                    resumed += 1
                else:
                    progress(link.status_request(T.RUN, proto.RUN_ARGS.pack(crc, run_id)))
                started = True
                continue
            if not mine:
                raise LinkError(f"another run (id {st.run_id}) took over the robot")
            if st.state == State.DONE:
                return StreamResult(st, uploaded, resumed, time.monotonic() - t0,
                                    first_step[0] if first_step else None, dict(link.stats))
            if st.state in (State.PAUSED, State.UNFINISHED):
                # a robot reset (UNFINISHED) or a pause from elsewhere: continue from the next unfinished call
                progress(link.status_request(T.RESUME, proto.RUN_ARGS.pack(crc, run_id)))
                resumed += 1
                continue
            if st.state == State.STOPPED:
                raise LinkError(f"the robot was stopped after {st.done_calls}/{st.total_calls} calls "
                                f"(resumable: gridwalk stream ... --resume)")
            if st.state == State.IDLE:
                raise LinkError("the robot lost its progress of this run")
            link.pump(poll_s)
        except NackError as e:
            if e.reason in (Nack.NO_UPLOAD, Nack.ORDER):  # an upload cut by a robot reset: start it again
                continue
            raise
        except LinkLost:
            if time.monotonic() - last_seen > give_up_after:
                raise LinkLost(f"the link to the robot on {link.port} is lost; the robot keeps a resumable "
                               f"state (gridwalk stream ... --resume)") from None
            link.reconnect(max(0.0, give_up_after - (time.monotonic() - last_seen)))

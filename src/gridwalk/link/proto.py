"""The serial protocol between the host and the robot: frames, payloads, EEPROM layout (docs/protocol.md).

This module is the one source of every number the firmware shares with Python: `c_header()` renders
`firmware/gridwalk/gw_link_proto.h` from the constants below (a test checks the committed file equals it), and
`golden_frames()` gives the vectors the host-compiled C parser is checked against.

A frame:  SOF(0xA5) LEN SEQ TYPE PAYLOAD[LEN] CRC_HI CRC_LO, with LEN <= MAX_PAYLOAD and the CRC-16/CCITT-FALSE
(poly 0x1021, init 0xFFFF, no reflection, no final xor) over LEN, SEQ, TYPE and PAYLOAD. Multi-byte payload
fields are little-endian (the AVR's order). Frames and human text lines share the line: text is printable ASCII,
so a byte 0xA5 can only start a frame, and a frame that fails its CRC is dropped byte by byte (resync).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

from gridwalk.primitives import PLAN_STEPS

PROTO_VERSION = 1
SOF = 0xA5
MAX_PAYLOAD = 56  # a whole frame (62 B) fits the UNO's 64-byte serial receive buffer
FRAME_OVERHEAD = 6  # SOF, LEN, SEQ, TYPE, 2 CRC bytes
BAUD = 115200


class T(IntEnum):
    """Frame types. Host -> robot below 0x80, robot -> host from 0x80."""
    HELLO = 0x01       # -> ACK with HELLO_INFO
    STATUS = 0x02      # -> ACK with STATUS
    PLAN_BEGIN = 0x10  # plan_id u32, n_steps u16, plan_crc u16, tables_hash u32 -> ACK STATUS
    PLAN_CHUNK = 0x11  # offset u16, steps u16[k] -> ACK next offset u16
    PLAN_END = 0x12    # -> ACK STATUS (the new plan is active) or NACK (the old one stays)
    RUN = 0x20         # plan_crc u16, run_id u16: walk the plan from step 1 -> ACK STATUS
    RESUME = 0x21      # plan_crc u16, run_id u16: continue from the next unfinished call -> ACK STATUS
    PAUSE = 0x22       # stop at the end of the current call -> ACK STATUS
    STOP = 0x23        # stop now, hold the pose -> ACK STATUS
    ACK = 0x80         # payload: acked type u8, then the reply
    NACK = 0x81        # payload: acked type u8, reason u8, detail u16
    EVENT = 0x82       # unsolicited STATUS after every finished call and state change


class Nack(IntEnum):
    """NACK reason codes."""
    BAD_LENGTH = 1     # payload length wrong for the type
    UNKNOWN_TYPE = 2
    BUSY = 3           # walking (or moving): stop or pause first
    TOO_LONG = 4       # more steps than the EEPROM holds, or more than MAX_CALLS calls
    PROFILE = 5        # the plan was made for other robot tables (tables hash differs)
    ORDER = 6          # chunk offset is not the next one expected (detail: the expected offset)
    PLAN_CRC = 7       # the received steps do not match the plan CRC
    BAD_STEP = 8       # unknown primitive or zero count (detail: the step index)
    NO_UPLOAD = 9      # chunk/end without a plan begin (e.g. after a reset)
    WRONG_PLAN = 10    # run/resume for a plan that is not the active one
    NOTHING_TO_RESUME = 11
    FAULT = 12         # the servo bus failed: the robot is in its safe wait
    EEPROM = 13        # the EEPROM did not read back what was written


class State(IntEnum):
    IDLE = 0        # a plan is loaded and was not started since it was loaded
    RUNNING = 1
    PAUSED = 2      # paused by the host at a call boundary: resumable
    STOPPED = 3     # stopped by `stop` (mid-call): resumable, the cut call runs again from its start
    DONE = 4
    UNFINISHED = 5  # a reset cut the walk: waits for `resume` or `start`
    MOVING = 6      # a line-mode motion (`f 9` ...), not part of the plan
    FAULT = 7


class Source(IntEnum):
    FLASH = 0   # the plan compiled into the firmware (dataArray.h)
    EEPROM = 1  # a plan received over the link


# --- payloads (little-endian) ---
HELLO_INFO = struct.Struct("<BBBBIHBBH")  # proto, fw major, minor, patch, tables hash, max steps, max payload,
#                                           step codes (primitives + stand), max calls
STATUS = struct.Struct("<BBHIHHHHHH")  # state, source, plan_crc, plan_id, n_steps, total_calls, done_calls,
#                                        step (0-based, the step of the next call), call_in_step, run_id
PLAN_BEGIN = struct.Struct("<IHHI")
RUN_ARGS = struct.Struct("<HH")
NACK_INFO = struct.Struct("<BBH")  # acked type, reason, detail

# --- plan steps on the wire and in EEPROM: u16 = primitive << 13 | count ---
COUNT_BITS = 13
MAX_COUNT = (1 << COUNT_BITS) - 1  # 8191 calls in one step
MAX_CALLS = 65534  # calls in a whole plan (the progress counter is u16; 0xFFFF = not started)
NOT_STARTED = 0xFFFF
CRC_INIT, CRC_POLY = 0xFFFF, 0x1021
STEPS_PER_CHUNK = (MAX_PAYLOAD - 2) // 2


@dataclass(frozen=True)
class EepromLayout:
    """The 1 KB EEPROM of the ATmega328P: a ring of progress records, then two plan slots (A/B). A plan is
    written into the slot that is not active and becomes active only when its header is written last, so a
    refused or interrupted upload keeps the previous plan."""
    size: int = 1024
    ring_addr: int = 0
    ring_records: int = 16
    record_bytes: int = 10  # seq u8, pos u16, run_id u16, plan_crc u16, reserved u8, crc16 (of the first 8 B)
    slot_addr: tuple[int, int] = (160, 592)
    slot_bytes: int = 432
    slot_header_bytes: int = 16  # magic u8, layout u8, gen u8, rsv u8, n u16, plan_crc u16, plan_id u32,
    #                              total_calls u16, header crc16 (over the first 14 B)
    slot_magic: int = 0x57
    layout_version: int = 1

    @property
    def max_steps(self) -> int:
        return (self.slot_bytes - self.slot_header_bytes) // 2


EEPROM = EepromLayout()
assert EEPROM.ring_addr + EEPROM.ring_records * EEPROM.record_bytes <= EEPROM.slot_addr[0]
assert EEPROM.slot_addr[0] + EEPROM.slot_bytes <= EEPROM.slot_addr[1]
assert EEPROM.slot_addr[1] + EEPROM.slot_bytes <= EEPROM.size
assert 256 % EEPROM.ring_records == 0  # record index = seq mod ring_records across the u8 wrap

# The ATmega328P datasheet: 100 000 write/erase cycles per EEPROM cell, about 3.4 ms per byte written.
EEPROM_ENDURANCE_CYCLES = 100_000
EEPROM_WRITE_MS = 3.4


# --- CRCs and hashes ---

def crc16(data: bytes, crc: int = CRC_INIT) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, MSB first, no final xor ("123456789" -> 0x29B1)."""
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


# --- frames ---

@dataclass(frozen=True)
class Frame:
    seq: int
    type: int
    payload: bytes = b""


def encode(seq: int, ftype: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes([len(payload), seq & 0xFF, int(ftype) & 0xFF]) + payload
    c = crc16(body)
    return bytes([SOF]) + body + bytes([c >> 8, c & 0xFF])


class FrameReader:
    """Splits a byte stream into frames and text lines. A frame whose length or CRC is wrong is not trusted:
    only its SOF byte is dropped and scanning resumes at the next byte, so a frame that follows is found."""

    def __init__(self, max_line: int = 200):
        self.buf = bytearray()
        self.text = bytearray()
        self.max_line = max_line
        self.bad_frames = 0

    def feed(self, data: bytes) -> list[Frame | str]:
        self.buf += data
        out: list[Frame | str] = []
        while self.buf:
            b = self.buf[0]
            if b == SOF:
                if len(self.buf) < 2:
                    break
                n = self.buf[1]
                if n > MAX_PAYLOAD:
                    self.bad_frames += 1
                    del self.buf[0]
                    continue
                need = n + FRAME_OVERHEAD
                if len(self.buf) < need:
                    k = self._later_frame()
                    if k is None:
                        break
                    self.bad_frames += 1  # a damaged length hid a whole good frame: that one counts
                    del self.buf[:k]
                    continue
                body = bytes(self.buf[1:need - 2])
                if crc16(body) == (self.buf[need - 2] << 8 | self.buf[need - 1]):
                    out.append(Frame(body[1], body[2], body[3:]))
                    del self.buf[:need]
                else:
                    self.bad_frames += 1
                    del self.buf[0]
                continue
            del self.buf[0]
            if b == 0x0A:
                out.append(self.text.decode("ascii", "replace").rstrip("\r"))
                self.text.clear()
            elif len(self.text) < self.max_line:
                self.text.append(b if b < 0x80 else 0x3F)
        return out

    def _later_frame(self) -> int | None:
        """The start of a complete, good frame after the first byte, if the buffer holds one."""
        k = self.buf.find(SOF, 1)
        while k > 0:
            if k + 1 < len(self.buf) and self.buf[k + 1] <= MAX_PAYLOAD:
                end = k + self.buf[k + 1] + FRAME_OVERHEAD
                if end <= len(self.buf) and crc16(bytes(self.buf[k + 1:end - 2])) == (self.buf[end - 2] << 8 | self.buf[end - 1]):
                    return k
            k = self.buf.find(SOF, k + 1)
        return None


# --- plans ---

def step_word(primitive: str | int, count: int) -> int:
    """A plan step (a primitive, or `stand`) as the u16 the link and the EEPROM carry."""
    if isinstance(primitive, str):
        if primitive not in PLAN_STEPS:
            raise ValueError(f"unknown primitive {primitive!r}")
        code = PLAN_STEPS.index(primitive)
    else:
        code = int(primitive)
    if not 0 <= code < len(PLAN_STEPS):
        raise ValueError(f"unknown primitive {primitive!r}")
    if not 1 <= count <= MAX_COUNT:
        raise ValueError(f"a step of {count} calls: a streamed step holds 1..{MAX_COUNT} calls")
    return code << COUNT_BITS | count


def plan_words(plan: list[dict]) -> list[int]:
    return [step_word(s["primitive"], int(s["count"])) for s in plan]


def plan_crc(words: list[int]) -> int:
    """The plan's identity: CRC-16 over each step as (primitive u8, count u16 LE), the same on both sides for
    the compiled-in plan and a streamed one."""
    data = b"".join(struct.pack("<BH", w >> COUNT_BITS, w & MAX_COUNT) for w in words)
    return crc16(data)


@dataclass(frozen=True)
class Status:
    state: State
    source: Source
    plan_crc: int
    plan_id: int
    n_steps: int
    total_calls: int
    done_calls: int
    step: int
    call_in_step: int
    run_id: int

    @classmethod
    def unpack(cls, payload: bytes) -> "Status":
        v = STATUS.unpack(payload[:STATUS.size])
        return cls(State(v[0]) if v[0] in State._value2member_map_ else v[0],
                   Source(v[1]) if v[1] in Source._value2member_map_ else v[1], *v[2:])

    def pack(self) -> bytes:
        return STATUS.pack(int(self.state), int(self.source), self.plan_crc, self.plan_id, self.n_steps,
                           self.total_calls, self.done_calls, self.step, self.call_in_step, self.run_id)


@dataclass(frozen=True)
class HelloInfo:
    proto: int
    firmware: tuple[int, int, int]
    tables_hash: int
    max_steps: int
    max_payload: int
    step_codes: int  # the primitives and the stand
    max_calls: int

    @classmethod
    def unpack(cls, payload: bytes) -> "HelloInfo":
        v = HELLO_INFO.unpack(payload[:HELLO_INFO.size])
        return cls(v[0], (v[1], v[2], v[3]), v[4], v[5], v[6], v[7], v[8])


def firmware_version() -> tuple[int, int, int]:
    from gridwalk import __version__

    parts = [int(p) for p in __version__.split(".")[:3] if p.isdigit()]
    return tuple((parts + [0, 0, 0])[:3])  # type: ignore[return-value]


def eeprom_image(words: list[int], plan_id: int, slot: int = 0, gen: int = 1,
                 progress: tuple[int, int] | None = None) -> bytes:
    """The 1 KB EEPROM of a robot holding plan `words` in `slot` (erased bytes 0xFF elsewhere), with an
    optional progress record (calls done, run id): the layout as the firmware writes it (docs/protocol.md)."""
    e = EEPROM
    if not 1 <= len(words) <= e.max_steps:
        raise ValueError(f"a plan of {len(words)} steps does not fit a slot ({e.max_steps})")
    img = bytearray(b"\xff" * e.size)
    calls = sum(w & MAX_COUNT for w in words)
    crc = plan_crc(words)
    head = struct.pack("<BBBBHHIH", e.slot_magic, e.layout_version, gen & 0xFF, 0, len(words), crc,
                       plan_id, calls)
    head += struct.pack("<H", crc16(head))
    a = e.slot_addr[slot]
    img[a:a + len(head)] = head
    steps = struct.pack(f"<{len(words)}H", *words)
    img[a + e.slot_header_bytes:a + e.slot_header_bytes + len(steps)] = steps
    if progress is not None:
        rec = struct.pack("<BHHHB", 0, progress[0], progress[1], crc, 0)
        rec += struct.pack("<H", crc16(rec))
        img[e.ring_addr:e.ring_addr + e.record_bytes] = rec
    return bytes(img)


# --- the C header ---

def c_header() -> str:
    """gw_link_proto.h: every protocol and EEPROM number the firmware uses, from the constants above."""
    e = EEPROM
    fw = firmware_version()
    lines = [
        "/* gw_link_proto.h: generated by gridwalk.link.proto (python -m gridwalk.link.proto > this file).",
        " * Do not edit: the protocol and EEPROM layout are defined once, in Python; docs/protocol.md explains them.",
        " */",
        "#ifndef GW_LINK_PROTO_H",
        "#define GW_LINK_PROTO_H",
        "",
        f"#define GWL_PROTO_VERSION {PROTO_VERSION}",
        f"#define GWL_FW_MAJOR {fw[0]}",
        f"#define GWL_FW_MINOR {fw[1]}",
        f"#define GWL_FW_PATCH {fw[2]}",
        f"#define GWL_SOF 0x{SOF:02X}",
        f"#define GWL_MAX_PAYLOAD {MAX_PAYLOAD}",
        f"#define GWL_FRAME_OVERHEAD {FRAME_OVERHEAD}",
        f"#define GWL_CRC_INIT 0x{CRC_INIT:04X}",
        f"#define GWL_CRC_POLY 0x{CRC_POLY:04X}",
        "",
        "/* frame types */",
    ]
    lines += [f"#define GWL_T_{t.name} 0x{t.value:02X}" for t in T]
    lines += ["", "/* NACK reasons */"]
    lines += [f"#define GWL_NACK_{r.name} {r.value}" for r in Nack]
    lines += ["", "/* robot states */"]
    lines += [f"#define GWL_ST_{s.name} {s.value}" for s in State]
    lines += ["", "/* plan sources */"]
    lines += [f"#define GWL_SRC_{s.name} {s.value}" for s in Source]
    lines += ["", "/* payload sizes */",
              f"#define GWL_HELLO_INFO_BYTES {HELLO_INFO.size}",
              f"#define GWL_STATUS_BYTES {STATUS.size}",
              f"#define GWL_PLAN_BEGIN_BYTES {PLAN_BEGIN.size}",
              f"#define GWL_RUN_ARGS_BYTES {RUN_ARGS.size}",
              f"#define GWL_NACK_INFO_BYTES {NACK_INFO.size}",
              "", "/* plan steps: u16 = primitive << GWL_COUNT_BITS | count */",
              f"#define GWL_COUNT_BITS {COUNT_BITS}",
              f"#define GWL_MAX_COUNT {MAX_COUNT}",
              f"#define GWL_MAX_CALLS {MAX_CALLS}U",
              f"#define GWL_NOT_STARTED 0x{NOT_STARTED:04X}U",
              "", "/* EEPROM layout (bytes) */",
              f"#define GWL_EE_SIZE {e.size}",
              f"#define GWL_EE_RING_ADDR {e.ring_addr}",
              f"#define GWL_EE_RING_RECORDS {e.ring_records}",
              f"#define GWL_EE_RECORD_BYTES {e.record_bytes}",
              f"#define GWL_EE_SLOT0_ADDR {e.slot_addr[0]}",
              f"#define GWL_EE_SLOT1_ADDR {e.slot_addr[1]}",
              f"#define GWL_EE_SLOT_BYTES {e.slot_bytes}",
              f"#define GWL_EE_SLOT_HEADER_BYTES {e.slot_header_bytes}",
              f"#define GWL_EE_SLOT_MAGIC 0x{e.slot_magic:02X}",
              f"#define GWL_EE_LAYOUT_VERSION {e.layout_version}",
              f"#define GWL_EE_MAX_STEPS {e.max_steps}",
              "",
              "#endif /* GW_LINK_PROTO_H */",
              ""]
    return "\n".join(lines)


def golden_frames() -> list[tuple[str, bytes]]:
    """Frames whose encoding the C parser must accept and reproduce (and corrupted ones it must refuse)."""
    st = Status(State.RUNNING, Source.EEPROM, 0x1234, 0xDEADBEEF, 9, 83, 17, 2, 3, 0x4242)
    return [
        ("hello", encode(0, T.HELLO)),
        ("status", encode(7, T.STATUS)),
        ("begin", encode(0x33, T.PLAN_BEGIN, PLAN_BEGIN.pack(0xCAFEF00D, 9, 0xBEEF, 0x01020304))),
        ("chunk", encode(0xFE, T.PLAN_CHUNK, struct.pack("<H", 0) + struct.pack(f"<{STEPS_PER_CHUNK}H",
                                                                             *range(1, STEPS_PER_CHUNK + 1)))),
        ("event", encode(200, T.EVENT, st.pack())),
    ]


if __name__ == "__main__":
    import sys

    sys.stdout.write(c_header())

"""Frames, CRC and layout on the Python side (no toolchain): the reference CRC value, encode/decode round
trips, resynchronisation after damage, the generated C header as committed, the EEPROM image."""
import random
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridwalk.link import proto
from gridwalk.link.proto import SOF, T, Frame, FrameReader

ROOT = Path(__file__).resolve().parents[2]


def test_crc16_ccitt_false_reference():
    assert proto.crc16(b"123456789") == 0x29B1  # the CRC catalogue's check value
    assert proto.crc16(b"") == 0xFFFF


@settings(max_examples=200, deadline=None)
@given(seq=st.integers(0, 255), ftype=st.integers(0, 255), payload=st.binary(max_size=proto.MAX_PAYLOAD),
       text=st.text(alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=30))
def test_round_trip_among_text(seq, ftype, payload, text):
    data = text.encode() + b"\n" + proto.encode(seq, ftype, payload) + b"after\n"
    r = FrameReader()
    items = []
    for i in range(0, len(data), 7):  # any split of the byte stream
        items += r.feed(data[i:i + 7])
    assert items == [text, Frame(seq, ftype, payload), "after"]


def test_too_long_payload_refused():
    with pytest.raises(ValueError):
        proto.encode(0, T.STATUS, bytes(proto.MAX_PAYLOAD + 1))
    assert proto.MAX_PAYLOAD + proto.FRAME_OVERHEAD <= 64  # fits the UNO's receive buffer


def test_damaged_frames_are_dropped_and_the_next_one_found():
    rng = random.Random(5)
    good = [proto.encode(i, T.STATUS, bytes([i] * (i % 20))) for i in range(40)]
    found = 0
    for f in good:
        bad = bytearray(f)
        bad[rng.randrange(1, len(bad))] ^= 1 << rng.randrange(8)
        r = FrameReader()
        items = r.feed(bytes(bad) + f)  # a damaged copy, then the frame again (the host's retry)
        frames = [x for x in items if isinstance(x, Frame)]
        assert frames == [Frame(f[2], f[3], f[4:-2])]
        found += 1
    assert found == len(good)
    r = FrameReader()
    assert r.feed(bytes([SOF, proto.MAX_PAYLOAD + 1]) + proto.encode(1, T.HELLO)) == [Frame(1, T.HELLO, b"")]


def test_generated_header_is_committed_as_generated():
    committed = (ROOT / "firmware" / "gridwalk" / "gw_link_proto.h").read_text()
    assert committed == proto.c_header(), "regenerate: python -m gridwalk.link.proto > firmware/gridwalk/gw_link_proto.h"


def test_step_words_and_plan_crc():
    w = proto.plan_words([{"primitive": "turn_right", "count": 9}, {"primitive": "forward", "count": 1}])
    assert w == [3 << 13 | 9, 1]
    assert proto.plan_crc(w) == proto.crc16(struct.pack("<BHBH", 3, 9, 0, 1))
    for bad in ({"primitive": "fly", "count": 1}, {"primitive": "forward", "count": 0},
                {"primitive": "forward", "count": proto.MAX_COUNT + 1}):
        with pytest.raises(ValueError):
            proto.plan_words([bad])


def test_eeprom_layout_and_endurance_figures():
    e = proto.EEPROM
    assert e.max_steps == 208 and e.size == 1024
    img = proto.eeprom_image([1, 2 << 13 | 3], 0x01020304, slot=1, progress=(2, 77))
    assert len(img) == 1024 and img[e.slot_addr[1]] == e.slot_magic
    assert img[e.slot_addr[0]] == 0xFF
    with pytest.raises(ValueError):
        proto.eeprom_image([1] * (e.max_steps + 1), 1)

"""The C side of the link on the host (g++): the frame parser against Python's encoder (golden frames,
damaged frames), the tables hash against Python's, and the EEPROM store: upload, refusals that keep the old
plan, the progress ring across its wrap and a record cut by a reset."""
import random
import struct
import subprocess

import pytest
from linkhelpers import fast_profile, link_host

from gridwalk.link import proto
from gridwalk.link.tables import tables_hash
from gridwalk.robot import DEFAULT_PROFILE, load_profile


class Host:
    def __init__(self, path):
        self.p = subprocess.Popen([str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def __call__(self, line: str) -> str:
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        return self.p.stdout.readline().strip()

    def lines(self, line: str, until: str) -> list[str]:
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        out = []
        while True:
            ln = self.p.stdout.readline().strip()
            out.append(ln)
            if ln.startswith(until):
                return out

    def close(self):
        self.p.stdin.close()
        self.p.wait(5)


@pytest.fixture(scope="module", params=["shipped", "fast"])
def host(request, tmp_path_factory):
    from gridwalk.export.robot_tables import export

    prof = load_profile(DEFAULT_PROFILE) if request.param == "shipped" else fast_profile()
    d = tmp_path_factory.mktemp(f"linkhost-{request.param}")
    export(prof, d / "profile")
    h = Host(link_host(d / "build", d / "profile"))
    h.profile = prof
    yield h
    h.close()


def test_tables_hash_equals_python(host):
    assert int(host("hash"), 16) == tables_hash(host.profile)


def test_shipped_and_fast_tables_differ():
    assert tables_hash(load_profile(DEFAULT_PROFILE)) != tables_hash(fast_profile())


def test_parser_golden_frames_and_encoder(host):
    for name, f in proto.golden_frames():
        seq, typ, payload = f[2], f[3], f[4:-2]
        assert host(f"encode {seq} {typ} {payload.hex()}") == f.hex(), name
        out = host.lines(f"feed {f.hex()}", "ok")
        assert out[:-1] == [f"frame {seq} {typ} {payload.hex()}".strip()], name


def test_parser_drops_damage_and_finds_the_retry(host):
    rng = random.Random(11)
    for i in range(60):
        f = proto.encode(i, proto.T.PLAN_CHUNK, bytes(rng.randrange(256) for _ in range(rng.randrange(0, 57))))
        bad = bytearray(f)
        for _ in range(rng.randrange(1, 3)):
            bad[rng.randrange(1, len(bad))] ^= 1 << rng.randrange(8)
        out = host.lines(f"feed {bytes(bad).hex()}{f.hex()}", "ok")
        assert out[-2] == f"frame {f[2]} {f[3]} {f[4:-2].hex()}".strip()
        assert len(out) == 2  # the damaged copy is never taken for a frame


def _upload(host, words, plan_id=0x1234, crc=None):
    crc = proto.plan_crc(words) if crc is None else crc
    assert host(f"begin {plan_id:x} {len(words)} {crc:x}") == "r 0"
    for off in range(0, len(words), proto.STEPS_PER_CHUNK):
        part = words[off:off + proto.STEPS_PER_CHUNK]
        r = host(f"chunk {off} {struct.pack(f'<{len(part)}H', *part).hex()}")
        assert r.split()[1] == "0", r
    return host("end")


def test_store_upload_refusals_keep_the_old_plan(host):
    host("load " + "ff" * 1024)
    assert host("boot") == "boot 0"
    flash = host("plan")
    assert flash.startswith("plan 0 ")  # no plan in EEPROM: the compiled-in one
    a = proto.plan_words([{"primitive": "forward", "count": 3}, {"primitive": "turn_left", "count": 10}])
    assert _upload(host, a, 0xA) == "r 0 2"
    pa = f"plan 1 2 {proto.plan_crc(a):04x} 0000000a 13"
    assert host("plan") == pa and host("progress") == "progress 65535 0"
    b = proto.plan_words([{"primitive": "reverse", "count": 1}] * 30)
    # a wrong CRC, a bad step, a cut upload, too many steps: each refused, plan A stays active
    assert _upload(host, b, 0xB, crc=proto.plan_crc(b) ^ 1).split()[1] == str(int(proto.Nack.PLAN_CRC))
    assert host("plan") == pa
    assert _upload(host, [0] + b[1:], 0xB, crc=proto.plan_crc([0] + b[1:])).split()[1] == str(int(proto.Nack.BAD_STEP))
    assert host("plan") == pa
    assert host(f"begin b {len(b)} {proto.plan_crc(b):x}") == "r 0"
    assert host("end").split()[1] == str(int(proto.Nack.ORDER))
    assert host(f"begin b {proto.EEPROM.max_steps + 1} 0") == f"r {int(proto.Nack.TOO_LONG)}"
    assert host("chunk 0 0100").split()[1] == str(int(proto.Nack.NO_UPLOAD))
    assert host("boot") == "boot 0" and host("plan") == pa  # and after a reset too
    # a good one replaces it; its progress starts afresh; both survive a reset
    assert _upload(host, b, 0xB) == "r 0 30"
    pb = f"plan 1 30 {proto.plan_crc(b):04x} 0000000b 30"
    assert host("plan") == pb
    host("save 7 99")
    assert host("boot") == "boot 0" and host("plan") == pb and host("progress") == "progress 7 99"


def test_store_reads_pythons_image(host):
    w = proto.plan_words([{"primitive": "turn_right", "count": 9}, {"primitive": "forward", "count": 2}])
    host("load " + proto.eeprom_image(w, 0xCAFE, slot=1, gen=5, progress=(4, 321)).hex())
    assert host("boot") == "boot 0"
    assert host("plan") == f"plan 1 2 {proto.plan_crc(w):04x} 0000cafe 11"
    assert host("progress") == "progress 4 321"


def test_progress_ring_wraps_and_survives_a_cut_record(host):
    w = proto.plan_words([{"primitive": "forward", "count": 600}])
    host("load " + proto.eeprom_image(w, 1).hex())
    assert host("boot") == "boot 0"
    writes = {}
    before = bytes.fromhex(host("dump"))
    for pos in range(1, 301):  # 300 records: the u8 sequence number wraps, the ring turns 18 times
        host(f"save {pos} 5")
        after = bytes.fromhex(host("dump"))
        for a in range(1024):
            if after[a] != before[a]:
                writes[a] = writes.get(a, 0) + 1
        before = after
        if pos % 37 == 0:
            assert host("boot") == "boot 0" and host("progress") == f"progress {pos} 5"
    assert host("boot") == "boot 0" and host("progress") == "progress 300 5"
    ring = range(proto.EEPROM.ring_addr, proto.EEPROM.ring_addr + proto.EEPROM.ring_records * proto.EEPROM.record_bytes)
    assert all(a in ring for a in writes)  # progress never touches the plan slots
    worst = max(writes.values())
    assert worst <= 2 * 300 / proto.EEPROM.ring_records + 2  # each cell written about once per ring turn
    # a reset while the next record is written: its CRC fails, the one before counts
    # the 301st record has seq 300 mod 256, at ring index 300 mod 16 (256 is a multiple of the ring)
    rec = proto.EEPROM.ring_addr + (300 % proto.EEPROM.ring_records) * proto.EEPROM.record_bytes
    host("save 301 5")
    host(f"poke {rec + 9} {bytes.fromhex(host('dump'))[rec + 9] ^ 0x40}")
    assert host("boot") == "boot 0" and host("progress") == "progress 300 5"

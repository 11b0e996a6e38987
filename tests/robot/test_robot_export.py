"""`gridwalk robot export`: byte-identical regeneration, a header that compiles on the host (and the AVR when
avr-g++ is installed) and whose tables, read back by C, are Python's numbers; golden vectors that Python
reproduces."""
import csv
import io
import json
import shutil
import subprocess

import numpy as np
import pytest

from gridwalk.export.robot_tables import export
from gridwalk.firmware import toolchain
from gridwalk.primitives import PRIMITIVES
from gridwalk.robot import GAIT_NAMES, gait, gait_poses, load_profile, offsets_to_servos, solve

P = load_profile()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    export(P, out)
    return out


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_regenerates_byte_identical(exported, tmp_path):
    export(P, tmp_path)
    first = _tree(exported)
    assert first == _tree(tmp_path)
    assert set(first) == {"gw_profile.h", "golden/ik.json", "golden/ik.csv", "golden/profile.json",
                          *(f"golden/gait_{n}.{ext}" for n in GAIT_NAMES for ext in ("json", "csv"))}
    export(P, tmp_path)  # over an existing export: unchanged, no temporary files left
    assert _tree(tmp_path) == first


_READER = r"""
#include <stdio.h>
#include "gw_profile.h"
int main(void) {
    printf("%d %d %d %d %d %d\n", GW_GAIT_COUNT, GW_GAIT_STAND, GW_MOVE_COUNT, GW_TICK_MS,
           GW_PWM_COUNT_0DEG, GW_PWM_COUNT_180DEG);
    printf("%d %lu %.9g %.9g %.9g %.9g\n", GW_PCA9685_ADDR, GW_PCA9685_OSC_HZ, (double)GW_PCA9685_FREQ_HZ,
           (double)GW_L0_MM,
           (double)GW_HEIGHT0_MM, (double)GW_GAMMA0_RAD);
    for (int g = 0; g < GW_GAIT_COUNT; g++)
        printf("%s %u %u %lu\n", gw_prim_name(g), (unsigned)GW_READ_U16(&gw_gait_first[g]),
               (unsigned)GW_READ_U16(&gw_gait_moves[g]), (unsigned long)GW_READ_U32(&gw_gait_ms[g]));
    printf("%s\n", gw_prim_name(GW_GAIT_COUNT));
    for (int j = 0; j < GW_N_JOINTS; j++)
        printf("%u %d %.9g %.9g %.9g %.9g\n", (unsigned)GW_READ_U8(&gw_servo_channel[j]),
               (int)GW_READ_I8(&gw_servo_sign[j]), (double)GW_READ_F32(&gw_servo_neutral_deg[j]),
               (double)GW_READ_F32(&gw_servo_trim_deg[j]), (double)GW_READ_F32(&gw_servo_min_deg[j]),
               (double)GW_READ_F32(&gw_servo_max_deg[j]));
    for (int m = 0; m < GW_MOVE_COUNT; m++) {
        printf("%u", (unsigned)GW_READ_U16(&gw_move_ms[m]));
        for (int r = 0; r < 3; r++)
            for (int l = 0; l < 4; l++) printf(" %.9g", (double)(gw_move_feet[gw_move_row[m]][r][l] * GW_FEET_UNIT_MM));
        printf("\n");
    }
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="no host g++")
def test_header_compiles_and_holds_pythons_tables(exported, tmp_path):
    src = tmp_path / "reader.cpp"
    src.write_text(_READER)
    exe = tmp_path / "reader"
    subprocess.run(["g++", "-std=gnu++11", "-Wall", "-Wextra", "-Werror", "-I", str(exported), str(src), "-o",
                    str(exe)], check=True, capture_output=True, text=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    head = [int(x) for x in lines[0].split()]
    moves = sum(len(gait(P, n).ms) for n in GAIT_NAMES)
    assert head == [len(GAIT_NAMES), GAIT_NAMES.index("stand"), moves, P.gait.tick_ms, 150, 600]
    addr, osc, freq, l0, h0, g0 = lines[1].split()
    assert int(addr) == 0x40 and int(osc) == 25_000_000 and float(freq) == 60.0
    assert float(l0) == pytest.approx(P.geometry.L0_mm, rel=1e-7)
    assert float(h0) == pytest.approx(P.geometry.height0_mm, rel=1e-7)
    assert float(g0) == pytest.approx(P.geometry.gamma0_rad, rel=1e-7)
    first = 0
    for i, name in enumerate(GAIT_NAMES):
        g = gait(P, name)
        assert lines[2 + i].split() == [name, str(first), str(len(g.ms)), str(g.duration_ms)]
        first += len(g.ms)
    assert GAIT_NAMES[:4] == PRIMITIVES and lines[2 + len(GAIT_NAMES)] == "?"
    servo_lines = lines[3 + len(GAIT_NAMES):3 + len(GAIT_NAMES) + 12]
    s = P.servos
    for j, line in enumerate(servo_lines):
        ch, sign, neu, trim, lo, hi = line.split()
        assert (int(ch), int(sign)) == (s.channel[j], s.sign[j])
        assert [float(neu), float(trim), float(lo), float(hi)] == [s.neutral_deg[j], s.trim_deg[j], s.min_deg[j],
                                                                   s.max_deg[j]]
    rows = np.array([[float(x) for x in line.split()] for line in lines[15 + len(GAIT_NAMES):]])
    want_ms = np.concatenate([gait(P, n).ms for n in GAIT_NAMES])
    want_feet = np.concatenate([gait(P, n).feet for n in GAIT_NAMES]).reshape(-1, 12)
    assert np.array_equal(rows[:, 0], want_ms)
    assert np.array_equal(rows[:, 1:], want_feet)  # int16 steps of 1/64 mm: exact in float32 and in double


@pytest.mark.skipif(shutil.which("avr-g++") is None, reason="no avr-g++")
def test_header_compiles_for_the_uno(exported, tmp_path):
    src = tmp_path / "uno.cpp"
    src.write_text('#include "gw_profile.h"\n'
                   "volatile float sink;\n"
                   "int main(void) { sink = (int16_t)GW_READ_U16((const uint16_t *)&gw_move_feet[GW_FEET_ROWS - 1][2][3]);"
                   " return (int)GW_READ_U8(gw_prim_name(0)); }\n")
    subprocess.run(["avr-g++", f"-mmcu={toolchain('MCU')}", "-Os", "-std=gnu++11", "-Wall", "-Wextra", "-Werror", "-I",
                    str(exported), "-c", str(src), "-o", str(tmp_path / "uno.o")],
                   check=True, capture_output=True, text=True)


def test_golden_ik_vectors_reproduce(exported):
    data = json.loads((exported / "golden/ik.json").read_text())
    cases = data["cases"]
    assert len(cases) > 100
    reach = [c for c in cases if c["reachable"]]
    assert 0 < len(reach) < len(cases)
    for c in cases:
        feet = np.array(c["feet"])
        sol = solve(P, feet)
        assert sol.reason.tolist() == c["leg_reason"]
        if c["reachable"]:
            deg, counts = offsets_to_servos(P, feet)
            assert np.abs(deg - c["deg"]).max() <= 1e-6
            assert counts.tolist() == c["counts"]
            assert np.abs(np.degrees(sol.angles) - c["angles_deg"]).max() <= 1e-6
    rows = list(csv.DictReader(io.StringIO((exported / "golden/ik.csv").read_text())))
    assert len(rows) == len(cases)
    assert [r["reachable"] == "1" for r in rows] == [c["reachable"] for c in cases]


@pytest.mark.parametrize("name", GAIT_NAMES)
def test_golden_gait_streams_reproduce(exported, name):
    data = json.loads((exported / f"golden/gait_{name}.json").read_text())
    s = gait_poses(P, name)
    g = gait(P, name)
    assert data["duration_ms"] == g.duration_ms and data["tick_ms"] == P.gait.tick_ms
    assert [m["label"] for m in data["moves"]] == list(g.labels)
    assert np.array_equal(np.array([m["feet"] for m in data["moves"]]), g.feet)
    assert np.array_equal(data["stream"]["t_ms"], s.t_ms)
    assert np.abs(np.array(data["stream"]["deg"]) - s.deg).max() <= 5e-7
    assert np.array_equal(data["stream"]["counts"], s.counts)
    rows = list(csv.reader(io.StringIO((exported / f"golden/gait_{name}.csv").read_text())))
    assert rows[0][:2] == ["t_ms", "deg0"] and len(rows[0]) == 25 and len(rows) == len(s) + 1
    assert [int(x) for x in rows[-1][13:]] == s.counts[-1].tolist()
    # The generated tables themselves keep the servo speed limit: each move's largest servo change (from the
    # pose before it, neutral for the first) over its time, from the golden file alone.
    deg = np.array([s.deg[0]] + [m["deg"] for m in data["moves"]])
    ms = np.array([m["ms"] for m in data["moves"]])
    speed = np.abs(np.diff(deg, axis=0)).max(axis=1) * 1000.0 / ms
    assert speed.max() <= P.servos.speed_limit_deg_s + 1e-3

"""The hash of the robot tables that the firmware reports in HELLO (firmware/gridwalk/gw_link.cpp,
`gwl_tables_hash`): FNV-1a 32 over the tables of gw_profile.h in a fixed order, floats as the float32 the C
compiler makes of the header's literals. A plan is streamed only to a robot whose tables hash equals the run
profile's, so a plan for another robot or gait set is refused. The host tests compile the C side and compare."""

from __future__ import annotations

import math
import struct

import numpy as np

from gridwalk.link.proto import fnv1a32


def _f32(x: float) -> bytes:
    from gridwalk.export.cgen import c_float as _f

    return struct.pack("<f", np.float32(float(_f(x)[:-1])))


def tables_bytes(profile) -> bytes:
    from gridwalk.robot.gaits import GAIT_NAMES, all_gaits
    from gridwalk.robot.profile import LEG_IS_FRONT, LEG_IS_LEFT, N_JOINTS

    g, s, pwm = profile.geometry, profile.servos, profile.pwm
    out = bytearray()
    for v in (g.segment_mm, g.hip_offset_mm, g.toe_out_mm, g.L0_mm, g.height0_mm, g.leg_length_max_mm,
              math.radians(g.alpha0_deg), math.radians(g.beta0_deg), g.gamma0_rad):
        out += _f32(v)
    for front, left in zip(LEG_IS_FRONT, LEG_IS_LEFT):
        out += bytes([int(front), int(left)])
    for j in range(N_JOINTS):
        out += bytes([int(s.channel[j]), int(s.sign[j]) & 0xFF])
        for key in ("neutral_deg", "trim_deg", "min_deg", "max_deg"):
            out += _f32(getattr(s, key)[j])
    out += struct.pack("<HHH", pwm.count_0deg, pwm.count_180deg, profile.gait.tick_ms)
    table = all_gaits(profile)
    names = list(GAIT_NAMES)
    out += bytes([len(names)])
    for n in names:  # gait by gait, as gw_gait_len / gw_gait_get_move give them
        out += bytes([len(table[n].ms)])
        for ms, feet in zip(table[n].ms, table[n].feet):
            out += struct.pack("<H", int(ms))
            for row in feet:
                for v in row:
                    out += _f32(v)
    return bytes(out)


def tables_hash(profile) -> int:
    return fnv1a32(tables_bytes(profile))

"""TEMPORARY stand-in for issue B's `gridwalk robot export` until it lands: writes a gw_profile.h from
gridwalk.robot's Python data (no hand-typed numbers). Names here are placeholders mapped in gw_robot.h."""
import math
import sys
from pathlib import Path

from gridwalk.primitives import PRIMITIVES
from gridwalk.robot import DEFAULT_PROFILE, load_profile
from gridwalk.robot.gaits import gait as _gait
from gridwalk.robot.gaits import GAIT_NAMES


def main(out: str, profile_path: str | None = None) -> None:
    p = load_profile(profile_path or DEFAULT_PROFILE)
    g, s, w = p.geometry, p.servos, p.pwm
    lines = ["#ifndef GW_PROFILE_H", "#define GW_PROFILE_H", "#include <stdint.h>",
             "#if defined(__AVR__)", "#include <avr/pgmspace.h>", "#define GW_PROGMEM PROGMEM", "#else",
             "#define GW_PROGMEM", "#endif"]
    d = dict(SEGMENT_MM=g.segment_mm, L0_MM=g.L0_mm, TOE_OUT_MM=g.toe_out_mm, HEIGHT0_MM=g.height0_mm,
             GAMMA0_RAD=g.gamma0_rad, ALPHA0_RAD=math.radians(g.alpha0_deg), BETA0_RAD=math.radians(g.beta0_deg),
             LEG_LENGTH_MAX_MM=g.leg_length_max_mm)
    for k, v in d.items():
        lines.append(f"#define STUB_{k} {v!r}f")
    lines += [f"#define STUB_I2C_ADDRESS {w.i2c_address}", f"#define STUB_PWM_HZ {w.frequency_hz!r}",
              f"#define STUB_COUNT_0DEG {w.count_0deg}", f"#define STUB_COUNT_180DEG {w.count_180deg}",
              f"#define STUB_TICK_MS {p.gait.tick_ms}", f"#define STUB_GAIT_COUNT {len(GAIT_NAMES)}"]
    arr = lambda name, t, vals: lines.append(f"static const {t} {name}[12] GW_PROGMEM = {{{', '.join(map(str, vals))}}};")
    arr("stub_channel", "uint8_t", s.channel)
    arr("stub_sign", "int8_t", s.sign)
    for nm in ("neutral_deg", "trim_deg", "min_deg", "max_deg"):
        arr("stub_" + nm, "float", [f"{float(v)!r}f" for v in getattr(s, nm)])
    allg = {n: _gait(p, n) for n in GAIT_NAMES}
    first, feet, ms, nmoves = [], [], [], []
    for name in GAIT_NAMES:
        ga = allg[name]
        first.append(len(ms)); nmoves.append(len(ga.ms))
        for f, t in zip(ga.feet, ga.ms):
            feet.append("{" + ", ".join("{" + ", ".join(f"{float(x)!r}f" for x in row) + "}" for row in f) + "}")
            ms.append(int(t))
    lines.append(f"static const uint16_t stub_gait_first[{len(first)}] GW_PROGMEM = {{{', '.join(map(str, first))}}};")
    lines.append(f"static const uint8_t stub_gait_moves[{len(first)}] GW_PROGMEM = {{{', '.join(map(str, nmoves))}}};")
    lines.append(f"static const uint16_t stub_move_ms[{len(ms)}] GW_PROGMEM = {{{', '.join(map(str, ms))}}};")
    lines.append(f"static const float stub_move_feet[{len(ms)}][3][4] GW_PROGMEM = {{\n" + ",\n".join(feet) + "};")
    for i, n in enumerate(GAIT_NAMES):
        lines.append(f"static const char stub_name_{i}[] GW_PROGMEM = \"{n}\";")
    lines.append("static const char *const stub_names[] = {" + ", ".join(f"stub_name_{i}" for i in range(len(GAIT_NAMES))) + "};")
    lines.append("#endif")
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "gw_profile.h").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None)

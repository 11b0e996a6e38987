"""What every generated C file shares: the top comment, the one preamble, and literals.

The preamble (stdint, flash storage and the table readers, the primitive codes) is written by this module
only and guarded by GW_PREAMBLE, so dataArray.h and gw_profile.h may be included in any order and it is read
once. Numbers are printed so they read back exactly: integers as they are, floats with 9 significant digits
(a float32 round-trips).
"""

from __future__ import annotations

from gridwalk.export.cescape import c_escape
from gridwalk.primitives import PRIMITIVES


def c_float(x: float) -> str:
    """A C float literal that round-trips float32."""
    s = "%.9g" % float(x)
    if s == "-0":
        s = "0"
    if not any(c in s for c in ".en"):
        s += ".0"
    return s + "f"


def c_array(values, fmt=str) -> str:
    """`{a, b, c}` with each value through `fmt`."""
    return "{" + ", ".join(fmt(v) for v in values) + "}"


def _preamble() -> str:
    prims = "\n".join(f"#define GW_PRIM_{name.upper()} {i}" for i, name in enumerate(PRIMITIVES))
    return f"""/* The preamble of every file gridwalk generates (gridwalk.export.cgen), read once. Tables are static const
 * in flash on the AVR (GW_PROGMEM); read an element with GW_READ_U8 / I8 / U16 / U32 / F32 (pgm_read_* on the
 * AVR, a plain load on the host). */
#ifndef GW_PREAMBLE
#define GW_PREAMBLE

#include <stdint.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define GW_PROGMEM PROGMEM
#define GW_READ_U8(p) pgm_read_byte(p)
#define GW_READ_I8(p) ((int8_t)pgm_read_byte(p))
#define GW_READ_U16(p) pgm_read_word(p)
#define GW_READ_U32(p) pgm_read_dword(p)
#define GW_READ_F32(p) pgm_read_float(p)
#else
#define GW_PROGMEM
#define GW_READ_U8(p) (*(p))
#define GW_READ_I8(p) (*(p))
#define GW_READ_U16(p) (*(p))
#define GW_READ_U32(p) (*(p))
#define GW_READ_F32(p) (*(p))
#endif

/* Robot primitives (gridwalk.primitives): a primitive's code is its index. */
{prims}
#define GW_PRIM_COUNT {len(PRIMITIVES)}

#endif /* GW_PREAMBLE */
"""


PREAMBLE = _preamble()


def c_file(name: str, guard: str, comment: str, body: str) -> str:
    """A generated header: `/* name: comment */`, include guard, the preamble, then body."""
    # Each line through the one escape rule (gridwalk.export.cescape): no input text can end the comment.
    lines = [c_escape(ln, "comment").rstrip(" ") for ln in comment.rstrip("\n").split("\n")]
    top = "/* " + f"{name}: {lines[0]}" + "".join(f"\n * {ln}".rstrip() for ln in lines[1:]) + "\n */\n"
    return (f"{top}#ifndef {guard}\n#define {guard}\n\n{PREAMBLE}\n{body.rstrip()}\n\n#endif /* {guard} */\n")

"""Reading the user's input files, with one-line errors (UserError) that say which file and what is wrong.

Every input is checked to be a regular file of a sane size before a byte is read (limits in docs/outputs.md):
a FIFO would block forever, `/dev/zero` never ends, and a huge file would exhaust memory.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path

from gridwalk.errors import UserError

MiB = 1 << 20
MAP_MAX_BYTES = 24 * MiB  # admits a 4096 x 4096 map (grid.MAX_SIDE) with CRLF line ends: 16.8 MB
TOML_MAX_BYTES = 1 * MiB  # a robot profile or run config: a few kB in practice
PLAN_MAX_BYTES = 256 * MiB  # plan.json of a run; a 4096 x 4096 map's is about 40 MB
HEADER_MAX_BYTES = 16 * MiB  # dataArray.h
HEX_MAX_BYTES = 1 * MiB  # an Intel HEX image of the UNO's 32 KB is about 90 kB
INPUT_MAX_BYTES = 256 * MiB  # any other input (a run's CSV files for a report, ...)

_KIND = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
         (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KIND if test(mode)), "not a regular file")


def _size(n: int) -> str:
    return f"{n / MiB:.1f} MiB" if n >= MiB else f"{n} B"


def read_bytes(path: str | Path, what: str, missing_hint: str = "", limit: int = INPUT_MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; anything else is a UserError naming `what`."""
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat of the open file then refuses it, and a
        # file swapped for a FIFO after a stat cannot slip through.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except IsADirectoryError:
        raise UserError(f"{what}: is a directory, not a file") from None
    except FileNotFoundError:
        kind = "a symbolic link to nothing" if os.path.islink(path) else "no such file"
        raise UserError(f"{what}: {kind}{missing_hint}") from None
    except OSError as e:
        raise UserError(f"{what}: cannot read it ({e.strerror or e})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UserError(f"{what}: is {_kind(st.st_mode)}, not a regular file")
        if st.st_size > limit:
            raise UserError(f"{what}: is {_size(st.st_size)}, more than the {_size(limit)} gridwalk reads")
        chunks, total = [], 0
        while True:
            b = os.read(fd, min(limit + 1 - total, 1 << 20))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > limit:  # it grew while being read
                raise UserError(f"{what}: is more than the {_size(limit)} gridwalk reads")
        return b"".join(chunks)
    except OSError as e:
        raise UserError(f"{what}: cannot read it ({e.strerror or e})") from None
    finally:
        os.close(fd)


def read_text(path: str | Path, what: str, missing_hint: str = "", limit: int = INPUT_MAX_BYTES) -> str:
    """UTF-8 text of a file (a leading BOM dropped). `what` names the file in messages: "map x.txt"."""
    data = read_bytes(path, what, missing_hint, limit)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise UserError(f"{what}: line {line} is not valid UTF-8 text (byte 0x{data[e.start]:02x})") from None
    return text[1:] if text.startswith("\ufeff") else text


def read_toml(path: str | Path, what: str, limit: int = TOML_MAX_BYTES) -> dict:
    try:
        return tomllib.loads(read_text(path, what, limit=limit))
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{what}: not valid TOML ({e})") from None


def read_json(path: str | Path, what: str, limit: int = PLAN_MAX_BYTES):
    import json

    try:
        return json.loads(read_text(path, what, limit=limit))
    except (ValueError, RecursionError) as e:
        raise UserError(f"{what}: not valid JSON ({e})") from None

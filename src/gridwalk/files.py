"""Reading the user's input files, with one-line errors (UserError) that say which file and what is wrong."""

from __future__ import annotations

import tomllib
from pathlib import Path

from gridwalk.errors import UserError


def read_text(path: str | Path, what: str, missing_hint: str = "") -> str:
    """UTF-8 text of a file (a leading BOM dropped). `what` names the file in messages: "map x.txt"."""
    try:
        data = Path(path).read_bytes()
    except IsADirectoryError:
        raise UserError(f"{what}: is a directory, not a file") from None
    except FileNotFoundError:
        raise UserError(f"{what}: no such file{missing_hint}") from None
    except OSError as e:
        raise UserError(f"{what}: cannot read it ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise UserError(f"{what}: line {line} is not valid UTF-8 text (byte 0x{data[e.start]:02x})") from None
    return text[1:] if text.startswith("\ufeff") else text


def read_toml(path: str | Path, what: str) -> dict:
    try:
        return tomllib.loads(read_text(path, what))
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{what}: not valid TOML ({e})") from None

"""Each toolchain fact is written in one place: firmware/toolchain.mk for the board, the Debian packages and the
avrdude line; RobotProfile.pwm.prescale for the PCA9685 prescale formula. This reads those homes and searches
every other file of the repository for the same fact."""
import os
import re
from functools import lru_cache
from pathlib import Path

from gridwalk import firmware

ROOT = Path(__file__).resolve().parents[1]
SKIP_DIRS = {".git", ".venv", "__pycache__", "build", "runs", ".pytest_cache", ".hypothesis"}


@lru_cache(maxsize=1)
def _files() -> tuple[tuple[Path, str], ...]:
    out = []
    for top, dirs, names in os.walk(ROOT):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info"))
        for name in sorted(names):
            path = Path(top) / name
            if path.is_symlink() or path.suffix in (".npy", ".elf", ".hex", ".o", ".a"):
                continue
            try:
                out.append((path.relative_to(ROOT), path.read_text(encoding="utf-8")))
            except (UnicodeDecodeError, OSError):
                continue
    return tuple(out)


def _hits(pattern: str, allowed: set[str]) -> list[str]:
    rx = re.compile(pattern)
    return [f"{rel}:{n}: {line.strip()}" for rel, text in _files() if str(rel) not in allowed
            for n, line in enumerate(text.splitlines(), 1) if rx.search(line)]


def test_board_facts_live_in_toolchain_mk():
    home = {"firmware/toolchain.mk"}
    for name in ("MCU", "F_CPU", "FLASH_USABLE", "ARDUINO_DIR"):
        value = firmware.toolchain(name)
        assert len(value) >= 4
        assert _hits(re.escape(value), home) == [], name


def test_the_apt_list_lives_in_toolchain_mk():
    pkgs = firmware.toolchain("APT_PKGS").split()
    # a line naming three of the packages is a copy of the list
    words = "|".join(re.escape(p) for p in pkgs if len(p) > 4)
    assert _hits(rf"(?:\b(?:{words})\b.*){{3}}", {"firmware/toolchain.mk"}) == []


def test_the_avrdude_line_lives_in_toolchain_mk():
    head = firmware.toolchain("AVRDUDE", PORT="", HEX="", BAUD_UPLOAD="").split(" -P")[0]
    assert head.startswith("avrdude ") and firmware.toolchain("MCU") in head
    assert _hits(r"avrdude\s+-c", {"firmware/toolchain.mk"}) == []


def test_the_prescale_formula_lives_in_the_profile():
    assert _hits(r"/\s*\(?\s*4096", {"src/gridwalk/robot/profile.py"}) == []


def test_the_interfaces_page_speaks_of_the_product():
    """docs/interfaces.md describes the border as it is: modules and files, not who built them."""
    text = (ROOT / "docs" / "interfaces.md").read_text(encoding="utf-8")
    assert re.findall(r"\bissues? [A-Z]\b|\(issue \w+", text) == []

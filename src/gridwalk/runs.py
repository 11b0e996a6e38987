"""Atomic run folders: everything is written into a temporary sibling folder, then renamed into place, so a
failed run never leaves a half-written result and an existing folder is replaced only by a complete one."""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from gridwalk.errors import UserError


def check_out_dir(out: str) -> Path:
    """Refuse an output path that cannot become a run folder, before any work is done."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise UserError(f"out {out}: exists and is not a folder")
    parent = p.resolve().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise UserError(f"out {out}: cannot create folders in {probe}")
    return p


@contextmanager
def atomic_dir(out: str | Path):
    """Yields a temporary folder; on success it becomes `out` (replacing an old one), on error it vanishes."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.rename(out, old / "run")
            os.rename(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise

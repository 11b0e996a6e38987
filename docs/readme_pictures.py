"""Regenerate the pictures in README.md: the paper map's run, its report, two of its figures copied here.

    .venv/bin/python docs/readme_pictures.py        # writes docs/img/paper_grid.png, docs/img/paper_plan.png
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PICTURES = {"grid.png": "paper_grid.png", "plan.png": "paper_plan.png"}


def main() -> None:
    from gridwalk.cli import main as gridwalk

    out = ROOT / "docs" / "img"
    out.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "paper"
        assert gridwalk(["run", "--map", str(ROOT / "examples" / "maps" / "paper_4x4.txt"), "--out", str(run),
                         "--quiet"]) == 0
        for src, dst in PICTURES.items():
            shutil.copyfile(run / "report" / src, out / dst)
            print(f"wrote {out / dst}")


if __name__ == "__main__":
    main()

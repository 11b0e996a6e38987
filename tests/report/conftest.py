# Fixtures of the report tests: one paper run (with its report) shared by the tests that only read it, and
# one headless Chromium shared by every browser check.
import json
import shutil
from pathlib import Path

import pytest

from gridwalk.cli import main

from samples import PAPER


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory) -> Path:
    """runs/paper with its report, as `gridwalk run` writes it (read-only for the tests that use it)."""
    root = tmp_path_factory.mktemp("report")
    (root / "paper.txt").write_text("\n".join(PAPER) + "\n")
    assert main(["run", "--map", str(root / "paper.txt"), "--out", str(root / "paper"), "--quiet"]) == 0
    return root / "paper"


@pytest.fixture
def paper_copy(paper_run, tmp_path) -> Path:
    """A copy of the paper run that a test may change."""
    dst = tmp_path / "paper"
    shutil.copytree(paper_run, dst)
    return dst


def add_firmware_outputs(run: Path) -> None:
    """What `gridwalk firmware build` and `sim` leave in a run folder, in their formats (firmware.py), with the
    numbers of the paper plan; the real build and simulation are tested in tests/firmware."""
    plan = json.loads((run / "plan.json").read_text())
    fw = run / "firmware"
    (fw / "sim").mkdir(parents=True)
    from gridwalk.firmware import toolchain

    (fw / "size.json").write_text(json.dumps({"flash_bytes": 13622, "sram_static_bytes": 382, "start_delay_ms": 3000,
                                              "flash_usable": int(toolchain("FLASH_USABLE")),
                                              "sram": int(toolchain("SRAM"))}))
    t, lines = 103.78, [{"t_ms": 2.706, "text": "ready"}]
    n = len(plan["motion"])
    for i, st in enumerate(plan["motion"], 1):
        lines.append({"t_ms": t, "text": f"step {i}/{n} {st['primitive']} x{st['count']}"})
        t += 1000.0 * st["count"] * plan["gait_seconds"][st["primitive"]]
    lines.append({"t_ms": t, "text": "done"})
    (fw / "sim" / "summary.json").write_text(json.dumps({"end": "done", "sim_ms": t, "wall_s": 20.0,
                                                         "speed_vs_real_time": 17.0, "lines": lines}))
    (fw / "sim" / "check.json").write_text(json.dumps({"summary": {"end": "done"}, "check": {
        "poses": 17146, "expected_poses": 17146, "max_count_diff": 0, "log_ends_done": True}}))


@pytest.fixture(scope="session")
def browser():
    """Debian's chromium driven by Playwright, launched once. Where it cannot start, the browser tests fail and
    say why: a report nobody could open is not a passing report."""
    try:
        from playwright.sync_api import Error, sync_playwright
    except ImportError as e:
        pytest.fail(f"playwright is not installed ({e}): pip install -e '.[test]'")
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("no chromium on PATH: `make apt` installs Debian's chromium")
    pw = sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])
    except Error as e:
        pw.stop()
        pytest.fail(f"chromium ({exe}) did not start under Playwright: {str(e).splitlines()[0]}")
    yield b
    b.close()
    pw.stop()

# Fixtures of the report tests: one paper run (with its report) shared by the tests that only read it, and
# one headless Chromium shared by every browser check.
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

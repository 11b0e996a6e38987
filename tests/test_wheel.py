"""An installed gridwalk stands on its own: the wheel, installed into a fresh venv and run from a folder outside
the checkout, runs a map, exports the robot tables and builds and simulates the firmware. The profiles and the
firmware sources come from the package (importlib.resources), not from the repository.

Kept fast: the wheel is built once; the fresh venv gets only the wheel (no pip of its own, no downloads) and
sees the test venv's site-packages for numpy, numba, rich and tomli-w through a path file, which adds the folder
without running its .pth files (so the checkout's editable install stays invisible)."""
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, env, timeout=240):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if not shutil.which("avr-gcc"):
        pytest.skip("avr-gcc not installed (`make apt`)")
    tmp = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp / "dist", ROOT], tmp, os.environ)
    (wheel,) = (tmp / "dist").glob("gridwalk-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", wheel], tmp, os.environ)
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, os.environ).strip())
    (site / "_outer_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "GRIDWALK", "VIRTUAL_ENV"))}
    env["PATH"] = f"{env_dir / 'bin'}{os.pathsep}{env['PATH']}"
    work = tmp / "elsewhere"
    work.mkdir()
    return env_dir, work, env


def test_the_wheel_holds_its_own_product_files(installed):
    env_dir, work, env = installed
    out = _run([env_dir / "bin" / "python", "-c",
                "import gridwalk, gridwalk.firmware as f, gridwalk.robot as r; "
                "print(gridwalk.__file__); print(f.firmware_dir()); print(r.DEFAULT_PROFILE)"], work, env)
    for line in out.split():
        assert Path(line).resolve().is_relative_to(env_dir.resolve()), line


def test_every_command_works_from_an_installed_wheel(installed):
    env_dir, work, env = installed
    gw = env_dir / "bin" / "gridwalk"
    out = _run([gw, "run", "--map", "4x4", "--out", "r"], work, env)
    assert "6 moves (shortest 6): Down Down Right Down Right Right" in out
    _run([gw, "robot", "export", "--out", "e"], work, env)
    assert (work / "e" / "gw_profile.h").is_file() and (work / "e" / "golden" / "ik.json").is_file()
    _run([gw, "firmware", "build", "r"], work, env)
    assert (work / "r" / "firmware" / "gridwalk.hex").is_file()
    # The simulator on a short plan (one cell straight ahead, one creep call), so the test stays quick.
    (work / "short.txt").write_text("S\nG\n")
    _run([gw, "run", "--map", "short.txt", "--forward-multiplier", "1", "--out", "s"], work, env)
    _run([gw, "firmware", "build", "s"], work, env)
    out = _run([gw, "firmware", "sim", "s"], work, env)
    assert "-> OK" in out

"""Issue 7: nothing lost, nothing injected. Every reproduction of the issue as a case that now errors cleanly
(exit 2, one `error:` line) and loses nothing; the output-folder rule (gridwalk.runs); bounded reads; signals,
full disks and concurrent runs."""

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gridwalk import runs
from gridwalk.cli import main
from gridwalk.errors import UserError

from samples import PAPER

ROOT = Path(__file__).resolve().parents[1]
PAPER_TEXT = "\n".join(PAPER) + "\n"


def tree(folder: Path) -> dict:
    """Every entry under folder (links not followed): its kind and bytes, for 'nothing changed' checks."""
    out = {}
    for dirpath, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = Path(dirpath) / n
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            else:
                out[rel] = ("file", p.read_bytes())
    return out


def temps(folder: Path) -> list[str]:
    return sorted(n for n in os.listdir(folder) if ".tmp-" in n or ".old-" in n)


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper.txt").write_text(PAPER_TEXT)
    return tmp_path


def refused(capsys, argv, *, match=None):
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    if match:
        assert match in err, err
    return err


def cli(*args, cwd=None, **kw):
    return subprocess.run([sys.executable, "-m", "gridwalk", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=60, **kw)


# ---------------------------------------------------------------------------------------------------------
# Data loss

def test_out_holding_the_users_files_is_refused(work, capsys):
    x = work / "x"
    x.mkdir()
    (x / "map.txt").write_text(PAPER_TEXT)
    (x / "notes.txt").write_text("keep\n")
    before = tree(work)
    refused(capsys, ["run", "--no-report", "--map", "x/map.txt", "--out", "x"], match="gridwalk did not write it")
    refused(capsys, ["run", "--no-report", "--map", "x/map.txt", "--out", "x", "--force"], match="holds the input x/map.txt")
    assert tree(work) == before


def test_config_out_dot_and_repository_root(work, capsys):
    cfg = work / "proj" / "c.toml"
    cfg.parent.mkdir()
    cfg.write_text('map = "../paper.txt"\nout = "."\n')
    (work / "proj" / ".git").mkdir()
    (work / "proj" / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    before = tree(work)
    refused(capsys, ["run", "--no-report", str(cfg)], match="not replaced")
    refused(capsys, ["run", "--no-report", str(cfg), "--force"], match=".git")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "proj", "--force"], match=".git")
    assert tree(work) == before


def test_out_dot_root_and_home_leave_nothing_behind(work, capsys):
    root_before = temps(Path("/"))
    parent_before = temps(work.parent)
    for out in (".", "/", str(Path.home())):
        for force in ([], ["--force"]):
            refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", out, *force])
    assert temps(Path("/")) == root_before and temps(work.parent) == parent_before
    assert sorted(os.listdir(work)) == ["paper.txt"]


def test_default_out_of_a_dot_named_map_is_a_run_folder(work, capsys):
    (work / "runs").mkdir()
    (work / "runs" / "keep.txt").write_text("mine")
    for name in ("..txt", "...txt", ".hidden.txt"):
        (work / name).write_text(PAPER_TEXT)
        assert main(["run", "--no-report", "--map", name]) == 0
    assert (work / "runs" / "keep.txt").read_text() == "mine"
    assert sorted(os.listdir(work / "runs")) == ["hidden", "keep.txt", "map"]


def test_batch_map_names_cannot_escape_or_collide(work, capsys):
    names = ["..txt", "...txt", "summary.csv.txt", "manifest.json.txt", "Paper.txt", "paper.txt"]
    for n in names:
        (work / n).write_text(PAPER_TEXT)
    assert main(["batch", *names, "--out", "b"]) == 0
    entries = sorted(os.listdir(work / "b"))
    assert entries == ["Paper", "manifest.json", "manifest.json-map", "map", "map-2", "paper-2", "summary.csv",
                       "summary.csv-map"]
    assert runs.foreign_content(work / "b") is None
    assert temps(work) == [] and temps(work / "b") == []
    # a batch folder is replaced by a batch only while it holds nothing else
    assert main(["batch", "paper.txt", "--out", "b"]) == 0
    assert sorted(os.listdir(work / "b")) == ["manifest.json", "paper", "summary.csv"]
    (work / "b" / "paper" / "mine.txt").write_text("x")
    refused(capsys, ["batch", "paper.txt", "--out", "b"], match="paper/mine.txt")
    assert (work / "b" / "paper" / "mine.txt").read_text() == "x"


def test_user_file_inside_a_run_folder_is_kept(work, capsys):
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    (work / "r" / "notes.md").write_text("measured 44 cm")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r"], match="notes.md")
    assert (work / "r" / "notes.md").read_text() == "measured 44 cm"
    (work / "r" / "notes.md").unlink()
    with open(work / "r" / "config.toml", "a") as f:
        f.write("# my edit\n")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r"], match="config.toml, changed since")
    os.symlink(work / "paper.txt", work / "r" / "link")
    (work / "r" / "config.toml").unlink()
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r"], match="symbolic link")
    (work / "r" / "link").unlink()
    os.mkfifo(work / "r" / "pipe")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r"], match="not a regular file")
    (work / "r" / "pipe").unlink()
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0  # a deleted file of gridwalk's is no loss


def test_a_run_folder_is_only_replaced_by_a_run_folder(work, capsys):
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    with runs.atomic_dir(work / "r" / "report") as t:  # a subfolder is of the kind its name says
        (t / "report.html").write_text("<html>")
    assert runs.read_manifest(work / "r" / "report")["kind"] == "report"
    before = tree(work)
    refused(capsys, ["robot", "export", "--out", "r"], match="is a gridwalk run folder, not a robot-export folder")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r/report"],
            match="is a gridwalk report folder, not a run folder")
    refused(capsys, ["batch", "paper.txt", "--out", "r"], match="not a batch folder")
    assert tree(work) == before


def test_empty_folder_is_replaced(work):
    (work / "r").mkdir()
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    assert runs.foreign_content(work / "r") is None


def test_long_names_dangling_and_other_links(work, capsys):
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "a" * 241], match="at most 200")
    os.symlink("nowhere", work / "dangling")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "dangling"], match="symbolic link")
    assert os.readlink(work / "dangling") == "nowhere"
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "real"]) == 0
    os.symlink("real", work / "alias")
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "alias"], match="symbolic link")
    refused(capsys, ["run", "--no-report", "--map", "dangling"], match="symbolic link to nothing")
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "b" * 200]) == 0


def test_subfolder_parts_are_recorded_and_checked(work):
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    r = work / "r"
    with runs.atomic_dir(r / "twin", kind="twin") as t:
        (t / "twin.json").write_text("{}")
    assert "twin" in runs.read_manifest(r)["parts"]
    assert runs.foreign_content(r) is None
    with runs.atomic_dir(r / "twin", kind="twin") as t:  # a part replaces itself
        (t / "twin.json").write_text('{"again": 1}')
    (r / "twin" / "extra.png").write_bytes(b"png")
    assert "twin/extra.png" in runs.foreign_content(r)
    with pytest.raises(UserError, match="extra.png"):
        with runs.atomic_dir(r / "twin", kind="twin") as t:
            pass
    assert (r / "twin" / "extra.png").read_bytes() == b"png"
    # a link where a part goes is never followed
    (r / "twin" / "extra.png").unlink()
    target = work / "elsewhere"
    target.mkdir()
    (target / "precious").write_text("x")
    os.symlink(target, r / "report")
    with pytest.raises(UserError, match="symbolic link"):
        with runs.atomic_dir(r / "report"):
            pass
    assert (target / "precious").read_text() == "x"


def test_stale_temp_folders_are_cleaned_by_the_next_run(work):
    stale = work / ".r.tmp-0123456789abcdef"
    stale.mkdir()
    (stale / "manifest.json").write_text(json.dumps({"tool": "gridwalk", "complete": False, "pid": 1}))
    (stale / "q_table.csv").write_text("x" * 1000)
    old = work / ".other.old-fedcba9876543210"
    (old / "old").mkdir(parents=True)
    (old / ".gridwalk-old").write_text("")
    users = work / ".mine.tmp-0123456789abcdef"  # the same pattern, but not gridwalk's: kept
    users.mkdir()
    (users / "data").write_text("mine")
    live = work / ".r.tmp-00000000000000aa"  # a live run's (locked)
    live.mkdir()
    (live / "manifest.json").write_text(json.dumps({"tool": "gridwalk", "complete": False}))
    fd = runs._lock(live)
    try:
        assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    finally:
        os.close(fd)
    assert not stale.exists() and not old.exists()
    assert (users / "data").read_text() == "mine" and live.exists()


def test_a_dead_commands_temporary_subfolder_does_not_block_a_replacement(work, capsys):
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    with runs.atomic_dir(work / "r" / "firmware", kind="firmware") as t:
        (t / "gridwalk.hex").write_text(":00000001FF\n")
    dead = work / "r" / "firmware" / ".sim.tmp-0123456789abcdef"  # a `firmware sim` killed by SIGKILL
    dead.mkdir()
    (dead / "manifest.json").write_text(json.dumps({"tool": "gridwalk", "complete": False}))
    (dead / "trace.csv").write_text("t_ms\n")
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    assert not (work / "r" / "firmware").exists()


def _run_and_stop(work, sig, patch: str):
    """A real `gridwalk run` stopped by `sig` while its temporary folder exists."""
    driver = f"""
import sys, time
{patch}
sys.argv = ["gridwalk", "run", "--no-report", "--map", "paper.txt", "--out", "r"]
from gridwalk.cli import main
raise SystemExit(main())
"""
    p = subprocess.Popen([sys.executable, "-c", driver], cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    line = p.stdout.readline()
    assert line.strip() == "writing", (line, p.stderr.read())
    p.send_signal(sig)
    out, err = p.communicate(timeout=30)
    return p.returncode, err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_signals_leave_no_temp_folder(work, sig):
    patch = """
from pathlib import Path
_write = Path.write_bytes
def slow_write(*a, **k):
    _write(*a, **k)
    print("writing", flush=True)
    time.sleep(30)
Path.write_bytes = slow_write
"""
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    before = tree(work)
    code, err = _run_and_stop(work, sig, patch)
    assert code == 128 + sig and err.startswith("error: stopped by") and err.count("\n") == 1, err
    assert temps(work) == [] and tree(work) == before


def test_full_disk_is_a_clean_error(work, capsys, monkeypatch):
    assert main(["run", "--no-report", "--map", "paper.txt", "--out", "r"]) == 0
    before = tree(work)
    real = Path.write_bytes

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_bytes", full)
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--out", "r"], match="no space left")
    monkeypatch.setattr(Path, "write_bytes", real)
    assert tree(work) == before and temps(work) == []


def test_full_disk_on_a_real_small_file_system(tmp_path, monkeypatch, capsys):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root, or no CAP_SYS_ADMIN)")
    try:
        monkeypatch.chdir(mnt)
        assert main(["run", "--no-report", "--map", "4x4", "--out", "ok"]) == 0  # fits: about 60 kB
        big = "\n".join(["S" + "F" * 127] + ["F" * 128] * 126 + ["F" * 127 + "G"]) + "\n"
        (tmp_path / "big.txt").write_text(big)
        before = tree(mnt)
        refused(capsys, ["run", "--no-report", "--map", str(tmp_path / "big.txt"), "--out", "ok"], match="no space left")
        assert tree(mnt) == before and temps(mnt) == []
    finally:
        monkeypatch.chdir(tmp_path)
        subprocess.run(["umount", str(mnt)], check=False)


def test_concurrent_runs_to_one_out(work):
    from gridwalk import pipeline
    from gridwalk.config import resolve

    res = pipeline.compute(resolve(None, {"map": "paper.txt"}))
    errors = []

    def writer():
        try:
            for _ in range(6):
                pipeline.write(res, "r")
        except BaseException as e:  # noqa: BLE001 - the test reports any
            errors.append(e)

    threads = [threading.Thread(target=writer) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert runs.foreign_content(work / "r") is None and temps(work) == []


def test_concurrent_processes_to_one_out(work):
    procs = [subprocess.Popen([sys.executable, "-m", "gridwalk", "run", "--no-report", "--map", "paper.txt", "--out", "r"],
                              cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert all(code == 0 for code, _ in results), results
    assert runs.foreign_content(work / "r") is None and temps(work) == []


# ---------------------------------------------------------------------------------------------------------
# Bounded reads

def test_fifo_device_and_huge_inputs_are_refused(work, capsys):
    os.mkfifo(work / "fifo")
    (work / "huge.txt").write_bytes(b"")
    os.truncate(work / "huge.txt", 25 << 20)
    t0 = time.monotonic()
    for argv in (["run", "--no-report", "--map", "fifo", "--out", "o"], ["run", "--no-report", "fifo", "--out", "o"],
                 ["run", "--no-report", "--map", "paper.txt", "--profile", "fifo", "--out", "o"],
                 ["run", "--no-report", "--map", "paper.txt", "--profile", "/dev/zero", "--out", "o"],
                 ["run", "--no-report", "--map", "/dev/zero", "--out", "o"], ["run", "--no-report", "--map", "huge.txt", "--out", "o"],
                 ["robot", "show", "/dev/zero"], ["robot", "show", "fifo"]):
        err = refused(capsys, argv)
        assert "a FIFO" in err or "a character device" in err or "more than the 24.0 MiB" in err, err
    err = refused(capsys, ["batch", "paper.txt", "fifo", "--out", "b"], match="1 of 2 maps failed")
    assert "FIFO" in (work / "b" / "summary.csv").read_text()
    r = cli("run", "--map", "fifo", "--out", "o", cwd=work)  # the real process, too
    assert r.returncode == 2 and r.stderr == "error: map fifo: is a FIFO (named pipe), not a regular file\n"
    assert time.monotonic() - t0 < 20
    assert not (work / "o").exists()


def test_the_map_limit_admits_4096_by_4096(tmp_path):
    from gridwalk.files import MAP_MAX_BYTES
    from gridwalk.grid import read_map

    row = "F" * 4096
    text = "\r\n".join(["S" + row[1:]] + [row] * 4094 + [row[1:] + "G"]) + "\r\n"
    assert len(text) <= MAP_MAX_BYTES
    (tmp_path / "m.txt").write_text(text, newline="")
    rows = read_map(str(tmp_path / "m.txt"))
    assert len(rows) == 4096 and len(rows[0]) == 4096


def test_cli_counts_and_sizes_are_bounded(work, capsys):
    t0 = time.monotonic()
    refused(capsys, ["robot", "poses", "forward", "--count", "100000"], match="1..1000")
    refused(capsys, ["robot", "poses", "forward", "--count", "99999999999"], match="1..1000")
    refused(capsys, ["robot", "poses", "forward", "--count", "9" * 400])
    assert time.monotonic() - t0 < 5


def test_write_to_a_full_stdout(work):
    r = subprocess.run(f"'{sys.executable}' -m gridwalk robot poses forward > /dev/full", shell=True,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("error: no space left") and r.stderr.count("\n") == 1, \
        r.stderr


# ---------------------------------------------------------------------------------------------------------
# One exit-code contract

def test_config_values_that_used_to_crash(work, capsys):
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--eps-min", "0.5", "--eps-max", "0.2"], match="eps_min")
    for key in ("seed", "alpha", "episodes"):
        (work / "c.toml").write_text(f'map = "paper.txt"\n{key} = {"9" * 400}\n')
        refused(capsys, ["run", "--no-report", "c.toml", "--out", "o"], match=key)
    (work / "p.toml").write_text((ROOT / "robots" / "paper_quadruped.toml").read_text()
                                 .replace("value = 150,", "value = " + "1" * 400 + ","))
    assert "1" * 400 in (work / "p.toml").read_text()
    refused(capsys, ["run", "--no-report", "--map", "paper.txt", "--profile", "p.toml", "--out", "o"], match="too large")
    assert not (work / "o").exists()


def test_robot_export_is_atomic_and_replaces_only_its_own(work, capsys, monkeypatch):
    assert main(["robot", "export", "--out", "e"]) == 0
    assert (work / "e" / "gw_profile.h").is_file() and runs.foreign_content(work / "e") is None
    assert main(["robot", "export", "--out", "e"]) == 0
    before = tree(work)
    from gridwalk.export import robot_tables as ctables

    real = ctables.stream_csv
    calls = []

    def failing(*a):
        calls.append(1)
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a)

    monkeypatch.setattr(ctables, "stream_csv", failing)
    refused(capsys, ["robot", "export", "--out", "e"], match="no space left")
    monkeypatch.setattr(ctables, "stream_csv", real)
    assert tree(work) == before and temps(work) == []
    (work / "mine").mkdir()
    (work / "mine" / "gw_profile.h").write_text("/* my own */")
    refused(capsys, ["robot", "export", "--out", "mine"], match="not replaced")
    assert (work / "mine" / "gw_profile.h").read_text() == "/* my own */"


def test_safe_name():
    assert runs.safe_name(".") == runs.safe_name("..") == runs.safe_name("") == "map"
    assert runs.safe_name("../../etc") == "_.._etc"
    assert runs.safe_name("my map é") == "my map é"
    assert runs.safe_name("a\nb\x00c") == "a_b_c"
    assert len(runs.safe_name("x" * 500).encode()) == runs.NAME_MAX_BYTES

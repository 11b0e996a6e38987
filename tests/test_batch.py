"""gridwalk batch: parallel and Ray runs equal serial ones byte for byte, same-name maps, sweeps, Ctrl-C."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gridwalk.cli import main

from samples import PAPER

ROOT = Path(__file__).resolve().parents[1]


def tree(folder: Path) -> dict:
    """Every file under folder -> its bytes, summary.csv without its timing column (and without the batch's
    manifest.json, which holds summary.csv's checksum)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.relative_to(folder) != Path("manifest.json"):
            data = p.read_bytes()
            if p.name == "summary.csv":
                rows = list(csv.reader(data.decode().splitlines()))
                i = rows[0].index("seconds")
                data = [r[:i] + r[i + 1:] for r in rows]
            out[str(p.relative_to(folder))] = data
    return out


def summary(folder: Path) -> list[dict]:
    return list(csv.DictReader((folder / "summary.csv").open()))


@pytest.fixture
def maps(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "paper.txt").write_text("\n".join(PAPER) + "\n")
    (tmp_path / "b" / "paper.txt").write_text("SFF\nFHF\nFFG\n")  # same file name, other map
    (tmp_path / "walled.txt").write_text("SFF\nHHH\nFFG\n")  # no route
    (tmp_path / "broken.txt").write_text("SFX\nFFG\n")  # not a map
    return ["a/paper.txt", "b/paper.txt", "walled.txt", "8x8", "broken.txt"]


def test_jobs_2_equals_jobs_1_and_same_names_do_not_collide(maps, tmp_path):
    assert main(["batch", *maps, "--out", "one", "--jobs", "1"]) == 2  # two maps fail, the others run
    assert main(["batch", *maps, "--out", "two", "--jobs", "2"]) == 2
    one, two = tree(tmp_path / "one"), tree(tmp_path / "two")
    assert one == two
    rows = summary(tmp_path / "one")
    assert [r["map"] for r in rows] == maps  # input order
    assert [r["run folder"] for r in rows] == ["paper", "paper-2", "walled", "8x8", "broken"]
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "ok", "error"]
    assert rows[0]["route length"] == "6" and rows[1]["route length"] == "4"
    assert "cannot be reached" in rows[2]["error"] and "unknown cell" in rows[4]["error"]
    assert (tmp_path / "one" / "paper-2" / "map.txt").read_text() == "SFF\nFHF\nFFG\n"
    assert not (tmp_path / "one" / "walled").exists() and not (tmp_path / "one" / "broken").exists()
    assert not [p for p in (tmp_path / "two").iterdir() if p.name.startswith(".")]  # no temporary folders


def test_sweep_cross_product(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    assert main(["batch", "paper.txt", "--out", "s", "--jobs", "1",
                 "--sweep", "seed=0..1", "--sweep", "episodes=500,600"]) == 0
    rows = summary(tmp_path / "s")
    assert list(rows[0])[:4] == ["map", "seed", "episodes", "run folder"]
    assert [(r["seed"], r["episodes"]) for r in rows] == [(s, e) for s in "01" for e in ("500", "600")]
    assert rows[3]["run folder"] == "paper_seed-1_episodes-600"
    cfg = (tmp_path / "s" / "paper_seed-1_episodes-600" / "config.toml").read_text()
    assert "seed = 1\n" in cfg and "episodes = 600\n" in cfg
    assert all(r["status"] == "ok" and r["episodes used"] == r["episodes"] for r in rows)
    # The same sweep from a config's [sweep] table; a flag replaces the table's values of its key.
    (tmp_path / "sweep.toml").write_text('map = "paper.txt"\n[sweep]\nseed = "0..1"\nepisodes = [500, 600]\n')
    assert main(["batch", "paper.txt", "--config", "sweep.toml", "--out", "t", "--jobs", "1"]) == 0
    assert tree(tmp_path / "s") == tree(tmp_path / "t")
    assert main(["batch", "paper.txt", "--config", "sweep.toml", "--sweep", "seed=7", "--out", "u"]) == 0
    assert [(r["seed"], r["episodes"]) for r in summary(tmp_path / "u")] == [("7", "500"), ("7", "600")]


@pytest.mark.parametrize("flags,msg", [
    (["--sweep", "colour=1,2"], "not a setting that can be swept"),
    (["--sweep", "map=a,b"], "not a setting that can be swept"),
    (["--sweep", "seed"], "want KEY=VALUES"),
    (["--sweep", "seed=3..1"], "is empty"),
    (["--sweep", "seed=1,,2"], "empty value"),
    (["--sweep", "seed=1,1"], "repeats"),
    (["--sweep", "seed=0..2", "--sweep", "alpha=0.5,7"], "alpha"),
    (["--jobs", "0"], "--jobs"),
    (["--backend", "dask"], "invalid choice"),
    (["--address", "auto"], "--address goes with --backend ray"),
])
def test_bad_batch_flags_are_one_line_errors_and_write_nothing(tmp_path, monkeypatch, capsys, flags, msg):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    assert main(["batch", "paper.txt", "--out", "o", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and msg in err
    assert not (tmp_path / "o").exists()


def test_a_sweep_table_is_refused_by_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text('map = "4x4"\n[sweep]\nseed = "0..2"\n')
    assert main(["run", "c.toml", "--out", "o"]) == 2
    assert "[sweep] table is read by `gridwalk batch`" in capsys.readouterr().err


def test_ray_backend_on_a_local_ray_equals_jobs_1(maps, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'gridwalk[ray]')")
    assert main(["batch", *maps, "--out", "one", "--jobs", "1"]) == 2
    assert main(["batch", *maps, "--out", "ray", "--jobs", "2", "--backend", "ray"]) == 2  # starts, then stops Ray
    assert tree(tmp_path / "ray") == tree(tmp_path / "one")


def test_ctrl_c_stops_the_workers_and_leaves_no_half_written_folder(tmp_path):
    rows = ["S" + "F" * 199] + ["F" * 200] * 198 + ["F" * 199 + "G"]
    names = []
    for i in range(6):
        (tmp_path / f"m{i}.txt").write_text("\n".join(rows) + "\n")
        names.append(f"m{i}.txt")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen([sys.executable, "-m", "gridwalk", "batch", *names, "--out", "o", "--jobs", "2",
                          "--episodes", "600000", "--init", "zero"],  # ~40 s of CPU per map: never done before the Ctrl-C
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True)
    group = []
    deadline = time.time() + 60
    while time.time() < deadline and len(group) < 4:  # the driver, the fork server, two workers
        time.sleep(0.2)
        group = subprocess.run(["ps", "-o", "pid=", "-g", str(p.pid)], capture_output=True, text=True).stdout.split()
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and err.decode().startswith("error: interrupted") and err.count(b"\n") == 1, err
    assert b"Traceback" not in err
    for _ in range(50):  # the fork server and resource tracker follow the driver out within moments
        ps = subprocess.run(["ps", "-o", "stat=", "-g", str(p.pid)], capture_output=True, text=True).stdout.split()
        alive = [st for st in ps if not st.startswith("Z")]
        if not alive:
            break
        time.sleep(0.2)
    assert alive == []  # no worker left behind
    assert not (tmp_path / "o").exists()  # the batch folder appears whole or not at all
    assert [q.name for q in tmp_path.iterdir() if q.name.startswith(".")] == []  # no temporary folder left

"""The twin's figure and section from a real `gridwalk twin` run (a one-cell map, a few randomised trials), not
only from made-up twin.json: the report must read what issue G's command really writes."""
import importlib.util
import json

import numpy as np
import pytest

from gridwalk.cli import main

from test_report_files import assert_not_blank, parse, pixels

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mujoco") is None,
                                reason="mujoco is not installed (pip install 'gridwalk[twin]'); make test installs it")


def test_report_of_a_real_twin_run(tmp_path):
    (tmp_path / "line.txt").write_text("S\nG\n")  # one cell forward, facing Down: the shortest walk there is
    run = tmp_path / "run"
    assert main(["run", "--map", str(tmp_path / "line.txt"), "--out", str(run), "--forward-multiplier", "2",
                 "--quiet"]) == 0
    assert main(["twin", str(run), "--trials", "3", "--jobs", "1", "--seed", "1"]) == 0
    assert main(["report", str(run), "--quiet"]) == 0
    doc = json.loads((run / "twin" / "twin.json").read_text())
    trials = doc["trials"]
    png = (run / "report" / "twin.png").read_bytes()
    assert_not_blank(png, "twin.png")
    px = pixels(png)
    assert px.shape[:2] == (550, 1180)
    # Every trial's end point is drawn in the scatter panel (left of its legend): green where it reached the
    # goal cell, vermilion where it missed.
    scatter = px[120:470, 110:460]
    green = (np.abs(scatter - [0x00, 0x9E, 0x73]).sum(axis=2) < 40).sum()
    vermilion = (np.abs(scatter - [0xD5, 0x5E, 0x00]).sum(axis=2) < 40).sum()
    assert (green > 0) == any(trials["reached"]) and (vermilion > 0) == (not all(trials["reached"])), (green,
                                                                                                        vermilion)
    page = parse(run / "report" / "report.html")
    srcs = [img["src"] for img in page.imgs]
    assert sum(s.startswith("data:image/png;base64,") for s in srcs) == len(srcs) >= 5  # + trajectory.png
    text = (run / "report" / "report.html").read_text()
    assert f"<b>{100 * trials['success_rate']:.0f} %</b><span>twin trials reaching the goal" in text
    assert "3 randomised trials: " in text and "Digital twin: the simulated walk" in text  # + trajectory.png
    line = text.split("structural faults: ", 1)[1].split("<", 1)[0]  # the faults twin.json counted, no others
    seen = [k.replace("_", " ") + " (" for k, v in doc["faults"].items() if v["count"]]
    assert (line == "none") == (not seen) and all(f in line for f in seen), (line, doc["faults"])

"""The Python API: gridwalk.run(map, **settings) -> Run, with the CLI's settings and checks."""

import json

import pytest

import gridwalk
from gridwalk.errors import UserError

from samples import PAPER, PAPER_ROUTE


def test_run_from_rows_text_or_a_file_is_the_cli_run(tmp_path):
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    by_rows = gridwalk.run(list(PAPER))
    by_text = gridwalk.run("\n".join(PAPER))
    by_file = gridwalk.run(str(tmp_path / "paper.txt"), seed=0)
    for r in (by_rows, by_text, by_file):
        assert r.actions == PAPER_ROUTE and r.coords[0] == [0, 3] and r.coords[-1] == [3, 0]
        assert r.robot_seconds["heading"] == pytest.approx(461.94)
    assert (by_rows.q == by_file.q).all()
    folder = by_file.save(tmp_path / "api")
    from gridwalk.cli import main

    assert main(["run", "--map", str(tmp_path / "paper.txt"), "--out", str(tmp_path / "cli"), "--no-report",
                 "--quiet"]) == 0
    for name in ("plan.json", "dataArray.h", "training.csv", "q_table.npy"):
        assert (folder / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert by_file.header() == (folder / "dataArray.h").read_text()
    assert by_file.plan_json() == json.loads((folder / "plan.json").read_text())


def test_settings_are_checked_like_flags():
    r = gridwalk.run("4x4", seed="3", motion="paper", forward_multiplier=5)
    assert r.config.seed == 3 and r.motion[0].count == 5
    with pytest.raises(UserError, match="unknown setting 'sed'"):
        gridwalk.run("4x4", sed=3)
    with pytest.raises(UserError, match="alpha"):
        gridwalk.run("4x4", alpha=2)
    with pytest.raises(UserError, match="not a path"):
        gridwalk.run(42)


def test_report_and_figures_of_a_saved_run(tmp_path):
    r = gridwalk.run(list(PAPER))
    with pytest.raises(UserError, match="save the run first"):
        r.figure("grid")
    html = r.report(tmp_path / "p")
    assert html == tmp_path / "p" / "report" / "report.html" and html.is_file()
    fig = r.figure("grid")  # a picture a notebook shows as it is
    assert fig.size == (1200, 714) and fig._repr_png_() == (html.parent / "grid.png").read_bytes()
    assert "Down Down Right Down Right Right" in repr(r)

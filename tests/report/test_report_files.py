"""The report's files: every figure a PNG of the expected size that is not blank, report.html self-contained
with every picture embedded and the tables a reader needs; when it is drawn and when not."""

import base64
import csv
import json
import os
import subprocess
import sys
from html.parser import HTMLParser
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gridwalk.cli import main

from reporthelpers import add_calibration_outputs, add_firmware_outputs, add_twin_outputs
from samples import PAPER, PAPER_ROUTE

# Pixel sizes of the paper run's figures (fixed layouts in gridwalk/report/figures.py, 100 dpi).
PAPER_FIGURES = {"grid.png": (1200, 714), "training.png": (940, 565), "plan.png": (1100, 370)}


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.float64)


def assert_not_blank(png: bytes, what: str) -> None:
    px = pixels(png)
    assert px.std() > 20, f"{what}: nearly uniform (pixel std {px.std():.1f})"
    colours = len(np.unique(px.reshape(-1, 3)[::7], axis=0))
    assert colours > 30, f"{what}: only {colours} colours"


class Page(HTMLParser):
    """The parts of report.html the tests look at."""

    def __init__(self):
        super().__init__()
        self.imgs, self.tags, self.tables, self._table, self._row, self._cell = [], [], {}, None, None, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "img":
            self.imgs.append(a)
        elif tag == "table" and a.get("id"):
            self._table = self.tables.setdefault(a["id"], [])
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag == "td" and self._row is not None:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self._row.append(self._cell.strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._row:
                self._table.append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def parse(path: Path) -> Page:
    p = Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def test_a_run_draws_every_figure_and_the_page(paper_run):
    report = paper_run / "report"
    assert sorted(p.name for p in report.iterdir()) == sorted([*PAPER_FIGURES, "manifest.json", "report.html"])
    for name, size in PAPER_FIGURES.items():
        data = (report / name).read_bytes()
        assert Image.open(BytesIO(data)).size == size, name
        assert_not_blank(data, name)


def test_the_page_embeds_every_picture_and_holds_the_tables(paper_run):
    page = parse(paper_run / "report" / "report.html")
    pngs = sorted((paper_run / "report").glob("*.png"))
    assert len(page.imgs) == len(pngs)
    embedded = []
    for img in page.imgs:
        src = img["src"]
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert Image.open(BytesIO(png)).size == (int(img["width"]), int(img["height"]))
        embedded.append(png)
    assert sorted(embedded) == sorted(p.read_bytes() for p in pngs)
    # self-contained: no script, no stylesheet link, nothing fetched from anywhere
    assert not [t for t, a in page.tags if t in ("script", "link", "iframe", "object", "embed")]
    assert not [a for _, a in page.tags for k in ("src", "href") if k in a and not a[k].startswith(("data:", "#"))]
    route = page.tables["route"]
    assert [r[1] for r in route] == PAPER_ROUTE and [r[0] for r in route] == [str(i) for i in range(1, 7)]
    plan = json.loads((paper_run / "plan.json").read_text())
    assert [r[3] for r in route] == [f"({x}, {y})" for x, y in plan["coords"][1:]]
    assert [(r[1], int(r[2])) for r in page.tables["plan"]] == [(s["primitive"], s["count"]) for s in plan["motion"]]
    text = (paper_run / "report" / "report.html").read_text()
    for key in ("461.9 s", "589.1 s", "500", "4 × 4", "forward_multiplier"):
        assert key in text, key


def test_no_report_writes_no_report_folder_and_quiet_prints_nothing(tmp_path, capsys):
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    assert main(["run", "--map", str(tmp_path / "paper.txt"), "--out", str(tmp_path / "o"), "--no-report",
                 "--quiet"]) == 0
    assert (tmp_path / "o" / "plan.json").is_file() and not (tmp_path / "o" / "report").exists()
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_the_summary_table_names_the_route_cells_time_and_files(tmp_path, capsys):
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    assert main(["run", "--map", str(tmp_path / "paper.txt"), "--out", str(tmp_path / "o"), "--no-report"]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line for line in out.splitlines() if line and not line.startswith(" ")}
    assert "Down Down Right Down Right Right" in rows["route"] and "(0,3) (0,2)" in rows["cells"]
    assert "heading mode 461.9 s" in rows["robot"] and "paper mode 589.1 s" in rows["robot"]
    assert "plan.json" in rows["files"] and "report/" not in rows["files"]


def test_report_redraws_with_the_firmware_outputs(paper_copy, capsys):
    add_firmware_outputs(paper_copy)
    assert main(["report", str(paper_copy)]) == 0
    assert "firmware.png" in capsys.readouterr().out
    data = (paper_copy / "report" / "firmware.png").read_bytes()
    assert_not_blank(data, "firmware.png")
    text = (paper_copy / "report" / "report.html").read_text()
    assert "13,622 B" in text and "step 9/9 forward x9" in text and "firmware build" not in text.split("Next")[-1]


def test_pictures_of_later_stages_are_embedded_when_present(paper_copy):
    (paper_copy / "twin").mkdir()
    src = (paper_copy / "report" / "grid.png").read_bytes()
    (paper_copy / "twin" / "trajectory.png").write_bytes(src)
    (paper_copy / "twin" / "fake.png").write_bytes(b"not a png")
    assert main(["report", str(paper_copy), "--quiet"]) == 0
    page = parse(paper_copy / "report" / "report.html")
    assert sum(base64.b64decode(i["src"].split(",", 1)[1]) == src for i in page.imgs) == 2  # grid + trajectory


def test_every_attempt_of_auto_is_kept_and_drawn(tmp_path):
    # The paper learner fails the 8x8 map in 500 episodes; auto retries with the heuristic start.
    assert main(["run", "--map", "8x8", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    plan = json.loads((tmp_path / "o" / "plan.json").read_text())
    attempts = plan["learning"]["attempts"]
    assert len(attempts) >= 2
    rows = list(csv.DictReader((tmp_path / "o" / "training.csv").open()))
    assert list(rows[0]) == ["attempt", "episode", "return", "steps", "epsilon", "success"]
    per = {k: sum(r["attempt"] == str(k) for r in rows) for k in range(1, len(attempts) + 1)}
    assert per == {k: a["episodes"] for k, a in enumerate(attempts, 1)}
    one = Image.open(Path(tmp_path / "o" / "report" / "training.png")).size
    assert one[0] > PAPER_FIGURES["training.png"][0]  # a panel per attempt


def test_a_large_map_draws_without_per_cell_marks(tmp_path):
    rows = ["S" + "F" * 63] + ["F" * 64] * 62 + ["F" * 63 + "G"]
    (tmp_path / "big.txt").write_text("\n".join(rows) + "\n")
    assert main(["run", "--map", str(tmp_path / "big.txt"), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    data = (tmp_path / "o" / "report" / "grid.png").read_bytes()
    assert_not_blank(data, "grid.png of 64x64")
    assert "64 × 64 cells: too many to list here" in (tmp_path / "o" / "report" / "report.html").read_text()


def test_what_comes_from_the_folder_is_escaped(paper_run, tmp_path):
    import shutil

    hostile = tmp_path / 'run<script>alert(1)</script>&"'
    shutil.copytree(paper_run, hostile)
    assert main(["report", str(hostile), "--quiet"]) == 0
    text = (hostile / "report" / "report.html").read_text()
    assert "<script>" not in text and "&lt;script&gt;alert(1)&lt;/script&gt;&amp;&quot;" in text


@pytest.mark.parametrize("setup, message", [
    (lambda d: None, "not a folder"),
    (lambda d: d.mkdir(), "no plan.json"),
    (lambda d: (d.mkdir(), (d / "plan.json").write_text("{nope")), "plan.json: not valid JSON"),
])
def test_report_of_a_bad_folder_is_a_one_line_error(tmp_path, capsys, setup, message):
    d = tmp_path / "r"
    setup(d)
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not (d / "report").exists()


def test_import_gridwalk_stays_light():
    def loaded(stmt):
        code = f"import sys; {stmt}; print(sorted(m for m in ('numpy', 'numba', 'matplotlib', 'rich') if m in sys.modules))"
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()

    assert loaded("import gridwalk; gridwalk.run") == "[]"  # the API loads the pipeline when called
    assert loaded("import gridwalk") == "[]"
    assert loaded("import gridwalk.report, gridwalk.cli; gridwalk.cli.build_parser()") == "['numpy']"


def test_a_run_draws_its_report_without_the_slow_imports(tmp_path):
    # What keeps `gridwalk run` with its report near 1 s warm (docs/benchmarks.md): no matplotlib (0.5 s to
    # import), and numba without its probe of scipy.linalg (0.2-0.4 s). Measured in bench/, not timed here.
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    code = ("import sys; from gridwalk.cli import main; "
            f"assert main(['run', '--map', {str(tmp_path / 'paper.txt')!r}, '--out', {str(tmp_path / 'p')!r}, '--quiet']) == 0; "
            "print(sorted(m for m in ('matplotlib', 'scipy.linalg', 'PIL') if m in sys.modules))")
    env = {k: v for k, v in os.environ.items() if k != "GRIDWALK_NO_REPORT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert out.stdout.strip() == "['PIL']" and (tmp_path / "p" / "report" / "grid.png").is_file()


def test_a_calibration_run_has_a_report_without_a_map(tmp_path):
    out = tmp_path / "cal"
    assert main(["calibrate", "plan", "--out", str(out)]) == 0
    assert main(["report", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in (out / "report").iterdir()) == ["manifest.json", "plan.png", "report.html"]
    text = (out / "report" / "report.html").read_text()
    assert "What to measure" in text and "calibrate fit" in text


def test_a_calibration_run_shows_the_twin_fit_and_the_fig6_prediction(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["calibrate", "plan", "--out", str(out)]) == 0
    add_calibration_outputs(out)
    assert main(["report", str(out), "--quiet"]) == 0
    report = out / "report"
    assert sorted(p.name for p in report.glob("*.png")) == ["calibration.png", "fig6.png", "plan.png"]
    for name in ("calibration.png", "fig6.png"):
        assert_not_blank((report / name).read_bytes(), name)
    # calibrate twin's fig6.png is the report's own figure, drawn once, not embedded a second time
    assert (report / "fig6.png").read_bytes() == (out / "calibration" / "fig6.png").read_bytes()
    page = parse(report / "report.html")
    assert len(page.imgs) == 3
    assert page.tables["twin-fit"] == [["friction", "0.8", "0.62 ± 0.03", "0.4 .. 1"]]
    assert [r[0] for r in page.tables["fit-figures"]] == ["forward mm", "lateral mm", "left deg", "right deg"]
    assert page.tables["fit-figures"][1][3] == "no"
    (out / "calibration" / "fig6.json").write_text('{"trials": 20, "multipliers": [{"multiplier": 9}]}')
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "fig6.json: not a Fig. 6 prediction" in err and err.count("\n") == 1


def test_the_twin_figure_and_section_from_twin_json(paper_copy):
    add_twin_outputs(paper_copy)
    assert main(["report", str(paper_copy), "--quiet"]) == 0
    assert_not_blank((paper_copy / "report" / "twin.png").read_bytes(), "twin.png")
    text = (paper_copy / "report" / "report.html").read_text()
    doc = json.loads((paper_copy / "twin" / "twin.json").read_text())
    rate = f"{100 * doc['trials']['success_rate']:.0f} %"
    assert f"<b>{rate}</b><span>twin trials reaching the goal" in text and "30 randomised trials" in text
    # the faults the twin flagged, with how often; the ones it counted 0 times are not faults
    assert "structural faults: foot drags in swing (3 of 432), torso contact (1)" in text


# Trials in the paper's form: too few calls fall short, too many overshoot; 9 reaches every time.
TRIALS = "multiplier,trial,reached,error_cm\n" + "".join(
    f"{m},{t},{'yes' if abs(e) < 22.75 else 'no'},{e}\n"
    for m, errs in {5: [-70, -66, -72, -69, -71], 6: [-50, -47, -52, -44, -49], 7: [-31, -24, -28, -20, -26],
                    8: [-12, -9, -15, -25, -11], 9: [2, -1, 3, 0, -2], 10: [14, 23, 11, 26, 18]}.items()
    for t, e in enumerate(errs, 1))


def test_real_trials_are_drawn_as_fig6_and_kept_for_redraws(paper_copy, tmp_path, capsys):
    (tmp_path / "trials.csv").write_text(TRIALS)
    assert main(["report", str(paper_copy), "--trials", str(tmp_path / "trials.csv"), "--quiet"]) == 0
    report = paper_copy / "report"
    assert_not_blank((report / "trials.png").read_bytes(), "trials.png")
    assert (report / "trials.csv").read_text() == TRIALS
    assert main(["report", str(paper_copy), "--quiet"]) == 0  # the kept table is drawn again
    assert (report / "trials.png").is_file()
    before = {p.name: p.read_bytes() for p in report.iterdir()}
    (tmp_path / "bad.csv").write_text("multiplier,trial,reached\n9,1,maybe\n")
    assert main(["report", str(paper_copy), "--trials", str(tmp_path / "bad.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: trials") and "line 2" in err and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in report.iterdir()} == before


def test_a_report_folder_gridwalk_did_not_write_is_kept_unless_forced(paper_copy, capsys):
    import shutil

    shutil.rmtree(paper_copy / "report")
    (paper_copy / "report").mkdir()
    (paper_copy / "report" / "notes.txt").write_text("mine")
    assert main(["report", str(paper_copy)]) == 2
    assert "not replaced" in capsys.readouterr().err
    assert (paper_copy / "report" / "notes.txt").read_text() == "mine"
    assert main(["report", str(paper_copy), "--force", "--quiet"]) == 0
    assert not (paper_copy / "report" / "notes.txt").exists() and (paper_copy / "report" / "grid.png").is_file()


def test_batch_draws_reports_only_when_asked(tmp_path):
    (tmp_path / "paper.txt").write_text("\n".join(PAPER) + "\n")
    (tmp_path / "small.txt").write_text("SFF\nFHF\nFFG\n")
    maps = [str(tmp_path / "paper.txt"), str(tmp_path / "small.txt")]
    assert main(["batch", *maps, "--out", str(tmp_path / "plain"), "--quiet"]) == 0
    assert not any((tmp_path / "plain" / m / "report").exists() for m in ("paper", "small"))
    assert main(["batch", *maps, "--out", str(tmp_path / "drawn"), "--report", "--quiet"]) == 0
    assert all((tmp_path / "drawn" / m / "report" / "report.html").is_file() for m in ("paper", "small"))

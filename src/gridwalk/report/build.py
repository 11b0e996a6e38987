"""Draw a run folder's figures and its page into RUN_DIR/report/, atomically (agreement 1: runs.atomic_dir)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from gridwalk.errors import UserError
from gridwalk.report import figures
from gridwalk.report.data import RunFolder, load
from gridwalk.runs import atomic_dir

# name -> (draw function, whether the run folder has what it needs, caption for the page)
FIGURES = {
    "grid": (figures.grid, lambda r: r.kind == "route",
             "Left: the value the learner gives each cell (brighter = closer to the goal) and, on small maps, "
             "its greedy action. Right: the route the robot walks, with the paper's Table I coordinates "
             "(x = column, y = row from the bottom), its start heading and the cells where it turns."),
    "training": (figures.training, lambda r: r.kind == "route" and r.training is not None,
                 "Per episode of each learning attempt: goals reached (or return), the success rate and the "
                 "exploration rate epsilon = 0.01 + 0.99·exp(−0.01·episode). `--episodes auto` retries with "
                 "more episodes only when the greedy route is not a shortest safe one."),
    "plan": (figures.plan, lambda r: True,
             "The motion plan as the robot will run it: each bar is one primitive called several times in a "
             "row; the second row is the same route walked the authors' way, for comparison."),
    "firmware": (figures.firmware, lambda r: r.firmware_size is not None or r.sim_summary is not None,
                 "The UNO firmware built with this plan (`gridwalk firmware build`) and, after `gridwalk "
                 "firmware sim`, the step log of that very ELF in simavr against the plan's timeline."),
    "twin": (figures.twin, lambda r: r.twin is not None,
             "The MuJoCo twin (`gridwalk twin`): where randomised trials end around the goal cell and what "
             "one gait call does."),
    "calibration": (lambda r: figures.calibration_fit(r.calibration["fit"]), lambda r: "fit" in r.calibration,
                    "The twin fitted to the calibration (`gridwalk calibrate twin --report RUN_DIR/calibration`): "
                    "each per-call figure measured on the floor, with its tolerance, beside the fitted twin's."),
    "fig6": (lambda r: figures.fig6_prediction(r.calibration["fig6"]), lambda r: "fig6" in r.calibration,
             "The paper's Fig. 6 as the fitted twin predicts it: per forward multiplier, the share of simulated "
             "runs on the paper's route that reach the goal, by the twin alone and by the measured figures with "
             "the twin's spread, beside the paper's result (only 9 reached in all 5 runs)."),
    "trials": (figures.trials, lambda r: r.trials_summary is not None,
               "Real trials (`gridwalk report RUN_DIR --trials FILE.csv`, kept in report/trials.csv): success "
               "peaks where the robot neither falls short nor overshoots, so each multiplier gets its own exact "
               "interval rather than one monotone curve."),
}
MAX_EMBED_BYTES = 20_000_000  # a picture another stage drew is embedded only up to this size
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Written:
    folder: Path  # RUN_DIR/report
    pictures: tuple[str, ...]  # file names of the PNGs drawn
    seconds: float

    @property
    def html(self) -> Path:
        return self.folder / "report.html"


def figure(run_dir_or_run, name: str):
    """One figure of a run folder as a Canvas (`.png()` -> bytes; a notebook shows it), None if the run has
    nothing to draw for it."""
    run = run_dir_or_run if isinstance(run_dir_or_run, RunFolder) else load(run_dir_or_run)
    if name not in FIGURES:
        raise UserError(f"figure {name!r}: want one of {', '.join(FIGURES)}")
    draw, have, _ = FIGURES[name]
    return draw(run) if have(run) else None


def _foreign_png(path: Path) -> bytes | None:
    try:
        if path.stat().st_size > MAX_EMBED_BYTES:
            return None
        data = path.read_bytes()
    except OSError:
        return None
    return data if data.startswith(PNG_MAGIC) else None


def available() -> bool:
    """Whether Pillow (the `report` extra) is installed."""
    import importlib.util

    return importlib.util.find_spec("PIL") is not None


NOT_AVAILABLE = "Pillow is not installed (pip install 'gridwalk[report]')"


def write(run_dir: str | Path, trials: str | Path | None = None, cell_cm: float | None = None,
          force: bool = False) -> Written:
    """RUN_DIR/report/: one PNG per figure the run has data for, and report.html that embeds them all.
    trials: a CSV of real trials in the paper's form (see gridwalk.calibrate.trials), drawn as Fig. 6."""
    from gridwalk.report.page import render

    t0 = time.perf_counter()
    if not available():
        raise UserError(f"report: {NOT_AVAILABLE}")
    run = load(run_dir, trials, cell_cm)
    names = [name for name, (_, have, _) in FIGURES.items() if have(run)]
    pngs = {n: (None if (fig := FIGURES[n][0](run)) is None else fig.png()) for n in names}
    # (file, name, png, caption) of every figure drawn
    drawn = [(f"{n}.png", n, pngs[n], FIGURES[n][2]) for n in names if pngs[n] is not None]
    others = [(title, data) for title, p in run.pictures if (data := _foreign_png(p)) is not None]
    # The trials table is read before the switch and written again into the new report/: never an input lost.
    with atomic_dir(Path(run_dir) / "report", kind="report", force=force) as tmp:
        for file, _, data, _ in drawn:
            (tmp / file).write_bytes(data)
        if run.trials_csv is not None:
            (tmp / "trials.csv").write_text(run.trials_csv, encoding="utf-8")
        (tmp / "report.html").write_text(render(run, drawn, others), encoding="utf-8")
    return Written(Path(run_dir) / "report", tuple(f for f, *_ in drawn), time.perf_counter() - t0)

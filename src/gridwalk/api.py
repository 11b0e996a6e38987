"""The Python API: the pipeline of `gridwalk run` as one call, for notebooks and scripts.

    import gridwalk
    run = gridwalk.run("examples/maps/paper_4x4.txt", seed=0)   # or a built-in name ("4x4"), or the rows
    run.actions          # ['Down', 'Down', 'Right', 'Down', 'Right', 'Right']
    run.coords           # the paper's Table I coordinates, start ... goal
    run.motion           # the motion plan: MotionStep(primitive, count, move, why)
    run.save("runs/paper")   # the run folder, exactly as `gridwalk run --out runs/paper` writes it
    run.report()         # RUN_DIR/report/ (figures + report.html); returns report.html's path

Settings are the CLI's, by their config names (seed, episodes, alpha, gamma, motion, heading,
forward_multiplier, profile, ...; see `gridwalk run --help`), checked the same way: bad values raise
gridwalk.errors.UserError with the CLI's one-line message.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from gridwalk.errors import UserError


class Run:
    """One learned map: the grid, the Q-table and its history, the route and the motion plan."""

    def __init__(self, result, folder: Path | None = None):
        self.result = result  # gridwalk.pipeline.RunResult
        self.folder = folder  # the run folder once saved

    # what was learned
    @property
    def config(self):
        return self.result.cfg

    @property
    def grid(self):
        return self.result.grid

    @property
    def q(self):
        """Q-table, states x actions (Left, Down, Right, Up); state = row * cols + col."""
        return self.result.learned.q

    @property
    def history(self):
        """Per-episode return, steps, epsilon and success of the attempt that made the Q-table."""
        return self.result.learned.history

    @property
    def attempts(self):
        """Every attempt of `episodes = "auto"` (episodes, init, problem, history)."""
        return self.result.learned.attempts

    # what the robot will do
    @property
    def route(self):
        return self.result.learned.route

    @property
    def actions(self) -> list[str]:
        return self.route.names

    @property
    def cells(self) -> list[tuple[int, int]]:
        """[row, col] from the start to the goal; row 0 is the map's first line."""
        return list(self.route.cells)

    @property
    def coords(self) -> list[list[int]]:
        """The paper's Table I coordinates: x = column, y = row counted from the bottom."""
        from gridwalk.route import table1_coords

        return table1_coords(self.grid, self.route.cells)

    @property
    def motion(self):
        return list(self.result.steps)

    @property
    def robot_seconds(self) -> dict[str, float]:
        """Estimated robot time of the route in each motion mode."""
        return dict(self.result.estimates)

    def plan_json(self) -> dict:
        """What plan.json holds."""
        from gridwalk.pipeline import plan_json

        return plan_json(self.result)

    def header(self) -> str:
        """dataArray.h, the C header the firmware compiles."""
        from gridwalk.export.data_array import render_header

        cells = [list(c) for c in self.route.cells]
        return render_header(self.route.actions, cells, self.coords, self.result.steps, map_rows=self.grid.rows)

    # files
    def save(self, out: str | Path | None = None, report: bool = False, force: bool = False) -> Path:
        """Write the run folder (atomically; default: the config's `out`, else runs/<map name>). As the CLI, it
        replaces only a folder gridwalk wrote, unless force."""
        from gridwalk import pipeline
        from gridwalk.runs import check_out_dir, safe_name

        folder = Path(out or self.config.out or Path("runs") / safe_name(Path(self.config.map).stem))
        check_out_dir(str(folder), force=force)
        pipeline.write(self.result, str(folder), force=force)
        self.folder = folder
        if report:
            self.report()
        return folder

    def report(self, out: str | Path | None = None, force: bool = False) -> Path:
        """Draw RUN_DIR/report/ (saving the run folder first if it is not saved yet); returns report.html."""
        from gridwalk.report import write

        if out is not None or self.folder is None:
            self.save(out, force=force)
        return write(self.folder, force=force).html

    def figure(self, name: str):
        """One of the report's figures as a picture (`.png()` -> bytes; a notebook shows it): grid, training,
        plan (firmware, twin after those stages ran on the saved folder). Needs the run saved: `run.save(...)`."""
        from gridwalk.report import figure

        if self.folder is None:
            raise UserError("figure: save the run first (run.save(out))")
        return figure(self.folder, name)

    def __repr__(self) -> str:
        n_rows, n_cols = self.grid.shape
        return (f"<gridwalk.Run {n_rows}x{n_cols}: {' '.join(self.actions)} "
                f"({self.robot_seconds[self.config.motion]:.1f} s of robot time)>")


def run(map, **settings) -> Run:
    """Learn `map` (a map file, a built-in name 4x4 / 8x8, map text, or a list of rows) and plan the route.
    Nothing is written until `.save()` or `.report()`."""
    from gridwalk import pipeline
    from gridwalk.config import FIELD_NAMES, RunConfig, validate

    unknown = sorted(set(settings) - set(FIELD_NAMES) - {"map"})
    if unknown:
        raise UserError(f"unknown setting {unknown[0]!r} (known: {', '.join(f for f in FIELD_NAMES if f != 'map')})")
    rows = None
    if isinstance(map, (list, tuple)):
        rows, name = [str(r) for r in map], "map"
    elif isinstance(map, str) and "\n" in map.strip():
        from gridwalk.grid import parse_map

        rows, name = list(parse_map(map)), "map"
    elif isinstance(map, (str, Path)):
        name = str(map)
    else:
        raise UserError(f"map: {map!r} is not a path, a built-in name or a list of rows")
    cfg = validate(dataclasses.replace(RunConfig(), map=name, **settings))
    return Run(pipeline.compute(cfg, rows=rows))

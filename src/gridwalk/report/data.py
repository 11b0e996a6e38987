"""What a report shows, read from a run folder: the run's own files, and the optional outputs of the later
stages (firmware build and simulation, twin, calibration) when they are there. Reading never writes."""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gridwalk.errors import UserError
from gridwalk.files import PLAN_MAX_BYTES, read_text

TRAINING_FIELDS = ("attempt", "episode", "return", "steps", "epsilon", "success")


@dataclass
class RunFolder:
    path: Path
    plan: dict
    config: dict  # config.toml, resolved
    training: dict[str, np.ndarray] | None = None  # columns of training.csv; "attempt" 1.. (1 if absent)
    q: np.ndarray | None = None  # (states, 4)
    firmware_size: dict | None = None  # firmware/size.json (gridwalk firmware build)
    sim_summary: dict | None = None  # firmware/sim/summary.json (gridwalk firmware sim): "lines" with t_ms, text
    sim_check: dict | None = None  # firmware/sim/check.json: the simulated poses against the plan's
    twin: dict | None = None  # twin/twin.json (gridwalk twin)
    calibration: dict[str, dict] = field(default_factory=dict)  # calibration/*.json by file stem
    pictures: list[tuple[str, Path]] = field(default_factory=list)  # PNGs other stages drew: (title, path)
    trials_summary: dict | None = None  # real trials (`gridwalk report --trials FILE`), calibrate.trials.summarise
    trials_csv: str | None = None  # the table they came from, kept in report/trials.csv

    @property
    def kind(self) -> str:
        """"route" (a learned map) or "calibration" (`gridwalk calibrate plan`: no map, no route)."""
        return self.plan.get("kind", "route")

    @property
    def rows(self) -> list[str]:
        return list(self.plan["map"])

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.plan["map"]), len(self.plan["map"][0])


def _json(path: Path, what: str) -> dict | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(read_text(path, what, limit=PLAN_MAX_BYTES))  # a 1024 x 1024 map's is 1.4 MiB
    except json.JSONDecodeError as e:
        raise UserError(f"{what}: not valid JSON ({e.msg}, line {e.lineno})") from None
    if not isinstance(data, dict):
        raise UserError(f"{what}: not a JSON object")
    return data


def read_training(path: Path) -> dict[str, np.ndarray]:
    """training.csv -> columns. Older run folders have no attempt column: one attempt."""
    text = read_text(path, f"{path}", limit=PLAN_MAX_BYTES)  # 128 000 episodes are about 5 MB
    header, _, body = text.partition("\n")
    names = header.strip().split(",")
    missing = [n for n in TRAINING_FIELDS[1:] if n not in names]
    if missing:
        raise UserError(f"{path}: no column {missing[0]!r} (want {', '.join(TRAINING_FIELDS)})")
    try:
        table = np.loadtxt(body.splitlines(), delimiter=",", ndmin=2) if body.strip() else np.empty((0, len(names)))
    except ValueError as e:
        raise UserError(f"{path}: not a table of numbers ({e})") from None
    cols = {n: table[:, i] for i, n in enumerate(names)}
    if "attempt" not in cols:
        cols["attempt"] = np.ones(len(table))
    return {n: cols[n] for n in TRAINING_FIELDS}


def load(run_dir: str | Path, trials: str | Path | None = None, cell_cm: float | None = None) -> RunFolder:
    """trials: a table of real trials (multiplier, trial, reached[, error_cm]); without it, the one a previous
    `gridwalk report --trials` kept in report/trials.csv."""
    d = Path(run_dir)
    if not d.is_dir():
        raise UserError(f"run folder {run_dir}: not a folder")
    plan = _json(d / "plan.json", f"run folder {run_dir}: plan.json")
    if plan is None:
        raise UserError(f"run folder {run_dir}: no plan.json (make one with `gridwalk run ... --out {run_dir}`)")
    need = ("motion",) if plan.get("kind") == "calibration" else ("map", "actions", "cells", "coords", "motion")
    for key in need:
        if key not in plan:
            raise UserError(f"run folder {run_dir}: plan.json has no {key!r}")
    config = {}
    if (d / "config.toml").is_file():
        try:
            config = tomllib.loads(read_text(d / "config.toml", f"{d / 'config.toml'}"))
        except tomllib.TOMLDecodeError as e:
            raise UserError(f"{d / 'config.toml'}: not valid TOML ({e})") from None
    run = RunFolder(d, plan, config)
    if (d / "training.csv").is_file():
        run.training = read_training(d / "training.csv")
    if (d / "q_table.npy").is_file() and run.kind == "route":
        q = np.load(d / "q_table.npy", allow_pickle=False)
        n_rows, n_cols = run.shape
        if q.shape == (n_rows * n_cols, 4):
            run.q = q
    fw = d / "firmware"
    run.firmware_size = _json(fw / "size.json", f"{fw / 'size.json'}")
    if run.firmware_size is not None:
        for key in ("flash_bytes", "sram_static_bytes", "flash_usable", "sram"):
            v = run.firmware_size.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key in ("flash_usable", "sram") else 0):
                raise UserError(f"{fw / 'size.json'}: {key} is not a byte count ({v!r})")
    run.sim_summary = _json(fw / "sim" / "summary.json", f"{fw / 'sim' / 'summary.json'}")
    check = _json(fw / "sim" / "check.json", f"{fw / 'sim' / 'check.json'}")
    run.sim_check = check.get("check") if check else None
    run.twin = _json(d / "twin" / "twin.json", f"{d / 'twin' / 'twin.json'}")
    if (d / "twin" / "trajectory.png").is_file():
        run.pictures.append(("Digital twin: the simulated walk (gridwalk twin)", d / "twin" / "trajectory.png"))
    kept = d / "report" / "trials.csv"
    source = Path(trials) if trials is not None else (kept if kept.is_file() else None)
    if source is not None:
        from gridwalk.calibrate.trials import read_trials, summarise

        cell = cell_cm if cell_cm is not None else float(plan.get("cell_mm") or 455.0) / 10
        run.trials_summary = summarise(read_trials(str(source)), cell_cm=cell)
        run.trials_csv = read_text(source, f"trials {source}")
    cal = d / "calibration"
    if cal.is_dir():
        for p in sorted(cal.glob("*.json")):
            data = _json(p, str(p))
            if data is not None:
                run.calibration[p.stem] = data
        _check_calibration(run.calibration, cal)
        for p in sorted(cal.glob("*.png")):
            if p.stem not in DRAWN_CALIBRATION or p.stem not in run.calibration:  # the report redraws those
                run.pictures.append((f"Calibration: {p.stem.replace('_', ' ')} (gridwalk calibrate)", p))
    return run


# calibration/<stem>.json of `gridwalk calibrate twin --report RUN_DIR/calibration` that the report draws itself
DRAWN_CALIBRATION = ("fit", "fig6")


def _check_calibration(cal: dict[str, dict], folder: Path) -> None:
    """The parts of fit.json and fig6.json the report reads, checked so that a damaged file is a one-line error."""
    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    fit = cal.get("fit")
    if fit is not None:
        figs, params = fit.get("figures"), fit.get("parameters", {})
        ok = (isinstance(figs, dict) and all(isinstance(v, dict) and number(v.get("measured"))
                                             and number(v.get("twin")) and number(v.get("tolerance", 0))
                                             for v in figs.values())
              and isinstance(params, dict) and all(isinstance(p, dict) and number(p.get("value"))
                                                   and number(p.get("was")) and isinstance(p.get("range", []), list)
                                                   and all(map(number, p.get("range", []))) for p in params.values()))
        if not ok:
            raise UserError(f"{folder / 'fit.json'}: not a fit of `gridwalk calibrate twin` (figures with measured "
                            "and twin numbers, parameters with value and was)")
    pred = cal.get("fig6")
    if pred is not None:
        rows = pred.get("multipliers")

        def model_ok(r) -> bool:
            iv = r.get("interval")
            return (isinstance(r, dict) and number(r.get("rate")) and isinstance(iv, list) and len(iv) == 2
                    and all(map(number, iv)) and isinstance(r.get("reached"), int) and isinstance(r.get("trials"), int))

        ok = (number(pred.get("trials")) and isinstance(rows, list) and rows
              and all(isinstance(r, dict) and isinstance(r.get("multiplier"), int) and "twin" in r
                      and all(model_ok(r[m]) for m in ("twin", "measured") if m in r) for r in rows))
        if not ok:
            raise UserError(f"{folder / 'fig6.json'}: not a Fig. 6 prediction of `gridwalk calibrate twin` "
                            "(trials, multipliers with rate, interval, reached and trials per model)")

"""The `gridwalk` command. Bad input of any kind: one line `error: ...` on stderr, exit status 2, nothing written."""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from gridwalk import __version__
from gridwalk.errors import Note, UserError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse would print usage and exit; we want one line
        raise UserError(f"{self.prog}: {message}")


# (flag, RunConfig field, help). Values stay strings here; config.validate checks them all alike.
RUN_FLAGS = (
    ("--map", "map", "map file, or a built-in map: 4x4, 8x8"),
    ("--out", "out", "output folder (default runs/<map name>)"),
    ("--seed", "seed", "random seed (default 0)"),
    ("--episodes", "episodes", "episodes, or auto: 500 and more until the route is shortest (default auto)"),
    ("--max-episodes", "max_episodes", "cap of --episodes auto (default 128000)"),
    ("--alpha", "alpha", "learning rate (default 0.1)"),
    ("--gamma", "gamma", "discount (default 0.99)"),
    ("--max-steps", "max_steps", "environment steps per episode, or auto: 1000 or one whole try (default auto)"),
    ("--eps-min", "eps_min", "epsilon floor (default 0.01)"),
    ("--eps-max", "eps_max", "epsilon at episode 0 (default 1.0)"),
    ("--eps-decay", "eps_decay", "epsilon decay rate per episode (default 0.01)"),
    ("--ties", "ties", "greedy ties while training: first (lowest index) or random (default first)"),
    ("--init", "init", "initial Q: zero (the paper), optimistic or heuristic (default zero)"),
    ("--episode", "episode", "block (1000 steps with restarts, the authors') or try (default block)"),
    ("--time-limit", "time_limit", "steps of one try inside a block, or auto (default auto)"),
    ("--slippery", "slippery", "slippery moves as Gymnasium's is_slippery: true/false (default false)"),
    ("--learner", "learner", "training loop: compiled, or gymnasium (the same algorithm through Gymnasium's "
                             "API, slow; needs gridwalk[gym]) (default compiled)"),
    ("--motion", "motion", "motion plan mode: heading or paper (default heading)"),
    ("--heading", "heading", "start heading: Up, Down, Left, Right (default Down)"),
    ("--forward-multiplier", "forward_multiplier", "forward-creep calls per cell (default: the profile's)"),
    ("--counts", "counts", "calls per cell and turn: fixed, diffused (error diffusion) or auto (default: "
                           "diffused for a calibrated profile in heading mode, else fixed)"),
    ("--cell-cm", "cell_cm", "the floor's cell size in cm (default: the profile's)"),
    ("--profile", "profile", "robot profile TOML (default: the paper's quadruped)"),
)


def _add_run_flags(p: argparse.ArgumentParser, skip=()):
    for flag, dest, help_ in RUN_FLAGS:
        if flag not in skip:
            p.add_argument(flag, dest=dest, default=None, metavar=dest.upper(), help=help_)


def _overrides(args) -> dict:
    return {dest: getattr(args, dest, None) for _, dest, _ in RUN_FLAGS}


def _say(msg: str) -> None:
    print(msg, flush=True)


def _console():
    """A rich console on stderr when a person is watching, else None (pipes and CI stay plain)."""
    if not sys.stderr.isatty():
        return None
    from rich.console import Console

    return Console(stderr=True)


def _attempt_printer(console):
    def show(attempt) -> None:
        if console is not None:
            state = "[green]shortest and safe[/]" if attempt.problem is None else f"[yellow]{attempt.problem}[/]"
            console.print(f"  learned {attempt.episodes} episodes ({attempt.init} start): {state}")
    return show


def cmd_run(args) -> int:
    from gridwalk import pipeline
    from gridwalk.config import resolve
    from gridwalk.runs import check_out_dir

    cfg = resolve(args.config, _overrides(args))
    out = cfg.out or str(Path("runs") / Path(cfg.map).stem)
    check_out_dir(out)
    t0 = time.perf_counter()
    console = _console()
    if console is None:
        res = pipeline.compute(cfg)
    else:
        with console.status("learning ..."):
            res = pipeline.compute(cfg, on_attempt=_attempt_printer(console))
    plan = pipeline.write(res, out)
    est = plan["estimated_robot_seconds_by_mode"]
    _say(f"route ({plan['route_length']} moves, shortest {plan['shortest_length']}): {' '.join(plan['actions'])}")
    _say(f"coords: {' '.join(f'({x},{y})' for x, y in plan['coords'])}")
    _say(f"learned in {plan['episodes_used']} episodes; motion plan: {len(plan['motion'])} steps, "
         f"{sum(plan['motion_calls'].values())} gait calls")
    _say("estimated robot time: " + ", ".join(
        f"{m} mode {v:.1f} s ({v / 60:.1f} min){' <- this plan' if m == cfg.motion else ''}"
        for m, v in est.items()))
    _say(f"wrote {out}/ (plan.json, dataArray.h, q_table.npy, q_table.csv, training.csv, config.toml) "
         f"in {time.perf_counter() - t0:.2f} s")
    return 0


def cmd_batch(args) -> int:
    from gridwalk import batch
    from gridwalk.config import resolve
    from gridwalk.files import read_toml
    from gridwalk.runs import check_out_dir

    if not args.maps:
        raise UserError("batch: give at least one map")
    base = resolve(args.config, {**_overrides(args), "map": args.maps[0], "out": args.out}, tables=("sweep",))
    table = read_toml(args.config, f"config {args.config}").get("sweep") if args.config else None
    sweeps = batch.parse_sweeps(args.sweep, table)
    jobs = batch.default_jobs() if args.jobs is None else _positive("--jobs", args.jobs)
    out = Path(base.out or "runs/batch")
    check_out_dir(str(out))
    tasks = batch.plan_tasks(args.maps, base, sweeps)
    console = _console()
    progress = show = None
    if console is not None:
        from rich.progress import Progress

        progress = Progress(console=console, transient=True)
        bar = progress.add_task("maps", total=len(tasks))

        def show(o) -> None:
            progress.update(bar, advance=1, description=f"{o.row['status']:5s} {o.row['run folder']}")
    try:
        if progress is not None:
            progress.start()
        rows = batch.run_batch(tasks, out, jobs=jobs, backend=args.backend, address=args.address,
                               progress=show)
    finally:
        if progress is not None:
            progress.stop()
    failed = sum(r["status"] != "ok" for r in rows)
    _say(f"{len(rows) - failed} of {len(rows)} runs solved; summary in {out / 'summary.csv'}")
    if failed:
        print(f"error: {failed} of {len(rows)} runs failed (see {out / 'summary.csv'})", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def _positive(flag: str, v: str) -> int:
    try:
        n = int(v)
    except ValueError:
        raise UserError(f"{flag}: {v!r} is not a whole number") from None
    if not 1 <= n <= 4096:
        raise UserError(f"{flag}: {n} is out of range (want 1..4096)")
    return n


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gridwalk", description="A floor grid to a walking robot: learn, route, plan, export.")
    p.add_argument("--version", action="version", version=f"gridwalk {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    run = sub.add_parser("run", help="learn a map and write a run folder (plan.json, dataArray.h, ...)")
    run.add_argument("config", nargs="?", default=None, help="a run config TOML (flags override it)")
    _add_run_flags(run)
    run.set_defaults(func=cmd_run)

    batch = sub.add_parser("batch", help="run many maps; OUT/<map>/ per map and OUT/summary.csv")
    batch.add_argument("maps", nargs="*", help="map files")
    batch.add_argument("--config", default=None, help="a run config TOML applied to every map "
                       "(its [sweep] table sweeps like --sweep)")
    batch.add_argument("--sweep", action="append", metavar="KEY=VALUES",
                       help="run every map with each value: seed=0..9, episodes=500,2000 (repeat for a cross "
                            "product; summary.csv gets a column per key)")
    batch.add_argument("--jobs", default=None, metavar="N", help="parallel workers (default: the machine's cores)")
    batch.add_argument("--backend", default="process", choices=("process", "ray"),
                       help="process: a pool on this machine; ray: tasks on Ray, needs gridwalk[ray] (default process)")
    batch.add_argument("--address", default=None, metavar="ADDR",
                       help="with --backend ray: the cluster to join (e.g. auto, or ray://HEAD:10001); "
                            "default: RAY_ADDRESS, else a local Ray with --jobs CPUs")
    _add_run_flags(batch, skip=("--map",))
    batch.set_defaults(func=cmd_batch)

    from gridwalk import firmware
    from gridwalk.calibrate import cli as calibrate_cli
    from gridwalk.robot import cli as robot_cli

    robot_cli.register(sub)
    firmware.register(sub)
    calibrate_cli.register(sub)
    return p


def _print_notes(message, category, filename, lineno, file=None, line=None, _default=warnings.showwarning):
    if issubclass(category, Note):
        print(f"note: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        _default(message, category, filename, lineno, file, line)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    with warnings.catch_warnings():
        warnings.simplefilter("default", Note)  # each note once
        warnings.showwarning = _print_notes
        return _main(argv)


def _main(argv) -> int:
    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "func", None):
            raise UserError("choose a command: run, batch, robot or firmware (see gridwalk --help)")
        return int(args.func(args) or 0)
    except UserError as e:
        msg = " ".join(str(e).split())  # exactly one line
        print(f"error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as e:  # a bug of ours: still one line, the traceback on request
        if os.environ.get("GRIDWALK_DEBUG"):
            raise
        print(f"error: internal error {type(e).__name__}: {e} (GRIDWALK_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return 1

"""The `gridwalk` command. Bad input of any kind: one line `error: ...` on stderr, exit status 2, nothing written."""

from __future__ import annotations

import argparse
import errno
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


def _add_run_flags(p: argparse.ArgumentParser, skip=()):
    """One flag per RunConfig setting (gridwalk.config): --name-with-dashes, its help from the declaration.
    Values stay text here; config.validate checks flags and TOML values alike."""
    from gridwalk.config import SETTINGS

    for f in SETTINGS:
        flag = "--" + f.name.replace("_", "-")
        if flag not in skip:
            p.add_argument(flag, dest=f.name, default=None, metavar=f.name.upper(), help=f.metadata["help"])


def _overrides(args) -> dict:
    from gridwalk.config import FIELD_NAMES

    return {name: getattr(args, name, None) for name in FIELD_NAMES}


def _say(msg: str) -> None:
    print(msg, flush=True)


def _console(quiet: bool = False):
    """A rich console on stderr when a person is watching (stdout and stderr terminals), else None: pipes, CI
    and --quiet stay plain."""
    if quiet or not (sys.stdout.isatty() and sys.stderr.isatty()):
        return None
    from rich.console import Console

    return Console(stderr=True)


def _attempt_printer(console):
    def show(attempt) -> None:
        if console is not None:
            state = "[green]shortest and safe[/]" if attempt.problem is None else f"[yellow]{attempt.problem}[/]"
            console.print(f"  learned {attempt.episodes} episodes ({attempt.init} start): {state}")
    return show


def _short(items: list[str], head: int = 10, tail: int = 2) -> str:
    return " ".join(items if len(items) <= head + tail + 1 else [*items[:head], "...", *items[-tail:]])


def summary_table(plan: dict, out: str, mode: str, files: list[str], seconds: float) -> str:
    """The end of `gridwalk run`: what the robot will do and where everything went, one row per topic."""
    est = plan["estimated_robot_seconds_by_mode"]
    attempts = plan["learning"]["attempts"]
    other = ", ".join(f"{m} mode {v:.1f} s ({v / 60:.1f} min)" for m, v in est.items() if m != mode)
    rows = [
        ("route", f"{plan['route_length']} moves (shortest {plan['shortest_length']}): "
                  + _short(plan["actions"])),
        ("cells", f"{len(plan['cells'])}, Table I (x,y): " + _short([f"({x},{y})" for x, y in plan["coords"]])),
        ("learned", f"{plan['episodes_used']} episodes"
                    + (f" (attempt {len(attempts)} of --episodes auto)" if len(attempts) > 1 else "")),
        ("motion", f"{len(plan['motion'])} steps, {sum(plan['motion_calls'].values())} gait calls"),
        ("robot time", f"{mode} mode {est[mode]:.1f} s ({est[mode] / 60:.1f} min) <- this plan"
                       + (f"; {other}" if other else "")),
        ("files", f"{out.rstrip('/')}/ " + " ".join(files)),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines) + f"\n{'':<{width}}  written in {seconds:.2f} s"


RUN_FILES = ["plan.json", "dataArray.h", "q_table.npy", "q_table.csv", "training.csv", "config.toml", "map.txt",
             "robot.toml"]


def _report_wanted(args) -> bool:
    """Whether `run` draws RUN_DIR/report/: not with --no-report or GRIDWALK_NO_REPORT=1, nor without Pillow."""
    if args.no_report or os.environ.get("GRIDWALK_NO_REPORT", "") not in ("", "0"):
        return False
    from gridwalk.report import available
    from gridwalk.report.build import NOT_AVAILABLE

    if not available():
        print(f"note: no report/: {NOT_AVAILABLE}; --no-report skips it", file=sys.stderr)
        return False
    return True


def cmd_run(args) -> int:
    from gridwalk.config import resolve
    from gridwalk.grid import read_map
    from gridwalk.runs import check_out_dir, safe_name

    t0 = time.perf_counter()
    cfg = resolve(args.config, _overrides(args))
    out = cfg.out or str(Path("runs") / safe_name(Path(cfg.map).stem))
    inputs = (cfg.map, cfg.profile, args.config)
    check_out_dir(out, force=args.force, inputs=inputs, kind="run")
    rows = read_map(cfg.map)
    report = _report_wanted(args)
    from gridwalk import pipeline

    console = _console(args.quiet)
    if console is None:
        res = pipeline.compute(cfg, rows=rows)
    else:
        with console.status("learning ..."):
            res = pipeline.compute(cfg, on_attempt=_attempt_printer(console), rows=rows)
    plan = pipeline.write(res, out, force=args.force, inputs=inputs)
    files = list(RUN_FILES)
    if report:
        from gridwalk.report import write as write_report

        drawn = write_report(out)
        files.append(f"report/ ({', '.join(drawn.pictures)}, report.html)")
    if not args.quiet:
        _say(summary_table(plan, out, cfg.motion, files, time.perf_counter() - t0))
    return 0


def cmd_batch(args) -> int:
    from gridwalk import batch
    from gridwalk.config import resolve
    from gridwalk.files import read_toml
    from gridwalk.runs import atomic_dir, check_out_dir

    if not args.maps:
        raise UserError("batch: give at least one map")
    base = resolve(args.config, {**_overrides(args), "map": args.maps[0], "out": args.out}, tables=("sweep",))
    table = read_toml(args.config, f"config {args.config}").get("sweep") if args.config else None
    sweeps = batch.parse_sweeps(args.sweep, table)
    jobs = batch.default_jobs() if args.jobs is None else _positive("--jobs", args.jobs)
    if args.address is not None and args.backend != "ray":
        raise UserError("--address goes with --backend ray (the cluster to run on)")
    out = Path(base.out or "runs/batch")
    inputs = (*args.maps, base.profile, args.config)
    check_out_dir(str(out), force=args.force, inputs=inputs, kind="batch")
    tasks = batch.plan_tasks(args.maps, base, sweeps)
    console = _console(args.quiet)
    progress = show = after = None
    if console is not None:
        from rich.progress import Progress

        progress = Progress(console=console, transient=True)
        bar = progress.add_task("maps", total=len(tasks))

        def show_row(o) -> None:
            progress.update(bar, advance=1, description=f"{o.row['status']:5s} {o.row['run folder']}")
        show = show_row
    if args.report:
        from gridwalk.report import write as write_report

        def report_after(run_dir) -> None:  # in the driver, once the run folder is written
            write_report(run_dir)
        after = report_after
    try:
        if progress is not None:
            progress.start()
        # The batch folder is one atomic folder: its run folders and summary.csv appear together.
        with atomic_dir(out, kind="batch", force=args.force, inputs=inputs) as tmp:
            rows = batch.run_batch(tasks, tmp, jobs=jobs, backend=args.backend, address=args.address,
                                   progress=show, after_write=after)
    finally:
        if progress is not None:
            progress.stop()
    failed = sum(r["status"] != "ok" for r in rows)
    what = "runs" if sweeps else "maps"
    if not args.quiet:
        _say(f"{len(rows) - failed} of {len(rows)} {what} solved; summary in {out / 'summary.csv'}")
    if failed:
        print(f"error: {failed} of {len(rows)} {what} failed (see {out / 'summary.csv'})", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


FORCE_HELP = ("replace --out even if it holds files gridwalk did not write (never /, the home or current "
              "folder, a folder with a .git or with the input files)")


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

    run = sub.add_parser("run", help="learn a map and write a run folder (plan.json, dataArray.h, report/ ...)")
    run.add_argument("config", nargs="?", default=None, help="a run config TOML (flags override it)")
    _add_run_flags(run)
    run.add_argument("--force", action="store_true", help=FORCE_HELP)
    run.add_argument("--no-report", action="store_true",
                     help="do not draw RUN_DIR/report/ (figures, report.html); GRIDWALK_NO_REPORT=1 makes it the default")
    run.add_argument("--quiet", action="store_true", help="print nothing but errors")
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
    batch.add_argument("--force", action="store_true", help=FORCE_HELP)
    batch.add_argument("--report", action="store_true", help="also draw OUT/<map>/report/ for every solved map")
    batch.add_argument("--quiet", action="store_true", help="print nothing but errors")
    batch.set_defaults(func=cmd_batch)

    from gridwalk import firmware
    from gridwalk.calibrate import cli as calibrate_cli
    from gridwalk.report import cli as report_cli
    from gridwalk.robot import cli as robot_cli
    from gridwalk.sim import cli as twin_cli

    robot_cli.register(sub)
    firmware.register(sub)
    calibrate_cli.register(sub)
    report_cli.register(sub)
    from gridwalk.link import cli as link_cli

    link_cli.register(sub)
    twin_cli.register(sub)
    return p


def _os_error(e: OSError) -> str:
    """The environment refused (full disk, permissions, read-only file system ...): one line, no traceback."""
    where = f" ({e.filename})" if e.filename else ""
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device{where}; nothing was written"
    return f"{e.strerror or e}{where}"


def _quiet_stdout() -> None:
    """After a failed write to stdout, the interpreter's final flush would fail again: point it at /dev/null."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):
        pass


def _print_notes(message, category, filename, lineno, file=None, line=None, _default=warnings.showwarning):
    if issubclass(category, Note):
        print(f"note: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        _default(message, category, filename, lineno, file, line)


def main(argv=None) -> int:
    from gridwalk.runs import install_signal_handlers

    if argv is None:
        argv = sys.argv[1:]
        install_signal_handlers()  # SIGTERM and SIGHUP clean up like Ctrl-C (only for the real command)
    with warnings.catch_warnings():
        warnings.simplefilter("default", Note)  # each note once
        warnings.showwarning = _print_notes
        return _main(argv)


def _main(argv) -> int:
    from gridwalk.runs import Terminated

    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "func", None):
            raise UserError("choose a command: run, batch, robot, firmware, stream, twin or report (see gridwalk --help)")
        code = int(args.func(args) or 0)
        sys.stdout.flush()
        return code
    except UserError as e:
        msg = " ".join(str(e).split())  # exactly one line
        print(f"error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted; nothing half-written was left", file=sys.stderr)
        return 130
    except Terminated as t:
        import signal

        print(f"error: stopped by {signal.Signals(t.signum).name}; nothing half-written was left", file=sys.stderr)
        return 128 + t.signum
    except BrokenPipeError:
        _quiet_stdout()
        return 1
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG) and e.filename is None:
            _quiet_stdout()  # most likely stdout itself (`> /dev/full`)
        print(f"error: {' '.join(_os_error(e).split())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as e:  # a bug of ours: still one line, the traceback on request
        if os.environ.get("GRIDWALK_DEBUG"):
            raise
        print(f"error: internal error {type(e).__name__}: {e} (GRIDWALK_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return 1

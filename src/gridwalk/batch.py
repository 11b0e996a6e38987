"""`gridwalk batch`: many maps, times a sweep of settings, on a process pool or a Ray cluster.

The driver reads every input once (maps, the robot profile), validates every task's config before anything
runs, and hands each worker a self-contained task. A worker learns and renders the whole run folder in memory
(pipeline.render); the driver writes it (pipeline.write_files, atomically). So a run folder has the same bytes
whatever the backend, the number of jobs or the order the tasks finish in: each task is a pure function of its
config (seeded per task), and summary.csv lists the tasks in input order.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import os
import re
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from gridwalk.config import FIELD_NAMES, RunConfig, validate
from gridwalk.errors import UserError

SUMMARY_COLUMNS = ("map", "run folder", "rows", "cols", "status", "route length", "shortest length",
                   "episodes used", "seconds", "error")
NOT_SWEPT = ("map", "out")
BACKENDS = ("process", "ray")


# ---- sweeps -------------------------------------------------------------------------------------------

def sweep_values(key: str, spec) -> list:
    """`0..9` (whole numbers, both ends included), `500,2000` or a TOML list -> the values of one key."""
    if key not in FIELD_NAMES or key in NOT_SWEPT:
        known = ", ".join(k for k in FIELD_NAMES if k not in NOT_SWEPT)
        raise UserError(f"sweep: {key!r} is not a setting that can be swept (known: {known})")
    if isinstance(spec, list):
        values = spec
    elif isinstance(spec, str):
        m = re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", spec)
        if m:
            lo, hi = int(m[1]), int(m[2])
            if hi < lo:
                raise UserError(f"sweep {key}: the range {spec!r} is empty")
            if hi - lo >= 100_000:
                raise UserError(f"sweep {key}: the range {spec!r} has more than 100000 values")
            values = list(range(lo, hi + 1))
        else:
            values = [v.strip() for v in spec.split(",")]
    else:
        values = [spec]
    if not values or any(v == "" for v in values):
        raise UserError(f"sweep {key}: {spec!r} has an empty value (want a..b or v1,v2,...)")
    if len(set(map(str, values))) != len(values):
        raise UserError(f"sweep {key}: {spec!r} repeats a value")
    return values


def parse_sweeps(flags: list[str] | None, table: dict | None) -> dict[str, list]:
    """`--sweep key=spec` flags (later ones win over the config's `[sweep]` table) -> {key: values}."""
    sweeps: dict[str, list] = {}
    if table is not None and not isinstance(table, dict):
        raise UserError("sweep: in a config file it is a table: [sweep] then key = \"0..9\" or key = [1, 2]")
    for key, spec in (table or {}).items():
        sweeps[key] = sweep_values(key, spec)
    for flag in flags or ():
        key, eq, spec = flag.partition("=")
        if not eq:
            raise UserError(f"--sweep {flag!r}: want KEY=VALUES, e.g. seed=0..9 or episodes=500,2000")
        key = key.strip().replace("-", "_")
        sweeps.pop(key, None)
        sweeps[key] = sweep_values(key, spec)
    return sweeps


def combinations(sweeps: dict[str, list]) -> list[dict]:
    """The cross product, in the order given, the last key changing fastest."""
    keys = list(sweeps)
    return [dict(zip(keys, vs)) for vs in itertools.product(*(sweeps[k] for k in keys))]


_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")
RESERVED = ("summary.csv", "manifest.json")  # the batch folder's own files


def folder_names(maps: list[str], combos: list[dict]) -> list[str]:
    """One run folder name per map and sweep combination, in that order: the map's stem made safe
    (runs.safe_name), never a batch file's name, then `_key-value` per swept key (values in [A-Za-z0-9._+-]);
    `-2`, `-3`, ... keep them unique, even on a case-insensitive file system."""
    from gridwalk.runs import NAME_MAX_BYTES, safe_name

    names, used = [], set()
    for m in maps:
        stem = safe_name(Path(m).stem)
        if stem.lower() in RESERVED:
            stem = f"{stem}-map"
        for combo in combos:
            base = "_".join([stem, *(f"{k}-{_UNSAFE.sub('_', str(v))}" for k, v in combo.items())])
            base = base.encode("utf-8", "surrogateescape")[:NAME_MAX_BYTES].decode("utf-8", "ignore")
            name, k = base, 2
            while name.lower() in used:
                name, k = f"{base}-{k}", k + 1
            used.add(name.lower())
            names.append(name)
    return names


# ---- tasks --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    index: int  # position in summary.csv
    map: str  # as the user named it
    name: str  # run folder under OUT
    swept: dict
    cfg: RunConfig
    inputs: object = None  # pipeline.Inputs (map rows, profile) read by the driver; None: unreadable map
    error: str = ""  # why the map could not be read


@dataclass(frozen=True)
class Outcome:
    index: int
    row: dict  # summary columns
    files: dict[str, bytes] | None  # the run folder, None when the task failed


def plan_tasks(maps: list[str], base: RunConfig, sweeps: dict[str, list]) -> list[Task]:
    """One task per map and sweep combination; every config validated here, before anything runs."""
    from gridwalk import pipeline
    from gridwalk.grid import read_map

    combos = combinations(sweeps) or [{}]
    checked = [validate(dataclasses.replace(base, map=maps[0], out=None, **c))
               for c in combos]  # a bad swept value is refused before any work: exit 2, nothing written
    profiles = {}  # each robot profile read once (the profile can be swept)
    for cfg in checked:
        if cfg.profile not in profiles:
            profiles[cfg.profile] = pipeline.read_profile(cfg)
    tasks, read = [], {}
    names = iter(folder_names(maps, combos))
    for m in maps:
        if m not in read:
            try:
                read[m] = read_map(m), ""
            except UserError as e:
                read[m] = None, " ".join(str(e).split())
        rows, err = read[m]
        for combo, cfg in zip(combos, checked):
            name = next(names)
            inputs = pipeline.Inputs(rows, *profiles[cfg.profile]) if rows is not None else None
            tasks.append(Task(len(tasks), m, name, combo, dataclasses.replace(cfg, map=m), inputs, err))
    return tasks


def run_task(task: Task) -> Outcome:
    """In a worker: learn, plan and render one run folder; a failure is a summary row, never an exception."""
    from gridwalk import pipeline

    t0 = time.perf_counter()
    row = {"map": task.map, "run folder": task.name, **{k: str(v) for k, v in task.swept.items()},
           "rows": "", "cols": "", "status": "error", "route length": "", "shortest length": "",
           "episodes used": "", "error": task.error}
    files = None
    if task.inputs is not None:
        row["rows"], row["cols"] = len(task.inputs.rows), len(task.inputs.rows[0])
        try:
            res = pipeline.compute(task.cfg, inputs=task.inputs)
            plan, files = pipeline.render(res)
            row.update({"status": "ok", "route length": plan["route_length"],
                        "shortest length": plan["shortest_length"], "episodes used": plan["episodes_used"]})
        except UserError as e:
            row["error"] = " ".join(str(e).split())
        except Exception as e:  # a bug of ours: this map's row says so, the other maps go on
            row["error"] = f"internal error {type(e).__name__}: {' '.join(str(e).split())}"
    row["seconds"] = f"{time.perf_counter() - t0:.3f}"
    return Outcome(task.index, row, files)


# ---- backends: each calls done(outcome) in the driver as tasks finish ---------------------------------

def _serial(tasks, done, jobs, address):
    for t in tasks:
        done(run_task(t))


def _process_pool(tasks, done, jobs, address):
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["gridwalk.batch", "gridwalk.pipeline"])
    # The workers (and the fork server) start with SIGINT blocked: a Ctrl-C reaches only the driver, which stops
    # them itself, so no worker dies half-way through an import printing a traceback.
    mask = getattr(signal, "pthread_sigmask", None)
    old = mask(signal.SIG_BLOCK, {signal.SIGINT}) if mask else None
    try:
        ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_ignore_sigint)
        pending = {ex.submit(run_task, t): t for t in tasks}
    finally:
        if mask:
            mask(signal.SIG_SETMASK, old)  # a Ctrl-C that came meanwhile is raised here, in the try below
    workers = []
    try:
        workers = list((getattr(ex, "_processes", None) or {}).values())
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                t = pending.pop(f)
                try:
                    done(f.result())
                except BrokenProcessPool:  # a worker died (killed, out of memory): its tasks fail, not the batch
                    done(_failed(t, "a worker process died (killed or out of memory)"))
        ex.shutdown()
    except BaseException:  # Ctrl-C: no new task starts, running workers are stopped now
        workers += list((getattr(ex, "_processes", None) or {}).values())
        for p in workers:
            p.terminate()
        ex.shutdown(wait=True, cancel_futures=True)
        raise


def _ignore_sigint() -> None:
    """A worker's first act: Ctrl-C is the driver's to handle (it stops the workers), even where the blocked
    mask was not inherited."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ray(tasks, done, jobs, address):
    try:
        import ray
    except ImportError:
        raise UserError("--backend ray needs Ray: pip install 'gridwalk[ray]'") from None
    started = not ray.is_initialized()
    if started:
        import logging

        try:
            ray.init(address=address, include_dashboard=False, logging_level=logging.WARNING,
                     log_to_driver=False, **({"num_cpus": jobs} if address is None and jobs else {}))
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise UserError(f"--backend ray: cannot reach Ray at {address or 'a local instance'}: "
                            f"{' '.join(str(e).split())[:200]}") from None
    remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
    pending = {remote.remote(t): t for t in tasks}
    try:
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1)
            for ref in finished:
                t = pending.pop(ref)
                try:
                    done(ray.get(ref))
                except ray.exceptions.RayError as e:
                    done(_failed(t, f"Ray: {type(e).__name__}"))
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


def _failed(task: Task, why: str) -> Outcome:
    row = {"map": task.map, "run folder": task.name, **{k: str(v) for k, v in task.swept.items()},
           "status": "error", "error": why}
    return Outcome(task.index, row, None)


# ---- the driver ---------------------------------------------------------------------------------------

def run_batch(tasks: list[Task], out: Path, *, jobs: int, backend: str = "process", address: str | None = None,
              progress=None, after_write=None) -> list[dict]:
    """Runs every task, writes out/<run folder>/ for each solved one as it finishes and out/summary.csv at the
    end (out: the batch folder being written, cli's atomic_dir); returns the summary rows in input order. `after_write(run_dir)` is called for each folder written (the
    report), `progress(outcome)` after each task."""
    from gridwalk import pipeline

    rows: list[dict | None] = [None] * len(tasks)

    def done(o: Outcome) -> None:
        if o.files is not None:
            pipeline.write_files(o.files, out / o.row["run folder"])
            if after_write:
                after_write(out / o.row["run folder"])
        rows[o.index] = o.row
        if progress:
            progress(o)

    if backend == "ray":
        _ray(tasks, done, jobs, address)
    elif jobs <= 1 or len(tasks) <= 1:
        _serial(tasks, done, jobs, address)
    else:
        _process_pool(tasks, done, min(jobs, len(tasks)), address)
    swept = [k for k in (tasks[0].swept if tasks else {})]
    columns = [SUMMARY_COLUMNS[0], *swept, *SUMMARY_COLUMNS[1:]]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows([r.get(c, "") for c in columns] for r in rows)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.csv").write_text(buf.getvalue(), encoding="utf-8")  # out: the batch's atomic folder
    return rows


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1

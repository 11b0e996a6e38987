"""`gridwalk firmware build|sim|flash RUN_DIR`: the UNO firmware for a run folder.

build  copies the sketch (firmware/gridwalk/) with the run's dataArray.h and the run profile's generated
       gw_profile.h into RUN_DIR/firmware/gridwalk/ (a sketch folder that opens in the Arduino IDE), builds it
       with firmware/Makefile (avr-gcc) into RUN_DIR/firmware/, and prints flash and SRAM use.
sim    runs that very ELF in simavr (firmware/harness/gw_sim.c: virtual PCA9685 at the profile's address,
       UART capture), writes RUN_DIR/firmware/sim/{trace.csv,serial.log,summary.json}, and checks the poses
       against gridwalk.robot.plan_poses of the run's plan (gridwalk.simcheck).
flash  uploads RUN_DIR/firmware/gridwalk.hex to an UNO with avrdude (the command of firmware/toolchain.mk).

The board and toolchain facts (MCU, clock, memory, Debian packages, avrdude line) are read from
firmware/toolchain.mk, which the Makefiles include too.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

from gridwalk.errors import UserError
from gridwalk.runs import atomic_dir

SIM_START_MS = 100.0  # the simulated "start" line is typed at this time
SKETCH = "gridwalk"


def firmware_dir() -> Path:
    """The firmware sources (sketch, Makefile, toolchain.mk, harness, host build): package data of gridwalk
    (`gridwalk/firmware_sources`, in a checkout a symlink to the repository's firmware/)."""
    d = Path(str(resources.files("gridwalk") / "firmware_sources"))
    if not (d / "Makefile").is_file() or not (d / SKETCH / f"{SKETCH}.ino").is_file():
        raise UserError(f"firmware sources not found at {d} (a broken gridwalk install: reinstall it)")
    return d


@lru_cache(maxsize=4)
def _toolchain_lines(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^([A-Z_][A-Z0-9_]*)\s*:?=\s*(.*?)\s*$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def _expand(text: str, facts: dict[str, str], values: dict, depth: int = 0) -> str:
    def one(m):
        key = m.group(1)
        if key in values:
            return str(values[key])
        if key in facts and depth < 8:
            return _expand(facts[key], facts, values, depth + 1)
        raise UserError(f"firmware/toolchain.mk: $({key}) is not defined")

    return re.sub(r"\$\(([A-Z_][A-Z0-9_]*)\)", one, text)


def toolchain(name: str, **values) -> str:
    """A fact of firmware/toolchain.mk ("MCU", "APT_PKGS", ...), its $(NAME) references expanded; `values` fill
    in names the file leaves to the caller (PORT, HEX)."""
    facts = _toolchain_lines(firmware_dir() / "toolchain.mk")
    if name not in facts:
        raise UserError(f"firmware/toolchain.mk has no {name}")
    return _expand(facts[name], facts, values)


def _run_dir(path: str) -> Path:
    d = Path(path)
    if not d.is_dir():
        raise UserError(f"run folder {path}: not a folder")
    if not (d / "dataArray.h").is_file():
        raise UserError(f"run folder {path}: no dataArray.h (make one with `gridwalk run ... --out {path}`)")
    return d


def run_profile(run: Path) -> Path:
    """The run's robot profile: config.toml's `profile` (relative to the run folder), else the default."""
    from gridwalk.robot import DEFAULT_PROFILE

    cfg = run / "config.toml"
    if cfg.is_file():
        try:
            data = tomllib.loads(cfg.read_text())
        except tomllib.TOMLDecodeError as e:
            raise UserError(f"{cfg}: {e}") from None
        prof = data.get("profile")
        if prof:
            p = Path(prof)
            p = p if p.is_absolute() else run / p
            if not p.is_file():
                raise UserError(f"{cfg}: profile {prof} not found")
            return p
    return Path(DEFAULT_PROFILE)


def export_profile_header(profile: Path, out: Path) -> None:
    """gw_profile.h for `profile` into `out`: the robot's tables, generated, never typed."""
    from gridwalk.export.robot_tables import export
    from gridwalk.robot import load_profile

    export(load_profile(profile), out, golden=False)
    if not (out / "gw_profile.h").is_file():
        raise UserError(f"robot export wrote no gw_profile.h into {out}")


def _make(args: list[str], what: str) -> str:
    cmd = ["make", "--no-print-directory", "-C", str(firmware_dir())] + args
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-15:])
        raise UserError(f"{what} failed ({' '.join(cmd)}):\n{tail}")
    return r.stdout


@dataclass(frozen=True)
class Sizes:
    flash: int
    sram: int

    def text(self) -> str:
        flash, sram = memory()
        return (f"flash {self.flash} B ({100 * self.flash / flash:.1f}% of {flash}), "
                f"SRAM {self.sram} B ({100 * self.sram / sram:.1f}% of {sram}, static)")


def memory() -> tuple[int, int]:
    """(usable flash, SRAM) of the board in bytes: flash without the bootloader."""
    return int(toolchain("FLASH_USABLE")), int(toolchain("SRAM"))


def elf_sizes(elf: Path) -> Sizes:
    """Flash (.text + .data) and static SRAM (.data + .bss + .noinit) of an AVR ELF, from avr-size -A."""
    r = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sec = {}
    for line in r.stdout.splitlines():
        m = re.match(r"^(\.\w+)\s+(\d+)\s+\d+", line)
        if m:
            sec[m.group(1)] = int(m.group(2))
    return Sizes(sec.get(".text", 0) + sec.get(".data", 0),
                 sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".noinit", 0))


def build(run_path: str, start_delay_ms: int = 3000, quiet: bool = False) -> Sizes:
    run = _run_dir(run_path)
    fw = firmware_dir()
    final = (run / "firmware").resolve()
    # Built in a temporary folder that replaces RUN_DIR/firmware only when complete (an old simulation of
    # an older build goes with it): a failed build leaves the previous one as it was.
    with atomic_dir(final) as out:
        sketch = out / SKETCH
        sketch.mkdir(parents=True)
        for f in sorted((fw / SKETCH).iterdir()):
            if f.suffix in (".ino", ".h", ".cpp"):
                shutil.copy2(f, sketch / f.name)
        shutil.copy2(run / "dataArray.h", sketch / "dataArray.h")
        export_profile_header(run_profile(run), sketch)
        (out / "build").mkdir(parents=True, exist_ok=True)
        _make([f"SKDIR={sketch}", f"BUILD={out / 'build'}", f"PLAN_DIR={sketch}", f"PROFILE_DIR={sketch}",
               f"START_DELAY_MS={int(start_delay_ms)}", "all"], "firmware build")
        for ext in ("elf", "hex"):
            shutil.copy2(out / "build" / f"{SKETCH}.{ext}", out / f"{SKETCH}.{ext}")
        sizes = elf_sizes(out / f"{SKETCH}.elf")
        flash, sram = memory()
        (out / "size.json").write_text(json.dumps(
            {"flash_bytes": sizes.flash, "sram_static_bytes": sizes.sram, "flash_usable": flash,
             "sram": sram, "start_delay_ms": int(start_delay_ms)}, indent=2) + "\n")
    if not quiet:
        print(f"built {final / (SKETCH + '.hex')}: {sizes.text()}")
    return sizes


def harness(build_dir: Path) -> Path:
    _make([f"BUILD={build_dir}", "harness"], "simavr harness build")
    return build_dir / "gw_sim"


def simulate(elf: Path, out: Path, limit_ms: float, send_start_ms: float | None = SIM_START_MS,
             extra: list[str] | None = None, build_dir: Path | None = None) -> dict:
    """Run an ELF in the harness; returns the summary (with "trace", "log" paths)."""
    out.mkdir(parents=True, exist_ok=True)
    sim = harness(build_dir or (out / "harness"))
    cmd = [str(sim), str(elf), "--trace", str(out / "trace.csv"), "--log", str(out / "serial.log"),
           "--summary", str(out / "summary.json"), "--limit-ms", str(limit_ms)]
    if send_start_ms is not None:
        cmd += ["--send", f"{send_start_ms}:start"]
    cmd += extra or []
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode not in (0,):
        raise UserError(f"simavr harness failed ({r.returncode}): {r.stderr.strip()}")
    summary = json.loads((out / "summary.json").read_text())
    summary["trace"] = str(out / "trace.csv")
    summary["log"] = str(out / "serial.log")
    return summary


def sim(run_path: str, limit_ms: float | None = None, quiet: bool = False) -> dict:
    run = _run_dir(run_path)
    out = (run / "firmware").resolve()
    elf = out / f"{SKETCH}.elf"
    if not elf.is_file() or (run / "dataArray.h").stat().st_mtime > elf.stat().st_mtime:
        build(run_path, quiet=quiet)
    from gridwalk.motion import read_plan
    from gridwalk.robot import load_profile, plan_duration_s
    from gridwalk.simcheck import check_against_plan, reproduces

    profile = load_profile(run_profile(run))
    plan = None
    if (run / "plan.json").is_file():
        try:
            motion = json.loads((run / "plan.json").read_text(encoding="utf-8")).get("motion")
        except (ValueError, AttributeError):
            raise UserError(f"{run / 'plan.json'}: not a gridwalk plan (not a JSON object)") from None
        plan = read_plan(motion, f"{run / 'plan.json'}: motion") if motion else None
    if limit_ms is None:
        limit_ms = 60000.0 + (plan_duration_s(profile, plan) * 1000.0 * 1.2 if plan else 1800000.0)
    summary = simulate(elf, out / "sim", limit_ms, build_dir=out / "build",
                       extra=["--addr", str(profile.pwm.i2c_address)])
    report = {"summary": {k: v for k, v in summary.items() if k != "lines"}}
    if plan:
        report["check"] = check_against_plan(summary, profile, plan)
    (out / "sim" / "check.json").write_text(json.dumps(report, indent=2) + "\n")
    if not quiet:
        s = summary
        print(f"simavr: {s['end']} after {s['sim_ms'] / 1000:.1f} s simulated in {s['wall_s']:.1f} s "
              f"({s['speed_vs_real_time']:.1f}x real time); {s['pca9685']['bursts']} pose bursts; "
              f"log: {out / 'sim' / 'serial.log'}")
    c = report.get("check")
    if c:
        ok = reproduces(c)
        if not quiet:
            print(f"check vs plan_poses: {c['poses']}/{c['expected_poses']} poses, max count diff "
                  f"{c.get('max_count_diff')}, worst move time error {100 * c.get('worst_move_time_error', 1):.2f}%, "
                  f"ends with done: {c['log_ends_done']}, moved after done: {c['moved_after_done']} -> "
                  f"{'OK' if ok else 'MISMATCH'}")
        if not ok:
            raise UserError(f"simulated firmware does not reproduce the plan (see {out / 'sim' / 'check.json'})")
    return report


def flash_command(hex_path: Path, port: str, baud: int | None = None) -> list[str]:
    """The avrdude command of toolchain.mk, word by word (a port or path with spaces stays one word)."""
    baud = int(toolchain("BAUD_UPLOAD")) if baud is None else baud
    facts = _toolchain_lines(firmware_dir() / "toolchain.mk")
    values = {"PORT": port, "HEX": hex_path, "BAUD_UPLOAD": baud}
    return [_expand(word, facts, values) for word in facts["AVRDUDE"].split()]


def flash(run_path: str, port: str, baud: int | None = None, dry_run: bool = False) -> list[str]:
    run = _run_dir(run_path)
    hexf = (run / "firmware" / f"{SKETCH}.hex").resolve()
    if not hexf.is_file():
        raise UserError(f"{hexf} not found: run `gridwalk firmware build {run_path}` first")
    cmd = flash_command(hexf, port, baud)
    print(" ".join(cmd))
    if dry_run:
        return cmd
    if not shutil.which("avrdude"):
        raise UserError("avrdude not found (apt-get install avrdude)")
    if subprocess.run(cmd).returncode != 0:
        raise UserError(f"avrdude failed on {port}")
    return cmd


# ---------------------------------------------------------------------------------------------------------
# CLI

def _cmd_build(args) -> int:
    if not -1 <= args.start_delay_ms <= 3_600_000:
        raise UserError(f"--start-delay-ms: {args.start_delay_ms} is out of range (want -1..3600000)")
    build(args.run_dir, start_delay_ms=args.start_delay_ms)
    return 0


def _cmd_sim(args) -> int:
    if args.limit_ms is not None and not 0 < args.limit_ms < float("inf"):
        raise UserError(f"--limit-ms: {args.limit_ms} is not a positive number of milliseconds")
    sim(args.run_dir, limit_ms=args.limit_ms)
    return 0


def _cmd_flash(args) -> int:
    if args.baud is not None and args.baud <= 0:
        raise UserError(f"--baud: {args.baud} is not a positive baud rate")
    flash(args.run_dir, args.port, baud=args.baud, dry_run=args.dry_run)
    return 0


def register(subparsers) -> None:
    fw = subparsers.add_parser("firmware", help="build, simulate (simavr) or flash the UNO firmware of a run")
    sub = fw.add_subparsers(dest="firmware_command", metavar="SUBCOMMAND")
    b = sub.add_parser("build", help="build RUN_DIR/firmware/ (sketch folder, .elf, .hex) and print the sizes")
    b.add_argument("run_dir", metavar="RUN_DIR")
    b.add_argument("--start-delay-ms", type=int, default=3000,
                   help="neutral wait before the plan starts (a serial 'start' line starts earlier; -1: wait for it)")
    b.set_defaults(func=_cmd_build)
    s = sub.add_parser("sim", help="run the built firmware in simavr; trace and log into RUN_DIR/firmware/sim/")
    s.add_argument("run_dir", metavar="RUN_DIR")
    s.add_argument("--limit-ms", type=float, default=None, help="simulated time limit (default: plan time + margin)")
    s.set_defaults(func=_cmd_sim)
    f = sub.add_parser("flash", help="upload RUN_DIR/firmware/gridwalk.hex to an UNO with avrdude")
    f.add_argument("run_dir", metavar="RUN_DIR")
    f.add_argument("--port", required=True, help="serial port of the UNO, e.g. /dev/ttyACM0")
    f.add_argument("--baud", type=int, default=None, help="upload baud rate (default: the bootloader's)")
    f.add_argument("--dry-run", action="store_true", help="print the avrdude command without running it")
    f.set_defaults(func=_cmd_flash)

    def _no_sub(args) -> int:
        raise UserError("firmware: choose a command: build, sim or flash (see gridwalk firmware --help)")

    fw.set_defaults(func=_no_sub)

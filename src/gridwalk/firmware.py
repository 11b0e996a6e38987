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

import atexit
import glob
import json
import os
import re
import shlex
import shutil
import signal
import stat
import subprocess
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

from gridwalk.errors import UserError
from gridwalk.files import HEADER_MAX_BYTES, HEX_MAX_BYTES, read_bytes, read_json, read_toml
from gridwalk.runs import atomic_dir

SRAM_STACK_MIN = 256  # static data may take at most SRAM - this: a floor kept for the stack, not a measurement
LIMIT_MS_MAX = 7 * 24 * 3600 * 1000.0  # a week of simulated robot time
BAUD_MAX = 2_000_000
# make expands `$(...)` and splits at spaces in any path it is given; gridwalk gives it only paths of these.
_MAKE_SAFE = re.compile(r"[A-Za-z0-9_./+-]+")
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
    if not os.path.lexists(d / "dataArray.h"):
        raise UserError(f"run folder {path}: no dataArray.h (make one with `gridwalk run ... --out {path}`)")
    return d


def run_profile(run: Path) -> Path:
    """The run's robot profile: config.toml's `profile` (relative to the run folder), else the default."""
    from gridwalk.robot import DEFAULT_PROFILE

    cfg = run / "config.toml"
    if os.path.lexists(cfg):
        data = read_toml(cfg, f"run config {cfg}")
        prof = data.get("profile")
        if prof is not None:
            if not isinstance(prof, str) or not prof.strip():
                raise UserError(f"run config {cfg}: profile must be the path of a robot profile, got {prof!r:.60}")
            p = Path(prof)
            p = p if p.is_absolute() else run / p
            if not p.is_file():
                raise UserError(f"run config {cfg}: profile {prof} not found")
            return p
    return Path(DEFAULT_PROFILE)


def run_gait_set(run: Path) -> str | None:
    """The run's gait set: config.toml's `gait_set` (None or "profile": the profile's default)."""
    cfg = run / "config.toml"
    if not os.path.lexists(cfg):
        return None
    v = read_toml(cfg, f"run config {cfg}").get("gait_set")
    if v is not None and not isinstance(v, str):
        raise UserError(f"run config {cfg}: gait_set must be the name of a gait set, got {v!r:.60}")
    return v


def load_run_profile(run: Path):
    """The run's robot profile (read and checked) with the run's gait set selected."""
    from gridwalk.robot import load_profile

    return load_profile(run_profile(run)).with_gait_set(run_gait_set(run))


def run_plan(run: Path):
    """The motion plan of a run's plan.json as MotionSteps (None without one), read within bounds and checked
    (gridwalk.motion.read_plan), as a hand edit can break it."""
    from gridwalk.motion import read_plan

    path = run / "plan.json"
    if not os.path.lexists(path):
        return None
    data = read_json(path, f"plan {path}")
    if not isinstance(data, dict):
        raise UserError(f"plan {path}: not a gridwalk plan (a JSON {type(data).__name__}, not an object)")
    motion = data.get("motion")
    return read_plan(motion, f"plan {path}: motion") if motion else None


def export_profile_header(profile, out: Path) -> None:
    """gw_profile.h for `profile` (a path, or a loaded profile with its gait set) into `out`: the robot's
    tables, generated, never typed. Refuses a gait set the servos cannot follow."""
    from gridwalk.export.robot_tables import export
    from gridwalk.robot import RobotProfile, load_profile
    from gridwalk.robot.checks import refuse_unsafe_gait_set

    if not isinstance(profile, RobotProfile):
        profile = load_profile(profile)
    refuse_unsafe_gait_set(profile)
    export(profile, out, golden=False)
    if not (out / "gw_profile.h").is_file():
        raise UserError(f"robot export wrote no gw_profile.h into {out}")


def run_tool(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    """A tool in its own process group, captured; the whole group is killed if gridwalk is stopped meanwhile."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         **kw)
    try:
        out, err = p.communicate()
    except BaseException:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except OSError:
            pass
        p.wait()
        raise
    return subprocess.CompletedProcess(cmd, p.returncode, out, err)


@contextmanager
def private_dir(prefix: str = "gridwalk-build-"):
    """A fresh temporary folder whose path make cannot expand (only [A-Za-z0-9_./+-]), removed afterwards."""
    base = tempfile.gettempdir()
    if not _MAKE_SAFE.fullmatch(base):
        base = "/tmp"
    d = Path(tempfile.mkdtemp(prefix=prefix, dir=base))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def _private_sources(dest: Path) -> Path:
    """The Makefile, harness and sketch sources copied under `dest`: make never sees a path of the user's."""
    fw = firmware_dir()
    out = dest / "fw"
    (out / SKETCH).mkdir(parents=True)
    (out / "harness").mkdir()
    shutil.copyfile(fw / "Makefile", out / "Makefile")
    shutil.copyfile(fw / "toolchain.mk", out / "toolchain.mk")
    for f in sorted((fw / "harness").iterdir()):
        if f.is_file():
            shutil.copyfile(f, out / "harness" / f.name)
    for f in sorted((fw / SKETCH).iterdir()):
        if f.suffix in (".ino", ".h", ".cpp"):
            shutil.copyfile(f, out / SKETCH / f.name)
    return out


def _make(fw: Path, args: list[str], what: str) -> str:
    for a in args:
        if not _MAKE_SAFE.fullmatch(a.partition("=")[2]) and "=" in a:
            raise ValueError(f"unsafe make argument {a!r}")  # a bug of ours: only private paths reach make
    cmd = ["make", "--no-print-directory", "-C", str(fw)] + args
    r = run_tool(cmd)
    if r.returncode != 0:
        text = r.stdout + r.stderr
        _raise_if_too_big(text)
        tail = " | ".join(ln.strip() for ln in text.strip().splitlines()[-6:])
        raise UserError(f"{what} failed: {tail}")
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


def _b(n: int) -> str:
    return f"{n:,}".replace(",", " ")


def check_fits(sizes: Sizes) -> None:
    """Refuse firmware that does not fit the UNO: flash below the bootloader, static data below the stack."""
    flash, sram = memory()
    if sizes.flash > flash:
        over = sizes.flash - flash
        raise UserError(f"plan needs {_b(sizes.flash)} B of flash, the UNO has {_b(flash)} ({_b(over)} B "
                        f"over, about {-(-over // 3)} plan steps of 3 B too many): use a shorter route or plan")
    if sizes.sram > sram - SRAM_STACK_MIN:
        raise UserError(f"firmware needs {_b(sizes.sram)} B of static SRAM, the UNO has {_b(sram)} and "
                        f"{SRAM_STACK_MIN} B must stay free for the stack")


def _raise_if_too_big(linker_text: str) -> None:
    """The linker's own overflow message, as the same one-line error as check_fits."""
    m = re.search(r"region [`'\"]?text['\"]? overflowed by (\d+) bytes", linker_text)
    if m:
        check_fits(Sizes(32768 + int(m.group(1)), 0))
    m = re.search(r"region [`'\"]?data['\"]? overflowed by (\d+) bytes", linker_text)
    if m:
        check_fits(Sizes(0, memory()[1] + int(m.group(1))))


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


_DELAY_LINE = "#define GW_START_DELAY_MS 3000\n"


def write_sketch(sketch: Path, plan_h: bytes, profile, start_delay_ms: int = 3000) -> None:
    """Complete a sketch folder that holds the sources: the run's dataArray.h, gw_profile.h for the run's profile
    and gait set, and gw_config.h with the start delay, so the Arduino IDE builds exactly what `firmware build`
    builds (no -D flags)."""
    config = (sketch / "gw_config.h").read_text()
    if config.count(_DELAY_LINE) != 1:
        raise UserError(f"{firmware_dir() / SKETCH / 'gw_config.h'}: expected one line {_DELAY_LINE.strip()!r}")
    (sketch / "gw_config.h").write_text(config.replace(_DELAY_LINE, f"#define GW_START_DELAY_MS {int(start_delay_ms)}\n"))
    (sketch / "dataArray.h").write_bytes(plan_h)
    export_profile_header(profile, sketch)


def build(run_path: str, start_delay_ms: int = 3000, quiet: bool = False, force: bool = False,
          extra_defs: str = "") -> Sizes:
    """extra_defs: -D flags for test builds only (e.g. -DGW_TEST_HANG)."""
    from gridwalk.robot.checks import refuse_unsafe_gait_set

    run = _run_dir(run_path)
    final = run / "firmware"
    plan_h = read_bytes(run / "dataArray.h", f"plan header {run / 'dataArray.h'}", limit=HEADER_MAX_BYTES)
    profile = run_profile(run)
    loaded = load_run_profile(run)
    refuse_unsafe_gait_set(loaded)  # before anything is written
    # Built in a private folder with a name make cannot expand, then copied into a temporary folder that
    # replaces RUN_DIR/firmware only when complete (an old simulation of an older build goes with it): a failed
    # or too large build leaves the previous one as it was.
    with atomic_dir(final, kind="firmware", force=force, inputs=(run / "dataArray.h", profile)) as out, \
            private_dir() as priv:
        fw = _private_sources(priv)
        sketch = fw / SKETCH
        write_sketch(sketch, plan_h, loaded, start_delay_ms)
        # No -D for the start delay: the sketch folder's gw_config.h carries it, as the IDE would build it.
        _make(fw, [f"SKDIR={sketch}", f"BUILD={priv / 'build'}", f"PLAN_DIR={sketch}", f"PROFILE_DIR={sketch}",
               *([f"EXTRA_DEFS={extra_defs}"] if extra_defs else []), "all"], "firmware build")
        sizes = elf_sizes(priv / "build" / f"{SKETCH}.elf")
        check_fits(sizes)
        shutil.copytree(sketch, out / SKETCH)  # the sketch folder for the Arduino IDE
        for ext in ("elf", "hex"):
            shutil.copyfile(priv / "build" / f"{SKETCH}.{ext}", out / f"{SKETCH}.{ext}")
        flash, sram = memory()
        (out / "size.json").write_text(json.dumps(
            {"flash_bytes": sizes.flash, "sram_static_bytes": sizes.sram, "flash_usable": flash,
             "sram": sram, "start_delay_ms": int(start_delay_ms)}, indent=2) + "\n")
    if not quiet:
        print(f"built {final / (SKETCH + '.hex')}: {sizes.text()}")
    return sizes


_HARNESS: Path | None = None


def harness(build_dir: Path | None = None) -> Path:
    """The simavr harness binary, built in a private folder; copied to build_dir/gw_sim when given, else kept
    for the rest of the process."""
    global _HARNESS
    if build_dir is None and _HARNESS is not None and _HARNESS.is_file():
        return _HARNESS
    priv = Path(tempfile.mkdtemp(prefix="gridwalk-sim-", dir=tempfile.gettempdir()
                                 if _MAKE_SAFE.fullmatch(tempfile.gettempdir()) else "/tmp"))
    try:
        fw = _private_sources(priv)
        _make(fw, [f"BUILD={priv / 'build'}", "harness"], "simavr harness build")
    except BaseException:
        shutil.rmtree(priv, ignore_errors=True)
        raise
    if build_dir is None:
        atexit.register(shutil.rmtree, priv, True)
        _HARNESS = priv / "build" / "gw_sim"
        return _HARNESS
    try:
        Path(build_dir).mkdir(parents=True, exist_ok=True)
        shutil.copy2(priv / "build" / "gw_sim", Path(build_dir) / "gw_sim")
    finally:
        shutil.rmtree(priv, ignore_errors=True)
    return Path(build_dir) / "gw_sim"


def simulate(elf: Path, out: Path, limit_ms: float, send_start_ms: float | None = SIM_START_MS,
             extra: list[str] | None = None, build_dir: Path | None = None) -> dict:
    """Run an ELF in the harness; returns the summary (with "trace", "log" paths)."""
    out.mkdir(parents=True, exist_ok=True)
    sim = harness(build_dir)
    cmd = [str(sim), str(elf), "--trace", str(out / "trace.csv"), "--log", str(out / "serial.log"),
           "--summary", str(out / "summary.json"), "--limit-ms", str(limit_ms), "--end-on-line", "done"]
    if send_start_ms is not None:
        cmd += ["--send", f"{send_start_ms}:start"]
    cmd += extra or []
    r = run_tool(cmd)
    if r.returncode not in (0,):
        raise UserError(f"simavr harness failed ({r.returncode}): {' | '.join(r.stderr.strip().splitlines()[-3:])}")
    summary = json.loads((out / "summary.json").read_text())
    summary["trace"] = str(out / "trace.csv")
    summary["log"] = str(out / "serial.log")
    return summary


def sim(run_path: str, limit_ms: float | None = None, quiet: bool = False, force: bool = False) -> dict:
    run = _run_dir(run_path)
    out = run / "firmware"
    elf = out / f"{SKETCH}.elf"
    if out.is_symlink():
        raise UserError(f"{out}: is a symbolic link; gridwalk does not follow links out of a run folder")
    from gridwalk.robot import plan_duration_s
    from gridwalk.simcheck import check_against_plan, reproduces

    profile = load_run_profile(run)  # the run's files are checked before any work
    plan = run_plan(run)
    if not elf.is_file() or (run / "dataArray.h").stat().st_mtime > elf.stat().st_mtime:
        build(run_path, quiet=quiet)
    if limit_ms is None:
        limit_ms = 60000.0 + (plan_duration_s(profile, plan) * 1000.0 * 1.2 if plan else 1800000.0)
    with atomic_dir(out / "sim", kind="sim", force=force) as tmp:
        summary = simulate(elf, tmp, limit_ms, extra=["--addr", str(profile.pwm.i2c_address)])
        report = {"summary": {k: v for k, v in summary.items() if k not in ("lines", "trace", "log")}}
        if plan:
            report["check"] = check_against_plan(summary, profile, plan)
        (tmp / "check.json").write_text(json.dumps(report, indent=2) + "\n")
    summary["trace"], summary["log"] = str(out / "sim" / "trace.csv"), str(out / "sim" / "serial.log")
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


def arduino_builder_command(sketch: Path, build_path: Path) -> list[str]:
    """The Arduino IDE's build of a sketch folder (Debian's arduino-builder), the line of toolchain.mk."""
    facts = _toolchain_lines(firmware_dir() / "toolchain.mk")
    values = {"BUILD_PATH": build_path, "INO": sketch / f"{SKETCH}.ino"}
    return [_expand(word, facts, values) for word in facts["ARDUINO_BUILDER"].split()]


def sketch(run_path: str, out: str, start_delay_ms: int = 3000, quiet: bool = False, force: bool = False) -> Path:
    """OUT/gridwalk/: the run's complete Arduino sketch folder, not compiled (for Arduino IDE users without
    avr-gcc). The IDE needs the folder named like the .ino, hence the subfolder."""
    from gridwalk.robot.checks import refuse_unsafe_gait_set

    run = _run_dir(run_path)
    plan_h = read_bytes(run / "dataArray.h", f"plan header {run / 'dataArray.h'}", limit=HEADER_MAX_BYTES)
    loaded = load_run_profile(run)
    refuse_unsafe_gait_set(loaded)
    if os.path.lexists(out) and not Path(out).is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    final = Path(out) / SKETCH
    with atomic_dir(final, kind="sketch", force=force) as tmp, private_dir() as priv:
        src = _private_sources(priv) / SKETCH
        write_sketch(src, plan_h, loaded, start_delay_ms)
        for f in sorted(src.iterdir()):
            shutil.copyfile(f, tmp / f.name)
    if not quiet:
        print(f"wrote {final}/ ({SKETCH}.ino, dataArray.h, gw_profile.h, gw_config.h with a start delay of "
              f"{start_delay_ms} ms): open {final / (SKETCH + '.ino')} in the Arduino IDE, board Arduino Uno")
    return final


def flash_command(hex_path: Path, port: str, baud: int | None = None) -> list[str]:
    """The avrdude command of toolchain.mk, word by word (a port or path with spaces stays one word)."""
    baud = int(toolchain("BAUD_UPLOAD")) if baud is None else baud
    facts = _toolchain_lines(firmware_dir() / "toolchain.mk")
    values = {"PORT": port, "HEX": hex_path, "BAUD_UPLOAD": baud}
    return [_expand(word, facts, values) for word in facts["AVRDUDE"].split()]


def hex_extent(data: bytes, what: str) -> int:
    """One past the highest address an Intel HEX image writes (checksums checked)."""
    base, top = 0, 0
    for n, raw in enumerate(data.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        try:
            if line[:1] != b":":
                raise ValueError
            rec = bytes.fromhex(line[1:].decode("ascii"))
            count, addr, kind = rec[0], int.from_bytes(rec[1:3], "big"), rec[3]
            if len(rec) != count + 5 or sum(rec) & 0xFF:
                raise ValueError
        except (ValueError, IndexError, UnicodeDecodeError):
            raise UserError(f"{what}: line {n} is not a valid Intel HEX record") from None
        if kind == 0:
            top = max(top, base + addr + count)
        elif kind == 1:
            break
        elif kind == 2:
            base = int.from_bytes(rec[4:6], "big") << 4
        elif kind == 4:
            base = int.from_bytes(rec[4:6], "big") << 16
    return top


def check_port(port: str) -> None:
    """A port that is a path must exist and be a serial (character) device before avrdude is called."""
    if "/" not in port:
        return  # avrdude's own names (usb, net:host:port) and COM ports
    try:
        mode = os.stat(port).st_mode
    except OSError:
        seen = sorted(glob.glob("/dev/ttyACM*") + glob.glob("/dev/ttyUSB*"))
        raise UserError(f"port {port}: no such device (is the UNO plugged in? serial ports here: "
                        f"{', '.join(seen) or 'none'})") from None
    if not stat.S_ISCHR(mode):
        raise UserError(f"port {port}: is not a serial device")


def flash(run_path: str, port: str, baud: int | None = None, dry_run: bool = False) -> list[str]:
    run = _run_dir(run_path)
    fwdir = run / "firmware"
    hexf = fwdir / f"{SKETCH}.hex"
    if not os.path.lexists(hexf):
        raise UserError(f"{hexf} not found: run `gridwalk firmware build {run_path}` first")
    data = read_bytes(hexf, f"firmware image {hexf}", limit=HEX_MAX_BYTES)
    top = hex_extent(data, f"firmware image {hexf}")
    usable = memory()[0]
    if top > usable:
        raise UserError(f"{hexf} reaches 0x{top - 1:04X}, into the bootloader's region from 0x{usable:04X} "
                        f"({_b(top)} B of {_b(usable)}): rebuild with `gridwalk firmware build`")
    # avrdude splits -U at ':' and the path is never written into it: the image is named relative to its
    # folder, which avrdude runs in.
    cmd = flash_command(Path(hexf.name), port, baud)
    print(f"cd {shlex.quote(str(fwdir.resolve()))} && {shlex.join(cmd)}")
    if dry_run:
        return cmd
    check_port(port)
    if not shutil.which("avrdude"):
        raise UserError("avrdude not found (apt-get install avrdude)")
    r = run_tool(cmd, cwd=fwdir)
    if r.returncode != 0:
        lines = [ln.strip() for ln in (r.stderr + r.stdout).splitlines()
                 if ln.strip() and "thank you" not in ln.lower()]
        words = ("error", "can't", "cannot", "not ", "fail", "timeout", "denied")
        why = next((ln for ln in lines if any(w in ln.lower() for w in words)),
                   lines[-1] if lines else f"exit status {r.returncode}")
        raise UserError(f"avrdude failed on {port}: {why}")
    print(f"flashed {hexf} ({_b(top)} B) to {port}")
    return cmd


# ---------------------------------------------------------------------------------------------------------
# CLI

def _check_delay(ms: int) -> None:
    if not -1 <= ms <= 3_600_000:
        raise UserError(f"--start-delay-ms: {ms} is out of range (want -1..3600000)")


def _cmd_build(args) -> int:
    _check_delay(args.start_delay_ms)
    build(args.run_dir, start_delay_ms=args.start_delay_ms, force=args.force)
    return 0


def _cmd_sketch(args) -> int:
    _check_delay(args.start_delay_ms)
    sketch(args.run_dir, args.out, start_delay_ms=args.start_delay_ms, force=args.force)
    return 0


def _sim_pty(args) -> int:
    """`gridwalk firmware sim RUN_DIR --pty`: the built ELF in simavr with its UART on a pty, until Ctrl-C."""
    import signal
    import sys
    import time

    from gridwalk.link.virtual import VirtualRobot

    if not 0 <= args.realtime < float("inf"):
        raise UserError(f"--realtime: {args.realtime} is not a factor >= 0")
    if args.limit_ms is not None and not 0 < args.limit_ms <= LIMIT_MS_MAX:
        raise UserError(f"--limit-ms: {args.limit_ms} is not a number of milliseconds in (0, {LIMIT_MS_MAX:.0f}]")
    run = _run_dir(args.run_dir)
    out = run / "firmware"
    if out.is_symlink():
        raise UserError(f"{out}: is a symbolic link; gridwalk does not follow links out of a run folder")
    elf = out / f"{SKETCH}.elf"
    if not elf.is_file():
        raise UserError(f"{elf} not found: run `gridwalk firmware build {args.run_dir}` first")
    extra: list[str] = []
    for r in args.reset_at or []:
        if not 0 < r < float("inf"):
            raise UserError(f"--reset-at: {r} is not a positive number of milliseconds")
        extra += ["--reset-at", str(float(r))]
    final = out / "virtual"
    sim_bin = harness()  # private, removed at exit: nothing of it lands in the run folder
    stop = {"now": False}

    def _stop(*_):
        stop["now"] = True

    # The session is written in a private temporary folder that becomes RUN_DIR/firmware/virtual/ (with its
    # manifest, as a part of RUN_DIR/firmware) when it stops: a crash leaves the previous session's folder as
    # it was, and an old folder is replaced only when gridwalk wrote everything in it.
    with atomic_dir(final, kind="virtual", force=args.force) as tmp:
        _carry_eeprom(final, tmp)
        vr = VirtualRobot(elf, tmp, sim_bin, realtime=args.realtime,
                          limit_ms=args.limit_ms or 3.6e7, extra=tuple(extra)).start()
        print(vr.port, flush=True)  # the first line: the port to stream to
        speed = "as fast as it goes" if args.realtime == 0 else f"at most {args.realtime:g}x real time"
        print(f"virtual robot: {elf.name} in simavr ({speed}); PCA9685 trace, serial log and EEPROM go to "
              f"{final} when it stops; Ctrl-C stops it", file=sys.stderr, flush=True)
        # SIGTERM and SIGHUP (a closed terminal) stop the robot like Ctrl-C: its record is kept
        old = {sig: signal.signal(sig, _stop) for sig in (signal.SIGTERM, signal.SIGHUP)}
        try:
            while vr.alive() and not stop["now"]:
                time.sleep(0.1)
        except KeyboardInterrupt:
            pass
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)
            s = vr.stop()
    print(f"virtual robot stopped after {s.get('sim_ms', 0) / 1000:.1f} s simulated, "
          f"{s.get('pca9685', {}).get('bursts', 0)} pose bursts; trace, log and EEPROM in {final}",
          file=sys.stderr)
    return 0


def _carry_eeprom(old: Path, new: Path) -> None:
    """The previous session's EEPROM image into the new session's folder (a real EEPROM keeps its bytes).
    Only a regular file of the EEPROM's size in a folder gridwalk wrote (atomic_dir checked that already)."""
    from gridwalk.link.proto import EepromLayout

    p = old / "eeprom.bin"
    if old.is_dir() and not old.is_symlink() and not p.is_symlink() and p.is_file() \
            and p.stat().st_size == EepromLayout.size:
        shutil.copyfile(p, new / "eeprom.bin")


def _cmd_sim(args) -> int:
    if args.pty:
        return _sim_pty(args)
    if args.limit_ms is not None and not 0 < args.limit_ms <= LIMIT_MS_MAX:
        raise UserError(f"--limit-ms: {args.limit_ms} is not a number of milliseconds in (0, {LIMIT_MS_MAX:.0f}]")
    sim(args.run_dir, limit_ms=args.limit_ms, force=args.force)
    return 0


def _cmd_flash(args) -> int:
    if args.baud is not None and not 0 < args.baud <= BAUD_MAX:
        raise UserError(f"--baud: {args.baud} is not a baud rate in 1..{BAUD_MAX}")
    flash(args.run_dir, args.port, baud=args.baud, dry_run=args.dry_run)
    return 0


def register(subparsers) -> None:
    fw = subparsers.add_parser("firmware", help="build, simulate (simavr) or flash the UNO firmware of a run")
    sub = fw.add_subparsers(dest="firmware_command", metavar="SUBCOMMAND")
    b = sub.add_parser("build", help="build RUN_DIR/firmware/ (sketch folder, .elf, .hex) and print the sizes")
    b.add_argument("run_dir", metavar="RUN_DIR")
    b.add_argument("--start-delay-ms", type=int, default=3000,
                   help="neutral wait before the plan starts (a serial 'start' line starts earlier; -1: wait for it)")
    b.add_argument("--force", action="store_true",
                   help="replace RUN_DIR/firmware even if it holds files gridwalk did not write")
    b.set_defaults(func=_cmd_build)
    k = sub.add_parser("sketch", help="write the run's complete Arduino sketch folder to OUT/gridwalk/ (no compiling)")
    k.add_argument("run_dir", metavar="RUN_DIR")
    k.add_argument("--out", required=True, help="folder to write the sketch folder gridwalk/ into")
    k.add_argument("--start-delay-ms", type=int, default=3000,
                   help="neutral wait before the plan starts (a serial 'start' line starts earlier; -1: wait for it)")
    k.add_argument("--force", action="store_true",
                   help="replace OUT/gridwalk even if it holds files gridwalk did not write")
    k.set_defaults(func=_cmd_sketch)
    s = sub.add_parser("sim", help="run the built firmware in simavr; trace and log into RUN_DIR/firmware/sim/")
    s.add_argument("run_dir", metavar="RUN_DIR")
    s.add_argument("--limit-ms", type=float, default=None, help="simulated time limit (default: plan time + margin)")
    s.add_argument("--pty", action="store_true",
                   help="a virtual robot: the UART on a pseudo-terminal (its path is the first line) for "
                        "`gridwalk stream`, until Ctrl-C; trace, log and EEPROM kept in RUN_DIR/firmware/virtual/ when it stops")
    s.add_argument("--realtime", type=float, default=1.0,
                   help="with --pty: at most this many times real time (0: as fast as simavr goes; default 1)")
    s.add_argument("--reset-at", type=float, action="append", metavar="MS",
                   help="with --pty: reset the MCU at this simulated ms (repeatable)")
    s.add_argument("--force", action="store_true",
                   help="replace RUN_DIR/firmware/sim (with --pty: virtual) even if it holds files gridwalk did not "
                        "write")
    s.set_defaults(func=_cmd_sim)
    f = sub.add_parser("flash", help="upload RUN_DIR/firmware/gridwalk.hex to an UNO with avrdude")
    f.add_argument("run_dir", metavar="RUN_DIR")
    f.add_argument("--port", required=True, help="serial port of the UNO, e.g. /dev/ttyACM0")
    f.add_argument("--baud", type=int, default=None, help="upload baud rate (default: the bootloader's)")
    f.add_argument("--dry-run", action="store_true", help="print the avrdude command without running it")
    f.set_defaults(func=_cmd_flash)

    def _no_sub(args) -> int:
        raise UserError("firmware: choose a command: build, sketch, sim or flash (see gridwalk firmware --help)")

    fw.set_defaults(func=_no_sub)

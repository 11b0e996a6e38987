"""The virtual robot: the real firmware ELF in simavr (firmware/harness/gw_sim.c) with its UART on a
pseudo-terminal, so `gridwalk stream` talks to it exactly as to an UNO on /dev/ttyACM0. The PCA9685 trace, the
serial log, the EEPROM image and the summary stay in the output folder."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from gridwalk.errors import UserError


def _end_with_parent() -> None:
    """In the harness's process before it starts (Linux): SIGTERM when gridwalk dies, even by SIGKILL, so a
    virtual robot running as fast as simavr goes never outlives the command that started it. The kernel sends
    it when the *thread* that started the harness ends: start and stop a VirtualRobot in one thread."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class VirtualRobot:
    elf: Path
    out: Path
    harness: Path
    realtime: float = 0.0          # 1.0: never faster than real time; 0: as fast as simavr goes
    limit_ms: float = 3.6e6        # simulated time limit
    extra: tuple[str, ...] = ()    # more harness options (--reset-at MS, --addr A, ...)
    port: str = ""
    proc: subprocess.Popen | None = None

    def start(self) -> "VirtualRobot":
        self.out.mkdir(parents=True, exist_ok=True)
        cmd = [str(self.harness), str(self.elf), "--pty", "--realtime", str(self.realtime),
               "--trace", str(self.out / "trace.csv"), "--log", str(self.out / "serial.log"),
               "--summary", str(self.out / "summary.json"), "--eeprom", str(self.out / "eeprom.bin"),
               "--limit-ms", str(self.limit_ms), *self.extra]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     preexec_fn=_end_with_parent)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            if line.startswith("pty "):
                self.port = line.split(None, 1)[1].strip()
                return self
        err = self.proc.stderr.read() if self.proc.poll() is not None else ""
        self.stop()
        raise UserError(f"the simavr harness did not open a pty ({err.strip() or 'no answer'})")

    def stop(self) -> dict:
        """Ends the simulation (SIGTERM: trace, log, EEPROM and summary are written) and returns the summary."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None:
            for s in (self.proc.stdout, self.proc.stderr):
                if s:
                    s.close()
        self.proc = None
        p = self.out / "summary.json"
        return json.loads(p.read_text()) if p.is_file() else {}

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def __enter__(self) -> "VirtualRobot":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


"""A seeded fault-injecting serial proxy: host <-> pty <-> proxy <-> robot's port. Per byte and direction it drops,
corrupts (one bit flipped), duplicates, delays and reorders (swaps with the next byte); now and then it cuts the
link both ways for a while and restores it. Same seed, same decisions (the timing of the bytes still varies)."""

from __future__ import annotations

import os
import random
import select
import threading
import time
import tty
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Faults:
    drop: float = 0.002       # per byte
    corrupt: float = 0.002    # per byte: one bit flipped
    duplicate: float = 0.002  # per byte
    reorder: float = 0.002    # per byte: swapped with the byte after it
    delay: float = 0.002      # per byte: held back (and what follows it) for delay_ms
    delay_ms: tuple[float, float] = (5.0, 60.0)
    cut_every_s: float = 0.0  # mean seconds between cuts (0: never)
    cut_s: tuple[float, float] = (0.2, 0.8)

    @classmethod
    def none(cls) -> "Faults":
        return cls(0, 0, 0, 0, 0, cut_every_s=0)


@dataclass
class Counters:
    bytes: int = 0
    dropped: int = 0
    corrupted: int = 0
    duplicated: int = 0
    reordered: int = 0
    delayed: int = 0
    cuts: int = 0
    cut_bytes: int = 0


def _raw_fd(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    return fd


@dataclass
class FaultProxy:
    """Opens `robot_port` and offers `port` (a pty path) to the host. Runs in a thread until close()."""
    robot_port: str
    faults: Faults = field(default_factory=Faults)
    seed: int = 0
    port: str = ""
    counters: dict = field(default_factory=lambda: {"to_robot": Counters(), "to_host": Counters()})

    def __post_init__(self):
        self.rng = random.Random(self.seed)
        self.robot_fd = _raw_fd(self.robot_port)
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # the proxy keeps the slave open: the host may close and reopen it
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._cut_until = 0.0
        self._next_cut = self._draw_cut_gap()
        self._queues = {"to_robot": [], "to_host": []}  # [(release time, bytes)]
        self._thread = threading.Thread(target=self._loop, name="gridwalk-fault-proxy", daemon=True)
        self._thread.start()

    def _draw_cut_gap(self) -> float:
        if self.faults.cut_every_s <= 0:
            return float("inf")
        return time.monotonic() + self.rng.expovariate(1.0 / self.faults.cut_every_s)

    def _mangle(self, data: bytes, c: Counters) -> bytes:
        f, rng = self.faults, self.rng
        out = bytearray()
        i = 0
        while i < len(data):
            b = data[i]
            c.bytes += 1
            r = rng.random()
            if r < f.drop:
                c.dropped += 1
            elif r < f.drop + f.corrupt:
                c.corrupted += 1
                out.append(b ^ (1 << rng.randrange(8)))
            elif r < f.drop + f.corrupt + f.duplicate:
                c.duplicated += 1
                out += bytes([b, b])
            elif r < f.drop + f.corrupt + f.duplicate + f.reorder and i + 1 < len(data):
                c.reordered += 1
                out += bytes([data[i + 1], b])
                i += 1
            else:
                out.append(b)
            i += 1
        return bytes(out)

    def _forward(self, src: int, dst: int, direction: str) -> None:
        try:
            data = os.read(src, 4096)
        except (BlockingIOError, OSError):
            return
        if not data:
            return
        c = self.counters[direction]
        now = time.monotonic()
        if now < self._cut_until:
            c.cut_bytes += len(data)
            return
        data = self._mangle(data, c)
        q = self._queues[direction]
        release = q[-1][0] if q else now  # bytes never overtake each other except by `reorder`
        if self.rng.random() < self.faults.delay * max(1, len(data)):
            c.delayed += 1
            release = max(release, now) + self.rng.uniform(*self.faults.delay_ms) / 1000.0
        q.append((release, data))

    def _flush(self, dst: int, direction: str) -> None:
        q = self._queues[direction]
        now = time.monotonic()
        while q and q[0][0] <= now:
            _, data = q.pop(0)
            if now < self._cut_until:
                self.counters[direction].cut_bytes += len(data)
                continue
            try:
                os.write(dst, data)
            except (BlockingIOError, OSError):
                pass  # nobody listens (the host closed the port): the bytes are lost, as on a cable

    def _loop(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= self._next_cut:
                self._cut_until = now + self.rng.uniform(*self.faults.cut_s)
                self.counters["to_robot"].cuts += 1
                self._next_cut = self._cut_until + (self._draw_cut_gap() - now)
            try:
                r, _, _ = select.select([self.master, self.robot_fd], [], [], 0.002)
            except (OSError, ValueError):
                return
            if self.master in r:
                self._forward(self.master, self.robot_fd, "to_robot")
            if self.robot_fd in r:
                self._forward(self.robot_fd, self.master, "to_host")
            self._flush(self.robot_fd, "to_robot")
            self._flush(self.master, "to_host")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        for fd in (self.master, self.slave, self.robot_fd):
            try:
                os.close(fd)
            except OSError:
                pass

    def summary(self) -> dict:
        return {k: vars(v) for k, v in self.counters.items()}

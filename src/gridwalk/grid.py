"""The floor grid: FrozenLake map text -> a validated Grid with its transition table and BFS distances.

A map is one row per line of S (start), F (free), H (hole/obstacle), G (goal); any rectangle with exactly one
S and one G. The transition rules are Gymnasium's FrozenLake-v1 (tests/test_env_equivalence.py proves it):
moving into the border leaves the agent where it is, entering H or G ends the episode, G pays 1, and H and G
are absorbing. Slippery moves go to the intended and the two perpendicular directions with 1/3 each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from gridwalk._jit import compiled
from gridwalk.errors import UserError
from gridwalk.files import MAP_MAX_BYTES, read_text

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
ACTIONS: tuple[str, ...] = ("Left", "Down", "Right", "Up")
# (d_row, d_col) per action, row 0 being the first map line.
MOVES: tuple[tuple[int, int], ...] = ((0, -1), (1, 0), (0, 1), (-1, 0))
CELL_TYPES = "SFHG"
_LETTERS = frozenset(CELL_TYPES)
MAX_SIDE = 4096  # far above the 1024 x 1024 the tool promises; a guard against absurd inputs

# Gymnasium's built-in maps, so `--map 4x4` and `--map 8x8` work like `map_name=`.
BUILTIN_MAPS: dict[str, tuple[str, ...]] = {
    "4x4": ("SFFF", "FHFH", "FFFH", "HFFG"),
    "8x8": (
        "SFFFFFFF",
        "FFFFFFFF",
        "FFFHFFFF",
        "FFFFFHFF",
        "FFFHFFFF",
        "FHHFFFHF",
        "FHFFHFHF",
        "FFFHFFFG",
    ),
}


@dataclass(frozen=True)
class Grid:
    """A validated map. States are row-major: s = row * cols + col."""

    rows: tuple[str, ...]
    slippery: bool = False
    # Derived tables, filled in __post_init__.
    step: np.ndarray = field(init=False, repr=False, compare=False)  # (S, A) int32: the cell each move aims at
    next_state: np.ndarray = field(init=False, repr=False, compare=False)  # (S, A, K) int32
    terminal: np.ndarray = field(init=False, repr=False, compare=False)  # (S,) bool: H or G
    reward: np.ndarray = field(init=False, repr=False, compare=False)  # (S,) float64: 1 at G

    def __post_init__(self) -> None:
        n_rows, n_cols = self.shape
        flat = np.frombuffer("".join(self.rows).encode("ascii"), dtype=np.uint8)
        terminal = (flat == ord("H")) | (flat == ord("G"))
        reward = (flat == ord("G")).astype(np.float64)
        r, c = np.divmod(np.arange(n_rows * n_cols), n_cols)
        # One move per direction, clamped at the border (Gymnasium's `inc`).
        step = np.empty((n_rows * n_cols, 4), dtype=np.int32)
        for a, (dr, dc) in enumerate(MOVES):
            step[:, a] = np.clip(r + dr, 0, n_rows - 1) * n_cols + np.clip(c + dc, 0, n_cols - 1)
        if self.slippery:
            # Outcome k of action a is direction (a - 1 + k) % 4: Gymnasium's [(a-1)%4, a, (a+1)%4].
            nxt = np.stack([step[:, [(a - 1 + k) % 4 for k in range(3)]] for a in range(4)], axis=1)
        else:
            nxt = step[:, :, None]
        nxt = nxt.copy()
        nxt[terminal] = np.arange(n_rows * n_cols)[terminal, None, None]  # absorbing
        object.__setattr__(self, "step", step)
        object.__setattr__(self, "next_state", np.ascontiguousarray(nxt, dtype=np.int32))
        object.__setattr__(self, "terminal", terminal)
        object.__setattr__(self, "reward", reward)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), len(self.rows[0])

    @property
    def n_states(self) -> int:
        return self.shape[0] * self.shape[1]

    def find(self, letter: str) -> tuple[int, int]:
        for i, row in enumerate(self.rows):
            j = row.find(letter)
            if j >= 0:
                return (i, j)
        raise ValueError(letter)

    @cached_property
    def start(self) -> tuple[int, int]:
        return self.find("S")

    @cached_property
    def goal(self) -> tuple[int, int]:
        return self.find("G")

    def state(self, cell: tuple[int, int]) -> int:
        return cell[0] * self.shape[1] + cell[1]

    def cell(self, state: int) -> tuple[int, int]:
        return divmod(int(state), self.shape[1])

    def letter(self, cell: tuple[int, int]) -> str:
        return self.rows[cell[0]][cell[1]]

    @cached_property
    def bfs_distances(self) -> np.ndarray:
        """Moves from every cell to the goal without entering a hole, (rows, cols); -1 = cannot reach."""
        dist = np.full(self.n_states, -1, dtype=np.int64)
        blocked = np.frombuffer("".join(self.rows).encode("ascii"), dtype=np.uint8) == ord("H")
        bfs = compiled(_bfs) if self.n_states > 4096 else _bfs  # small maps need no compiler
        bfs(self.step, blocked, self.state(self.goal), dist, np.empty(self.n_states, dtype=np.int64))
        dist.setflags(write=False)
        return dist.reshape(self.shape)

    def shortest_length(self) -> int | None:
        d = int(self.bfs_distances[self.start])
        return None if d < 0 else d


def _bfs(step, blocked, goal, dist, queue):
    """Breadth-first from the goal over 4-neighbours (moves are reversible on a grid)."""
    dist[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        for a in range(4):
            n = step[s, a]
            if dist[n] < 0 and not blocked[n]:
                dist[n] = dist[s] + 1
                queue[tail] = n
                tail += 1


def parse_map(text: str, source: str = "map") -> tuple[str, ...]:
    """Map text -> rows. Accepts CRLF, a UTF-8 BOM and trailing blank lines; rejects the rest precisely."""
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.replace("\r\n", "\n").split("\n")  # a lone CR is not a line end: it is refused below
    while lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise UserError(f"{source}: the map is empty (want rows of S, F, H, G)")
    width = len(lines[0])
    for i, line in enumerate(lines):
        if line == "":
            raise UserError(f"{source}: line {i + 1} is empty (blank lines are allowed only at the end)")
        if not _LETTERS.issuperset(line):
            j, ch = next((j, ch) for j, ch in enumerate(line) if ch not in _LETTERS)
            raise UserError(f"{source}: line {i + 1}, column {j + 1}: unknown cell {ch!r} (want S, F, H or G)")
        if len(line) != width:
            raise UserError(
                f"{source}: line {i + 1} has {len(line)} cells, line 1 has {width} (the map must be a rectangle)"
            )
    if len(lines) > MAX_SIDE or width > MAX_SIDE:
        raise UserError(f"{source}: {len(lines)} x {width} cells is larger than {MAX_SIDE} x {MAX_SIDE}")
    if len(lines) * width < 2:
        raise UserError(f"{source}: a map needs at least 2 cells (one S and one G)")
    for letter, what in (("S", "start"), ("G", "goal")):
        if sum(row.count(letter) for row in lines) == 1:
            continue
        where = [(i + 1, j + 1) for i, row in enumerate(lines) for j, ch in enumerate(row) if ch == letter]
        if len(where) != 1:
            at = ", ".join(f"line {r} column {c}" for r, c in where[:4])
            raise UserError(
                f"{source}: want exactly one {letter} ({what}), found {len(where)}" + (f" at {at}" if at else "")
            )
    return tuple(lines)


def read_map(spec: str) -> tuple[str, ...]:
    """A built-in map name (`4x4`, `8x8`) or a path to a map file -> rows."""
    if spec in BUILTIN_MAPS and not Path(spec).exists():
        return BUILTIN_MAPS[spec]
    text = read_text(spec, f"map {spec}", missing_hint=f" (or use a built-in map: {', '.join(BUILTIN_MAPS)})",
                     limit=MAP_MAX_BYTES)
    return parse_map(text, source=f"map {spec}")


def make_grid(rows: tuple[str, ...] | list[str], slippery: bool = False, source: str = "map") -> Grid:
    """Validated rows -> Grid, refusing a goal that cannot be reached (before any training)."""
    rows = parse_map("\n".join(rows), source=source)
    grid = Grid(tuple(rows), slippery=slippery)
    if grid.shortest_length() is None:
        (sr, sc), (gr, gc) = grid.start, grid.goal
        raise UserError(
            f"{source}: the goal at line {gr + 1}, column {gc + 1} cannot be reached from the start at "
            f"line {sr + 1}, column {sc + 1} without entering a hole"
        )
    return grid

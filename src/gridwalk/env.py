"""The floor grid as a Gymnasium environment: `gymnasium.make("gridwalk.env:GridWalk-v0", map=..., slippery=False)`.

Importing this module registers `GridWalk-v0` (and `gridwalk/GridWalk-v0`); Gymnasium imports it itself for an
id of the form "gridwalk.env:GridWalk-v0". It is the only gridwalk module that imports Gymnasium (the `gym`
extra). The environment is data plus rules, the rules being gridwalk.grid's transition table, which equals
FrozenLake-v1's (tests/test_env_equivalence.py). It even draws its random numbers as FrozenLake does (one per
reset, one per step), so with the same seed and actions both give the same observations, slippery or not.

`map`: a map file, a built-in name (4x4, 8x8), map text with newlines, or a sequence of rows.
`reset(options={"state": s})` starts in state s instead of S (any cell but a hole or the goal): gridwalk's
directed learner restarts a try there after a fall (learn/budget.py).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gridwalk.grid import ACTIONS, Grid, make_grid, parse_map, read_map

ENV_ID = "GridWalk-v0"

# Colours of rgb_array frames: free, hole, start, goal, agent.
_COLOURS = {"F": (214, 234, 248), "H": (33, 47, 61), "S": (130, 224, 170), "G": (244, 208, 63)}
_AGENT = (203, 67, 53)
_MAX_FRAME = 1024  # pixels on the longer side, at most (at least 1 pixel a cell)


def _grid_of(map, slippery: bool) -> Grid:
    if isinstance(map, Grid):
        return map if map.slippery == slippery else Grid(map.rows, slippery=slippery)
    if isinstance(map, str):
        rows = parse_map(map, "map") if "\n" in map else read_map(map)
    elif isinstance(map, (list, tuple)) and all(isinstance(r, str) for r in map):
        rows = tuple(map)
    else:
        raise TypeError("map: want a map file, a built-in name, map text or a sequence of row strings")
    return make_grid(rows, slippery=slippery)


class GridWalkEnv(gym.Env):
    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, map="4x4", slippery: bool = False, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.grid = _grid_of(map, bool(slippery))
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(self.grid.n_states)
        self.action_space = spaces.Discrete(len(ACTIONS))
        k = self.grid.next_state.shape[2]
        self._cum = np.cumsum(np.full(k, 1.0 / k))  # outcome probabilities, summed as Gymnasium does
        self._start = self.grid.state(self.grid.start)
        self.s = self._start
        self.last_action: int | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.np_random.random()  # FrozenLake draws its (single) start cell: keep the random streams equal
        s = self._start
        if options and "state" in options:
            s = int(options["state"])
            if not 0 <= s < self.grid.n_states or self.grid.terminal[s]:
                raise ValueError(f"options['state']: {s} is not a state to start in (a hole, the goal, or off the map)")
        self.s, self.last_action = s, None
        return int(s), {"prob": 1.0}

    def step(self, action):
        a = int(action)
        if not self.action_space.contains(a):
            raise ValueError(f"action: {action!r} is not one of 0..3 ({', '.join(ACTIONS)})")
        g = self.grid
        k = int(np.argmax(self._cum > self.np_random.random()))
        if g.terminal[self.s]:  # absorbing, as FrozenLake's P: nothing more happens or pays
            s2, reward, p = self.s, 0.0, 1.0
        else:
            s2 = int(g.next_state[self.s, a, k])
            reward, p = float(g.reward[s2]), 1.0 / g.next_state.shape[2]
        self.s, self.last_action = s2, a
        return s2, reward, bool(g.terminal[s2]), False, {"prob": p}

    def render(self):
        if self.render_mode == "ansi":
            return self._ansi()
        if self.render_mode == "rgb_array":
            return self._frame()
        return None

    def _ansi(self) -> str:
        r, c = self.grid.cell(self.s)
        lines = [f"({ACTIONS[self.last_action]})" if self.last_action is not None else "(start)"]
        for i, row in enumerate(self.grid.rows):
            lines.append(row if i != r else row[:c] + "\x1b[41m" + row[c] + "\x1b[0m" + row[c + 1:])
        return "\n".join(lines) + "\n"

    def _frame(self) -> np.ndarray:
        n_rows, n_cols = self.grid.shape
        px = max(1, min(32, _MAX_FRAME // max(n_rows, n_cols)))
        letters = np.frombuffer("".join(self.grid.rows).encode("ascii"), dtype=np.uint8).reshape(n_rows, n_cols)
        cells = np.zeros((n_rows, n_cols, 3), dtype=np.uint8)
        for letter, colour in _COLOURS.items():
            cells[letters == ord(letter)] = colour
        r, c = self.grid.cell(self.s)
        cells[r, c] = _AGENT
        frame = np.repeat(np.repeat(cells, px, axis=0), px, axis=1)
        if px >= 4:  # grid lines, so neighbouring free cells stay apart
            frame[::px, :, :] = frame[::px, :, :] * 0.8
            frame[:, ::px, :] = frame[:, ::px, :] * 0.8
        return frame


def _register() -> None:
    for env_id in (ENV_ID, f"gridwalk/{ENV_ID}"):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="gridwalk.env:GridWalkEnv")


_register()

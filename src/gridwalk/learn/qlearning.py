"""Tabular Q-learning with the paper's defaults, one loop written once.

The loop `_train` is plain Python over numpy arrays; numba compiles it (`train`), and the very same function
run by CPython (`train_reference`) is the reference the compiled kernel is tested against bit for bit.
Random numbers come from a splitmix64 stream seeded by the run's seed, so a run is reproducible on any
machine and in both implementations.

What an "episode" is (see docs/learning.md): by default the authors' notebook reading, a block of
`max_steps` (1000) environment steps in which the environment restarts whenever the agent reaches the goal,
falls into a hole or hits the `time_limit` (100, Gymnasium's TimeLimit for FrozenLake-v1); epsilon decays once
per block (`episode="block"`). With `episode="try"` it is the tutorial reading: one try, ended by a hole, the goal or
`max_steps`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gridwalk._jit import compiled
from gridwalk.grid import MOVES, Grid

TIES = ("first", "random")
INITS = ("zero", "optimistic", "heuristic")
EPISODE_KINDS = ("block", "try")


@dataclass(frozen=True)
class QLearningConfig:
    alpha: float = 0.1
    gamma: float = 0.99
    episodes: int = 500
    max_steps: int = 1000
    eps_min: float = 0.01
    eps_max: float = 1.0
    eps_decay: float = 0.01
    ties: str = "first"  # greedy ties: lowest action index (the paper's np.argmax) or uniformly random
    # Q at the start: 0 (the paper); "optimistic" 1, the largest return; "heuristic" gamma ** (Manhattan
    # distance to the goal after the move), an upper bound of the true value that ignores holes (see initial_q)
    init: str = "zero"
    episode: str = "block"  # "block": the authors' max_steps blocks with restarts; "try": one try per episode
    time_limit: int = 100  # steps of one try in a block: Gymnasium's TimeLimit for FrozenLake-v1
    seed: int = 0
    # Two aids of auto's directed learner on big maps (learn/budget.py), off for the paper: a try that ends in a
    # hole is followed by one from the cell it fell from (as a walker put back on the floor), not from S; and
    # after each try its transitions are replayed once, last to first (values travel back along the try).
    restart_where_fell: bool = False
    replay: bool = False


@dataclass(frozen=True)
class History:
    """One record per episode."""

    ret: np.ndarray  # float64: rewards collected (goals reached, in the block reading)
    steps: np.ndarray  # int64: environment steps taken
    epsilon: np.ndarray  # float64
    success: np.ndarray  # bool: reached the goal at least once


def epsilon_schedule(cfg: QLearningConfig, first: int = 0, count: int | None = None) -> np.ndarray:
    """eps(e) = eps_min + (eps_max - eps_min) * exp(-decay * e) for episodes first .. first+count-1 (default: all),
    vectorised (one exp per episode is slow)."""
    n = cfg.episodes - first if count is None else count
    e = np.arange(first, first + n, dtype=np.float64)
    return cfg.eps_min + (cfg.eps_max - cfg.eps_min) * np.exp(-cfg.eps_decay * e)


def initial_q(grid: Grid, cfg: QLearningConfig) -> np.ndarray:
    """Q before learning. The true value of a move is gamma ** (moves from its cell to the goal), and the
    Manhattan distance never exceeds that number, so the heuristic start is optimistic everywhere (greedy
    exploration still corrects it) but already points at the goal: on a large map the agent need not first
    unlearn an optimism of 1 in every cell (Wiewiora 2003: the same as potential-based shaping)."""
    if cfg.init == "heuristic":
        n_rows, n_cols = grid.shape
        gr, gc = grid.goal
        rows, cols = np.arange(n_rows), np.arange(n_cols)
        power = cfg.gamma ** np.arange(n_rows + n_cols, dtype=np.float64)  # one power per distance
        q = np.empty((grid.n_states, 4))
        for a, (dr, dc) in enumerate(MOVES):
            dist = (np.abs(np.clip(rows + dr, 0, n_rows - 1) - gr)[:, None]
                    + np.abs(np.clip(cols + dc, 0, n_cols - 1) - gc)[None, :])
            q[:, a] = power[dist.reshape(-1)]
    else:
        q = np.full((grid.n_states, 4), 1.0 if cfg.init == "optimistic" else 0.0)
    q[grid.terminal] = 0.0  # nothing follows a hole or the goal
    return q


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


def _uniform(state):
    """splitmix64: state[0] advances, returns a float in [0, 1) with 53 random bits."""
    state[0] = state[0] + _GOLDEN
    z = state[0]
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * _TO_UNIT


def _greedy(q, s, random_ties, rng):
    best = 0
    for a in range(1, 4):
        if q[s, a] > q[s, best]:
            best = a
    if not random_ties:
        return best
    n_best = 0
    for a in range(4):
        if q[s, a] == q[s, best]:
            n_best += 1
    if n_best == 1:
        return best
    pick = int(_uniform(rng) * n_best)
    for a in range(4):
        if q[s, a] == q[s, best]:
            if pick == 0:
                return a
            pick -= 1
    return best


def _update(q, s, a, s2, r, done, alpha, gamma):
    """The Q-learning update of one transition."""
    if done:
        target = r
    else:
        target = r + gamma * max(q[s2, 0], q[s2, 1], q[s2, 2], q[s2, 3])
    q[s, a] += alpha * (target - q[s, a])


def _train(next_state, terminal, reward, start, q, eps, alpha, gamma, max_steps, time_limit,
           restart_in_episode, random_ties, restart_where_fell, replay, rng, ret, steps, success):
    n_out = next_state.shape[2]
    n_path = time_limit if replay else 0
    path_s = np.empty(n_path, dtype=np.int64)  # this try's transitions, for the replay
    path_a = np.empty(n_path, dtype=np.int64)
    path_s2 = np.empty(n_path, dtype=np.int64)
    for e in range(eps.shape[0]):
        s = start
        t_in_try = 0
        total = 0.0
        won = False
        n = 0
        while n < max_steps:
            if _uniform(rng) < eps[e]:
                a = int(_uniform(rng) * 4.0)
            else:
                a = _greedy(q, s, random_ties, rng)
            k = 0 if n_out == 1 else int(_uniform(rng) * n_out)
            s2 = next_state[s, a, k]
            r = reward[s2]
            done = terminal[s2]
            _update(q, s, a, s2, r, done, alpha, gamma)
            if replay:
                path_s[t_in_try] = s
                path_a[t_in_try] = a
                path_s2[t_in_try] = s2
            total += r
            n += 1
            t_in_try += 1
            if r > 0.0:
                won = True
            if done or t_in_try >= time_limit or n >= max_steps:
                if replay:
                    for i in range(t_in_try - 1, -1, -1):
                        x2 = path_s2[i]
                        _update(q, path_s[i], path_a[i], x2, reward[x2], terminal[x2], alpha, gamma)
                if not restart_in_episode:
                    break
                if not (restart_where_fell and done and r == 0.0):
                    s = start  # else: the next try starts from the cell the agent fell from
                t_in_try = 0
            else:
                s = s2
        ret[e] = total
        steps[e] = n
        success[e] = won


def start_state(grid: Grid, cfg: QLearningConfig) -> tuple[np.ndarray, np.ndarray]:
    """(Q before learning, the random stream) of a run: what `train_chunk` carries from one call to the next."""
    return initial_q(grid, cfg), np.array([np.uint64(cfg.seed & 0xFFFFFFFFFFFFFFFF)], dtype=np.uint64)


def _chunk(loop, grid: Grid, cfg: QLearningConfig, q, rng, first: int, count: int) -> History:
    eps = epsilon_schedule(cfg, first, count)
    ret = np.zeros(count)
    steps = np.zeros(count, dtype=np.int64)
    success = np.zeros(count, dtype=np.bool_)
    with np.errstate(over="ignore"):  # splitmix64 wraps on purpose
        loop(grid.next_state, grid.terminal, grid.reward, np.int64(grid.state(grid.start)), q, eps,
             float(cfg.alpha), float(cfg.gamma), np.int64(cfg.max_steps), np.int64(cfg.time_limit),
             cfg.episode == "block", cfg.ties == "random", bool(cfg.restart_where_fell), bool(cfg.replay),
             rng, ret, steps, success)
    return History(ret=ret, steps=steps, epsilon=eps, success=success)


def train_chunk(grid: Grid, cfg: QLearningConfig, q, rng, first: int, count: int) -> History:
    """Episodes first .. first+count-1, updating q and rng in place: calls in a row equal one long call."""
    return _chunk(compiled(_train, (_uniform, _greedy, _update)), grid, cfg, q, rng, first, count)


def reference_chunk(grid: Grid, cfg: QLearningConfig, q, rng, first: int, count: int) -> History:
    """`train_chunk` run by CPython: slow, for tests of the kernel."""
    return _chunk(_train, grid, cfg, q, rng, first, count)


def concat(parts: list[History]) -> History:
    return History(*(np.concatenate(xs) for xs in zip(*(dataclasses.astuple(h) for h in parts))))


def train(grid: Grid, cfg: QLearningConfig, chunk=train_chunk) -> tuple[np.ndarray, History]:
    """Q-learning on grid with cfg: by default the compiled loop (about 30 M environment steps/s here)."""
    q, rng = start_state(grid, cfg)
    return q, chunk(grid, cfg, q, rng, 0, cfg.episodes)


def train_reference(grid: Grid, cfg: QLearningConfig) -> tuple[np.ndarray, History]:
    """The same loop run by CPython: slow, for tests of the kernel."""
    return train(grid, cfg, reference_chunk)

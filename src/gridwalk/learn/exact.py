"""The exact optimum the learner is checked against: value iteration on the grid's own transition table."""

from __future__ import annotations

import numpy as np

from gridwalk.grid import Grid


def value_iteration(grid: Grid, gamma: float = 0.99, tol: float = 1e-12, max_sweeps: int = 1_000_000):
    """Optimal Q* (S, 4) for the episodic task (reward 1 on entering G, nothing after H or G)."""
    nxt = grid.next_state  # (S, A, K); outcomes equally likely
    r = grid.reward[nxt]
    cont = np.where(grid.terminal[nxt], 0.0, gamma)
    v = np.zeros(grid.n_states)
    for _ in range(max_sweeps):
        q = (r + cont * v[nxt]).mean(axis=2)
        q[grid.terminal] = 0.0
        v_new = q.max(axis=1)
        if np.max(np.abs(v_new - v)) <= tol:
            return q
        v = v_new
    return q


def exact_q(grid: Grid, gamma: float = 0.99) -> np.ndarray:
    """Q* (S, 4). On a deterministic map in closed form from the BFS distances (a move into the goal is worth
    1, into a cell d moves from the goal gamma ** d, into a hole or a dead end 0): milliseconds on 1024 x 1024,
    where value iteration needs one sweep per move of the longest route. Slippery maps: value iteration."""
    if grid.slippery:
        return value_iteration(grid, gamma)
    nxt = grid.next_state[:, :, 0]
    d = grid.bfs_distances.reshape(-1)[nxt]
    q = np.where(d >= 0, np.float64(gamma) ** np.maximum(d, 0).astype(np.float64), 0.0)
    q[grid.reward[nxt] > 0] = 1.0
    q[grid.terminal[nxt] & (grid.reward[nxt] == 0)] = 0.0
    q[grid.terminal] = 0.0
    return q

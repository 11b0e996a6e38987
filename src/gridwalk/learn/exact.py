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

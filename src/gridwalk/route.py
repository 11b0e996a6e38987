"""The greedy route read out of a Q-table, with guards, and the paper's Table I coordinates.

Read-out rule (deterministic, explained in docs/learning.md): from the start, take argmax Q with the
lowest action index winning ties (the paper's `np.argmax`), move as the map's deterministic rules say, and stop
at the goal. The walk is refused, never repaired, if it would leave the grid (a bump into the border), enter a
hole, revisit a cell (a loop) or run longer than the number of cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gridwalk.grid import ACTIONS, MOVES, Grid


@dataclass(frozen=True)
class Route:
    actions: tuple[int, ...]  # action ids: 0 Left, 1 Down, 2 Right, 3 Up
    cells: tuple[tuple[int, int], ...]  # [row, col] from the start to where the walk stopped
    reached_goal: bool
    problem: str | None = None  # why the walk stopped short of the goal

    @property
    def names(self) -> list[str]:
        return [ACTIONS[a] for a in self.actions]


def greedy_route(grid: Grid, q: np.ndarray) -> Route:
    n_rows, n_cols = grid.shape
    cell = grid.start
    cells = [cell]
    actions: list[int] = []
    seen = {cell}
    while cell != grid.goal:
        a = int(np.argmax(q[grid.state(cell)]))  # first maximum = lowest index
        dr, dc = MOVES[a]
        nxt = (cell[0] + dr, cell[1] + dc)
        where = f"at [{cell[0]}, {cell[1]}] the greedy action {ACTIONS[a]}"
        if not (0 <= nxt[0] < n_rows and 0 <= nxt[1] < n_cols):
            return Route(tuple(actions), tuple(cells), False, f"{where} leaves the grid")
        if grid.letter(nxt) == "H":
            return Route(tuple(actions), tuple(cells), False, f"{where} enters the hole at [{nxt[0]}, {nxt[1]}]")
        if nxt in seen:
            return Route(tuple(actions), tuple(cells), False, f"{where} loops back to [{nxt[0]}, {nxt[1]}]")
        actions.append(a)
        cells.append(nxt)
        seen.add(nxt)
        cell = nxt
    return Route(tuple(actions), tuple(cells), True)


def table1_coords(grid: Grid, cells) -> list[list[int]]:
    """Paper Table I: x = column, y = row counted from the bottom (Up is y + 1, Down is y - 1)."""
    n_rows = grid.shape[0]
    return [[c, n_rows - 1 - r] for r, c in cells]


def check_route(grid: Grid, route: Route) -> str | None:
    """None if the route is safe and as short as BFS allows, else what is wrong with it."""
    if not route.reached_goal:
        return route.problem or "the route does not reach the goal"
    shortest = grid.shortest_length()
    if len(route.actions) != shortest:
        return f"the greedy route has {len(route.actions)} moves, the shortest safe route has {shortest}"
    return None

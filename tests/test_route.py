import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridwalk.errors import UserError
from gridwalk.grid import MOVES, Grid, make_grid
from gridwalk.learn.budget import learn
from gridwalk.learn.qlearning import QLearningConfig
from gridwalk.route import check_route, greedy_route, table1_coords

from samples import PAPER


def q_for(grid, policy):
    """A Q-table whose argmax at each cell is policy[cell] (default Down)."""
    q = np.zeros((grid.n_states, 4))
    for s in range(grid.n_states):
        q[s, policy.get(grid.cell(s), 1)] = 1.0
    return q


def test_guards_refuse_leaving_the_grid_holes_and_loops():
    g = Grid(PAPER)
    r = greedy_route(g, q_for(g, {(0, 0): 0}))
    assert not r.reached_goal and "leaves the grid" in r.problem
    r = greedy_route(g, q_for(g, {(0, 0): 2, (0, 1): 1}))
    assert not r.reached_goal and "enters the hole at [1, 1]" in r.problem
    r = greedy_route(g, q_for(g, {(0, 0): 2, (0, 1): 0}))
    assert not r.reached_goal and "loops back to [0, 0]" in r.problem
    assert check_route(g, r) == r.problem


def test_route_stops_at_the_goal_and_longer_routes_are_flagged():
    g = Grid(("SFF", "FFF", "FFG"))
    r = greedy_route(g, q_for(g, {(0, 0): 2, (0, 1): 2, (0, 2): 1, (1, 2): 1}))
    assert r.reached_goal and r.names == ["Right", "Right", "Down", "Down"] and r.cells[-1] == (2, 2)
    assert check_route(g, r) is None
    g2 = Grid(("SFF", "FFF", "FGF"))
    r2 = greedy_route(g2, q_for(g2, {(0, 0): 2, (0, 1): 2, (0, 2): 1, (1, 2): 1, (2, 2): 0}))
    assert r2.reached_goal and "5 moves, the shortest safe route has 3" in check_route(g2, r2)


def test_table1_coordinates():
    g = Grid(PAPER)
    assert table1_coords(g, [(0, 0), (1, 0), (3, 3)]) == [[0, 3], [0, 2], [3, 0]]
    # Table I: Left x-1, Right x+1, Up y+1, Down y-1
    for a, (dx, dy) in enumerate([(-1, 0), (0, -1), (1, 0), (0, 1)]):
        (x0, y0), (x1, y1) = table1_coords(g, [(1, 1), (1 + MOVES[a][0], 1 + MOVES[a][1])])
        assert (x1 - x0, y1 - y0) == (dx, dy)


@st.composite
def maps(draw):
    n_rows = draw(st.integers(1, 8))
    n_cols = draw(st.integers(2 if n_rows == 1 else 1, 8))
    cells = [(r, c) for r in range(n_rows) for c in range(n_cols)]
    s, g = draw(st.lists(st.sampled_from(cells), min_size=2, max_size=2, unique=True))
    holes = draw(st.sets(st.sampled_from(cells), max_size=len(cells) // 2))
    grid = [["H" if (r, c) in holes else "F" for c in range(n_cols)] for r in range(n_rows)]
    grid[s[0]][s[1]], grid[g[0]][g[1]] = "S", "G"
    return tuple("".join(row) for row in grid)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=maps(), seed=st.integers(0, 2**32))
def test_random_maps_route_is_safe_and_shortest_or_a_clear_error(rows, seed):
    try:
        g = make_grid(rows)
    except UserError as e:
        assert "cannot be reached" in str(e)
        assert Grid(rows).shortest_length() is None
        return
    out = learn(g, QLearningConfig(seed=seed), "auto", 128_000)
    assert out.ok, (rows, out.attempts)
    r = out.route
    assert r.reached_goal and len(r.actions) == g.shortest_length()
    n_rows, n_cols = g.shape
    for (r0, c0), (r1, c1) in zip(r.cells, r.cells[1:]):
        assert abs(r0 - r1) + abs(c0 - c1) == 1
        assert 0 <= r1 < n_rows and 0 <= c1 < n_cols and rows[r1][c1] != "H"
    assert r.cells[-1] == g.goal and g.goal not in r.cells[:-1]

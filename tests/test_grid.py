import time

import numpy as np
import pytest

from gridwalk.errors import UserError
from gridwalk.grid import BUILTIN_MAPS, Grid, _bfs, make_grid, parse_map, read_map

from samples import PAPER


@pytest.mark.parametrize("text", [
    "SFFF\nFHFH\nFFFH\nHFFG\n",
    "SFFF\nFHFH\nFFFH\nHFFG",
    "SFFF\r\nFHFH\r\nFFFH\r\nHFFG\r\n",
    "\ufeffSFFF\nFHFH\nFFFH\nHFFG\n",
    "SFFF\nFHFH\nFFFH\nHFFG\n\n\n",
    "\ufeffSFFF\r\nFHFH\r\nFFFH\r\nHFFG\r\n\r\n",
])
def test_accepted_variants(text):
    assert parse_map(text) == PAPER


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("\n\n", "empty"),
    ("SFFF\n\nFFFG\n", "line 2 is empty"),
    ("SFQF\nFFFG\n", "line 1, column 3: unknown cell 'Q'"),
    ("SFFF\nFFFg\n", "line 2, column 4: unknown cell 'g'"),
    ("SFF \nFFFG\n", "line 1, column 4: unknown cell ' '"),
    ("SFFF\nFFG\n", "line 2 has 3 cells, line 1 has 4"),
    ("SFF\rFFG\n", "line 1, column 4: unknown cell '\\r'"),
    ("SFF\nFFG\n  \n", "line 3, column 1: unknown cell ' '"),
    ("FFFF\nFFFG\n", "exactly one S (start), found 0"),
    ("SFFS\nFFFG\n", "exactly one S (start), found 2 at line 1 column 1, line 1 column 4"),
    ("SFFF\nFFFF\n", "exactly one G (goal), found 0"),
    ("SFG\nFFG\n", "exactly one G (goal), found 2"),
    ("S\n", "at least 2 cells"),
])
def test_rejections_are_precise(text, words):
    with pytest.raises(UserError) as e:
        parse_map(text)
    assert words in str(e.value)
    assert "\n" not in str(e.value)


def test_smallest_and_rectangles():
    assert Grid(parse_map("SG")).shortest_length() == 1
    assert Grid(parse_map("S\nG")).shortest_length() == 1
    g = Grid(parse_map("SFFFFFFFFH\nHHHHHHHHFG\n"))
    assert g.shape == (2, 10) and g.shortest_length() == 10


def test_builtin_maps_and_files(tmp_path):
    assert read_map("4x4") == BUILTIN_MAPS["4x4"] == PAPER
    assert len(read_map("8x8")) == 8
    p = tmp_path / "m.txt"
    p.write_bytes(b"SF\nHG\n")
    assert read_map(str(p)) == ("SF", "HG")
    p.write_bytes(b"SF\nH\xe9G\n")
    with pytest.raises(UserError, match="line 2 is not valid UTF-8"):
        read_map(str(p))
    with pytest.raises(UserError, match="is a directory"):
        read_map(str(tmp_path))
    with pytest.raises(UserError, match="no such file"):
        read_map(str(tmp_path / "nope.txt"))


def test_unreachable_goal_is_refused_before_training():
    with pytest.raises(UserError, match="cannot be reached"):
        make_grid(("SFH", "FHG"))
    with pytest.raises(UserError, match="cannot be reached"):
        make_grid(("SFFFF", "HHHHH", "FFGFF"))


def test_bfs_distances(paper_grid):
    d = paper_grid.bfs_distances
    assert d[paper_grid.start] == 6
    assert d[paper_grid.goal] == 0
    assert d[1, 1] == -1  # a hole


def test_bfs_compiled_equals_plain(tmp_path):
    import random

    from samples import random_rows

    rng = random.Random(8)
    for _ in range(5):
        g = Grid(random_rows(rng, 80, 70, 0.3))  # > 4096 cells: the compiled BFS
        dist = np.full(g.n_states, -1, dtype=np.int64)
        blocked = np.array([ch == "H" for ch in "".join(g.rows)])
        _bfs(g.step, blocked, g.state(g.goal), dist, np.empty(g.n_states, dtype=np.int64))
        assert np.array_equal(dist.reshape(g.shape), g.bfs_distances)


def test_1024_square_map_parses_and_plans_quickly():
    rows = ["F" * 1024 for _ in range(1024)]
    rows[0] = "S" + "F" * 1023
    rows[-1] = "F" * 1023 + "G"
    t0 = time.perf_counter()
    g = make_grid(rows)
    assert g.shortest_length() == 2046
    assert g.next_state.shape == (1024 * 1024, 4, 1)
    assert time.perf_counter() - t0 < 10


def test_transition_table_rules(paper_grid):
    g = paper_grid
    s0 = g.state((0, 0))
    assert g.next_state[s0, 0, 0] == s0  # Left into the border: stays
    assert g.next_state[s0, 1, 0] == g.state((1, 0))
    hole = g.state((1, 1))
    assert g.terminal[hole] and np.all(g.next_state[hole] == hole)
    assert g.reward[g.state(g.goal)] == 1.0 and g.reward.sum() == 1.0

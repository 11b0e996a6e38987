"""Maps shared by the spine's tests."""

import random


PAPER = ("SFFF", "FHFH", "FFFH", "HFFG")
PAPER_ROUTE = ["Down", "Down", "Right", "Down", "Right", "Right"]


def random_rows(rng: random.Random, n_rows: int, n_cols: int, density: float) -> tuple[str, ...]:
    cells = [(r, c) for r in range(n_rows) for c in range(n_cols)]
    s, g = rng.sample(cells, 2)
    grid = [["H" if rng.random() < density else "F" for _ in range(n_cols)] for _ in range(n_rows)]
    grid[s[0]][s[1]] = "S"
    grid[g[0]][g[1]] = "G"
    return tuple("".join(r) for r in grid)

import pytest

from gridwalk.grid import Grid
from samples import PAPER


@pytest.fixture
def paper_grid():
    return Grid(PAPER)

import pytest

from gridwalk.grid import Grid
from samples import PAPER


@pytest.fixture(autouse=True)
def _reports_only_where_they_are_tested(request, monkeypatch):
    """`gridwalk run` draws RUN_DIR/report/ by default, which costs about a second of CPU per run; the tests
    of other things run with GRIDWALK_NO_REPORT=1 (the documented default of --no-report). The report's own
    tests (tests/report/) and tests marked `report` keep the default."""
    if "report" not in request.node.path.parts and request.node.get_closest_marker("report") is None:
        monkeypatch.setenv("GRIDWALK_NO_REPORT", "1")


@pytest.fixture
def paper_grid():
    return Grid(PAPER)

"""Big maps through the rest of the tool: what reads a run folder back takes a big map's files."""

from gridwalk.cli import main


def test_the_report_reads_a_plan_json_over_1_mib(tmp_path, monkeypatch):
    """A 1024 x 1024 map's plan.json is 1.4 MiB (its map rows alone are 1 MiB); the report must read it."""
    from gridwalk.report.data import load

    monkeypatch.chdir(tmp_path)
    assert main(["run", "--map", "4x4", "--out", "r", "--no-report", "--quiet"]) == 0
    plan = tmp_path / "r" / "plan.json"
    plan.write_text(plan.read_text() + " " * (3 << 19))  # JSON allows the padding: 1.5 MiB
    assert load(tmp_path / "r").plan["route_length"] == 6

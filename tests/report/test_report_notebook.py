"""examples/paper_walkthrough.ipynb runs top to bottom (nbclient, a real kernel) and is stored without outputs."""

import json
from pathlib import Path

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "paper_walkthrough.ipynb"


def test_the_notebook_is_stored_without_outputs():
    nb = json.loads(NOTEBOOK.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(c["outputs"] == [] and c["execution_count"] is None for c in code)


def test_the_notebook_executes(tmp_path):
    import nbformat  # the test extra has them: a notebook that cannot be run here fails, never skips
    from nbclient import NotebookClient

    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "actions: Down Down Right Down Right Right" in text and "heading mode: 461.9 s" in text
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(images) == 3
    assert (tmp_path / "runs" / "paper_walkthrough" / "report" / "report.html").is_file()

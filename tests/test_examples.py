"""The examples run: the notebook executes top to bottom on its small case, with only the
package's face (``import stickslip``)."""

import json
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_the_first_steps_notebook_runs_and_uses_only_the_packages_face(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    path = EXAMPLES / "first_steps.ipynb"
    notebook = nbformat.read(path, as_version=4)
    source = "\n".join(c.source for c in notebook.cells if c.cell_type == "code")
    imports = [line for line in source.splitlines() if "import" in line]
    assert all("stickslip." not in line for line in imports)  # the face, no submodule
    client = nbclient.NotebookClient(
        notebook, timeout=300, resources={"metadata": {"path": tmp_path}}
    )
    client.execute()
    outputs = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = json.dumps([o.get("text", "") for o in outputs])
    assert "slips; first onset" in text and "period" in text

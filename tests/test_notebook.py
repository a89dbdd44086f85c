"""examples/traces.ipynb runs from top to bottom (nbclient, the engine nbmake drives) and
draws its figure from a build's traces."""

from __future__ import annotations

import time

import nbformat
import pytest
from conftest import ROOT
from hang_guard import HANG_S
from nbclient import NotebookClient

pytestmark = pytest.mark.slow  # notebook: a kernel start and a build

NOTEBOOK = ROOT / "examples" / "traces.ipynb"


def test_the_traces_notebook_runs_and_plots():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    start = time.perf_counter()
    NotebookClient(nb, timeout=int(HANG_S), kernel_name="python3", resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    seconds = time.perf_counter() - start
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    verdicts = [o for o in outputs if "CHATTER" in o.get("data", {}).get("text/plain", "")]
    assert figures and verdicts, "the notebook plots the traces and shows the headline's verdicts"
    print(f"traces.ipynb ran in {seconds:.1f} s")

"""Execute every notebook in ``notebooks/`` headless, and check they are committed clean.

Each notebook runs in a fresh kernel of the current interpreter (nbclient), with the
notebooks folder as working directory, matplotlib's Agg backend and
``CROWDPLAN_NOTEBOOK_FAST=1`` (small budgets and fewer scenes). Any cell error fails the
test with the cell's traceback. A committed notebook must hold no outputs and no execution
counts. nbclient, nbformat and ipykernel are in the ``test`` extra; when they are missing the
tests fail with that message rather than being skipped.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
CELL_TIMEOUT_S = 120  # per cell; a notebook in fast mode takes well under a minute in all
FAST_ENV = {"CROWDPLAN_NOTEBOOK_FAST": "1", "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}


def _require_jupyter():
    """nbclient and nbformat, or a failure that says how to install them."""
    try:
        import ipykernel  # noqa: F401
        import nbclient
        import nbformat
    except ImportError as exc:
        pytest.fail(
            f"executing the notebooks needs nbclient, nbformat and ipykernel ({exc}); "
            "install the test extra: pip install -e '.[test]'",
            pytrace=False,
        )
    return nbclient, nbformat


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks found in {NOTEBOOKS_DIR}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    _, nbformat = _require_jupyter()
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.get("outputs") or cell.get("execution_count"))
    ]
    assert not dirty, (
        f"{path.name}: code cells {dirty} hold outputs or execution counts; clear them "
        "(jupyter nbconvert --clear-output --inplace) before committing"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # jupyter_client / zmq internals
def test_notebook_executes(path, monkeypatch):
    nbclient, nbformat = _require_jupyter()
    for key, value in FAST_ENV.items():
        monkeypatch.setenv(key, value)
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        # ipykernel's "python3" spec: jupyter_client runs it with this interpreter
        # (sys.executable), so the kernel imports the crowdplan under test.
        kernel_name="python3",
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(NOTEBOOKS_DIR)}},
        allow_errors=False,
    )
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name}: a cell raised:\n{exc}", pytrace=False)
    except nbclient.exceptions.CellTimeoutError as exc:
        pytest.fail(f"{path.name}: a cell ran over {CELL_TIMEOUT_S} s:\n{exc}", pytrace=False)
    print(f"{path.name}: executed in {time.perf_counter() - t0:.1f} s")

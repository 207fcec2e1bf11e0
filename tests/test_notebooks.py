"""Every notebook in notebooks/ runs top to bottom without an error (its assert cells included).

The notebooks are executed with nbclient on the "python3" kernel. jupyter_client starts that
kernel with the interpreter running the tests (``sys.executable``): from ipykernel's own
kernelspec when none is installed, and it also replaces a bare ``python`` in an installed
one. ``test_the_kernel_is_this_python`` checks it, so the notebooks see the same ssstack.
The kernel runs without ``MPLBACKEND`` (CI sets it to Agg), so that figures are drawn by the
inline backend as a reader's would be.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))


def _run(nb, cwd):
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(cwd)}})
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    client.execute(env=env)
    return nb


def test_the_kernel_is_this_python(tmp_path):
    from nbformat.v4 import new_code_cell, new_notebook

    nb = _run(new_notebook(cells=[new_code_cell("import sys, ssstack; print(sys.executable); print(ssstack.__file__)")]),
              tmp_path)
    exe, pkg = nb.cells[0].outputs[0]["text"].split()
    assert Path(exe).resolve() == Path(sys.executable).resolve()
    import ssstack
    assert Path(pkg).resolve() == Path(ssstack.__file__).resolve()


def test_there_are_notebooks():
    assert len(PATHS) >= 6


def test_generated_notebooks_are_up_to_date_and_without_outputs():
    """scripts/make_notebooks.py writes its notebooks without outputs; --check compares."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "make_notebooks.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("path", PATHS, ids=[p.name for p in PATHS])
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    try:
        _run(nb, tmp_path)          # cwd: a scratch folder, nothing written beside the notebooks
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{path.name}: a cell failed\n{exc}", pytrace=False)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, f"{path.name}: {errors[0]['ename']}: {errors[0]['evalue']}"

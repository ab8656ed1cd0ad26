"""Every notebook in notebooks/ executes in a fresh kernel without error.

A notebook with a code cell tagged ``parameters`` (the papermill convention)
is executed with the cell ``QUICK = True`` inserted after it: its long Monte
Carlo studies then run with fewer runs, every other line as written.
"""
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / 'notebooks')
                   .glob('*.ipynb'))

#: Per-notebook limit (s); each is written to run in well under 90 s.
TIMEOUT = 300


def test_notebooks_exist():
    names = {nb.name for nb in NOTEBOOKS}
    assert {'01_paper_reproduction.ipynb', '02_swapping_blocks.ipynb',
            '03_lmi_design.ipynb'} <= names


@pytest.mark.parametrize('path', NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == 'code':
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: commit notebooks without outputs"
    last = nb.cells[-1]
    assert last.cell_type == 'markdown' and 'Things to try' in last.source


def _with_quick_parameters(nb):
    """`nb` with ``QUICK = True`` after its ``parameters`` cell, if it has one."""
    for k, cell in enumerate(nb.cells):
        if cell.cell_type == 'code' and 'parameters' in cell.metadata.get('tags', []):
            assert 'QUICK = False' in cell.source, "the parameters cell sets QUICK"
            nb.cells.insert(k + 1, nbformat.v4.new_code_cell('QUICK = True'))
            break
    return nb


@pytest.mark.parametrize('path', NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path):
    nb = _with_quick_parameters(nbformat.read(path, as_version=4))
    client = NotebookClient(nb, timeout=TIMEOUT, kernel_name='python3',
                            resources={'metadata': {'path': str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [out for cell in nb.cells if cell.cell_type == 'code'
              for out in cell.outputs if out.output_type == 'error']
    assert not errors

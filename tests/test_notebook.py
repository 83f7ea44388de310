"""The tour notebook (src/routhlab/examples/tour.ipynb) is an executed notebook with its figures, and it
still runs under nbclient on an IPython kernel (as in Jupyter): every code cell, each with its own
asserts, executes in order and reproduces the kind of every stored output and the first word of its
text; the figures come out as PNG images."""

import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from make_tour import PATH, build, execute  # noqa: E402


def _shown(cell):
    """A cell's outputs without stderr streams: a fresh kernel may warn there (once, in a clean
    checkout's first cold run: an extra stream in the normal-form cell, not reproduced on a rerun);
    the committed notebook has none (asserted)."""
    return [o for o in cell.outputs if not (o["output_type"] == "stream" and o.get("name") == "stderr")]


def _outputs(nb):
    return [[o["output_type"] for o in _shown(c)] for c in nb.cells if c.cell_type == "code"]


def test_tour_notebook_runs(tmp_path):
    stored = nbformat.read(PATH, as_version=4)
    code = [c for c in stored.cells if c.cell_type == "code"]
    assert code and all(c.execution_count for c in code), "the committed notebook must be executed"
    assert [c.source for c in stored.cells] == [c.source for c in build().cells], \
        "the notebook differs from tools/make_tour.py: run python tools/make_tour.py"
    figures = sum(o["output_type"] == "display_data" and "image/png" in o["data"] for c in code for o in c.outputs)
    assert figures >= 3
    assert all(_shown(c) == c.outputs for c in code), "the committed notebook has stderr output"
    nb = execute(nbformat.read(PATH, as_version=4), tmp_path)
    warned = [o["text"] for c in nb.cells if c.cell_type == "code" for o in c.outputs if o not in _shown(c)]
    assert _outputs(nb) == _outputs(stored), warned
    if warned:
        print("stderr in the fresh run:", warned)
    for old, new in zip(code, (c for c in nb.cells if c.cell_type == "code")):
        for a, b in zip(old.outputs, _shown(new)):
            if a["output_type"] == "stream":
                assert a["text"].split()[0] == b["text"].split()[0]
            if a["output_type"] == "display_data":
                assert b["data"]["image/png"]           # a figure again

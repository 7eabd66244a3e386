"""The lecture's notebooks run top to bottom in a kernel of this venv, and progress bars draw in Jupyter.

Each notebook of ``examples/notebooks/`` is run by ``examples/notebooks/execute.py`` with the small
budgets (``BELLKIT_QUICK=1``), as the docs build runs it; a notebook already run with the same
text, bellkit source and budget (by the docs build of the same ``make test``) is read back instead
of being run twice. The docs' browser test shares this group, so the two never run one at once.
"""

import importlib.util

import pytest

from tests.browser import ROOT

pytestmark = pytest.mark.xdist_group("notebooks")

nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (pip install -e '.[dev]')")
pytest.importorskip("nbclient", reason="nbclient is not installed (pip install -e '.[dev]')")
pytest.importorskip("jupytext", reason="jupytext is not installed (pip install -e '.[dev]')")
pytest.importorskip("ipykernel", reason="ipykernel is not installed (pip install -e '.[dev]')")


def _runner():
    spec = importlib.util.spec_from_file_location(
        "bellkit_notebooks", ROOT / "examples" / "notebooks" / "execute.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


RUNNER = _runner()
SOURCES = RUNNER.sources()


def test_there_is_a_notebook_per_section():
    names = [s.stem for s in SOURCES]
    assert names == [
        "01-bandits",
        "02-robot-line",
        "03-estimation",
        "04-q-learning",
        "05-dqn-cartpole",
        "06-sweeps",
        "07-exploration",
        "08-ope",
        "09-pomdp",
    ]


@pytest.mark.parametrize("source", SOURCES, ids=[s.stem for s in SOURCES])
def test_the_notebook_runs_and_shows_its_results(source):
    path, _ = RUNNER.execute(source, small=True)
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata["bellkit"]["digest"] == RUNNER.digest(source, True)
    # How long each takes (the README's "under two minutes"): benchmarks/notebooks.py.
    assert nb.metadata["bellkit"]["seconds"] > 0
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.get("execution_count") for c in code), "every cell ran"
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    shown = {k for o in outputs for k in o.get("data", {})}
    assert "text/html" in shown or "image/png" in shown, "each notebook shows a view or a figure"
    # a figure is shown once: no cell displays the same image twice (pyplot's and the return value)
    for c in code:
        images = [o["data"]["image/png"] for o in c.outputs if "image/png" in o.get("data", {})]
        assert len(images) == len(set(images)), c.source[:80]
    # the public API only: no notebook reaches into a private module
    assert "._" not in "".join(c.source for c in code).replace("._repr_html_", "")


def test_a_failing_cell_fails_the_run(tmp_path, monkeypatch):
    bad = tmp_path / "99-broken.py"
    bad.write_text("# %%\nx = 1\n\n# %%\nraise ValueError('this cell fails')\n")
    monkeypatch.setattr(RUNNER, "OUT", tmp_path / "out")
    with pytest.raises(RUNNER.NotebookError, match=r"99-broken.py: a cell failed[\s\S]*this cell fails"):
        RUNNER.execute(bad, small=True, force=True)
    assert not (tmp_path / "out" / "99-broken.ipynb").exists()  # nothing is written for a failed run


def test_progress_bars_draw_in_one_widget_and_do_not_spam_the_cell():
    pytest.importorskip("ipywidgets", reason="ipywidgets is not installed (pip install -e '.[dev]')")
    from nbclient import NotebookClient

    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell(
            "import tempfile\n"
            "from bellkit.experiments import sweep\n"
            "from bellkit.experiments.tasks import TabularTask\n"
            "res = sweep(TabularTask('q_learning', 'robot-line'), {'steps': [2000], 'alpha': ['0.1', '0.5']},\n"
            "            seeds=3, store=tempfile.mkdtemp() + '/r.sqlite', workers=1, progress=True)\n"
        ),
        nbformat.v4.new_code_cell(
            "import bellkit as bk\n"
            "data = bk.collect(bk.examples.robot_line(), 'random', steps=200_000, seed=0, progress=True)\n"
        ),
        nbformat.v4.new_code_cell(
            "from bellkit.deep import DQN, DQNConfig\n"
            "config = DQNConfig(hidden_sizes=(16,), learning_starts=100, buffer_size=1000)\n"
            "agent = DQN('CartPole-v1', config, seed=0).learn(800, progress=True)\n"
        ),
    ]
    NotebookClient(nb, kernel_name="python3", timeout=300).execute()  # a cell that hangs fails here
    for cell in nb.cells:
        streams = [o for o in cell.outputs if o.output_type == "stream"]
        assert sum(o.text.count("\n") for o in streams) <= 2, streams  # no line per redraw
        assert len(cell.outputs) <= 2, [o.output_type for o in cell.outputs]
    sweep_outputs = nb.cells[0].outputs
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in sweep_outputs)
    state = str(nb.metadata.get("widgets", {}))
    assert "6/6" in state or any("6/6" in str(o.get("data", {})) for o in sweep_outputs)  # the bar finished
    assert "800/800" in state or any("800/800" in str(o.get("data", {})) for o in nb.cells[2].outputs)

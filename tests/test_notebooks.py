"""The notebooks as a newcomer meets them: each one runs top to bottom in a fresh folder laid out
like a clone (``notebooks/`` beside ``runs/``, where ``make sweep`` writes), on smoke-budget
data, and without the data it needs it ends with a line that says which command makes it.

The kernels inherit the suite's environment (``conftest``: XLA's persistent compilation cache
and its fast-compiling flags), which is what keeps the quick-start, a smoke-budget training run
of its own, to about half a minute here instead of the few minutes a laptop takes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from notebook_runner import ROOT, execute, outputs

from jaxauv.evaluation import plots
from jaxauv.training import run_dir as results

BIN = Path(sys.executable).parent  # the venv's console scripts: jaxauv, jupyter-execute
SUMMARIES = {"JAXAUV_SUMMARIES": str(ROOT / "results" / "summary")}
NO_RESULTS = {"JAXAUV_RESULTS": ""}  # unset: the notebook searches the folder it runs in


def _images(book: nbformat.NotebookNode, kind: str = "image/png") -> int:
    return sum(kind in o.data for o in outputs(book, "display_data"))


def _text(book: nbformat.NotebookNode) -> str:
    return "".join(o.get("text", "") for o in outputs(book, "stream"))


def _markdown(book: nbformat.NotebookNode) -> str:
    return "".join(o.data.get("text/markdown", "") for o in outputs(book, "display_data"))


def _last_output(book: nbformat.NotebookNode) -> dict:
    return [o for cell in book.cells if cell.cell_type == "code" for o in cell.outputs][-1]


def _clone(root: Path) -> Path:
    """``root/notebooks``, the folder a notebook of a clone runs in."""
    folder = root / "notebooks"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def test_training_curves_refuse_no_runs_and_name_the_folder(tmp_path):
    with pytest.raises(ValueError, match="no finished run directory in my/runs"):
        plots.training_curves([], tmp_path / "curves.png", source="my/runs")
    with pytest.raises(ValueError, match="no runs"):
        plots.training_curves([], tmp_path / "curves.png")
    assert not (tmp_path / "curves.png").exists()


def test_run_directories_in_each_layout(tmp_path):
    """A run directory, a folder of them (``make sweep`` / ``make train``) and a ``make paper``
    results folder (its ``runs/``); the clone's folders found from ``notebooks/``."""
    clone = tmp_path.resolve()
    made = [clone / "runs" / "dsbm_4v2_current-off_small", clone / "runs" / "b",
            clone / "results" / "paper" / "smoke" / "runs" / "dsbm_4v2_current-off"]
    for run in made:
        run.mkdir(parents=True)
        (run / "config.json").write_text("{}")
    (clone / "runs" / "notes").mkdir()  # not a run directory
    (clone / "results" / "paper" / "small").mkdir()  # a results folder with no run yet
    assert results.run_directories(clone / "runs") == sorted(made[:2])
    assert results.run_directories(made[0]) == [made[0]]
    assert results.run_directories(clone / "results" / "paper" / "smoke") == [made[2]]
    assert results.run_directories(clone / "missing") == []
    folders = [clone / "runs", clone / "results" / "paper" / "smoke"]
    assert results.result_folders(clone) == folders
    assert results.result_folders(_clone(clone)) == folders
    assert results.result_folders(_clone(clone / "elsewhere")) == []


def test_quickstart_runs_in_a_fresh_folder(tmp_path, trained):
    trained("dsbm")  # the notebook's smoke run is this program: its kernel loads it from the cache
    book = execute("01_quickstart.ipynb", tmp_path)
    assert not outputs(book, "error")
    # the current slice, the sonar curve, the scripted 3D phases, the learning curve; the GIF
    assert (_images(book), _images(book, "image/gif")) == (4, 1)
    assert (tmp_path / "notebook_out" / "dsbm_episode.gif").stat().st_size > 1000
    assert "detected to" in _text(book)


def test_results_notebook_shows_a_sweep_run(tmp_path, trained):
    """A ``runs/`` folder as ``make sweep`` leaves it (trained, not evaluated): the training
    curves and the final table, and a line for each figure that needs an evaluation."""
    run_dir, _ = trained("dsbm")
    runs = tmp_path.resolve() / "runs"
    shutil.copytree(run_dir, runs / "dsbm_4v2_current-off_smoke")
    book = execute("02_results.ipynb", _clone(tmp_path), NO_RESULTS)
    assert not outputs(book, "error")
    text = _text(book)
    assert f"1 finished sweeps in {runs}" in text
    assert (_images(book), _images(book, "image/gif")) == (3, 0), "return, distance, energy"
    assert "| 4v2 | off | DSBM" in _markdown(book)
    assert f"No tracking-accuracy or consistency table for {runs}" in text
    assert ("not evaluated, so no distributions, energy or 3D trajectories; "
            f"`jaxauv plot --run {runs / 'dsbm_4v2_current-off_smoke'}`") in text


def test_without_data_the_notebooks_end_with_their_message(tmp_path):
    """No run directory at all (``02``), no tuned comparison (``03``): the first cell says what
    makes the data and the notebook ends there, without an error or a figure."""
    notebooks = _clone(tmp_path)
    book = execute("02_results.ipynb", notebooks, NO_RESULTS)
    assert not outputs(book, "error") and not outputs(book, "display_data")
    last = _last_output(book)
    assert last.output_type == "stream" and last.text.startswith(f"No finished run in {notebooks}")
    assert "`make sweep SEEDS=8`" in last.text
    (tmp_path / "summaries").mkdir()
    book = execute("03_comparison.ipynb", notebooks,
                   {"JAXAUV_SUMMARIES": str(tmp_path / "summaries")})
    assert not outputs(book, "error") and not outputs(book, "display_data")
    last = _last_output(book)
    assert last.output_type == "stream"
    assert last.text.startswith(f"No tuned comparison in {tmp_path / 'summaries'}")


def _jupyter_execute(notebooks: Path, pattern: str = "0*.ipynb") -> list[nbformat.NotebookNode]:
    """``jupyter-execute notebooks/<pattern>`` on copies of the notebooks in ``notebooks``, as a
    user runs them from a clone; the executed notebooks, in name order."""
    for path in sorted((ROOT / "notebooks").glob(pattern)):
        shutil.copy(path, notebooks / path.name)
    names = sorted(str(path) for path in notebooks.glob(pattern))
    env = {k: v for k, v in os.environ.items() if k not in ("JAXAUV_RESULTS", "JAXAUV_SUMMARIES")}
    done = subprocess.run([str(BIN / "jupyter-execute"), "--inplace", *names],
                          capture_output=True, text=True, cwd=notebooks.parent, env=env)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    return [nbformat.read(name, as_version=4) for name in names]


@pytest.mark.slow  # a smoke sweep, every notebook twice and an evaluation: about two minutes
def test_every_notebook_runs_after_a_smoke_sweep(tmp_path):
    """The README's path at the smoke budget: ``jaxauv train`` into ``runs/`` (what ``make
    sweep BUDGET=smoke SEEDS=2`` runs), then ``jupyter-execute notebooks/0*.ipynb``; then the
    run evaluated, which the results notebook draws too. Before any run, the same command
    succeeds as well, the results notebook ending with its message."""
    book, comparison = _jupyter_execute(_clone(tmp_path / "empty"), "0[23]*.ipynb")
    assert "No finished run in" in _last_output(book).text
    assert _images(comparison) == 2  # the committed summaries: nothing to make first

    clone = _clone(tmp_path.resolve() / "clone").parent
    run = clone / "runs" / "dsbm_4v2_current-off_smoke"
    done = subprocess.run([str(BIN / "jaxauv"), "train", "--algo", "dsbm", "--scenario", "4v2",
                           "--budget", "smoke", "--seeds", "2", "--out", str(run)],
                          capture_output=True, text=True, cwd=clone)
    assert done.returncode == 0, done.stderr[-3000:]
    quickstart, book, comparison = _jupyter_execute(clone / "notebooks")
    for executed in (quickstart, book, comparison):
        assert not outputs(executed, "error")
    assert (_images(quickstart), _images(quickstart, "image/gif")) == (4, 1)
    assert (_images(book), _images(book, "image/gif")) == (3, 0)
    assert f"1 finished sweeps in {clone / 'runs'}" in _text(book)
    assert "not evaluated" in _text(book)
    assert _images(comparison) == 2 and "tuned algorithms" in _text(comparison)

    done = subprocess.run([str(BIN / "jaxauv"), "evaluate", "--run", str(run), "--references"],
                          capture_output=True, text=True, cwd=clone)
    assert done.returncode == 0, done.stderr[-3000:]
    book = execute("02_results.ipynb", clone / "notebooks", NO_RESULTS)
    assert not outputs(book, "error")
    # the curves; distributions, energy, learned and scripted 3D phases; their GIFs
    assert (_images(book), _images(book, "image/gif")) == (3 + 4, 2)
    assert "| 4v2 | off | DSBM |" in _markdown(book)  # the tracking-accuracy table
    assert json.loads((run / "episodes.json").read_text())["learned"]["members"]

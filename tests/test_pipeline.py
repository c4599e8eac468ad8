"""The paper pipeline end to end on the smoke budget (one scenario, one algorithm, two seeds):
``experiments/paper.py`` runs the sweeps in subprocesses, evaluates them and writes the report;
then both notebooks execute (``02_results`` on that report). The smoke trainer programs are the
ones ``test_train`` compiled, loaded from the session's XLA cache (see ``conftest``)."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from notebook_runner import execute, outputs
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
PAPER = [sys.executable, str(ROOT / "experiments" / "paper.py"), "--budget", "smoke", "--seeds",
         "2", "--scenarios", "4v2", "--currents", "off", "--algos", "dsbm",
         "--no-ablations"]


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    done = subprocess.run(PAPER + ["--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return out, done.stdout


def _table_rows(markdown: str, header_start: str) -> list[list[str]]:
    lines = markdown.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


def test_report_tables_parse_and_figures_open(paper_out):
    out, stdout = paper_out
    assert "1 sweeps, 0 already done" in stdout
    text = (out / "README.md").read_text()
    assert "checks the pipeline only" in text  # the smoke budget says what it shows
    from jaxauv.study import summary
    [cell] = summary.load_all(out / "summary")  # each sweep records its cell as data
    assert (cell["algo"], cell["budget"], len(cell["seeds"])) == ("dsbm", "smoke", 2)
    final = _table_rows(text, "| scenario | current | algorithm |")
    assert {row[2] for row in final} == {"DSBM"}
    assert all(row[3] == "2" for row in final), "two seeds per sweep"
    metrics = _table_rows(text, "| scenario | current | policy |")
    assert {row[2] for row in metrics} == {"DSBM", "scripted", "random"}
    for row in metrics:
        accuracy = float(row[3].split("±")[0])
        assert 0.0 <= accuracy <= 100.0
    figures = [out / "figures" / name for name in
               ("convergence_return.png", "convergence_distance.png", "energy_training.png",
                "distributions_4v2_current-off.png", "energy_4v2_current-off.png")]
    run_figures = out / "runs" / "dsbm_4v2_current-off" / "figures"
    figures += [run_figures / "phases_learned.png", run_figures / "phases_scripted.png"]
    for path in figures:
        with Image.open(path) as image:
            pixels = np.asarray(image.convert("L"), np.float32)
        assert pixels.shape[0] > 200 and pixels.std() > 5.0, path
    with Image.open(run_figures / "episode_learned.gif") as gif:
        assert gif.n_frames > 5
    assert (run_figures / "trajectories_learned.csv").stat().st_size > 1000


def test_trainer_evaluation_is_jaxauv_evaluate(paper_out):
    """One source per metric: the trainer's final evaluation (evaluation.json) and `jaxauv
    evaluate` (episodes.json, same number of episodes) run the same episodes on the same keys,
    so they score every member alike."""
    import json

    run = paper_out[0] / "runs" / "dsbm_4v2_current-off"
    trainer = json.loads((run / "evaluation.json").read_text())
    episodes = json.loads((run / "episodes.json").read_text())
    for policy, prefix in (("learned", ""), ("scripted", "scripted_"), ("random", "random_")):
        members = episodes[policy]["members"]
        np.testing.assert_allclose(trainer[prefix + "distance"],
                                   [m["distance_final_m"] for m in members], rtol=1e-4)
        np.testing.assert_allclose(trainer[prefix + "accuracy"],
                                   [m["tracking_accuracy"] for m in members], atol=1e-6)


@pytest.mark.slow  # the report already draws every run's figures with report.plot_run
def test_plot_command_draws_a_runs_figures(paper_out, capsys):
    from jaxauv import cli

    out, _ = paper_out
    run = out / "runs" / "dsbm_4v2_current-off"
    for name in ("distributions.png", "episode_learned.gif"):
        (run / "figures" / name).unlink()  # drawn by the report: the command draws them again
    cli.main(["plot", "--run", str(run)])
    printed = capsys.readouterr().out
    for name in ("distributions.png", "energy_episode.png", "phases_learned.png",
                 "episode_learned.gif", "trajectories_learned.csv"):
        assert (run / "figures" / name).stat().st_size > 1000 and name in printed


def test_finished_sweeps_are_not_run_again(paper_out, tmp_path):
    """A rerun skips a finished sweep and resumes an interrupted one (trained, then killed
    before its evaluation was written) from its checkpoints."""
    out, _ = paper_out
    copy = tmp_path / "paper"
    shutil.copytree(out, copy)
    (copy / "runs" / "dsbm_4v2_current-off" / "evaluation.json").unlink()
    done = subprocess.run(PAPER + ["--out", str(copy), "--dry-run"], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "1 sweeps, 0 already done" in done.stdout
    commands = [line.split() for line in done.stdout.splitlines() if "jaxauv.cli" in line]
    assert len(commands) == 1, done.stdout
    command = commands[0]
    assert command[command.index("--algo") + 1] == "dsbm" and "--resume" in command
    assert command[command.index("--out") + 1] == str(copy / "runs" / "dsbm_4v2_current-off")


def test_results_notebook_draws_every_figure(paper_out, tmp_path):
    out, _ = paper_out
    book = execute("02_results.ipynb", tmp_path, {"JAXAUV_RESULTS": str(out)})
    images = [o for o in outputs(book, "display_data")
              if "image/png" in o.data or "image/gif" in o.data]
    assert len(images) >= 3 + 4, "training curves, distributions, energy, 3D"
    text = "".join(o.get("text", "") for o in outputs(book, "stream"))
    assert "1 finished sweeps" in text


@pytest.mark.slow  # a tiny training run inside the notebook: `make test-all`
def test_quickstart_notebook_runs(tmp_path):
    book = execute("01_quickstart.ipynb", tmp_path)
    assert not outputs(book, "error")
    assert (tmp_path / "notebook_out" / "dsbm_episode.gif").stat().st_size > 1000
    text = "".join(o.get("text", "") for o in outputs(book, "stream"))
    assert "detected to" in text and "mean" in text

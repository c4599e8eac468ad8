"""Results as data: summaries, the generated pages, the paper's numbers."""

import json
import re

import numpy as np
import pytest
from PIL import Image

from jaxauv.config import SweepConfig, budget, budget_of, reward_label
from jaxauv.study import cells, comparison_page, docs, paper_numbers, ranking, summary
from jaxauv.training import provenance


def test_generated_pages_match_their_data():
    """The committed docs pages and the README's table are what the committed summaries give
    (run `make docs` after changing either)."""
    assert docs.stale() == []


@pytest.mark.parametrize("command", ["TrainArgs", "TuneArgs", "EvaluateArgs", "SummariseArgs",
                                     "PlotArgs"])
def test_every_command_line_option_is_documented(command):
    """Every option of the ``jaxauv`` commands is named in the README or a docs page."""
    import dataclasses

    from jaxauv import cli

    pages = [docs.ROOT / "README.md", *sorted((docs.ROOT / "docs").glob("*.md"))]
    text = "".join(page.read_text() for page in pages)
    fields = dataclasses.fields(getattr(cli, command))
    flags = [f"--{field.name.replace('_', '-')}" for field in fields if field.name != "run"]
    # a whole flag: "--seeds" does not document "--seed"
    named = set(re.findall(r"--[a-z0-9][a-z0-9-]*", text))
    assert [flag for flag in flags if flag not in named] == []


def test_interval_matches_a_hand_computation():
    # [0.8, 0.9]: mean 0.85, sd 0.0707, se 0.05, t(0.975, 1) = 12.706 -> half 0.635
    assert docs.interval([0.8, 0.9], 100) == "85.0 ± 63.5"
    assert docs.interval([0.5, None, float("nan")], 100) == "50.0 (1 value)"
    assert docs.interval([None]) == "n/a"


def test_paper_numbers_are_the_papers_table5_and_table3():
    assert paper_numbers.paper_value("accuracy", "dsbm", current=False) == 94.23
    assert paper_numbers.paper_value("accuracy", "maddpg_sac", current=True) == 28.77
    assert paper_numbers.paper_value("consistency", "mappo", False, "all_alike") == 28.28
    assert paper_numbers.paper_value("accuracy", "scripted", current=False) is None
    with pytest.raises(ValueError, match="table"):
        paper_numbers.paper_value("energy", "dsbm", current=False)


def _cell(algo: str, accuracy: list[float], seeds=(0, 1, 2), **overrides) -> dict:
    values = {"seeds": list(seeds), "accuracy": accuracy, "distance_error_m": [10.0] * len(seeds),
              "arrival_step": [300.0] * len(seeds)}
    cell = {"kind": "learning", "name": f"learning_{algo}_test", "command": "jaxauv train",
            "commit": "abc", "machine": {"cpu": "test", "device_count": 1, "platform": "cpu"},
            "date": "2000-01-01", "wall_seconds": 60.0, "peak_rss_bytes": 2**30,
            "algo": algo, "scenario": "12v4", "current": False, "reward": "shaped",
            "budget": "small", "layout": {"share_actor": True, "share_critic": False,
                                          "critic_state": None},
            "config": {"lr": 0.003, "tau": 0.01}, **values,
            "scripted": {**values, "accuracy": [0.9] * len(seeds)},
            "random": {**values, "accuracy": [0.0] * len(seeds)}}
    return {**cell, **overrides}


def _tuned_4v2(algo: str, accuracy: list[float]) -> dict:
    """``algo``'s tuned row in the 4v2 condition."""
    return _cell(algo, accuracy, name=f"learning_{algo}_4v2_tuned", scenario="4v2")


def test_a_command_is_recorded_with_paths_relative_to_where_it_ran(tmp_path):
    inside = tmp_path / "experiments" / "cross_ablations.py"
    argv = [str(inside), "--tuned", str(tmp_path / "results"), "--out", "/elsewhere/runs", "-x"]
    assert provenance.command_line(argv, cwd=tmp_path) == (
        "python experiments/cross_ablations.py --tuned results --out /elsewhere/runs -x")
    assert provenance.command_line(["/usr/bin/jaxauv", "tune", "--selected-from",
                                 str(tmp_path / "a.json")], cwd=tmp_path) == \
        "jaxauv tune --selected-from a.json"
    # a recorded command from another checkout, rewritten relative to it
    recorded = "jaxauv tune --selected-from /old/tree/results/a.json --out /elsewhere/runs"
    assert provenance.portable_command(recorded, "/old/tree") == \
        "jaxauv tune --selected-from results/a.json --out /elsewhere/runs"
    assert provenance.absolute_paths(recorded) == ["/old/tree/results/a.json", "/elsewhere/runs"]


def test_no_committed_summary_records_a_machine_path():
    """A committed command reads the same on every machine (experiments/relativise_commands.py
    rewrites one recorded elsewhere)."""
    found = {c["name"]: provenance.absolute_paths(c["command"]) for c in summary.load_all()}
    assert not {name: paths for name, paths in found.items() if paths}


def test_validate_names_what_a_summary_lacks():
    cell = _cell("dsbm", [0.5, 0.6, 0.7])
    assert summary.validate(cell) == cell
    del cell["commit"]
    with pytest.raises(ValueError, match="lacks commit"):
        summary.validate(cell)
    other_seeds = _cell("dsbm", [0.5, 0.6, 0.7])
    other_seeds["scripted"] = {**other_seeds["scripted"], "seeds": [7, 8, 9]}
    with pytest.raises(ValueError, match="not on the learned policy's seeds"):
        summary.validate(other_seeds)
    with pytest.raises(ValueError, match="kind"):
        summary.validate({**_cell("dsbm", [0.5] * 3), "kind": "anecdote"})


def test_results_page_and_readme_block_from_summaries(tmp_path):
    cells = [_cell("maddpg", [0.1, 0.2, 0.3]), _cell("dsbm", [0.8, 0.9, 1.0])]
    page = docs.results_page(cells)
    # ranked as measured, with the paper's Table 5 beside the 12v4 rows
    assert page.index("| DSBM |") < page.index("| MADDPG |")
    assert "| 90.0 ± 24.8 |" in page  # [80, 90, 100]: sd 10, se 5.77, t(0.975, 2) = 4.303
    assert "| 94.23 |" in page and "| 50.30 |" in page
    assert page.count("| scripted controller |") == 1  # the same seeds: one reference row
    assert "DSBM (90.0) > MADDPG (20.0)" in page
    root = tmp_path
    (root / "docs").mkdir()
    (root / "README.md").write_text(f"intro\n{docs.GLANCE_BEGIN}\nold\n{docs.GLANCE_END}\nend\n")
    out = docs.pages(cells, root)
    readme = out[root / "README.md"]
    assert readme.startswith("intro\n") and readme.endswith("end\n") and "old" not in readme
    header = "| policy | 12v4, current off, shaped reward, budget small (3 seeds) |"
    assert header in readme and "| DSBM | 90.0 ± 24.8 |" in readme
    assert "| scripted controller | 90.0 ± 0.0 |" in readme
    # one column per condition; a policy absent from a condition shows "-"
    paper = _cell("maddpg", [0.1, 0.1, 0.1], reward="paper")
    glance = docs.glance_table([*cells, paper])
    assert "| 12v4, current off, paper reward, budget small (3 seeds) |" in glance
    assert "| DSBM | 90.0 ± 24.8 | - |" in glance and "| MADDPG | 20.0 ± 24.8 | 10.0 ± 0.0 |" \
        in glance
    assert "no summary of that cell is committed" in glance  # the dash is explained
    # a recipe measurement is named as one on the results page and left out of the glance
    recipe = {**_cell("dsbm", [0.1, 0.1, 0.1])}
    recipe["name"] += "_recipe-fast"
    assert "| DSBM (recipe fast) |" in docs.results_page([*cells, recipe])
    assert docs.glance_table([*cells, recipe]) == docs.glance_table(cells)
    assert "no summary of that cell" not in readme  # and only when one is shown
    # seed counts that differ within a condition go beside each entry, not in the header
    fewer = _cell("matd3", [0.5, 0.7], seeds=(0, 1))
    mixed = docs.glance_table([*cells, fewer])
    assert "| policy | 12v4, current off, shaped reward, budget small |" in mixed
    assert "| MATD3 | 60.0 ± 127.1 (2 seeds) |" in mixed and "90.0 ± 24.8 (3 seeds)" in mixed
    smoke = docs.results_page([_cell("dsbm", [0.0] * 3, budget="smoke")])
    assert "checks the pipeline only" in smoke


def test_learning_summaries_read_a_run_directory(tmp_path):
    """One cell per (lr, tau) of the sweep, each with its members' per-seed values."""
    cfg = budget("smoke", sweep=SweepConfig(seeds=2, lr=(1e-3, 3e-3)))
    (tmp_path / "config.json").write_text(json.dumps(cfg.to_dict()))
    np.savez(tmp_path / "metrics.npz", seed=np.array([0, 1, 0, 1]),
             lr=np.array([1e-3, 1e-3, 3e-3, 3e-3]), tau=np.full(4, 0.01))
    evaluation = {}
    for prefix, base in (("", 0.1), ("scripted_", 0.5), ("random_", 0.0)):
        evaluation[prefix + "accuracy"] = [base, base + 0.1, base + 0.2, base + 0.3]
        evaluation[prefix + "error"] = [1.0, 2.0, 3.0, 4.0]
        evaluation[prefix + "arrival"] = [float("nan"), 10.0, 11.0, 12.0]
    (tmp_path / "evaluation.json").write_text(json.dumps(evaluation))
    cells = summary.learning_summaries(tmp_path, label="abl")
    assert [c["name"] for c in cells] == [
        "learning_dsbm_4v2_current-off_shaped_smoke_abl_lr0.001_tau0.01",
        "learning_dsbm_4v2_current-off_shaped_smoke_abl_lr0.003_tau0.01"]
    first, second = cells
    assert first["seeds"] == [0, 1] and first["config"]["lr"] == 1e-3
    assert first["accuracy"] == pytest.approx([0.1, 0.2])
    assert second["accuracy"] == pytest.approx([0.3, 0.4])
    assert second["scripted"]["accuracy"] == pytest.approx([0.7, 0.8])
    assert first["arrival_step"][0] is None  # never arrived: null, not NaN
    assert first["commit"] is None  # no provenance.json: the fields are there, unknown
    assert (first["budget"], first["reward"]) == ("smoke", "shaped")
    path = summary.write(first, tmp_path / "summary")
    assert summary.load_all(tmp_path / "summary") == [json.loads(path.read_text())]


def test_budget_reward_and_config_coordinates():
    import dataclasses
    cfg = budget("small", algo="maddpg", precision_weight=0.0)
    assert budget_of(cfg) == "small" and reward_label(cfg.precision_weight) == "paper"
    assert summary.config_of(cfg, {"lr": 1e-3, "tau": 0.01}) == {
        "lr": 1e-3, "tau": 0.01, "precision_weight": 0.0}
    custom = dataclasses.replace(cfg, total_steps=1234)
    assert budget_of(custom) == "custom"
    tuned = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, batch_size=64))
    assert summary.config_of(tuned, {"lr": 1e-3, "tau": 0.01})["algo.batch_size"] == 64


def test_config_text_leaves_tau_out_only_for_on_policy_algorithms():
    config = {"lr": 3e-4, "tau": 0.01, "clip_eps": 0.2}
    assert cells.config_text(config, "mappo") == "lr 0.0003, clip_eps 0.2"
    assert cells.config_text(config, "maddpg") == "lr 0.0003, tau 0.01, clip_eps 0.2"


def _tuning(cell: dict) -> dict:
    """A tuning cell of two configurations for the tuned report ``cell``."""
    scores = [{"config": {"lr": lr}, "seeds": [100, 101], "accuracy": [acc, acc],
               "distance_error_m": [5.0, 5.0], "mean": acc, "interval": 0.0}
              for lr, acc in ((0.001, 0.1), (0.003, 0.2))]
    return {**{k: cell[k] for k in ("algo", "scenario", "current", "reward", "budget", "layout",
                                    "command", "commit", "machine", "date", "wall_seconds",
                                    "peak_rss_bytes")},
            "kind": "tuning", "name": f"tuning_{cell['algo']}", "config": {},
            "grid": [{"lr": 0.001}, {"lr": 0.003}], "scores": scores, "selected": {"lr": 0.003},
            "tuning_seeds": [100, 101], "report_seeds": [0, 1, 2]}


def test_comparison_ranks_tuned_reports_and_marks_the_selection():
    report = _tuned_4v2("maddpg", [0.2, 0.3, 0.4])
    other = _tuned_4v2("dsbm", [0.8, 0.9, 1.0])
    tunings = [_tuning(cell) for cell in (report, other)]
    # a 12v4 report retraining the 4v2 selection names the 4v2 tuning cell
    elsewhere = {**_cell("maddpg", [0.1, 0.1, 0.4], name="learning_maddpg_12v4_tuned",
                         scenario="12v4"), "tuning": "tuning_maddpg"}
    page = docs.comparison_page([summary.validate(c)
                                 for c in (report, other, elsewhere, *tunings)])
    assert "DSBM (90.0) > MADDPG (30.0)" in page
    assert page.count("| selected |") == 2 and "lr 0.003 | 20.0 ± 0.0 | selected" in page
    section = page[page.index("## 12v4"):]
    assert "as selected in 4v2, current off" in section and "MADDPG (20.0)" in section
    assert "| lr 0.003 |" in section and "tuning accuracy" not in section
    # DSBM is tuned but has no 12v4 report: named there as not run, and only there
    assert "Not run in this condition yet, so not ranked: DSBM (" in section
    assert page.count("Not run in this condition") == 1
    # the table's conditions without any report are named once, the two reported ones are not
    unrun = next(line for line in page.splitlines() if line.startswith("Conditions of"))
    assert unrun.count("reward, budget small") == len(summary.COMPARISON_CONDITIONS) - 2
    assert "4v2, current on, paper reward" in unrun and "current off, shaped" not in unrun
    with pytest.raises(ValueError, match="overlap"):
        summary.validate({**tunings[0], "report_seeds": [100]})


def test_what_the_rest_would_take_shows_while_runs_are_left_after_every_condition_has_one():
    """Every condition of the table has a protocol-2 report, but the plan's other runs (other
    algorithms, ablations, encoder rows) are left: no condition is named as missing, and the
    cost line counts every run but the one committed MADDPG tuning."""
    from jaxauv.study.protocols import CROSS_ABLATIONS

    tuning = {"kind": "tuning", "name": "tuning_maddpg_4v2_current-off_shaped_small_protocol-2",
              "algo": "maddpg", "scenario": "4v2", "current": False, "wall_seconds": 500.0,
              "protocol": 2}
    tuned = {"kind": "learning", "name": "learning_maddpg_4v2_current-off_shaped_small"
             "_protocol-2_tuned", "algo": "maddpg", "scenario": "4v2", "current": False,
             "wall_seconds": 300.0, "budget": "small", "reward": "shaped", "protocol": 2}
    reports = [{**tuned, "scenario": s, "current": c, "reward": r}
               for s, c, r in summary.COMPARISON_CONDITIONS]
    lines = comparison_page.unfinished_conditions([[(tuning, r) for r in reports]],
                                                  [tuned, tuning])
    assert not any(line.startswith("Conditions of") for line in lines)
    # per scenario: 7 algorithms x (two tunings, two retrainings with current), every ablation
    total = 2 * (4 * 7 + len(CROSS_ABLATIONS))
    rest = next(line for line in lines if line.startswith("What the rest"))
    assert f"at budget small would take: {total - 1} of its {total} runs" in rest
    # the same reports under an earlier protocol: nothing is estimated for it
    earlier = [{**r, "protocol": 1} for r in reports]
    assert comparison_page.unfinished_conditions([[(tuning, r) for r in earlier]],
                                                 [tuned, tuning]) == []


def test_ablations_are_labelled_paired_with_their_tuned_row_and_kept_off_the_glance():
    tuned = _tuned_4v2("maddpg", [0.6, 0.7, 0.8])
    ablation = _cell("maddpg", [0.3, 0.5, 0.5],
                     name="learning_maddpg_4v2_ablation-maddpg-critic-per-auv", scenario="4v2")
    assert cells.algo_label(ablation) == "MADDPG, one critic per AUV"
    assert cells.algo_label({**ablation, "name": "learning_dsbm_x_ablation-new"}) == "MADDPG, new"
    # seed by seed: -0.3, -0.2, -0.3 -> mean -26.7 points, t(0.975, 2) * s / sqrt(3)
    half = 4.302653 * np.std([-30.0, -20.0, -30.0], ddof=1) / np.sqrt(3)
    assert ranking.paired_change(ablation, tuned) == f"-26.7 ± {half:.1f}"
    assert ranking.paired_change(ablation, {**tuned, "seeds": [5, 6, 7]}) == "-"
    glance = docs.glance_table([summary.validate(c) for c in (tuned, ablation)])
    assert "MADDPG (tuned)" in glance and "one critic per AUV" not in glance
    # the gap column: each row minus MADDPG (tuned), seed by seed
    dsbm = _tuned_4v2("dsbm", [0.9, 0.9, 1.0])
    plain = _cell("dsbm", [0.6, 0.8, 0.8], name="learning_dsbm_4v2_ablation-dsbm-no-dsa-dsr",
                  scenario="4v2")
    page = docs.comparison_page([summary.validate(c) for c in
                                 (tuned, ablation, dsbm, plain, _tuning(tuned), _tuning(dsbm))])
    gap = 4.302653 * np.std([30.0, 20.0, 20.0], ddof=1) / np.sqrt(3)
    change = 4.302653 * np.std([-30.0, -10.0, -20.0], ddof=1) / np.sqrt(3)
    assert f"| DSBM (tuned) | 93.3 ± {gap:.1f} | - | 23.3 ± {gap:.1f} |" in page
    # without DSA and DSR: [0.6, 0.8, 0.8] minus DSBM's and minus MADDPG's
    assert f"| -20.0 ± {change:.1f} | 3.3 ± {gap:.1f} |" in page
    # the reading under the table: the lead 23.3 points; the ablation keeps 3.3 / 23.3 of it
    # and moves DSBM by -20.0 (its interval, +-24.8, includes 0); one critic per AUV moves
    # MADDPG by -26.7, 114% of the lead
    assert f"- DSBM (tuned) leads MADDPG (tuned) by 23.3 ± {gap:.1f} points." in page
    assert f"keeps 14% of that lead (3.3 ± {gap:.1f} points); its change to DSBM is -20.0 ± " \
        f"{change:.1f} points (the interval includes 0)." in page
    assert f"changes MADDPG by -26.7 ± {half:.1f} points, widening the gap by 114% of the lead" \
        in page
    level = [summary.validate(c) for c in (tuned, ablation, _tuning(tuned),
                                            _tuned_4v2("dsbm", [0.6, 0.8, 0.8]))]
    assert "DSBM does not lead MADDPG (tuned) here" in docs.comparison_page(
        [*level, _tuning(level[-1])])


def test_an_ablation_trained_by_another_learner_is_read_against_the_algorithm_it_changes(
        tmp_path):
    # MADDPG's configuration trained by DSBM's learner: its summary's algo is dsbm, but its
    # change and the reading are against MADDPG (tuned), the algorithm its name begins with
    maddpg = _tuned_4v2("maddpg", [0.6, 0.7, 0.8])
    dsbm = _tuned_4v2("dsbm", [0.9, 0.9, 1.0])
    mean_field = _cell("dsbm", [0.9, 0.8, 0.9], scenario="4v2",
                       name="learning_dsbm_4v2_ablation-maddpg-mean-field-critic")
    assert cells.ablation_base(mean_field) == "maddpg"
    assert cells.ablation_base(dsbm) == "dsbm"
    assert cells.algo_label(mean_field) == "MADDPG with DSBM's mean-field critic"
    page = docs.comparison_page([summary.validate(c) for c in
                                 (maddpg, dsbm, mean_field, _tuning(maddpg), _tuning(dsbm))])
    # seed by seed minus MADDPG's: +30, +10, +10 -> +16.7; DSBM's lead is 23.3, 16.7 / 23.3
    half = 4.302653 * np.std([30.0, 10.0, 10.0], ddof=1) / np.sqrt(3)
    assert "| MADDPG with DSBM's mean-field critic | 86.7 ± " in page
    assert f"| 16.7 ± {half:.1f} | 16.7 ± {half:.1f} |" in page
    assert f"changes MADDPG by +16.7 ± {half:.1f} points, closing the gap by 71% of the lead" \
        in page
    assert "its change to DSBM" not in page
    assert "(../results/summary/learning_dsbm_4v2_ablation-maddpg-mean-field-critic.json)" in page
    # the condition's figure of its ablations, named in the page, drawn beside the comparison's
    figure = "ablations_4v2_current-off_shaped_small.png"
    assert f"](figures/{figure})" in page
    drawn = comparison_page.comparison_figures([summary.validate(c) for c in
                                     (maddpg, dsbm, mean_field, _tuning(maddpg), _tuning(dsbm))],
                                    tmp_path)
    assert sorted(p.name for p in drawn) == sorted([figure, figure.replace("ablations",
                                                                           "comparison")])
    with Image.open(tmp_path / figure) as image:
        assert image.size[0] > image.size[1] > 100


def test_an_ablation_of_another_baseline_is_read_against_its_own_tuned_row():
    maddpg = _tuned_4v2("maddpg", [0.6, 0.7, 0.8])
    dsbm = _tuned_4v2("dsbm", [0.9, 0.9, 1.0])
    matd3 = _tuned_4v2("matd3", [0.1, 0.2, 0.1])
    encoder = _cell("matd3", [0.8, 0.8, 0.9], scenario="4v2",
                    name="learning_matd3_4v2_ablation-matd3-mean-field-encoder")
    assert cells.ablation_base(encoder) == "matd3"
    assert cells.algo_label(encoder) == "MATD3 with the mean-field encoder"
    page = docs.comparison_page([summary.validate(c) for c in (
        maddpg, dsbm, matd3, encoder, _tuning(maddpg), _tuning(dsbm), _tuning(matd3))])
    # seed by seed minus MATD3's: +70, +60, +80 -> +70.0
    half = 4.302653 * np.std([70.0, 60.0, 80.0], ddof=1) / np.sqrt(3)
    line = f"- MATD3 with the mean-field encoder changes MATD3 by +70.0 ± {half:.1f} points."
    assert line in page
    assert "| MATD3 (tuned) | 13.3 ± " in page
    # read whether or not DSBM leads MADDPG
    level = _tuned_4v2("dsbm", [0.6, 0.7, 0.8])
    page = docs.comparison_page([summary.validate(c) for c in (
        maddpg, level, matd3, encoder, _tuning(maddpg), _tuning(level), _tuning(matd3))])
    assert "DSBM does not lead MADDPG (tuned) here" in page and line in page


def test_reward_section_finds_each_optimum_and_the_precision_rule():
    rows = [{"hold_m": h, "reward": r, "seeds": [0, 1], "return": ret, "accuracy": [0.5, 0.5],
             "median_distance_m": [h, h]}
            for h, r, ret in ((70.0, "shaped", [-50.0, -70.0]), (80.0, "shaped", [-10.0, -30.0]),
                              (70.0, "paper", [-880.0, -900.0]), (80.0, "paper", [-900.0, -900.0]))]
    cell = {"kind": "reward", "name": "reward_test", "command": "x", "commit": "abc",
            "machine": {}, "date": "2000-01-01", "wall_seconds": 1.0, "peak_rss_bytes": 1,
            "scenario": "4v2", "current": False, "episodes": 2, "episode_length": 600,
            "best_track_distance_m": 80.0,
            "rewards": {"shaped": {"precision_weight": 5.0, "reshape_weight": 1.0},
                        "paper": {"precision_weight": 0.0, "reshape_weight": 1.0}}, "rows": rows}
    text = "\n".join(comparison_page.reward_section(summary.validate(cell), ""))
    assert "80 m under the shaped reward, 70 m under the paper reward" in text
    # paired differences 70 m - 80 m: shaped [-40, -40]; paper [20, 0]: mean 10, standard
    # error 10, t(0.975, 1) = 12.706 -> 10.0 ± 127.1
    assert "| 70 | -40.0 ± 0.0 | 10.0 ± 127.1 |" in text
    # |R_paper(80 m)| / (T / 2) = 900 / 300 = 3.00, rounded down to the 1-2-5 series: 2
    assert "= 3.00, rounded down" in text and ": 2 (the budgets" in text
    # margins: shaped (-20 - -60) / 20 = 200%; paper (-890 - -900) / 890 = 1.1%
    assert "by 200.0% under the shaped reward (70 m), 1.1% under the paper reward (80 m)" in text


def test_ranking_marks_only_the_differences_beyond_the_interval():
    top = _cell("maac", [0.90, 0.92, 0.88, 0.90])  # seeds of four
    below = _cell("dsbm", [0.895, 0.915, 0.875, 0.895])  # 0.5 points below on every seed
    noisy = _cell("mappo", [0.50, 0.90, 0.10, 0.60])
    # paired differences: top - below is 0.5 on every seed (zero width: a lead); below - noisy
    # is 37.0 ± 50.0 points by hand (t = 3.18, sd = 31.4 over 4 seeds): within the interval
    for cell in (top, below, noisy):
        cell["seeds"] = [0, 1, 2, 3]
    label = cells.algo_label
    assert ranking.ranking([noisy, below, top], label) == "MAAC (90.0) > DSBM (89.5) ≈ MAPPO (52.5)"
    assert ranking.clear_leads([noisy, below, top], label) == "MAAC leads DSBM"
    # on other seeds the two intervals are compared: 90.0 ± 2.6 against 52.5 ± 52.6 overlap
    assert not ranking.leads(top, {**noisy, "seeds": [4, 5, 6, 7]})
    far = {**_cell("masac", [0.10, 0.12, 0.08, 0.10]), "seeds": [4, 5, 6, 7]}
    assert ranking.leads(top, far) and not ranking.leads(far, top)


def test_comparison_notebook_reads_the_committed_summaries(tmp_path):
    """``notebooks/03_comparison.ipynb`` runs on the committed summaries; its paired difference
    of DSBM and MADDPG in the first condition is the one computed here from the raw JSON."""
    from notebook_runner import ROOT, execute, outputs
    from scipy import stats

    book = execute("03_comparison.ipynb", tmp_path)
    assert not outputs(book, "error")
    text = "".join(o.get("text", "") for o in outputs(book, "stream"))
    assert "4v2, current off, shaped reward, budget small: 7 tuned algorithms" in text
    shown = [o for o in outputs(book, "display_data")]
    assert sum("image/png" in o.data for o in shown) == 2
    markdown = "".join(o.data.get("text/markdown", "") for o in shown)
    rows = {}
    for algo in ("dsbm", "maddpg"):
        path = ROOT / "results" / "summary" / f"learning_{algo}_4v2_current-off_shaped_small_tuned.json"
        rows[algo] = json.loads(path.read_text())
    assert rows["dsbm"]["seeds"] == rows["maddpg"]["seeds"]
    diff = 100 * (np.array(rows["dsbm"]["accuracy"]) - np.array(rows["maddpg"]["accuracy"]))
    half = stats.t.ppf(0.975, diff.size - 1) * diff.std(ddof=1) / np.sqrt(diff.size)
    assert f"{diff.mean():+.1f} ± {half:.1f}" in markdown


def test_budget_table_is_the_budgets():
    table = docs.budget_table()
    # fast: 16 environments x 4,000 steps; 4,000 / 2 = 2,000 updates of batch 128, and the
    # buffer's warm-up of 2,000 transitions (125 vectorised steps: 62 update slots) runs none
    assert "| `fast` | 64,000 | 106 of 600 decisions | 2,000 of batch 128 (1,938 after the " \
           "warm-up) |" in table
    # the paper: Table 2's 5000 episodes of 600 decisions
    assert "| `paper` | 3,000,000 | 5,000 of 600 decisions |" in table
    assert [line.split(" | ")[0] for line in table.splitlines()[2:]] == \
        ["| `smoke`", "| `fast`", "| `small`", "| `paper`"]


def test_a_smoke_cell_is_never_written_among_the_committed_summaries(tmp_path):
    smoke = _cell("dsbm", [0.0] * 3, budget="smoke")
    with pytest.raises(ValueError, match="smoke-budget cell"):
        summary.write(smoke, summary.COMMITTED_DIR)
    assert not (summary.COMMITTED_DIR / f"{smoke['name']}.json").exists()
    assert summary.write(smoke, tmp_path).exists()  # anywhere else it is written



def test_the_learning_rate_help_names_every_algorithms_default():
    """The --lr help states the defaults that jaxauv.config.algo_config gives."""
    import ast
    import inspect

    from jaxauv import cli
    from jaxauv.config import ALGORITHMS, algo_config

    source = inspect.getsource(cli.RunOptions)
    fields = ast.parse(source).body[0].body
    helps = {f.target.id: fields[i + 1].value.value for i, f in enumerate(fields[:-1])
             if isinstance(f, ast.AnnAssign) and isinstance(fields[i + 1], ast.Expr)}
    for algo in ALGORITHMS:
        lr = algo_config(algo).lr
        assert f"{lr:.0e}".replace("e-0", "e-") in helps["lr"], (algo, lr)


def test_cells_of_a_later_tuning_protocol_get_their_own_section_and_ranking():
    first = [_tuned_4v2("maddpg", [0.2, 0.3, 0.4]), _tuned_4v2("dsbm", [0.8, 0.9, 1.0])]
    second = {**_tuned_4v2("maddpg", [0.6, 0.7, 0.8]), "protocol": 2,
              "name": "learning_maddpg_4v2_protocol-2_tuned", "tuning": "tuning_maddpg_p2"}
    tunings = [_tuning(c) for c in first] + [
        {**_tuning(second), "name": "tuning_maddpg_p2", "protocol": 2,
         "tuning_seeds": [100, 101, 102, 103], "selected": {"lr": 0.001}}]
    page = docs.comparison_page([summary.validate(c) for c in (*first, second, *tunings)])
    later = page[page.index("## 4v2, current off, shaped reward, budget small, tuning protocol 2"):]
    earlier = page[page.index("## 4v2, current off, shaped reward, budget small\n"):
                   page.index("## 4v2, current off, shaped reward, budget small, tuning protocol 2")]
    # each protocol ranks its own cells: MADDPG's 70.0 is never set against DSBM's 90.0
    assert "DSBM (90.0) > MADDPG (30.0)" in earlier and "70.0" not in earlier
    assert "MADDPG (70.0)" in later and "DSBM (90.0)" not in later
    assert "Not run in this condition yet, so not ranked: DSBM (" in later
    # a report that does not name its tuning pairs with the tuning of its own protocol: the
    # earlier section shows protocol 1's selection and seeds, not protocol 2's
    assert "selected on tuning seeds [100, 101]" in earlier and "102" not in earlier
    assert "| MADDPG | 30.0" in earlier and "| lr 0.003 |" in earlier
    assert "lr 0.001 |" not in earlier.split("Tuning:")[0]
    assert "## Tuning protocols" in page and "4 tuning seeds" in page
    # the README's glance gives each protocol its own, named column
    header = docs.glance_table([summary.validate(c) for c in (*first, second)]).splitlines()[0]
    assert header.count("4v2, current off, shaped reward, budget small (") == 1
    assert header.count("4v2, current off, shaped reward, budget small, tuning protocol 2 (") == 1

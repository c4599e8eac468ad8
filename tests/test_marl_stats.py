"""The export loads into marl-eval unchanged, and the statistics rliable computes from it match
brute-force computations on the same seeds."""

import itertools
import json

import numpy as np
import pytest

# `make install` adds marl-eval (--no-deps, see pyproject.toml's stats extra)
from marl_eval.utils.data_processing_utils import (
    create_matrices_for_rliable,
    data_process_pipeline,
)

from jaxauv.study import community_page, export, marl_stats

SEEDS = list(range(8))
#: few replications: the point estimates do not depend on them
FEW = {"iqm": 40, "improvement": 20, "profile": 20, "curve": 10}


def _cell(algo, accuracy, suffix="_tuned", points=3):
    rng = np.random.default_rng(len(algo))
    curve = {"transitions": [1000 * (i + 1) for i in range(points)],
             "seconds": [2.0 * (i + 1) for i in range(points)],
             **{name: [[float(a * (i + 1) / points) for i in range(points)] for a in accuracy]
                for name in ("accuracy", "hold_accuracy", "distance_error_m")},
             "arrival_step": [[None] + [300.0] * (points - 1) for _ in accuracy]}
    return {"kind": "learning", "name": f"learning_{algo}_4v2_current-off_shaped_small{suffix}",
            "algo": algo, "scenario": "4v2", "current": False, "reward": "shaped",
            "budget": "small", "seeds": SEEDS, "accuracy": list(accuracy),
            "hold_accuracy": [min(1.0, a + 0.05) for a in accuracy],
            "distance_error_m": list(rng.uniform(5, 20, len(accuracy))),
            "arrival_step": [290.0] * len(accuracy), "curve": curve}


ACCURACY = {"dsbm": [0.9, 0.85, 0.88, 0.2, 0.91, 0.87, 0.86, 0.89],
            "maddpg": [0.5, 0.9, 0.1, 0.6, 0.7, 0.65, 0.3, 0.88],
            "mappo": [0.85, 0.85, 0.2, 0.95, 0.3, 0.86, 0.4, 0.5]}


@pytest.fixture(scope="module")
def cells():
    found = [_cell(algo, values) for algo, values in ACCURACY.items()]
    # a mean-field-encoder row belongs to the table; another ablation does not
    found.append(_cell("maddpg", ACCURACY["maddpg"][::-1],
                       "_ablation-maddpg-mean-field-encoder"))
    found.append(_cell("maddpg", ACCURACY["maddpg"], "_ablation-maddpg-dsr"))
    return found


def test_the_export_reads_back_through_marl_evals_own_pipeline(cells, tmp_path):
    path = export.write(cells, tmp_path / "comparison.json")
    raw = json.loads(path.read_text())
    assert list(raw) == ["jaxauv"] and list(raw["jaxauv"]) == ["4v2_current-off_shaped_small"]
    processed = data_process_pipeline(raw, metrics_to_normalize=[])
    assert processed["extra"]["algorithm_list"] == sorted(
        ["dsbm", "maddpg", "mappo", "maddpg-mean-field-encoder"])
    assert processed["extra"]["number_of_runs"] == 8
    assert processed["extra"]["number_of_steps"] == 3
    final, curves = create_matrices_for_rliable(processed, "jaxauv", [])
    for algo, values in ACCURACY.items():
        np.testing.assert_allclose(final["mean_accuracy"][algo][:, 0], values, rtol=1e-6)
        # the curve's last point: the accuracy scaled by 3 / 3
        np.testing.assert_allclose(curves["mean_accuracy"][algo][:, 0, -1], values, rtol=1e-6)
    # the arrival step misses a value at the first point: left out of the task
    assert "mean_arrival_step" not in final and "mean_hold_accuracy" in final


def test_a_task_of_cells_without_curves_gets_one_step_at_its_last_transition(cells):
    bare = [{k: v for k, v in c.items() if k != "curve"} for c in cells[:2]]
    runs = export.export(bare)["jaxauv"]["4v2_current-off_shaped_small"]["dsbm"]
    assert list(runs["seed_0"]) == ["step_0", "absolute_metrics"]
    assert runs["seed_3"]["step_0"]["accuracy"] == [0.2]
    assert runs["seed_3"]["step_0"]["arrival_step"] == [290.0]


def test_iqm_improvement_and_profiles_match_brute_force(cells):
    stats = marl_stats.statistics(cells, reps=FEW)
    found = stats["tasks"]["4v2_current-off_shaped_small"]
    for algo, values in ACCURACY.items():
        middle = np.sort(values)[2:6]  # 8 seeds: the IQM drops 2 from each end
        estimate, low, high = found["iqm"][algo]
        assert estimate == pytest.approx(middle.mean(), rel=1e-6)
        assert low <= estimate <= high
    for x, y in itertools.permutations(ACCURACY, 2):
        wins = sum((a > b) + 0.5 * (a == b) for a in ACCURACY[x] for b in ACCURACY[y])
        assert community_page.improvement_of(found, x, y)[0] == pytest.approx(wins / 64)
    taus = np.asarray(found["profile"]["taus"])
    above = (np.asarray(ACCURACY["mappo"])[:, None] > taus[None]).mean(axis=0)
    np.testing.assert_allclose(found["profile"]["mappo"]["fraction"], above)
    curve = found["curves"]["dsbm"]
    assert curve["transitions"] == [1000, 2000, 3000]
    assert curve["iqm"][-1] == pytest.approx(np.sort(ACCURACY["dsbm"])[2:6].mean(), rel=1e-6)


def test_only_tasks_whose_cells_are_unchanged_are_shown(cells):
    stats = {"tasks": marl_stats.statistics(cells, reps=FEW)["tasks"]}
    assert list(marl_stats.current_tasks(stats, cells)) == ["4v2_current-off_shaped_small"]
    changed = [dict(c) for c in cells]
    changed[0]["accuracy"] = [0.5] * 8
    assert marl_stats.current_tasks(stats, changed) == {}
    lines = community_page.community_section(changed[0], {})
    assert "`make export` computes them" in "\n".join(lines)


def test_the_bootstraps_repeat_exactly_and_leave_numpys_global_generator_as_it_was(cells):
    np.random.seed(123)
    expected_next = np.random.random()
    np.random.seed(123)
    first = marl_stats.statistics(cells, reps=FEW)
    assert np.random.random() == expected_next  # the global state was given back
    np.random.seed(7)  # a different global state before the second run
    again = marl_stats.statistics(cells, reps=FEW)
    assert again == first
    task = first["tasks"]["4v2_current-off_shaped_small"]
    low, high = task["iqm"]["maddpg"][1:]
    assert low < high  # the interval is a bootstrap's, not a point


def test_an_interval_does_not_depend_on_the_other_rows_of_its_task(cells):
    # dsbm sorts first: without it, every other row's draws would come first in a shared stream
    without = [c for c in cells if c["algo"] != "dsbm"]
    full = marl_stats.statistics(cells, reps=FEW)["tasks"]["4v2_current-off_shaped_small"]
    fewer = marl_stats.statistics(without, reps=FEW)["tasks"]["4v2_current-off_shaped_small"]
    assert set(fewer["iqm"]) == set(full["iqm"]) - {"dsbm"}
    for name, interval in fewer["iqm"].items():
        assert interval == full["iqm"][name]
    for pair, interval in fewer["improvement"].items():
        assert interval == full["improvement"][pair]

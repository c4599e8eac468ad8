"""Learning curves and the time to accuracy: small synthetic curves with answers worked out by
hand, the hold accuracy on hand-made episodes, and the trainer's curve against its own final
evaluation (the same episodes)."""

import math

import numpy as np
import pytest

from jaxauv.config import budget, budget_of
from jaxauv.evaluation import curves, metrics


def test_first_reached_needs_the_next_point_too():
    # threshold 0.5: index 1 reaches it but index 2 falls back; index 3 and 4 both reach it
    values = np.array([[0.1, 0.6, 0.4, 0.7, 0.8],
                       [0.9, 0.9, 0.1, 0.1, 0.1],   # reached at once, held once
                       [0.1, 0.2, 0.3, 0.4, 0.9],   # only the last point: never confirmed
                       [0.5, np.nan, 0.5, 0.5, 0.1]])  # NaN does not count as reached
    got = metrics.first_reached(values, 0.5)
    np.testing.assert_array_equal(got[:2], [3.0, 0.0])
    assert math.isnan(got[2])
    assert got[3] == 2.0
    # per-seed thresholds, and a stricter confirmation of two further points
    np.testing.assert_array_equal(metrics.first_reached(values[:2], np.array([0.65, 0.95])),
                                  [3.0, np.nan])
    assert math.isnan(metrics.first_reached(values[0], 0.5, confirm=2))
    assert metrics.first_reached(np.array([0.6, 0.6, 0.6]), 0.5, confirm=2) == 0.0
    # a single curve gives a scalar
    assert metrics.first_reached(np.array([0.0, 1.0, 1.0]), 1.0) == 1.0


def test_time_to_accuracy_reads_the_abscissae_at_the_first_held_point():
    accuracy = np.array([[0.10, 0.80, 0.90, 0.92],
                         [0.10, 0.20, 0.30, 0.40],
                         [0.90, 0.95, 0.95, 0.95]])
    reference = np.array([0.90, 0.90, 0.0])  # 95%: 0.855; the last member's level is 0
    transitions = np.array([100, 200, 300, 400])
    seconds = np.array([1.5, 3.0, 4.5, 6.0])
    got = curves.time_to_accuracy(accuracy, reference, transitions, seconds)
    np.testing.assert_allclose(got["threshold"], [0.855, 0.855, 0.0])
    assert got["point"][0] == 2 and got["transitions"][0] == 300 and got["seconds"][0] == 4.5
    assert np.isnan(got["transitions"][1]) and np.isnan(got["seconds"][1])
    assert np.isnan(got["point"][2])  # a reference of 0 measures nothing: undefined


def test_updates_done_counts_the_gated_and_the_on_policy_updates():
    cfg = budget("small", algo="dsbm")  # 16 envs x 2 steps = 32 transitions per iteration
    # min_buffer 2000: the first update is at iteration ceil(2000 / 32) = 63
    assert curves.updates_done(cfg, 62) == 0
    assert curves.updates_done(cfg, 63) == 1
    assert curves.updates_done(cfg, 3000) == 3000 - 62
    mappo = budget("small", algo="mappo")  # 10 epochs x 2 minibatches per rollout
    assert curves.updates_done(mappo, 7) == 7 * 10 * 2


def test_steady_state_hold_accuracy_leaves_out_the_approach():
    # one episode, 10 steps, 2 AUVs: AUV 0 arrives (<= 100 m) at step 4, AUV 1 at step 2
    d0 = [300, 250, 200, 150, 100, 80, 80, 84, 90, 76]
    d1 = [200, 150, 99, 80, 80, 80, 80, 80, 80, 80]
    distance = np.array([d0, d1], float).T[None]  # [1, 10, 2]
    alive = np.ones_like(distance, bool)
    scores = metrics.steady_state(distance, alive)
    # hold: AUV 0's steps 4..9 (100 no, 80, 80, 84, 90 no, 76): 4 of 6; AUV 1's steps 2..9
    # (99 no, then 80 seven times): 7 of 8
    assert scores["hold_accuracy"] == pytest.approx(11 / 14)
    # the window (steps 5..9): AUV 0 4 of 5, AUV 1 5 of 5
    assert scores["accuracy"] == pytest.approx(9 / 10)
    assert scores["arrival"] == pytest.approx(3.0)
    # a dead AUV's steps drop out: AUV 0 keeps steps 4..6 (100 no, 80, 80): 2 of 3
    alive[0, 7:, 0] = False
    assert metrics.steady_state(distance, alive)["hold_accuracy"] == pytest.approx(9 / 11)


def test_curve_round_trips_through_its_file(tmp_path):
    cfg = budget("smoke", algo="dsbm")  # 20 iterations in 2 chunks of 10
    curve = curves.Curve.empty(cfg, members=2)
    np.testing.assert_array_equal(curve.transitions, [10 * 5 * 4, 20 * 5 * 4])
    curve.record(0, {"accuracy": np.array([0.1, 0.2]), "hold_accuracy": np.array([0.5, np.nan]),
                     "arrival": np.array([12.0, np.nan]), "error": np.array([3.0, 4.0])},
                 seconds=1.25, eval_seconds=0.5)
    curve.scripted = {name: np.array([0.9, 0.8]) for name in curves.SCORES}
    back = curves.Curve.read(curve.write(tmp_path).parent)
    np.testing.assert_array_equal(back.transitions, curve.transitions)
    np.testing.assert_array_equal(back.updates, curve.updates)
    for name in curves.SCORES:
        np.testing.assert_array_equal(back.scores[name], curve.scores[name])
    assert back.seconds[0] == 1.25 and math.isnan(back.seconds[1])
    assert curves.Curve.read(tmp_path / "missing") is None


def test_trainer_curve_is_the_final_evaluations_first_episodes(trained):
    """The last curve point plays the first ``curve_envs`` episodes of the final evaluation's
    keys with the same (trained) policy: the scores must agree with the final evaluation
    restricted to those episodes, and the scripted level must be that evaluation's."""
    import jax

    from jaxauv import training
    from jaxauv.evaluation.metrics import evaluation_key

    run_dir, results = trained("dsbm")
    cfg = results.config
    curve = curves.Curve.read(run_dir)
    assert curve is not None and curve.episodes == cfg.curve_envs
    assert np.isfinite(curve.seconds).all() and (np.diff(curve.seconds) > 0).all()
    fns = training.compiled_sweep(cfg)
    keys = np.stack([np.asarray(evaluation_key(int(s))) for s in results.members.seed])
    full = jax.device_get(fns.evaluate(results.carry, keys, np.zeros(len(keys), np.int32)))
    part = jax.device_get(fns.curve(results.carry, keys))
    e = cfg.curve_envs
    np.testing.assert_allclose(part["distance"], full["distance"][:, :e], rtol=1e-6)
    last = curves.score_episodes(full["distance"][:, :e], full["alive"][:, :e], 80.0)
    np.testing.assert_allclose(curve.scores["error"][:, -1], last["error"], rtol=1e-5)


def test_summaries_carry_hold_accuracy_and_the_curve(trained):
    from jaxauv.study import summary

    run_dir, results = trained("dsbm")
    (cell,) = summary.learning_summaries(run_dir)
    seeds = len(cell["seeds"])
    assert len(cell["hold_accuracy"]) == seeds and len(cell["scripted"]["hold_accuracy"]) == seeds
    curve = cell["curve"]
    assert len(curve["accuracy"]) == seeds
    assert all(len(row) == results.config.chunks for row in curve["accuracy"])
    assert curve["transitions"][-1] == results.config.total_steps * results.config.num_envs
    ttacc = summary.time_to_accuracy_summary(cell, summary.recipe_of(results.config))
    assert ttacc["kind"] == "time_to_accuracy" and ttacc["name"].startswith("time_to_accuracy_")
    # the smoke budget's episodes end before any AUV arrives: the scripted level is 0, so the
    # time to accuracy is undefined for every seed, never "reached at once"
    assert ttacc["transitions"] == [None] * seeds
    assert ttacc["recipe"]["updates"] == curve["updates"][-1]


def _synthetic_cell(name: str, seconds: list, transitions: list) -> dict:
    common = {"kind": "time_to_accuracy", "name": name, "command": "cmd", "commit": "0" * 40,
              "machine": {}, "date": "d", "wall_seconds": 1.0, "peak_rss_bytes": 1,
              "algo": "dsbm", "scenario": "4v2", "current": False, "reward": "shaped",
              "budget": "custom", "layout": {"best_auv": "measured"}, "config": {}}
    curve = {"transitions": [100, 200], "seconds": [5.0, 30.0], "updates": [1, 2],
             "accuracy": [[0.5, 0.9], [0.9, 0.95]], "scripted_accuracy": [0.9, 0.9]}
    return {**common, "seeds": [0, 1], "fraction": 0.95, "threshold": [0.855, 0.855],
            "transitions": transitions, "seconds": seconds, "final_accuracy": [0.9, 0.95],
            "final_hold_accuracy": [0.99, 1.0], "scripted_accuracy": [0.9, 0.9],
            "curve": curve,
            "recipe": {"num_envs": 16, "total_steps": 100, "transitions": 200_000,
                       "updates": 2_000, "update_to_data": 2.0}}


def test_time_page_rows_and_order_from_hand_made_cells(tmp_path):
    from jaxauv.study import summary, time_page

    slow = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-slow",
                           [10.0, 20.0], [100_000.0, 200_000.0])
    never = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-never",
                            [None, None], [None, None])
    fast = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-fast",
                           [4.0, None], [50_000.0, None])
    cells = [summary.validate(c) for c in (never, slow, fast)]
    text = time_page.page(cells)
    rows = [line for line in text.splitlines() if line.startswith("| DSBM")]
    # more members reaching it ranks first, then fewer seconds: slow (2 of 2), fast, never
    assert [r.split(" | ")[0] for r in rows] == ["| DSBM, slow", "| DSBM, fast", "| DSBM, never"]
    # seconds to it for "slow": mean 15, 95% t half-width 12.706 * 7.071 / sqrt(2) = 63.5;
    # transitions (thousands) 150 +- 635
    assert "| 2 of 2 | 150 ± 635 | 15 ± 64 |" in rows[0]
    assert "| 1 of 2 | 50 (1 value) | 4 (1 value) |" in rows[1]
    assert "| 0 of 2 | n/a | n/a |" in rows[2]
    assert text.count("### Measured in one call: `cmd`") == 1  # one call: one table
    (path,) = time_page.figures(cells, tmp_path)
    assert path.stat().st_size > 10_000


@pytest.mark.parametrize("algo", ["dsbm", "mappo"])
def test_the_budget_recipes_are_the_budgets(algo):
    from jaxauv.study import recipes

    for name in ("fast", "small"):
        made, named = recipes.config(name, algo, "4v2", False, 8), budget(name, algo=algo)
        for field in ("num_envs", "total_steps", "update_every", "episode_length"):
            assert getattr(made, field) == getattr(named, field), (name, field)
        assert made.algo.batch_size == named.algo.batch_size
        assert budget_of(made) == name
    # fast: 2,000 updates of batch 128 (MAPPO: 40 rollouts of 100 steps of 16 envs)
    fast = budget("fast", algo=algo)
    if algo == "mappo":
        assert fast.num_iterations == 40 and fast.update_every * fast.num_envs == 1600
    else:
        assert curves.updates_done(fast, fast.num_iterations) == 2000 - 62
        assert fast.algo.batch_size == 128


def test_peers_stand_beside_the_best_jaxauv_cell_with_the_ratio_by_hand(tmp_path):
    from jaxauv.study import summary, time_page

    def peer(algo: str, seconds: list, transitions: list) -> dict:
        cell = _synthetic_cell(f"time_to_accuracy_{algo}_4v2_current-off_shaped_custom_peer",
                               seconds, transitions)
        return {**cell, "algo": algo, "date": "p"}

    best = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-fast",
                           [10.0, 20.0], [100_000.0, 200_000.0])
    # half the members reach it, sooner than "best" on average: the best is this one
    quick = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-quick",
                            [5.0, None], [300_000.0, None])
    worse = _synthetic_cell("time_to_accuracy_dsbm_4v2_current-off_shaped_custom_recipe-slow",
                            [50.0, 60.0], [300_000.0, 400_000.0])
    none = _synthetic_cell("time_to_accuracy_maac_4v2_current-off_shaped_custom_recipe-none",
                           [None, None], [None, None])
    reaching = peer("jaxmarl_ippo", [60.0, 30.0], [900_000.0, 500_000.0])
    never = peer("jaxmarl_pqn_vdn", [None, None], [None, None])
    cells = [summary.validate(c) for c in (worse, quick, never, best, none, reaching)]
    text = time_page.page(cells)
    section = text.split("### JaxMARL's baselines beside jaxauv's best")[1]
    rows = [line for line in section.splitlines() if line.startswith("| ")][1:]  # no header
    assert [r.split(" | ")[0] for r in rows] == ["| DSBM, quick",
                                                 "| JaxMARL IPPO (ippo_ff_mpe.py)",
                                                 "| JaxMARL PQN-VDN (pqn_vdn_ff.py)"]
    # IPPO's mean 45 s against DSBM quick's 5 s: 9.0x; PQN never reaches it, and its
    # longest run is the curve's last point (30 s, 200 transitions = 0k)
    assert "9.0x the seconds of jaxauv's best" in rows[1]
    assert "never reaches it within its longest run (30 s, 0k transitions)" in rows[2]
    paths = time_page.figures(cells, tmp_path)
    assert [p.name for p in paths][-1] == "time_to_accuracy_4v2_current-off_shaped_peers.png"
    # without a peer, no such section or figure
    # where no cell reaches it on half its members, the one where most do
    assert time_page.best_cell([summary.validate(none)])["name"] == none["name"]
    alone = [summary.validate(c) for c in (best, worse)]
    assert "beside jaxauv's best" not in time_page.page(alone)
    assert all("peers" not in p.name for p in time_page.figures(alone, tmp_path / "alone"))

"""Evaluation metrics on constructed trajectories with known answers, and one jitted recording."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import jaxauv
from jaxauv.algos.common import Algorithm
from jaxauv.env.dynamics import NUM_ACTIONS, STAY
from jaxauv.evaluation import evaluate as ev
from jaxauv.evaluation import metrics
from jaxauv.evaluation.rollout import scripted_policy


def consistency(actions, assignment, alive=None, num_targets=2, size=None):
    actions = np.asarray(actions)[None]  # one step
    alive = np.ones_like(actions, bool) if alive is None else np.asarray(alive)[None]
    return ev.formation_consistency(actions, np.asarray(assignment)[None], alive, num_targets,
                                    size)


# ------------------------------------------------------------------------------ consistency
@pytest.mark.parametrize("actions, expected", [
    ([4, 4, 4], "all_alike"), ([0, 3, 5], "all_different"), ([2, 6, 2], "partly_alike")])
def test_consistency_of_three(actions, expected):
    # AUVs 0-2 form formation 1; AUV 3 alone in formation 0 (excluded: size 1)
    out = consistency(actions + [1], [1, 1, 1, 0])
    assert out["formation_steps"] == 1
    assert out[expected] == 1.0
    assert sum(out[k] for k in ("all_alike", "partly_alike", "all_different")) == 1.0


def test_consistency_generalises_to_four():
    actions = np.asarray([[1, 1, 2, 3], [5, 5, 5, 5], [0, 1, 2, 3], [1, 1, 2, 2]])
    assignment = np.zeros_like(actions)
    out = ev.formation_consistency(actions, assignment, np.ones_like(actions, bool), 1)
    assert out["formation_steps"] == 4
    assert out["all_alike"] == 0.25 and out["all_different"] == 0.25
    assert out["partly_alike"] == 0.5
    # largest same-action groups: 2, 4, 1, 2
    np.testing.assert_allclose(out["largest_group"], [0, 0.25, 0.5, 0, 0.25])


def test_consistency_excludes_singletons_and_dead():
    # formation 0: AUVs 0, 1 (AUV 1 dead -> singleton, excluded); formation 1: AUVs 2, 3 alike
    out = consistency([0, 0, 3, 3], [0, 0, 1, 1], alive=[True, False, True, True])
    assert out["formation_steps"] == 1 and out["all_alike"] == 1.0
    only_singletons = consistency([0, 1], [0, 1])
    assert only_singletons["formation_steps"] == 0 and np.isnan(only_singletons["all_alike"])
    # the size filter keeps formations of exactly three live members
    three = consistency([0, 0, 0, 1, 2], [0, 0, 0, 1, 1], num_targets=2, size=3)
    assert three["formation_steps"] == 1 and three["all_alike"] == 1.0
    with pytest.raises(ValueError, match="size"):
        consistency([0, 0], [0, 0], size=1)


# ------------------------------------------------------------------------------ accuracy
def test_tracking_accuracy_boundary_inclusive():
    tol_m = metrics.TRACKING_TOLERANCE * 1000.0
    assert tol_m == 5.0
    d = np.asarray([80.0 + tol_m, 80.0 - tol_m, 80.0 + tol_m + 1e-3, 80.0 - tol_m - 1e-3],
                   np.float32)
    assert metrics.tracking_accuracy(d[:2]) == 1.0
    assert metrics.tracking_accuracy(d[2:]) == 0.0
    assert metrics.tracking_accuracy(d) == 0.5
    assert metrics.tracking_accuracy(d, tolerance=0.01) == 1.0  # 10 m
    assert metrics.tracking_accuracy(d, mask=np.asarray([True, False, True, False])) == 0.5


# ------------------------------------------------------------------------------ aggregates
def test_interquartile_mean_known():
    x = np.asarray([1000.0, 1, 2, 3, 4, 5, 6, -100])  # sorted: -100 1 2 3 4 5 6 1000
    assert metrics.interquartile_mean(x) == 3.5
    assert metrics.interquartile_mean(np.arange(1.0, 9.0)) == 4.5
    rng = np.random.default_rng(1)
    y = rng.normal(size=(3, 11))
    np.testing.assert_allclose(metrics.interquartile_mean(y, axis=1), stats.trim_mean(y, 0.25, axis=1))
    np.testing.assert_allclose(metrics.interquartile_mean(y), stats.trim_mean(y.ravel(), 0.25))


def test_t_interval_against_the_t_table_and_undefined_for_one_value():
    from jaxauv.evaluation.metrics import format_interval, t_interval

    # {1, 2, 3}: mean 2, sample std 1, t(0.975, 2 dof) = 4.303 from the t table
    mean, half = t_interval(np.array([1.0, 2.0, 3.0]))
    assert mean == 2.0 and half == pytest.approx(4.303 / np.sqrt(3), rel=1e-4)
    mean, half = t_interval(np.array([564.0]))
    assert mean == 564.0 and np.isnan(half)  # one seed has no interval, not a zero-width one
    assert format_interval(np.array([564.0]), ".1f") == "564.0 (1 value)"
    assert format_interval(np.array([1.0, 2.0, 3.0]), ".1f") == "2.0 ± 2.5"


def test_bootstrap_ci_contains_mean_and_shrinks():
    rng = np.random.default_rng(0)
    many = rng.normal(5.0, 2.0, size=400)
    few_ci = metrics.stratified_bootstrap_ci(many[:8], "mean", seed=3)
    many_ci = metrics.stratified_bootstrap_ci(many, "mean", seed=3)
    for ci, data in ((few_ci, many[:8]), (many_ci, many)):
        assert ci["low"] <= data.mean() <= ci["high"]
        assert ci["point"] == pytest.approx(data.mean())
    assert many_ci["high"] - many_ci["low"] < 0.5 * (few_ci["high"] - few_ci["low"])
    assert metrics.stratified_bootstrap_ci(many[:8], "mean", seed=3) == few_ci  # seeded
    # tasks: a mapping with different run counts, pooled IQM point
    tasks = {"4v2": many[:10], "12v4": many[10:16] + 10.0}
    agg = metrics.aggregate(tasks, reps=500, seed=0)
    pooled = np.concatenate([tasks["4v2"], tasks["12v4"]])
    assert agg["iqm"]["point"] == pytest.approx(stats.trim_mean(pooled, 0.25))
    assert agg["mean"]["low"] <= pooled.mean() <= agg["mean"]["high"]


# ------------------------------------------------------------------------------ convergence
def test_steps_to_fraction_and_convergence():
    episodes = np.arange(11) * 10.0  # 0, 10, ..., 100 episodes
    rising = np.linspace(-100.0, 0.0, 11)  # negative returns improving linearly
    falling = np.linspace(0.0, -50.0, 11)  # a curve that gets worse: progress still measured
    late = np.concatenate([np.full(8, -100.0), [-5.0, -1.0, 0.0]])
    out = metrics.steps_to_fraction(np.stack([rising, falling, late]), episodes, fraction=0.9)
    np.testing.assert_allclose(out, [90.0, 90.0, 80.0])
    flat = metrics.steps_to_fraction(np.full((1, 11), -3.0), episodes)
    assert flat[0] == 0.0
    conv = metrics.convergence(np.stack([rising, rising + 2.0]), episodes)
    np.testing.assert_allclose(conv["mean"], rising + 1.0)
    half = stats.t.ppf(0.975, 1) * np.sqrt(2.0) / np.sqrt(2.0)  # sd of {0, 2} is sqrt(2)
    np.testing.assert_allclose(conv["high"] - conv["mean"], half)
    np.testing.assert_allclose(conv["to_fraction"], [90.0, 90.0])


# ------------------------------------------------------------------------------ distributions
def test_histogram_counts_sum_to_samples():
    rng = np.random.default_rng(2)
    values = rng.normal(500.0, 400.0, size=(3, 7, 4))  # some below 0 m and above 1000 m
    mask = rng.random(values.shape) < 0.8
    out = ev.distribution(values, ev.DISTANCE_EDGES, mask)
    assert out["n"] == int(mask.sum())
    assert out["underflow"] > 0 and out["overflow"] > 0
    assert out["counts"].sum() + out["underflow"] + out["overflow"] == out["n"]
    np.testing.assert_allclose(out["quantiles"], np.quantile(values[mask], ev.QUANTILES))


def test_energy_use():
    initial = np.asarray([[10.0, 20.0]])
    energy = np.asarray([[[9.0, 20.0], [9.0, 18.0], [9.0, 18.0]]])  # [1, 3, 2]
    np.testing.assert_allclose(ev.system_energy(energy), [[29.0, 27.0, 27.0]])
    np.testing.assert_allclose(ev.energy_use(energy, initial), [[1.0, 2.0, 0.0]])


# ------------------------------------------------------------------------------ policies
def test_learned_policy_is_greedy_and_a_pytree():
    calls = {}

    def act(algo_state, obs, key, explore, env_step):
        calls.update(shape=obs.shape, explore=explore, step=env_step)
        return jnp.argmax(obs[..., :NUM_ACTIONS] * algo_state["w"], axis=-1)

    algo = Algorithm(init=None, act=act, observe=None, update=None)
    policy = ev.learned_policy(algo, {"w": jnp.ones(NUM_ACTIONS)})
    state = type("S", (), {"step": jnp.int32(7)})()
    obs = jnp.eye(4, 10)  # AUV i prefers action i
    np.testing.assert_array_equal(policy(jax.random.PRNGKey(0), obs, state), [0, 1, 2, 3])
    assert calls == {"shape": (1, 4, 10), "explore": False, "step": 7}
    assert len(jax.tree.leaves(policy)) == 1  # the state is a traced leaf, not a constant


@pytest.fixture(scope="module")
def recording():
    env, params = jaxauv.make("4v2", current=False, episode_length=20)
    record = ev.record_episodes(env, params, scripted_policy(env, params),
                                jax.random.PRNGKey(0), num_envs=2)
    return env, params, jax.device_get(record)


def test_recording_shapes(recording):
    env, _, rec = recording
    e, t, n, m = 2, 20, env.num_agents, env.num_targets
    shapes = {"auv_pos": (e, t, n, 3), "auv_vel": (e, t, n, 3), "target_pos": (e, t, m, 3),
              "target_vel": (e, t, m, 3), "initial_energy": (e, n), "initial_distance": (e, n),
              "initial_auv_pos": (e, n, 3), "initial_auv_vel": (e, n, 3),
              "initial_target_pos": (e, m, 3), "initial_target_vel": (e, m, 3),
              "initial_assignment": (e, n), "initial_alive": (e, n)}
    assert set(rec) == set(ev.RECORD_FIELDS)
    for name, value in rec.items():
        assert value.shape == shapes.get(name, (e, t, n)), name
    # the reset row is the state one decision before step 0 (AUVs move <= 2.5 m/s x 2 s)
    mine = np.take_along_axis(rec["initial_target_pos"], rec["initial_assignment"][..., None],
                              axis=1)
    np.testing.assert_allclose(rec["initial_distance"],
                               np.linalg.norm(rec["initial_auv_pos"] - mine, axis=-1), rtol=1e-5)
    step = np.linalg.norm(rec["auv_pos"][:, 0] - rec["initial_auv_pos"], axis=-1)
    assert (step > 0).all() and (step <= 2.5 * 2.0 + 1e-3).all()
    assert rec["actions"].dtype == np.int32 and rec["alive"].dtype == bool
    assert np.all((rec["actions"] >= 0) & (rec["actions"] < NUM_ACTIONS))
    # each env has its own episode; the assignment is fixed within it
    assert not np.allclose(rec["auv_pos"][0], rec["auv_pos"][1])
    assert np.all(rec["assignment"] == rec["assignment"][:, :1])


def test_scripted_controller_closes_in_and_summary_is_json(recording):
    _, params, rec = recording
    start = rec["initial_distance"].mean()
    assert rec["distance"][:, -1].mean() < start - 30.0  # 20 decisions of 2 s, ~2 m/s
    assert np.mean(rec["actions"] != STAY) > 0.9  # far from the targets: always thrusting
    summary = ev.summarise(rec, params, settle_steps=10)
    json.dumps(summary, allow_nan=False)
    assert summary["distance_start_m"] == pytest.approx(float(start))
    assert summary["tracking_accuracy"] == 0.0  # still ~1 km away
    assert 0.0 < summary["energy_final_fraction"] < 1.0
    assert summary["formation_steps"] == 2 * 10 * 2  # envs x window x two formations of two


def _hand_record(distance: np.ndarray, alive: np.ndarray | None = None) -> dict:
    """A record with only the fields the distance metrics read, from ``distance [E, T, N]``."""
    e, t, n = distance.shape
    return {"distance": distance, "alive": np.ones((e, t, n), bool) if alive is None else alive,
            "velocity_difference": np.zeros((e, t, n)), "actions": np.zeros((e, t, n), int),
            "assignment": np.zeros((e, t, n), int), "target_pos": np.zeros((e, t, 1, 3)),
            "energy": np.ones((e, t, n)), "initial_energy": np.ones((e, n)),
            "initial_distance": distance[:, 0], "reward": np.zeros((e, t, n))}


def test_arrival_and_steady_state_window_on_a_hand_made_record():
    # one episode of 8 steps, two AUVs: AUV 0 approaches, arrives (<= 100 m) at step 3 and then
    # holds 80 m except one step at 90 m; AUV 1 never comes within 100 m
    d0 = [300.0, 200.0, 120.0, 100.0, 84.0, 80.0, 90.0, 76.0]
    d1 = [500.0, 450.0, 400.0, 350.0, 300.0, 250.0, 200.0, 150.0]
    distance = np.stack([d0, d1], -1)[None]
    np.testing.assert_array_equal(metrics.arrival_steps(distance), [[3.0, np.nan]])
    # from arrival: AUV 0's steps 3..7 = 100, 84, 80, 90, 76 -> 84, 80 and 76 within 5 m
    assert metrics.accuracy_after_arrival(distance) == pytest.approx(3 / 5)
    summary = ev.summarise(_hand_record(distance), jaxauv.EnvParams(), settle_steps=4)
    # window [4, 8): AUV 0 has 84, 80, 90, 76 (3 of 4 within 5 m), AUV 1 none: 3 of 8
    assert summary["tracking_accuracy"] == pytest.approx(3 / 8)
    assert summary["arrival_step_mean"] == 3.0 and summary["arrived_fraction"] == 0.5
    errors = np.abs(np.concatenate([d0[4:], d1[4:]]) - 80.0)
    assert summary["distance_error_median_m"] == pytest.approx(float(np.median(errors)))
    # a dead AUV does not arrive, and its steps do not count
    alive = np.ones_like(distance, bool)
    alive[0, :, 0] = np.arange(8) < 3
    assert np.isnan(metrics.arrival_steps(distance, alive)).all()
    assert np.isnan(metrics.accuracy_after_arrival(distance, alive))


def test_steady_state_window_is_the_second_half():
    distance = np.full((1, 600, 1), 300.0)
    distance[0, 200:400] = 80.0  # on station for steps [200, 400), then gone
    summary = ev.summarise(_hand_record(distance), jaxauv.EnvParams())
    # the default window [300, 600) holds 100 of those steps
    assert summary["tracking_accuracy"] == pytest.approx(1 / 3)
    assert summary["settle_steps"] == 300

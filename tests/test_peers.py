"""JaxMARL's baselines beside jaxauv's (jaxauv.study.peers), without JaxMARL's checkout: a peer's
policy is scored exactly as the trainer scores its own (the scripted controller and a trained
jaxauv policy played through the peers' scoring give the trainer's numbers), the peers'
environment is the trainer's, the Q-learner's input is JaxMARL's own, and a measurement
becomes a time-to-accuracy cell the page labels. The scripts themselves run in
``experiments/peers.py`` (docs/jaxmarl.md)."""

import json
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
from jaxmarl.wrappers.baselines import CTRolloutManager, LogWrapper

from jaxauv.config import PRECISION_WEIGHT
from jaxauv.env import jaxmarl as auv_marl
from jaxauv.evaluation import curves
from jaxauv.study import peer_scripts, peers, summary, time_page
from jaxauv.training.trainer import algorithm_for, env_for

KEY = jax.random.PRNGKey(0)


def test_scripted_controller_as_a_peer_reproduces_the_trainers_scripted_level(trained):
    """The trainer's final evaluation and its curve's scripted level, recomputed through the
    peers' scoring with the scripted controller as the peer's policy: the same accuracies and
    arrival steps; the mean distance error up to float32's last bit (the two programs are
    compiled apart; the trainer keeps its final evaluation as float32)."""
    run_dir, results = trained("dsbm")
    cfg = results.config
    seeds = [int(s) for s in results.members.seed]
    got = peers.score_policy(cfg, peers.scripted_of(cfg), jnp.zeros(len(seeds)), seeds)
    curve = curves.Curve.read(run_dir)
    for name in ("accuracy", "hold_accuracy", "arrival"):
        np.testing.assert_array_equal(np.float32(got["final"][name]),
                                      results.evaluation["scripted_" + name], err_msg=name)
        np.testing.assert_array_equal(got["curve"][name], curve.scripted[name], err_msg=name)
    np.testing.assert_allclose(got["final"]["error"], results.evaluation["scripted_error"],
                               rtol=1e-6)
    np.testing.assert_allclose(got["curve"]["error"], curve.scripted["error"], rtol=1e-6)


def test_a_trained_policy_scores_through_the_peers_path_as_through_the_trainer(trained):
    """Member-wise variables (here the trainer's own trained DSBM) vmapped through the peers'
    scoring give the trainer's final evaluation and last curve point (compiled apart: last-bit
    differences allowed)."""
    run_dir, results = trained("dsbm")
    cfg = results.config
    env, _ = env_for(cfg)
    algo = algorithm_for(cfg, env)

    def policy_of(state):
        return lambda key, obs, st: algo.act(state, obs[None], key, False, st.step)[0]

    seeds = [int(s) for s in results.members.seed]
    got = peers.score_policy(cfg, policy_of, results.carry.algo, seeds)
    np.testing.assert_allclose(got["final"]["accuracy"], results.evaluation["accuracy"],
                               atol=1e-6)
    np.testing.assert_allclose(got["final"]["error"], results.evaluation["error"], rtol=1e-4)
    curve = curves.Curve.read(run_dir)
    np.testing.assert_allclose(got["curve"]["error"], curve.scores["error"][:, -1], rtol=1e-4)


def test_env_kwargs_build_the_trainers_environment_and_reward():
    cfg = peers.evaluation_config("4v2", current=False, reward="shaped")
    kwargs = peers.env_kwargs(cfg)
    json.dumps(kwargs)  # plain values: recorded in the summary's config
    marl = auv_marl.make(cfg.scenario, **kwargs)
    core, params = env_for(cfg)
    assert marl.env.env_config == core.env_config
    for a, b in zip(jax.tree.leaves(marl.params), jax.tree.leaves(params), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert float(marl.params.w_precision) == PRECISION_WEIGHT
    assert float(env_for(peers.evaluation_config(reward="paper"))[1].w_precision) == 0.0
    assert cfg.eval_envs == 16 and cfg.curve_envs == 4 and cfg.episode_length == 600


def test_q_learner_features_are_jaxmarls_rollout_manager_observations():
    """What PQN-VDN's network reads per agent (CTRolloutManager: observation, agent one-hot)
    is rollout_features of the core observation rows."""
    env = LogWrapper(auv_marl.make("4v2", episode_length=8))
    module = SimpleNamespace(CTRolloutManager=CTRolloutManager)  # the script's import of it
    rows, stacked = peer_scripts.PEERS["jaxmarl_pqn_vdn"].observed(module, {}, env, KEY)
    core_obs, _ = jax.jit(env.env.reset)(KEY, env.params)
    np.testing.assert_allclose(stacked, core_obs, atol=1e-6)
    features = peer_scripts.rollout_features(CTRolloutManager(env, batch_size=1))(stacked)
    assert features.shape == (4, env.env.obs_dim + 4)
    np.testing.assert_array_equal(rows, features)
    np.testing.assert_array_equal(features[:, -4:], np.eye(4))


def _point(total, transitions, updates, seconds, accuracy):
    accuracy = np.asarray(accuracy, np.float64)
    curve = {"accuracy": accuracy, "hold_accuracy": accuracy, "arrival": np.full(2, 50.0),
             "error": 10 * (1 - accuracy)}
    final = {"accuracy": accuracy - 0.01, "hold_accuracy": accuracy, "error": 1 - accuracy,
             "arrival": np.array([40.0, np.nan])}
    return peers.Point(total, transitions, updates, seconds, 30.0, 1.0,
                       {"curve": curve, "final": final})


def test_a_measurement_becomes_a_time_to_accuracy_cell_the_page_labels(tmp_path):
    peer = peer_scripts.PEERS["jaxmarl_ippo"]
    cfg = peers.evaluation_config()
    config = {"NUM_ENVS": 16, "NUM_STEPS": 128, "UPDATE_EPOCHS": 4, "NUM_MINIBATCHES": 4}
    # seed 0 reaches 95% of 0.9 (0.855) at the second budget and holds it; seed 1 never does
    points = [_point(250_000, 249_856, 488, 60.0, [0.2, 0.1]),
              _point(500_000, 499_712, 976, 110.0, [0.86, 0.2]),
              _point(1_000_000, 999_424, 1952, 200.0, [0.9, 0.3])]
    scripted = {"curve": {"accuracy": np.array([0.9, 0.9]), "hold_accuracy": np.ones(2),
                          "arrival": np.ones(2), "error": np.ones(2)},
                "final": {"accuracy": np.array([0.88, 0.87]), "hold_accuracy": np.ones(2),
                          "error": np.ones(2), "arrival": np.ones(2)}}
    measurement = peers.Measurement(peer, cfg, [0, 1], peer_scripts.JAXMARL_COMMIT,
                                    peers.overrides(peer, cfg, 1_000_000, 2), points, scripted,
                                    peer.recipe(config))
    cell = peers.summary_of(measurement, "python experiments/peers.py", 12.0)
    assert cell["name"] == "time_to_accuracy_jaxmarl_ippo_4v2_current-off_shaped_custom_peer"
    assert cell["transitions"] == [499_712, None] and cell["seconds"] == [110.0, None]
    assert cell["curve"]["transitions"] == [249_856, 499_712, 999_424]
    assert cell["curve"]["updates"] == [488, 976, 1952]
    assert cell["final_accuracy"] == [0.89, 0.29] and cell["scripted_accuracy"] == [0.88, 0.87]
    recipe = cell["recipe"]
    assert recipe["transitions"] == 999_424 and recipe["num_envs"] == 16
    assert recipe["total_steps"] == 999_424 // 16 and recipe["update_to_data"] == 4
    assert time_page.cell_label(cell) == "JaxMARL IPPO (ippo_ff_mpe.py)"
    summary.write(cell, tmp_path)
    page = time_page.page(summary.load_all(tmp_path))
    assert "| JaxMARL IPPO (ippo_ff_mpe.py) | 16 x 62,464 |" in page

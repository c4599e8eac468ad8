"""jaxauv as a JaxMARL environment: JaxMARL's own base class, spaces, auto-reset and wrappers, and a
JaxMARL-style IPPO loop trained through JaxMARL's LogWrapper."""

import importlib.util
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxmarl.environments import spaces  # the test extras install jaxmarl
from jaxmarl.environments.multi_agent_env import MultiAgentEnv
from jaxmarl.wrappers.baselines import LogWrapper, MPELogWrapper

import jaxauv
from jaxauv.env import jaxmarl as auv_marl

KEY = jax.random.PRNGKey(0)
EPISODE = 8


def _ippo():
    path = Path(__file__).resolve().parent.parent / "experiments" / "jaxmarl_ippo.py"
    spec = importlib.util.spec_from_file_location("jaxmarl_ippo", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("jaxmarl_ippo", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def marl():
    return auv_marl.make("4v2", current=False, episode_length=EPISODE)


def test_is_a_jaxmarl_env_with_jaxmarl_spaces(marl):
    assert isinstance(marl, MultiAgentEnv) and isinstance(marl, auv_marl.JaxAUVEnv)
    assert marl.num_agents == 4 and marl.agents == ["auv_0", "auv_1", "auv_2", "auv_3"]
    obs_space, act_space = marl.observation_space("auv_2"), marl.action_space("auv_2")
    assert isinstance(obs_space, spaces.Box) and obs_space.shape == (73,)  # 13 + 4 + 56
    assert isinstance(act_space, spaces.Discrete) and act_space.n == 7
    avail = marl.get_avail_actions(None)
    assert set(avail) == set(marl.agents) and bool(jnp.all(avail["auv_0"]))
    assert marl.name == "jaxauv_4v2" and marl.agent_classes == {"auv": marl.agents}


def test_reset_and_step_match_the_core_env_with_jaxmarl_auto_reset(marl):
    """JaxMARL's step (step_env, then its auto-reset) reproduces jaxauv's AutoResetWrapper."""
    core = jaxauv.AutoResetWrapper(marl.env)
    obs, state = jax.jit(marl.reset)(KEY)
    core_obs, core_state = jax.jit(core.reset)(KEY, marl.params)
    np.testing.assert_allclose(obs["auv_1"], core_obs[1], atol=1e-6)
    step, core_step = jax.jit(marl.step), jax.jit(core.step)
    actions = jnp.asarray([4, 5, 0, 6], jnp.int32)
    for i in range(EPISODE + 1):
        key = jax.random.PRNGKey(i)
        # per-agent actions of shape (1,) (JaxMARL's IPPO) and () give the same step
        shape = (1,) if i % 2 else ()
        obs, state, rewards, dones, infos = step(
            key, state, {a: jnp.full(shape, actions[j]) for j, a in enumerate(marl.agents)})
        core_obs, core_state, core_rewards, core_done, _ = core_step(key, core_state, actions,
                                                                     marl.params)
        np.testing.assert_allclose(np.stack([obs[a] for a in marl.agents]), core_obs, atol=1e-6)
        np.testing.assert_allclose([rewards[a] for a in marl.agents], core_rewards, atol=1e-6)
        assert bool(dones["__all__"]) == bool(core_done) == (i == EPISODE - 1)
    for name, value in infos.items():  # every info leaf is one value per agent
        assert value.shape == (4,), name
    assert int(state.step) == 1  # the auto-reset started a new episode


def test_replace_params_binds_other_params(marl):
    heavier = marl.replace_params(w_collision=2.0)
    assert float(heavier.params.w_collision) == 2.0 and float(marl.params.w_collision) != 2.0
    assert heavier.env is marl.env
    with pytest.raises(ValueError, match="either"):
        marl.replace_params(marl.params, w_collision=1.0)


@pytest.mark.slow  # the IPPO test below runs through JaxMARL's LogWrapper too
def test_jaxmarl_log_wrappers_run_on_it(marl):
    """JaxMARL's LogWrapper returns the episode's reward sum; MPELogWrapper that times N."""
    actions = {a: jnp.int32(4) for a in marl.agents}
    results = {}
    for wrapper in (LogWrapper, MPELogWrapper):
        env = wrapper(marl)
        _, state = env.reset(KEY)
        total = 0.0
        for i in range(EPISODE):
            _, state, rewards, dones, info = env.step(jax.random.PRNGKey(i), state, actions)
            total = total + np.asarray([rewards[a] for a in marl.agents])
        assert bool(dones["__all__"]) and bool(np.all(info["returned_episode"]))
        results[wrapper] = (np.asarray(info["returned_episode_returns"]), total)
    returns, total = results[LogWrapper]
    np.testing.assert_allclose(returns, total, rtol=1e-5)
    np.testing.assert_allclose(results[MPELogWrapper][0], 4 * total, rtol=1e-5)


def test_registered_ids_build_through_jaxmarl_make():
    """After register(), code that names its env (jaxmarl.make(ENV_NAME, ...)) gets jaxauv's;
    JaxMARL's own ids still build JaxMARL's environments."""
    import jaxmarl as jm

    auv_marl.register()
    auv_marl.register()  # idempotent: wraps once
    env = jm.make("jaxauv_6v3", current=False, episode_length=5)
    assert isinstance(env, auv_marl.JaxAUVEnv) and env.num_agents == 6
    assert env.env.env_config.episode_length == 5
    assert "jaxauv_12v4" in jm.registered_envs
    assert jm.registered_envs.count("jaxauv_4v2") == 1
    mpe = jm.make("MPE_simple_spread_v3")
    assert not isinstance(mpe, auv_marl.JaxAUVEnv) and mpe.num_agents == 3


def test_import_without_jaxmarl_says_how_to_install(monkeypatch):
    auv_marl.adapter_class.cache_clear()
    monkeypatch.setitem(sys.modules, "jaxmarl.environments", None)
    with pytest.raises(ImportError, match=r"pip install 'jaxauv\[jaxmarl\]'"):
        auv_marl.make("4v2")
    monkeypatch.undo()
    auv_marl.adapter_class.cache_clear()
    assert issubclass(auv_marl.JaxAUVEnv, MultiAgentEnv)


def test_ippo_trains_through_jaxmarl_log_wrapper():
    """JaxMARL-style IPPO under jit, its environments vmapped, a few updates on 4v2 through
    JaxMARL's LogWrapper. (That the adapter's transitions are the core env's is tested above; the
    same loop on the raw env runs in experiments/bench_jaxmarl.py.) One seed per program: vmapping
    this whole run over seeds needs PJRT_NPROC=1 on XLA:CPU in jax 0.10.2 (docs/jaxmarl.md)."""
    ippo = _ippo()
    config = {"NUM_ENVS": 2, "NUM_STEPS": EPISODE, "TOTAL_TIMESTEPS": 2 * EPISODE * 3,
              "UPDATE_EPOCHS": 1, "NUM_MINIBATCHES": 2}
    env = LogWrapper(auv_marl.make("4v2", current=False, episode_length=EPISODE))
    out = jax.jit(ippo.make_train(config, env))(KEY)
    metrics = out["metrics"]
    assert metrics["reward"].shape == (3, EPISODE, 8)  # updates, steps, actors
    assert bool(jnp.all(jnp.isfinite(metrics["loss"])))
    # episodes of EPISODE steps end exactly at each rollout's last step: the logged return is
    # the sum of that rollout's rewards, actor by actor
    ended = np.asarray(metrics["returned_episode"])
    assert ended[:, -1].all() and not ended[:, :-1].any()
    np.testing.assert_allclose(metrics["returned_episode_returns"][:, -1],
                               np.asarray(metrics["reward"]).sum(axis=1), rtol=1e-4, atol=1e-3)
    start = ippo.ActorCritic(7).init(jax.random.split(KEY, 3)[1], jnp.zeros((73,)))
    moved = jax.tree.map(lambda a, b: float(jnp.max(jnp.abs(a - b))),
                         out["runner_state"][0].params, start)
    assert max(jax.tree.leaves(moved)) > 1e-4  # the updates changed the policy


def test_params_as_field_changes_build_the_trainers_reward():
    """``params`` may be a mapping of EnvParams fields (what a baseline's ENV_KWARGS in a config
    file can hold): the values take the fields' dtype, unknown fields are refused."""
    import jaxmarl as jm

    from jaxauv.config import PRECISION_WEIGHT

    changes = {"w_precision": PRECISION_WEIGHT, "reshape_weight": 1}
    env = auv_marl.make("4v2", params=changes)
    assert float(env.params.w_precision) == PRECISION_WEIGHT
    assert env.params.reshape_weight.dtype == jnp.float32
    default = auv_marl.make("4v2")
    assert float(default.params.w_precision) == 0.0  # the scenario's default: the paper's
    auv_marl.register()
    named = jm.make("jaxauv_4v2", current=False, params=changes)
    assert float(named.params.w_precision) == PRECISION_WEIGHT
    with pytest.raises(ValueError, match="unknown EnvParams field"):
        auv_marl.make("4v2", params={"w_precison": 5.0})

"""The world state for centralised critics: its values against a numpy computation from the
simulator state, and the auto-reset wrappers' final state at an episode end."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.config import algo_config
from jaxauv.env import AutoResetWrapper, VecEnv, world_state, world_state_dim


def test_world_state_against_numpy_from_the_state():
    env, params = jaxauv.make("4v2")
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(3), params)
    state = state.replace(alive=state.alive.at[2].set(False),
                          energy=state.energy.at[1].set(0.25 * state.attrs.energy_capacity[1]))
    w = np.asarray(world_state(state))
    assert w.shape == (world_state_dim(4, 2),) == (4 * (8 + 2) + 6 * 2,)
    pos, vel = np.asarray(state.auv_pos), np.asarray(state.auv_vel)
    expected = []
    for i in range(4):  # AUV blocks: position / 1 km, velocity / 2.5 m/s, alive, energy, one-hot
        one_hot = np.zeros(2)
        one_hot[int(state.assignment[i])] = 1.0
        energy = float(state.energy[i]) / float(state.attrs.energy_capacity[i])
        expected += [*pos[i] / 1000.0, *vel[i] / 2.5, float(i != 2), energy, *one_hot]
    for j in range(2):  # then the targets
        expected += [*np.asarray(state.target_pos[j]) / 1000.0,
                     *np.asarray(state.target_vel[j]) / 2.5]
    np.testing.assert_allclose(w, expected, rtol=1e-6, atol=1e-7)
    assert w[1 * 10 + 7] == pytest.approx(0.25)  # AUV 1's energy fraction
    # batched states give one row each
    _, states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(
        jax.random.split(jax.random.PRNGKey(0), 3), params)
    assert world_state(states).shape == (3, 52)


@pytest.mark.parametrize("vectorised", [pytest.param(False, marks=pytest.mark.slow), True])
def test_final_state_is_the_last_state_before_the_reset(vectorised):
    env, params = jaxauv.make("4v2", episode_length=3)
    if vectorised:
        wrapped = VecEnv(env, 2)
        obs, state = jax.jit(wrapped.reset)(jax.random.PRNGKey(0), params)
        actions = jnp.zeros((2, 4), jnp.int32)
    else:
        wrapped = AutoResetWrapper(env)
        obs, state = jax.jit(wrapped.reset)(jax.random.PRNGKey(0), params)
        actions = jnp.zeros((4,), jnp.int32)
    step = jax.jit(wrapped.step)
    inner = (lambda s: s.envs) if vectorised else (lambda s: s)
    for t in range(3):
        before = inner(state)
        obs, state, _, done, info = step(jax.random.PRNGKey(10 + t), state, actions, params)
    assert np.all(np.asarray(done))
    final = info["final_state"]
    # the episode's last state: 3 steps taken, moved on from the step before; the returned
    # state is a fresh episode at step 0
    assert np.all(np.asarray(final.step) == 3) and np.all(np.asarray(inner(state).step) == 0)
    assert not np.allclose(np.asarray(final.auv_pos), np.asarray(inner(state).auv_pos))
    assert not np.allclose(np.asarray(final.auv_pos), np.asarray(before.auv_pos))


def test_critic_state_is_checked_per_algorithm():
    assert algo_config("mappo").validate().critic_state == "world"
    assert algo_config("mappo", critic_state="observations").validate().critic_state == \
        "observations"
    with pytest.raises(ValueError, match="critic_state"):
        algo_config("mappo", critic_state="global").validate()
    with pytest.raises(ValueError, match="dsbm offers"):
        algo_config("dsbm", critic_state="world").validate()
    with pytest.raises(ValueError, match="mappo offers"):
        algo_config("mappo", critic_state="own_world").validate()
    for name in ("maddpg", "matd3", "masac", "maddpg_sac"):
        assert algo_config(name, critic_state="own_world").validate().critic_state == "own_world"


def test_resume_refuses_another_critic_state(tmp_path):
    """check_resume accepts the run a MAPPO config.json describes and names ``critic_state``
    when the critic differs."""
    import dataclasses
    import json

    from jaxauv import training
    from jaxauv.config import SweepConfig, budget

    cfg = budget("smoke", algo="mappo", sweep=SweepConfig(seeds=1))
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo,
                                                            critic_state="observations"))
    (tmp_path / "config.json").write_text(json.dumps(cfg.to_dict()))
    training.check_resume(cfg, tmp_path)
    with pytest.raises(ValueError, match="critic_state"):
        training.check_resume(budget("smoke", algo="mappo", sweep=SweepConfig(seeds=1)), tmp_path)

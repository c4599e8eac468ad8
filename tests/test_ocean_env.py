"""The RANS solver inside the environment: full episodes, shared realisations, bad configs."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.env import current as current_model
from jaxauv.env import ocean

KEY = jax.random.PRNGKey(3)


@pytest.mark.parametrize("name", ["4v2", pytest.param("6v3", marks=pytest.mark.slow),
                                  pytest.param("12v4", marks=pytest.mark.slow)])
def test_no_nan_over_a_full_episode_with_rans_current(name):
    env, params = jaxauv.make(name, current=True)
    assert env.env_config.current == "rans"

    own = env.layout.blocks["own"][0]
    water_block = slice(own + 6, own + 9)  # water velocity / 2.5 m/s

    def episode(key):
        obs, state = env.reset(key, params)

        def body(state, k):
            a = jax.random.randint(k, (env.num_agents,), 0, 7)
            obs, state, r, _, info = env.step(k, state, a, params)
            ok = jnp.all(jnp.isfinite(obs)) & jnp.all(jnp.isfinite(r))
            return state, (ok, jnp.max(jnp.abs(obs[:, water_block])))

        state, (ok, water) = jax.lax.scan(body, state, jax.random.split(key, 600))
        return ok, water, state.current.time

    ok, water, time = jax.jit(episode)(KEY)
    assert bool(jnp.all(ok))
    assert float(time) == pytest.approx(600 * env.env_config.decision_dt)
    assert 0.02 < float(jnp.max(water)) * 2.5 < 3.0  # the AUVs feel a current of a sane speed


@pytest.mark.parametrize("model", ["analytic", "rans"])
def test_cached_water_is_the_current_at_the_auvs(model):
    """The step samples the current once, at its end; the next step's vehicles move in that
    sample, so it must equal the state's current sampled at the state's positions."""
    env, params = jaxauv.make("4v2", current=model)

    def check(state):
        u, rate = current_model.sample(env.env_config, params, state.current, state.auv_pos, 0.0)
        return (jnp.max(jnp.abs(u - state.water)), jnp.max(jnp.abs(rate - state.water_rate)),
                jnp.max(jnp.abs(u)))

    def run(key):
        _, state = env.reset(key, params)

        def body(state, k):
            _, state, *_ = env.step(k, state, jnp.full((4,), 4, jnp.int32), params)
            return state, check(state)

        return check(state), jax.lax.scan(body, state, jax.random.split(key, 3))[1]

    (du0, drate0, speed0), (du, drate, speed) = jax.jit(run)(KEY)
    assert float(speed0) > 0.01 and float(jnp.min(speed)) > 0.01  # there is a current to check
    assert max(float(du0), float(jnp.max(du))) == 0.0
    assert max(float(drate0), float(jnp.max(drate))) == 0.0


def test_shared_realisations():
    env, params = jaxauv.make("4v2", current="rans", episode_length=3)
    vec = jaxauv.VecEnv(env, 6, num_currents=2)
    obs, vstate = jax.jit(vec.reset)(KEY, params)
    assert vstate.envs.current is None
    assert vstate.currents.velocity.shape == (2, 3, *ocean.OceanConfig().shape)
    step = jax.jit(vec.step)
    actions = jnp.zeros((6, 4), jnp.int32)
    obs1, v1, rewards, dones, _ = step(KEY, vstate, actions, params)
    np.testing.assert_allclose(v1.currents.time, env.env_config.decision_dt)
    # Environments 0-2 share realisation 0: the water velocity they observe is that field.
    sample = jax.jit(lambda c, p: current_model.sample(env.env_config, params, c, p, 0.0)[0])
    u = sample(jax.tree.map(lambda x: x[0], v1.currents), v1.envs.auv_pos[1])
    own = env.layout.blocks["own"][0]  # the own block: position (3), velocity (3), water (3)
    np.testing.assert_allclose(obs1[1, :, own + 6:own + 9] * 2.5, u, rtol=1e-5, atol=1e-6)
    for i in range(2):
        obs1, v1, rewards, dones, _ = step(jax.random.PRNGKey(i), v1, actions, params)
    assert bool(jnp.all(dones)) and bool(jnp.all(jnp.isfinite(rewards)))
    np.testing.assert_allclose(v1.currents.time, 0.0)  # all finished together: fresh oceans
    with pytest.raises(ValueError, match="num_currents"):
        jaxauv.VecEnv(env, 6, num_currents=4)


def test_unstable_ocean_config_is_rejected_at_make():
    coarse_fast = ocean.OceanConfig(shape=(64, 64, 8), nu_h_max=20.0)  # valid at dt = 2 s
    with pytest.raises(ValueError, match="limit"):
        jaxauv.make("4v2", current="rans", substeps=100, ocean=coarse_fast)

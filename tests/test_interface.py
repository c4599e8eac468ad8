"""The environment interface: every supported wrapper stack builds, and steps under jit and vmap;
compositions that can't work fail when they are built, with the reason."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.hierarchy import HSARLConfig, HSARLWrapper

KEY = jax.random.PRNGKey(0)
EPISODE = 2  # steps: three steps cross an episode boundary


@pytest.fixture(scope="module")
def still():
    return jaxauv.make("4v2", current=False, episode_length=EPISODE)


@pytest.fixture(scope="module")
def base():
    """With the analytic current, which shared-current stacks need."""
    return jaxauv.make("4v2", current="analytic", episode_length=EPISODE)


def hsarl(env):
    return HSARLWrapper(env, HSARLConfig(beacon_interval=1))


# name -> (build(env) -> stack, vmapped outside?, needs a current). Batched stacks (VecEnv) are
# not vmapped again. Stacks of the bare env are stepped in test_env.py (AutoResetWrapper,
# LogWrapper, VecEnv, LogWrapper over VecEnv) and test_train.py (LogWrapper under vmap), the
# HSARL wrapper alone in test_hsarl.py; here HSARL goes under the others, as training needs it.
STACKS = {
    "env": (lambda e: e, True, False),
    "dict(env)": (lambda e: jaxauv.AgentDictWrapper(e), True, False),
    "log(hsarl)": (lambda e: jaxauv.LogWrapper(hsarl(e)), True, False),
    "log(vec(hsarl), shared currents)": (
        lambda e: jaxauv.LogWrapper(jaxauv.VecEnv(hsarl(e), 4, num_currents=2)), False, True),
}


def _as_array(obs, agents):
    return jnp.stack([obs[a] for a in agents], axis=-2) if isinstance(obs, dict) else obs


@pytest.mark.parametrize("name", [  # the HSARL stacks also run in the HSARL trainer's tests
    pytest.param(name, marks=pytest.mark.slow) if "hsarl" in name else name for name in STACKS])
def test_stack_steps_under_jit_and_vmap(still, base, name):
    build, vmapped, current = STACKS[name]
    env, params = base if current else still
    stack = build(env)
    assert isinstance(stack, jaxauv.Environment)
    assert stack.env_config is env.env_config  # one name for the task's config, at every level
    assert stack.agents == env.agents and stack.num_actions == 7
    hsarl_inside = "hsarl" in name
    assert stack.obs_dim == env.obs_dim + (4 * env.num_targets if hsarl_inside else 0)

    reset, step = stack.reset, stack.step
    lead = ()
    if vmapped:
        reset = jax.vmap(reset, in_axes=(0, None))
        step = jax.vmap(step, in_axes=(0, 0, 0, None))
        lead = (3,)
    reset, step = jax.jit(reset), jax.jit(step)
    keys = lambda k: jax.random.split(k, 3) if vmapped else k  # noqa: E731
    obs, state = reset(keys(KEY), params)
    action_spec = stack.action_spec()
    if isinstance(action_spec, dict):  # per-agent dict view: actions of shape (1,) per agent
        actions = {a: jnp.full(lead + (1,), 4, jnp.int32) for a in stack.agents}
    else:
        actions = jnp.full(lead + action_spec.shape, 4, jnp.int32)
    dones = []
    for i in range(EPISODE + 1):
        obs, state, reward, done, info = step(keys(jax.random.PRNGKey(i + 1)), state, actions,
                                              params)
        dones.append(np.asarray(done["__all__"] if isinstance(done, dict) else done))
    obs = _as_array(obs, stack.agents)
    spec = stack.observation_spec()
    per_env = (stack.num_agents, stack.obs_dim)
    assert obs.shape == lead + (spec.shape if not isinstance(spec, dict) else per_env)
    assert obs.shape[-2:] == per_env and obs.dtype == jnp.float32
    assert bool(jnp.all(jnp.isfinite(obs)))
    # every environment ends its 2-step episode at the second step; a stack that resets starts
    # the next one there, a bare environment stays done
    np.testing.assert_array_equal([d.all() for d in dones],
                                  [False, True, not stack.resets_itself])
    assert ("critic_mask" in info) == hsarl_inside  # the HSARL layer ran, not skipped


def test_shared_currents_under_hsarl_group_environments(base):
    """VecEnv(HSARLWrapper) with num_currents=2: environments 0-1 live in one ocean, 2-3 in
    another (each environment's cached water is its group's field at its AUVs)."""
    from jaxauv.env import current as current_model

    env, params = base
    vec = jaxauv.VecEnv(hsarl(env), 4, num_currents=2)
    _, vstate = jax.jit(vec.reset)(KEY, params)
    es = vstate.envs[0]
    assert es.current is None  # the realisations live once, in VecState.currents
    centres = np.asarray(vstate.currents.centres)
    assert centres.shape[0] == 2 and not np.allclose(centres[0], centres[1])
    for b in range(4):
        for g in range(2):
            field = jax.tree.map(lambda x, g=g: x[g], vstate.currents)
            water = current_model.sample(env.env_config, params, field, es.auv_pos[b], 0.0)[0]
            same = np.allclose(np.asarray(water), np.asarray(es.water[b]), atol=1e-6)
            assert same == (g == b // 2), (b, g)


@pytest.mark.parametrize("build,match", [
    (lambda e: jaxauv.VecEnv(jaxauv.AutoResetWrapper(e), 2), "already resets"),
    (lambda e: jaxauv.VecEnv(jaxauv.VecEnv(e, 2), 2), "is a batch of 2"),
    (lambda e: jaxauv.AutoResetWrapper(jaxauv.VecEnv(e, 2)), "is a batch of 2"),
    (lambda e: jaxauv.AutoResetWrapper(jaxauv.AutoResetWrapper(e)), "already resets"),
    (lambda e: HSARLWrapper(jaxauv.AutoResetWrapper(e)), "wraps a TrackingEnv directly"),
    (lambda e: HSARLWrapper(jaxauv.VecEnv(e, 2)), "wraps a TrackingEnv directly"),
    (lambda e: jaxauv.LogWrapper(jaxauv.LogWrapper(e)), "already logs"),
    (lambda e: jaxauv.VecEnv(jaxauv.LogWrapper(e), 2), "already resets"),
    (lambda e: jaxauv.VecEnv(jaxauv.AgentDictWrapper(e), 2), "already resets"),
])
def test_compositions_that_cannot_work_fail_when_built(still, build, match):
    with pytest.raises(ValueError, match=match):
        build(still[0])


def test_shared_currents_need_a_current_aware_environment(base):
    with pytest.raises(ValueError, match="shared current"):
        jaxauv.VecEnv(jaxauv.LogWrapper(base[0]), 2, num_currents=1)


def test_wrapping_something_else_is_a_type_error():
    with pytest.raises(TypeError, match="jaxauv Environment"):
        jaxauv.AutoResetWrapper(object())


def test_no_implicit_forwarding(still):
    """Wrappers expose the interface, not the inner env's internals (no __getattr__)."""
    stack = jaxauv.LogWrapper(hsarl(still[0]))
    assert not hasattr(stack, "assign") and not hasattr(stack, "hsarl_config")
    assert stack.env.env.hsarl_config.beacon_interval == 1


def test_dict_view_accepts_scalar_and_length_one_actions(still):
    env, params = still
    view = jaxauv.AgentDictWrapper(env)
    obs, state = view.reset(KEY, params)
    assert sorted(obs) == sorted(env.agents) and obs["auv_0"].shape == (env.obs_dim,)
    scalar = {a: jnp.int32(i % 7) for i, a in enumerate(env.agents)}
    column = {a: jnp.full((1,), i % 7, jnp.int32) for i, a in enumerate(env.agents)}
    # eager: the stack test above compiles this view; a second, unvmapped compile costs more
    out_s = view.step(KEY, state, scalar, params)
    out_c = view.step(KEY, state, column, params)
    np.testing.assert_array_equal(out_s[0]["auv_1"], out_c[0]["auv_1"])
    assert "__all__" in out_s[3] and set(out_s[2]) == set(env.agents)
    assert view.action_spec()["auv_1"].num_values == 7
    with pytest.raises(ValueError, match="no entry"):
        view.step(KEY, state, {"auv_0": 1}, params)

"""Environment API: shapes, jit/vmap, determinism, retracing, energy, auto-reset, bad input."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.env import dynamics
from jaxauv.env.assignment import balanced_nearest

KEY = jax.random.PRNGKey(0)


@pytest.mark.parametrize("name,n,m,current", [
    ("4v2", 4, 2, True), pytest.param("6v3", 6, 3, False, marks=pytest.mark.slow),
    pytest.param("12v4", 12, 4, False, marks=pytest.mark.slow)])
def test_shapes_and_dtypes_vmapped(name, n, m, current):
    # the RANS current compiles slowly; every scenario runs with it in test_ocean_env
    env, params = jaxauv.make(name, current=current)
    assert (env.num_agents, env.num_targets, env.num_actions) == (n, m, 7)
    keys = jax.random.split(KEY, 3)
    obs, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    actions = jnp.zeros((3, n), jnp.int32)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    obs2, state2, reward, done, info = step(keys, state, actions, params)
    assert obs.shape == obs2.shape == (3, n, env.obs_dim) and obs.dtype == jnp.float32
    # egocentric blocks (own target 11, own limits 2, 4 per mate slot) + Sec. III-C's blocks
    assert env.obs_dim == 13 + 4 * (-(-n // m) - 1) + 11 + 9 * m + 9 * (n - 1)
    assert reward.shape == (3, n) and reward.dtype == jnp.float32
    assert done.shape == (3,) and done.dtype == jnp.bool_
    assert info["distance"].shape == (3, n)
    assert info["detected_targets"].shape == (3, n, m)
    assert bool(jnp.all(jnp.isfinite(obs2))) and bool(jnp.all(jnp.isfinite(reward)))


def test_initial_geometry(env4):
    obs, state = env4.reset(KEY, env4.params)
    assert float(jnp.max(jnp.linalg.norm(state.target_pos[:, :2], axis=-1))) <= 50.0
    dist = jnp.linalg.norm(state.auv_pos[:, None] - state.target_pos[None], axis=-1)
    assert 800.0 < float(dist.min()) and float(dist.max()) < 1250.0
    assert bool(jnp.all(state.auv_pos[:, 2] < 0)) and float(jnp.std(state.auv_pos[:, 2])) > 1.0


def test_reset_draws_its_layout_from_the_key(env4):
    _, other = env4.reset(jax.random.PRNGKey(1), env4.params)
    _, state = env4.reset(KEY, env4.params)
    assert not np.allclose(other.auv_pos, state.auv_pos)
    assert not np.allclose(other.target_pos, state.target_pos)


def test_no_retracing_across_steps():
    env, params = jaxauv.make("4v2", current=False, episode_length=10)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(key, state, actions, params):
        return env.step(key, state, actions, params)

    _, state = jax.jit(env.reset)(KEY, params)
    for i in range(3):
        _, state, *_ = step(jax.random.PRNGKey(i), state, jnp.full((4,), i, jnp.int32), params)
    # New parameter values are leaves, not constants: no retrace either.
    step(KEY, state, jnp.zeros((4,), jnp.int32), params.replace(w_track=2.0))


def test_stay_uses_no_energy_and_moving_does(env4):
    _, state = env4.reset(KEY, env4.params)
    actions = jnp.asarray([dynamics.STAY, 4, dynamics.STAY, 0], jnp.int32)
    _, new, _, _, info = env4.step(KEY, state, actions, env4.params)
    used = np.asarray(state.energy - new.energy)
    assert used[0] == 0.0 and used[2] == 0.0
    expected = np.asarray(state.attrs.power) * env4.env.env_config.decision_dt
    # energy is ~1e5 J in float32 (ulp 0.008 J): compare the differences to a few ulp
    np.testing.assert_allclose(used[[1, 3]], expected[[1, 3]], atol=0.05)
    np.testing.assert_allclose(info["energy_used"], used, atol=0.05)


def test_thrust_moves_along_its_axis_and_respects_speed_limit(env4):
    _, state = env4.reset(KEY, env4.params)
    step = jax.jit(lambda s, k: env4.env.step(k, s, jnp.full((4,), 4, jnp.int32), env4.params))
    for i in range(30):
        _, state, *_ = step(state, jax.random.PRNGKey(i))
    vel = np.asarray(state.auv_vel)
    assert np.all(vel[:, 0] > 0.9 * np.asarray(state.attrs.max_speed))  # terminal speed reached
    assert np.all(np.linalg.norm(vel, axis=-1) <= np.asarray(state.attrs.max_speed) + 1e-4)
    assert np.all(np.abs(vel[:, 1:]) < 1e-3)


def test_auto_reset_keeps_final_observation_and_flags(env4_short):
    env = jaxauv.AutoResetWrapper(env4_short.env)
    params = env4_short.params
    step = jax.jit(env.step)
    obs, state = jax.jit(env.reset)(KEY, params)
    actions = jnp.zeros((4,), jnp.int32)
    for i in range(5):
        obs, state, _, done, info = step(jax.random.PRNGKey(i), state, actions, params)
    assert bool(done) and bool(info["truncated"]) and not bool(info["terminated"])
    assert int(state.step) == 0  # a fresh episode
    assert not np.allclose(info["final_observation"], obs)
    assert bool(jnp.all(jnp.isfinite(info["final_observation"])))


@pytest.mark.slow  # test_log_wrapper_over_vec_env checks the same per environment
def test_log_wrapper_returns(env4_short):
    env = jaxauv.LogWrapper(env4_short.env)
    params = env4_short.params
    step = jax.jit(env.step)
    _, state = jax.jit(env.reset)(KEY, params)
    total = 0.0
    for i in range(5):
        _, state, reward, done, info = step(jax.random.PRNGKey(i), state, jnp.zeros(4, int), params)
        total = total + reward
    np.testing.assert_allclose(info["returned_episode_return"], total, rtol=1e-5)
    assert int(info["returned_episode_length"]) == 5


def test_no_nan_over_an_episode_with_current():
    env, params = jaxauv.make("6v3", current="analytic")

    def rollout(key):
        obs, state = env.reset(key, params)

        def body(state, k):
            a = jax.random.randint(k, (env.num_agents,), 0, 7)
            obs, state, r, _, info = env.step(k, state, a, params)
            return state, (jnp.all(jnp.isfinite(obs)) & jnp.all(jnp.isfinite(r)), info["truncated"])

        return jax.lax.scan(body, state, jax.random.split(key, env.env_config.episode_length))[1]

    finite, truncated = jax.jit(rollout)(KEY)
    assert bool(jnp.all(finite)) and bool(truncated[-1]) and not bool(jnp.any(truncated[:-1]))


@pytest.mark.parametrize("n,m", [(4, 2), (5, 3), (7, 3), (12, 4), (5, 4)])
def test_balanced_nearest_sizes_and_coverage(n, m):
    d = jax.random.uniform(jax.random.PRNGKey(n * 10 + m), (n, m), maxval=1000.0)
    a = np.asarray(balanced_nearest(d))
    counts = np.bincount(a, minlength=m)
    assert counts.min() >= 1 and counts.max() - counts.min() <= 1 and counts.sum() == n


def test_balanced_nearest_takes_the_closest_pairs():
    d = jnp.asarray([[1.0, 9.0], [9.0, 1.0], [2.0, 8.0], [8.0, 3.0]])
    np.testing.assert_array_equal(balanced_nearest(d), [0, 1, 0, 1])


# ---------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs,field", [
    ({"name": "3v9"}, "scenario"),
    ({"name": "4v2", "episode_length": 0}, "episode_length"),
    ({"name": "4v2", "physics_dt": -0.1}, "physics_dt"),
    ({"name": "4v2", "physics_dt": 0.0}, "physics_dt"),
    ({"name": "4v2", "substeps": 0}, "substeps"),
    ({"name": "4v2", "current": "tsunami"}, "current"),
    ({"name": "4v2", "collision_mode": "x"}, "collision_mode"),
    ({"name": "4v2", "bogus": 1}, "bogus"),
])
def test_bad_make_arguments(kwargs, field):
    kwargs = dict(kwargs)
    with pytest.raises(ValueError, match=field):
        jaxauv.make(kwargs.pop("name"), **kwargs)


def test_bad_config_sizes():
    with pytest.raises(ValueError, match="num_targets"):
        jaxauv.EnvConfig(num_agents=2, num_targets=3)
    with pytest.raises(ValueError, match="num_agents"):
        jaxauv.EnvConfig(num_agents=0, num_targets=0)


def test_bad_params():
    with pytest.raises(ValueError, match="max_speed_range"):
        jaxauv.EnvParams(max_speed_range=jnp.asarray([3.0, 1.0])).validate()
    with pytest.raises(ValueError, match="mass"):
        jaxauv.EnvParams(mass=-1.0).validate()


def test_action_checker(env4):
    env = env4.env
    np.testing.assert_array_equal(jaxauv.check_actions(env, [0, 1, 2, 6]), [0, 1, 2, 6])
    with pytest.raises(ValueError, match=r"out of range.*\[0, 7\)"):
        jaxauv.check_actions(env, [0, 1, 2, 7])
    with pytest.raises(ValueError, match="out of range"):
        jaxauv.check_actions(env, [-1, 1, 2, 3])
    with pytest.raises(ValueError, match="shape"):
        jaxauv.check_actions(env, [0, 1])
    with pytest.raises(ValueError, match="dtype"):
        jaxauv.check_actions(env, [0.5, 1, 2, 3])


def _same(got, want) -> None:
    """Integers, flags and keys exactly; floats to float32 rounding: the two programs are
    compiled apart, and XLA may vectorise the same elementwise arithmetic differently in each
    (the suite compiles with the legacy loop emitters, see ``conftest``)."""
    got, want = np.asarray(got), np.asarray(want)
    if np.issubdtype(want.dtype, np.floating):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    else:
        np.testing.assert_array_equal(got, want)


def test_vec_env_is_the_vmapped_auto_reset_key_for_key(env4_short):
    """Without shared currents VecEnv(env, B) steps exactly as vmap(AutoResetWrapper(env)) over
    split(key, B): the same keys, so the same draws, through an episode end (5-step episodes),
    where every environment restarts and reports its final observation. A LogWrapper over each
    keeps per-environment returns [B, N] and lengths [B]."""
    env, params = env4_short.env, env4_short.params
    b = 3
    vec, single = jaxauv.LogWrapper(jaxauv.VecEnv(env, b)), jaxauv.LogWrapper(env)
    v_step = jax.jit(vec.step)
    s_step = jax.jit(jax.vmap(single.step, in_axes=(0, 0, 0, None)))
    obs_v, state_v = jax.jit(vec.reset)(KEY, params)  # vmap(env.reset) over split(KEY, b)
    state_s = state_v.replace(env_state=state_v.env_state.envs)
    actions = jax.random.randint(jax.random.PRNGKey(5), (7, b, 4), 0, 7)
    total = 0.0
    for i in range(7):
        key = jax.random.PRNGKey(10 + i)
        obs_v, state_v, rew_v, done_v, info_v = v_step(key, state_v, actions[i], params)
        obs_s, state_s, rew_s, done_s, info_s = s_step(jax.random.split(key, b), state_s,
                                                       actions[i], params)
        total = total + rew_v
        assert bool(jnp.all(done_v)) == (i == 4)
        if i == 4:
            assert bool(jnp.all(state_v.env_state.envs.step == 0))
            assert bool(jnp.all(info_v["truncated"]))
            assert not np.allclose(info_v["final_observation"], obs_v)
            np.testing.assert_allclose(info_v["returned_episode_return"], total, rtol=1e-5)
            np.testing.assert_array_equal(info_v["returned_episode_length"], [5, 5, 5])
            np.testing.assert_array_equal(state_v.episode_return, 0.0)
        for got, want in ((obs_v, obs_s), (rew_v, rew_s), (done_v, done_s),
                          (info_v["final_observation"], info_s["final_observation"])):
            _same(got, want)
        got = state_v.replace(env_state=state_v.env_state.envs)
        for x, y in zip(jax.tree.leaves(got), jax.tree.leaves(state_s), strict=True):
            _same(x, y)
    with pytest.raises(ValueError, match="num_envs"):
        jaxauv.VecEnv(env, 0)


def test_vec_env_reset_stays_a_condition_under_a_named_member_vmap(env4_short):
    """Under vmap over members the reset's predicate is batched, so its cond becomes a select
    (the reset at every step); with member_axis it is reduced over the members (a pmax) and
    stays a cond (read from the lowered programs; nothing is compiled)."""
    env, params = env4_short.env, env4_short.params
    keys = jax.random.split(KEY, 2)
    plain, named = jaxauv.VecEnv(env, 2), jaxauv.VecEnv(env, 2, member_axis="members")
    _, states = jax.eval_shape(jax.vmap(plain.reset, in_axes=(0, None)), keys, params)
    actions = jnp.zeros((2, 2, 4), jnp.int32)

    def program(vec, axis):
        fn = jax.jit(jax.vmap(vec.step, in_axes=(0, 0, 0, None), axis_name=axis))
        return fn.lower(keys, states, actions, params).as_text()

    assert "stablehlo.case" in program(named, "members")
    assert "stablehlo.case" not in program(plain, None)


def test_drop_diagonal_matches_index_gather():
    from jaxauv.env.observation import drop_diagonal
    for n in (1, 2, 5):
        others = np.asarray([[k for k in range(n) if k != i] for i in range(n)],
                            np.int32).reshape(n, n - 1)
        pairs = jnp.arange(n * n * 2.0).reshape(n, n, 2)
        gathered = pairs[jnp.arange(n)[:, None], others]
        np.testing.assert_array_equal(drop_diagonal(pairs), gathered)


def test_batched_equals_single(env4):
    """vmap changes nothing: a sweep's numbers do not depend on how it is batched."""
    keys = jax.random.split(KEY, 2)
    actions = jnp.asarray([[0, 4, 6, 2], [1, 5, 3, 6]], jnp.int32)
    obs_b, state_b = jax.jit(jax.vmap(env4.reset, in_axes=(0, None)))(keys, env4.params)
    out_b = jax.jit(jax.vmap(env4.step, in_axes=(0, 0, 0, None)))(keys, state_b, actions,
                                                                   env4.params)
    for i in range(2):
        obs, state = env4.reset(keys[i], env4.params)
        np.testing.assert_allclose(obs, obs_b[i], rtol=1e-5, atol=1e-6)
        out = env4.step(keys[i], state, actions[i], env4.params)
        np.testing.assert_allclose(out[0], out_b[0][i], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(out[2], out_b[2][i], rtol=1e-5, atol=1e-6)


def test_importing_jaxauv_leaves_device_choice_to_the_user():
    # JAX fixes its devices when its backend starts: an import that computed would make
    # ``jax_num_cpu_devices`` (one device per core) impossible to set afterwards.
    import os
    import subprocess
    import sys

    code = ("import jaxauv, jaxauv.training.trainer, jaxauv.evaluation.evaluate, jaxauv.cli, jaxauv.evaluation.rollout, jax; "
            "jax.config.update('jax_num_cpu_devices', 2); "
            "assert len(jax.devices('cpu')) == 2, jax.devices()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert done.returncode == 0, done.stderr[-2000:]

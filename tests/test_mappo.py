"""Unit tests of MAPPO's mechanisms: the clipped surrogate, GAE, value clipping, ValueNorm, the
wrapping rollout storage, one jitted update, the policies, and a smoke training run."""

import threading

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.algos import mappo
from jaxauv.algos.common import EnvSpec, Transition, hparams_of
from jaxauv.config import algo_config
from jaxauv.env import world_state_dim

EPS = 0.2


def test_clipped_surrogate_hand_values_and_zero_gradient_beyond_the_clip():
    ratio = np.asarray([1.5, 0.5, 1.1, 1.5, 0.5], np.float32)
    adv = jnp.asarray([1.0, -1.0, 2.0, -1.0, 1.0])
    old_logp = jnp.asarray([-1.0, -2.0, -0.5, -1.5, -1.2])
    logp = old_logp + jnp.log(ratio)
    obj = mappo.clipped_surrogate(logp, old_logp, adv, EPS)
    # clipped above / below (no incentive), inside, and the two pessimistic unclipped cases
    np.testing.assert_allclose(obj, [1.2, -0.8, 2.2, -1.5, 0.5], rtol=1e-5)
    grad = jax.grad(lambda lp: jnp.sum(mappo.clipped_surrogate(lp, old_logp, adv, EPS)))(logp)
    # d(rho A)/d logp = rho A where the unclipped term is the minimum, else 0
    np.testing.assert_allclose(grad, [0.0, 0.0, 2.2, -1.5, 0.5], rtol=1e-5, atol=1e-7)


def _gae_reference(r, v, v_next, term, done, gamma, lam):
    adv = np.zeros_like(r)
    running = np.zeros_like(r[0])
    for t in reversed(range(len(r))):
        delta = r[t] + gamma * (1 - term[t]) * v_next[t] - v[t]
        running = delta + gamma * lam * (1 - done[t]) * running
        adv[t] = running
    return adv


def test_gae_matches_numpy_with_episode_cut_and_truncation_bootstrap():
    rng = np.random.default_rng(0)
    t, e, n = 7, 2, 3
    r, v, v_next = (rng.normal(size=(t, e, n)).astype(np.float32) for _ in range(3))
    term = np.zeros((t, e), np.float32)
    done = np.zeros((t, e), np.float32)
    term[2, 0] = done[2, 0] = 1.0  # env 0 terminates at t=2: no bootstrap, recursion cut
    done[4, 1] = 1.0  # env 1 is truncated at t=4: bootstrap from V(final obs), recursion cut
    adv, ret = mappo.gae(*map(jnp.asarray, (r, v, v_next)), jnp.asarray(term)[..., None],
                         jnp.asarray(done)[..., None], 0.9, 0.8)
    expected = _gae_reference(r, v, v_next, term[..., None], done[..., None], 0.9, 0.8)
    np.testing.assert_allclose(adv, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, expected + v, rtol=1e-5, atol=1e-5)
    # the cut/bootstrap steps by hand: one-step deltas
    np.testing.assert_allclose(adv[2, 0], r[2, 0] - v[2, 0], rtol=1e-5)
    np.testing.assert_allclose(adv[4, 1], r[4, 1] + 0.9 * v_next[4, 1] - v[4, 1], rtol=1e-5)
    # and with no episode end the estimates differ (the cut matters)
    uncut, _ = mappo.gae(*map(jnp.asarray, (r, v, v_next)), 0.0, 0.0, 0.9, 0.8)
    assert not np.allclose(uncut[:2, 0], adv[:2, 0])


def test_value_clipping():
    old, target = jnp.zeros(3), jnp.ones(3)
    new = jnp.asarray([1.0, 0.1, -1.0])
    loss = mappo.clipped_value_loss(new, old, target, EPS)
    # [0]: moved past the clip to the target: the clipped prediction 0.2 is 0.8 away (max wins)
    # [1]: inside the clip range: the plain loss; [2]: moved away: unclipped is worse
    np.testing.assert_allclose(loss, [0.5 * 0.8**2, 0.5 * 0.9**2, 0.5 * 2.0**2], rtol=1e-6)
    grad = jax.grad(lambda v: jnp.sum(mappo.clipped_value_loss(v, old, target, EPS)))(new)
    np.testing.assert_allclose(grad, [0.0, -0.9, -2.0], rtol=1e-6, atol=1e-7)
    # beyond the Huber delta the loss is linear
    far = mappo.clipped_value_loss(jnp.asarray([30.0]), jnp.asarray([30.0]), jnp.zeros(1), EPS)
    np.testing.assert_allclose(far, [10.0 * (30.0 - 5.0)], rtol=1e-6)


def test_value_norm_statistics_and_round_trip():
    rng = np.random.default_rng(1)
    first = rng.normal(-5.0, 3.0, (4, 6)).astype(np.float32)
    second = rng.normal(-8.0, 2.0, (10,)).astype(np.float32)
    stats = mappo.value_norm_init()
    x = jnp.asarray([-3.0, 2.0])
    np.testing.assert_allclose(mappo.normalize(stats, x), x)  # identity before any target
    stats = mappo.value_norm_update(mappo.value_norm_update(stats, first), second)
    seen = np.concatenate([first.ravel(), second])
    np.testing.assert_allclose(stats.mean, seen.mean(), rtol=1e-5)
    np.testing.assert_allclose(stats.var, seen.var(), rtol=1e-4)
    assert float(stats.count) == seen.size
    z = mappo.normalize(stats, jnp.asarray(seen))
    np.testing.assert_allclose([z.mean(), z.std()], [0.0, 1.0], atol=1e-4)
    np.testing.assert_allclose(mappo.denormalize(stats, z), seen, rtol=1e-5, atol=1e-5)
    # the variance floor keeps a constant target from blowing normalised values up
    flat = mappo.value_norm_update(mappo.value_norm_init(), jnp.full(5, 2.0))
    np.testing.assert_allclose(mappo.normalize(flat, jnp.asarray(3.0)), 10.0, rtol=1e-5)


def test_critic_state_is_agent_specific_global_state():
    obs = jnp.arange(2 * 3 * 2, dtype=jnp.float32).reshape(2, 3, 2)  # [E=2, N=3, D=2]
    s = mappo.critic_inputs(obs)
    assert s.shape == (2, 3, 2 + 6 + 3)
    for i in range(3):
        np.testing.assert_array_equal(s[:, i, :2], obs[:, i])
        np.testing.assert_array_equal(s[:, i, 2:8], obs.reshape(2, 6))
        np.testing.assert_array_equal(s[:, i, 8:], np.broadcast_to(np.eye(3)[i], (2, 3)))
    np.testing.assert_array_equal(mappo.actor_inputs(obs)[1, 2], [10.0, 11.0, 0.0, 0.0, 1.0])



def test_critic_state_with_a_world_state_puts_it_between_own_obs_and_index():
    obs = jnp.arange(2 * 3 * 2, dtype=jnp.float32).reshape(2, 3, 2)  # [E=2, N=3, D=2]
    world = jnp.asarray([[7.0, 8.0, 9.0, 10.0], [-1.0, -2.0, -3.0, -4.0]])  # [E, W=4]
    s = mappo.critic_inputs(obs, world)
    assert s.shape == (2, 3, 2 + 4 + 3)
    for i in range(3):
        np.testing.assert_array_equal(s[:, i, :2], obs[:, i])
        np.testing.assert_array_equal(s[:, i, 2:6], world)
        np.testing.assert_array_equal(s[:, i, 6:], np.broadcast_to(np.eye(3)[i], (2, 3)))


@pytest.mark.parametrize("world_dim", [None, 7])
def test_factored_centralised_value_equals_the_direct_critic(world_dim):
    """centralised_value skips the N copies of the global block (every observation, or a world
    state); it must equal the critic applied to the explicit s_i (obs of mixed scales, as the
    egocentric blocks have)."""
    n, d = 4, 6
    net = mappo.PPONet(16, 1, 1.0)
    k = jax.random.split(jax.random.PRNGKey(0), 4)
    world = None if world_dim is None else 3.0 * jax.random.normal(k[3], (5, 3, world_dim))
    params = net.init(k[0], mappo.critic_inputs(jnp.zeros((1, n, d)),
                                                None if world is None else world[0, :1]))
    # non-trivial LayerNorm parameters, so their folding into the first layer is exercised
    params = jax.tree.map(lambda x: x + 0.3 * jax.random.normal(k[1], x.shape), params)
    obs = jax.random.normal(k[2], (5, 3, n, d)) * jnp.asarray([0.1, 1.0, 5.0, 1.0, 0.0, 2.0])
    direct = net.apply(params, mappo.critic_inputs(obs, world))
    factored = mappo.centralised_value(net, params, obs, world)
    assert factored.shape == direct.shape == (5, 3, n, 1)
    np.testing.assert_allclose(factored, direct, rtol=2e-4, atol=2e-5)
    grads = [jax.grad(lambda p, f=f: f(p).sum())(params) for f in (
        lambda p: net.apply(p, mappo.critic_inputs(obs, world)),
        lambda p: mappo.centralised_value(net, p, obs, world))]
    for a, b in zip(jax.tree.leaves(grads[0]), jax.tree.leaves(grads[1]), strict=True):
        np.testing.assert_allclose(a, b, rtol=2e-3, atol=2e-4)


def test_factored_actor_equals_the_direct_actor():
    """The actor's input LayerNorm folded into its first layer (no one-hot concatenation) is
    the actor applied to [o_i, one_hot(i)]."""
    n, d = 3, 5
    net = mappo.PPONet(16, 7, 0.01)
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    params = net.init(k[0], mappo.actor_inputs(jnp.zeros((1, n, d))))
    params = jax.tree.map(lambda x: x + 0.3 * jax.random.normal(k[1], x.shape), params)
    obs = jax.random.normal(k[2], (4, 2, n, d)) * jnp.asarray([0.1, 1.0, 5.0, 0.0, 2.0])
    direct = net.apply(params, mappo.actor_inputs(obs))
    np.testing.assert_allclose(mappo.factored_apply(net, params, obs), direct, rtol=2e-4,
                               atol=2e-5)


def test_bootstrap_values_equal_the_critic_on_every_next_observation():
    """V(next_obs_t) taken from V(obs_{t+1}), with the critic re-run only on truncated and last
    steps, equals the critic on every next observation wherever GAE uses it (everywhere but
    terminated steps): truncations at the first, a middle and the last step, two in one
    environment, a termination, and an environment that never ends."""
    t_len, e, n, d = 6, 4, 2, 3
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(t_len + 1, e, n, d)).astype(np.float32)  # obs[t+1]: the next one
    next_obs = obs[1:].copy()
    truncated = np.zeros((t_len, e), bool)
    terminated = np.zeros((t_len, e), bool)
    truncated[[0, 3], 0] = True  # twice in environment 0
    truncated[5, 1] = True  # at the last step
    terminated[2, 2] = True
    for t, env in zip(*np.nonzero(truncated | terminated), strict=True):  # final observations
        next_obs[t, env] = rng.normal(size=(n, d))
    w = rng.normal(size=(d,)).astype(np.float32)

    def critic(x):
        return jnp.tanh(jnp.asarray(x) @ w)  # [..., N]

    values = critic(obs[:-1])
    got = mappo.bootstrap_values(
        values, lambda steps: critic(jnp.asarray(next_obs)[steps, jnp.arange(e)]),
        jnp.asarray(truncated), max_truncations=2)
    want = critic(next_obs)
    used = ~terminated
    np.testing.assert_allclose(np.asarray(got)[used], np.asarray(want)[used], rtol=1e-6)
    # a bound that is too small misses a truncation (so the trainer's bound must hold)
    short = mappo.bootstrap_values(
        values, lambda steps: critic(jnp.asarray(next_obs)[steps, jnp.arange(e)]),
        jnp.asarray(truncated), max_truncations=1)
    assert not np.allclose(np.asarray(short)[3, 0], np.asarray(want)[3, 0])


T, E, N, D = 3, 2, 3, 5


@pytest.fixture(scope="module")
def tiny():
    # the critic on every observation (the steps below carry no world states)
    cfg = algo_config("mappo", hidden=16, ppo_epochs=2, num_minibatches=2,
                      critic_state="observations")
    algo = mappo.make_mappo(cfg, EnvSpec(N, D, 7), 100, num_envs=E, rollout_length=T)
    hp = hparams_of(cfg).replace(lr=jnp.float32(1e-2), tau=jnp.float32(0.5))
    state = jax.jit(algo.init)(jax.random.PRNGKey(0), hp)
    return algo, hp, state, jax.jit(algo.observe), jax.jit(algo.update)


def _step(k: int) -> Transition:
    """A vectorised step whose rewards and obs carry the marker ``k``."""
    key = jax.random.PRNGKey(100 + k)
    return Transition(jax.random.normal(key, (E, N, D)) + k,
                      jax.random.randint(key, (E, N), 0, 7),
                      jnp.full((E, N), -0.1 * k), jax.random.normal(key, (E, N, D)),
                      jnp.zeros(E).at[0].set(float(k == 4)), jnp.zeros(E).at[0].set(float(k == 4)),
                      jnp.zeros((E, N)), jnp.zeros((E, N), jnp.int32))


def test_rollout_index_wraps_over_several_rollouts_and_update_learns(tiny):
    algo, hp, state, observe, update = tiny
    leaves = jax.tree.leaves
    for rollout in range(3):
        for t in range(T):
            k = rollout * T + t
            state = observe(state, _step(k))
            assert int(state.index) == (t + 1) % T
        # after each rollout, slot t holds step t of this rollout, not an older one
        np.testing.assert_allclose(state.rollout.rewards[:, 0, 0],
                                   [-0.1 * (rollout * T + t) for t in range(T)], rtol=1e-6)
        # the stored behaviour log-probs are those of the policy that acted (no update since)
        logits = mappo.PPONet(16, 7, 0.01).apply(state.actor,
                                                 mappo.actor_inputs(state.rollout.obs))
        want = jnp.take_along_axis(jax.nn.log_softmax(logits),
                                   state.rollout.actions[..., None], -1)[..., 0]
        np.testing.assert_allclose(state.behaviour_logp, want, rtol=1e-5, atol=1e-6)
        before = state
        state, metrics = update(state, jax.random.PRNGKey(rollout), hp)
        assert int(state.updates) == rollout + 1
        assert set(metrics) == {"critic_loss", "actor_loss", "entropy", "clip_fraction",
                                "approx_kl"}
        assert all(bool(jnp.isfinite(v)) for v in metrics.values())
        assert float(metrics["critic_loss"]) > 0 and 0 < float(metrics["entropy"]) <= np.log(7)
        assert 0 <= float(metrics["clip_fraction"]) <= 1 and float(metrics["approx_kl"]) >= 0
        for net in ("actor", "critic"):
            assert any(not np.array_equal(a, b) for a, b in
                       zip(leaves(getattr(state, net)), leaves(getattr(before, net)), strict=True))
    # ValueNorm saw every target of the three rollouts
    assert float(state.value_norm.count) == 3 * T * E * N


def test_init_vmaps_over_sweep_members(tiny):
    """A sweep vmaps ``init``; the orthogonal (QR) initialiser deadlocked there on CPU, so run it
    in a thread that must finish."""
    algo, hp, _, _, _ = tiny
    result = []
    worker = threading.Thread(target=lambda: result.append(jax.block_until_ready(
        jax.jit(jax.vmap(algo.init))(jax.random.split(jax.random.PRNGKey(0), 2),
                                     jax.tree.map(lambda x: jnp.stack([x, x]), hp)))),
        daemon=True)
    worker.start()
    worker.join(timeout=120)
    assert result, "vmapped init did not finish"
    leaves = jax.tree.leaves(result[0].actor)
    assert all(x.shape[0] == 2 for x in leaves)
    assert any(not np.array_equal(x[0], x[1]) for x in leaves), "members get their own keys"


def test_act_greedy_is_argmax_and_explore_samples(tiny):
    algo, _, state, _, _ = tiny
    obs = jax.random.normal(jax.random.PRNGKey(3), (64, N, D))
    greedy = algo.act(state, obs, jax.random.PRNGKey(0), False, jnp.int32(0))
    logits = mappo.PPONet(16, 7, 0.01).apply(state.actor, mappo.actor_inputs(obs))
    np.testing.assert_array_equal(greedy, jnp.argmax(logits, -1))
    assert greedy.shape == (64, N) and greedy.dtype == jnp.int32
    again = algo.act(state, obs, jax.random.PRNGKey(9), False, jnp.int32(0))
    np.testing.assert_array_equal(greedy, again)
    a = algo.act(state, obs, jax.random.PRNGKey(1), True, jnp.int32(0))
    b = algo.act(state, obs, jax.random.PRNGKey(2), True, jnp.int32(0))
    assert a.dtype == jnp.int32 and not np.array_equal(a, b)
    assert len(np.unique(np.asarray(a))) == 7, "the near-uniform initial policy tries everything"


def test_rollout_must_split_into_minibatches():
    with pytest.raises(ValueError, match="num_minibatches"):
        mappo.make_mappo(algo_config("mappo", num_minibatches=4), EnvSpec(N, D, 7), 10,
                         num_envs=3, rollout_length=5)


def test_smoke_training_run(trained):
    _, res = trained("mappo")
    cfg = res.config
    for name, values in res.metrics.items():
        assert np.isfinite(values).all(), name
    assert res.metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    assert res.metrics["entropy"][:, -1].min() > 0
    assert res.metrics["episodes"][:, -1].min() > 0
    # arrival, and the hold accuracy after it, are NaN where no AUV comes within 100 m
    # (25-step smoke episodes from 1 km)
    undefined = ("arrival", "hold_accuracy")
    assert all(np.isfinite(v).all() for k, v in res.evaluation.items()
               if not any(u in k for u in undefined))
    assert np.isnan(res.evaluation["hold_accuracy"]).all()
    assert int(res.carry.algo.updates[0]) == cfg.num_iterations


def test_world_state_critic_trains_on_the_true_states_of_its_rollout(trained):
    """critic_state="world" (the default): the trainer stores each step's world state before
    and after the step (the final, pre-reset one at an episode end) in MAPPO's rollout, and
    training runs; without a world-state size the algorithm refuses to build."""
    _, res = trained("mappo")
    cfg = res.config
    assert cfg.algo.critic_state == "world"
    with pytest.raises(ValueError, match="state_dim"):
        mappo.make_mappo(cfg.algo, EnvSpec(4, 10, 7), 100, num_envs=2, rollout_length=4)
    assert np.isfinite(res.metrics["critic_loss"]).all()
    assert res.metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    roll = res.carry.algo.rollout  # [1 member, T, E, ...]
    n, m = 4, 2  # the smoke budget's 4v2
    assert roll.state.shape[-1] == world_state_dim(n, m) == 52
    # within an episode, a step's next_state is the following step's state
    t = roll.state.shape[1]
    not_done = np.asarray(roll.done[0, :-1]) == 0.0
    np.testing.assert_allclose(np.asarray(roll.next_state[0, :-1])[not_done],
                               np.asarray(roll.state[0, 1:])[not_done], atol=1e-6)
    # alive flags are 0/1 and energy fractions in [0, 1] (layout: 8 + M values per AUV first)
    auv = np.asarray(roll.state[0])[..., :n * (8 + m)].reshape(t, -1, n, 8 + m)
    assert set(np.unique(auv[..., 6])) <= {0.0, 1.0}
    assert (auv[..., 7] >= 0).all() and (auv[..., 7] <= 1).all()

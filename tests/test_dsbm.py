"""Unit tests of DSBM's mechanisms: Eq. 16 selection, Eq. 50 weights, resampling, soft updates,
the replay buffer and one jitted update."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxauv.algos import common, dsbm
from jaxauv.algos.common import EnvSpec, Transition, hparams_of
from jaxauv.config import AlgoConfig

N = 6


def _select(key, rewards, i, scope=None, mode="softmax"):
    scope = jnp.ones(len(rewards), bool) if scope is None else jnp.asarray(scope)
    noise = jax.random.uniform(key, (len(rewards),))
    return jax.jit(dsbm.select_auvs, static_argnames="mode")(
        noise, jnp.asarray(rewards, jnp.float32), i, scope, mode=mode)


@pytest.mark.parametrize("i", range(N))
def test_selected_set_shapes_own_and_best(i):
    rewards = jnp.asarray([-3.0, -1.0, -5.0, -0.5, -2.0, -4.0])
    best = 3
    sel = _select(jax.random.PRNGKey(i), rewards, i)
    slots = np.asarray(sel.slots)
    assert slots.shape == (3,) and bool(sel.valid.all())
    assert slots[0] == i, "the critic's own AUV is always slot 0"
    assert best in slots, "the best AUV (Eq. 15) is always selected"
    assert len(set(slots)) == 3, "no AUV selected twice"
    assert bool(sel.is_best) == (i == best)
    remaining = np.asarray(sel.remaining)
    assert remaining.sum() == N - 3 and not remaining[slots].any()


def test_random_picks_come_from_the_noise():
    rewards = jnp.asarray([-3.0, -1.0, -5.0, -0.5, -2.0, -4.0])
    picks = {int(_select(jax.random.PRNGKey(s), rewards, 0).slots[2]) for s in range(40)}
    assert picks == {1, 2, 4, 5}, "every other non-best AUV gets drawn"
    a = _select(jax.random.PRNGKey(7), rewards, 3)
    b = _select(jax.random.PRNGKey(7), rewards, 3)
    np.testing.assert_array_equal(a.slots, b.slots)
    # i is best: two random others, both from R* (never the best twice, never i)
    pairs = {tuple(sorted(np.asarray(_select(jax.random.PRNGKey(s), rewards, 3).slots[1:])))
             for s in range(60)}
    assert len(pairs) > 3 and all(3 not in p for p in pairs)


def test_scope_smaller_than_three_flags_invalid_slots():
    scope = jnp.asarray([True, True, False, False, False, False])
    sel = _select(jax.random.PRNGKey(0), jnp.asarray([-1.0, -2.0, 0.0, 0.0, 0.0, 0.0]), 1, scope)
    assert list(np.asarray(sel.valid)) == [True, True, False]
    assert not bool(sel.remaining.any()) and float(sel.weights.sum()) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-20, 5, allow_nan=False), min_size=2, max_size=8),
       st.sampled_from(["softmax", "literal"]), st.integers(0, 2**16))
def test_attention_weights_sum_to_one(rewards, mode, seed):
    rewards = jnp.asarray(rewards, jnp.float32)
    remaining = jax.random.bernoulli(jax.random.PRNGKey(seed), 0.6, rewards.shape)
    remaining = remaining.at[0].set(True)
    w = dsbm.attention_weights(rewards, remaining, mode)
    assert bool(jnp.all(jnp.isfinite(w)))
    np.testing.assert_allclose(float(w.sum()), 1.0, rtol=1e-4)
    assert float(jnp.abs(w * ~remaining).sum()) == 0.0


def test_static_selection_ablation_is_uniform_over_the_others():
    scope = jnp.asarray([True, True, False, True, True, True])
    sel = dsbm.static_selection(1, scope)
    assert list(np.asarray(sel.valid)) == [True, False, False] and int(sel.slots[0]) == 1
    np.testing.assert_allclose(sel.weights, [0.25, 0, 0, 0.25, 0.25, 0.25])
    assert not bool(sel.is_best)


def test_attention_weight_modes_order():
    rewards = jnp.asarray([-1.0, -4.0, -2.0])
    remaining = jnp.ones(3, bool)
    soft = dsbm.attention_weights(rewards, remaining, "softmax")
    literal = dsbm.attention_weights(rewards, remaining, "literal")
    assert int(jnp.argmax(soft)) == 0, "softmax favours the highest reward"
    assert int(jnp.argmax(literal)) == 1, "the literal Eq. 50 favours the lowest negative reward"
    np.testing.assert_allclose(literal, rewards / rewards.sum(), rtol=1e-6)
    zero_sum = dsbm.attention_weights(jnp.asarray([1.0, -1.0, 0.0]), remaining, "literal")
    np.testing.assert_allclose(zero_sum, [1 / 3] * 3, rtol=1e-6)


@pytest.mark.parametrize("team", ["mean", "sum"])
def test_resampling_keeps_exactly_the_top_half(team):
    b = 16
    rewards = jax.random.normal(jax.random.PRNGKey(1), (b, 4))
    batch = Transition(jnp.arange(b)[:, None, None] * jnp.ones((b, 4, 3)),
                       jnp.zeros((b, 4), jnp.int32), rewards, jnp.zeros((b, 4, 3)),
                       jnp.zeros(b), jnp.zeros(b), jnp.zeros((b, 4)), jnp.zeros((b, 4), jnp.int32))
    d2, idx = common.resample_top_half(batch, team)
    score = np.asarray(rewards.mean(-1) if team == "mean" else rewards.sum(-1))
    top = set(np.argsort(-score)[: b // 2])
    assert set(np.asarray(idx).tolist()) == top and d2.rewards.shape == (b // 2, 4)
    np.testing.assert_array_equal(d2.obs[:, 0, 0], np.asarray(idx, np.float32))
    assert score[list(top)].min() >= np.delete(score, list(top)).max()


def test_soft_update_arithmetic():
    target = {"w": jnp.full((2, 3), 2.0), "b": jnp.zeros(3)}
    online = {"w": jnp.full((2, 3), 4.0), "b": jnp.ones(3)}
    new = common.soft_update(target, online, 0.01)
    np.testing.assert_allclose(new["w"], 0.01 * 4 + 0.99 * 2, rtol=1e-6)
    np.testing.assert_allclose(new["b"], 0.01, rtol=1e-6)
    assert common.soft_update(target, online, 1.0)["w"][0, 0] == 4.0


def test_replay_buffer_wraps_and_samples_filled_part():
    example = common.example_transition(2, 3)
    buf = common.buffer_init(5, example)
    items = jax.tree.map(lambda x: jnp.stack([x + k for k in range(1, 4)]).astype(x.dtype),
                         example)
    buf = jax.jit(common.buffer_add)(buf, items)
    assert int(buf.size) == 3 and int(buf.pos) == 3
    sample = common.buffer_sample(buf, jax.random.PRNGKey(0), 64)
    assert set(np.asarray(sample.rewards[:, 0]).tolist()) <= {1.0, 2.0, 3.0}
    buf = common.buffer_add(buf, items)
    assert int(buf.size) == 5 and int(buf.pos) == 1
    np.testing.assert_array_equal(buf.data.rewards[:, 0], [3, 2, 3, 1, 2])


def test_gumbel_softmax_is_one_hot_with_gradient():
    logits = jnp.asarray([[0.5, -1.0, 2.0]])
    sample = common.gumbel_softmax(jax.random.PRNGKey(0), logits, 1.0)
    assert float(sample.sum()) == pytest.approx(1.0) and set(np.asarray(sample[0])) <= {0.0, 1.0}
    grad = jax.grad(lambda x: jnp.sum(common.gumbel_softmax(jax.random.PRNGKey(0), x, 1.0)
                                      * jnp.arange(3.0)))(logits)
    assert bool(jnp.any(grad != 0))


@pytest.fixture(scope="module")
def tiny_dsbm():
    """DSBM with one actor and one critic head per AUV (the paper's layout)."""
    # a synthetic observation without a layout: ranked by the previous step's rewards
    cfg = AlgoConfig(batch_size=16, buffer_size=64, min_buffer=16, hidden=16, feature_dim=8,
                     share_actor=False, share_critic=False, best_auv="previous")
    spec = EnvSpec(num_agents=4, obs_dim=5, num_actions=7)
    algo = dsbm.make_dsbm(cfg, spec, total_steps=100)
    hp = hparams_of(cfg).replace(lr=jnp.float32(1e-2), tau=jnp.float32(0.5))
    state = jax.jit(algo.init)(jax.random.PRNGKey(0), hp)
    items = Transition(jax.random.normal(jax.random.PRNGKey(1), (32, 4, 5)),
                       jax.random.randint(jax.random.PRNGKey(2), (32, 4), 0, 7),
                       -jax.random.uniform(jax.random.PRNGKey(3), (32, 4)),
                       jax.random.normal(jax.random.PRNGKey(4), (32, 4, 5)), jnp.zeros(32),
                       jnp.zeros(32), -jax.random.uniform(jax.random.PRNGKey(5), (32, 4)),
                       jnp.zeros((32, 4), jnp.int32))
    return algo, hp, state, items


def test_update_waits_for_min_buffer_then_learns(tiny_dsbm):
    algo, hp, state, items = tiny_dsbm
    update = jax.jit(algo.update)
    observe = jax.jit(algo.observe)
    small = observe(state, jax.tree.map(lambda x: x[:8], items))
    skipped, metrics = update(small, jax.random.PRNGKey(5), hp)
    assert int(skipped.updates) == 0 and float(metrics["critic_loss"]) == 0.0
    full = observe(state, items)
    new, metrics = update(full, jax.random.PRNGKey(5), hp)
    assert int(new.updates) == 1
    assert all(bool(jnp.isfinite(v)) for v in metrics.values()) and float(metrics["critic_loss"]) > 0
    leaves = jax.tree.leaves
    assert any(not np.array_equal(a, b) for a, b in zip(leaves(new.actor), leaves(full.actor), strict=True))
    # targets moved by exactly tau towards the updated online critics (Eq. 21)
    # (written out with tau = 0.5, not through soft_update, which the update calls)
    for target, before, online in zip(leaves(new.target_critic), leaves(full.target_critic),
                                      leaves(new.critic), strict=True):
        np.testing.assert_allclose(target, 0.5 * np.asarray(before) + 0.5 * np.asarray(online),
                                   rtol=1e-6, atol=1e-7)
    actions = algo.act(new, items.obs[:3], jax.random.PRNGKey(6), False, jnp.int32(0))
    assert actions.shape == (3, 4) and actions.dtype == jnp.int32


def test_shared_actor_is_one_network_for_every_auv(tiny_dsbm):
    _, hp, stacked_state, items = tiny_dsbm
    cfg = AlgoConfig(batch_size=16, buffer_size=64, min_buffer=16, hidden=16, feature_dim=8,
                     share_actor=True, share_critic=True, best_auv="previous")
    algo = dsbm.make_dsbm(cfg, EnvSpec(num_agents=4, obs_dim=5, num_actions=7), total_steps=100)
    state = jax.jit(algo.init)(jax.random.PRNGKey(0), hp)
    shapes = {leaf.shape for leaf in jax.tree.leaves(state.actor)}
    assert (5, 16) in shapes and not any(len(s) and s[0] == 4 for s in shapes)
    assert any(leaf.shape[0] == 4 for leaf in jax.tree.leaves(stacked_state.actor))
    obs = jax.random.normal(jax.random.PRNGKey(8), (64, 4, 5))
    obs = obs.at[:, 2].set(obs[:, 0])  # AUVs 0 and 2 see the same thing: they must act alike
    greedy = np.asarray(algo.act(state, obs, jax.random.PRNGKey(9), False, jnp.int32(0)))
    np.testing.assert_array_equal(greedy[:, 0], greedy[:, 2])
    assert (greedy[:, 0] != greedy[:, 1]).any(), "different observations, different actions"
    full = jax.jit(algo.observe)(state, items)
    new, metrics = jax.jit(algo.update)(full, jax.random.PRNGKey(5), hp)
    assert int(new.updates) == 1 and all(bool(jnp.isfinite(v)) for v in metrics.values())
    for part in ("actor", "critic"):
        assert all(not np.array_equal(a, b) for a, b in zip(
            jax.tree.leaves(getattr(new, part)), jax.tree.leaves(getattr(full, part)),
            strict=True)), part


@pytest.mark.parametrize("feature_map, share_critic", [("shared", False), ("per_critic", False),
                                                       ("shared", True)])
def test_own_action_enters_only_its_own_critic(feature_map, share_critic):
    """critic_values' own_actions shortcut equals the brute force of Eq. 23: for critic i, the
    buffer actions with row i replaced by the policy's action; no other critic sees that row."""
    n, d, a, b = 5, 4, 7, 8
    cfg = AlgoConfig(hidden=16, feature_dim=8, feature_map=feature_map, batch_size=8,
                     buffer_size=8, min_buffer=8, share_critic=share_critic, best_auv="previous")
    state = dsbm.make_dsbm(cfg, EnvSpec(n, d, a), 10).init(jax.random.PRNGKey(0), None)
    assert ("f" in state.critic) == (feature_map == "shared")
    stacked = {leaf.shape[0] == n for leaf in jax.tree.leaves(state.critic["heads"])}
    assert stacked == {not share_critic}, "one head per critic, or one for all"
    k = jax.random.split(jax.random.PRNGKey(1), 5)
    obs = jax.random.normal(k[0], (b, n, d))
    buffer_actions = jax.nn.one_hot(jax.random.randint(k[1], (b, n), 0, a), a)
    policy_actions = jax.nn.one_hot(jax.random.randint(k[2], (b, n), 0, a), a)
    rewards = -jax.random.uniform(k[3], (b, n))
    noise = jax.random.uniform(k[4], (b, n, n))
    per_critic = jax.vmap(dsbm.select_auvs, in_axes=(0, None, 0, None))
    sel = jax.vmap(per_critic, in_axes=(0, 0, None, None))(noise, rewards, jnp.arange(n),
                                                            jnp.ones(n, bool))
    q = jax.jit(dsbm.critic_values, static_argnums=0)
    shortcut = np.asarray(q(cfg, state.critic, obs, buffer_actions, sel, policy_actions))
    for i in range(n):
        mixed = buffer_actions.at[:, i].set(policy_actions[:, i])
        brute = np.asarray(q(cfg, state.critic, obs, mixed, sel))
        np.testing.assert_allclose(shortcut[:, i], brute[:, i], rtol=1e-5, atol=1e-6)
    plain = np.asarray(q(cfg, state.critic, obs, buffer_actions, sel))
    assert np.abs(plain - shortcut).max() > 1e-4, "the own action must change Q_i"


def test_local_scope_selects_within_the_samples_formation():
    """The local scope comes from the transition's formation (data, not observation offsets):
    a critic draws only alive AUVs of its own formation, and DSBM needs no layout for it."""
    from jaxauv.algos.dsbm import select_auvs
    from jaxauv.hierarchy import critic_mask

    formation = jnp.asarray([1, 0, 1, 1, -1, 0])  # AUV 4 failed
    scope = np.asarray(critic_mask(formation, "local")[0])
    assert scope.tolist() == [True, False, True, True, False, False]
    for k in range(8):  # a local-scope critic selects only its formation-mates
        sel = select_auvs(jax.random.uniform(jax.random.PRNGKey(k), (6,)), jnp.arange(6.0), 0,
                          jnp.asarray(scope))
        slots = np.asarray(sel.slots)[np.asarray(sel.valid)]
        assert slots[0] == 0 and scope[slots].all()
        assert not np.asarray(sel.remaining)[~scope].any()
    cfg = AlgoConfig(critic_scope="local", batch_size=8, buffer_size=64, min_buffer=8,
                     best_auv="previous")
    algo = dsbm.make_dsbm(cfg, EnvSpec(6, 5, 7), 10)  # no ObservationLayout needed
    hp = hparams_of(cfg).replace(lr=jnp.float32(1e-3), tau=jnp.float32(0.01))
    state = algo.init(jax.random.PRNGKey(0), hp)
    items = Transition(jax.random.normal(jax.random.PRNGKey(1), (16, 6, 5)),
                       jnp.zeros((16, 6), jnp.int32), -jnp.ones((16, 6)),
                       jax.random.normal(jax.random.PRNGKey(2), (16, 6, 5)), jnp.zeros(16),
                       jnp.zeros(16), -jnp.ones((16, 6)), jnp.broadcast_to(formation, (16, 6)))
    _, metrics = algo.update(algo.observe(state, items), jax.random.PRNGKey(3), hp)
    assert np.isfinite(float(metrics["critic_loss"])) and float(metrics["critic_loss"]) > 0
    with pytest.raises(ValueError, match="critic_scope"):
        AlgoConfig(critic_scope="global").validate()


def test_best_auv_comes_from_rewards_before_the_action():
    """The default selection ranks AUVs by the previous step's rewards, so Q(o, a)'s inputs
    (slots, is-best flag, Eq. 50 weights) do not change when only the outcome r changes; the
    literal "outcome" rule's do (the leak)."""
    b, n = 64, 4
    k = jax.random.split(jax.random.PRNGKey(3), 3)
    prev = -jax.random.uniform(k[0], (b, n))
    outcome = -jax.random.uniform(k[1], (b, n))
    other_outcome = outcome[:, ::-1]  # same values, the best AUV moved
    scope = jnp.ones((n,), bool)

    def picks(batch, rule):
        scores, _ = dsbm.selection_rewards(batch, rule)
        return jax.vmap(lambda u, r: dsbm.select_auvs(u, r, 0, scope))(
            jax.random.uniform(k[2], (b, n)), scores)

    def batch(rewards):
        return Transition(jnp.zeros((b, n, 3)), jnp.zeros((b, n), jnp.int32), rewards,
                          jnp.zeros((b, n, 3)), jnp.zeros(b), jnp.zeros(b), prev,
                          jnp.zeros((b, n), jnp.int32))

    fair = [picks(batch(r), "previous") for r in (outcome, other_outcome)]
    for leaf_a, leaf_b in zip(jax.tree.leaves(fair[0]), jax.tree.leaves(fair[1]), strict=True):
        np.testing.assert_array_equal(leaf_a, leaf_b)
    np.testing.assert_array_equal(fair[0].is_best, np.argmax(prev, -1) == 0)
    leaky = [picks(batch(r), "outcome") for r in (outcome, other_outcome)]
    assert np.any(np.asarray(leaky[0].is_best) != np.asarray(leaky[1].is_best))
    np.testing.assert_array_equal(leaky[0].is_best, np.argmax(outcome, -1) == 0)
    with pytest.raises(ValueError, match="best_auv"):
        AlgoConfig(best_auv="hindsight").validate()

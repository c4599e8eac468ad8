"""Tests of MADDPG, MATD3 and MADDPG-SAC: the centralised critic input, MATD3's clipped double-Q
target, target-policy smoothing and policy delay, MADDPG-SAC's soft target and temperature, one
jitted update of each, and a smoke-budget training run of each."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.algos import common, maddpg, maddpg_sac, matd3
from jaxauv.algos.common import EnvSpec, HParams, Transition, hparams_of
from jaxauv.config import AlgoConfig, algo_config

SPEC = EnvSpec(num_agents=3, obs_dim=4, num_actions=7)
# per-agent actors and critics (stacked [N]): several tests give each agent its own constant
# output
TINY = {"batch_size": 16, "buffer_size": 64, "min_buffer": 16, "hidden": 16, "share_actor": False,
        "share_critic": False}


def hp(name: str) -> HParams:
    """``name``'s hyperparameter leaves (its tunable knobs at their defaults), lr 1e-2, tau 0.5."""
    return hparams_of(algo_config(name)).replace(lr=jnp.float32(1e-2), tau=jnp.float32(0.5))
BUILDERS = {"maddpg": maddpg.make_maddpg, "matd3": matd3.make_matd3,
            "maddpg_sac": maddpg_sac.make_maddpg_sac}


def _batch(b: int, seed: int = 0, terminated=None) -> Transition:
    k = jax.random.split(jax.random.PRNGKey(seed), 4)
    n, d, a = SPEC.num_agents, SPEC.obs_dim, SPEC.num_actions
    term = jnp.zeros(b) if terminated is None else jnp.asarray(terminated, jnp.float32)
    return Transition(jax.random.normal(k[0], (b, n, d)), jax.random.randint(k[1], (b, n), 0, a),
                      -jax.random.uniform(k[2], (b, n)), jax.random.normal(k[3], (b, n, d)),
                      term, term, jnp.zeros((b, n)), jnp.zeros((b, n), jnp.int32))


def _constant_output(params, values):
    """Stacked MLP params whose output ignores the input: zero last kernel, last bias
    ``values`` (shaped like that bias, or without its width-1 last axis)."""
    last = dict(params["params"]["Dense_2"])
    last["kernel"] = jnp.zeros_like(last["kernel"])
    last["bias"] = jnp.asarray(values, jnp.float32).reshape(last["bias"].shape)
    return {"params": {**params["params"], "Dense_2": last}}


def _changed(a, b) -> bool:
    return any(not np.array_equal(x, y) for x, y in
               zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


def _cfg(name: str) -> AlgoConfig:
    return algo_config(name, **TINY, **({"policy_delay": 3} if name == "matd3" else {}))


def _ac(name: str) -> maddpg.ActorCritic:
    return maddpg.ActorCritic(_cfg(name), SPEC, 100)


@pytest.fixture(scope="module")
def tiny():
    """``name -> (algo, jitted update, empty state, state with 32 items)``, built once each
    (the mechanism tests also take their network parameters from these states, since
    initialising networks costs several seconds of compilation here)."""
    cache = {}

    def get(name):
        if name not in cache:
            algo = BUILDERS[name](_cfg(name), SPEC, total_steps=100)
            state = algo.init(jax.random.PRNGKey(0), hp(name))
            cache[name] = (algo, jax.jit(algo.update), state, algo.observe(state, _batch(32)))
        return cache[name]

    return get


# ------------------------------------------------------------------------------ MADDPG
def test_centralised_critic_sees_every_agents_observation_and_action(tiny):
    ac, params = _ac("maddpg"), tiny("maddpg")[2].critic
    batch = _batch(2)
    actions = jax.nn.one_hot(batch.actions, 7)
    # every per-AUV critic reads all observations, then all actions, in index order
    x = jnp.concatenate([common.critic_observations(batch.obs, None, "observations", False),
                         common.critic_actions(actions, False)], -1)
    for i in range(3):
        np.testing.assert_array_equal(x[:, i], jnp.concatenate([batch.obs.reshape(2, -1),
                                                                actions.reshape(2, -1)], -1))
    q = ac.q(params, batch.obs, actions)
    assert q.shape == (2, 3)
    for j in range(3):
        other_action = actions.at[:, j].set(jax.nn.one_hot((batch.actions[:, j] + 1) % 7, 7))
        other_obs = batch.obs.at[:, j].add(1.0)
        # every critic Q_i, i != j included, reacts to agent j's action and observation
        assert bool(jnp.all(jnp.abs(ac.q(params, batch.obs, other_action) - q) > 1e-6))
        assert bool(jnp.all(jnp.abs(ac.q(params, other_obs, actions) - q) > 1e-6))
    # critic-specific joint actions whose own and others' actions agree are the shared form
    np.testing.assert_allclose(ac.q(params, batch.obs, common.OwnActions(actions, actions)),
                               q, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("own_slot_first", [False, True])
def test_policy_action_inputs_replace_only_the_own_action(own_slot_first):
    taken = jax.nn.one_hot(jax.random.randint(jax.random.PRNGKey(0), (2, 3), 0, 7), 7)
    relaxed = jnp.full((2, 3, 7), 0.5)
    rows = np.asarray(common.critic_actions(maddpg.policy_action_inputs(relaxed, taken),
                                            own_slot_first)).reshape(2, 3, 3, 7)
    for i in range(3):  # critic i's row: slot j holds agent (i + j) % 3 own-first
        for j in range(3):
            agent = (i + j) % 3 if own_slot_first else j
            expected = relaxed[:, agent] if agent == i else taken[:, agent]
            np.testing.assert_array_equal(rows[:, i, j], expected)


# ------------------------------------------------------------------------------ MATD3
def test_twin_target_is_reward_plus_discounted_min_of_twins(tiny):
    ac = _ac("matd3")
    consts = jnp.asarray([[1.0, 5.0, -2.0], [3.0, 2.0, -1.0]])  # [twin, agent]
    target_critic = _constant_output(tiny("matd3")[2].critic, consts)
    batch = _batch(4, terminated=[0.0, 1.0, 0.0, 0.0])
    next_actions = jax.nn.one_hot(batch.actions, 7)
    y = matd3.twin_target(ac, target_critic, batch, next_actions)
    min_twin = jnp.asarray([1.0, 2.0, -2.0])
    expected = batch.rewards + 0.95 * (1.0 - batch.terminated)[:, None] * min_twin
    np.testing.assert_allclose(y, expected, rtol=1e-6, atol=1e-6)


def test_smoothing_swaps_only_the_own_target_action_at_the_rate(tiny):
    # a near-deterministic target actor (always action 0); 30% of the own actions get replaced
    ac = _ac("matd3")
    actor = _constant_output(tiny("matd3")[2].actor,
                             jnp.broadcast_to(jnp.asarray([50.0] + [0.0] * 6), (3, 7)))
    obs = jax.random.normal(jax.random.PRNGKey(5), (4000, 3, 4))
    smoothed = matd3.smoothed_target_actions(ac, actor, obs, jax.random.PRNGKey(6), 0.3)
    # [critic, sample, agent, action]: critic i's view of every agent's target action
    joint = np.asarray(common.critic_actions(smoothed, False)).reshape(4000, 3, 3, 7)
    joint = joint.transpose(1, 0, 2, 3)
    # every row is exactly one-hot: the critics are never queried off the actions they learn on
    assert set(np.unique(joint)) == {0.0, 1.0} and np.all(joint.sum(-1) == 1.0)
    chosen = joint.argmax(-1)  # [critic, sample, agent]
    own = chosen[np.arange(3), :, np.arange(3)]  # [critic, sample]: critic i's agent i
    # P(action != 0) = 0.3 * 6/7 (a random swap can draw action 0 again): binomial, 12000 draws
    assert abs(float(np.mean(own != 0)) - 0.3 * 6 / 7) < 0.015
    others = chosen.transpose(0, 2, 1)[~np.eye(3, dtype=bool)]  # [critic, agent != critic]
    assert (others == 0).all()
    counts = np.bincount(own[own != 0], minlength=7)[1:]
    assert counts.min() > 0.8 * counts.mean()  # the swaps are uniform over the other actions
    unsmoothed = matd3.smooth_one_hot(jax.random.PRNGKey(1), jnp.eye(7), 0.0)
    np.testing.assert_array_equal(unsmoothed, np.eye(7))


def test_actor_and_targets_change_only_every_policy_delay_updates(tiny):
    _, update, _, state = tiny("matd3")  # policy_delay=3
    for t in range(1, 7):
        new, metrics = update(state, jax.random.PRNGKey(10 + t), hp("matd3"))
        delayed = t % 3 == 0
        assert _changed(new.critic, state.critic), "the twin critics learn every update"
        assert _changed(new.actor, state.actor) == delayed, t
        assert _changed(new.target_actor, state.target_actor) == delayed, t
        assert _changed(new.target_critic, state.target_critic) == delayed, t
        assert (float(metrics["actor_loss"]) != 0.0) == (t >= 3), "latest actor loss reported"
        state = new
    assert int(state.updates) == 6


# ------------------------------------------------------------------------------ MADDPG-SAC
def test_soft_target_subtracts_the_entropy_term(tiny):
    ac, state = _ac("maddpg_sac"), tiny("maddpg_sac")[2]
    critic = _constant_output(state.critic, jnp.asarray([1.0, -2.0, 0.5]))
    uniform = _constant_output(state.actor, jnp.zeros((3, 7)))
    alpha = jnp.asarray([0.1, 0.2, 0.3])
    batch = _batch(4, terminated=[0.0, 0.0, 1.0, 0.0])
    y = maddpg_sac.soft_target(ac, uniform, critic, alpha, batch, jax.random.PRNGKey(9))
    # log pi'(a') = -log 7 for a uniform target policy, whatever a' was drawn
    soft_q = jnp.asarray([1.0, -2.0, 0.5]) + alpha * jnp.log(7.0)
    expected = batch.rewards + 0.95 * (1.0 - batch.terminated)[:, None] * soft_q
    np.testing.assert_allclose(y, expected, rtol=1e-5, atol=1e-6)


def test_temperature_moves_toward_the_target_entropy(tiny):
    _, update, _, state = tiny("maddpg_sac")
    target = 0.5 * np.log(7)  # the default target_entropy_ratio
    for bias, direction in ((jnp.zeros(7), -1.0), (jnp.asarray([30.0] + [0.0] * 6), 1.0)):
        policy = state.replace(actor=_constant_output(state.actor, jnp.broadcast_to(bias, (3, 7))))
        new, metrics = update(policy, jax.random.PRNGKey(11), hp("maddpg_sac"))
        entropy = float(metrics["entropy"])
        assert (entropy - target) * direction < 0, "uniform is above the target, peaked below"
        step = np.asarray(new.log_alpha - policy.log_alpha)
        assert (step * direction > 0).all(), f"alpha must {'rise' if direction > 0 else 'fall'}"
    np.testing.assert_allclose(np.exp(np.asarray(state.log_alpha)), 0.1, rtol=1e-6)


# ------------------------------------------------------------------------------ all three
@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_one_jitted_update_learns_and_skips_until_min_buffer(tiny, name):
    algo, update, empty, full = tiny(name)
    small = algo.observe(empty, _batch(8))
    skipped, zeros = update(small, jax.random.PRNGKey(5), hp(name))
    assert int(skipped.updates) == 0 and all(float(v) == 0.0 for v in zeros.values())
    new, metrics = update(full, jax.random.PRNGKey(5), hp(name))
    assert set(metrics) == set(zeros) and {"critic_loss", "actor_loss", "q_mean"} <= set(metrics)
    assert int(new.updates) == 1 and float(metrics["critic_loss"]) > 0
    assert all(bool(jnp.isfinite(v)) for v in metrics.values())
    assert _changed(new.critic, full.critic)
    if name != "matd3":  # MATD3's delayed actor is covered above
        assert _changed(new.actor, full.actor)
        expected = common.soft_update(full.target_critic, new.critic, 0.5)
        for a, b in zip(jax.tree.leaves(new.target_critic), jax.tree.leaves(expected),
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
    obs = _batch(5).obs
    greedy = algo.act(new, obs, jax.random.PRNGKey(6), False, jnp.int32(0))
    logits = _ac(name).logits(new.actor, obs)
    np.testing.assert_array_equal(greedy, jnp.argmax(logits, -1))
    explored = algo.act(new, obs, jax.random.PRNGKey(6), True, jnp.int32(0))
    assert explored.dtype == jnp.int32 and explored.shape == (5, 3)
    assert int(explored.min()) >= 0 and int(explored.max()) < 7


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_smoke_training_run(name, trained):
    _, res = trained(name)
    for key, values in res.metrics.items():
        assert np.isfinite(values).all(), key
    assert res.metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    assert np.isfinite(res.evaluation["distance"]).all()
    assert np.isfinite(res.evaluation["return"]).all()


@pytest.mark.parametrize("name", ["maddpg", "matd3", "maddpg_sac", "masac", "maac"])
def test_shared_actor_serves_every_agent(name):
    """share_actor: one unstacked actor; agents that see the same observation act alike, and
    the others need not."""
    from jaxauv.algos import REGISTRY

    cfg = algo_config(name, **{**TINY, "share_actor": True})
    algo = REGISTRY[name](cfg, SPEC, 100)
    state = algo.init(jax.random.PRNGKey(0), hp(name))
    assert all(leaf.shape[0] != SPEC.num_agents for leaf in jax.tree.leaves(state.actor)), \
        "no per-agent stack"
    obs = jax.random.normal(jax.random.PRNGKey(1), (64, SPEC.num_agents, SPEC.obs_dim))
    obs = obs.at[:, 2].set(obs[:, 0])
    greedy = np.asarray(jax.jit(algo.act, static_argnums=3)(state, obs, jax.random.PRNGKey(2),
                                                            False, jnp.int32(0)))
    np.testing.assert_array_equal(greedy[:, 0], greedy[:, 2])
    assert (greedy[:, 0] != greedy[:, 1]).any()


# ------------------------------------------------------------------------------ shared critic
def test_own_first_orders_every_agents_view_cyclically():
    x = jnp.arange(2 * 4 * 3).reshape(2, 4, 3)
    out = np.asarray(common.own_first(x))
    assert out.shape == (2, 4, 4, 3)
    for i in range(4):
        for j in range(4):
            np.testing.assert_array_equal(out[:, i, j], np.asarray(x)[:, (i + j) % 4])


def test_shared_critic_input_puts_the_own_agent_first_in_both_action_forms():
    batch = _batch(2)
    actions = jax.nn.one_hot(batch.actions, 7)
    obs = np.asarray(batch.obs)

    def shared_input(acts):
        return np.asarray(jnp.concatenate([
            common.critic_observations(batch.obs, None, "observations", True),
            common.critic_actions(acts, True)], -1))

    x = shared_input(actions)
    assert x.shape == (2, 3, 3 * 4 + 3 * 7)
    for i in range(3):
        order = [(i + j) % 3 for j in range(3)]
        np.testing.assert_array_equal(x[:, i, :12], obs[:, order].reshape(2, -1))
        np.testing.assert_array_equal(x[:, i, 12:], np.asarray(actions)[:, order].reshape(2, -1))
    # critic-specific joint actions: critic i reads its own relaxed action, then the others'
    y = shared_input(maddpg.policy_action_inputs(jnp.full((2, 3, 7), 0.5), actions))
    for i in range(3):
        order = [(i + j) % 3 for j in range(1, 3)]
        assert (y[:, i, 12:19] == 0.5).all(), "the own (relaxed) action in slot 0"
        np.testing.assert_array_equal(y[:, i, 19:], np.asarray(actions)[:, order]
                                      .reshape(2, -1))


def test_critic_states_read_the_world_state_and_the_own_observation():
    obs = jax.random.normal(jax.random.PRNGKey(0), (2, 3, 4))
    world = jax.random.normal(jax.random.PRNGKey(1), (2, 5))
    w = np.asarray(common.critic_observations(obs, world, "world", True))
    ow = np.asarray(common.critic_observations(obs, world, "own_world", False))
    for i in range(3):
        np.testing.assert_array_equal(w[:, i], world)
        np.testing.assert_array_equal(ow[:, i], np.concatenate([obs[:, i], world], -1))
    with pytest.raises(ValueError, match="world state"):
        common.critic_observations(obs, None, "world", True)


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_shared_critic_is_one_network_equivariant_to_relabelling_agents(name):
    """share_critic: the critic parameters carry no per-agent axis, and relabelling the agents
    (a cyclic shift) shifts the Q values with them, as a per-agent stack would not."""
    cfg = algo_config(name, **{**TINY, "share_critic": True})
    ac = maddpg.ActorCritic(cfg, SPEC, 100)
    params = ac.init_critic(jax.random.PRNGKey(3))
    per_agent = _ac(name).init_critic(jax.random.PRNGKey(3))
    assert all(leaf.shape[0] == 3 for leaf in jax.tree.leaves(per_agent))
    assert all(leaf.ndim <= 2 and leaf.shape[0] != 3 for leaf in jax.tree.leaves(params))
    batch = _batch(4)
    actions = jax.nn.one_hot(batch.actions, 7)
    q = np.asarray(ac.q(params, batch.obs, actions))
    shifted = np.asarray(ac.q(params, jnp.roll(batch.obs, 1, 1), jnp.roll(actions, 1, 1)))
    np.testing.assert_allclose(shifted, np.roll(q, 1, 1), rtol=1e-5, atol=1e-6)
    assert not np.allclose(q[:, 0], q[:, 1]), "agents with different inputs get different Q"
    algo = BUILDERS[name](cfg, SPEC, total_steps=100)
    state = algo.observe(algo.init(jax.random.PRNGKey(0), hp(name)), _batch(32))
    new, metrics = jax.jit(algo.update)(state, jax.random.PRNGKey(5), hp(name))
    assert int(new.updates) == 1 and all(bool(jnp.isfinite(v)) for v in metrics.values())
    assert _changed(new.critic, state.critic)


def test_maddpg_with_dsr_takes_a_second_critic_step_on_the_top_half(tiny):
    """resample=True (the cross-ablation "MADDPG with DSR"): the update reports the D2 loss and
    its critic differs from the one-step update from the same state and key."""
    _, update, _, full = tiny("maddpg")
    cfg = algo_config("maddpg", **TINY, resample=True)
    algo = maddpg.make_maddpg(cfg, SPEC, total_steps=100)
    new, metrics = jax.jit(algo.update)(full, jax.random.PRNGKey(5), hp("maddpg"))
    plain, plain_metrics = update(full, jax.random.PRNGKey(5), hp("maddpg"))
    assert "critic_loss_d2" in metrics and "critic_loss_d2" not in plain_metrics
    assert float(metrics["critic_loss_d2"]) > 0
    np.testing.assert_allclose(metrics["critic_loss"], plain_metrics["critic_loss"], rtol=1e-6)
    assert _changed(new.critic, plain.critic)


def test_straight_through_actor_step_moves_each_policy_toward_the_critics_best_action(tiny):
    """With a critic that pays agent i for action 3 only, repeated actor steps (the
    deterministic policy gradient through the straight-through Gumbel sample) raise every
    agent's probability of action 3."""
    ac, state = _ac("maddpg"), tiny("maddpg")[3]
    batch = _batch(64)
    pay = jax.nn.one_hot(3, 7)

    def q_fn(obs, actions, world):  # critic i pays its own action a_i = 3
        return jnp.einsum("bna,a->bn", actions.own, pay)

    params, opt = state.actor, state.actor_opt
    before = jax.nn.softmax(ac.logits(params, batch.obs))[..., 3].mean(0)
    step = jax.jit(lambda p, o, k: ac.actor_step(q_fn, p, o, batch, k, jnp.float32(1e-2))[:2])
    for t in range(30):
        params, opt = step(params, opt, jax.random.PRNGKey(t))
    after = jax.nn.softmax(ac.logits(params, batch.obs))[..., 3].mean(0)
    assert (np.asarray(after) > np.asarray(before) + 0.2).all(), (before, after)


# ------------------------------------------------------------------------------ mean-field critic
def _mean_field_by_hand(params, obs: np.ndarray, actions: np.ndarray, i: int) -> np.ndarray:
    """``Q_i`` of a :class:`MeanFieldCritic` from its parameters in numpy: the MLP on agent i's
    ``(o_i, a_i)`` beside the mean over the other agents of ``relu(W_f [o_k, a_k] + b_f)``."""
    p = jax.tree.map(np.asarray, params["params"])
    pairs = np.concatenate([obs, actions], -1)
    others = [k for k in range(obs.shape[1]) if k != i]
    features = np.maximum(pairs[:, others] @ p["f"]["kernel"] + p["f"]["bias"], 0).mean(1)
    h = np.concatenate([pairs[:, i], features], -1)
    for layer in ("Dense_0", "Dense_1"):
        h = np.maximum(h @ p["q"][layer]["kernel"] + p["q"][layer]["bias"], 0)
    return h @ p["q"]["Dense_2"]["kernel"] + p["q"]["Dense_2"]["bias"]


@pytest.mark.parametrize("share_critic", [True, False])
def test_mean_field_critic_reads_the_own_pair_and_the_mean_of_the_others(share_critic):
    cfg = algo_config("maddpg", **{**TINY, "share_critic": share_critic,
                                   "critic_encoder": "mean_field", "feature_dim": 8})
    ac = maddpg.ActorCritic(cfg, SPEC, 100)
    params = ac.init_critic(jax.random.PRNGKey(7))
    batch = _batch(4)
    obs, actions = batch.obs, jax.nn.one_hot(batch.actions, 7)
    q = np.asarray(ac.q(params, obs, actions))
    for i in range(3):
        own = params if share_critic else jax.tree.map(lambda x, i=i: x[i], params)
        np.testing.assert_allclose(q[:, i], _mean_field_by_hand(
            own, np.asarray(obs), np.asarray(actions), i)[:, 0], rtol=1e-4, atol=1e-5)
    # Q_0 does not see the order of agents 1 and 2 (a concatenating critic would), but it does
    # see their inputs
    swap = jnp.asarray([0, 2, 1])
    np.testing.assert_allclose(np.asarray(ac.q(params, obs[:, swap], actions[:, swap]))[:, 0],
                               q[:, 0], rtol=1e-5, atol=1e-6)
    moved = np.asarray(ac.q(params, obs.at[:, 1].add(1.0), actions))
    assert np.all(np.abs(moved[:, 0] - q[:, 0]) > 1e-6)
    # critic-specific joint actions: critic i reads its own action and the others' actions
    own_actions = jax.nn.one_hot(jax.random.randint(jax.random.PRNGKey(9), (4, 3), 0, 7), 7)
    q_per_critic = np.asarray(ac.q(params, obs, common.OwnActions(own_actions, actions)))
    for i in range(3):
        own = params if share_critic else jax.tree.map(lambda x, i=i: x[i], params)
        seen = np.asarray(actions).copy()
        seen[:, i] = own_actions[:, i]
        np.testing.assert_allclose(q_per_critic[:, i], _mean_field_by_hand(
            own, np.asarray(obs), seen, i)[:, 0], rtol=1e-4, atol=1e-5)


def test_mean_field_soft_critic_reads_masacs_row_with_the_own_action_hidden():
    from jaxauv.algos import masac

    cfg = algo_config("masac", hidden=16, critic_encoder="mean_field", feature_dim=8)
    net = common.flat_critic(cfg, SPEC, SPEC.num_actions)
    batch = _batch(4)
    actions = jax.nn.one_hot(batch.actions, 7)
    x = masac.critic_inputs(batch.obs, actions, common.own_first_rows(cfg))
    params = net.init(jax.random.PRNGKey(2), x[:, 0])
    q = np.asarray(net.apply(params, x))  # [B, N, A]: one value per own action
    hidden_own = np.asarray(actions).copy()
    for i in range(3):
        mask = hidden_own.copy()
        mask[:, i] = 0.0
        np.testing.assert_allclose(q[:, i], _mean_field_by_hand(
            params, np.asarray(batch.obs), mask, i), rtol=1e-4, atol=1e-5)


def test_the_mean_field_critic_is_an_option_of_the_flat_critics_only():
    for name in ("maddpg", "matd3", "masac", "maddpg_sac"):
        algo_config(name, critic_encoder="mean_field").validate()
    for name in ("dsbm", "maac", "mappo"):
        with pytest.raises(ValueError, match="critic_encoder.*would ignore it"):
            algo_config(name, critic_encoder="mean_field").validate()
    with pytest.raises(ValueError, match="needs critic_state='observations'"):
        algo_config("maddpg", critic_encoder="mean_field", critic_state="world").validate()
    with pytest.raises(ValueError, match="must be one of"):
        algo_config("maddpg", critic_encoder="attention").validate()
    with pytest.raises(ValueError, match="feature_dim.*mean_field' only"):
        algo_config("matd3", feature_dim=8).validate()
    with pytest.raises(ValueError, match="at least 2"):
        common.flat_critic(algo_config("maddpg", critic_encoder="mean_field"),
                           EnvSpec(1, 4, 7), 1)
    # summaries record the encoder in their layout, and the docs show it
    from jaxauv.config import budget
    from jaxauv.study import cells, summary

    cfg = budget("smoke", algo="matd3")
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, critic_encoder="mean_field"))
    layout = summary.layout_of(cfg)
    assert layout["critic_encoder"] == "mean_field"
    assert cells.layout_text(layout) == "shared actor, shared critic, critic on observations, " \
        "mean-field critic"
    assert summary.layout_of(budget("smoke", algo="dsbm"))["critic_encoder"] is None


def test_shared_mean_field_soft_critics_of_every_agent_at_once_match_their_rows():
    """MASAC's shared mean-field twins, evaluated for every agent at once
    (:meth:`MeanFieldCritic.agents`), give the Q values of the rows with the own action hidden."""
    from jaxauv.algos import masac

    cfg = algo_config("masac", hidden=16, critic_encoder="mean_field", feature_dim=8)
    net = common.flat_critic(cfg, SPEC, SPEC.num_actions)
    batch = _batch(4)
    actions = jax.nn.one_hot(batch.actions, 7)
    x = masac.critic_inputs(batch.obs, actions, common.own_first_rows(cfg))
    twins = common.init_stacked(net, jax.random.PRNGKey(3), 2, x[:, 0])
    q = np.asarray(masac.twin_soft_q(cfg, net, twins, batch.obs, actions, None))
    assert q.shape == (2, 4, 3, 7)
    for twin in range(2):
        params = jax.tree.map(lambda leaf, t=twin: leaf[t], twins)
        np.testing.assert_allclose(q[twin], np.asarray(net.apply(params, x)), rtol=1e-4,
                                   atol=1e-5)

"""Mechanism tests of MASAC (soft target, temperature tuning, centralised critic input) and MAAC
(attention over the other agents, the counterfactual advantage baseline); one jitted update and
a smoke training run of each."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.algos import common, maac, masac
from jaxauv.algos.common import EnvSpec, Transition, hparams_of
from jaxauv.config import algo_config, budget

SPEC = EnvSpec(num_agents=3, obs_dim=5, num_actions=7)


# ------------------------------------------------------------------------------ MASAC
def test_soft_target_matches_hand_computation():
    probs = np.array([[[0.2, 0.3, 0.5], [0.6, 0.3, 0.1]]])  # [B=1, N=2, A=3]
    q1 = np.array([[[1.0, -2.0, 0.5], [0.0, 3.0, -1.0]]])
    q2 = np.array([[[0.5, -1.0, 2.0], [1.0, 2.0, -4.0]]])
    rewards, alpha, gamma = np.array([[-0.3, -0.7]]), np.array([0.1, 0.4]), 0.9
    args = (jnp.asarray(rewards, jnp.float32), jnp.zeros(1), jnp.log(jnp.asarray(probs,
            jnp.float32)), jnp.asarray(q1, jnp.float32), jnp.asarray(q2, jnp.float32),
            jnp.asarray(alpha, jnp.float32))
    expected = np.zeros((1, 2))
    for i in range(2):
        value = sum(probs[0, i, k] * (min(q1[0, i, k], q2[0, i, k])
                                      - alpha[i] * math.log(probs[0, i, k])) for k in range(3))
        expected[0, i] = rewards[0, i] + gamma * value
    np.testing.assert_allclose(masac.soft_target(*args, gamma), expected, rtol=1e-5)
    terminated = masac.soft_target(args[0], jnp.ones(1), *args[2:], gamma)
    np.testing.assert_allclose(terminated, rewards, rtol=1e-6)  # no bootstrap past termination


@pytest.mark.parametrize("entropy, direction", [(1.5, -1.0), (0.2, 1.0)])
def test_temperature_moves_toward_target_entropy(entropy, direction):
    """Target 0.5 log 7 ~ 0.97: alpha falls when the entropy is above it, rises below."""
    target = 0.5 * math.log(7)
    log_alpha = jnp.full((2,), math.log(0.1))
    entropies = jnp.full((4, 2), entropy)
    grad = jax.grad(masac.temperature_loss)(log_alpha, entropies, target)
    np.testing.assert_allclose(grad, entropy - target, rtol=1e-5)
    opt = common.make_optimizer(0.0)
    new, _ = common.apply_updates(opt, log_alpha, opt.init(log_alpha), grad, jnp.float32(0.1))
    assert np.all(np.sign(np.asarray(new - log_alpha)) == direction)


def test_critic_inputs_hide_only_the_own_action():
    obs = jax.random.normal(jax.random.PRNGKey(0), (2, 3, 5))
    one_hot = jax.nn.one_hot(jnp.asarray([[1, 4, 6], [0, 0, 2]]), 7)
    x = np.asarray(masac.critic_inputs(obs, one_hot))  # [B, N, N D + N A]
    assert x.shape == (2, 3, 3 * 5 + 3 * 7)
    for i in range(3):
        np.testing.assert_array_equal(x[:, i, :15], np.asarray(obs).reshape(2, 15))
        acts = x[:, i, 15:].reshape(2, 3, 7)
        assert not acts[:, i].any(), "critic i never sees its own action"
        others = [j for j in range(3) if j != i]
        np.testing.assert_array_equal(acts[:, others], np.asarray(one_hot)[:, others])


def test_policy_acts_greedy_or_by_sampling():
    policy = masac.CategoricalPolicy(hidden=8, num_actions=7)
    params = policy.init(jax.random.PRNGKey(0), 3, 5)
    obs = jax.random.normal(jax.random.PRNGKey(1), (400, 3, 5))

    @jax.jit
    def run(params, obs, key):
        pi = policy.distribution(params, obs)
        return (policy.act(params, obs, key, explore=False), policy.act(params, obs, key, True),
                policy.logits(params, obs), pi.probs, pi.entropy())

    greedy, sampled, logits, probs, entropy = run(params, obs, jax.random.PRNGKey(2))
    np.testing.assert_array_equal(greedy, jnp.argmax(logits, -1))
    assert sampled.dtype == jnp.int32 and 0 < float(jnp.mean(sampled != greedy)) < 1
    np.testing.assert_allclose(probs.sum(-1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(entropy, -jnp.sum(probs * jnp.log(probs), -1), rtol=1e-4)


# ------------------------------------------------------------------------------ MAAC
@pytest.mark.parametrize("seed", range(3))
def test_attention_weights_cover_only_the_others(seed):
    q, k, v = jax.random.normal(jax.random.PRNGKey(seed), (3, 2, 5, 4, 3)) * 3.0  # [B, N, H, d]
    x, weights, logits = jax.jit(maac.attend)(q, k, v)
    w = np.asarray(weights)  # [B, H, N, N]
    assert x.shape == (2, 5, 12) and w.shape == (2, 4, 5, 5)
    assert (w >= 0).all()
    np.testing.assert_array_equal(np.diagonal(w, axis1=-2, axis2=-1), 0.0)
    np.testing.assert_allclose(w.sum(-1), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(np.diagonal(np.asarray(logits), axis1=-2, axis2=-1), 0.0)
    # agent 0's head 0 reads the weighted values of agents 1..4
    manual = np.einsum("j,jd->d", w[0, 0, 0], np.asarray(v)[0, :, 0])
    np.testing.assert_allclose(np.asarray(x)[0, 0, :3], manual, rtol=1e-5, atol=1e-6)


def test_critic_ignores_own_action_and_attends_to_others():
    net = maac.AttentionCritic(hidden=16, heads=4, num_actions=7)
    obs = jax.random.normal(jax.random.PRNGKey(1), (2, 3, 5))
    base = jax.nn.one_hot(jnp.asarray([[0, 1, 2], [3, 4, 5]]), 7)
    moved = jax.nn.one_hot(jnp.asarray([[6, 1, 2], [0, 4, 5]]), 7)  # only agent 0's action
    params = jax.jit(net.init)(jax.random.PRNGKey(0), obs, base)
    apply = jax.jit(net.apply)
    q_base, weights, _ = apply(params, obs, base)
    q_moved, _, _ = apply(params, obs, moved)
    assert q_base.shape == (2, 3, 7) and weights.shape == (2, 4, 3, 3)
    np.testing.assert_allclose(q_moved[:, 0], q_base[:, 0], rtol=1e-6)  # Q_0(o, (., a_-0))
    assert float(jnp.abs(q_moved[:, 1:] - q_base[:, 1:]).max()) > 0  # the others see a_0
    np.testing.assert_allclose(weights.sum(-1), 1.0, rtol=1e-5)


def test_advantage_baseline_has_zero_expectation():
    q_all = jax.random.normal(jax.random.PRNGKey(0), (6, 3, 7)) * 5.0
    probs = jax.nn.softmax(jax.random.normal(jax.random.PRNGKey(1), (6, 3, 7)) * 2.0)
    adv = maac.advantage(q_all, probs)
    np.testing.assert_allclose(jnp.sum(probs * adv, -1), 0.0, atol=1e-5)
    # the baseline is the same for every own action: differences of Q are kept
    np.testing.assert_allclose(adv[..., 1] - adv[..., 0], q_all[..., 1] - q_all[..., 0],
                               rtol=1e-5, atol=1e-5)


def test_maac_needs_two_agents():
    with pytest.raises(ValueError, match="num_agents"):
        maac.make_maac(algo_config("maac"), EnvSpec(1, 5, 7), 10)


# ------------------------------------------------------------------------------ one update
def _items(count: int) -> Transition:
    ks = jax.random.split(jax.random.PRNGKey(1), 4)
    n, d = SPEC.num_agents, SPEC.obs_dim
    return Transition(jax.random.normal(ks[0], (count, n, d)),
                      jax.random.randint(ks[1], (count, n), 0, SPEC.num_actions),
                      -jax.random.uniform(ks[2], (count, n)),
                      jax.random.normal(ks[3], (count, n, d)), jnp.zeros(count), jnp.zeros(count),
                      jnp.zeros((count, n)), jnp.zeros((count, n), jnp.int32))


@pytest.fixture(scope="module", params=["masac", "maac"])
def updated(request):
    """``(name, state before, state after, metrics, skip metrics, algo)`` of one jitted update."""
    name = request.param
    cfg = algo_config(name, batch_size=16, buffer_size=64, min_buffer=16, hidden=16)
    algo = {"masac": masac.make_masac, "maac": maac.make_maac}[name](cfg, SPEC, 100)
    hp = hparams_of(cfg).replace(lr=jnp.float32(1e-2), tau=jnp.float32(0.5))
    state = jax.jit(algo.init)(jax.random.PRNGKey(0), hp)
    update = jax.jit(algo.update)
    _, skipped = update(state, jax.random.PRNGKey(5), hp)  # empty buffer
    full = jax.jit(algo.observe)(state, _items(32))
    new, metrics = update(full, jax.random.PRNGKey(5), hp)
    return name, full, new, metrics, skipped, algo


def test_update_changes_parameters_with_finite_metrics(updated):
    name, full, new, metrics, skipped, algo = updated
    assert set(metrics) == set(skipped) >= {"critic_loss", "actor_loss", "entropy", "q_mean"}
    assert all(float(v) == 0.0 for v in skipped.values()), "no update before min_buffer"
    assert all(bool(jnp.isfinite(v)) for v in metrics.values())
    assert float(metrics["critic_loss"]) > 0 and int(new.updates) == 1
    leaves = jax.tree.leaves
    for part in ("actor", "critic"):
        assert any(not np.array_equal(a, b) for a, b in
                   zip(leaves(getattr(new, part)), leaves(getattr(full, part)), strict=True))
    # (written out with tau = 0.5, not through soft_update, which the update calls)
    for target, before, online in zip(leaves(new.target_critic), leaves(full.target_critic),
                                      leaves(new.critic), strict=True):
        np.testing.assert_allclose(target, 0.5 * np.asarray(before) + 0.5 * np.asarray(online),
                                   rtol=1e-6, atol=1e-7)
    if name == "masac":  # near-uniform initial policies: entropy above 0.5 log 7 -> alpha falls
        assert float(metrics["entropy"]) > 0.5 * math.log(7)
        assert bool(jnp.all(new.log_alpha < full.log_alpha))
        assert float(metrics["alpha"]) < 0.1
    else:
        assert 0 < float(metrics["attention_entropy"]) <= math.log(SPEC.num_agents - 1) + 1e-5
    obs = _items(4).obs
    greedy = algo.act(new, obs, jax.random.PRNGKey(6), False, jnp.int32(0))
    assert greedy.shape == (4, 3) and greedy.dtype == jnp.int32
    np.testing.assert_array_equal(greedy, algo.act(new, obs, jax.random.PRNGKey(7), False,
                                                   jnp.int32(0)))


# ------------------------------------------------------------------------------ smoke run
@pytest.mark.parametrize("name", ["masac", "maac"])
def test_smoke_training_run(name, trained):
    _, results = trained(name)
    metrics = results.metrics
    assert all(np.isfinite(v).all() for v in metrics.values())
    assert metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    assert np.isfinite(results.evaluation["distance"]).all()
    assert np.isfinite(results.evaluation["return"]).all()


def test_maac_temperature_is_maacs_on_the_trainers_reward_scale():
    # MAAC's code: target -= log_pi / reward_scale with reward_scale = 100, i.e. alpha = 0.01
    # against unscaled rewards; the trainer scales rewards by reward_scale before learning

    for name in ("smoke", "small", "paper"):
        cfg = budget(name, algo="maac")
        assert cfg.algo.maac_temperature / cfg.reward_scale == pytest.approx(1 / 100)


def test_maac_soft_target_against_a_hand_computation():
    from jaxauv.algos import maac

    q_next = jnp.asarray([[[1.0, 2.0, 3.0], [0.0, 5.0, 1.0]]])  # one sample, 2 agents, 3 actions
    args = dict(next_actions=jnp.asarray([[2, 1]]), next_log_prob=jnp.asarray([[-0.5, -1.0]]),
                gamma=0.9, alpha=0.01)
    rewards = jnp.asarray([[0.1, 0.2]])
    y = maac.soft_target(rewards, jnp.zeros(1), q_next, **args)
    # 0.1 + 0.9 (3 + 0.01 * 0.5) and 0.2 + 0.9 (5 + 0.01 * 1)
    np.testing.assert_allclose(np.asarray(y), [[2.8045, 4.709]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(maac.soft_target(rewards, jnp.ones(1), q_next, **args)),
                               [[0.1, 0.2]])  # a terminal step: the reward alone
    # the temperature lives on the reward's scale: rewards, values and alpha scaled by c scale
    # the target by c, so alpha = 0.01 x reward_scale keeps MAAC's weight of entropy
    c = 0.1
    scaled = maac.soft_target(c * rewards, jnp.zeros(1), c * q_next,
                              **{**args, "alpha": c * args["alpha"]})
    np.testing.assert_allclose(np.asarray(scaled), c * np.asarray(y), rtol=1e-6)


def test_shared_critic_inputs_put_the_own_agent_first_and_hide_its_action():
    obs = jax.random.normal(jax.random.PRNGKey(0), (2, 3, 5))
    one_hot = jax.nn.one_hot(jnp.asarray([[1, 4, 6], [0, 0, 2]]), 7)
    x = np.asarray(masac.critic_inputs(obs, one_hot, own_first_order=True))
    assert x.shape == (2, 3, 3 * 5 + 3 * 7)
    for i in range(3):
        order = [(i + j) % 3 for j in range(3)]
        np.testing.assert_array_equal(x[:, i, :15], np.asarray(obs)[:, order].reshape(2, 15))
        acts = x[:, i, 15:].reshape(2, 3, 7)
        assert not acts[:, 0].any(), "slot 0 is the own action, hidden"
        np.testing.assert_array_equal(acts[:, 1:], np.asarray(one_hot)[:, order[1:]])


def test_masac_shared_critic_is_one_twin_pair_and_updates():
    cfg = algo_config("masac", batch_size=16, buffer_size=64, min_buffer=16, hidden=16,
                      share_critic=True)
    algo = masac.make_masac(cfg, SPEC, 100)
    hp = hparams_of(cfg).replace(lr=jnp.float32(1e-2), tau=jnp.float32(0.5))
    state = algo.observe(algo.init(jax.random.PRNGKey(0), hp), _items(32))
    assert all(leaf.shape[0] == 2 and leaf.ndim <= 3 for leaf in jax.tree.leaves(state.critic))
    kernel = state.critic["params"]["Dense_0"]["kernel"]
    assert kernel.shape == (2, SPEC.num_agents * (SPEC.obs_dim + SPEC.num_actions), 16)
    new, metrics = jax.jit(algo.update)(state, jax.random.PRNGKey(5), hp)
    assert int(new.updates) == 1 and all(bool(jnp.isfinite(v)) for v in metrics.values())
    assert not np.array_equal(new.critic["params"]["Dense_0"]["kernel"], kernel)

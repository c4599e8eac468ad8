"""DSBM's gather-free critic (``dsbm.critic_values``) against the form it replaced: ``m1`` of
Eq. 18 built by indexing the selected rows, then :class:`dsbm.CriticHead` applied per critic.
The reference is written plainly here (a loop over critics and slots) and is the only copy of
that form."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.algos import dsbm
from jaxauv.algos.common import EnvSpec, Transition, hparams_of
from jaxauv.config import budget
from jaxauv.hierarchy import critic_mask

B, N, D, A = 16, 5, 4, 7
# synthetic observations without a layout: the best AUV ranked by the previous step's rewards
SMOKE = dataclasses.replace(budget("smoke", algo="dsbm").algo, best_auv="previous")


def reference_values(cfg, params, obs, actions, sel, own_actions=None):
    """``Q_i`` of every critic ``[B, N]`` by brute force: for each critic ``i`` and slot ``s``,
    the selected AUV's ``(o_k, a_k)`` (slot 0: ``i``'s own row, with ``own_actions`` if given),
    zeroed where the slot is empty, concatenated with the flags into ``m1``; ``CriticHead`` on
    ``m1`` and the features of every AUV."""
    head_net, shared_features = dsbm.critic_head(cfg)
    x = jnp.concatenate([obs, actions], -1)
    x_own = x if own_actions is None else jnp.concatenate([obs, own_actions], -1)
    others = dsbm.FeatureMap(cfg.feature_dim).apply(params["f"], x) if shared_features else x
    rows = jnp.arange(obs.shape[0])
    q = []
    for i in range(obs.shape[1]):
        head = (params["heads"] if cfg.share_critic
                else jax.tree.map(lambda leaf, i=i: leaf[i], params["heads"]))
        blocks = []
        for s in range(dsbm.SELECTED):
            picked = x_own[:, i] if s == 0 else x[rows, sel.slots[:, i, s]]
            blocks.append(picked * sel.valid[:, i, s, None])
        m1 = jnp.concatenate(blocks + [sel.is_best[:, i, None], sel.valid[:, i]], -1)
        q.append(head_net.apply(head, m1.astype(jnp.float32), others, sel.weights[:, i]))
    return jnp.stack(q, 1)


def selections(kind, key):
    """A batch's selections ``[B, N, ...]``: every AUV alive, failed AUVs (their critics are
    their own best), the local scope (one best per formation), or the ablation without
    attention."""
    k = jax.random.split(key, 4)
    rewards = -jax.random.uniform(k[0], (B, N))
    formation = jax.random.randint(k[1], (B, N), 0, 2)
    if kind == "failed":
        formation = jnp.where(jax.random.uniform(k[2], (B, N)) < 0.3, -1, formation)
        rewards = jnp.where(formation < 0, 0.0, rewards)  # a failed AUV's reward is zero
    if kind == "static":
        return jax.vmap(jax.vmap(dsbm.static_selection), in_axes=(None, 0))(
            jnp.arange(N), critic_mask(formation, "all"))
    scopes = critic_mask(formation, "local" if kind == "local" else "all")
    per_critic = jax.vmap(dsbm.select_auvs, in_axes=(0, None, 0, 0))
    return jax.vmap(per_critic, in_axes=(0, 0, None, 0))(
        jax.random.uniform(k[3], (B, N, N)), rewards, jnp.arange(N), scopes)


def values_and_grads(critic_fn, cfg):
    """Jitted ``(Q, d/d params, d/d own_actions)`` of a fixed random functional of ``Q`` (one
    that weights every critic and sample differently)."""
    weights = jax.random.normal(jax.random.PRNGKey(7), (B, N))

    def loss(params, obs, actions, sel, own):
        return jnp.sum(weights * jnp.tanh(critic_fn(cfg, params, obs, actions, sel, own)))

    def run(params, obs, actions, sel, own):
        grads = jax.grad(loss, argnums=(0, 4))(params, obs, actions, sel, own)
        return critic_fn(cfg, params, obs, actions, sel), *grads

    return jax.jit(run)


def assert_close(new, old, tol):
    for a, b in zip(jax.tree.leaves(new), jax.tree.leaves(old), strict=True):
        np.testing.assert_allclose(a, b, rtol=tol, atol=tol * max(1.0, float(np.abs(b).max())))


@pytest.mark.parametrize("feature_map,share_critic", [
    ("shared", True), ("per_critic", False),
    pytest.param("shared", False, marks=pytest.mark.slow),
    pytest.param("per_critic", True, marks=pytest.mark.slow)])
def test_values_and_gradients_equal_the_indexed_form(feature_map, share_critic):
    cfg = dataclasses.replace(SMOKE, feature_map=feature_map, share_critic=share_critic)
    params = dsbm.make_dsbm(cfg, EnvSpec(N, D, A), 10).init(jax.random.PRNGKey(0), None).critic
    new, old = values_and_grads(dsbm.critic_values, cfg), values_and_grads(reference_values, cfg)
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    obs = jax.random.normal(k[0], (B, N, D))
    actions = jax.nn.one_hot(jax.random.randint(k[1], (B, N), 0, A), A)
    own = jax.nn.softmax(jax.random.normal(k[2], (B, N, A)))  # a relaxed action, not one-hot
    for kind in ("alive", "failed", "local", "static"):
        sel = selections(kind, jax.random.PRNGKey(len(kind)))
        assert_close(new(params, obs, actions, sel, own), old(params, obs, actions, sel, own),
                     1e-5)


def test_vmapped_members_stay_exact():
    """Under a vmap over members (a sweep) each member's Q equals the reference."""
    cfg = SMOKE
    params = dsbm.make_dsbm(cfg, EnvSpec(N, D, A), 10).init(jax.random.PRNGKey(0), None).critic
    obs = jax.random.normal(jax.random.PRNGKey(1), (2, B, N, D))
    actions = jax.nn.one_hot(jax.random.randint(jax.random.PRNGKey(2), (2, B, N), 0, A), A)
    q = jax.jit(jax.vmap(lambda o, a, s: dsbm.critic_values(cfg, params, o, a, s)))
    reference = jax.jit(jax.vmap(lambda o, a, s: reference_values(cfg, params, o, a, s)))
    sels = [selections(kind, jax.random.PRNGKey(m)) for m, kind in enumerate(("alive", "failed"))]
    sel = jax.tree.map(lambda *leaves: jnp.stack(leaves), *sels)
    np.testing.assert_allclose(q(obs, actions, sel), reference(obs, actions, sel),
                               rtol=1e-5, atol=1e-5)


def buffer_items(key, size, n, d, failed):
    k = jax.random.split(key, 6)
    formation = jax.random.randint(k[5], (size, n), 0, 2)
    if failed:  # AUV 0 failed in every other transition
        formation = formation.at[::2, 0].set(-1)
    alive = formation >= 0
    return Transition(jax.random.normal(k[0], (size, n, d)),
                      jax.random.randint(k[1], (size, n), 0, A),
                      jnp.where(alive, -jax.random.uniform(k[2], (size, n)), 0.0),
                      jax.random.normal(k[3], (size, n, d)), jnp.zeros(size), jnp.zeros(size),
                      jnp.where(alive, -jax.random.uniform(k[4], (size, n)), 0.0), formation)


@pytest.mark.parametrize("failed", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_chained_updates_match_the_indexed_form(monkeypatch, failed):
    """16 DSBM updates in a row, from the same state with the same keys, give the same losses
    with the gather-free critic as with the reference (swapped in through the module)."""
    cfg = dataclasses.replace(SMOKE, buffer_size=128)
    spec = EnvSpec(4, 9, A)
    hp = hparams_of(cfg)
    items = buffer_items(jax.random.PRNGKey(3), 128, spec.num_agents, spec.obs_dim, failed)
    keys = jax.random.split(jax.random.PRNGKey(4), 16)

    def losses():
        algo = dsbm.make_dsbm(cfg, spec, total_steps=1000)
        state = algo.observe(algo.init(jax.random.PRNGKey(0), hp), items)

        def step(state, key):
            state, metrics = algo.update(state, key, hp)
            return state, metrics

        return jax.jit(lambda s: jax.lax.scan(step, s, keys)[1])(state)

    new = losses()
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return reference_values(*args, **kwargs)

    monkeypatch.setattr(dsbm, "critic_values", counted)
    old = losses()
    assert calls, "the reference must run inside the update"
    assert float(jnp.min(old["critic_loss"])) > 0
    for name in ("critic_loss", "critic_loss_d2", "actor_loss", "q_mean"):
        np.testing.assert_allclose(new[name], old[name], rtol=1e-5, atol=1e-6, err_msg=name)

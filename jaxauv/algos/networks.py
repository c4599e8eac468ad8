"""Networks shared by the algorithms (MLP, the mean-field critic, stacked per-agent actors) and
what a centralised critic reads: its state input, the own-first ordering and the actions.

Per-agent networks keep their parameters stacked on a leading ``[N]`` axis and are applied with
``jax.vmap`` (one XLA op per layer for all agents, no Python loop)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from jaxauv.algos.interface import EnvSpec

PyTree = Any


class MLP(nn.Module):
    """``len(hidden)`` ReLU layers then a linear output layer of ``out`` units."""

    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class MeanFieldCritic(nn.Module):
    """A flat critic that reads the other agents as a mean field
    (``AlgoConfig.critic_encoder="mean_field"``): ``Q_i = MLP([o_i, a_i, mean_k f(o_k, a_k)])``
    over the other agents ``k``, with ``f`` one ReLU layer of ``feature_dim`` units. This is the
    structure of DSBM's critic (Eq. 18-19) with uniform weights and no selected AUVs, offered to
    the critics that otherwise concatenate every agent.

    ``__call__(x [..., N (D + A)]) -> [..., out]`` reads the row a shared concatenating
    critic reads, in own-first order (:func:`own_first`; per-AUV mean-field critics read it in
    that order too, :func:`own_first_rows`): ``N`` observations then ``N`` actions, agent
    ``i``'s first. The mean makes ``Q_i`` invariant to the order of the other agents and keeps
    its size independent of ``N``. A zeroed own action (MASAC's critics, which output one value
    per own action) is a constant input. With one critic per AUV (``share_critic=False``) each
    has its own ``f``, as DSBM's ``feature_map="per_critic"``; ``f`` and the MLP are one
    network for gradient clipping.

    :meth:`agents` computes the same ``Q_i`` of a shared critic for every agent at once, ``f``
    once per agent instead of once per (critic, other agent) pair.
    """

    hidden: int
    feature_dim: int
    num_agents: int
    obs_dim: int
    out: int

    def setup(self) -> None:
        self.f = nn.Dense(self.feature_dim)
        self.q = MLP((self.hidden, self.hidden), self.out)

    def __call__(self, x: jax.Array) -> jax.Array:
        n, d = self.num_agents, self.obs_dim
        obs = x[..., :n * d].reshape(*x.shape[:-1], n, d)
        actions = x[..., n * d:].reshape(*x.shape[:-1], n, -1)
        pairs = jnp.concatenate([obs, actions], -1)  # [..., N, D + A], own first
        features = nn.relu(self.f(pairs[..., 1:, :]))
        return self.q(jnp.concatenate([pairs[..., 0, :], jnp.mean(features, -2)], -1))

    def agents(self, obs: jax.Array, own_actions: jax.Array, other_actions: jax.Array
               ) -> jax.Array:
        """Every agent's ``Q_i``: ``obs [..., N, D]``, ``own_actions``, ``other_actions``
        ``[..., N, A]`` -> ``[..., N, out]``, ``Q_i`` reading ``(o_i, own_actions_i)`` and the
        mean of ``f(o_k, other_actions_k)`` over ``k != i`` (as :class:`OwnActions`)."""
        features = nn.relu(self.f(jnp.concatenate([obs, other_actions], -1)))  # [..., N, F]
        others = (jnp.sum(features, -2, keepdims=True) - features) / (self.num_agents - 1)
        return self.q(jnp.concatenate([obs, own_actions, others], -1))


def flat_critic(cfg: Any, spec: EnvSpec, out: int) -> nn.Module:
    """The critic network of the MADDPG family for ``cfg.critic_encoder``: an MLP on the joint
    row (``"concat"``) or a :class:`MeanFieldCritic` (``"mean_field"``), ``out`` outputs.
    Raises ``ValueError`` for a mean field over fewer than two agents."""
    if cfg.critic_encoder == "concat":
        return MLP((cfg.hidden, cfg.hidden), out)
    if spec.num_agents < 2:
        raise ValueError("critic_encoder='mean_field' averages over the other agents: it needs "
                         f"at least 2, got {spec.num_agents}")
    return MeanFieldCritic(cfg.hidden, cfg.feature_dim, spec.num_agents, spec.obs_dim, out)


def own_first_rows(cfg: Any) -> bool:
    """Whether the critics' rows put the own agent first (:func:`own_first`): for a critic
    shared by every agent, and for the mean field, which must know the own agent's slot."""
    return cfg.share_critic or cfg.critic_encoder == "mean_field"


def factored_mean_field(cfg: Any) -> bool:
    """Whether the critics are one shared :class:`MeanFieldCritic`, applied to every agent at
    once by :meth:`MeanFieldCritic.agents` rather than row by row (the same ``Q``)."""
    return cfg.share_critic and cfg.critic_encoder == "mean_field"


def init_stacked(module: nn.Module, key: jax.Array, num: int, example: jax.Array) -> PyTree:
    """Independent parameters of ``module`` for ``num`` agents, stacked on a leading axis."""
    return jax.vmap(lambda k: module.init(k, example))(jax.random.split(key, num))


def init_actors(module: nn.Module, key: jax.Array, num: int, example: jax.Array,
                shared: bool) -> PyTree:
    """Actor parameters for ``num`` agents: stacked ``[num]`` (one network each), or one set
    for all with ``shared`` (parameter sharing, ``AlgoConfig.share_actor``)."""
    return module.init(key, example) if shared else init_stacked(module, key, num, example)


def apply_actors(module: nn.Module, params: PyTree, obs: jax.Array, shared: bool) -> jax.Array:
    """``module`` on every agent's row of ``obs [..., N, D]`` -> ``[..., N, out]``: agent ``i``'s
    parameters on ``o_i``, or the shared parameters on every ``o_i``."""
    if shared:
        return module.apply(params, obs)
    return jax.vmap(module.apply, in_axes=(0, -2), out_axes=-2)(params, obs)


def own_first(x: jax.Array) -> jax.Array:
    """Every agent's view of the agent axis, its own row first: ``x [..., N, F]`` ->
    ``[..., N, N, F]`` with ``out[..., i, j] = x[..., (i + j) % N]``. A critic shared by all
    agents (``AlgoConfig.share_critic``) reads row ``i`` as agent ``i``'s input: its own
    observation and action in slot 0, the others in a fixed cyclic order after it."""
    return jnp.take(x, own_first_order(x.shape[-2]), axis=-2)


def own_first_order(n: int) -> jax.Array:
    """The agent indices of :func:`own_first`: ``[N, N]``, row ``i`` is ``i, i+1, ... (mod N)``."""
    return (jnp.arange(n)[:, None] + jnp.arange(n)[None, :]) % n


# ------------------------------------------------------------------------------ critic inputs
def critic_state_dim(spec: EnvSpec, critic_state: str) -> int:
    """The size of :func:`critic_observations`' rows for ``critic_state`` (see there)."""
    n, d, w = spec.num_agents, spec.obs_dim, spec.state_dim
    return {"observations": n * d, "world": w, "own_world": d + w}[critic_state]


def critic_observations(obs: jax.Array, state: jax.Array | None, critic_state: str,
                        own_slot_first: bool) -> jax.Array:
    """What critic ``i`` reads besides the actions (``AlgoConfig.critic_state``), ``[B, N, F]``.

    Args:
        obs: ``[B, N, D]``; state: ``[B, W]`` the world state (``None`` unless needed).
        critic_state: ``"observations"``: every AUV's observation, agent ``i``'s first and the
            others in cyclic order with ``own_slot_first`` (:func:`own_first`; see
            :func:`own_first_rows`), in index order otherwise; ``"world"``: the world state;
            ``"own_world"``: ``[o_i, world]``.
    """
    b, n, _ = obs.shape
    if critic_state == "observations":
        if own_slot_first:
            return own_first(obs).reshape(b, n, -1)
        return jnp.broadcast_to(obs.reshape(b, 1, -1), (b, n, obs.shape[1] * obs.shape[2]))
    if state is None:
        raise ValueError(f"critic_state={critic_state!r} needs the world state of the batch")
    world = jnp.broadcast_to(state[:, None, :], (b, n, state.shape[-1]))
    if critic_state == "world":
        return world
    if critic_state == "own_world":
        return jnp.concatenate([obs, world], -1)
    raise ValueError(f"critic_state={critic_state!r} is invalid")


def needs_world_state(critic_state: str, spec: EnvSpec) -> bool:
    """Whether a critic reading ``critic_state`` needs the transitions' world states (then
    ``Algorithm.world_state`` is set and the buffer stores them); raises ``ValueError`` when the
    environment has none."""
    if critic_state == "observations":
        return False
    if spec.state_dim < 1:
        raise ValueError(f"critic_state={critic_state!r} needs the environment's world-state "
                         f"size (EnvSpec.state_dim), got {spec.state_dim}")
    return True


class OwnActions(NamedTuple):
    """Joint actions that differ between critics in the own action only: critic ``i`` sees
    ``own[..., i, :]`` as agent ``i``'s action and ``others[..., k, :]`` as every other agent
    ``k``'s (``[B, N, A]`` each). The actor update's (the policy's relaxed sample as the own
    action, the batch's for the others) and MATD3's smoothed target have this form."""

    own: jax.Array
    others: jax.Array


def critic_actions(actions: jax.Array | OwnActions, own_slot_first: bool) -> jax.Array:
    """The joint action critic ``i`` reads, ``[B, N, N A]``: from ``actions [B, N, A]`` (every
    critic sees them) or an :class:`OwnActions`, agent ``i``'s action first and the others in
    cyclic order with ``own_slot_first`` (see :func:`own_first_rows`), in index order
    otherwise."""
    if isinstance(actions, OwnActions):
        own, others = actions
        b, n, _ = others.shape
        if own_slot_first:
            rows = own_first(others).at[:, :, 0].set(own)
        else:  # rows[b, i, k] = own[b, i] if k == i else others[b, k]
            rows = jnp.where(jnp.eye(n, dtype=bool)[None, :, :, None], own[:, :, None],
                             others[:, None])
        return rows.reshape(b, n, -1)
    b, n, _ = actions.shape
    if own_slot_first:
        return own_first(actions).reshape(b, n, -1)
    return jnp.broadcast_to(actions.reshape(b, 1, -1), (b, n, n * actions.shape[-1]))

"""Pieces shared by the multi-agent algorithms: the algorithm interface, networks, a jittable
replay buffer, the Gumbel-softmax relaxation, soft target updates and an Adam step whose learning
rate is a traced value (so sweeps can ``vmap`` over it).

Shapes: ``N`` agents, ``D`` observation size, ``A`` discrete actions, ``B`` batch, ``E`` parallel
environments. Per-agent networks keep their parameters stacked on a leading ``[N]`` axis and are
applied with ``jax.vmap`` (one XLA op per layer for all agents, no Python loop).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

PyTree = Any


# ------------------------------------------------------------------------------ interface
@struct.dataclass
class EnvSpec:
    """What an algorithm needs to know about the environment (static ints)."""

    num_agents: int = struct.field(pytree_node=False)
    obs_dim: int = struct.field(pytree_node=False)
    num_actions: int = struct.field(pytree_node=False)
    #: the observations' :class:`jaxauv.env.observation.ObservationLayout` (``None``: unknown;
    #: needed only by code that reads named blocks, e.g. DSBM's ``critic_scope="local"``)
    layout: Any = struct.field(pytree_node=False, default=None)
    #: the size of the environment's world state (:mod:`jaxauv.env.world_state`; 0: none)
    state_dim: int = struct.field(pytree_node=False, default=0)
    #: environments of one vectorised step (every ``observe`` call brings one step of each, in
    #: the same order) and decisions per episode: with both (the trainer sets them) a replay
    #: buffer stores each observation once (:class:`ReplayBuffer`), and MAPPO bounds the
    #: truncated episodes of a rollout (:func:`jaxauv.algos.mappo.bootstrap_values`); 0: unknown
    num_envs: int = struct.field(pytree_node=False, default=0)
    episode_length: int = struct.field(pytree_node=False, default=0)


@struct.dataclass
class HParams:
    """Dynamic hyperparameters: float32 leaves, so a sweep can ``vmap`` over them.

    Attributes:
        lr: Adam learning rate of actors and critics (Table 2: 3e-3).
        tau: soft target-update coefficient of Eq. 21 (Table 2: 1e-2).
        knobs: the algorithm's :data:`jaxauv.config.TUNABLE_KNOBS`, ``{name: float32}``; an
            algorithm reads these from here, not from its ``AlgoConfig``
            (:func:`hparams_of` fills them from the config).
    """

    lr: jax.Array
    tau: jax.Array
    knobs: dict[str, jax.Array] = struct.field(default_factory=dict)


def hparams_of(cfg: Any) -> HParams:
    """The :class:`HParams` of ``cfg`` (an ``AlgoConfig``): its lr, tau and tunable knobs."""
    from jaxauv.config import TUNABLE_KNOBS

    return HParams(lr=jnp.float32(cfg.lr), tau=jnp.float32(cfg.tau),
                   knobs={name: jnp.float32(getattr(cfg, name))
                          for name in TUNABLE_KNOBS[cfg.name]})


class Transition(NamedTuple):
    """One multi-agent environment step as stored in the replay buffer (leading dims vary)."""

    obs: jax.Array  # [..., N, D] float32
    actions: jax.Array  # [..., N] int32
    rewards: jax.Array  # [..., N] float32 (after reward scaling)
    next_obs: jax.Array  # [..., N, D] float32 (the final observation at episode ends)
    terminated: jax.Array  # [...] float32 1.0 where the episode terminated (not truncated)
    done: jax.Array  # [...] float32 1.0 where the episode ended (terminated or truncated): the
    # next stored obs is a reset, so on-policy returns (GAE) must not run across it
    prev_rewards: jax.Array  # [..., N] float32 the rewards of the step *before* this one in the
    # same environment (zeros on an episode's first step): known before this step's action, so
    # a critic may condition on them (DSBM's best-AUV selection) without seeing the outcome
    formation: jax.Array  # [..., N] int32 the target each AUV held during this step (its
    # formation; HSARL re-plans change it mid-episode), -1 for a failed AUV
    state: jax.Array | None = None  # [..., W] the world state before the step
    # (jaxauv.env.world_state), only for an algorithm whose Algorithm.world_state is set
    next_state: jax.Array | None = None  # [..., W] after it (the final one at episode ends)


def example_transition(num_agents: int, obs_dim: int, state_dim: int | None = None) -> Transition:
    """One all-zero transition (no leading axis): the item template of buffers and rollouts;
    with ``state_dim`` it carries world states of that size, else none (``None`` fields)."""
    state = None if state_dim is None else jnp.zeros((state_dim,))
    return Transition(jnp.zeros((num_agents, obs_dim)), jnp.zeros((num_agents,), jnp.int32),
                      jnp.zeros((num_agents,)), jnp.zeros((num_agents, obs_dim)), jnp.zeros(()),
                      jnp.zeros(()), jnp.zeros((num_agents,)),
                      jnp.zeros((num_agents,), jnp.int32), state, state)


class Algorithm(NamedTuple):
    """The interface every algorithm offers to :mod:`jaxauv.train` (pure functions only).

    Off-policy algorithms (DSBM, MADDPG, MATD3, MASAC, MADDPG-SAC, MAAC) keep their replay
    buffer inside ``algo_state``; ``observe`` stores the transitions of one vectorised step and
    ``update`` performs the gradient steps of one training iteration (a no-op until the buffer
    holds ``min_buffer`` items, via ``lax.cond``). An on-policy algorithm (MAPPO) keeps its
    rollout storage in ``algo_state`` instead: ``observe`` writes the step into the rollout at
    the current index and ``update`` runs GAE and its epochs on the completed rollout (the
    trainer calls ``update`` every ``update_every`` steps, which for MAPPO is the rollout length).

    Attributes:
        init: ``(key, hparams) -> algo_state`` (networks, optimisers, targets, buffer).
        act: ``(algo_state, obs [E, N, D], key, explore: bool, env_step int32 []) -> int32 [E, N]``;
            ``explore=False`` is the greedy evaluation policy; ``env_step`` drives exploration
            schedules.
        observe: ``(algo_state, Transition with leading [E]) -> algo_state``.
        update: ``(algo_state, key, hparams) -> (algo_state, metrics dict of float32 [])``;
            the trainer records every key each iteration (the same keys whether or not the
            update ran, e.g. zeros while the buffer fills).
        world_state: whether ``observe`` needs the transitions' world states
            (``Transition.state``, ``next_state`` of ``EnvSpec.state_dim`` values); the
            trainer leaves them ``None`` otherwise.
    """

    init: Callable[[jax.Array, HParams], PyTree]
    act: Callable[..., jax.Array]
    observe: Callable[[PyTree, Transition], PyTree]
    update: Callable[[PyTree, jax.Array, HParams], tuple[PyTree, dict[str, jax.Array]]]
    world_state: bool = False


# ------------------------------------------------------------------------------ networks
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


# ------------------------------------------------------------------------------ replay buffer
@struct.dataclass
class ReplayBuffer:
    """A circular buffer of :class:`Transition` items (a pytree; vmappable over seeds).

    ``data`` leaves have a leading ``[capacity]`` axis; ``size`` and ``pos`` are int32 scalars.
    Chosen over flashbax's flat buffer for a buffer whose ``add`` takes a whole vectorised step
    (``E`` items) and whose state is a plain pytree that orbax saves and restores as is.

    Stored *compactly* (when ``num_envs`` ``E`` and the episode length are known,
    :func:`buffer_init`), each observation is kept once: the next observation of the item in slot
    ``j`` is the observation in slot ``j + E`` (the same environment one step later), except
    for the newest ``E`` items, whose next observations wait in ``tail``, and for items whose
    episode was truncated (ended by the time limit), whose final observations go to the small
    ring ``finals`` (``final_slot[j]`` its index there, -1 for none). An item whose episode
    terminated keeps no next observation: its TD target multiplies it by ``1 - terminated = 0``,
    so :func:`buffer_sample` returns its successor slot's (a finite placeholder). World states
    (``next_state``) are kept the same way. ``tail``, ``finals`` and ``final_slot`` are ``None``
    in the full layout, which stores ``next_obs`` with every item.
    """

    data: Transition
    size: jax.Array
    pos: jax.Array
    tail: Any = None  # (next_obs, next_state) [E, ...] of the newest E items
    finals: Any = None  # (next_obs, next_state) [F, ...] of truncated items
    final_slot: jax.Array | None = None  # int32 [capacity]
    finals_pos: jax.Array | None = None  # int32 [] next ring position

    @property
    def capacity(self) -> int:
        return self.data.rewards.shape[0]

    @property
    def compact(self) -> bool:
        return self.tail is not None


def _next_fields(items: Transition) -> tuple[jax.Array, jax.Array | None]:
    return items.next_obs, items.next_state


def finals_capacity(capacity: int, num_envs: int, episode_length: int) -> int:
    """Ring size for the truncated items a compact buffer can hold at once: the buffer spans
    ``ceil(capacity / E) + 1`` steps of each environment, and an environment truncates at most
    once every ``episode_length`` steps."""
    steps = -(-capacity // num_envs) + 1
    return num_envs * (steps // episode_length + 2)


def buffer_init(capacity: int, example: Transition, spec: EnvSpec | None = None
                ) -> ReplayBuffer:
    """Empty buffer for items shaped like ``example`` (one transition, no leading axis); compact
    (each observation stored once, see :class:`ReplayBuffer`) when ``spec`` gives the number of
    environments and the episode length."""
    def rows(n: int, tree: Any) -> Any:
        return jax.tree.map(lambda x: jnp.zeros((n, *x.shape), x.dtype), tree)

    if spec is None or not (spec.num_envs and spec.episode_length):
        return ReplayBuffer(rows(capacity, example), jnp.zeros((), jnp.int32),
                            jnp.zeros((), jnp.int32))
    e = spec.num_envs
    ring = finals_capacity(capacity, e, spec.episode_length)
    return ReplayBuffer(rows(capacity, example._replace(next_obs=None, next_state=None)),
                        jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32),
                        tail=rows(e, _next_fields(example)),
                        finals=rows(ring, _next_fields(example)),
                        final_slot=jnp.full((capacity,), -1, jnp.int32),
                        finals_pos=jnp.zeros((), jnp.int32))


def buffer_add(buffer: ReplayBuffer, items: Transition) -> ReplayBuffer:
    """Append ``E`` items (leading axis of ``items``), overwriting the oldest when full. A
    compact buffer expects one vectorised step of every environment per call, always in the
    same order (as the trainer's ``observe``)."""
    count = items.rewards.shape[0]
    idx = (buffer.pos + jnp.arange(count)) % buffer.capacity
    size = jnp.minimum(buffer.size + count, buffer.capacity)
    pos = (buffer.pos + count) % buffer.capacity
    if not buffer.compact:
        data = jax.tree.map(lambda store, x: store.at[idx].set(x), buffer.data, items)
        return ReplayBuffer(data, size, pos)
    stored = items._replace(next_obs=None, next_state=None)
    data = jax.tree.map(lambda store, x: store.at[idx].set(x), buffer.data, stored)
    truncated = (items.done > 0) & (items.terminated == 0)
    ring = jax.tree.leaves(buffer.finals)[0].shape[0]
    slots = (buffer.finals_pos + jnp.cumsum(truncated) - 1) % ring
    write = jnp.where(truncated, slots, ring)  # out of range: dropped
    finals = jax.tree.map(lambda store, x: store.at[write].set(x, mode="drop"),
                          buffer.finals, _next_fields(items))
    final_slot = buffer.final_slot.at[idx].set(jnp.where(truncated, slots, -1))
    return ReplayBuffer(data, size, pos, tail=_next_fields(items), finals=finals,
                        final_slot=final_slot,
                        finals_pos=(buffer.finals_pos + jnp.sum(truncated)) % ring)


def buffer_gather(buffer: ReplayBuffer, idx: jax.Array) -> Transition:
    """The items in slots ``idx`` (any shape), with their next observations (and world
    states) put back together in a compact buffer."""
    items = jax.tree.map(lambda store: store[idx], buffer.data)
    if not buffer.compact:
        return items
    e = jax.tree.leaves(buffer.tail)[0].shape[0]
    offset = (idx - buffer.pos + e) % buffer.capacity  # < E: among the newest E items
    newest = offset < e
    slot = buffer.final_slot[idx]
    successor = (idx + e) % buffer.capacity

    def pick(tail, finals, store):
        if tail is None:
            return None
        value = jnp.where(_expand(slot >= 0, store), finals[jnp.maximum(slot, 0)],
                          store[successor])
        return jnp.where(_expand(newest, store), tail[jnp.minimum(offset, e - 1)], value)

    next_obs, next_state = (pick(t, f, s) for t, f, s in zip(
        buffer.tail, buffer.finals, (buffer.data.obs, buffer.data.state), strict=True))
    return items._replace(next_obs=next_obs, next_state=next_state)


def _expand(mask: jax.Array, store: jax.Array) -> jax.Array:
    """``mask [...]`` broadcast against rows of ``store [C, ...]``."""
    return mask.reshape(mask.shape + (1,) * (store.ndim - 1))


def buffer_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """``batch_size`` items drawn uniformly with replacement from the filled part."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return buffer_gather(buffer, idx)


def resample_top_half(batch: Transition, team: str = "mean") -> tuple[Transition, jax.Array]:
    """Dynamic-Switching Resampling (DSBM's; MADDPG's ablation): the ``B // 2`` samples of
    ``batch`` (D1) with the highest team reward (``"mean"`` or ``"sum"`` of ``rewards`` over
    AUVs). Returns ``(D2, indices)``."""
    score = batch.rewards.mean(-1) if team == "mean" else batch.rewards.sum(-1)
    _, idx = jax.lax.top_k(score, batch.rewards.shape[0] // 2)
    return jax.tree.map(lambda x: x[idx], batch), idx


# ------------------------------------------------------------------------------ utilities
def gumbel_softmax(key: jax.Array, logits: jax.Array, temperature: jax.Array | float,
                   hard: bool = True) -> jax.Array:
    """Relaxed one-hot sample over the last axis (Jang et al. 2017; MADDPG on MPE).

    With ``hard=True`` the forward value is the one-hot of the sample and the gradient is the
    soft sample's (straight-through), so critics always see one-hot actions as in the buffer.
    """
    gumbel = jax.random.gumbel(key, logits.shape, logits.dtype)
    soft = jax.nn.softmax((logits + gumbel) / temperature, axis=-1)
    if not hard:
        return soft
    one_hot = jax.nn.one_hot(jnp.argmax(soft, axis=-1), logits.shape[-1], dtype=soft.dtype)
    return soft + jax.lax.stop_gradient(one_hot - soft)


def soft_update(target: PyTree, online: PyTree, tau: jax.Array | float) -> PyTree:
    """Eq. 21: ``target <- tau * online + (1 - tau) * target`` leaf by leaf."""
    return jax.tree.map(lambda t, o: tau * o + (1.0 - tau) * t, target, online)


#: how many leading axes of a network's parameters stack independent networks: an int for the
#: whole pytree, or ``{top-level key: int}`` for a dict of parts stacked differently
Stacking = int | dict[str, int]


def clip_by_network_norm(grads: PyTree, max_norm: float | jax.Array, stacked: int) -> PyTree:
    """Scale each network's gradient to norm ``<= max_norm`` on its own: the leading
    ``stacked`` axes of every leaf index independent networks (``[N]`` agents, ``[2, N]`` twins
    and agents, 0 for one network), and the norm of network ``k`` is over its leaves' entries
    ``[k, ...]`` only, so one AUV's large gradient does not shrink another's step."""
    leaves = jax.tree.leaves(grads)
    if not leaves:
        return grads
    squares = sum(jnp.sum(jnp.square(g), axis=tuple(range(stacked, g.ndim))) for g in leaves)
    norm = jnp.sqrt(squares)
    scale = jnp.where(norm > max_norm, max_norm / jnp.maximum(norm, 1e-12), 1.0)
    return jax.tree.map(lambda g: g * scale.reshape(scale.shape + (1,) * (g.ndim - stacked)),
                        grads)


def clip_per_network(max_norm: float, stacked: Stacking = 0) -> optax.GradientTransformation:
    """:func:`clip_by_network_norm` as an optax transformation (``stacked`` per top-level key
    when a dict: e.g. DSBM's ``{"heads": 1, "f": 0}``, stacked heads and one feature map)."""

    def update(updates, state, params=None):
        del params
        if isinstance(stacked, dict):
            return {k: clip_by_network_norm(v, max_norm, stacked[k])
                    for k, v in updates.items()}, state
        return clip_by_network_norm(updates, max_norm, stacked), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


def make_optimizer(max_grad_norm: float, stacked: Stacking = 0) -> optax.GradientTransformation:
    """Adam direction (with per-network norm clipping when ``max_grad_norm > 0``, see
    :func:`clip_per_network`), without the learning-rate scaling: :func:`apply_updates`
    multiplies by the traced learning rate."""
    adam = optax.scale_by_adam()
    if max_grad_norm > 0:
        return optax.chain(clip_per_network(max_grad_norm, stacked), adam)
    return adam


def apply_updates(optimizer: optax.GradientTransformation, params: PyTree, opt_state: PyTree,
                  grads: PyTree, lr: jax.Array) -> tuple[PyTree, PyTree]:
    """One descent step ``params - lr * adam(grads)`` with a dynamic ``lr``."""
    direction, opt_state = optimizer.update(grads, opt_state, params)
    return jax.tree.map(lambda p, d: p - lr * d, params, direction), opt_state


def linear_schedule(step: jax.Array, start: float, end: float, duration: float) -> jax.Array:
    """``start`` -> ``end`` linearly over ``duration`` steps, then constant."""
    frac = jnp.clip(step.astype(jnp.float32) / jnp.maximum(duration, 1.0), 0.0, 1.0)
    return start + frac * (end - start)


def explore_actions(key: jax.Array, logits: jax.Array, env_step: jax.Array, cfg: Any,
                    total_steps: int) -> jax.Array:
    """Exploration of the deterministic-policy methods (DSBM, MADDPG family; Algorithm 3's
    noise N_t): a Gumbel-max sample of ``softmax(logits / cfg.gumbel_temperature)``, replaced by
    a uniformly random action with probability epsilon, decayed linearly from ``cfg.eps_start``
    to ``cfg.eps_end`` over ``cfg.explore_fraction * total_steps`` steps. ``logits [..., A]``
    -> int32 ``[...]``."""
    k_g, k_e, k_r = jax.random.split(key, 3)
    sampled = jax.random.categorical(k_g, logits / cfg.gumbel_temperature)
    eps = linear_schedule(env_step, cfg.eps_start, cfg.eps_end,
                          cfg.explore_fraction * total_steps)
    random = jax.random.randint(k_r, sampled.shape, 0, logits.shape[-1])
    return jnp.where(jax.random.uniform(k_e, sampled.shape) < eps, random,
                     sampled).astype(jnp.int32)


def categorical_entropy(logits: jax.Array) -> jax.Array:
    """Entropy of ``softmax(logits)`` over the last axis: ``[..., A]`` -> ``[...]`` (nats)."""
    log_p = jax.nn.log_softmax(logits, -1)
    return -jnp.sum(jnp.exp(log_p) * log_p, -1)


UpdateFn = Callable[[PyTree, jax.Array, HParams], tuple[PyTree, dict[str, jax.Array]]]


def gate_on_buffer(gradient_update: UpdateFn, min_buffer: int) -> UpdateFn:
    """An off-policy ``update``: ``gradient_update`` once ``state.buffer`` holds ``min_buffer``
    items, otherwise the state unchanged and zero metrics with the same keys (``lax.cond``)."""

    def skip(state, key, hp):
        shapes = jax.eval_shape(gradient_update, state, key, hp)[1]
        return state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

    def update(state, key, hp):
        return jax.lax.cond(state.buffer.size >= min_buffer, gradient_update, skip, state, key,
                            hp)

    return update

"""The interface every algorithm offers the trainer (:class:`Algorithm`), what it is built from
(:class:`EnvSpec`) and fed (:class:`Transition`), and the traced hyperparameters a sweep varies
(:class:`HParams`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

PyTree = Any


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
    """The interface every algorithm offers to :mod:`jaxauv.training.trainer` (pure functions only).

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

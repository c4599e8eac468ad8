"""A jittable replay buffer of transitions (the next observation stored once), uniform sampling,
and the top half of a batch by team reward (Dynamic-Switching Resampling's D2)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.algos.interface import EnvSpec, Transition

PyTree = Any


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


def store(state: Any, items: Transition) -> Any:
    """An off-policy learner's ``observe``: ``state`` (a struct with a ``buffer``) with
    ``items`` added to its replay buffer."""
    return state.replace(buffer=buffer_add(state.buffer, items))
